"""The per-leg CPG node: a thin ROS adapter over ``core.cpg_core.CpgStepper``.

One process per leg (``leg:=left|right``, node names ``cpg_left``/``cpg_right`` by
remapping ``__node``). Subscribes to ``/joint_states``; for the sample of period k it runs
the stepper once and publishes the command for period k + N on ``~/command``
(``cpg_msgs/HipEffortCommand``, stamped t_{k+N}); every ``state_decimation``-th sample it
publishes its internal state on ``~/state`` while that topic has a reader. The loop's
messages go as CDR bytes (``cpgwalk_common.codec.cdr``; ``fast_codec:=false``: rclpy message
objects).
The N commands the defined history implies (periods 0 .. N-1) go out as soon as the
walker's subscription is matched, so the walker can start. A sample more than N periods
ahead of the one expected (the node was restarted while the walker ran, or lost samples)
re-synchronises it with the walker's period counter
(``_resync``). With ``command_interface:=ros2_control`` the commands go to an effort
controller of ros2_control instead, unstamped and released when due
(``nodes.ros2_control_output``). Live parameters: ``u0``, ``g_p`` (g_d, g_i follow unless
set), ``k_ee``; with ``ramp_time`` > 0 a change of u0, g_p or k_ee is ramped
(``core.ramp.LiveParams``).

The reflex (``core.reflex``, parameters ``reflex`` and ``reflex_*``, all live, off by
default): its moment is added to the CPG's in the one command the node publishes (the
safety guard limits that sum once), with the paper run's reference
(``core.reflex.paper_reference``); while it is on, the reflex's part of each command is also
published on ``~/reflex`` (a HipEffortCommand with the same step and stamps), a topic that
exists only once the reflex has been on, so a bag without the reflex is unchanged.
"""

import sys
import time

from cpg_msgs.msg import CpgState, HipEffortCommand
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState

from cpg_controller.core import cpg_core
from cpg_controller.core import reflex as rx
from cpg_controller.core.cpg_core import CpgStepper
from cpg_controller.core.cpg_params import PAPER_RUN, CpgParams
from cpg_controller.core.ramp import LiveParams, ramp_samples, stage
from cpg_controller.node_options import CpgNodeOptions
from cpgwalk_common import realtime
from cpgwalk_common.codec import cdr
from cpgwalk_common.ros import params as ros_params
from cpgwalk_common.ros.lifecycle import ManagedController
from cpgwalk_common.ros.node_main import run_node
from cpgwalk_common.ros.qos import latched_qos, sample_qos
from cpgwalk_common.ros.reports import EventReporter
from cpgwalk_common.stamps import period_ns, set_stamp, stamp_ns


def node_defaults(name: str) -> CpgNodeOptions:
    """The node's defaults: the leg its name ends with (cpg_right drives the right hip),
    else the left one."""
    return CpgNodeOptions(leg='right' if name.endswith('right') else 'left')

#: how often (samples) the node looks whether ~/state has a reader: without one the
#: state is not filled or published (a reader gets it from at most 50 samples after it
#: matched; a recorder is a reader, so bags are unchanged)
STATE_READER_CHECK = 50


class CpgNode(ManagedController):
    """One leg's CPG over real transport (see the module docstring); a managed node
    (``ros.lifecycle``): only while active it sends commands."""

    def __init__(self, **kwargs):
        super().__init__('cpg', **kwargs)
        self._cmd_msg = HipEffortCommand()
        self.opts = ros_params.declare(self, CpgNodeOptions,
                                       defaults=node_defaults(self.get_name()))
        self.params = ros_params.declare(self, CpgParams, defaults=PAPER_RUN)
        self.rparams = ros_params.declare(self, rx.ReflexParams)
        self.stepper = CpgStepper(self.params, self.opts.control_period,
                                  reflex=rx.Reflex(self.rparams,
                                                   rx.paper_reference(self.opts.leg)))
        self.pub_reflex = None      # ~/reflex, made the first time the reflex is on
        self.live = LiveParams(self.params, ramp_samples(self.opts.ramp_time,
                                                         self.opts.control_period))
        self.h_ns = period_ns(self.opts.control_period)
        self.joint = self.opts.joint_name()
        self.samples_missed = 0
        self.samples_seen = 0
        self._state_read = True     # ~/state has a reader (looked up every 50 samples)
        depth = max(self.opts.qos_depth, self.stepper.n_delay + 1)
        self.pub_cmd = self.create_publisher(HipEffortCommand, '~/command', latched_qos(depth))
        self.pub_state = self.create_publisher(CpgState, '~/state', 100)
        self._cmd_bytes = None
        if self.opts.fast_codec:        # raw bytes, packed by cpgwalk_common.codec.cdr
            self._cmd_bytes = cdr.HipEffortCommandEncoder(self.joint)
            self._js_decoder = cdr.JointStateDecoder(cdr.WALKER_JOINT_NAMES)
            self.sub = self.create_subscription(JointState, '/joint_states',
                                                self._on_sample_bytes, sample_qos(depth),
                                                raw=True)
        else:
            self.sub = self.create_subscription(JointState, '/joint_states',
                                                self._on_sample, sample_qos(depth))
        self.out = None             # command_interface ros2_control: the unstamped output
        if self.opts.command_interface == 'ros2_control':
            from cpg_controller.nodes.ros2_control_output import Ros2ControlOutput
            self.out = Ros2ControlOutput(self, depth)
        self._pre = list(self.stepper.pre_commands)
        self._pre_timer = self.create_timer(0.01, self._publish_pre_commands)
        self._staged = None         # the change waiting for its sample (ramp.Staged)
        self._last_applied = None   # the sample the last change applied from
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.reports = EventReporter(self, self.pub_diag)   # the re-sync report waits for a reader
        self.add_on_set_parameters_callback(self._on_set)
        self.get_logger().info(
            'CPG %s: h = %g s, tau_c = %g s (N = %d), g_p = %g, u0 = %g'
            % (self.opts.leg, self.opts.control_period, self.params.tau_c,
               self.stepper.n_delay, self.params.g_p, self.params.u0))
        if self.opts.autostart:
            self.autostart()

    def on_deactivate(self, state):
        """Sends nothing from now on; ros2_control: zero effort once first (the effort
        controller would keep the last command forever)."""
        if self.out is not None and self.active:
            self.out.zero()
        return super().on_deactivate(state)

    # -- parameters -----------------------------------------------------------------------
    def _on_set(self, params):
        """A live change, applied from the next sample, or (with ``apply_from_sample``
        in the same request) staged for that sample."""
        if realtime.owns_all(params):
            return ros_params.result(True)      # node_main's realtime settings
        at = next((p.value for p in params if p.name == 'apply_from_sample'), -1)
        new, reason = ros_params.check_changes(self.params, params)
        if new is None:
            return ros_params.result(False, reason)
        opts, reason = ros_params.check_changes(self.opts, params)
        if opts is None:
            return ros_params.result(False, reason)
        rnew, reason = ros_params.check_changes(self.rparams, params)
        if rnew is None:
            return ros_params.result(False, reason)
        if new.tau_c != self.params.tau_c:
            return ros_params.result(False, 'tau_c cannot change while running (it sets the '
                                     'pipeline depth N = %d); restart with the new tau_c'
                                     % self.stepper.n_delay)
        staged, reason = stage(self._staged, at, self.stepper.next_sample,
                               [(p.name, p.value) for p in params
                                if p.name not in ('apply_from_sample', 'ramp_time')],
                               new, rnew, self._last_applied)
        if staged is None:
            return ros_params.result(False, reason)
        if opts.ramp_time != self.opts.ramp_time:
            self.live.n_ramp = ramp_samples(opts.ramp_time, self.opts.control_period)
        self.opts = opts
        self.params = new
        self.rparams = rnew
        self._staged = staged
        if at < 0:
            self._apply_staged()
        else:
            self.get_logger().info('parameters staged: %s; to be applied from sample %d'
                                   % (staged.text, staged.sample))
        return ros_params.result(True)

    def _apply_staged(self):
        """Before each step: apply the staged change once its sample is the next one and
        report it (the first sample stepped with the new values, and the ramp's length:
        what an offline replay needs); then the parameters of this sample (a ramp's)."""
        if self._staged is not None and self.stepper.next_sample >= self._staged.sample:
            self._report_staged()
        p = self.live.at(self.stepper.next_sample)
        if p is not self.stepper.params:
            self.stepper.set_params(p)

    def _report_staged(self):
        staged, self._staged = self._staged, None
        new, rnew, changes = staged.params, staged.rparams, staged.text
        if rnew is not self.stepper.reflex.params:
            self.stepper.set_reflex(self.stepper.reflex.with_params(rnew))
        if not changes:
            return
        self._last_applied = self.stepper.next_sample
        self.live.change(self.stepper.next_sample, new)
        ramp = self.live.ramp_length if self.live.ramp_length > 1 else 0   # 0: a step
        msg = 'parameters set: %s; applied from sample %d (t = %.6f s)%s' % (
            changes, self.stepper.next_sample, self.stepper.next_sample * self.stepper.h,
            '; ramped over %d samples' % ramp if ramp else '')
        self.get_logger().info(msg)
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_name(), message=msg,
                              hardware_id=self.get_name())
        st.values = [KeyValue(key='event', value='parameter_change'),
                     KeyValue(key='applied_from_sample', value=str(self.stepper.next_sample)),
                     KeyValue(key='changes', value=changes),
                     KeyValue(key='ramp_samples', value=str(ramp))]
        arr.status = [st]
        self.pub_diag.publish(arr)

    # -- commands -------------------------------------------------------------------------
    def _command(self, step, effort, feedback_step, received_ns):
        if not self.active:
            return                # inactive (lifecycle): steps, sends nothing
        if self.out is not None:  # ros2_control: released when due (ros2_control_output)
            self.out.put(step, effort, feedback_step, received_ns)
            return
        self._publish_stamped(step, effort, feedback_step, received_ns)

    def _publish_stamped(self, step, effort, feedback_step, received_ns):
        if self._cmd_bytes is not None:
            fb = max(feedback_step, 0)
            msg = self._cmd_bytes.encode(step * self.h_ns, step, effort, fb * self.h_ns, fb,
                                         max(received_ns, 0), time.time_ns())
        else:
            msg = self._cmd_msg   # one message object, refilled (publish serialises it)
            set_stamp(msg.header.stamp, step * self.h_ns)
            msg.joint_name = self.joint
            msg.step = step
            msg.effort = effort
            set_stamp(msg.feedback_stamp, max(feedback_step, 0) * self.h_ns)
            msg.feedback_step = max(feedback_step, 0)
            set_stamp(msg.sample_received, max(received_ns, 0))
            set_stamp(msg.published, time.time_ns())
        try:
            self.pub_cmd.publish(msg)
        except Exception:
            if self.context.ok():
                raise
            # shutting down (Ctrl-C, SIGTERM) while a sample was being handled: nothing
            # to publish to any more

    def _publish_reflex(self, step, feedback_step):
        """The reflex's part of the command of period ``step`` on ~/reflex."""
        if not self.active:
            return
        if self.pub_reflex is None:
            self.pub_reflex = self.create_publisher(HipEffortCommand, '~/reflex', 100)
        msg = HipEffortCommand()
        set_stamp(msg.header.stamp, step * self.h_ns)
        msg.joint_name = self.joint
        msg.step = step
        msg.effort = self.stepper.reflex_last
        set_stamp(msg.feedback_stamp, feedback_step * self.h_ns)
        msg.feedback_step = feedback_step
        set_stamp(msg.published, time.time_ns())
        self.pub_reflex.publish(msg)

    def _publish_pre_commands(self, force=False):
        """The commands of the defined history, once the walker listens (or now)."""
        listener = self.pub_cmd if self.out is None else self.out.pub
        if self._pre and self.active and (force or listener.get_subscription_count() > 0):
            for step, m in self._pre:
                self._command(step, m, -1, 0)
            self._pre = []
            if self.out is not None:
                self.out.start()        # the first period's command goes now
        if not self._pre:
            self._pre_timer.cancel()

    def _on_sample_bytes(self, data):
        received = time.time_ns()
        try:
            msg = self._js_decoder.decode(data)
        except cdr.CdrError as e:
            self.get_logger().error('a /joint_states message that does not decode: %s; '
                                    'ignored' % e, throttle_duration_sec=1.0)
            return
        self._on_sample(msg, received)

    def _on_sample(self, msg, received=None):
        received = time.time_ns() if received is None else received
        try:
            i = msg.name.index(self.joint)
            theta, omega = float(msg.position[i]), float(msg.velocity[i])
        except (ValueError, IndexError):
            self.get_logger().error('a /joint_states message without position and velocity '
                                    'of %s: ignored' % self.joint, throttle_duration_sec=1.0)
            return
        k = (stamp_ns(msg.header.stamp) + self.h_ns // 2) // self.h_ns
        if k < self.stepper.next_sample:
            if k + self.opts.qos_depth < self.stepper.next_sample:
                self.get_logger().error(
                    'sample of period %d but period %d is next: time went back (a second '
                    'or restarted walker?); ignored' % (k, self.stepper.next_sample),
                    throttle_duration_sec=1.0)
            return                                  # a duplicate or an old sample
        if k - self.stepper.next_sample > self.stepper.n_delay:
            self._resync(k, theta, omega)       # restarted, or more than N samples lost
        if self._pre and self.active:
            self._publish_pre_commands(force=True)
        elif self._pre:
            self._pre = []          # the walker started without us: the history is past
        early = self.out is not None and self.stepper.n_delay > 1
        if early:       # ros2_control: the reply first (computed from an earlier sample)
            self.out.on_sample(k, received)
        while self.stepper.next_sample < k:         # a lost sample: hold the previous one
            self.samples_missed += 1
            self._apply_staged()
            j = self.stepper.next_sample
            step, m = self.stepper.step(*self.stepper.prev, j)
            self._command(step, m, j, received)
            if self.stepper.reflex.on:
                self._publish_reflex(step, j)
            self.get_logger().warn('sample of period %d missing; held the previous one'
                                   % j, throttle_duration_sec=1.0)
        self._apply_staged()
        try:
            step, m = self.stepper.step(theta, omega, k)
        except (ValueError, ArithmeticError) as e:
            # a non-finite sample, or one that drives the CPG to a non-finite state: the
            # stepper keeps its previous state; no command for this sample
            self.get_logger().error('refused sample of period %d: %s' % (k, e),
                                    throttle_duration_sec=1.0)
            return
        self.samples_seen += 1
        self._command(step, m, k, received)
        if self.stepper.reflex.on:
            self._publish_reflex(step, k)
        if self.out is not None and not early:
            self.out.on_sample(k, received)     # N = 1: the reply is this sample's
        if self.samples_seen % STATE_READER_CHECK == 0:
            self._state_read = self.pub_state.get_subscription_count() > 0
        if self._state_read and self.samples_seen % self.opts.state_decimation == 0:
            self._publish_state(msg.header.stamp, m)

    def _resync(self, k, theta, omega):
        """Follow the walker's period counter: restart the delay line at its period k
        (``CpgStepper.restart_at``; from x0 when this node has stepped no sample yet, i.e.
        it was restarted while the walker ran), send the N commands that history implies,
        and report it on /diagnostics (WARN, ``event: resync``)."""
        fresh = self.samples_seen == 0
        lost = k - self.stepper.next_sample
        self._pre = []                          # the start-up history is past
        if self.out is not None:
            self.out.restart()
        for step, m in self.stepper.restart_at(k, (theta, omega), fresh=fresh):
            self._command(step, m, -1, 0)
        msg = ('re-synchronised with the walker at period %d (t = %.3f s): %s; commands '
               'from period %d on' % (k, k * self.stepper.h, 'started while the walker ran'
                                      if fresh else '%d samples lost' % lost, k))
        self.get_logger().warning(msg)
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=DiagnosticStatus.WARN, name=self.get_name(), message=msg,
                              hardware_id=self.get_name())
        st.values = [KeyValue(key='event', value='resync'),
                     KeyValue(key='period', value=str(k)),
                     KeyValue(key='fresh', value=str(fresh).lower()),
                     KeyValue(key='samples_lost', value=str(lost)),
                     KeyValue(key='wall_time', value='%.6f' % time.time())]
        arr.status = [st]
        self.reports.publish(arr)

    def _publish_state(self, stamp, m):
        x = self.stepper.x
        s = CpgState()
        set_stamp(s.header.stamp, stamp_ns(stamp))     # a message's stamp or a cdr.Stamp
        s.leg = self.opts.leg
        s.u_flexor, s.v_flexor, s.u_extensor, s.v_extensor, s.phi = x
        s.y_flexor, s.y_extensor = cpg_core.outputs(x)
        s.theta_delayed, s.omega_delayed = self.stepper.prev
        s.phi_delayed = x[cpg_core.PHI]
        s.feedback = self.stepper.feedback()
        s.moment = m
        self.pub_state.publish(s)


def main(args=None):
    return run_node(CpgNode, 'cpg', args=args,
                    schemas=((CpgNodeOptions, None), (CpgParams, PAPER_RUN),
                             (rx.ReflexParams, None)))


if __name__ == '__main__':
    sys.exit(main())
