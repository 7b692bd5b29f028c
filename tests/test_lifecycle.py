"""walker_sim as a managed node, in-process (each test a Context of its own, as in
test_nodes.py): what configure, activate, deactivate, cleanup and shutdown do, driven
through the standard lifecycle services; then `cpgwalk run --lifecycle` driving a real
graph (marked graph)."""

import json

import pytest

from helpers.graph import assert_lockstep_held_nothing_closed_loop

from cpgwalk_common import exit_codes
from cpgwalk_common.ros.qos import latched_qos

rclpy = pytest.importorskip('rclpy')
from rclpy.parameter import Parameter  # noqa: E402


def managed_walker(ros, **extra):
    from walker_sim.nodes.walker_sim_node import WalkerSimNode
    params = dict(initial_state='stored', warmup=0.0, stale_timeout=0.2, marker_period=0.0,
                  command_publisher='', autostart=False)
    params.update(extra)
    return ros.add(WalkerSimNode(context=ros.ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))


def call(ros, srv, name, req):
    cli = ros.probe.create_client(srv, name)
    assert cli.wait_for_service(timeout_sec=10.0), name
    fut = cli.call_async(req)
    ros.spin_until(fut.done, timeout=60.0)
    return fut.result()


def state(ros):
    from lifecycle_msgs.srv import GetState
    return call(ros, GetState, '/walker_sim/get_state', GetState.Request()).current_state.label


def change(ros, tid):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    return call(ros, ChangeState, '/walker_sim/change_state',
                ChangeState.Request(transition=Transition(id=tid))).success


def test_managed_walker_configures_activates_deactivates_and_cleans_up(ros):
    from cpg_msgs.msg import HipEffortCommand
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.msg import Transition
    from cpgwalk_common.stamps import set_stamp
    node = managed_walker(ros)
    # unconfigured: parameters declared (and settable), nothing built, no topics
    assert state(ros) == 'unconfigured'
    assert node.walker is None and node.guard is None and not node.active
    assert ros.probe.count_subscribers('/cpg_left/command') == 0
    assert ros.probe.count_publishers('/joint_states') == 0
    r = node.set_parameters([Parameter('slope', value=0.001)])[0]
    assert r.successful
    r = node.set_parameters([Parameter('max_effort', value=-1.0)])[0]
    assert not r.successful and node.safety_params.max_effort > 0
    # a transition not allowed from here is refused, and the node goes on serving (rclpy
    # alone would raise out of the service callback and end the node's spin)
    assert not change(ros, Transition.TRANSITION_ACTIVATE)
    assert state(ros) == 'unconfigured'
    # configure: the model (with the slope set while unconfigured) and the topics
    assert change(ros, Transition.TRANSITION_CONFIGURE)
    assert state(ros) == 'inactive' and not node.active
    assert node.walker.params.slope == 0.001
    ros.spin_until(lambda: ros.probe.count_publishers('/joint_states') == 1
                   and ros.probe.count_subscribers('/cpg_left/command') == 1)
    events = []
    ros.probe.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda a: events.extend({v.key: v.value for v in s.values}.get('event')
                                for s in a.status), 100)
    pubs = {leg: ros.probe.create_publisher(HipEffortCommand, '/cpg_%s/command' % leg,
                                            latched_qos(1000)) for leg in ('right', 'left')}
    ros.spin_until(lambda: all(s.get_publisher_count() > 0 for s in node.subs)
                   and node.pub_diag.get_subscription_count() > 0)

    def send(k, m_r, m_l):
        for leg, m in (('right', m_r), ('left', m_l)):
            c = HipEffortCommand(joint_name='%s_hip' % leg, step=k, effort=m)
            set_stamp(c.header.stamp, k * 1_000_000)
            pubs[leg].publish(c)
        ros.spin_until(lambda: node.commands.have(k))

    assert change(ros, Transition.TRANSITION_ACTIVATE)
    assert state(ros) == 'active' and node.active
    send(0, 0.1, -0.2)
    assert node.acquire(ros.ex, 0) == (0.1, -0.2)
    assert node.advance(0.1, -0.2) is None
    # inactive: the safe state; the period's commands are dropped, not applied, and it
    # neither waits for them (lockstep) nor counts a deadline miss
    assert change(ros, Transition.TRANSITION_DEACTIVATE)
    assert state(ros) == 'inactive' and not node.active
    send(1, 0.3, 0.3)
    misses = node.commands.misses
    assert node.acquire(ros.ex, 1) == (0.0, 0.0)
    assert node.guard.applied == {'right': 0.0, 'left': 0.0}
    assert not node.commands.queued('right', 1) and node.commands.misses == misses
    assert node.advance(0.0, 0.0) is None
    assert node.acquire(ros.ex, 2) == (0.0, 0.0)        # nothing sent: no wait either
    assert node.commands.misses == misses
    assert node.advance(0.0, 0.0) is None
    # active again: the commands are applied again
    assert change(ros, Transition.TRANSITION_ACTIVATE)
    send(3, 0.05, 0.04)
    assert node.acquire(ros.ex, 3) == (0.05, 0.04)
    ros.spin_until(lambda: 'inactive' in events and 'active' in events)
    # cleanup from inactive (the loop has not run): topics and model gone, and a new
    # configure builds them again
    assert change(ros, Transition.TRANSITION_DEACTIVATE)
    assert change(ros, Transition.TRANSITION_CLEANUP)
    assert state(ros) == 'unconfigured' and node.walker is None
    ros.spin_until(lambda: ros.probe.count_publishers('/joint_states') == 0)
    assert change(ros, Transition.TRANSITION_CONFIGURE)
    assert node.walker.k == 0
    ros.spin_until(lambda: ros.probe.count_publishers('/joint_states') == 1)


def test_cleanup_is_refused_while_the_loop_runs_and_shutdown_ends_the_run(ros):
    from lifecycle_msgs.msg import Transition
    node = managed_walker(ros, control='none', min_subscribers=0, duration=0.0)
    assert change(ros, Transition.TRANSITION_CONFIGURE)
    node.looping = True                 # as run() sets it when the loop starts
    assert not change(ros, Transition.TRANSITION_CLEANUP)
    assert state(ros) == 'inactive' and node.walker is not None
    node.looping = False
    # a shut down node's run ends at once: before activation, without a loop
    assert change(ros, Transition.TRANSITION_INACTIVE_SHUTDOWN)
    assert state(ros) == 'finalized'
    assert node.run(ros.ex) == exit_codes.OK and node.walker.k == 0


def test_shutdown_while_walking_ends_the_run_with_its_report(ros):
    # passive walking, no duration: the run goes until the lifecycle shutdown comes
    # (realtime, ten times faster than real time: the loop serves callbacks every period)
    from lifecycle_msgs.msg import Transition
    node = managed_walker(ros, control='none', min_subscribers=0, duration=0.0,
                          slope=2.6e-3, mode='realtime', speed_factor=10.0)
    assert change(ros, Transition.TRANSITION_CONFIGURE)
    assert change(ros, Transition.TRANSITION_ACTIVATE)
    # the shutdown request comes while the loop runs: from a timer inside its waits
    timer = ros.probe.create_timer(1.0, lambda: node.trigger_shutdown())
    code = node.run(ros.ex)
    timer.cancel()
    assert code == exit_codes.OK and node.stop_requested and not node.active
    assert node.walker.k > 10


def test_a_failed_configure_leaves_it_unconfigured_and_autostart_raises(ros, monkeypatch):
    from lifecycle_msgs.msg import Transition
    from walker_sim.nodes.walker_sim_node import WalkerSimNode

    def no_gait(self):
        raise ValueError('no passive gait for these parameters')
    monkeypatch.setattr(WalkerSimNode, '_initial_state', no_gait)
    node = managed_walker(ros)
    assert not change(ros, Transition.TRANSITION_CONFIGURE)
    assert state(ros) == 'unconfigured' and node.walker is None
    assert 'no passive gait' in str(node.configure_error)
    assert ros.probe.count_publishers('/joint_states') == 0
    # the manager of `cpgwalk run --lifecycle` stops at the first transition that fails
    from walker_sim.cli.run.lifecycle_manager import LifecycleManager, TransitionFailed
    mgr = LifecycleManager(ros.probe, lambda t: ros.ex.spin_once(timeout_sec=t), 60.0)
    with pytest.raises(TransitionFailed, match='configure of walker_sim failed: the node '
                       'refused it [(]now unconfigured[)]'):
        mgr.up()
    assert [(s.node, s.transition, s.ok) for s in mgr.steps] == [
        ('walker_sim', 'configure', False)]
    with pytest.raises(ValueError, match='no passive gait'):
        managed_walker(ros, autostart=True)


def test_lifecycle_and_respawn_together_are_refused_before_anything_starts():
    from walker_sim.cli.run import plan as orc
    from walker_sim.cli.main import build_parser
    args = build_parser().parse_args(['run', '--lifecycle', '--respawn'])
    with pytest.raises(orc.PlanError, match='--lifecycle and --respawn together'):
        orc.build_plan(args, environ={'ROS_DOMAIN_ID': '7'})
    plan = orc.build_plan(build_parser().parse_args(['run', '--lifecycle']),
                          environ={'ROS_DOMAIN_ID': '7'})
    assert plan.lifecycle
    for n in ('walker_sim', 'cpg_left', 'cpg_right'):
        assert plan.sets[n][:2] == ['-p', 'autostart:=false'], n
    assert 'autostart:=false' not in plan.sets['monitor']


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.parametrize('layout', [[], ['--composed']], ids=['separate', 'composed'])
def test_cpgwalk_run_lifecycle_walks_with_the_walker_active_and_deactivates_at_the_end(
        offline_closed_loop, domain, layout):
    from helpers import Probe, Run
    from walker_sim.cli.run.lifecycle_manager import GOAL, UP, LifecycleManager
    run = Run(domain, '--lifecycle', *layout, '--duration', '4', '--set',
              'walker_sim.warmup=3.0', '--json')
    probe = Probe(domain)
    try:
        probe.wait_strides(2, timeout=300, run=run)
        mgr = LifecycleManager(probe.node, lambda t: probe.ex.spin_once(timeout_sec=t),
                               20.0)
        assert mgr.get_state('walker_sim') == 'active'
        assert mgr.get_state('cpg_left') == 'active'
        assert mgr.get_state('cpg_right') == 'active'
    finally:
        code, out, err = run.wait(timeout=400)
        probe.close()
    assert code == exit_codes.OK, err
    res = json.loads(out)
    # driven through its lifecycle, the graph still equals the offline loop bit for bit
    offline = offline_closed_loop('--duration', '4', '--warmup', '3')['strides']
    assert_lockstep_held_nothing_closed_loop(res, warmup=3.0)
    assert len(res['strides']) == len(offline) >= 6
    for a, b in zip(res['strides'], offline):
        assert a['index'] == b['index']
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
            assert a[key] == pytest.approx(b[key], rel=1e-12, abs=0.0), key
    steps = [(s['node'], s['transition'], s['state'], s['ok']) for s in res['lifecycle']]
    assert steps[:6] == [(n, t, GOAL[t], True) for n, t in UP]
    if layout:
        # composed: the CPGs live in walker_sim's process and end with it
        assert steps[6:] == []
        return
    # walker_sim had finished (exited) by then: the CPGs are deactivated
    assert steps[6:] == [('cpg_left', 'deactivate', 'inactive', True),
                         ('cpg_right', 'deactivate', 'inactive', True)]


@pytest.mark.graph
def test_a_failed_transition_ends_the_run_with_exit_code_6_and_the_reason(domain):
    # walker_sim told to start by itself (its --set wins over --lifecycle's autostart:=false)
    # is already active when the manager asks it to configure: rclpy refuses that
    # transition, and the run ends there, its nodes deactivated and stopped
    from helpers import Run
    run = Run(domain, '--lifecycle', '--set', 'walker_sim.autostart=true', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == exit_codes.TRANSITION_FAILED == 6, err
    assert ('cpgwalk: error: lifecycle transition configure of walker_sim failed: the node '
            'refused it (now active)') in err
    res = json.loads(out)
    assert not res['walks'] and res['strides'] == []
    steps = [(s['node'], s['transition'], s['ok']) for s in res['lifecycle']]
    # nothing else was touched; on the way out the active walker_sim was deactivated
    assert steps == [('walker_sim', 'configure', False), ('walker_sim', 'deactivate', True)]


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.realtime
def test_walker_sim_deactivated_while_walking_applies_no_torque_until_activated(domain):
    # realtime: walker_sim deactivated for about 0.3 s through its lifecycle service; both
    # hips get exactly zero from the period after its 'inactive' event until 'active',
    # the walker goes on (passively), and the CPGs' moments are applied again after
    from helpers import Run, SafetyProbe
    from walker_sim.cli.run.lifecycle_manager import LifecycleManager
    run = Run(domain, '--mode', 'realtime', '--duration', '12', '--set',
              'walker_sim.warmup=1.0', '--set', 'walker_sim.max_miss_fraction=1.0', '--json')
    probe = SafetyProbe(domain)
    try:
        probe.wait_strides(2, timeout=120, run=run)
        # the strides are latched (a late reader gets them at once) but /walker/state is
        # not: on a loaded host the probe's state reader matched when the walker was
        # already past period 2400 (175 of the 500 states before the deactivation were
        # seen). Judged below are the 500 before it: wait until the probe has them.
        probe.wait_for(lambda: probe.states and probe.states[-1][0] - probe.states[0][0]
                       >= 600, 60, 'the probe saw fewer than 600 periods of /walker/state')
        mgr = LifecycleManager(probe.node, lambda t: probe.ex.spin_once(timeout_sec=t),
                               20.0)
        assert mgr.transition('walker_sim', 'deactivate').state == 'inactive'
        probe.spin(0.3)
        assert mgr.transition('walker_sim', 'activate').state == 'active'
        probe.spin(0.5)
        probe.wait_state(max(s[0] for s in probe.states) + 1500)
    finally:
        code, out, err = run.wait(timeout=300)
        probe.close()
    # OK, or NOT_VALID on a loaded host (deadline misses): the torque is what is judged
    assert code in (exit_codes.OK, exit_codes.NOT_VALID), err
    assert json.loads(out)['walks']
    off = [int(e['period']) for e in probe.events if e['event'] == 'inactive']
    assert len(off) == 1, probe.events
    on = [int(e['period']) for e in probe.events if e['event'] == 'active'
          and int(e['period']) > off[0]]
    assert len(on) == 1, probe.events
    # the state of period k carries the moment applied over period k - 1
    during = [s for s in probe.states if off[0] + 2 <= s[0] <= on[0]]
    assert len(during) > 100 and all(s[1] == 0.0 and s[2] == 0.0 for s in during), (
        off, on, len(probe.states), probe.states[0][0], probe.states[-1][0])
    before = [s for s in probe.states if off[0] - 500 <= s[0] < off[0]]
    after = [s for s in probe.states if on[0] + 2 <= s[0] < on[0] + 1000]
    for states in (before, after):
        assert len(states) > 300
        assert sum(s[1] != 0.0 and s[2] != 0.0 for s in states) > 0.5 * len(states)


def test_a_disturbance_is_taken_only_while_walker_sim_is_active(ros):
    """~/disturb refuses while unconfigured, inactive (configured, deactivated) and takes
    a request once active; the start-time disturbance parameters are read-only."""
    from cpg_msgs.srv import Disturb
    from lifecycle_msgs.msg import Transition
    node = managed_walker(ros, push=1.0, push_at_stride=3)
    req = Disturb.Request(kind='step', magnitude=-0.002, duration=0.1, phase=0.0,
                          at_stride=0)

    def disturb():
        return call(ros, Disturb, '/walker_sim/disturb', req)
    res = disturb()
    assert not res.accepted and 'walker_sim is unconfigured' in res.reason, res.reason
    assert change(ros, Transition.TRANSITION_CONFIGURE)
    res = disturb()
    assert not res.accepted and 'walker_sim is inactive' in res.reason, res.reason
    assert node.driver.disturber.sched.dist.step == 0.0      # nothing changed
    assert node.driver.disturber.sched.dist.push == 1.0      # the parameter's push
    assert change(ros, Transition.TRANSITION_ACTIVATE)
    res = disturb()
    assert res.accepted and res.stride == 0, res.reason
    assert node.driver.disturber.sched.dist.step == -0.002
    assert change(ros, Transition.TRANSITION_DEACTIVATE)
    res = disturb()
    assert not res.accepted and 'inactive' in res.reason
    r = node.set_parameters([Parameter('rough_sigma', value=0.01)])[0]
    assert not r.successful and 'read-only' in r.reason.lower()
