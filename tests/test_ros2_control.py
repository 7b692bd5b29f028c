"""The ros2_control contract (issue 21, item 2): the CPG node with
``command_interface:=ros2_control`` against a stand-in plant that speaks only
sensor_msgs/JointState in and std_msgs/Float64MultiArray out; the pure pieces
(``core.unstamped``, walker_sim's ``core.forward_command``) without ROS."""

import math
import time

import pytest

from cpg_controller.core.cpg_core import HIP_MOMENT_SIGN, CpgStepper
from cpg_controller.core.cpg_params import PAPER_RUN
from cpg_controller.core.unstamped import FeedbackWatchdog, ReleaseQueue
from cpg_controller.node_options import CpgNodeOptions


# -- pure -------------------------------------------------------------------------------
def test_the_release_queue_gives_each_command_one_period_ahead_of_its_sample():
    q = ReleaseQueue()
    for p in range(5):
        q.put(p, 0.1 * p, p - 3, 7)
    assert q.take_through(0) == (0, 0.0, -3, 7)
    assert q.due(0) == (1, 0.1, -2, 7)              # sample 0 releases period 1
    assert q.due(2) == (3, pytest.approx(0.3), 0, 7)  # sample 1 lost: period 2 overtaken
    assert q.dropped == 1 and len(q) == 1
    assert q.due(2) is None                         # nothing twice
    with pytest.raises(ValueError):
        ReleaseQueue(lead=0)


def test_the_feedback_watchdog_trips_once_per_silence_and_not_before_the_first_state():
    w = FeedbackWatchdog(0.05)
    assert not w.check(100.0)                       # no joint state yet: not armed
    w.fresh(1.0)
    assert not w.check(1.04) and w.check(1.06) and not w.check(2.0)
    assert w.fresh(2.1) and not w.fresh(2.2)        # back (once)
    assert w.trips == 1
    off = FeedbackWatchdog(0.0)
    off.fresh(0.0)
    assert not off.check(1e9)


@pytest.mark.parametrize('bad', ['left hip', '1st_controller', 'ctrl/', 'a//b', '', 'a-b'])
def test_a_controller_name_that_is_not_a_ros_topic_name_is_refused(bad):
    with pytest.raises(ValueError, match='effort_controller = .*allowed'):
        CpgNodeOptions(effort_controller=bad)
    ok = CpgNodeOptions(leg='right', effort_controller='/robot/{leg}_hip_effort')
    assert ok.commands_topic() == '/robot/right_hip_effort/commands'
    assert CpgNodeOptions(leg='right').commands_topic() == \
        '/right_hip_effort_controller/commands'


def test_the_plant_applies_the_newest_value_drops_non_finite_and_zeroes_a_wrong_length():
    from walker_sim.core.forward_command import ForwardCommandBuffer
    b = ForwardCommandBuffer(lockstep=False)         # realtime: the next period's
    assert b.array('left', [0.3], 10, next_period=5) is None
    assert b.array('left', [0.4], 11, next_period=5) is None     # the newest wins
    assert b.take('left', 5).effort == -0.4           # M = sign tau, sign -1
    assert b.array('left', [math.nan], 12, next_period=6) == 'non_finite'
    a = b.take('left', 6)
    assert (a.effort, a.fresh) == (-0.4, False)        # held: a deadline miss
    assert b.array('left', [0.1, 0.2], 13, next_period=7) == 'wrong_length'
    assert b.take('left', 7).effort == 0.0             # refused with zero effort
    assert b.refused['left'] == {'non_finite': 1, 'wrong_length': 1} and b.misses == 1
    # a period starts with its sample: a reply to sample 8 acts from period 9, even when it
    # comes before the walker integrated period 8
    b.sample_published(8, 100)
    b.array('left', [0.7], 101, next_period=8)
    assert not b.queued('left', 8) and b.queued('left', 9)
    # lockstep: every array counts, refused or not, so the n-th stays period n's
    b = ForwardCommandBuffer(legs=('left',), lockstep=True)
    b.array('left', [math.inf], 1, next_period=0)     # period 0's: dropped
    b.skip('left')                                    # period 1's: refused by the guard
    b.array('left', [0.5], 1, next_period=0)
    assert not b.have(0) and not b.have(1) and b.have(2)


def test_the_plant_measures_the_effective_delay_from_the_cpgs_records():
    from walker_sim.core.forward_command import ForwardCommandBuffer, Record
    b = ForwardCommandBuffer(legs=('left',), lockstep=True, measure_from=0)
    # the n-th array is period n's; its record says which sample it came from (N = 3)
    for n in range(6):
        if n != 4:                                    # the record of 4 comes after its array
            b.record('left', Record(-0.01 * n, n - 3, 5, 6))
        b.array('left', [0.01 * n], 7, next_period=0)
        if n == 4:
            b.record('left', Record(-0.04, 1, 5, 6))
    for k in range(6):
        b.take('left', k)
    a = b.take('left', 6)                              # not there: period 5's held
    assert not a.fresh
    # periods 0 .. 2 act on the history (no sample); a held command ages by a period
    assert dict(b.delays) == {3: 3, 4: 1} and b.unknown == 3 and b.mismatched == 0
    d = b.delay_stats(1e-3)
    assert (d['min'], d['p50'], d['max']) == (3.0, 3.0, 4.0) and d['n'] == 4
    b.record('left', Record(0.5, 3, 5, 6))
    b.array('left', [0.2], 7, next_period=0)          # a record of another effort
    assert b.mismatched == 1


# -- the node against a stand-in plant ----------------------------------------------------
rclpy = pytest.importorskip('rclpy')
H_NS = 1_000_000
N = 50


class Pendulum:
    """The stand-in plant's leg: a point foot of 0.04 kg on a 1 m leg about a fixed hip,
    semi-implicit Euler at h = 1 ms; ``step(tau)`` with the joint effort tau [N m]."""

    def __init__(self):
        self.theta, self.omega = 0.2, 0.0

    def step(self, tau):
        self.omega += 1e-3 * (-0.04 * 9.81 * math.sin(self.theta) + tau) / 0.04
        self.theta += 1e-3 * self.omega


def offline(periods):
    """The same closed loop without transport: the delayed model, command of period k
    from the sample of period k - N."""
    ref, leg = CpgStepper(PAPER_RUN, 1e-3), Pendulum()
    cmds = {p: m for p, m in ref.pre_commands}
    traj = []
    for k in range(periods):
        traj.append((leg.theta, leg.omega))
        p, m = ref.step(leg.theta, leg.omega, k)
        cmds[p] = m
        leg.step(HIP_MOMENT_SIGN * cmds[k])
    return traj


class StandInPlant:
    """A plant that speaks only the ros2_control topics, on the ``ros`` fixture's probe:
    /joint_states with its joints in its own order and one more than the hips, and the
    newest Float64MultiArray of /left_hip_effort_controller/commands taken at the start of
    each period (a forward controller)."""

    def __init__(self, ros):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from cpgwalk_common.ros.qos import sample_qos
        self.ros, self.JointState = ros, JointState
        self.got = []
        ros.probe.create_subscription(Float64MultiArray,
                                      '/left_hip_effort_controller/commands',
                                      lambda m: self.got.append(list(m.data)),
                                      sample_qos(100))
        self.pub = ros.probe.create_publisher(JointState, '/joint_states', sample_qos(100))

    def drive(self, periods, timeout=10.0):
        """Wait for the first command, then ``periods`` periods, each waiting for the
        reply to its sample (so that transport does not decide the numbers); the leg's
        (theta, omega) at each period's start."""
        from cpgwalk_common.stamps import set_stamp
        got = self.got
        self.ros.spin_until(lambda: got and self.pub.get_subscription_count() > 0,
                            timeout=timeout)
        leg, traj = Pendulum(), []
        for k in range(periods):
            assert len(got) == k + 1 and len(got[k]) == 1      # one value per message
            traj.append((leg.theta, leg.omega))
            js = self.JointState(name=['knee', 'right_hip', 'left_hip'],
                                 position=[9.0, -leg.theta, leg.theta],
                                 velocity=[9.0, -leg.omega, leg.omega],
                                 effort=[0.0, 0.0, 0.0])
            set_stamp(js.header.stamp, k * H_NS)
            self.pub.publish(js)
            leg.step(got[k][0])     # this period: the newest command, sent before it
            self.ros.spin_until(lambda: len(got) == k + 2, timeout=timeout)    # the next's
        return traj

    def zero_once(self):
        """The joint states stop: after cmd_timeout, zero once and then nothing."""
        got, n = self.got, len(self.got)
        self.ros.spin_until(lambda: len(got) == n + 1, timeout=5.0)
        assert got[-1] == [0.0]
        t_end = time.monotonic() + 0.6
        self.ros.spin_until(lambda: time.monotonic() > t_end)
        assert len(got) == n + 1


def test_a_cpg_node_drives_a_plant_that_speaks_only_ros2_control(ros):
    """The CPG node in-process against the stand-in plant: the plant's trajectory is the
    offline delayed model's, bit for bit; then the joint states stop (zero once, nothing
    more), and a deactivation sends zero once more."""
    from rclpy.parameter import Parameter
    from cpg_controller.nodes.cpg_node import CpgNode
    node = ros.add(CpgNode(context=ros.ctx, cli_args=['--ros-args', '-r', '__node:=cpg_left'],
                           parameter_overrides=[Parameter('command_interface',
                                                          value='ros2_control'),
                                                Parameter('cmd_timeout', value=0.2)]))
    plant = StandInPlant(ros)
    assert plant.drive(120) == offline(120)
    assert any(v[0] != 0.0 for v in plant.got)
    plant.zero_once()
    n = len(plant.got)
    node.trigger_deactivate()   # the controller would keep the last command: zero again
    ros.spin_until(lambda: len(plant.got) == n + 1)
    assert plant.got[-1] == [0.0]


@pytest.mark.graph
def test_the_cpg_executable_started_alone_drives_the_stand_in_plant(ros, domain):
    """The same with the installed executable, started by itself as `ros2 run` starts it
    (`-p command_interface:=ros2_control`): nothing but the plant beside it."""
    import subprocess
    from helpers import env_for, installed
    proc = subprocess.Popen([installed('cpg_controller', 'cpg'), '--ros-args', '-r',
                             '__node:=cpg_left', '-p', 'command_interface:=ros2_control',
                             '-p', 'cmd_timeout:=0.2'], env=env_for(domain),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        plant = StandInPlant(ros)
        assert plant.drive(120, timeout=60.0) == offline(120)
        plant.zero_once()
        assert proc.poll() is None
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_a_record_that_comes_after_its_command_was_applied_still_counts():
    from walker_sim.core.forward_command import ForwardCommandBuffer, Record
    b = ForwardCommandBuffer(legs=('left',), lockstep=True, measure_from=0)
    for n in range(3):                                # the history's: no sample (N = 3)
        b.record('left', Record(-0.01 * n, -1, 0, 6, step=n))
        b.array('left', [0.01 * n], 7, next_period=0)
    b.array('left', [0.25], 7, next_period=0)         # period 3's, its record not yet in
    for k in range(5):                                # (4: held)
        b.take('left', k)
    assert not b.delays
    b.record('left', Record(-0.25, 0, 5, 6, step=3))  # from sample 0: 3 and 4 periods
    assert dict(b.delays) == {3: 1, 4: 1} and b.delay_stats(1e-3)['unknown'] == 3


def test_the_run_reports_the_delay_walker_sim_measured_against_tau_c():
    from walker_sim.cli.run.report import feedback_delay
    sim = {'feedback_delay_p50_ms': '50.000000', 'feedback_delay_p99_ms': '51.000000',
           'feedback_delay_max_ms': '75.000000', 'feedback_delay_periods': '20000'}
    assert feedback_delay(sim, 0.05) == {'p50': 50.0, 'p99': 51.0, 'max': 75.0,
                                         'min': None, 'tau_c': 50.0, 'periods': 20000}
    # a walker_sim that ended before its report, or measured nothing: None, not NaN
    assert feedback_delay({'feedback_delay_p50_ms': 'nan'}, 0.05)['p50'] is None
    assert feedback_delay({}, 0.05) == {'p50': None, 'p99': None, 'max': None,
                                        'min': None, 'tau_c': 50.0, 'periods': 0}
