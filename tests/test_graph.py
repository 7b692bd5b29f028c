"""The ROS 2 node graph: four real processes over real transport, isolated domains.

Every test runs on a ROS domain of its own with discovery limited to localhost, starts its
processes in their own process groups and ends them by PID.
"""

import json
import math
import os
import re
import signal
import subprocess
import time

import pytest

from helpers import CPGWALK, ROOT, Probe, Run, cli, env_for, installed, node_pids, pid_of
from helpers.graph import assert_lockstep_held_nothing_closed_loop
from cpgwalk_common import exit_codes
from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import closed_loop as cl

pytestmark = [pytest.mark.usefixtures('no_leftover_nodes'), pytest.mark.graph]


def offline(duration, warmup, changes=(), kh=10.0, g_p=19.0):
    c = CpgParams(g_p=g_p)
    cfg = cl.LoopConfig(walker=WalkerParams(slope=0.0, hip_stiffness=kh), cpg_right=c,
                        cpg_left=c, warmup=warmup)
    return cl.run_sampled(cfg, duration, changes=changes)


def test_lockstep_graph_equals_the_offline_sampled_loop(offline_closed_loop, domain):
    # the same code and arithmetic on both sides of the transport: identical strides
    run = Run(domain, '--duration', '4', '--set', 'walker_sim.warmup=3.0', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == 0, err
    g = json.loads(out)
    o = offline_closed_loop('--duration', '4', '--warmup', '3')
    assert len(g['strides']) == len(o['strides']) >= 6
    for a, b in zip(g['strides'], o['strides']):
        assert a['index'] == b['index']
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
            assert a[key] == pytest.approx(b[key], rel=1e-12, abs=0.0), key
    assert_lockstep_held_nothing_closed_loop(g, warmup=3.0)
    assert 'domain %d' % run.domain in err      # the domain is printed (stderr with --json)


def applied_from(log_path):
    """The samples the live changes took effect from, in order, as the CPG node logs them."""
    with open(log_path) as fh:
        return [int(ln.rsplit('applied from sample', 1)[1].split()[0]) for ln in fh
                if 'parameters set:' in ln]


def test_live_changes_are_refused_or_land_at_a_period_and_replay_offline(tmp_path, domain):
    """One run, three kinds of live change: bad values refused with a reason (nothing
    changes); u0 = 3 set on each CPG alone (each from a sample of its own); then `cpgwalk
    param set cpg_left,cpg_right u0 2`, both CPGs from one sample (reported on the run's
    console). The offline loop with the same three changes at the same samples computes
    the same strides."""
    probe = Probe(domain)           # (before the run: it discovers the nodes as they come)
    run = Run(domain, '--duration', '34', '--set', 'walker_sim.warmup=3.0', '--json',
              '--log-dir', str(tmp_path))
    h = 1e-3
    try:
        probe.wait_strides(8, timeout=120, run=run)
        # bad values: refused with a reason, nothing changes
        # (a range violation, NaN included, is refused by rcl with the descriptor's range)
        bad = [('cpg_left', {'u0': math.nan}, 'out of range'),
               ('cpg_left', {'u0': -1.0}, 'out of range'),
               ('cpg_left', {'g_p': 'strong'}, 'wrong parameter type'),
               ('cpg_left', {'u0': True}, 'wrong parameter type'),
               ('cpg_left', {'tau_c': 0.1}, 'read-only'),
               ('cpg_right', {'leg': 'left'}, 'read-only'),
               ('walker_sim', {'slope': 0.5}, 'out of range'),
               ('walker_sim', {'hip_mass': 2.0}, 'read-only')]
        for node, values, why in bad:
            res = probe.set(node, **values)
            assert not res[0].successful and why in res[0].reason.lower(), (values, res)
        assert probe.get('cpg_left', 'u0', 'g_p', 'tau_c') == [1.0, 19.0, 0.05]
        assert probe.get('walker_sim', 'slope', 'hip_mass') == [0.0, 1.0]
        # a live change of u0 on each CPG (an integer, as `ros2 param set` sends "3")
        before = [m.stride_length for m in probe.metrics[-3:]]
        for node in ('cpg_left', 'cpg_right'):
            res = probe.set(node, u0=3)
            assert res[0].successful, res[0].reason
        assert probe.get('cpg_left', 'u0') == [3.0]   # stored as the double it is
        probe.wait_strides(len(probe.metrics) + 12, timeout=120, run=run)
        longer = probe.metrics[-1].stride_length
        # both legs at one period
        r = subprocess.run([CPGWALK, 'param', 'set', 'cpg_left,cpg_right', 'u0', '2'],
                           capture_output=True, text=True, env=env_for(domain), timeout=60)
        assert r.returncode == 0, r.stderr
        k = int(r.stdout.rsplit('applied from sample', 1)[1].split()[0])
        for node in ('cpg_left', 'cpg_right'):
            assert probe.get(node, 'u0', 'apply_from_sample') == [2.0, k]
        # a VALUE in scientific notation is the number it is; -inf a refused double
        r = subprocess.run([CPGWALK, 'param', 'describe', 'cpg_left', 'u0'],
                           capture_output=True, text=True, env=env_for(domain), timeout=60)
        assert 'Floating point range: 0 .. 100' in r.stdout and 'Read only: False' in r.stdout
        r = subprocess.run([CPGWALK, 'param', 'get', 'cpg_left', 'uo'],
                           capture_output=True, text=True, env=env_for(domain), timeout=60)
        assert r.returncode == 2 and "no parameter 'uo'; nearest: u0" in r.stderr
        # strides on u0 = 2 (how late k is depends on the host's load: a run that ends
        # first fails here, saying so)
        while probe.metrics[-1].t_start <= k * h + 1.0:
            probe.wait_strides(len(probe.metrics) + 1, timeout=120, run=run)
    finally:
        probe.close()
        code, out, err = run.wait(timeout=300)
    assert code == 0, err
    g = json.loads(out)
    assert longer > 1.1 * max(before)                 # more drive: longer strides
    both = [d for d in g['diagnostics'] if 'applied from sample %d' % k in d]
    assert len(both) == 2, g['diagnostics']
    c3, c2 = CpgParams(g_p=19.0, u0=3.0), CpgParams(g_p=19.0, u0=2.0)
    # the offline model with the same changes at the same samples
    (k_left, k2_left), (k_right, k2_right) = (applied_from(tmp_path / 'cpg_left.log'),
                                              applied_from(tmp_path / 'cpg_right.log'))
    assert k2_left == k2_right == k
    o = offline(34.0, 3.0, changes=[(k_right * h, c3, None, None),
                                     (k_left * h, None, c3, None), (k * h, c2, c2, None)])
    n = min(len(g['strides']), len(o.strides))
    assert n > 20 and g['strides'][n - 1]['t_start'] > k * h + 1.0
    last_g, last_o = g['strides'][n - 1], o.strides[n - 1]
    assert last_g['S'] == pytest.approx(last_o.S, rel=1e-9)
    assert last_g['T'] == pytest.approx(last_o.T, rel=1e-9)


def test_live_hip_stiffness_moves_the_stride_frequency_to_the_new_resonance(domain):
    probe = Probe(domain)           # (before the run: it discovers the nodes as they come)
    run = Run(domain, '--duration', '25', '--set', 'walker_sim.warmup=3.0', '--json')
    try:
        probe.wait_strides(5, timeout=120, run=run)
        res = probe.set('walker_sim', hip_stiffness=20.0)
        assert res[0].successful, res[0].reason
        n0 = len(probe.metrics)
        probe.wait_strides(n0 + 25, timeout=120, run=run)
        f_before = probe.metrics[2].stride_frequency
        f_after = probe.metrics[-1].stride_frequency
    finally:
        probe.close()
        run.kill()
    # K_h = 10: passive f = 1.999 1/s; K_h = 20: 2.794 1/s (Fig. 5), and the CPG follows
    assert f_before == pytest.approx(1.999, rel=0.01)
    assert f_after == pytest.approx(2.794, rel=0.02)


@pytest.mark.realtime
def test_realtime_mode_reports_latencies_and_misses(domain):
    # (misses on a busy machine are measured, not judged here: the validity threshold is
    # lifted; test_realtime_misses_beyond_the_threshold_mark_the_run_not_valid judges it)
    run = Run(domain, '--mode', 'realtime', '--duration', '20', '--set',
              'walker_sim.warmup=1.0', '--set', 'walker_sim.max_miss_fraction=1.0', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == 0, err
    g = json.loads(out)
    assert len(g['strides']) >= 30 and g['walks']
    lat = g['latency_ms']
    for key in ('state_p50', 'state_p99', 'command_p50', 'command_p99'):
        assert lat[key] is not None and 0.0 < lat[key] < 1000.0, (key, lat)
    assert lat['state_p50'] <= lat['state_p99']
    # the misses of the strides are part of the walker's own count (warm start included)
    assert sum(s['deadline_misses'] for s in g['strides']) <= g['deadline_misses']
    # slack = tau_c - round trip: the smallest slack is at most tau_c - the typical trip
    assert g['slack_min_ms'] <= 50.0 - lat['round_trip_p50'] + 1e-6
    # paced by the wall clock: 21 s of sim time take about 21 s
    assert g['wall_seconds'] > 20.0


def test_executables_run_from_install_with_ros_args(domain):
    exe = installed('cpg_controller', 'cpg')
    proc = subprocess.Popen([exe, '--ros-args', '-p', 'leg:=right', '-p', 'g_p:=7.5',
                             '-r', '__node:=cpg_x'], env=env_for(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    probe = Probe(domain)
    try:
        assert probe.get('cpg_x', 'leg', 'g_p', 'u0') == ['right', 7.5, 1.0]
    finally:
        probe.close()
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=20)
    assert proc.returncode == 0
    # a bad parameter file: each node refuses to start, names the parameter, exit code 2
    bad = os.path.join(ROOT, 'config', 'bad_params.yaml')
    for pkg, exe_name, node, why in (
            ('cpg_controller', 'cpg', 'cpg_left', "leg = 'middle' is not allowed"),
            ('cpg_controller', 'cpg', 'cpg_right', 'not a whole number of control periods'),
            ('walker_sim', 'walker_sim', 'walker_sim', 'hip_stiffness = -3.0 is out of range'),
            ('walker_sim', 'monitor', 'monitor', 'tau_c = -1.0 is out of range')):
        path = installed(pkg, exe_name)
        r = subprocess.run([path, '--ros-args', '--params-file', bad, '-r',
                            '__node:=%s' % node], env=env_for(domain), capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 2, (node, r.stderr)
        assert why in r.stderr and 'Traceback' not in r.stderr, (node, r.stderr)


def test_a_killed_cpg_ends_the_run_with_its_name_and_no_process_left(domain):
    # (a 1 s warm start: the first stride line, after it, comes 19 s of sim time sooner)
    run = Run(domain, '--duration', '200', '--set', 'walker_sim.warmup=1.0')
    pids = node_pids(run)
    run.read_until('stride   0 ')       # walking: the kill comes after the start-up
    os.kill(pids['cpg_left'], signal.SIGKILL)
    code, out, err = run.wait(timeout=60)
    assert code == 3
    assert 'cpg_left' in err and 'exited' in err
    for name, pid in pids.items():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_stalled_cpg_is_reported_stale_and_the_lockstep_run_goes_on(domain):
    # lockstep must not wait forever for a lost command: after stale_timeout the walker
    # reports it, holds the previous command (a deadline miss) and continues
    # max_miss_fraction 0: however many periods the stop costs (it depends on the
    # machine), any held command makes the run not the model's
    # A lockstep run is faster than real time, and the stride metrics are latched: a
    # probe that discovers the graph late gets the first strides at once, seconds after
    # they were walked (a suite run stopped the CPG after this run had ended). So the stop
    # is placed by the walker's own sim time as it is now: /clock, volatile, the latest.
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    probe = Probe(domain)           # (first: it discovers the nodes as they come up)
    run = Run(domain, '--duration', '30', '--set', 'walker_sim.warmup=1.0', '--set',
              'walker_sim.stale_timeout=0.5', '--set', 'walker_sim.max_miss_fraction=0.0',
              '--json')
    try:
        probe.wait_strides(2, timeout=120, run=run)
        now = []                    # (subscribed only now: 2,500 messages a second)
        clock = probe.node.create_subscription(
            Clock, '/clock', lambda m: now.append(m.clock.sec + 1e-9 * m.clock.nanosec),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        # (the walker's time as it is now, in its closed loop: the strides alone did not
        # say so in a suite run, whose stop left no trace in the walker's log)
        probe.spin_until(lambda: now and now[-1] >= 2.0, timeout=60)
        probe.node.destroy_subscription(clock)
        # well before the run's end (31 s)
        assert now[-1] < 20.0, 'the walker was at t = %.1f s when the probe got its ' \
            'strides: too late to stop the CPG within the run' % now[-1]
        pid = pid_of(domain, 'cpg_left')
        os.kill(pid, signal.SIGSTOP)
        time.sleep(2.0)         # the fault: stopped for 4 stale_timeouts (not a wait)
        os.kill(pid, signal.SIGCONT)
    finally:
        probe.close()
        code, out, err = run.wait(timeout=300)
    # it went on to the end; the held commands make it not the model's: exit NOT_VALID
    from cpgwalk_common import exit_codes
    assert code == exit_codes.NOT_VALID, 'stopped at t = %.3f s: %s' % (now[-1], err)
    g = json.loads(out)
    assert g['walks'] and not g['valid'] and 'max_miss_fraction = 0' in g['invalid_reason']
    assert g['deadline_misses'] >= 2
    assert any('stale command' in d and 'cpg_left' in d for d in g['diagnostics']), \
        g['diagnostics']


def test_param_command_sets_and_refuses_like_ros2_param(domain, capsys, monkeypatch):
    # in this process (a `cpgwalk param` call is a context and a discovery of its own; as
    # a process it adds a Python start-up to each of the 18 calls): what the command
    # prints and returns as a process would (test_ramp runs `cpgwalk param` as one)
    for k, v in env_for(domain).items():
        if os.environ.get(k) != v:
            monkeypatch.setenv(k, v)

    def param(*args):
        code, out, err = cli(capsys, 'param', *args)
        return subprocess.CompletedProcess(args, code, out, err)

    def refused(r, code=exit_codes.BAD_ARGUMENTS):
        lines = r.stderr.splitlines()
        assert r.returncode == code and len(lines) == 1 and 'Traceback' not in r.stderr, \
            (r.returncode, r.stderr)
        return lines[0]
    # nothing on the domain yet: exit 4 (not connected), naming the domain and its source
    line = refused(param('get', 'cpg_left', 'u0', '--timeout', '1'), exit_codes.NOT_CONNECTED)
    assert 'no node /cpg_left answered on ROS domain %d (from ROS_DOMAIN_ID)' % domain in line
    exe = installed('cpg_controller', 'cpg')
    proc = subprocess.Popen([exe, '--ros-args', '-p', 'leg:=left', '-r', '__node:=cpg_left'],
                            env=env_for(domain), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        r = param('set', 'cpg_left', 'u0', '2')
        assert r.returncode == 0 and 'successful' in r.stdout, r.stderr
        assert param('get', 'cpg_left', 'u0').stdout.strip() == '2.0'
        # a value the schema refuses is a bad argument (2), never 1 (the walker fell),
        # in the user's words (cpg_left.g_p, not CpgParams.g_p)
        # (each value once, the two names in turn: every `cpgwalk param` call is a process
        # and a discovery; the node's refusal of each kind of value on one parameter is
        # test_nodes' to check, and the parameter fuzz's in test_faults)
        for (value, why), name in zip((('-1', '= -1.0 is out of range'),
                                       ('inf', '= inf is not finite'),
                                       ('1e308', '= 1e+308 is out of range'),
                                       ('nan', '= nan is not finite')),
                                      ('g_p', 'u0', 'g_p', 'u0')):
            line = refused(param('set', 'cpg_left', name, value))
            assert 'cpg_left.%s %s; allowed: a finite float, 0 <= %s <= ' % (
                name, why, name) in line, line
        # what only the node judges (read-only while running) is a bad argument too
        line = refused(param('set', 'cpg_left', 'tau_c', '0.1'))
        assert 'read-only' in line
        assert param('get', 'cpg_left', 'u0').stdout.strip() == '2.0'
        # misspelled parameters and nodes: 2, with the nearest names (not all of them)
        for action in (['get'], ['set'], ['describe']):
            line = refused(param(*action, 'cpg_left', 'nosuchparam', *(
                ['1'] if action == ['set'] else [])))
            assert "/cpg_left has no parameter 'nosuchparam'; nearest: " in line
            assert len(line.split('nearest: ')[1].split(' (all ')[0].split(', ')) == 3
        line = refused(param('get', 'cpg_left', 'uo'))
        assert "no parameter 'uo'; nearest: u0 (all " in line
        for action in (['get', 'cpg_lefty', 'u0'], ['set', 'cpg_lefty', 'u0', '1']):
            line = refused(param(*action))
            assert line.endswith('no node /cpg_lefty on ROS domain %d (from ROS_DOMAIN_ID); '
                                 'nearest: cpg_left' % domain), line
        # one of the graph's own nodes is never a misspelling, only not there (yet): it is
        # waited for to the end of --timeout, then exit 4 (discovery can bring one node in
        # seconds after the others)
        line = refused(param('get', 'cpg_right', 'u0', '--timeout', '4'),
                       exit_codes.NOT_CONNECTED)
        assert 'no node /cpg_right answered on ROS domain %d' % domain in line, line
        assert 'g_p' in param('list', 'cpg_left').stdout.split()
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=20)


def test_sigint_stops_the_run_and_every_process(domain):
    # as Ctrl-C would (and also when SIGINT was ignored by whoever started it)
    run = Run(domain, '--duration', '200')
    pids = node_pids(run)
    os.kill(run.proc.pid, signal.SIGINT)
    code, out, err = run.wait(timeout=60)
    assert code == 130, err
    for name, pid in pids.items():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_passive_parameter_file_walks_without_cpg_moments(domain):
    run = Run(domain, '--params', os.path.join(ROOT, 'config', 'passive.yaml'),
              '--duration', '8', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == 0, err
    g = json.loads(out)
    assert len(g['strides']) >= 2
    for st in g['strides']:
        # K_h = 0 on the paper's slope: the passive gait of Sect. 3.1, no hip work at all
        assert st['T'] == pytest.approx(2.4643, rel=1e-3)
        assert st['W'] == 0.0 and st['E_exp'] == 0.0 and st['eta'] is None


@pytest.mark.realtime
def test_realtime_misses_beyond_the_threshold_mark_the_run_not_valid(domain):
    """A CPG stopped for 0.3 s in realtime: its commands are late, the walker holds the
    last one; more misses than max_miss_fraction: exit NOT_VALID, valid false, the strides
    with misses marked, and a WARN while the slack was negative."""
    from cpgwalk_common import exit_codes
    run = Run(domain, '--mode', 'realtime', '--duration', '6', '--set',
              'walker_sim.warmup=1.0')
    pids = node_pids(run)
    run.read_until('stride   1 ')        # walking (a cold start may take many seconds)
    os.kill(pids['cpg_left'], signal.SIGSTOP)
    time.sleep(0.3)             # the fault: 0.3 s without commands (not a wait)
    os.kill(pids['cpg_left'], signal.SIGCONT)
    code, out, err = run.wait(timeout=120)
    assert code == exit_codes.NOT_VALID, (out, err)
    assert 'NOT VALID: ' in out and 'max_miss_fraction = 0.001' in out
    # the stride lines count the misses, and the run says once what a miss means
    assert 'a command held over a period, so that stride is NOT the model' in out
    assert re.search(r'^stride +\d+ .* misses [1-9]\d*$', out, re.M), out
    assert 'diagnostics: monitor: stride' in out      # WARN: misses / negative slack
