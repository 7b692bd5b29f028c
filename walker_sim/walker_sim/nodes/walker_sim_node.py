"""The simulated walker node: a thin ROS adapter over ``core.sim_driver.SimDriver``.

Owns sim time. Each control period k it publishes the sample of t_k = k h on
``/joint_states`` (theta, omega, and the M applied over the period that ended at t_k),
``/walker/state`` (the full state and the loop's measured latencies) and ``/clock``; it
then applies, over [t_k, t_{k+1}), the commands stamped t_k from ``/cpg_left/command`` and
``/cpg_right/command`` (zero-order hold, tau_j = -M_j: see the README on the sign of M_j)
and reports every Poincare-section crossing on ``/gait/crossings``. The README's
"Timing: the feedback delay is the pipeline" is the timing model.

The loop itself is the driver's (``core.sim_driver``, no ROS): which command applies over
each period (from the ``core.command_buffer.CommandBuffer`` the command callbacks fill),
the pacing, the closing of the loop after the warm start, the end and its outcome
(whether the walker still walks is the ``core.gait_watchdog.GaitWatchdog``'s verdict, the
same as offline). This node is its host: it waits for commands by spinning the executor,
and turns the driver's samples, crossings and reports into messages, parameters and
lifecycle states.

Modes: ``lockstep`` never steps past a command it lacks (it waits; after ``stale_timeout``
seconds of steady-clock waiting it reports a stale command on ``/diagnostics`` and holds
the previous one, counted as a deadline miss); ``realtime`` is paced by the wall clock
(times ``speed_factor``) and holds the previous command when one is late (a deadline miss).
``timing_file`` keeps the loop's per-period timing (``core.loop_timing``) for benchmarks.

Start-up: the passive gait with the run's K_h on ``warmup_slope`` and ``warmup`` seconds
of open loop (the CPGs are driven, their moments not applied), then the loop closes on
``slope``: the same warm start as ``cpgwalk closed-loop`` (``loop.warm_start``). Exit codes:
``cpgwalk_common.exit_codes`` (``duration`` is closed-loop seconds, 0 = until stopped; a
fall or stall is NO_GAIT, its final ERROR status on /diagnostics with ``outcome``, ``reason``).

Lifecycle (``rclpy.lifecycle``, the standard ``~/change_state``, ``~/get_state`` services),
as a hardware driver: the parameters are declared and checked at construction;
``configure`` builds the model, the stepper, the safety layer, the driver and the topics
(and finds the warm start's passive gait; a failure leaves the node unconfigured);
``activate`` starts the loop at the first activation (once the graph is connected) and
from then on applies the commands; ``deactivate`` is the safe state: zero torque on both
hips, the commands are dropped unapplied and not waited for (not deadline misses), the
walker goes on passively and its samples still go out; ``cleanup`` drops the topics and
the model (refused once the loop runs); ``shutdown`` ends the run at the next period.
With ``autostart`` (default true) it configures and activates itself at start-up.
"""

import dataclasses
import sys
import time

from cpg_msgs.msg import HipEffortCommand, SectionCrossing, WalkerState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.duration import Duration
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from cpg_controller.core.cpg_core import HIP_MOMENT_SIGN
from cpgwalk_common import exit_codes
from cpgwalk_common.codec import cdr
from cpgwalk_common.ros import params as ros_params
from cpgwalk_common.ros.lifecycle import ManagedController
from cpgwalk_common.ros.node_main import run_node
from cpgwalk_common.ros.qos import latched_qos, sample_qos
from cpgwalk_common.stamps import period_ns, seconds_ns, set_stamp, stamp_ns
from walker_sim.core import walker_model as wm
from walker_sim.core.command_buffer import CommandBuffer, LEGS
from walker_sim.core.forward_command import ForwardCommandBuffer
from walker_sim.core.gait_watchdog import GaitWatchdog
from walker_sim.core.latency_log import LatencyLog
from walker_sim.core.period_disturber import PeriodDisturber
from walker_sim.core.safety import SafetyParams
from walker_sim.core.sim_driver import Host, Schedule, SimDriver
from walker_sim.core.walker_params import PAPER_RUN, WalkerParams
from walker_sim.core.walker_stepper import WalkerStepper, pays_to_bind
from walker_sim.loop.config import LoopConfig
from walker_sim.loop.warm_start import initial_walker_state, stored_walker_state
from walker_sim.nodes.markers import ground_transform, stick_figure
from walker_sim.core import loop_timing as timing
from walker_sim.node_options import SimDisturbanceOptions, SimNodeOptions
from walker_sim.nodes.disturb_service import DisturbService
from walker_sim.nodes.forward_inputs import ForwardInputs
from walker_sim.nodes import walker_state_msg
from walker_sim.nodes.safety_guard import SafetyGuard

#: /joint_states' names, in the order of its arrays
JOINT_NAMES = cdr.WALKER_JOINT_NAMES

#: how often (control periods) the walker looks whether /walker/state and /clock have
#: readers; a topic without one is not filled or published (``publish_unread`` keeps
#: publishing them). The same for the stick figure (every 40 periods): a MarkerArray
#: costs about three periods' worth of work to publish, for nobody when nothing draws it.
READER_CHECK = 50

#: a reliable reader may be seconds behind at the end (a recorder): wait this long for
#: the acknowledgement of the last messages before exiting [s]
ACK_TIMEOUT = 10.0


class WalkerSimNode(ManagedController):
    """The walker plant over real transport (see the module docstring); a managed node,
    as a hardware driver is (see "Lifecycle" in the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('walker_sim', **kwargs)
        self.opts = ros_params.declare(self, SimNodeOptions)
        self.walker_params = ros_params.declare(self, WalkerParams, defaults=PAPER_RUN)
        self.timing_opts = ros_params.declare(self, timing.LoopTimingOptions)
        self.safety_params = ros_params.declare(self, SafetyParams)
        self.dist_opts = ros_params.declare(self, SimDisturbanceOptions)
        self.disturb = DisturbService(self)     # ~/disturb, /walker_sim/disturbance
        o = self.opts
        self.schedule = Schedule.from_options(o)     # ValueError: a bad warmup
        self.h = o.control_period
        self.h_ns = period_ns(o.control_period)
        self.use_cpg = self.schedule.use_cpg
        # ros2_control: its lockstep flag (core.forward_command); None: stamped
        self.fwd_mode = (o.mode == 'lockstep') if o.command_interface == 'ros2_control' \
            else None
        self.fwd = None             # nodes.forward_inputs.ForwardInputs (ros2_control)
        self.walker = self.guard = self.driver = None     # built by configure
        self.timing = timing.NoTiming()   # (configure makes the real one)
        self.looping = False        # the loop has started (cleanup is refused from then on)
        self.stop_requested = False  # lifecycle shutdown: end the run
        self.configure_error = None
        #: command messages that did not decode, per leg (never applied; the node goes on)
        self.malformed_commands = {leg: 0 for leg in LEGS}
        self.add_on_set_parameters_callback(self._on_set)
        if o.autostart:
            self.autostart()

    # -- lifecycle ------------------------------------------------------------------------
    def autostart(self) -> None:
        """Configure and activate at once (``autostart``); a configure that failed raises
        its error (bad parameters: exit code 2, as before the lifecycle)."""
        self.trigger_configure()
        if self.configure_error is not None:
            raise self.configure_error
        self.trigger_activate()

    def on_configure(self, state):
        """Build the model, the stepper, the safety layer and the topics (the driver
        connects to its hardware); the loop does not run yet."""
        self.configure_error = None
        try:
            self._build()
        except (ValueError, ArithmeticError) as e:
            self.configure_error = e
            self.get_logger().error('configure failed: %s' % e)
            self._unbuild()
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info('configured (inactive: no loop yet, no torque)')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        """Start the loop (at the first activation) and apply the commands from the next
        period on."""
        self.active = True
        self.get_logger().info('activated: %s, applying commands' % (
            'loop running' if self.looping else 'the loop starts once the graph connects'))
        self.guard.publish(DiagnosticStatus.OK, 'active', 'walker_sim active: applying the '
                           'commands')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        """The safe state: zero torque on both hips from the next period on, commands not
        applied; the walker goes on passively (the physics does not stop)."""
        self.active = False
        self.get_logger().warning('deactivated: safe state, zero torque, commands not '
                                  'applied')
        if self.guard is not None:
            self.guard.publish(DiagnosticStatus.WARN, 'inactive', 'walker_sim inactive: '
                               'zero torque on both hips, commands not applied')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        """Back to unconfigured: drop the topics and the model; not while the loop runs
        (a run cannot be taken apart under its loop: shut down instead)."""
        if self.looping:
            self.get_logger().error('cleanup refused: the loop is running; shut down the '
                                    'node instead')
            return TransitionCallbackReturn.FAILURE
        self._unbuild()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        """Zero torque, and the run ends at the next period (its final report says so)."""
        self.active = False
        self.stop_requested = True
        return TransitionCallbackReturn.SUCCESS

    def _build(self):
        o = self.opts
        n_end = self.schedule.n_end
        ring = max(min(o.qos_depth, 100000), 16)
        self.commands = (CommandBuffer(LEGS, ring=ring) if self.fwd_mode is None else
                         ForwardCommandBuffer(LEGS, ring, HIP_MOMENT_SIGN, self.fwd_mode,
                                              measure_from=self.schedule.n_warm))
        self.latencies = LatencyLog()   # handed out with each crossing (the monitor's)
        self._read = (True, True, True)     # /walker/state, /clock, /walker/markers read?
        self.timing = timing.recorder(self.timing_opts, None if n_end is None else n_end + 1)
        self._wake = None           # future completed when period _want's commands are in
        self._want = 0
        self._executor = None       # what waiting spins (run, acquire)
        self._cpu0 = 0.0            # process CPU time when the loop started
        self._missing = ''          # what the graph lacks for the loop to start
        self._make_topics(o)
        y0 = self._initial_state()
        start = (dataclasses.replace(self.walker_params, slope=o.warmup_slope)
                 if self.schedule.n_warm > 0 else self.walker_params)
        # the cheaper over the run (pays_to_bind: an open-ended or long run binds), either
        # mode (25 us a call saved: 2.5 % of a realtime period); the same numbers either way
        bound = pays_to_bind(None if n_end is None else n_end + 1)
        self.walker = WalkerStepper(start, self.h, y0, rtol=o.rtol, bound=bound)
        self.watchdog = GaitWatchdog(self.walker.model.fall_height)
        self.guard = SafetyGuard(self, LEGS, self.subs[:2], self.walker_params.leg_length,
                                 HIP_MOMENT_SIGN, self.safety_params)
        self.driver = SimDriver(self.schedule, self.walker, self.watchdog, self.commands,
                                self.guard, self._host(), self.walker_params,
                                HIP_MOMENT_SIGN, timing=self.timing,
                                disturber=PeriodDisturber(self.h,
                                                          self.dist_opts.disturbance()))
        # compile the bound integrator (or load the cached one) now, not inside the loop
        WalkerStepper(start, self.h, y0, rtol=o.rtol, bound=bound).step(0.0, 0.0)

    def _host(self) -> Host:
        """The node as the driver's host: waiting spins the executor, the rest are
        messages."""
        return Host(wait=self._wait_for_commands,
                    poll=lambda: self._executor.spin_once(timeout_sec=0.0),
                    active=lambda: self.active, stop_requested=lambda: self.stop_requested,
                    publish_sample=self._publish_sample,
                    publish_crossing=self._publish_crossing,
                    stale_command=self._stale_command, deadline_miss=self._deadline_miss,
                    publish_disturbance=self.disturb.publish)

    @property
    def closed(self) -> bool:
        """The loop is closed: the CPGs' moments are applied."""
        return self.driver is not None and self.driver.closed

    def _unbuild(self):
        """Destroy what _build made (whatever of it exists)."""
        if self.guard is not None:
            self.guard.close()
        self.disturb.close()
        for name in ('pub_js', 'pub_ws', 'pub_clock', 'pub_cross', 'pub_diag', 'pub_markers',
                     'pub_tf_static'):
            pub = getattr(self, name, None)
            if pub is not None:
                self.destroy_publisher(pub)
            setattr(self, name, None)
        for sub in getattr(self, 'subs', None) or []:
            self.destroy_subscription(sub)
        self.subs = []
        self.walker = self.guard = self.driver = None

    def _make_topics(self, o):
        self._js = JointState(name=list(JOINT_NAMES))
        self._js_bytes = cdr.JointStateEncoder(JOINT_NAMES) if o.fast_codec else None
        self._ws = WalkerState()
        self._energy = np.zeros(3)
        self._clock_msg = Clock()
        depth = o.qos_depth
        self.pub_js = self.create_publisher(JointState, '/joint_states', sample_qos(depth))
        self.pub_ws = self.create_publisher(WalkerState, '/walker/state', sample_qos(depth))
        self.pub_clock = self.create_publisher(Clock, '/clock', sample_qos(depth))
        self.pub_cross = self.create_publisher(SectionCrossing, '/gait/crossings',
                                               latched_qos(1000))
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.disturb.open()
        self.marker_every = (int(round(o.marker_period / self.h)) if o.marker_period > 0
                             else 0)
        self.pub_markers = None
        if self.marker_every:
            # as deep as the other sample topics: a recorder seconds behind loses nothing
            self.pub_markers = self.create_publisher(MarkerArray, '/walker/markers',
                                                     sample_qos(depth))
            # world -> ground for the markers' frame, latched as tf2's static broadcaster
            # does; published again when the slope in use changes
            from tf2_msgs.msg import TFMessage
            self.pub_tf_static = self.create_publisher(TFMessage, '/tf_static',
                                                       latched_qos(1))
            self._tf_slope = None
        if self.fwd_mode is not None:      # ros2_control: Float64MultiArray per hip
            self.fwd = ForwardInputs(self, depth)
            self.subs = self.fwd.subs + self.fwd.record_subs
        elif o.fast_codec:        # raw bytes, decoded by cpgwalk_common.cdr
            self._cmd_decoders = {leg: cdr.HipEffortCommandDecoder('%s_hip' % leg)
                                  for leg in LEGS}
            self.subs = [self.create_subscription(
                HipEffortCommand, '/cpg_%s/command' % leg,
                lambda b, leg=leg: self._on_command_bytes(leg, b), latched_qos(depth),
                raw=True) for leg in LEGS]
        else:
            self.subs = [self.create_subscription(
                HipEffortCommand, '/cpg_%s/command' % leg,
                lambda m, leg=leg: self._on_command(leg, m), latched_qos(depth))
                for leg in LEGS]

    # -- start-up -------------------------------------------------------------------------
    def _initial_state(self):
        cfg = LoopConfig(walker=self.walker_params, warmup=self.opts.warmup,
                         warmup_slope=self.opts.warmup_slope,
                         control_period=self.opts.control_period)
        if not self.use_cpg:
            cfg = dataclasses.replace(cfg, warmup_slope=self.walker_params.slope)
        if self.opts.initial_state == 'stored':
            y0, desc = stored_walker_state(cfg)
        else:
            y0, desc = initial_walker_state(cfg)
        self.get_logger().info('initial state: %s' % desc)
        return y0

    # -- parameters -----------------------------------------------------------------------
    def _on_set(self, params):
        new, reason = ros_params.check_changes(self.walker_params, params)
        if new is None:
            return ros_params.result(False, reason)
        safety, reason = ros_params.check_changes(self.safety_params, params)
        if safety is None:
            return ros_params.result(False, reason)
        self.safety_params = safety
        if self.guard is not None:
            self.guard.commit(safety)
        if new is not self.walker_params:
            self.walker_params = new
            if self.driver is None:         # not configured: configure uses them
                return ros_params.result(True)
            self.driver.change_params(new)  # applied at the next period boundary
            self.get_logger().info('parameters set: %s; applied from period %d' % (
                ', '.join('%s = %r' % (p.name, p.value) for p in params), self.walker.k))
        return ros_params.result(True)

    def _apply_pending(self):
        self.driver.apply_pending()

    # -- commands -------------------------------------------------------------------------
    def _on_command_bytes(self, leg, data):
        try:
            m = self._cmd_decoders[leg].decode(data)
        except cdr.CdrError as e:           # never applied; the type's own bytes decode
            self.malformed_commands[leg] += 1
            self.get_logger().error('a command for hip %s that does not decode: %s; ignored'
                                    % (leg, e), throttle_duration_sec=1.0)
            return
        self._on_command(leg, m)

    def _on_command(self, leg, m):
        self.guard.readmit(self._on_command)    # (held: their publisher's name came late)
        try:
            admitted = self.guard.admit(leg, m, self.commands, stamp_ns, self.h_ns)
        except Exception:
            # the graph queries fail once the context is shut down (Ctrl-C, SIGTERM while
            # a command was being handled): nothing to admit any more. Asked only then:
            # Context.ok() on every command cost 2 % of the composed graph's CPU.
            if self.context.ok():
                raise
            return
        if not admitted:
            return                  # refused, counted and reported (never applied)
        self.commands.put(leg, m.step, m.effort, m.feedback_step, stamp_ns(m.sample_received),
                          stamp_ns(m.published), time.time_ns(), self.walker.k)
        self.wake_if_complete()

    def wake_if_complete(self):
        """End a wait for commands once both of the period waited for are in."""
        if self._wake is not None and not self._wake.done() \
                and self.commands.have(self._want):
            self._wake.set_result(True)

    # -- publishing -----------------------------------------------------------------------
    def _publish_sample(self):
        k = self.walker.k
        t_ns = k * self.h_ns
        y = self.walker.y
        applied = self.guard.applied       # what the safety layer let through [N m]
        position = (float(y[wm.TH_L]), float(y[wm.TH_R]))       # JOINT_NAMES' order
        velocity = (float(y[wm.OM_L]), float(y[wm.OM_R]))
        effort = (applied['left'], applied['right']) if self.closed else (0.0, 0.0)
        if self.fwd is not None:        # ros2_control: joint efforts tau = sign M
            effort = (HIP_MOMENT_SIGN * effort[0], HIP_MOMENT_SIGN * effort[1])
        if self._js_bytes is not None:
            js = self._js_bytes.encode(t_ns, position, velocity, effort)
        else:
            js = self._js        # message objects are refilled: publish serialises them
            set_stamp(js.header.stamp, t_ns)
            js.position, js.velocity, js.effort = list(position), list(velocity), list(effort)
        self.commands.sample_published(k, time.time_ns())
        self.pub_js.publish(js)
        if self.closed:
            self.latencies.add(self.commands.applied['right'].latency,
                               self.commands.applied['left'].latency)
        if k % READER_CHECK == 0:
            self._read = tuple(self.opts.publish_unread or p.get_subscription_count() > 0
                               for p in (self.pub_ws, self.pub_clock, self.pub_markers or
                                         self.pub_ws))
        tick = self.marker_every and k % self.marker_every == 0
        if tick and self.walker.params.slope != self._tf_slope:   # latched: always
            self._tf_slope = self.walker.params.slope
            self.pub_tf_static.publish(ground_transform(t_ns, self._tf_slope))
        markers = tick and self._read[2]
        if self._read[0] or markers:
            ws = self._walker_state(k, t_ns, y)
            if self._read[0]:
                self.pub_ws.publish(ws)
        if self._read[1]:
            set_stamp(self._clock_msg.clock, t_ns)
            self.pub_clock.publish(self._clock_msg)
        if markers:
            self.pub_markers.publish(stick_figure(
                t_ns, self.walker.params.slope, (ws.x_hip, ws.y_hip),
                (ws.foot_x_right, ws.foot_y_right, ws.foot_x_left, ws.foot_y_left),
                (ws.stance_right, ws.stance_left)))

    def _walker_state(self, k, t_ns, y):
        return walker_state_msg.fill(self._ws, self._energy, self.walker, self.commands,
                                     self.guard.applied, self.closed,
                                     self.closed or not self.use_cpg, k, t_ns, y)

    def _publish_crossing(self, t, d, y):
        m = SectionCrossing()
        set_stamp(m.header.stamp, seconds_ns(t))
        m.time = float(t)
        m.direction = int(d)
        # passive walking (control: none) has no warm start: its strides count from t = 0
        m.loop_closed = self.closed or not self.use_cpg
        m.x_hip = float(y[wm.X_H])
        m.work_right, m.work_left = float(y[wm.W_HIP_R]), float(y[wm.W_HIP_L])
        m.energy_right, m.energy_left = float(y[wm.E_ABS_R]), float(y[wm.E_ABS_L])
        m.state_latency, m.command_latency, m.round_trip = self.latencies.take()
        m.deadline_misses = self.commands.misses
        self.pub_cross.publish(m)

    def diagnose(self, level, message, **values):
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=level, name='walker_sim', message=message,
                              hardware_id='walker_sim')
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.pub_diag.publish(arr)

    # -- the driver's host -----------------------------------------------------------------
    def _wait_for_commands(self, want, timeout):
        """Process callbacks until both commands of period ``want`` are in (None: never)
        or ``timeout`` steady seconds pass. One executor call: entering the EventsExecutor
        costs about 0.1 ms (scripts/micro_costs.py)."""
        self._want = want if want is not None else 1 << 62    # None: never complete
        self._wake = Future()
        self._executor.spin_until_future_complete(self._wake, timeout_sec=timeout)
        self._wake = None

    def _stale_command(self, k, message):
        self.get_logger().error(message)
        self.diagnose(DiagnosticStatus.WARN, message, period=k)

    def _deadline_miss(self, k, message, misses):
        self.diagnose(DiagnosticStatus.WARN, message, misses=misses)

    # -- the loop -------------------------------------------------------------------------
    def wait_for_graph(self, executor) -> bool:
        t0 = time.monotonic()
        while time.monotonic() - t0 < self.opts.connect_timeout:
            executor.spin_once(timeout_sec=0.02)
            self._missing = self._not_ready()
            if not self._missing:
                return True
        return False

    def _not_ready(self) -> str:
        """'' once the graph is there for the loop, else the first thing missing."""
        o = self.opts
        for pub, want in ((self.pub_js, o.min_subscribers), (self.pub_ws,
                          o.min_state_subscribers), (self.pub_clock, o.min_clock_subscribers)):
            if pub.get_subscription_count() < want:
                return '%s has %d of %d subscribers' % (pub.topic_name,
                                                        pub.get_subscription_count(), want)
        # (by name: the monitor reads /diagnostics too, so a count would not say it is his)
        if o.report_reader and not any(i.node_name == o.report_reader for i in
                                       self.get_subscriptions_info_by_topic('/diagnostics')):
            return '%s does not read /diagnostics' % o.report_reader
        if not self.use_cpg:
            return ''
        for sub in self.subs[:2]:
            if sub.get_publisher_count() < 1:
                return '%s has no publisher' % sub.topic_name
        # and the guard trusts them (commands that came before their node's name: judged now)
        return self.guard.publishers_ready(on_command=self._on_command)

    def wait_active(self, executor) -> bool:
        """Serve the lifecycle services until the node is active (False: it was shut
        down first)."""
        while not self.active:
            if self.stop_requested or not self.context.ok():
                return False
            executor.spin_once(timeout_sec=0.1)
        return True

    def run(self, executor) -> int:
        """Run the walker until ``duration`` is done; returns the exit code."""
        if not self.wait_active(executor):
            self.get_logger().info('shut down before it was activated')
            return exit_codes.OK
        self.looping = True
        if not self.wait_for_graph(executor):
            return self._not_connected()
        o = self.opts
        self.get_logger().info('graph connected; %s mode, h = %g s, warm start %g s'
                               % (o.mode, self.h, o.warmup))
        self._executor = executor
        self._cpu0 = time.process_time()        # this process's CPU over the loop
        end = self.driver.run()
        if end.verdict is not None:
            return self._stopped(executor, end.verdict)
        if end.stopped_at is not None:
            self.get_logger().warning('shut down (lifecycle) at period %d' % end.stopped_at)
        return self.finish(executor, end)

    def acquire(self, executor, k):
        """The commands (M_r, M_l) [N m] for period k (``SimDriver.acquire``), waiting on
        ``executor``."""
        self._executor = executor
        return self.driver.acquire(k)

    def advance(self, m_r, m_l):
        """Integrate the period with the moments held (``SimDriver.advance``); the
        watchdog's verdict or None."""
        return self.driver.advance(m_r, m_l)

    # -- the end --------------------------------------------------------------------------
    def _not_connected(self) -> int:
        msg = 'the graph did not connect within %g s: %s' % (self.opts.connect_timeout,
                                                             self._missing)
        self.get_logger().error(msg)
        self.diagnose(DiagnosticStatus.ERROR, msg, outcome='not_connected')
        return exit_codes.NOT_CONNECTED

    def _stopped(self, executor, verdict) -> int:
        """The walker fell or stalled: an ERROR status with the named outcome."""
        self.get_logger().error('the walker stopped: %s' % verdict.reason)
        self.diagnose(DiagnosticStatus.ERROR, 'the walker stopped: %s' % verdict.reason,
                      outcome=verdict.outcome.value, reason=verdict.reason,
                      t='%.6f' % verdict.t, periods=self.walker.k,
                      deadline_misses=self.commands.misses, **self.guard.summary(),
                      **self._interface_summary())
        self._flush(executor)
        return exit_codes.NO_GAIT

    def _interface_summary(self) -> dict:
        return {} if self.fwd is None else self.fwd.summary(self.h)

    def finish(self, executor, end) -> int:
        """``duration`` is done (or a lifecycle shutdown): the final report, then wait for
        the last messages."""
        c = self.commands
        valid, why, loop_wall = end.valid, end.invalid_reason, end.loop_wall
        self.diagnose(DiagnosticStatus.OK if valid else DiagnosticStatus.WARN,
                      'finished: %.3f s simulated%s' % (self.walker.t,
                                                        '' if valid else '; NOT VALID: ' + why),
                      outcome='finished', valid=str(valid).lower(), invalid_reason=why,
                      deadline_misses=c.misses, late_commands=c.late,
                      periods=self.walker.k, loop_wall_seconds='%.6f' % loop_wall,
                      loop_cpu_seconds='%.6f' % (time.process_time() - self._cpu0),
                      lookahead=c.lookahead,
                      wait_seconds='%.6f' % self.driver.wait_seconds,
                      malformed_commands=sum(self.malformed_commands.values()),
                      x_realtime='%.4f' % (self.walker.t / max(loop_wall, 1e-9)),
                      **self.guard.summary(), **self._interface_summary())
        self.get_logger().info('finished at t = %.3f s; deadline misses %d%s'
                               % (self.walker.t, c.misses, '' if valid else '; ' + why))
        self._flush(executor)
        return end.exit_code

    def _flush(self, executor):
        """Wait until every reliable reader acknowledged the last messages (a recorder
        may be seconds behind), for at most ACK_TIMEOUT in all."""
        t0 = time.monotonic()
        pubs = [self.pub_cross, self.pub_js, self.pub_ws, self.pub_clock, self.pub_diag]
        for pub in (self.pub_markers, self.disturb.pub):
            if pub is not None:
                pubs.append(pub)
        for pub in pubs:
            left = max(0.1, ACK_TIMEOUT - (time.monotonic() - t0))
            pub.wait_for_all_acked(Duration(seconds=left))
        executor.spin_once(timeout_sec=0.05)


def main(args=None):
    return run_node(WalkerSimNode, 'walker_sim', run=lambda node, ex: node.run(ex),
                    on_exit=lambda node: timing.save(
                        node.timing, node.timing_opts.timing_file, control_period=node.h,
                        closed_from=node.schedule.n_warm,
                        speed_factor=node.opts.speed_factor),
                    args=args, schemas=((SimNodeOptions, None), (WalkerParams, PAPER_RUN),
                                        (timing.LoopTimingOptions, None), (SafetyParams, None),
                                        (SimDisturbanceOptions, None)))


if __name__ == '__main__':
    sys.exit(main())
