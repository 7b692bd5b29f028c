"""Faults survived, each with real processes (issue 11, section 3): a stopped CPG, a rogue
command publisher, the emergency stop and reset, a fall, and a parameter fuzz.

Every test runs on a ROS domain of its own with discovery on localhost and ends every
process it started by its PID (tests/helpers).
"""

import json
import math
import os
import random
import re
import signal
import subprocess
import time

import pytest

from helpers import Probe, Run, SafetyProbe, env_for, installed, pid_of
from cpgwalk_common import exit_codes

pytestmark = [pytest.mark.usefixtures('no_leftover_nodes'), pytest.mark.graph,
              pytest.mark.slow]


def longest_zero_run(states, col):
    """(first, last) period of the longest run of exactly zero applied moment in column
    ``col`` (1: right, 2: left) of the closed loop's states, by period."""
    best, start, prev = (0, -1), None, None
    for k, *m, closed in sorted(set(states)):
        zero = closed and m[col - 1] == 0.0
        if zero and (start is None or k != prev + 1):
            start = k
        elif not zero:
            start = None
        if start is not None and k - start > best[1] - best[0]:
            best = (start, k)
        prev = k
    return best


def left_accepted_again(events):
    """The periods at which the left hip was reported accepted again after a trip."""
    tripped = [int(e['period']) for e in events
               if e['event'] == 'tripped' and e['leg'] == 'left']
    return [int(e['period']) for e in events if e['event'] == 'accepted_again'
            and e['leg'] == 'left' and tripped and int(e['period']) >= min(tripped)]


def realtime_silence(domain, silence, resume):
    """A realtime run in which ``silence(pid_of_cpg_left)`` makes cpg_left send nothing
    for 0.3 s and ``resume(pid)`` ends that; the run's result, the probe's states and
    events, and the left hip's longest zero-torque run."""
    run = Run(domain, '--mode', 'realtime', '--duration', '12', '--set',
              'walker_sim.warmup=1.0', '--set', 'walker_sim.max_miss_fraction=1.0', '--json')
    probe = SafetyProbe(domain)
    try:
        probe.wait_strides(2, timeout=120, run=run)
        pid = pid_of(domain, 'cpg_left')
        n0 = len(probe.events)
        silence(probe, pid)
        time.sleep(0.3)         # the fault: 0.3 s without commands (not a wait)
        resume(probe, pid)
        # The probe's states lag the walker, by seconds on a loaded host (it had period
        # 1725 when the walker reported the hip accepted again at 3294), so its own
        # latest state says nothing of where the walker is. The walker's reports do: wait
        # for the left hip tripped and accepted again, then for the states a second past.
        probe.wait_for(lambda: left_accepted_again(probe.events[n0:]), 60,
                       'no trip and acceptance of the left hip reported')
        probe.spin(0.5)                 # (reports of a trip before the silence, if late)
        probe.wait_state(max(left_accepted_again(probe.events[n0:])) + 1100)
    finally:
        code, out, err = run.wait(timeout=300)
        probe.close()
    # OK, or NOT_VALID when a loaded host made the walker miss most periods: the safety
    # behaviour is what is judged here
    assert code in (exit_codes.OK, exit_codes.NOT_VALID), err
    g = json.loads(out)
    assert g['walks'], g['reason']
    return g, probe, longest_zero_run(probe.states, 2)


def check_silence(probe, first, last):
    """The left hip was at zero torque in the states [first, last] (the state of period k
    carries the moment applied over period k - 1), a silence of 0.1 to 0.3 s (a
    loaded host trips hips for a few ms now and then: those runs are much shorter), tripped
    at its start and accepted again at its end (a Matsuoka moment is itself exactly zero
    while both its neurons are silent, which may lengthen the run on either side), and the
    CPG's moments came back."""
    # (the CPG's commands run N = 50 periods ahead, so the hip has commands for the first
    # 50 ms of the silence; and the timing of signals and services on a loaded host varies)
    assert 100 <= last - first <= 2000, (first, last)
    trip = [e for e in probe.events if e['event'] == 'tripped' and e['leg'] == 'left'
            and first - 1 <= int(e['period']) <= last]
    assert trip, (first, [e for e in probe.events if e['leg'] == 'left'][:20])
    assert any(e['event'] == 'accepted_again' and e['leg'] == 'left'
               and first <= int(e['period']) <= last for e in probe.events)
    back = [s for s in probe.states if last + 1 <= s[0] < last + 1000]
    # two strides after it: a hip stuck at zero gives none; the Matsuoka moment itself is
    # exactly zero for part of each stride (40 % to 70 % of the states were non-zero in runs
    # here, depending on where in the stride the silence ended)
    # (the probe, a Python subscriber in the test's process, loses states on a loaded host:
    # a third of the 1000 was seen in one run; the CPG's moments are what is judged)
    assert len(back) > 200 and sum(s[2] != 0.0 for s in back) > 0.2 * len(back)
    return trip[0]


@pytest.mark.realtime
def test_a_stopped_cpg_trips_its_hip_to_zero_and_the_walker_goes_on_passively(domain):
    # realtime: SIGSTOP of cpg_left for 0.3 s. Its hip must go to zero torque once its last
    # fresh command is cmd_timeout old, the walker goes on, and when the CPG continues it
    # catches up with the samples it missed and its commands are accepted again.
    g, probe, (first, last) = realtime_silence(
        domain, lambda probe, pid: os.kill(pid, signal.SIGSTOP),
        lambda probe, pid: os.kill(pid, signal.SIGCONT))
    trip = check_silence(probe, first, last)
    waited = float(re.search(r'no fresh command for ([0-9.]+) s', trip['message'])[1])
    # the watchdog looks once per period: the trip comes at the first period past the
    # timeout (0.01 s); a walker that is itself descheduled looks a little later (the
    # message rounds to 0.1 ms: a fresh-clone suite had a trip 'for 0.0100 s')
    assert 0.01 <= waited < 0.01 + 0.05, trip
    assert int(g['walker_sim']['trips_left']) >= 1


@pytest.mark.realtime
def test_a_deactivated_cpg_sends_nothing_and_its_hip_is_safe_until_activated(domain):
    # managed lifecycle: deactivate cpg_left through its standard lifecycle service; its
    # hip trips to zero torque; activated again, its commands are accepted again
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    def call(probe, srv, name, req):
        cli = probe.node.create_client(srv, name)
        assert cli.wait_for_service(timeout_sec=10.0), name
        fut = cli.call_async(req)
        probe.ex.spin_until_future_complete(fut, timeout_sec=10.0)
        assert fut.done(), name
        return fut.result()

    def transition(probe, tid):
        r = call(probe, ChangeState, '/cpg_left/change_state',
                 ChangeState.Request(transition=Transition(id=tid)))
        assert r.success

    def deactivate(probe, pid):
        assert call(probe, GetState, '/cpg_left/get_state',
                    GetState.Request()).current_state.label == 'active'
        transition(probe, Transition.TRANSITION_DEACTIVATE)
    g, probe, (first, last) = realtime_silence(
        domain, deactivate,
        lambda probe, pid: transition(probe, Transition.TRANSITION_ACTIVATE))
    check_silence(probe, first, last)


@pytest.mark.realtime
def test_a_rogue_publisher_is_refused_counted_and_the_walker_is_unharmed(domain):
    from cpg_msgs.msg import HipEffortCommand
    from cpgwalk_common.ros.qos import latched_qos
    from cpgwalk_common.stamps import set_stamp
    run = Run(domain, '--mode', 'realtime', '--duration', '12', '--set',
              'walker_sim.warmup=1.0', '--set', 'walker_sim.max_miss_fraction=1.0', '--json')
    probe = SafetyProbe(domain)
    try:
        probe.wait_strides(2, timeout=120, run=run)
        pub = probe.node.create_publisher(HipEffortCommand, '/cpg_left/command',
                                          latched_qos(100))
        k = max(s[0] for s in probe.states)
        bad = [(k + 50, math.nan, k + 50), (k + 51, math.inf, k + 51), (k + 52, 1e9, k + 52),
               (k + 53, 0.01, k + 60),           # stamped for another period
               (k + 10 ** 6, 0.01, k + 10 ** 6),  # for a sample not yet published
               (k + 54, 0.01, k + 54)]           # well formed, but a second publisher
        probe.wait_for(lambda: pub.get_subscription_count() > 0, 10, 'not matched')
        probe.spin(0.2)
        for step, effort, stamp_step in bad * 3:
            m = HipEffortCommand(joint_name='left_hip', step=step, effort=effort,
                                 feedback_step=step - 50)
            set_stamp(m.header.stamp, stamp_step * 1_000_000)
            set_stamp(m.sample_received, time.time_ns())
            set_stamp(m.published, time.time_ns())
            pub.publish(m)
            probe.spin(0.01)
        probe.spin(0.5)
        probe.node.destroy_publisher(pub)
        probe.wait_for(lambda: any(e['event'] == 'accepted_again' and e['leg'] == 'left'
                                   for e in probe.events), 30, 'left never accepted again')
    finally:
        code, out, err = run.wait(timeout=300)
        probe.close()
    assert code == exit_codes.OK, err
    g = json.loads(out)
    assert g['walks'], g['reason']
    w = g['walker_sim']
    assert int(w['refused_non_finite_left']) == 6
    assert int(w['refused_out_of_range_left']) == 3
    assert int(w['refused_wrong_stamp_left']) == 6
    # the rogue's well-formed ones and the real CPG's while the rogue was on the topic
    assert int(w['refused_wrong_publisher_left']) >= 3
    assert int(w['refused_non_finite_right']) == 0 == int(w['refused_wrong_publisher_right'])
    assert any(e['event'] == 'wrong_publisher' for e in probe.events)
    # nothing the rogue sent was applied: every applied moment is a CPG's (finite, small)
    assert all(math.isfinite(s[2]) and abs(s[2]) < 1.0 for s in probe.states)


def test_emergency_stop_latches_zero_torque_and_reset_releases_it(domain):
    run = Run(domain, '--duration', '40', '--set', 'walker_sim.warmup=1.0', '--json')
    probe = SafetyProbe(domain)
    try:
        probe.wait_strides(2, timeout=120, run=run)
        r = probe.trigger('/walker_sim/emergency_stop')
        assert r.success, r.message
        probe.wait_for(lambda: probe.event('emergency_stop'), 30, 'no emergency_stop event')
        k_stop = int(probe.event('emergency_stop')['period'])
        # (not too long: on level ground the passive walker slows down and stops)
        probe.wait_state(k_stop + 200)
        stopped = [s for s in probe.states if s[0] > k_stop]
        assert len(stopped) >= 200
        assert all(s[1] == 0.0 and s[2] == 0.0 for s in stopped), 'torque after the stop'
        r = probe.trigger('/walker_sim/reset')
        assert r.success, r.message
        probe.wait_for(lambda: probe.event('reset'), 30, 'no reset event')
        k_reset = int(probe.event('reset')['period'])
        probe.wait_state(k_reset + 500)
        after = [s for s in probe.states if s[0] > k_reset + 1]
        # the CPGs' moments again (a Matsuoka moment is exactly 0 only while both of its
        # neurons are silent)
        assert sum(s[1] != 0.0 for s in after) > 0.5 * len(after)
        assert sum(s[2] != 0.0 for s in after) > 0.5 * len(after)
        kinds = [e['event'] for e in probe.events]
        assert 'emergency_stop' in kinds and 'reset' in kinds
    finally:
        run.kill()
        probe.close()


def test_a_controlled_stop_brakes_the_swinging_hip_to_rest_within_its_limit(domain):
    # stop category 1: the e-stop in mid-walk brakes each hip by M = c omega (tau = -c
    # omega, within max_effort) until it is at rest, then zero torque; category 0, zero at
    # once, is the test above
    run = Run(domain, '--duration', '40', '--set', 'walker_sim.warmup=1.0', '--set',
              'walker_sim.stop_category=1', '--set', 'walker_sim.brake_gain=0.5', '--json')
    probe = SafetyProbe(domain)
    try:
        probe.wait_strides(2, timeout=120, run=run)
        assert probe.trigger('/walker_sim/emergency_stop').success
        probe.wait_for(lambda: probe.event('emergency_stop'), 30, 'no emergency_stop event')
        k_stop = int(probe.event('emergency_stop')['period'])
        # (each hip ends its own brake; a walker braked on its stance leg may fall)
        probe.wait_for(lambda: probe.event('fall') or (
            probe.event('braked', 'left') and probe.event('braked', 'right')), 60,
            'no braked event for both hips')
        k_end = max(int(e['period']) for e in probe.events if e['event'] == 'braked')
        probe.wait_for(lambda: probe.event('fall') or probe.states[-1][0] >= k_end + 200,
                       60, 'no state after the brakes')
    finally:
        run.kill()
        probe.close()
    om = probe.omegas
    moments = {s[0]: s[1:3] for s in probe.states}
    # the swing leg: the faster one at the stop, in mid-swing
    col = max((0, 1), key=lambda c: abs(om[k_stop][c]))
    leg = ('right', 'left')[col]
    assert abs(om[k_stop][col]) > 0.3, om[k_stop]
    end = int(probe.event('braked', leg)['period'])
    assert 'at rest' in probe.event('braked', leg)['message']
    assert abs(om[end][col]) < 0.05 < abs(om[k_stop][col])
    # (the state of period k carries the moment applied over k - 1, from omega at k - 1)
    braked = [k for k in range(k_stop + 2, end) if k in moments and k - 1 in om]
    assert len(braked) > 20
    for k in braked:
        m, w = moments[k][col], om[k - 1][col]
        assert abs(m) <= 5.0 and m == min(max(0.5 * w, -5.0), 5.0), (k, m, w)
    after = [m[col] for k, m in moments.items() if k > end]
    assert len(after) > 100 and all(m == 0.0 for m in after), 'torque after the brake'


def test_a_slope_the_gait_cannot_take_latches_the_safe_state_and_exits_1(domain):
    run = Run(domain, '--duration', '30', '--set', 'walker_sim.warmup=1.0', '--set',
              'walker_sim.slope=0.15', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == exit_codes.NO_GAIT, err
    g = json.loads(out)
    assert not g['walks'] and g['reason'].startswith('fall'), g['reason']
    assert 'safety supervisor' in g['reason'] and 'hip sank' in g['reason'], g['reason']
    assert any('the walker stopped: fall' in d for d in g['diagnostics'])


# -- the parameter fuzz -----------------------------------------------------------------
FUZZ_VALUES = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0, 1, -1, 2 ** 62, 0.5, -0.5,
               1e-12, 3.0, 100.0, True, False, '', 'zero', 'hold', 'left', 'nan', 'lockstep',
               [1.0, 2.0], [1, 2], ['a'], [True]]


def _start(exe, *args, domain):
    return subprocess.Popen([exe, '--ros-args', *args], env=env_for(domain),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _answer(probe, fut, what):
    # (a node answers once its start-up is done: walker_sim may still be compiling its
    # integrator when its services appear)
    probe.ex.spin_until_future_complete(fut, timeout_sec=60.0)
    assert fut.done(), 'no answer to %s' % (what,)
    return fut.result()


def _fuzz_draws(rng, names, n):
    """n (name, value) draws, in batches of distinct names (a batch is one set_parameters
    request; ROS sets its parameters one by one, each judged alone)."""
    batch, out = [], []
    for _ in range(n):
        pname = rng.choice(names + ['no_such_parameter', 'u0 ', 'max_effort.x'])
        value = rng.choice(FUZZ_VALUES)
        if any(pname == b[0] for b in batch) or len(batch) == 12:
            out.append(batch)
            batch = []
        batch.append((pname, value))
    return out + [batch]


def _fuzz_batch(probe, cli, name, names, batch):
    """One batch: the values before, the set request, the values after; each parameter's
    result judged. Returns the number of parameters answered."""
    from rclpy.parameter import Parameter, parameter_value_to_python
    sent = []
    for pname, value in batch:
        try:
            sent.append((pname, value, Parameter(pname, value=value)))
        except Exception:
            continue        # not a ROS parameter value at all: nothing to send
    if not sent:
        return 0
    known = [pname for pname, _, _ in sent if pname in names]
    before = dict(zip(known, (parameter_value_to_python(v) for v in _answer(
        probe, cli.get_parameters(known), 'get').values))) if known else {}
    res = _answer(probe, cli.set_parameters([prm for _, _, prm in sent]),
                  '%s: %s' % (name, [(p, v) for p, v, _ in sent])).results
    assert len(res) == len(sent)
    after = dict(zip(known, (parameter_value_to_python(v) for v in _answer(
        probe, cli.get_parameters(known), 'get').values))) if known else {}
    for (pname, value, _), r in zip(sent, res):
        if pname not in names:
            assert not r.successful, (name, pname)
        elif r.successful:
            got = after[pname]
            assert got == value or (isinstance(value, int) and got == float(value)), \
                (name, pname, value, got)
        else:
            b, a = before[pname], after[pname]
            assert r.reason, (name, pname, value)
            assert a == b or (a != a and b != b), (name, pname, value, b, a)
    return len(sent)


def test_a_parameter_fuzz_is_answered_and_refusals_change_nothing(domain):
    from rclpy.parameter_client import AsyncParameterClient
    cpg = installed('cpg_controller', 'cpg')
    sim = installed('walker_sim', 'walker_sim')
    procs = {'cpg_left': _start(cpg, '-p', 'leg:=left', '-r', '__node:=cpg_left',
                                domain=domain),
             'cpg_right': _start(cpg, '-p', 'leg:=right', '-r', '__node:=cpg_right',
                                 domain=domain),
             # waits for a graph that never comes, answering its parameter services
             'walker_sim': _start(sim, '-p', 'min_subscribers:=100', '-p',
                                  'connect_timeout:=1000.0', '-p', 'initial_state:=stored',
                                  domain=domain)}
    probe = Probe(domain)
    rng = random.Random(11)
    answered = 0
    try:
        for name in procs:
            cli = AsyncParameterClient(probe.node, name)
            assert cli.wait_for_services(timeout_sec=60.0), name
            names = [n for n in _answer(probe, cli.list_parameters(), 'list').result.names
                     if not n.startswith('qos_') and n != 'use_sim_time']
            for batch in _fuzz_draws(rng, names, 120):
                answered += _fuzz_batch(probe, cli, name, names, batch)
            assert procs[name].poll() is None, '%s died' % name
    finally:
        probe.close()
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    assert answered >= 300
    for name, p in procs.items():
        assert p.returncode in (0, -signal.SIGINT), (name, p.returncode)
