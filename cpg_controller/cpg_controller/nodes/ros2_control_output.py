"""The CPG node's ros2_control output (``command_interface:=ros2_control``): a thin ROS
adapter over ``core.unstamped``.

The node's commands go into a ``ReleaseQueue`` instead of out; the sample of period k
releases the command of period k + 1 (before the node steps that sample: with N >= 2 the
command was computed from an earlier one, so the reply does not wait for the CPG's step)
as a one-element std_msgs/Float64MultiArray on ``/<effort_controller>/commands``, the
value being the joint effort tau = sign M [N m]
(positive accelerates the joint position forward, the convention of /joint_states;
``core.cpg_core.HIP_MOMENT_SIGN``). The same command also goes, as today, on ``~/command``
(cpg_msgs/HipEffortCommand, stamped for its period, published just after the array):
a record of what was released, from which sample and when, for bags and for a plant that
wants to measure the delay (walker_sim does; an effort controller ignores it). Every
array has its record, in the same order. A record's ``feedback_step`` is the sample the
command was computed from (its own ``step`` for one of the defined history or the zero of
the watchdog: no sample is ever that recent), its ``sample_received`` the
wall time the sample that *released* it arrived (0: none), so that the plant measures the
round trip of the reply, whose budget is one period here, not tau_c.

A ``FeedbackWatchdog`` timer (every cmd_timeout / 2): no fresh joint state for
cmd_timeout publishes zero effort once (with its record), then nothing until the joint
states come back; both moments are logged and go on /diagnostics (``event``:
feedback_lost, feedback_back). A deactivated node (lifecycle) sends zero once too: the
effort controller would hold its last command forever.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64MultiArray

from cpg_controller.core.cpg_core import HIP_MOMENT_SIGN
from cpg_controller.core.unstamped import FeedbackWatchdog, ReleaseQueue
from cpgwalk_common.ros.qos import sample_qos


class Ros2ControlOutput:
    """What ``command_interface:=ros2_control`` adds to a CPG node (module docstring).

    :param node: the CPG node (its ``_publish_stamped``, ``opts``, ``stepper``, ``reports``
        are used).
    :param depth: the queue depth of the command topic.
    """

    def __init__(self, node, depth: int):
        self.node = node
        if node.stepper.n_delay < 1:
            raise ValueError(
                'command_interface = ros2_control needs tau_c >= one control period (a '
                'command without a stamp acts one period after the sample it answers at '
                'the earliest); tau_c = %g s is N = 0 periods; allowed: tau_c = N h with N '
                '>= 1, or command_interface stamped' % node.params.tau_c)
        self.topic = node.opts.commands_topic()
        self.queue = ReleaseQueue(lead=1)
        self.watchdog = FeedbackWatchdog(node.opts.cmd_timeout)
        self.pub = node.create_publisher(Float64MultiArray, self.topic, sample_qos(depth))
        self._msg = Float64MultiArray(data=[0.0])
        self.released = -1          # the newest period released
        self.timer = None
        if node.opts.cmd_timeout > 0.0:
            self.timer = node.create_timer(max(node.opts.cmd_timeout / 2.0, 1e-3),
                                           self._check)

    def listening(self) -> bool:
        """The effort controller (or walker_sim) subscribes."""
        return self.pub.get_subscription_count() > 0

    def put(self, step, effort, feedback_step, received_ns):
        """A command the node computed (for period ``step``): queued until it is due."""
        self.queue.put(step, effort, feedback_step, received_ns)

    def start(self):
        """The history's commands are queued: release the first period's now."""
        self._release(self.queue.take_through(0))

    def restart(self):
        """A re-synchronisation: the queued commands are the old history's."""
        self.queue.clear()

    def on_sample(self, k: int, received_ns: int):
        """The sample of period k is in (and stepped; received at ``received_ns``):
        release what is due."""
        if self.watchdog.fresh(time.monotonic()):
            self._report(DiagnosticStatus.OK, 'feedback_back', 'joint states again (sample '
                         'of period %d): releasing commands again' % k)
        self._release(self.queue.due(k), received_ns)

    def _release(self, cmd, trigger_ns=0):
        if cmd is None:
            return
        step, effort, fb, _ = cmd
        self.released = step
        self._publish(HIP_MOMENT_SIGN * effort)       # the reply first, then its record:
        # its sample_received is when the sample that released it came, and a command of
        # the defined history (no sample) says feedback_step = its own step
        self.node._publish_stamped(step, effort, fb if fb >= 0 else step, trigger_ns)

    def _publish(self, tau):
        self._msg.data[0] = tau
        try:
            self.pub.publish(self._msg)
        except Exception:
            if self.node.context.ok():
                raise

    def zero(self):
        """Zero effort once (with its record): the forward controller keeps it."""
        self._publish(0.0)
        self.node._publish_stamped(self.released + 1, 0.0, self.released + 1, 0)

    def _check(self):
        if not self.watchdog.check(time.monotonic()):
            return
        self.zero()
        self._report(DiagnosticStatus.WARN, 'feedback_lost', (
            'no fresh joint state of %s for more than cmd_timeout = %g s: zero effort sent '
            'once on %s, nothing more until the joint states come back'
            % (self.node.joint, self.watchdog.timeout, self.topic)))

    def _report(self, level, event, text):
        if level == DiagnosticStatus.OK:      # (rclpy: one severity per call site)
            self.node.get_logger().info(text)
        else:
            self.node.get_logger().warning(text)
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        st = DiagnosticStatus(level=level, name=self.node.get_name(), message=text,
                              hardware_id=self.node.get_name())
        st.values = [KeyValue(key='event', value=event),
                     KeyValue(key='trips', value=str(self.watchdog.trips))]
        arr.status = [st]
        self.node.pub_diag.publish(arr)
