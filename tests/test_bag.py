"""Recording the graph into rosbag2 bags (MCAP) and reading them back without ROS."""

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from helpers import CPGWALK, Probe, Run, env_for, leased_domain
from helpers.graph import graph_slot
from walker_sim.bag.reader import BagReader

N_DELAY = 50

pytestmark = [pytest.mark.usefixtures('no_leftover_nodes'), pytest.mark.graph]


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """One recorded graph run: 1 s warm start + 3 s closed loop."""
    bag = tmp_path_factory.mktemp('rec') / 'run1'
    with leased_domain() as domain, graph_slot(exclusive=False):
        run = Run(domain, '--duration', '3', '--set', 'walker_sim.warmup=1.0',
                  '--record', str(bag), '--json')
        code, out, err = run.wait(timeout=300)
    assert code == 0, err
    return bag, json.loads(out)


def test_recorded_run_reads_back_completely_with_three_readers(recorded):
    bag, g = recorded
    periods = int(g['walker_sim']['periods'])
    rec = g['recording']
    assert rec['dropped'] == 0, rec
    ours = BagReader(str(bag)).info()
    counts = {t['name']: t['count'] for t in ours['topics']}
    # what was published: a sample per period and one at the start; the CPGs add the N
    # commands of the defined history
    for topic in ('/joint_states', '/walker/state', '/clock'):
        assert counts[topic] == periods + 1, topic
    for leg in ('left', 'right'):
        assert counts['/cpg_%s/command' % leg] == periods + 1 + N_DELAY
    assert counts['/gait/metrics'] == len(g['strides'])
    # the stick figure every 40th period (marker_period 0.04 s), the sample of period 0
    # included: every one of them, the walker waits for their acknowledgement too
    assert counts['/walker/markers'] == periods // 40 + 1
    # recorded on sim time: one time base, the bag spans the run's sim time (not the wall
    # seconds it took), every topic's log times from the same clock as the stamps
    assert ours['start_ns'] < 0.1e9 and ours['duration'] == pytest.approx(periods * 1e-3,
                                                                          abs=0.1)
    meta = BagReader(str(bag)).metadata
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']} == counts
    assert meta['message_count'] == sum(counts.values()) == ours['message_count']
    # mcap's own reader, CRCs validated, decoding with the schemas stored in the file
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    mcap_file = bag / meta['relative_file_paths'][0]
    with open(mcap_file, 'rb') as fh:
        reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        n = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            assert 'offered_qos_profiles' in channel.metadata
            n[channel.topic] = n.get(channel.topic, 0) + 1
    nonzero = {k: v for k, v in counts.items() if v}   # a topic may have had no message
    assert n == nonzero
    # rosbags (Ternaris) reads the rosbag2 directory and decodes every message from the
    # definitions in the bag
    from rosbags.highlevel import AnyReader
    with AnyReader([Path(bag)]) as r:
        m = {}
        for conn, _, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
            m[conn.topic] = m.get(conn.topic, 0) + 1
    assert m == nonzero


def test_every_lifecycle_transition_is_in_the_bag_and_in_the_drop_count(recorded):
    # recorded, the run drives the managed nodes' lifecycle once the recorder listens to
    # their (volatile) transition events: every event of every transition is in the bag
    # (walker_sim exits by itself at the end; the CPGs are deactivated before the
    # recorder stops), and the completeness check counts them
    bag, g = recorded
    rec = g['recording']
    events = {}
    for topic, _, _, m in BagReader(str(bag)).messages(
            ['/%s/transition_event' % n for n in ('walker_sim', 'cpg_left', 'cpg_right')]):
        events.setdefault(topic.split('/')[1], []).append(
            (m.start_state.label, m.goal_state.label))
    up = [('unconfigured', 'configuring'), ('configuring', 'inactive'),
          ('inactive', 'activating'), ('activating', 'active')]
    down = [('active', 'deactivating'), ('deactivating', 'inactive')]
    assert events == {'walker_sim': up, 'cpg_left': up + down, 'cpg_right': up + down}
    for node, got in events.items():
        assert rec['expected']['/%s/transition_event' % node] == len(got), rec['expected']
    assert rec['expected']['/gait/metrics'] == len(g['strides'])
    assert rec['dropped'] == 0
    assert 'lifecycle' not in g       # the steps are --json's with --lifecycle only


def test_recomputed_metrics_equal_the_live_ones(recorded, cpgwalk):
    bag, g = recorded
    r = cpgwalk('bag', 'metrics', str(bag), '--json')
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d['strides_recomputed'] == d['strides_recorded'] == len(g['strides']) >= 4
    assert d['max_rel_diff_recorded_vs_recomputed'] == 0.0
    for a, b in zip(d['recomputed'], g['strides']):
        assert (a['S'], a['T'], a['E_exp']) == (b['S'], b['T'], b['E_exp'])
    # from the sampled walker states alone the strides come out close, not exact
    assert d['strides_sampled'] == d['strides_recomputed']
    assert d['max_rel_diff_sampled_vs_exact'] < 1e-5


def test_info_export_plot_and_their_errors(recorded, cpgwalk, tmp_path):
    bag, g = recorded
    r = cpgwalk('bag', 'info', str(bag))
    assert r.returncode == 0 and '/joint_states' in r.stdout and 'Duration' in r.stdout
    csv_path = tmp_path / 'js.csv'
    r = cpgwalk('bag', 'export', str(bag), '--topic', '/joint_states', '--csv', str(csv_path))
    assert r.returncode == 0, r.stderr
    header = csv_path.read_text().splitlines()[0].split(',')
    assert {'header.stamp.sec', 'position[0]', 'velocity[1]', 'effort[0]'} <= set(header)
    png = tmp_path / 'bag.png'
    r = cpgwalk('bag', 'plot', str(bag), '--out', str(png))
    assert r.returncode == 0 and png.stat().st_size > 20_000
    # by default the last stride (the graph's strides are indexed from 0)
    assert 'plot of stride %d written' % (len(g['strides']) - 1) in r.stdout
    # bad file arguments: exit 2, one line (more in test_bag_errors.py)
    for args, why in ((['info', str(tmp_path / 'nope')], 'does not exist'),
                      (['info', str(tmp_path)], 'has no metadata.yaml and no .mcap file'),
                      (['export', str(bag), '--topic', '/nope'], 'has no topic /nope')):
        r = cpgwalk('bag', *args)
        assert r.returncode == 2 and why in r.stderr and 'Traceback' not in r.stderr, args
        assert len(r.stderr.splitlines()) == 1, r.stderr
    # a truncated copy still yields what its complete chunks hold, with a warning
    cut = tmp_path / 'cut'
    shutil.copytree(bag, cut)
    f = next(cut.glob('*.mcap'))
    data = f.read_bytes()
    f.write_bytes(data[:len(data) // 2])
    r = cpgwalk('bag', 'info', str(cut), '--json')
    assert r.returncode == 0 and 'truncated' in r.stderr and 'Traceback' not in r.stderr
    d = json.loads(r.stdout)
    assert d['truncated'] and 0 < d['message_count'] < BagReader(str(bag)).info()[
        'message_count']


def _periods(path):
    """Control-period indices of the /joint_states samples in a bag or .mcap file."""
    ks = []
    for _, _, _, m in BagReader(str(path)).messages(['/joint_states']):
        ks.append(round((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec) / 1e-3))
    return ks


def test_killed_recorder_leaves_its_chunks_and_sigint_a_complete_bag(tmp_path, cpgwalk,
                                                                      domain):
    run = Run(domain, '--duration', '100', '--set', 'walker_sim.warmup=1.0')
    probe = Probe(domain)
    recs = {}
    try:
        probe.wait_strides(1, timeout=120, run=run)
        for name in ('killed', 'stopped'):
            recs[name] = subprocess.Popen(
                [CPGWALK, 'record', str(tmp_path / name), '--topics', '/joint_states',
                 '/walker/state', '/gait/crossings'], env=env_for(domain),
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                start_new_session=True)
        # both recorders have written a chunk (they take a few seconds to start on a busy
        # machine), then one more each (on the flush timer, at least every second)
        def written(n):
            f = next((tmp_path / n).glob('*.mcap'), None)
            return f.stat().st_size if f else 0

        def wait_written(cond, what):
            t0 = time.monotonic()
            while not all(cond(n) for n in recs):
                assert time.monotonic() - t0 < 60, what
                time.sleep(0.1)
        wait_written(lambda n: written(n) > 20_000, 'the recorders wrote nothing')
        first = {n: written(n) for n in recs}
        wait_written(lambda n: written(n) > first[n], 'the recorders wrote one chunk only')
        kill_ns = time.time_ns()
        os.killpg(recs['killed'].pid, signal.SIGKILL)
        os.killpg(recs['stopped'].pid, signal.SIGINT)
        for p in recs.values():
            p.wait(timeout=30)
    finally:
        probe.close()
        run.kill()
    assert recs['stopped'].returncode == 0
    # SIGINT: a finished bag, metadata.yaml and all, every sample from its first on
    done = BagReader(str(tmp_path / 'stopped')).info()
    assert not done['truncated'] and done['message_count'] > 100
    from rosbags.highlevel import AnyReader
    with AnyReader([tmp_path / 'stopped']) as r:
        assert r.message_count == done['message_count']
    ks = _periods(tmp_path / 'stopped')
    gaps = [(a, b) for a, b in zip(ks[:-1], ks[1:]) if b != a + 1]
    assert not gaps, (len(ks), ks[0], ks[-1], gaps[:5])
    # SIGKILL: no metadata.yaml; the .mcap holds every chunk flushed so far (a flush at
    # least every second): contiguous samples up to within about a second of the kill
    killed = tmp_path / 'killed'
    assert not (killed / 'metadata.yaml').exists()
    r = cpgwalk('bag', 'info', str(killed))      # the folder: read from its .mcap, warned
    assert r.returncode == 0 and 'has no metadata.yaml' in r.stderr and '.mcap' in r.stderr
    f = next(killed.glob('*.mcap'))
    r = cpgwalk('bag', 'info', str(f), '--json')
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d['truncated'] and 'truncated' in r.stderr
    ks = _periods(f)
    assert len(ks) > 100 and ks == list(range(ks[0], ks[0] + len(ks)))
    assert d['end_ns'] >= kill_ns - 1.6e9
