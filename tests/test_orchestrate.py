"""`cpgwalk run` in its parts: the plan, the watcher and the report, the supervisor's
reading of walker_sim's exit, and the nodes dying with the orchestrator.

The plan, watcher and report tests start no process: the plan is built from parsed
arguments with a stand-in for the domain probe, the watcher is fed DiagnosticArray and
GaitMetrics messages built here. Tests marked ``graph`` start processes, each on a ROS
domain of its own with discovery on localhost, and end them by PID.
"""

import json
import os
import signal
import subprocess
import sys
import time
import types

import pytest

from helpers import node_processes
from cpgwalk_common import exit_codes
from helpers import CPGWALK, ROOT, Run, env_for, installed, node_pids
from walker_sim.cli.main import build_parser
from walker_sim.cli.run.plan import NODE_NAMES, Plan, PlanError, build_plan
from walker_sim.cli.run.report import (build_result, read_recorder_report, recording_report,
                                       summary_lines)
from walker_sim.cli.run.supervisor import NodeDied, Outcome, Supervisor
from walker_sim.cli.run.watcher import Watcher, WalkerOutcome, walker_outcome
from walker_sim.json_util import json_safe


def run_args(*argv):
    return build_parser().parse_args(['run', *argv])


def no_probe():
    raise AssertionError('the plan must not look for a domain here')


def plan_error(*argv, environ=None):
    with pytest.raises(PlanError) as e:
        build_plan(run_args(*argv), environ={} if environ is None else environ,
                       find_domain=no_probe)
    return e.value


# -- the plan ---------------------------------------------------------------------------


@pytest.mark.parametrize('item, why', [
    ('cpg_left.u0', "--set 'cpg_left.u0': expected node.param=value, e.g. cpg_left.u0=2.0"),
    ('u0=2', "--set 'u0=2': expected node.param=value"),
    ('cpg_middle.u0=2', "unknown node 'cpg_middle'; nodes: monitor, cpg_left, cpg_right, "
                        "walker_sim"),
    ('cpg_left.=2', 'empty parameter name or value'),
    ('cpg_left.u0=', 'empty parameter name or value'),
])
def test_a_bad_set_is_refused_with_what_is_allowed(item, why):
    e = plan_error('--set', item)
    assert e.code == exit_codes.BAD_ARGUMENTS and why in str(e)
    assert '\n' not in str(e)


def test_a_missing_parameter_file_is_refused(tmp_path):
    e = plan_error('--params', str(tmp_path / 'nope.yaml'))
    assert e.code == exit_codes.BAD_ARGUMENTS
    assert str(e).startswith('parameter file %s does not exist' % (tmp_path / 'nope.yaml'))


@pytest.mark.parametrize('value', ['abc', '1.5', '-1', '233', '0x10'])
def test_a_bad_ros_domain_id_is_refused(value):
    e = plan_error(environ={'ROS_DOMAIN_ID': value})
    assert e.code == exit_codes.BAD_ARGUMENTS
    assert str(e) == ('ROS_DOMAIN_ID = %r is not allowed; allowed: an integer from 0 to '
                      '232, or unset (then a free domain is chosen)' % value)


def test_record_into_a_non_empty_folder_or_a_file_is_refused(tmp_path):
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'x_0.mcap').write_bytes(b'')
    (tmp_path / 'file').write_text('')
    for target in ('old', 'file'):
        e = plan_error('--record', str(tmp_path / target))
        assert e.code == exit_codes.BAD_ARGUMENTS
        assert str(e) == ('--record %s exists and is not an empty directory; a bag needs a '
                          'new (or empty) folder' % (tmp_path / target))


def test_bad_duration_and_connect_timeout_are_refused():
    for argv, why in ((['--duration', '0'], '--duration = 0 is out of range; allowed: a '
                                            'positive'),
                      (['--duration', '-3'], '--duration = -3 is out of range'),
                      (['--connect-timeout', '0'], '--connect-timeout = 0 is out of range')):
        e = plan_error(*argv)
        assert e.code == exit_codes.BAD_ARGUMENTS and why in str(e), argv


def test_the_plan_translates_the_arguments(tmp_path):
    plan = build_plan(
        run_args('--duration', '7', '--mode', 'realtime', '--rt-priority', '0',
                 '--set', 'walker_sim.duration=9',
                 '--set', 'cpg_left.u0=2.0', '--record', str(tmp_path / 'bag'),
                 '--log-dir', str(tmp_path / 'logs'), '--json'),
        environ={'ROS_DOMAIN_ID': ' 42 ', 'PATH': '/bin'}, find_domain=no_probe)
    assert plan.domain == 42 and plan.env['ROS_DOMAIN_ID'] == '42'
    assert plan.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert plan.env['PATH'] == '/bin'
    assert plan.env['CPGWALK_PARENT_PID'] == str(os.getpid())   # the nodes die with us
    assert plan.params_file == os.path.join(ROOT, 'config', 'paper_default.yaml')
    assert plan.mode == 'realtime' and plan.as_json and plan.record == str(tmp_path / 'bag')
    # ours first, the user's --set after them (the last -p wins in rcl)
    w = plan.sets['walker_sim']
    assert w[:6] == ['-p', 'autostart:=false', '-p', 'mode:=realtime', '-p', 'duration:=7.0']
    assert w[-2:] == ['-p', 'duration:=9'] and 'min_subscribers:=3' in w
    # the loop waits for this run's own reader of /diagnostics (its report comes there)
    assert 'report_reader:=cpgwalk_run' in w
    # recorded: the run drives the lifecycle, so the recorder hears every transition
    assert plan.managed and not plan.lifecycle
    assert plan.sets['cpg_left'] == ['-p', 'autostart:=false', '-p', 'u0:=2.0']
    report = str(tmp_path / 'logs' / 'recorder.json')
    assert plan.recorder_report == report
    nodes = plan.nodes()
    assert [n[0] for n in nodes] == ['recorder', 'monitor', 'cpg_left', 'cpg_right',
                                     'walker_sim']
    assert nodes[0][3] == ['-p', 'use_sim_time:=true', '-p',
                           'directory:=%s' % (tmp_path / 'bag'), '-p', 'report_file:=%s' % report]
    assert plan.sets['monitor'] == ['-p', 'mode:=realtime']     # its slack WARN follows it
    assert nodes[2][3] == ['-p', 'leg:=left', '-p', 'autostart:=false', '-p', 'u0:=2.0']
    assert plan.expected == ('monitor', 'cpg_left', 'cpg_right', 'walker_sim', 'recorder')
    assert plan.banner().startswith('cpgwalk run: domain 42 (ROS_DOMAIN_ID=42 to attach; '
                                    'cpgwalk param and record find it by themselves), '
                                    'localhost discovery, realtime mode, params ')


def test_without_ros_domain_id_the_plan_takes_a_free_domain_or_fails_with_code_4():
    plan = build_plan(run_args('--discovery', 'subnet'), environ={'ROS_DOMAIN_ID': ''},
                          find_domain=lambda: 77)
    assert plan.domain == 77 and plan.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert plan.record is None and 'recorder' not in plan.sets

    def busy():
        raise RuntimeError('no free ROS domain found among [1, 2]; set ROS_DOMAIN_ID')
    with pytest.raises(PlanError) as e:
        build_plan(run_args(), environ={}, find_domain=busy)
    assert e.value.code == exit_codes.NOT_CONNECTED and 'set ROS_DOMAIN_ID' in str(e.value)


def test_the_plan_the_processes_and_the_report_need_no_ros():
    # rclpy made unimportable: the plan is built (and refused), the report written, the
    # parser made, with no ROS in the process
    code = """
import sys
sys.modules['rclpy'] = None
from walker_sim.cli.main import build_parser
from walker_sim.cli.run import plan, processes, report, supervisor
args = build_parser().parse_args(['run', '--duration', '3'])
p = plan.build_plan(args, environ={'ROS_DOMAIN_ID': '9'})
assert p.domain == 9 and p.sets['walker_sim'][:2] == ['-p', 'mode:=lockstep']
try:
    plan.build_plan(build_parser().parse_args(['run', '--set', 'x']), environ={})
except plan.PlanError as e:
    assert 'expected node.param=value' in str(e)
out = supervisor.Outcome(wall_seconds=1.0)
w = type('W', (), {'strides': [], 'diagnostics': [], 'sim_report': {}})()
res = report.build_result(p, out, w)
assert report.summary_lines(res, out) == ['0 strides in 1.0 s wall']
assert res['disturbances'] == res['recovery'] == []
assert not any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules
               if sys.modules[m] is not None)
"""
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr


# -- the watcher and the report, from messages built here -------------------------------


def status(message, level=0, name='walker_sim', **values):
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    levels = {0: DiagnosticStatus.OK, 1: DiagnosticStatus.WARN, 2: DiagnosticStatus.ERROR}
    return DiagnosticStatus(level=levels[level], name=name, message=message,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def array(*statuses):
    from diagnostic_msgs.msg import DiagnosticArray
    return DiagnosticArray(status=list(statuses))


FALL = 'fall: the hip dropped below 0.50 m at t = 12.345 s'


def test_walker_outcome_comes_from_the_key_values_and_the_text_only_as_a_fallback():
    got = walker_outcome(status('the walker fell', 2, outcome='fall', reason=FALL))
    assert got == WalkerOutcome('fall', FALL, True)
    # the key-values win over a message in the old form
    got = walker_outcome(status('the walker stopped: something else', 2,
                                    outcome='chattering', reason='stall: chattering'))
    assert (got.outcome, got.reason, got.structured) == ('chattering', 'stall: chattering',
                                                         True)
    # walker_sim before the contract: the reason parsed from the text
    got = walker_outcome(status('the walker stopped: %s' % FALL, 2))
    assert got == WalkerOutcome('', FALL, False)
    # not an end of the walk
    assert walker_outcome(status('finished: 23.000 s simulated', outcome='finished',
                                     periods=23000)) is None
    assert walker_outcome(status('the walker stopped: x', 2, name='monitor')) is None
    assert walker_outcome(status('stale command: ...', 1)) is None


@pytest.fixture
def watcher(ros):
    """A Watcher node in the test's own Context (nothing is spun or started)."""
    lines = []
    w = Watcher(ros.ctx, say=lines.append)
    w.lines = lines
    try:
        yield w
    finally:
        w.destroy_node()


def metrics(i, S=0.26):
    from cpg_msgs.msg import GaitMetrics
    return GaitMetrics(stride_index=i, t_start=0.5 * i, t_end=0.5 * i + 0.5, stride_period=0.5,
                       stride_length=S, speed=2 * S, stride_frequency=2.0, efficiency=99.9,
                       cost_per_distance=0.025, latency_state_p50=1e-4,
                       latency_state_p99=2e-4, latency_command_p50=3e-4,
                       latency_command_p99=4e-4, round_trip_p50=5e-4, round_trip_p99=6e-4,
                       slack_min=0.049, deadline_misses=0)


def test_watcher_and_report_of_a_fall_take_outcome_and_reason_from_key_values(watcher):
    for i in range(3):
        watcher.on_metrics(metrics(i))
    watcher.on_diagnostics(array(status('stride 2', 0, name='monitor'),
                                 status('stale command: cpg_left', 1)))
    watcher.on_diagnostics(array(status('the walker stopped: old text', 2)))
    watcher.on_diagnostics(array(status('the walker fell', 2, outcome='fall', reason=FALL)))
    watcher.on_diagnostics(array(status('the walker stopped: later old text', 2)))
    assert watcher.walker_outcome == WalkerOutcome('fall', FALL, True)
    assert len(watcher.strides) == 3 and watcher.strides[2]['index'] == 2
    assert watcher.sim_report == {}
    assert 'diagnostics: walker_sim: stale command: cpg_left' in watcher.lines
    assert watcher.lines[0].startswith('stride   0 t=   0.500 s T=0.50000 S=0.26000')
    assert watcher.diagnostics[0] == 'walker_sim: stale command: cpg_left'

    plan = Plan('p.yaml', {}, {}, 5, '/tmp/logs', None)
    out = Outcome(code=exit_codes.NO_GAIT, walks=False,
                      reason=watcher.walker_outcome.reason, wall_seconds=3.0)
    res = build_result(plan, out, watcher)
    assert res['walks'] is False and res['reason'] == FALL and res['domain'] == 5
    assert res['S'] == pytest.approx(0.26) and res['latency_ms']['state_p99'] == pytest.approx(0.2)
    assert 'recording' not in res and 'cpu_share' not in res
    json.dumps(json_safe(res))
    lines = summary_lines(res, out)
    assert lines[0].startswith('summary over the last 3 strides: T = 0.50000 s')
    assert lines[-2:] == ['the walker stopped: %s' % FALL, '3 strides in 3.0 s wall']


def test_watcher_and_report_of_a_finished_run(watcher):
    watcher.on_metrics(metrics(0))
    watcher.on_diagnostics(array(status(
        'finished: 23.000 s simulated', outcome='finished', deadline_misses=4,
        late_commands=0, periods=23000, loop_wall_seconds='10.0', lookahead=50,
        wait_seconds='1.0', x_realtime='2.3')))
    assert watcher.walker_outcome is None
    assert watcher.sim_report['outcome'] == 'finished'
    assert watcher.sim_report['periods'] == '23000'
    plan = Plan('p.yaml', {}, {}, 5, '/tmp/logs', '/tmp/bag')
    kids = [types.SimpleNamespace(name=n, cpu=c) for n, c in (('walker_sim', 9.0),
                                                             ('monitor', 2.0))]
    # the transitions the run made (with --record it drives them): two events each
    steps = [{'node': 'cpg_left', 'transition': t, 'ok': ok}
             for t, ok in (('configure', True), ('activate', True), ('deactivate', False))]
    out = Outcome(cpu_mark={'walker_sim': 1.0, 'monitor': 1.0}, cpu_mark_time=10.0,
                  cpu_end_time=14.0, wall_seconds=20.0, lifecycle=steps)
    counts = {'/joint_states': 23001, '/walker/state': 23001, '/clock': 23000,
              '/cpg_left/command': 23051, '/cpg_right/command': 23051,
              '/cpg_left/transition_event': 3, '/gait/metrics': 1}
    res = build_result(plan, out, watcher, kids, {'bag': '/tmp/bag',
                                                  'message_counts': counts})
    assert res['walks'] is True and res['reason'] == ''
    assert res['deadline_misses'] == 4          # the walker's own count
    assert res['walker_sim'] is watcher.sim_report
    # one /clock and one transition event short: both count
    assert res['recording'] == {'bag': '/tmp/bag', 'message_counts': counts, 'dropped': 2,
                                'expected': {'/joint_states': 23001, '/walker/state': 23001,
                                             '/clock': 23001, '/cpg_left/command': 23051,
                                             '/cpg_right/command': 23051,
                                             '/cpg_left/transition_event': 4,
                                             '/gait/metrics': 1}}
    assert 'lifecycle' not in res               # the steps are in --json with --lifecycle
    assert res['cpu_seconds'] == {'walker_sim': 9.0, 'monitor': 2.0}
    assert res['cpu_share'] == {'walker_sim': 2.0, 'monitor': 0.25}
    lines = summary_lines(res, out, plan.record)
    assert lines[0] == 'recorded 115108 messages on 7 topics into /tmp/bag; dropped: 2'
    assert 'the walker stopped' not in ' '.join(lines)
    # no report file from the recorder: the drops are unknown, not everything
    rec = recording_report(read_recorder_report('/nonexistent/recorder.json'),
                               '/tmp/bag', watcher.sim_report)
    assert rec['dropped'] is None and rec['message_counts'] == {}


def test_the_report_lists_the_disturbances_and_the_recovery_the_monitor_measured(watcher):
    from cpg_msgs.msg import Disturbance
    plan = Plan('p.yaml', {}, {}, 5, '/tmp/logs', None)
    assert build_result(plan, Outcome(), watcher)['disturbances'] == []
    watcher.on_disturbance(Disturbance(time=1.25, period=1250, stride=1, kind='step',
                                       magnitude=-0.002, floor_right=-0.002))
    watcher.on_disturbance(Disturbance(time=2.5, period=2500, stride=3, kind='push',
                                       magnitude=1.0, duration=0.05, floor_right=-0.002))
    watcher.on_diagnostics(array(status(
        'recovered from the step', name='monitor/recovery', outcome='recovered', kind='step',
        magnitude=-0.002, stride=1, time=1.25, strides=2, extra_energy='0.0123456789',
        extra_cost='-1e-05'), status('fell', 2, name='monitor/recovery', outcome='fell',
                                     kind='push', magnitude=1.0, stride=3, strides='x')))
    res = build_result(plan, Outcome(), watcher)
    assert res['disturbances'][1] == {'kind': 'push', 'stride': 3, 'period': 2500,
                                      'time': 2.5, 'magnitude': 1.0, 'duration': 0.05,
                                      'floor_right': -0.002, 'floor_left': 0.0}
    assert res['disturbances'][0]['magnitude'] == -0.002
    assert res['recovery'][0] == {'kind': 'step', 'magnitude': -0.002, 'stride': 1,
                                  'time': 1.25, 'outcome': 'recovered', 'strides': 2,
                                  'extra_energy': 0.0123456789, 'extra_cost': -1e-05}
    # a key missing or not a number is None, not an error
    fell = res['recovery'][1]
    assert fell['outcome'] == 'fell' and fell['time'] is None and fell['strides'] is None
    json.dumps(json_safe(res))


def test_the_console_cannot_be_read_as_a_violated_delay_and_says_that_it_walked(tmp_path):
    # lockstep: the walker runs ahead of wall time, so the transport figures are queueing
    # (65 ms 'CPG->walker' with tau_c = 50 ms, a negative 'slack') while the model's delay
    # is exact: they are labelled so and the slack is left out; realtime keeps them
    from walker_sim.cli.run import report
    strides = [dict(index=i, t_start=20.0 + 0.5 * i, t_end=20.5 + 0.5 * i, T=0.5, S=0.26,
                    v=0.52, f=2.0, W=5e-3, E_exp=6e-3, eta=91.2, E_m=0.0209,
                    latency_state_p50=1e-3, latency_state_p99=2e-3,
                    latency_command_p50=40e-3, latency_command_p99=65e-3,
                    round_trip_p50=45e-3, round_trip_p99=70e-3, slack_min=-26.94e-3,
                    deadline_misses=0, converged=False) for i in range(120)]
    w = types.SimpleNamespace(strides=strides, diagnostics=[], sim_report={})
    out = Outcome(wall_seconds=55.0)
    for mode in ('lockstep', 'realtime'):
        plan = Plan('p.yaml', {}, {}, 5, str(tmp_path), None, mode=mode, foxglove=8765)
        res = build_result(plan, out, w)
        # --json keeps its keys (and the slack), and says what the latencies are
        assert res['latency_ms']['command_p99'] == pytest.approx(65.0)
        assert res['slack_min_ms'] == pytest.approx(-26.94)
        assert res['latency_meaning'] == report.LATENCY_MEANING[mode]
        text = summary_lines(res, out)
        lines = [report.stride_line(d, mode) for d in strides] + text + \
            report.start_lines(plan, 20.0)
        assert max(len(ln) for ln in lines) < 100, max(lines, key=len)
        assert text[-1] == 'walked 120 strides, to t = 80.000 s of sim time, in 55.0 s wall'
        start = ' '.join(report.start_lines(plan, 20.0))
        assert 'after the warm start (20 s of sim time' in start
        assert 'open ws://127.0.0.1:8765 in Foxglove' in start
        joined = '\n'.join(text)
        if mode == 'lockstep':
            assert 'slack' not in joined and 'CPG->walker' not in report.stride_line(
                strides[0], mode)
            assert 'wall-clock queueing, not a delay (lockstep keeps tau_c exact' in joined
            assert 'queueing' in res['latency_meaning']
        else:
            assert 'smallest slack (tau_c - round trip) -26.94 ms' in joined
            assert report.stride_line(strides[0], mode).endswith(' trip 70.00 misses 0')
    # the warm start the run announces is the one walker_sim will start with
    plan = build_plan(run_args('--set', 'walker_sim.warmup=3.0'), environ={'ROS_DOMAIN_ID': '9'},
                      find_domain=no_probe)
    assert plan.warmup == 3.0
    assert build_plan(run_args(), environ={'ROS_DOMAIN_ID': '9'},
                      find_domain=no_probe).warmup == 20.0


class _Watcher:
    def __init__(self, ended=None):
        self.walker_outcome = ended


class _Executor:
    def spin_once(self, timeout_sec=None):
        time.sleep(0.001)


def walker_exit(rc, ended=None):
    """The supervisor's reading of walker_sim exiting with ``rc``."""
    sup = Supervisor(None, _Watcher(ended), _Executor(), None, print)
    sup.OUTCOME_WAIT = 0.05
    child = types.SimpleNamespace(name='walker_sim',
                                  proc=types.SimpleNamespace(returncode=rc))
    return sup.walker_ended(child)


def test_walker_sim_exit_codes_as_the_supervisor_reads_them():
    fell = WalkerOutcome('fall', FALL, True)
    assert walker_exit(exit_codes.OK) == (True, '')
    assert walker_exit(exit_codes.NO_GAIT, fell) == (False, FALL)
    # the transition: walker_sim's old exit code for a fall, with its outcome
    assert walker_exit(exit_codes.NODE_DIED, fell) == (False, FALL)
    assert walker_exit(3, WalkerOutcome('', 'stall: x', False)) == (False, 'stall: x')
    # exit 1 without an outcome is a crash (an uncaught exception), not a fall
    with pytest.raises(NodeDied) as e:
        walker_exit(exit_codes.NO_GAIT)
    assert 'without reporting why' in e.value.why
    for rc in (exit_codes.BAD_ARGUMENTS, exit_codes.NOT_CONNECTED, -9):
        with pytest.raises(NodeDied):
            walker_exit(rc, fell)


def test_a_walk_that_ends_before_its_node_names_come_is_followed_not_called_dead():
    """A composed lockstep run can finish in a second, before this run's node has seen
    the names of the nodes (a fresh-clone suite had `bench --lockstep` fail so: 'node
    composed exited with code 0'). wait_connected hands the ended walker to follow(),
    which reads its exit code; another node that ended then is still a node that died."""
    names = []
    watcher = types.SimpleNamespace(node_names=lambda: names)
    plan = types.SimpleNamespace(expected=('monitor', 'cpg_left', 'cpg_right', 'walker_sim'),
                                 connect_timeout=5.0)

    def graph(name):
        child = types.SimpleNamespace(name=name, proc=types.SimpleNamespace(returncode=0))
        return types.SimpleNamespace(children=[child], dead=lambda: child)
    for name in ('composed', 'walker_sim'):
        Supervisor(plan, watcher, _Executor(), graph(name), print).wait_connected()
    with pytest.raises(NodeDied) as e:
        Supervisor(plan, watcher, _Executor(), graph('cpg_left'), print).wait_connected()
    assert e.value.child.name == 'cpg_left'


def test_recorder_writes_its_report_atomically(tmp_path):
    from walker_sim.nodes.recorder_node import write_json_atomically
    path = tmp_path / 'recorder.json'
    write_json_atomically(str(path), {'bag': '/b', 'message_counts': {'/clock': 3}})
    write_json_atomically(str(path), {'bag': '/b', 'message_counts': {'/clock': 4}})
    assert read_recorder_report(str(path)) == {'bag': '/b',
                                                   'message_counts': {'/clock': 4}}
    assert os.listdir(tmp_path) == ['recorder.json']


# -- processes --------------------------------------------------------------------------


def running(pid) -> bool:
    """The process exists and is not a zombie (an orphan may wait for its reaper)."""
    try:
        with open('/proc/%d/stat' % pid) as fh:
            return fh.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except (OSError, IndexError):
        return False


def parent_of(pid) -> int:
    with open('/proc/%d/status' % pid) as fh:
        return int(next(ln for ln in fh if ln.startswith('PPid:')).split()[1])


@pytest.mark.graph
def test_bad_run_arguments_give_one_line_and_start_nothing(tmp_path, domain):
    before = set(node_processes())
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('')
    env = env_for(domain)
    for argv, extra_env, why in (
            (['--set', 'cpg_left.u0'], {}, 'expected node.param=value'),
            (['--params', str(tmp_path / 'nope.yaml')], {}, 'does not exist'),
            (['--record', str(tmp_path / 'full')], {}, 'is not an empty directory'),
            ([], {'ROS_DOMAIN_ID': 'abc'}, 'allowed: an integer from 0 to 232'),
            (['--duration', '0'], {}, '--duration = 0 is out of range')):
        r = subprocess.run([CPGWALK, 'run', *argv], capture_output=True, text=True,
                           env=dict(env, **extra_env), timeout=120)
        assert r.returncode == exit_codes.BAD_ARGUMENTS, (argv, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('cpgwalk: error: ') and why in lines[0]
        assert r.stdout == '', argv
    assert set(node_processes()) == before


@pytest.mark.graph
def test_a_node_whose_parent_is_gone_exits_at_once_and_a_bad_parent_pid_is_refused(domain):
    env = env_for(domain)
    exe = installed('walker_sim', 'monitor')
    # not its parent (ours is its grandparent): as if cpgwalk run had died before the node
    # asked for the signal
    gone = os.getppid()
    r = subprocess.run([exe], capture_output=True, text=True, timeout=60,
                       env=dict(env, CPGWALK_PARENT_PID=str(gone)))
    assert r.returncode == exit_codes.OK
    assert r.stderr.strip() == ('monitor: its parent (pid %d) has already exited; not '
                                'starting' % gone)
    r = subprocess.run([exe], capture_output=True, text=True, timeout=60,
                       env=dict(env, CPGWALK_PARENT_PID='me'))
    assert r.returncode == exit_codes.BAD_ARGUMENTS
    assert r.stderr.strip().splitlines() == [
        "monitor: error: CPGWALK_PARENT_PID = 'me' is not allowed; allowed: the PID of the "
        "process that starts this node (a positive integer), or unset"]


@pytest.mark.graph
def test_recorder_refuses_a_report_file_in_a_missing_folder(tmp_path, domain):
    exe = installed('walker_sim', 'recorder')
    r = subprocess.run([exe, '--ros-args', '-p', 'directory:=%s' % (tmp_path / 'bag'),
                        '-p', 'report_file:=%s' % (tmp_path / 'no' / 'r.json')],
                       capture_output=True, text=True, timeout=60,
                       env=env_for(domain))
    assert r.returncode == exit_codes.BAD_ARGUMENTS, r.stderr
    assert ('report_file = %r: the folder %s does not exist'
            % (str(tmp_path / 'no' / 'r.json'), tmp_path / 'no')) in r.stderr
    assert 'Traceback' not in r.stderr


@pytest.mark.graph
@pytest.mark.usefixtures('no_leftover_nodes')
def test_no_node_outlives_cpgwalk_run_killed_with_sigkill(domain):
    # the kernel sends each node SIGTERM when its parent dies (PR_SET_PDEATHSIG, set by
    # the node itself because cpgwalk run puts its PID in CPGWALK_PARENT_PID)
    run = Run(domain, '--duration', '600')
    pids = {}
    try:
        pids = node_pids(run)
        assert sorted(pids) == sorted(NODE_NAMES)
        for name, pid in pids.items():
            assert parent_of(pid) == run.proc.pid, name    # the orchestrator itself
        os.kill(run.proc.pid, signal.SIGKILL)
        run.proc.wait(timeout=10)
        t0 = time.monotonic()
        while any(running(p) for p in pids.values()) and time.monotonic() - t0 < 10.0:
            time.sleep(0.1)
        left = {n: p for n, p in pids.items() if running(p)}
        assert not left, 'nodes still running 10 s after the SIGKILL: %s' % left
    finally:
        for pid in pids.values():
            if running(pid):
                os.killpg(pid, signal.SIGKILL)
        if run.proc.poll() is None:
            run.kill()
        run.proc.stdout.close()
        run.proc.stderr.close()
