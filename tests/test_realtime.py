"""Realtime deployment: the realtime settings each node applies (or says the host refused),
a CPG that re-synchronises with the walker's period counter, `cpgwalk run --respawn`, the
timing statistics of the realtime benchmark, and `--secure` refused where DDS Security is
missing.

The pure parts run without ROS; the node tests drive a CpgNode in-process (rclpy's
``parameter_overrides`` seam, as test_nodes does); tests marked ``graph`` start real
processes, each on a ROS domain of its own with discovery on localhost, ended by PID.
"""

import errno
import math
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from helpers import CPGWALK, Probe, Run, cli, env_for, installed, node_pids
from cpg_controller.core.cpg_core import CpgStepper
from cpg_controller.core.cpg_params import CpgParams
from cpgwalk_common.realtime_options import (RealtimeOptions, cpu_list_text,
                                                   parse_cpu_list)
from cpgwalk_common import exit_codes
from cpgwalk_common.realtime import RT_CPU_KILL, RT_CPU_LIMIT
from walker_sim.cli.run import deploy, graph_config
from walker_sim.core import loop_timing

# -- the settings, without ROS ----------------------------------------------------------


@pytest.mark.parametrize('text, cpus', [('', ()), ('1', (1,)), (' 0,2 ', (0, 2)),
                                        ('0-3,6', (0, 1, 2, 3, 6)), ('3,1,1', (1, 3))])
def test_cpu_lists_read_as_taskset_writes_them(text, cpus):
    assert parse_cpu_list(text) == cpus


@pytest.mark.parametrize('text', ['x', '1,', '-1', '3-1', '1.5', '0-99999'])
def test_a_bad_cpu_list_is_refused_with_what_is_allowed(text):
    with pytest.raises(ValueError, match='allowed: CPU numbers 0 to'):
        parse_cpu_list(text)


def test_cpu_affinity_takes_an_integer_an_array_or_a_list_text():
    assert cpu_list_text(1) == '1' and cpu_list_text([0, 1]) == '0,1'
    assert cpu_list_text('0-1') == '0-1' and cpu_list_text(True) is True
    assert cpu_list_text('[0, 1]') == '0, 1'                 # as `--set ...=[0, 1]` gives it
    assert RealtimeOptions(cpu_affinity=[1]).cpus == (1,)       # via the schema's convert
    for bad in (dict(rt_priority=100), dict(rt_priority=-1), dict(gc_period=-1.0),
                dict(cpu_affinity='a'), dict(cpu_affinity=True), dict(lock_memory=1)):
        with pytest.raises(ValueError):
            RealtimeOptions(**bad)


def test_cpgwalk_run_checks_the_realtime_settings_of_every_node():
    ok = ['walker_sim.rt_priority=50', 'cpg_left.cpu_affinity=1', 'monitor.gc_period=0',
          'cpg_right.lock_memory=true', 'recorder.rt_priority=1']
    assert graph_config.check_sets(ok) == []
    bad = graph_config.check_sets(['walker_sim.rt_priority=100', 'cpg_left.cpu_affinity=x'])
    assert len(bad) == 2 and 'out of range' in bad[0] and 'allowed: CPU numbers' in bad[1]


class RefusingHost:
    """HostOps that refuse what a host without the rights (or CPUs, memory) refuses."""

    def __init__(self, fifo=None, affinity=None, lock=None, vanish=()):
        self.fifo, self.affinity, self.lock, self.vanish = fifo, affinity, lock, vanish
        self.calls = []

    def thread_ids(self):
        return [10, 11, 12, 13]

    def thread_name(self, tid):
        return {10: 'cpg', 11: 'dds.ev.0', 12: 'dds.shm.7001', 13: 'dds.asyn.0.0'}[tid]

    def _maybe(self, what, tid, err):
        self.calls.append((what, tid))
        if tid in self.vanish:
            raise ProcessLookupError(errno.ESRCH, 'No such process')
        if err is not None:
            raise OSError(err, os.strerror(err))

    def set_fifo(self, tid, priority):
        self._maybe('fifo', tid, self.fifo)

    def set_affinity(self, tid, cpus):
        self._maybe('affinity', tid, self.affinity)

    def limit_rt_cpu(self, soft_s, hard_s):
        self.calls.append(('rttime', soft_s, hard_s))

    def lock_all(self):
        if self.lock is not None:
            raise OSError(self.lock, os.strerror(self.lock))

    def locked_kib(self):
        return 2048


def test_each_refused_setting_is_named_with_the_hosts_reason_and_nothing_raises():
    from cpgwalk_common.realtime import apply_host
    opts = RealtimeOptions(rt_priority=50, lock_memory=True, cpu_affinity='1')
    out = {s.name: s for s in apply_host(opts, RefusingHost(errno.EPERM, errno.EINVAL,
                                                            errno.ENOMEM))}
    assert set(out) == {'rt_priority', 'lock_memory', 'cpu_affinity'}
    assert not any(s.ok for s in out.values())
    assert 'SCHED_FIFO priority 50 refused by the host (EPERM' in out['rt_priority'].detail
    assert 'normal scheduling' in out['rt_priority'].detail
    assert 'CPUs 1 refused by the host (EINVAL' in out['cpu_affinity'].detail
    assert 'mlockall refused by the host (ENOMEM' in out['lock_memory'].detail
    ok = {s.name: s for s in apply_host(opts, RefusingHost(vanish=(11,)))}
    assert all(s.ok for s in ok.values())
    assert 'for 2 threads' in ok['rt_priority'].detail      # a thread that ended: skipped
    # Fast DDS's resend thread stays at normal scheduling (the affinity is every thread's)
    host = RefusingHost()
    apply_host(opts, host)
    assert [c[1] for c in host.calls if c[0] == 'fifo'] == [10, 11, 12]
    assert [c[1] for c in host.calls if c[0] == 'affinity'] == [10, 11, 12, 13]
    assert 'dds.asyn.0.0 kept at normal scheduling' in ok['rt_priority'].detail
    assert apply_host(RealtimeOptions()) == []              # nothing asked, nothing done
    # the bound on a runaway realtime thread comes before the priority, for every thread
    host = RefusingHost()
    s = apply_host(RealtimeOptions(rt_priority=50), host)[0]
    assert host.calls[0] == ('rttime', RT_CPU_LIMIT, RT_CPU_KILL) and host.calls[1][0] == 'fifo'
    assert '%g s at it without blocking ends the node' % RT_CPU_LIMIT in s.detail


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root (or CAP_SYS_NICE)')
def test_a_realtime_thread_that_never_blocks_is_ended_by_the_kernel():
    """What the limit does, in a real process: SCHED_FIFO (priority 1) with
    RLIMIT_RTTIME at 0.2 s, then a loop without a system call: SIGXCPU ends it within
    about that much CPU; the same process that sleeps now and then runs on."""
    import subprocess
    import sys
    code = ('import os, time\n'
            'from cpgwalk_common.realtime import HostOps\n'
            'HostOps().limit_rt_cpu(0.2, 1.0)\n'
            'os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))\n'
            't0 = time.monotonic()\n'
            'while time.monotonic() - t0 < %s:\n'
            '    %s\n')
    spin = subprocess.run([sys.executable, '-c', code % (5.0, 'pass')], timeout=60)
    assert spin.returncode == -signal.SIGXCPU
    sleeps = subprocess.run([sys.executable, '-c', code % (1.0, 'time.sleep(0.001)')],
                            timeout=60)
    assert sleeps.returncode == 0


# -- re-synchronisation: the core and the node ------------------------------------------


def test_a_stepper_restarted_at_period_k_is_a_stepper_started_there():
    p = CpgParams(g_p=19.0)
    sample = (0.1, -0.3)
    started = CpgStepper(p, 1e-3, history=sample)
    moved = CpgStepper(p, 1e-3)
    for j in range(30):                     # it ran for a while, then lost its walker
        moved.step(0.01 * j, 0.0, j)
    pre = moved.restart_at(5000, sample, fresh=True)
    assert [j for j, _ in pre] == list(range(5000, 5050))
    assert [m for _, m in pre] == [m for _, m in started.pre_commands]
    for j in range(100):
        th, om = 0.2 * math.sin(0.05 * j), 0.3 * math.cos(0.05 * j)
        a, b = started.step(th, om, j), moved.step(th, om, 5000 + j)
        assert b == (a[0] + 5000, a[1])
    with pytest.raises(ValueError):
        moved.restart_at(-1, sample)
    with pytest.raises(ValueError):
        moved.restart_at(10, (math.nan, 0.0))


def test_a_cpg_follows_the_walkers_period_counter_after_a_restart_or_lost_samples(ros):
    """A CPG whose first sample is period 5000 (it was restarted while the walker ran)
    starts its delay line there: the commands are those of a CPG started at 5000 with
    that sample as history. A gap longer than the pipeline later re-synchronises again,
    the oscillator's state kept; a short gap is still bridged by holding the sample."""
    from cpg_msgs.msg import HipEffortCommand
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from cpg_controller.nodes.cpg_node import CpgNode
    from cpgwalk_common.ros.qos import latched_qos, sample_qos
    from cpgwalk_common.stamps import set_stamp
    node = ros.add(CpgNode(context=ros.ctx, cli_args=['--ros-args', '-r', '__node:=cpg_left'],
                           parameter_overrides=[Parameter('leg', value='left'),
                                                Parameter('g_p', value=19.0)]))
    got, events = {}, []
    ros.probe.create_subscription(HipEffortCommand, '/cpg_left/command',
                                  lambda m: got.__setitem__(m.step, m.effort),
                                  latched_qos(1000))
    ros.probe.create_subscription(
        DiagnosticArray, '/diagnostics', lambda a: events.extend(
            {v.key: v.value for v in st.values} for st in a.status), 10)
    pub = ros.probe.create_publisher(JointState, '/joint_states', sample_qos(1000))
    ros.spin_until(lambda: len(got) == 50 and pub.get_subscription_count() > 0)

    def send(k):
        th, om = 0.1 * math.sin(0.01 * k), 0.2 * math.cos(0.01 * k)
        m = JointState(name=['left_hip'], position=[th], velocity=[om])
        set_stamp(m.header.stamp, k * 1_000_000)
        pub.publish(m)
        return th, om

    s0 = send(5000)
    ros.spin_until(lambda: 5050 in got and any(e.get('event') == 'resync' for e in events))
    ref = CpgStepper(CpgParams(g_p=19.0), 1e-3, history=s0)
    assert [got[5000 + j] for j in range(50)] == [m for _, m in ref.pre_commands]
    assert got[5050] == ref.step(*s0, 0)[1]
    first = [e for e in events if e.get('event') == 'resync'][0]
    assert first['period'] == '5000' and first['fresh'] == 'true'
    for k in range(5001, 5011):
        ref.step(*send(k), k - 5000)
    ros.spin_until(lambda: 5060 in got)
    # more than N = 50 samples lost: re-synchronised at 6000, the oscillator's state kept
    s1 = send(6000)
    ros.spin_until(lambda: 6050 in got)
    pre = ref.restart_at(6000, s1)
    assert [got[j] for j, _ in pre] == [m for _, m in pre]
    assert got[6050] == ref.step(*s1, 6000)[1]
    second = [e for e in events if e.get('event') == 'resync'][-1]
    assert second['period'] == '6000' and second['fresh'] == 'false'
    assert second['samples_lost'] == '989'
    # a short gap (3 samples) is held as before, without a re-sync
    n_events = len(events)
    s2 = send(6004)
    ros.spin_until(lambda: 6054 in got)
    for j in range(6001, 6004):
        ref.step(*ref.prev, j)
    assert got[6054] == ref.step(*s2, 6004)[1]
    ros.ex.spin_once(timeout_sec=0.2)
    assert not any(e.get('event') == 'resync' for e in events[n_events:])


# -- the benchmark's statistics ---------------------------------------------------------


def test_latency_summary_counts_late_and_too_late_as_ros2_performance_does():
    h = 1e-3
    v = np.concatenate([np.full(980, 0.1e-3), np.full(18, 0.5e-3), [2e-3, np.nan, 3e-3]])
    s = loop_timing.summary(v, h)
    assert s['n'] == 1000 and s['max'] == 3e-3
    assert s['late'] == 20 and s['too_late'] == 2           # > 0.2 ms, > 1 ms
    assert s['p50'] == pytest.approx(0.1e-3) and s['p99'] == pytest.approx(0.5e-3)
    # the same data as a 1 us histogram (cyclictest -h): the same figures, to one bin
    us = np.round(v[np.isfinite(v)] * 1e6).astype(int)
    counts = np.bincount(us[us < 2500], minlength=2500)
    hs = loop_timing.histogram_summary(counts, 1e-6, int(np.sum(us >= 2500)), 3e-3, h)
    assert (hs['n'], hs['late'], hs['too_late'], hs['max']) == (1000, 20, 2, 3e-3)
    assert abs(hs['p99'] - s['p99']) <= 1.01e-6 and abs(hs['p50'] - s['p50']) <= 1.01e-6


def test_the_loop_timing_record_keeps_each_period_and_counts_the_rest(tmp_path):
    from walker_sim.core.command_buffer import Applied, Latency, NO_LATENCY
    t = loop_timing.LoopTiming(3)
    fresh = Applied(1.0, 0, Latency(1e-4, 2e-4, 5e-4), True)
    held = Applied(1.0, 0, NO_LATENCY, False)
    t.applied(0, fresh, fresh)
    t.applied(1, held, fresh)
    t.wake(1, 3e-5)
    t.applied(7, fresh, fresh)                               # beyond the capacity
    t.save(str(tmp_path / 't.npz'), control_period=1e-3)
    with np.load(str(tmp_path / 't.npz')) as z:
        assert z['fresh'].tolist() == [[1, 1], [0, 1]] and int(z['dropped']) == 1
        assert z['round_trip_left'][1] == np.float32(5e-4) and np.isnan(z['state_right'][1])
        assert z['wake'][1] == np.float32(3e-5) and float(z['control_period']) == 1e-3


# -- cpgwalk run: the options -----------------------------------------------------------


def test_realtime_options_go_to_the_loop_nodes_before_the_users_set():
    from walker_sim.cli.run import plan as orc
    from walker_sim.cli.main import build_parser
    args = build_parser().parse_args(['run', '--mode', 'realtime', '--rt-priority', '40',
                                      '--lock-memory', '--cpu-affinity', '1', '--set',
                                      'cpg_left.rt_priority=45', '--respawn'])
    plan = orc.build_plan(args, environ={}, find_domain=lambda: 150)
    for n in deploy.LOOP_NODES:
        a = plan.sets[n]
        assert ['-p', 'rt_priority:=40', '-p', 'lock_memory:=true', '-p',
                'cpu_affinity:=1'] == a[a.index('rt_priority:=40') - 1:][:6]
    assert plan.sets['cpg_left'][-1] == 'rt_priority:=45'     # the user's --set wins
    assert 'rt_priority:=40' not in plan.sets['monitor'] and plan.respawn


def _plan(*argv):
    from walker_sim.cli.run import plan as orc
    from walker_sim.cli.main import build_parser
    return orc.build_plan(build_parser().parse_args(['run'] + list(argv)), environ={},
                          find_domain=lambda: 150)


@pytest.mark.parametrize('argv, want', [
    (['--mode', 'realtime'], ['-p', 'rt_priority:=50', '-p', 'lock_memory:=true']),
    (['--mode', 'realtime', '--rt-priority', '30'],
     ['-p', 'rt_priority:=30', '-p', 'lock_memory:=true']),
    (['--mode', 'realtime', '--no-lock-memory'], ['-p', 'rt_priority:=50']),
    (['--mode', 'realtime', '--rt-priority', '0'], []),         # opts out of both
    (['--mode', 'realtime', '--rt-priority', '0', '--lock-memory'],
     ['-p', 'lock_memory:=true']),
    ([], []), (['--lock-memory'], ['-p', 'lock_memory:=true'])])   # lockstep: as before
def test_realtime_mode_asks_for_sched_fifo_50_and_locked_memory_by_default(argv, want):
    plan = _plan(*argv)
    for n in deploy.LOOP_NODES:
        assert [a for a in plan.sets.get(n, []) if 'rt_priority' in a or 'lock_memory' in a
                ] == want[1::2], (argv, n)
    assert not any('rt_priority' in a for a in plan.sets.get('monitor', []))
    assert plan.rt_priority == (0 if not want or 'rt_priority' not in want[1] else
                                int(want[1].split('=')[1]))


def test_the_priority_a_process_runs_at_is_read_from_the_kernel():
    assert deploy.sched_priority(os.getpid()) == os.sched_getparam(0).sched_priority == 0
    child = subprocess.Popen(['sleep', '30'])
    try:
        try:
            os.sched_setscheduler(child.pid, os.SCHED_FIFO, os.sched_param(3))
        except PermissionError:
            pytest.skip('SCHED_FIFO needs root or CAP_SYS_NICE here')
        assert deploy.sched_priority(child.pid) == 3
    finally:
        child.kill()
        child.wait()
    assert deploy.sched_priority(child.pid) is None          # gone: not known


def test_the_summary_says_at_which_priority_each_loop_node_ran():
    from types import SimpleNamespace
    from walker_sim.cli.run import report
    plan = _plan('--mode', 'realtime')
    refusal = ('refused: SCHED_FIFO priority 50 refused by the host (EPERM: Operation not '
               'permitted); normal scheduling')
    watcher = SimpleNamespace(events=[(0.0, 'cpg_right', {'event': 'realtime_refused',
                                                          'rt_priority': refusal})])
    outcome = SimpleNamespace(rt_priority={'walker_sim': 50, 'cpg_left': 50,
                                           'cpg_right': 0})
    got = report.priority_report(plan, outcome, watcher)
    assert got['rt_priority'] == outcome.rt_priority and got['rt_priority_asked'] == 50
    assert got['rt_priority_refused'] == {'cpg_right': refusal.split(': ', 1)[1]}
    line = report.priority_line(got)
    assert line.startswith('scheduling (asked: SCHED_FIFO 50): walker_sim SCHED_FIFO 50')
    assert 'cpg_right normal scheduling (refused: SCHED_FIFO priority 50 refused by the ' \
           'host (EPERM' in line


def test_a_realtime_priority_in_lockstep_is_refused(capsys):
    code, out, err = cli(capsys, 'run', '--rt-priority', '50', '--duration', '1')
    assert code == exit_codes.BAD_ARGUMENTS and 'with --mode lockstep is not allowed' in err
    code, out, err = cli(capsys, 'run', '--rt-priority', '100')
    assert code == exit_codes.BAD_ARGUMENTS and 'integer from 0 (off) to 99' in err


@pytest.mark.skipif(os.path.isdir(deploy.SYSTEM_ROS),
                    reason='a ROS 2 Jazzy is installed here: --secure may run')
def test_secure_is_refused_clearly_where_dds_security_is_missing(capsys, tmp_path):
    (tmp_path / 'enclaves').mkdir()
    code, out, err = cli(capsys, 'run', '--secure', str(tmp_path), '--duration', '1')
    assert code == exit_codes.BAD_ARGUMENTS
    assert 'PyPI ROS 2 wheels is built without the security plugins' in err
    assert out == '' and err.count('\n') == 1       # one line; nothing was started


def test_secure_needs_a_keystore_where_it_could_run(tmp_path):
    args = type('A', (), {'secure': str(tmp_path)})()
    with pytest.raises(ValueError, match='is not an SROS2 keystore'):
        deploy.secure_env(args, {}, have_system_ros=True)
    (tmp_path / 'enclaves').mkdir()
    env = deploy.secure_env(args, {}, have_system_ros=True)
    assert env == {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
                   'ROS_SECURITY_KEYSTORE': str(tmp_path)}


# -- real processes ---------------------------------------------------------------------


def _threads(pid):
    return sorted(int(t) for t in os.listdir('/proc/%d/task' % pid))


def _comm(pid, tid):
    with open('/proc/%d/task/%d/comm' % (pid, tid)) as fh:
        return fh.read().strip()


def _chrt(tid):
    """(policy, priority) as `chrt -p` reports them (os.sched_* where chrt is missing)."""
    try:
        out = subprocess.run(['chrt', '-p', str(tid)], capture_output=True, text=True,
                             timeout=5).stdout
        pol = re.search(r'policy: (\w+)', out).group(1)
        prio = int(re.search(r'priority: (\d+)', out).group(1))
        return pol, prio
    except (OSError, AttributeError):
        names = {os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_OTHER: 'SCHED_OTHER'}
        return names.get(os.sched_getscheduler(tid), '?'), os.sched_getparam(tid).sched_priority


def _start_cpg(domain, log, *params):
    cmd = [installed('cpg_controller', 'cpg'), '--ros-args', '-r', '__node:=cpg_left']
    for p in params:
        cmd += ['-p', p]
    fh = open(log, 'wb')
    return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                            env=env_for(domain), start_new_session=True), fh


def _wait_log(path, text, timeout=60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        with open(path, errors='replace') as fh:
            body = fh.read()
        if text in body:
            return body
        time.sleep(0.2)
    raise AssertionError('%r not in %s:\n%s' % (text, path, body[-3000:]))


def _stop(proc, fh):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    fh.close()


@pytest.mark.graph
def test_a_node_runs_its_threads_at_the_fifo_priority_and_cpus_it_was_given(tmp_path,
                                                                             domain):
    log = str(tmp_path / 'cpg.log')
    proc, fh = _start_cpg(domain, log, 'rt_priority:=7', 'cpu_affinity:=[0]',
                          'lock_memory:=true')
    try:
        body = _wait_log(log, 'realtime: gc_period')
        assert 'realtime: rt_priority: SCHED_FIFO priority 7 for' in body
        tids = _threads(proc.pid)
        assert len(tids) > 5                     # the loop thread and the middleware's
        names = {tid: _comm(proc.pid, tid) for tid in tids}
        resends = [tid for tid in tids if names[tid].startswith('dds.asyn')]
        assert len(resends) == 1, names          # Fast DDS's flow-controller sender
        assert 'dds.asyn.0.0 kept at normal scheduling' in body
        for tid in tids:
            want = ('SCHED_OTHER', 0) if tid in resends else ('SCHED_FIFO', 7)
            assert _chrt(tid) == want, (tid, names[tid])
            assert os.sched_getaffinity(tid) == {0}
        with open('/proc/%d/status' % proc.pid) as st:
            locked = int(re.search(r'VmLck:\s+(\d+)', st.read()).group(1))
        assert locked > 10000                    # kB
        assert proc.poll() is None
    finally:
        _stop(proc, fh)


@pytest.mark.graph
def test_a_setting_the_host_refuses_is_logged_and_reported_and_the_node_goes_on(tmp_path,
                                                                                domain):
    from diagnostic_msgs.msg import DiagnosticArray
    probe = Probe(domain)
    seen = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics',
                                   lambda a: seen.extend(a.status), 10)
    log = str(tmp_path / 'cpg.log')
    cpus = os.cpu_count()
    proc, fh = _start_cpg(domain, log, 'cpu_affinity:=%d' % (cpus + 100),
                          'rt_priority:=3')
    try:
        body = _wait_log(log, 'realtime: cpu_affinity')
        assert 'CPUs %d refused by the host (EINVAL' % (cpus + 100) in body
        assert 'realtime: rt_priority: SCHED_FIFO priority 3' in body      # the rest: applied
        t0 = time.monotonic()
        while not any('refused by the host' in s.message for s in seen):
            assert time.monotonic() - t0 < 30, 'no report on /diagnostics'
            probe.spin(0.1)
        st = [s for s in seen if 'refused by the host' in s.message][0]
        from walker_sim.cli.run.watcher import level_of
        assert st.name == 'cpg_left' and level_of(st) == 1                   # WARN
        assert proc.poll() is None and _chrt(proc.pid) == ('SCHED_FIFO', 3)
    finally:
        _stop(proc, fh)
        probe.close()


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.realtime
def test_a_killed_cpg_is_respawned_the_outage_reported_and_the_walker_uses_it_again(domain):
    """SIGKILL of cpg_left in a realtime run with --respawn: the run restarts it, the new
    process re-synchronises with the walker's period counter, the outage is reported,
    and the walker applies fresh commands again (or, if the gait is lost meanwhile, the
    run says the walker fell: exit 1 with its reason)."""
    run = Run(domain, '--mode', 'realtime', '--duration', '30', '--respawn',
              '--set', 'walker_sim.warmup=2.0', '--rt-priority', '20')
    try:
        pids = node_pids(run)
        lines = []
        t0 = time.monotonic()
        while not any(ln.startswith('stride   3 ') for ln in lines):
            ln = run.proc.stdout.readline()
            assert ln and time.monotonic() - t0 < 120, ''.join(lines)
            lines.append(ln)
        os.kill(pids['cpg_left'], signal.SIGKILL)
        code, out, err = run.wait(300)
    finally:
        run.kill()
    out = ''.join(lines) + out
    assert re.search(r'node cpg_left killed by SIGKILL at [\d.]+ s: restarted', out), out
    m = re.search(r'outage: cpg_left died at ([\d.]+) s \(killed by SIGKILL\), restarted at '
                  r'[\d.]+ s, back at ([\d.]+) s \(re-synchronised at period (\d+)\): '
                  r'([\d.]+) s without it', out)
    if code == exit_codes.NO_GAIT:
        assert 'the walker stopped: ' in out, out
        return
    assert code in (exit_codes.OK, exit_codes.NOT_VALID), (code, out[-3000:], err[-3000:])
    assert m, out[-3000:]
    died, back, period, seconds = (float(m.group(1)), float(m.group(2)), int(m.group(3)),
                                   float(m.group(4)))
    assert back > died and seconds == pytest.approx(back - died, abs=0.02)
    strides = [ln for ln in out.splitlines() if ln.startswith('stride ')]
    t_end = [float(re.search(r't=\s*([\d.]+) s', s).group(1)) for s in strides]
    after = [s for s, t in zip(strides, t_end) if t > period * 1e-3 + 1.0]
    assert after, 'no stride after the re-sync'
    assert all(re.search(r'misses (\d+)', s).group(1) == '0' for s in after[-3:]), after


def test_the_wakeup_probe_measures_each_absolute_sleep():
    from walker_sim.bench import wakeup_probe
    t0 = time.monotonic()
    lat = wakeup_probe.measure(1e-3, 0.05)
    assert lat.shape == (50,) and np.all(np.isfinite(lat)) and np.all(lat >= 0.0)
    assert time.monotonic() - t0 >= 0.05 - 1e-3        # it slept to each absolute time


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.realtime
def test_bench_realtime_prints_the_graph_beside_the_host(tmp_path):
    r = subprocess.run([CPGWALK, 'bench', 'realtime',
                        '--duration', '3', '--warmup', '0.5', '--rt-priority', '10',
                        '--host-tool', 'probe', '--keep', str(tmp_path), '--json'],
                       capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stderr[-3000:]
    import json
    res = json.loads(r.stdout)
    assert res['host_tool'].startswith('wakeup_probe') and res['host']['n'] > 1000
    g = res['graph']
    assert g['periods'] == 3000 and g['round_trip']['n'] + g['deadline_misses'] >= 5900
    for key in ('wake', 'round_trip', 'sample_to_command', 'command_to_walker'):
        s = g[key]
        assert s['p50'] <= s['p99'] <= s['p99.9'] <= s['max'] and s['too_late'] <= s['late']
    assert set(res['goals']) == {'no_deadline_miss', 'round_trip_p99_le_1ms',
                                 'round_trip_max_within_2ms_of_host_max'}
    from walker_sim.bench import realtime as bench_realtime
    text = bench_realtime.table(res)
    assert 'host wake-up: probe' in text and 'round trip' in text and 'goals:' in text
