"""`cpgwalk bag ...` on bad, damaged and incomplete bags: each gives its exit code and one
line that names the file and what is wrong (or, for truncation, a warning). The bags are
small synthetic walks written here with BagWriter: no ROS graph is started."""

import json
import math
import os
import random
import shutil

import pytest

from helpers import cli
from walker_sim.bag.reader import BagReader
from walker_sim.bag.writer import BagWriter, qos_dict

H = 1e-3                 # control period [s]
HALF_STRIDE = 0.25       # [s]
MAGIC = b'\x89MCAP0\r\n'


def _stamp(msg, t):
    ns = int(round(t * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def write_walk(directory, seconds=1.5, joint_states=True, crossings=True, metrics=True,
               chunk_size=4096):
    """A bag of a synthetic walk: /joint_states at 1/H, section crossings every
    HALF_STRIDE from t = 0.1 s (upward first), the monitor's /gait/metrics, and one
    /parameter_events. Small chunks, so that a truncated copy keeps some."""
    from rclpy.serialization import serialize_message
    from cpg_msgs.msg import GaitMetrics, SectionCrossing
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType
    from sensor_msgs.msg import JointState
    w = BagWriter(str(directory), chunk_size=chunk_size)
    qos = [qos_dict()]
    t0_ns = 1_700_000_000 * 1_000_000_000
    if joint_states:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', qos)
    if crossings:
        w.add_topic('/gait/crossings', 'cpg_msgs/msg/SectionCrossing', qos)
    if metrics:
        w.add_topic('/gait/metrics', 'cpg_msgs/msg/GaitMetrics', qos)
    w.add_topic('/parameter_events', 'rcl_interfaces/msg/ParameterEvent', qos)
    ev = ParameterEvent(node='/walker_sim')
    p = Parameter(name='hip_stiffness')
    p.value.type, p.value.double_value = ParameterType.PARAMETER_DOUBLE, 10.0
    ev.new_parameters = [p]
    w.write('/parameter_events', serialize_message(ev), t0_ns, t0_ns)
    n = int(round(seconds / H))
    next_cross, direction, last_up = 0.1, 1, None
    for k in range(n + 1):
        t = k * H
        log = t0_ns + int(round(t * 1e9))
        if crossings and t >= next_cross:
            tc = next_cross
            c = SectionCrossing(time=tc, direction=direction, loop_closed=True,
                                x_hip=0.5 * tc, work_right=0.01 * tc, work_left=0.01 * tc,
                                energy_right=0.02 * tc, energy_left=0.02 * tc)
            _stamp(c, tc)
            w.write('/gait/crossings', serialize_message(c), log, log)
            if direction > 0 and metrics and last_up is not None:
                g = GaitMetrics(stride_index=int(round((tc - 0.1) / (2 * HALF_STRIDE))) - 1,
                                t_start=last_up, t_end=tc, stride_length=0.5 * (tc - last_up),
                                stride_period=tc - last_up, speed=0.5,
                                latency_state_p50=1e-3, latency_state_p99=2e-3,
                                latency_command_p50=1e-3, latency_command_p99=3e-3,
                                round_trip_p50=2e-3, round_trip_p99=4e-3)
                _stamp(g, tc)
                w.write('/gait/metrics', serialize_message(g), log, log)
            if direction > 0:
                last_up = tc
            direction = -direction
            next_cross += HALF_STRIDE
        if joint_states:
            ph = 2 * math.pi * t / (2 * HALF_STRIDE)
            js = JointState(name=['left_hip', 'right_hip'],
                            position=[-0.07 * math.sin(ph), 0.07 * math.sin(ph)],
                            velocity=[-0.9 * math.cos(ph), 0.9 * math.cos(ph)],
                            effort=[0.01 * math.cos(ph), 0.02 * math.sin(ph)])
            _stamp(js, t)
            w.write('/joint_states', serialize_message(js), log, log)
    w.close()
    return directory


@pytest.fixture(scope='module')
def walk(tmp_path_factory):
    """A complete bag with 2 strides (upward crossings at 0.1, 0.6, 1.1 s)."""
    return write_walk(tmp_path_factory.mktemp('walk') / 'walk')


def one_error_line(err):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if 'error:' in ln]
    assert len(errors) == 1 and 'Traceback' not in err, err
    return errors[0]


@pytest.mark.parametrize('content, why', [
    # (the same bytes in every xdist worker: they must collect the same tests)
    (random.Random(4000).randbytes(4000),
     'is not an MCAP file: it does not start with the MCAP magic'),
    (b'', 'is empty (0 bytes), not an MCAP file'),
    (MAGIC[:4], 'it ends after 4 bytes, within the magic'),
    (MAGIC + b'\x07' * 64, 'the magic is not followed by a header record'),
], ids=['random_bytes', 'empty', 'cut_in_the_magic', 'no_header'])
def test_a_file_that_is_not_mcap_is_a_bad_argument(tmp_path, capsys, content, why):
    f = tmp_path / 'junk.mcap'
    f.write_bytes(content)
    for cmd in (['info', f], ['info', f, '--json'], ['metrics', f],
                ['export', f, '--topic', '/joint_states'],
                ['plot', f, '--out', tmp_path / 'x.png']):
        code, out, err = cli(capsys, 'bag', *cmd)
        line = one_error_line(err)
        assert code == 2 and why in line and str(f) in line, (cmd, err)
        assert out == ''
    assert not (tmp_path / 'x.png').exists()


def test_a_bag_folder_with_random_bytes_in_its_mcap_is_refused(walk, tmp_path, capsys):
    bad = tmp_path / 'bad'
    shutil.copytree(walk, bad)
    next(bad.glob('*.mcap')).write_bytes(os.urandom(3000))
    code, _, err = cli(capsys, 'bag', 'info', bad)
    assert code == 2 and 'is not an MCAP file' in one_error_line(err)


def test_a_folder_with_no_metadata_and_no_mcap_is_a_bad_argument(tmp_path, capsys):
    (tmp_path / 'notes.txt').write_text('not a bag')
    code, out, err = cli(capsys, 'bag', 'info', tmp_path)
    line = one_error_line(err)
    assert code == 2 and str(tmp_path) in line
    assert 'has no metadata.yaml and no .mcap file' in line
    code, _, err = cli(capsys, 'bag', 'metrics', tmp_path / 'missing')
    assert code == 2 and 'does not exist' in one_error_line(err)


def test_a_bad_metadata_file_is_a_bad_argument(walk, tmp_path, capsys):
    bad = tmp_path / 'meta'
    shutil.copytree(walk, bad)
    (bad / 'metadata.yaml').write_text('just: [a, list')
    code, _, err = cli(capsys, 'bag', 'info', bad)
    assert code == 2 and 'is not a rosbag2 metadata file' in one_error_line(err)


def test_a_truncated_copy_reads_its_complete_chunks_with_a_warning(walk, tmp_path, capsys):
    full = BagReader(str(walk)).info()
    src = next(walk.glob('*.mcap'))
    data = src.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * 0.6)])
    code, out, err = cli(capsys, 'bag', 'info', cut, '--json')
    assert code == 0 and 'truncated' in err and 'Traceback' not in err
    d = json.loads(out)
    assert d['truncated'] and 0 < d['message_count'] < full['message_count']
    # the strides of its complete chunks are still computed
    code, out, err = cli(capsys, 'bag', 'metrics', cut, '--json')
    assert code == 0, err
    m = json.loads(out)
    assert m['truncated'] and m['strides_recomputed'] >= 1 and m['reason'] == ''


def test_a_killed_recorders_folder_is_read_from_its_mcap_with_a_warning(walk, tmp_path,
                                                                         capsys):
    # what a recorder killed with SIGKILL leaves: the .mcap (cut) and no metadata.yaml
    killed = tmp_path / 'killed'
    killed.mkdir()
    data = next(walk.glob('*.mcap')).read_bytes()
    (killed / 'killed_0.mcap').write_bytes(data[:int(len(data) * 0.8)])
    code, out, err = cli(capsys, 'bag', 'info', killed, '--json')
    assert code == 0, err
    assert 'has no metadata.yaml' in err and 'killed_0.mcap' in err and 'truncated' in err
    d = json.loads(out)
    assert d['truncated'] and d['message_count'] > 0


def test_export_of_a_topic_the_bag_lacks_lists_its_topics(walk, tmp_path, capsys):
    code, out, err = cli(capsys, 'bag', 'export', walk, '--topic', '/nope')
    line = one_error_line(err)
    assert code == 2 and 'has no topic /nope' in line
    assert '/joint_states' in line and '/gait/crossings' in line
    # the same for a bag read without metadata.yaml (checked after the read)
    loose = tmp_path / 'loose.mcap'
    shutil.copy(next(walk.glob('*.mcap')), loose)
    code, _, err = cli(capsys, 'bag', 'export', loose, '--topic', '/nope')
    assert code == 2 and '/joint_states' in one_error_line(err)
    # a topic that is there exports
    csv = tmp_path / 'js.csv'
    code, _, err = cli(capsys, 'bag', 'export', walk, '--topic', '/joint_states', '--csv', csv)
    assert code == 0, err
    assert 'position[1]' in csv.read_text().splitlines()[0]
    code, _, err = cli(capsys, 'bag', 'export', walk, '--topic', '/joint_states', '--csv',
                       tmp_path / 'no' / 'js.csv')
    assert code == 2 and 'does not exist' in one_error_line(err)


def test_metrics_and_plot_of_a_bag_without_strides_exit_1_saying_why(tmp_path, capsys):
    no_crossings = write_walk(tmp_path / 'nocross', seconds=0.5, crossings=False,
                              metrics=False)
    code, out, err = cli(capsys, 'bag', 'metrics', no_crossings)
    assert code == 1 and 'no gait' in out and '/gait/crossings' in out, (out, err)
    code, out, _ = cli(capsys, 'bag', 'metrics', no_crossings, '--json')
    d = json.loads(out)
    assert code == 1 and d['strides_recomputed'] == 0 and '/gait/crossings' in d['reason']
    code, _, err = cli(capsys, 'bag', 'plot', no_crossings, '--out', tmp_path / 'a.png')
    assert code == 1 and '/gait/crossings' in err and 'Traceback' not in err
    assert not (tmp_path / 'a.png').exists()
    # crossings, but a single upward one: no complete stride
    short = write_walk(tmp_path / 'short', seconds=0.5)
    code, out, _ = cli(capsys, 'bag', 'metrics', short)
    assert code == 1 and 'no complete stride' in out
    code, _, err = cli(capsys, 'bag', 'plot', short, '--out', tmp_path / 'b.png')
    assert code == 1 and 'no complete stride' in err


@pytest.mark.slow
def test_plot_draws_the_chosen_stride_and_refuses_a_missing_one(walk, tmp_path, capsys):
    png = tmp_path / 'walk.png'
    code, out, err = cli(capsys, 'bag', 'plot', walk, '--out', png)
    assert code == 0, err
    assert 'stride 1' in out and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    code, out, err = cli(capsys, 'bag', 'plot', walk, '--out', tmp_path / 'w.svg',
                         '--stride', '0')
    assert code == 0 and 'stride 0' in out and (tmp_path / 'w.svg').stat().st_size > 10_000
    code, _, err = cli(capsys, 'bag', 'plot', walk, '--out', png, '--stride', '7')
    assert code == 2 and '--stride 7' in one_error_line(err) and 'strides 0 to 1' in err
    for bad, why in (('run.txt', 'matplotlib cannot write .txt files'),
                     ('no/such/run.png', 'does not exist')):
        code, _, err = cli(capsys, 'bag', 'plot', walk, '--out', tmp_path / bad)
        assert code == 2 and why in one_error_line(err) and '--out' in err
    no_js = write_walk(tmp_path / 'nojs', joint_states=False)
    code, _, err = cli(capsys, 'bag', 'plot', no_js, '--out', png)
    line = one_error_line(err)
    assert code == 2 and 'has no topic /joint_states' in line and '/gait/crossings' in line


def test_export_refuses_an_existing_file_unless_forced(walk, tmp_path, capsys):
    for option in ('--csv', '--out'):
        mine = tmp_path / ('mine%s.csv' % option.strip('-'))
        mine.write_text('what I had\n')
        code, out, err = cli(capsys, 'bag', 'export', walk, '--topic', '/joint_states',
                             option, mine)
        assert code == 2 and one_error_line(err) == (
            'cpgwalk: error: %s %s exists; allowed: a new file, or --force to overwrite it'
            % (option, mine))
        assert mine.read_text() == 'what I had\n' and out == ''
        code, _, err = cli(capsys, 'bag', 'export', walk, '--topic', '/joint_states', option,
                           mine, '--force')
        assert code == 0, err
        assert mine.read_text().startswith('log_time_ns,publish_time_ns,')


def test_export_into_a_reader_that_stops_early_ends_quietly(walk):
    import subprocess
    from helpers import CPGWALK
    # more than a pipe's 64 KiB of CSV, of which the reader takes one line and leaves
    proc = subprocess.Popen([CPGWALK, 'bag', 'export', str(walk), '--topic', '/joint_states'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd='/')
    first = proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=120)
    assert first.startswith(b'log_time_ns,')
    assert code == 141 and err == '', (code, err)
