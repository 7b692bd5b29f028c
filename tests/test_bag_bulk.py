"""Bulk decoding of bags (numpy over the raw CDR) against decoding message by message, rclpy
and rosbags; `bag info` from the MCAP summary against a scan; export round trips. The
bags are written here with BagWriter from messages serialized by rclpy: no graph."""

import csv
import json
import math

import numpy as np
import pytest

from helpers import cli
from cpgwalk_common.codec import cdr, msgdef
from walker_sim.bag import columns
from walker_sim.bag.bulk import BulkReader
from walker_sim.bag.reader import BagReader, flatten, read_summary
from walker_sim.bag.writer import BagWriter, qos_dict

H = 1e-3
TOPICS = {'/walker/state': 'cpg_msgs/msg/WalkerState',
          '/joint_states': 'sensor_msgs/msg/JointState',
          '/gait/crossings': 'cpg_msgs/msg/SectionCrossing',
          '/gait/metrics': 'cpg_msgs/msg/GaitMetrics',
          '/clock': 'rosgraph_msgs/msg/Clock',
          '/cpg_left/command': 'cpg_msgs/msg/HipEffortCommand',
          '/walker/markers': 'visualization_msgs/msg/MarkerArray'}


def _set_stamp(stamp, t):
    stamp.sec, stamp.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)


def write_bag(directory, seconds=2.0, chunk_size=8192, seed=1):
    """Every fixed-layout type of the graph at 1/H with varied values (NaN among them), a
    walk's crossings every 0.25 s, and a MarkerArray (not fixed) every 40 ms. Returns
    {topic: [serialized bytes]} in order."""
    from rclpy.serialization import serialize_message
    from cpg_msgs.msg import GaitMetrics, HipEffortCommand, SectionCrossing, WalkerState
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from walker_sim.nodes.markers import stick_figure
    rng = np.random.default_rng(seed)
    w = BagWriter(str(directory), chunk_size=chunk_size)
    for name, typ in TOPICS.items():
        w.add_topic(name, typ, [qos_dict()])
    sent = {k: [] for k in TOPICS}

    def put(topic, msg, t):
        data = serialize_message(msg)
        ns = int(round(t * 1e9))
        w.write(topic, data, ns, ns)
        sent[topic].append(data)
    n = int(round(seconds / H))
    last_up, direction, next_cross = None, 1, 0.1
    for k in range(n + 1):
        t = k * H
        ph = 2 * math.pi * t / 0.5
        ws = WalkerState(step=k, x_hip=0.5 * t, y_hip=0.98, theta_right=0.1 * math.sin(ph),
                         theta_left=-0.1 * math.sin(ph), omega_right=rng.normal(),
                         stance_right=bool(k % 3), loop_closed=t > 0.05,
                         hip_work_right=0.01 * t, hip_work_left=0.011 * t,
                         energy_right=0.02 * t, energy_left=0.021 * t,
                         state_latency_right=math.nan if k % 7 else 1e-4 * k,
                         command_step_left=2 ** 40 + k, deadline_misses=k // 100)
        _set_stamp(ws.header.stamp, t)
        put('/walker/state', ws, t)
        js = JointState(name=['right_hip', 'left_hip'],
                        position=[ws.theta_right, ws.theta_left],
                        velocity=list(rng.normal(size=2)), effort=[1e-3 * k, -1e-3 * k])
        _set_stamp(js.header.stamp, t)
        put('/joint_states', js, t)
        c = Clock()
        _set_stamp(c.clock, t)
        put('/clock', c, t)
        cmd = HipEffortCommand(joint_name='left_hip', step=k + 50, effort=rng.normal(),
                               feedback_step=k)
        _set_stamp(cmd.header.stamp, t + 0.05)
        put('/cpg_left/command', cmd, t)
        if t >= next_cross:
            sc = SectionCrossing(time=next_cross, direction=direction, loop_closed=True,
                                 x_hip=0.5 * next_cross, work_right=0.01 * next_cross,
                                 work_left=0.011 * next_cross,
                                 energy_right=0.02 * next_cross,
                                 energy_left=0.021 * next_cross)
            _set_stamp(sc.header.stamp, t)
            put('/gait/crossings', sc, t)
            if direction > 0 and last_up is not None:
                g = GaitMetrics(stride_index=len(sent['/gait/metrics']), t_start=last_up,
                                t_end=next_cross, stride_period=next_cross - last_up,
                                efficiency=rng.uniform(90, 100), converged=bool(k % 2))
                _set_stamp(g.header.stamp, t)
                put('/gait/metrics', g, t)
            if direction > 0:
                last_up = next_cross
            direction = -direction
            next_cross += 0.25
        if k % 40 == 0:
            ma = stick_figure(int(round(t * 1e9)), 2.6e-3, (0.5 * t, 0.98),
                              (0.5 * t - 0.1, 0.0, 0.5 * t + 0.1, 0.0), (True, k % 80 == 0))
            put('/walker/markers', ma, t)
        w.maybe_flush()
    w.close()
    return sent


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    d = tmp_path_factory.mktemp('bulk') / 'run'
    return d, write_bag(d)


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b and type(a) is type(b)


def test_bulk_decode_equals_per_message_decode_for_every_topic(bag):
    d, sent = bag
    r = BagReader(str(d))
    per = {}
    for topic, log, pub, m in r.messages():
        per.setdefault(topic, []).append((log, pub, flatten(m)))
    b = BulkReader(r.files)
    tabs = b.read(list(TOPICS))
    for topic in TOPICS:
        tab, rows = tabs[topic], per[topic]
        # every fixed-layout type goes the bulk path; the types with sequences do not (the
        # MarkerArray, and SectionCrossing, which carries its periods' latencies)
        assert tab.bulk == (topic not in ('/walker/markers', '/gait/crossings')), topic
        assert len(tab) == len(rows) == len(sent[topic])
        assert tab.log_time.tolist() == [x[0] for x in rows]
        assert tab.publish_time.tolist() == [x[1] for x in rows]
        names = list(tab.columns)
        assert names == list(rows[0][2]), topic      # same columns, same order
        for got, (_, _, want) in zip(tab.rows(names), rows):
            assert all(_same(g, want.get(k)) for g, k in zip(got, names)), topic
    # counts and times of every topic as the scan has them
    scan = BagReader(str(d)).scan()
    assert {k: (t.count, t.first_ns, t.last_ns) for k, t in b.topics.items()} == \
        {k: (t.count, t.first_ns, t.last_ns) for k, t in scan.items()}


def _field(msg, key):
    """'header.stamp.sec' or 'position[1]' of a deserialized message object."""
    for part in key.split('.'):
        name, _, idx = part.partition('[')
        msg = getattr(msg, name)
        if idx:
            msg = msg[int(idx[:-1])]
    return msg


def test_layout_offsets_match_rclpy_and_rosbags_deserialization(bag):
    """The offsets come from the .msg definitions stored in the bag; a field read at its
    offset equals what rclpy and rosbags deserialize."""
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.msg import get_types_from_msg
    from cpg_msgs.msg import WalkerState
    from sensor_msgs.msg import JointState
    d, sent = bag
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(
        open(msgdef.find_msg_file('cpg_msgs', 'WalkerState')).read(),
        'cpg_msgs/msg/WalkerState'))
    for topic, cls in (('/walker/state', WalkerState), ('/joint_states', JointState)):
        typ = TOPICS[topic]
        data = sent[topic][5]
        lay = cdr.layout_of(typ, msgdef.definition(typ), data)
        rows = np.frombuffer(b''.join(sent[topic][:50]), np.uint8).reshape(50, -1)
        assert columns.matches(lay, rows).all()
        cols = columns.columns(lay, rows)
        ours = {k: v[5].item() for k, v in cols.items()}
        ref = deserialize_message(data, cls)
        rb = store.deserialize_cdr(data, typ)
        for k, v in ours.items():
            assert _same(v, type(v)(_field(ref, k))), (topic, k)
            assert _same(v, type(v)(_field(rb, k))), (topic, k)
        assert _same(ours['header.stamp.nanosec'], int(rb.header.stamp.nanosec))
        if topic == '/walker/state':
            assert ours['command_step_left'] == rb.command_step_left == 2 ** 40 + 5
            assert ours['theta_right'] == rb.theta_right
            assert math.isnan(ours['state_latency_right']) and math.isnan(
                rb.state_latency_right)
        else:
            assert [ours['position[0]'], ours['position[1]']] == list(rb.position)
            assert lay.string_values() == {'header.frame_id': '', 'name[0]': 'right_hip',
                                           'name[1]': 'left_hip'}


def test_a_message_of_another_layout_is_not_read_with_the_first_ones(tmp_path):
    """JointStates whose names change mid-bag: the topic falls back to per-message
    decoding (the same table), it is never misread at stale offsets."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    w = BagWriter(str(tmp_path / 'mixed'), chunk_size=2048)
    w.add_topic('/joint_states', TOPICS['/joint_states'], [qos_dict()])
    for k in range(400):
        js = JointState(name=['a', 'b'] if k < 300 else ['bb', 'a'],
                        position=[float(k), -float(k)])
        w.write('/joint_states', serialize_message(js), k, k)
        w.maybe_flush()
    w.close()
    tab = BulkReader(BagReader(str(tmp_path / 'mixed')).files).read(['/joint_states'])[
        '/joint_states']
    assert not tab.bulk
    assert tab.columns['name[0]'][299] == 'a' and tab.columns['name[0]'][300] == 'bb'
    assert tab.columns['position[0]'][399] == 399.0


def test_metrics_in_bulk_equal_the_per_message_path(bag):
    from walker_sim.bag import tools
    d, _ = bag
    a = tools.recompute(str(d))
    b = tools.recompute(str(d), per_message=True)
    assert a['strides_recomputed'] >= 3 and a['strides_sampled'] >= 2
    assert json.dumps(a, default=str) == json.dumps(b, default=str)


def test_info_from_the_summary_equals_the_scan(bag, capsys):
    d, sent = bag
    summary = BagReader(str(d)).info()
    scan = BagReader(str(d)).info(scan=True)
    assert summary['source'] == 'summary' and scan['source'] == 'scan'
    for key in ('message_count', 'start_ns', 'end_ns', 'duration', 'file_bytes'):
        assert summary[key] == scan[key], key
    strip = [{k: v for k, v in t.items() if k != 'bytes'} for t in scan['topics']]
    assert [{k: v for k, v in t.items() if k != 'bytes'} for t in summary['topics']] == strip
    assert {t['name']: t['count'] for t in summary['topics']} == \
        {k: len(v) for k, v in sent.items()}
    code, out, _ = cli(capsys, 'bag', 'info', d, '--json')
    assert code == 0 and json.loads(out)['source'] == 'summary'


def test_a_killed_recorders_bag_has_no_summary_and_info_falls_back_to_the_scan(bag, tmp_path,
                                                                              capsys):
    d, _ = bag
    data = next(d.glob('*.mcap')).read_bytes()
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed_0.mcap').write_bytes(data[:int(len(data) * 0.7)])
    assert read_summary(str(killed / 'killed_0.mcap')) is None
    code, out, err = cli(capsys, 'bag', 'info', killed, '--json')
    assert code == 0 and 'truncated' in err
    info = json.loads(out)
    assert info['source'] == 'scan' and info['truncated']
    scan = BagReader(str(killed)).scan()
    assert {t['name']: t['count'] for t in info['topics']} == \
        {k: t.count for k, t in scan.items()}
    # and the bulk reader reads exactly the messages the per-message reader reads
    b = BulkReader(BagReader(str(killed)).files)
    tabs = b.read(['/walker/state', '/walker/markers'])
    assert b.damage and len(tabs['/walker/state']) == scan['/walker/state'].count > 0
    assert len(tabs['/walker/markers']) == scan['/walker/markers'].count
    # metrics of the killed bag: the same numbers both ways, with the warning
    from walker_sim.bag import tools
    a = tools.recompute(str(killed))
    p = tools.recompute(str(killed), per_message=True)
    assert a['truncated'] and json.dumps(a, default=str) == json.dumps(p, default=str)


@pytest.mark.parametrize('topic', ['/walker/state', '/joint_states', '/walker/markers'])
def test_export_csv_equals_the_per_message_export_and_parquet_round_trips(bag, tmp_path,
                                                                         capsys, topic):
    import pyarrow.parquet as pq
    d, _ = bag
    fast, slow, pqf = tmp_path / 'fast.csv', tmp_path / 'slow.csv', tmp_path / 'x.parquet'
    assert cli(capsys, 'bag', 'export', d, '--topic', topic, '--csv', fast)[0] == 0
    assert cli(capsys, 'bag', 'export', d, '--topic', topic, '--out', slow,
               '--per-message')[0] == 0
    assert fast.read_bytes() == slow.read_bytes()
    code, _, err = cli(capsys, 'bag', 'export', d, '--topic', topic, '--format', 'parquet',
                       '--out', pqf)
    assert code == 0, err
    table = pq.read_table(pqf)
    with open(fast, newline='') as fh:
        rows = list(csv.reader(fh))
    assert table.column_names == rows[0] and table.num_rows == len(rows) - 1
    cols = table.to_pydict()
    for i in (0, 7, len(rows) - 2):
        for name, text in zip(rows[0], rows[i + 1]):
            v = cols[name][i]
            if v is None:
                assert text == ''
            elif isinstance(v, float):
                assert (math.isnan(v) and text == 'nan') or v == float(text), name
            else:
                assert str(v) == text, name


def test_export_parquet_needs_an_output_file(bag, capsys):
    d, _ = bag
    code, _, err = cli(capsys, 'bag', 'export', d, '--topic', '/clock', '--format', 'parquet')
    assert code == 2 and '--format parquet needs --out FILE' in err
