"""The ROS adapters in-process: each node class in a Context of its own (the ``ros``
fixture of conftest), with injected
parameters (rclpy's ``parameter_overrides`` seam), a probe node beside it, and its
callbacks driven over the real rmw transport inside one process. Milliseconds per test
instead of a graph of processes; the multi-process tests are in test_graph.py."""

import math

import pytest

from cpg_controller.core.cpg_core import CpgStepper
from cpg_controller.core.cpg_params import CpgParams
from cpgwalk_common.ros.qos import latched_qos, sample_qos
from walker_sim.core.walker_stepper import WalkerStepper

rclpy = pytest.importorskip('rclpy')
from rclpy.parameter import Parameter  # noqa: E402


def _set(node, **values):
    return [node.set_parameters([Parameter(k, value=v)])[0] for k, v in values.items()]


def test_cpg_node_declares_from_the_dataclasses_and_refuses_bad_values(ros):
    from cpg_controller.nodes.cpg_node import CpgNode
    node = ros.add(CpgNode(context=ros.ctx, parameter_overrides=[
        Parameter('leg', value='right'), Parameter('g_p', value=19)]))
    assert node.get_parameter('g_p').value == 19.0          # an int became a double
    assert node.get_parameter('g_p').type_ == Parameter.Type.DOUBLE
    d = node.describe_parameters(['u0', 'tau_c'])
    assert not d[0].read_only and d[1].read_only and '[s]' in d[1].description
    before = node.stepper.params
    # the ranges are in the descriptors (tools show them; rcl refuses what is outside)
    assert d[0].floating_point_range[0].from_value == 0.0
    for value, why in ((math.nan, 'value: nan'), ('fast', 'type'), (True, 'type'),
                       (1e9, 'out of range')):
        r = _set(node, u0=value)[0]
        assert not r.successful and why in r.reason, (value, r.reason)
        assert node.get_parameter('u0').value == 1.0 and node.stepper.params is before
    r = _set(node, tau_c=0.1)[0]
    assert not r.successful and node.get_parameter('tau_c').value == 0.05
    r = _set(node, u0=3)[0]
    assert r.successful and node.stepper.params.u0 == 3.0
    assert node.get_parameter('u0').type_ == Parameter.Type.DOUBLE


def test_cpg_node_commands_are_the_cpg_steppers(ros):
    """Samples in over /joint_states, commands out: exactly CpgStepper's numbers, stamped
    for period k + N, with the N commands of the defined history first."""
    from cpg_msgs.msg import HipEffortCommand
    from sensor_msgs.msg import JointState
    from cpg_controller.nodes.cpg_node import CpgNode
    from cpgwalk_common.stamps import set_stamp, stamp_ns
    node = ros.add(CpgNode(context=ros.ctx, cli_args=['--ros-args', '-r', '__node:=cpg_left'],
                           parameter_overrides=[Parameter('leg', value='left'),
                                                Parameter('g_p', value=19.0)]))
    got = {}
    ros.probe.create_subscription(HipEffortCommand, '/cpg_left/command',
                                  lambda m: got.__setitem__(m.step, m), latched_qos(1000))
    pub = ros.probe.create_publisher(JointState, '/joint_states', sample_qos(1000))
    ros.spin_until(lambda: len(got) == 50 and pub.get_subscription_count() > 0)
    ref = CpgStepper(CpgParams(g_p=19.0), 1e-3)
    assert [got[j].effort for j in range(50)] == [m for _, m in ref.pre_commands]
    samples = [(0.1 * math.sin(0.3 * k), 0.2 * math.cos(0.3 * k)) for k in range(20)]
    for k, (th, om) in enumerate(samples):
        m = JointState(name=['left_hip', 'right_hip'], position=[th, -th],
                       velocity=[om, -om])
        set_stamp(m.header.stamp, k * 1_000_000)
        pub.publish(m)
    ros.spin_until(lambda: len(got) == 70)
    for k, (th, om) in enumerate(samples):
        step, effort = ref.step(th, om, k)
        c = got[step]
        assert (c.step, c.feedback_step, c.effort) == (k + 50, k, effort)
        assert stamp_ns(c.header.stamp) == step * 1_000_000 and c.joint_name == 'left_hip'
    # a non-finite sample is refused: no command, the stepper keeps its state
    x = node.stepper.x
    m = JointState(name=['left_hip'], position=[math.nan], velocity=[0.0])
    set_stamp(m.header.stamp, 20 * 1_000_000)
    pub.publish(m)
    ros.spin_until(lambda: True)
    ros.ex.spin_once(timeout_sec=0.2)
    assert 70 not in got and node.stepper.x == x and node.stepper.next_sample == 20


def test_cpg_node_steps_a_waiting_change_from_its_sample_wherever_requests_move_it(ros):
    """apply_from_sample in the node (core.ramp.stage): a change waits for its sample; a
    request with apply_from_sample alone moves it (its values still step, from the new
    sample); a change at once while one waits is refused and changes nothing."""
    from sensor_msgs.msg import JointState
    from cpg_controller.nodes.cpg_node import CpgNode
    from cpgwalk_common.stamps import set_stamp

    def atomically(**values):
        return node.set_parameters_atomically([Parameter(k, value=v)
                                               for k, v in values.items()])
    node = ros.add(CpgNode(context=ros.ctx, cli_args=['--ros-args', '-r', '__node:=cpg_left'],
                           parameter_overrides=[Parameter('leg', value='left')]))
    assert atomically(u0=2.0, apply_from_sample=100).successful
    assert atomically(ramp_time=0.0).successful          # nothing of its own: still waits
    assert atomically(apply_from_sample=150).successful  # moved
    r = atomically(g_p=20.0)
    assert not r.successful and 'a change waits for sample 150 (u0 = 2.0)' in r.reason
    assert node.get_parameter('g_p').value == 19.0
    pub = ros.probe.create_publisher(JointState, '/joint_states', sample_qos(1000))
    ros.spin_until(lambda: pub.get_subscription_count() > 0)
    seen = {}
    for k in range(200):
        m = JointState(name=['left_hip'], position=[0.0], velocity=[0.0])
        set_stamp(m.header.stamp, k * 1_000_000)
        pub.publish(m)
        if k in (149, 150):
            ros.spin_until(lambda: node.stepper.next_sample == k + 1)
            seen[k] = node.stepper.params.u0
    ros.spin_until(lambda: node.stepper.next_sample == 200)
    assert seen == {149: 1.0, 150: 2.0} and node._last_applied == 150
    r = atomically(apply_from_sample=300)          # none waits now
    assert not r.successful and 'the last one applied from sample 150' in r.reason


@pytest.fixture
def walker_node(ros):
    from walker_sim.nodes.walker_sim_node import WalkerSimNode
    node = ros.add(WalkerSimNode(context=ros.ctx, parameter_overrides=[
        Parameter('initial_state', value='stored'), Parameter('warmup', value=0.0),
        Parameter('stale_timeout', value=0.2), Parameter('marker_period', value=0.0),
        # the probe publishes the commands of both hips: trust any single publisher
        Parameter('command_publisher', value='')]))
    return node


def test_walker_node_parameters_live_and_read_only(ros, walker_node):
    node = walker_node
    assert node.describe_parameters(['leg_length'])[0].read_only
    assert not node.describe_parameters(['slope'])[0].read_only
    r = _set(node, hip_stiffness=-3.0)[0]
    assert not r.successful and 'hip_stiffness out of range' in r.reason
    assert node.get_parameter('hip_stiffness').value == 10.0
    assert node.walker.params.hip_stiffness == 10.0
    r = _set(node, leg_length=2.0)[0]
    assert not r.successful and node.walker.params.leg_length == 1.0
    r = _set(node, slope=0.001)[0]
    assert r.successful
    # a live change applies at the next period boundary, not in the middle of one
    assert node.walker.params.slope == 0.0
    node._apply_pending()
    assert node.walker.params.slope == 0.001


def test_walker_node_applies_the_commands_of_each_period_and_holds_missing_ones(
        ros, walker_node):
    from cpg_msgs.msg import HipEffortCommand
    from cpgwalk_common.stamps import set_stamp
    node = walker_node
    pubs = {leg: ros.probe.create_publisher(HipEffortCommand, '/cpg_%s/command' % leg,
                                            latched_qos(1000)) for leg in ('right', 'left')}
    ros.spin_until(lambda: all(s.get_publisher_count() > 0 for s in node.subs))

    def send(leg, step, effort):
        m = HipEffortCommand(joint_name='%s_hip' % leg, step=step, effort=effort)
        set_stamp(m.header.stamp, step * 1_000_000)
        pubs[leg].publish(m)
    for k in range(3):
        send('right', k, 0.1 * (k + 1))
        send('left', k, -0.2 * (k + 1))
    send('right', 3, 0.4)                      # the left command of period 3 never comes
    ros.spin_until(lambda: node.commands.have(2) and 3 in node.commands._pending['right'])
    ref = WalkerStepper(node.walker.params, node.h, node.walker.y.copy(), rtol=1e-8)
    for k in range(3):
        m_r, m_l = node.acquire(ros.ex, k)
        assert (m_r, m_l) == (0.1 * (k + 1), -0.2 * (k + 1))
        assert node.advance(m_r, m_l) is None
        ref.step(-m_r, -m_l)                   # tau_j = -M_j (README: the sign of M_j)
        assert (node.walker.y == ref.y).all() and node.walker.k == k + 1
    # lockstep: it waits stale_timeout (0.2 s) for the missing command, then the command
    # watchdog (cmd_timeout 0.01 s, on_timeout zero) puts that hip in the safe state
    m_r, m_l = node.acquire(ros.ex, 3)
    assert (m_r, m_l) == (0.4, 0.0) and node.commands.misses == 1
    assert node.guard.sup.hips['left'].tripped and not node.guard.sup.hips['right'].tripped
    # a command for a period already applied is late: counted, never applied
    send('left', 1, 99.0)
    ros.spin_until(lambda: node.commands.late == 1)


def test_a_malformed_command_is_counted_and_the_walker_goes_on(ros, walker_node):
    """Bytes on a command topic that are not a HipEffortCommand (from a link, a bad
    writer): counted per leg, never applied, and the next good command is taken."""
    from cpg_msgs.msg import HipEffortCommand
    from cpgwalk_common.codec import cdr
    node = walker_node
    pub = ros.probe.create_publisher(HipEffortCommand, '/cpg_left/command', latched_qos(100))
    ros.spin_until(lambda: node.subs[1].get_publisher_count() > 0 or
                   node.subs[0].get_publisher_count() > 0)
    good = cdr.HipEffortCommandEncoder('left_hip').encode(0, 0, 0.5, 0, 0, 0, 0)
    for bad in (b'\x00\x01\x00\x00', good[:30], b'\x00\x01\x00\x00' + b'\xff' * 40):
        pub.publish(bad)
    pub.publish(good)
    ros.spin_until(lambda: 0 in node.commands._pending['left'])
    assert node.malformed_commands == {'left': 3, 'right': 0}
    assert node.context.ok() and node.commands._pending['left'][0] is not None


def test_monitor_node_computes_stride_metrics_from_crossings(ros):
    from cpg_msgs.msg import GaitMetrics, SectionCrossing
    from walker_sim.core.gait_metrics import Crossing, StrideTracker
    from walker_sim.nodes.monitor_node import MonitorNode
    node = ros.add(MonitorNode(context=ros.ctx))
    assert node.opts.total_mass == pytest.approx(1.08)      # from WalkerParams
    out = []
    ros.probe.create_subscription(GaitMetrics, '/gait/metrics', out.append, latched_qos())
    pub = ros.probe.create_publisher(SectionCrossing, '/gait/crossings', latched_qos())
    ros.spin_until(lambda: pub.get_subscription_count() > 0)
    ref = StrideTracker(1.08)
    rows = [(0.0, 1, 0.0, 0.0, 0.0), (0.25, -1, 0.13, 0.02, 0.03), (0.5, 1, 0.26, 0.05, 0.05),
            (0.75, -1, 0.39, 0.06, 0.07), (1.0, 1, 0.52, 0.09, 0.10)]
    want = []
    for t, d, x, w, e in rows:
        pub.publish(SectionCrossing(time=t, direction=d, loop_closed=True, x_hip=x,
                                    work_right=w, work_left=w, energy_right=e,
                                    energy_left=e))
        st = ref.add(Crossing(t, d, x, w, w, e, e))
        if st is not None:
            want.append(st)
    ros.spin_until(lambda: len(out) == 2)
    for m, st in zip(out, want):
        assert (m.stride_length, m.stride_period, m.efficiency, m.cost_per_distance) == \
            (st.S, st.T, st.eta, st.E_m)
    assert out[1].stride_length == pytest.approx(0.26) and out[1].efficiency == \
        pytest.approx(100 * 0.08 / 0.10)


def test_nodes_started_without_a_file_run_the_papers_default(ros):
    """`ros2 run` with no parameter file: the README's default run (level ground,
    K_h = 10, g_p = 19), and a CPG named *_right drives the right leg."""
    from cpg_controller.nodes.cpg_node import CpgNode
    node = ros.add(CpgNode(context=ros.ctx, cli_args=['--ros-args', '-r', '__node:=cpg_right']))
    assert node.opts.leg == 'right' and node.params.g_p == 19.0
    assert node.get_parameter('g_p').value == 19.0 and node.joint == 'right_hip'


def test_walker_node_defaults_are_the_papers_run(walker_node):
    # the fixture sets only start-up options; K_h and slope are the defaults here
    assert walker_node.walker_params.hip_stiffness == 10.0
    assert walker_node.walker_params.slope == 0.0


def test_an_event_report_waits_for_a_reader_and_then_arrives(ros):
    """/diagnostics is volatile: a report published before any reader matched would be
    lost (a respawned CPG's re-sync report, seen lost on a loaded machine). The reporter
    holds it and sends it once a reader is there."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from cpgwalk_common.ros.reports import EventReporter
    node = ros.add(rclpy.create_node('reporter', context=ros.ctx))
    pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    rep = EventReporter(node, pub, hold_s=30.0)
    arr = DiagnosticArray(status=[DiagnosticStatus(name='reporter', message='resync')])
    rep.publish(arr)
    assert rep.waiting == 1                     # nobody reads /diagnostics yet
    ros.ex.spin_once(timeout_sec=0.2)
    assert rep.waiting == 1
    got = []
    ros.probe.create_subscription(DiagnosticArray, '/diagnostics', got.append, 10)
    ros.spin_until(lambda: got, timeout=10.0)
    assert rep.waiting == 0 and got[0].status[0].message == 'resync'
    rep.publish(arr)                            # a reader is there: sent at once
    assert rep.waiting == 0
    ros.spin_until(lambda: len(got) == 2, timeout=10.0)


def test_an_outage_ends_with_the_walkers_accepted_again_when_the_resync_report_is_lost():
    import time
    from types import SimpleNamespace
    from walker_sim.cli.run.deploy import Outage, Respawner
    said = []
    watcher = SimpleNamespace(events=[])
    t0 = time.monotonic()
    rs = Respawner(graph=None, watcher=watcher, say=said.append, t0=t0)
    rs.outages.append(Outage('cpg_left', died=1.0, returncode=-9, respawned=1.1))
    # before the restart, or for the other hip: not its return
    watcher.events.append((t0 + 0.5, 'walker_sim/safety',
                           {'event': 'accepted_again', 'leg': 'left', 'period': '500'}))
    watcher.events.append((t0 + 3.0, 'walker_sim/safety',
                           {'event': 'accepted_again', 'leg': 'right', 'period': '3000'}))
    rs.poll()
    assert rs.outages[0].back is None and not said
    watcher.events.append((t0 + 4.0, 'walker_sim/safety',
                           {'event': 'accepted_again', 'leg': 'left', 'period': '4000'}))
    watcher.events.append((t0 + 4.5, 'cpg_left', {'event': 'resync', 'period': '4100'}))
    rs.poll()
    out = rs.outages[0]
    assert out.back == pytest.approx(4.0) and out.resync_period == 4000
    assert said == [out.line()] and 'back at 4.00 s' in said[0]


def test_walker_publishes_the_stick_figure_only_while_it_has_a_reader(ros):
    """A MarkerArray is the dearest message of a period; nobody reading it, it is not
    built; a reader gets it from the next reader check on (every 50 periods). /tf_static,
    latched, goes out either way."""
    from visualization_msgs.msg import MarkerArray
    from walker_sim.nodes import walker_sim_node as wsn
    node = ros.add(wsn.WalkerSimNode(context=ros.ctx, parameter_overrides=[
        Parameter('initial_state', value='stored'), Parameter('warmup', value=0.0),
        Parameter('control', value='none'), Parameter('marker_period', value=0.002)]))
    sent = {'markers': 0, 'tf': 0}
    for key, pub in (('markers', node.pub_markers), ('tf', node.pub_tf_static)):
        orig = pub.publish
        pub.publish = lambda m, orig=orig, key=key: (sent.__setitem__(key, sent[key] + 1),
                                                      orig(m))

    def periods(n):
        for _ in range(n):
            node.advance(0.0, 0.0)
            node._publish_sample()
    periods(wsn.READER_CHECK)           # until the first reader check: sent (as before)
    assert sent['tf'] == 1
    sent['markers'] = 0
    periods(2 * wsn.READER_CHECK)
    assert sent == {'markers': 0, 'tf': 1}
    got = []
    ros.probe.create_subscription(MarkerArray, '/walker/markers', got.append, 10)
    ros.spin_until(lambda: node.pub_markers.get_subscription_count() > 0)
    periods(2 * wsn.READER_CHECK)
    # periods 151 .. 250: from the check at period 200 on, one every 2 periods (200 .. 250)
    assert node.walker.k == 5 * wsn.READER_CHECK
    assert sent['markers'] == wsn.READER_CHECK // 2 + 1 and sent['tf'] == 1
    ros.spin_until(lambda: got)
