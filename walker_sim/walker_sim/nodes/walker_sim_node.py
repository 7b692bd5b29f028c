"""The simulated walker node: a thin ROS adapter over ``core.walker_stepper.WalkerStepper``.

Owns sim time. Each control period k it publishes the sample of t_k = k h on
``/joint_states`` (theta, omega, and the M applied over the period that ended at t_k), ``/walker/state`` (the full state and
the loop's measured latencies) and ``/clock``; it then applies, over [t_k, t_{k+1}), the
commands stamped t_k from ``/cpg_left/command`` and ``/cpg_right/command`` (zero-order
hold, tau_j = -M_j: see the README on the sign of M_j) and reports every Poincare-section
crossing on ``/gait/crossings``. DESIGN section 3 is the timing model.

Modes: ``lockstep`` never steps past a command it lacks (it waits; after ``stale_timeout``
seconds of steady-clock waiting it reports a stale command on ``/diagnostics`` and holds
the previous one, counted as a deadline miss); ``realtime`` is paced by the wall clock
(times ``speed_factor``) and holds the previous command when one is late (a deadline miss).

Start-up: the passive gait with the run's K_h on ``warmup_slope`` and ``warmup`` seconds
of open loop (the CPGs are driven, their moments not applied), then the loop closes on
``slope``: the same warm start as ``cpgwalk closed-loop``. Exit codes: 0 when
``duration`` (closed-loop seconds, 0 = run until stopped) is done, 2 bad parameters,
3 the walker fell or stalled, 4 the graph did not connect.
"""

import dataclasses
import math
import sys
import time

import numpy as np
from rclpy.node import Node

from cpg_controller.ros import params as ros_params
from cpg_controller.core.cpg_core import HIP_MOMENT_SIGN
from cpg_controller.core.parameters import param, validate
from cpg_controller.ros.node_main import run_node
from cpg_controller.ros.qos import latched_qos, sample_qos
from walker_sim.core import walker_model as wm
from walker_sim.core.walker_params import WalkerParams
from walker_sim.core.walker_stepper import WalkerStepper

LEGS = ('right', 'left')
NAN = float('nan')


@dataclasses.dataclass(frozen=True)
class SimNodeOptions:
    """Node-level parameters of walker_sim (the physics are WalkerParams)."""

    control_period: float = param(1e-3, 's', 'Control period h: one sample and one command '
                                  'per leg per period.', 0.0, 0.1, low_open=True)
    mode: str = param('lockstep', '-', 'lockstep: wait for every command; realtime: paced '
                      'by the wall clock, late commands are deadline misses.',
                      choices=('lockstep', 'realtime'))
    speed_factor: float = param(1.0, '-', 'Realtime mode: sim seconds per wall second.',
                                0.0, 100.0, low_open=True)
    control: str = param('cpg', '-', 'cpg: apply the CPG commands after the warm start; '
                         'none: passive walking, commands are not waited for.',
                         choices=('cpg', 'none'))
    warmup: float = param(20.0, 's', 'Open-loop warm start before the loop closes.', 0.0,
                          1e4)
    warmup_slope: float = param(2.6e-3, 'rad', 'Slope of the passive gait during the warm '
                                'start.', -0.2, 0.2)
    duration: float = param(0.0, 's', 'Closed-loop sim time after the warm start; 0 runs '
                            'until stopped.', 0.0, 1e7)
    initial_state: str = param('passive_gait', '-', 'passive_gait: the stable passive gait '
                               'for (K_h, warmup_slope), found at start-up; stored: the '
                               'nearest stored passive fixed point.',
                               choices=('passive_gait', 'stored'))
    rtol: float = param(1e-8, '-', 'Integrator tolerance.', 1e-13, 1e-3)
    min_subscribers: int = param(2, '-', 'Start once /joint_states has this many '
                                 'subscribers (the two CPGs).', 0, 100)
    connect_timeout: float = param(60.0, 's', 'Give up when the graph has not connected '
                                   'after this long (steady clock).', 0.0, 1e4,
                                   low_open=True)
    stale_timeout: float = param(5.0, 's', 'Lockstep: report a command missing this long '
                                 '(steady clock) as stale and hold the previous one.', 0.0,
                                 1e4, low_open=True)
    qos_depth: int = param(10000, '-', 'History depth of the sample topics and of the '
                           'command subscriptions (>= N + 1; deep enough that a reader which '
                           'falls seconds behind, such as a recorder starting up, loses '
                           'nothing).', 1, 1000000)
    min_state_subscribers: int = param(1, '-', 'Start once /walker/state has this many '
                                       'subscribers (the monitor; 2 with a recorder).', 0,
                                       100)
    min_clock_subscribers: int = param(0, '-', 'Start once /clock has this many '
                                       'subscribers (1 with a recorder).', 0, 100)
    marker_period: float = param(0.04, 's', 'Sim-time period of the stick figure on '
                                 '/walker/markers (visualization_msgs/MarkerArray); 0: '
                                 'off.', 0.0, 10.0)

    def __post_init__(self):
        validate(self)


def _stamp(msg_stamp, ns):
    msg_stamp.sec, msg_stamp.nanosec = divmod(ns, 1_000_000_000)


def _ns(t):
    return t.sec * 1_000_000_000 + t.nanosec


class WalkerSimNode(Node):
    """The walker plant over real transport (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('walker_sim', **kwargs)
        from cpg_msgs.msg import HipEffortCommand, SectionCrossing, WalkerState
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        self.opts = ros_params.declare(self, SimNodeOptions)
        self.walker_params = ros_params.declare(self, WalkerParams)
        o = self.opts
        self.h = o.control_period
        self.h_ns = int(round(o.control_period * 1e9))
        if abs(self.h_ns - o.control_period * 1e9) > 1e-3:
            raise ValueError('control_period = %r s is not a whole number of nanoseconds'
                             % o.control_period)
        n = o.warmup / self.h
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):
            raise ValueError('warmup = %g s is not a whole number of control periods'
                             % o.warmup)
        self.n_warm = int(round(n)) if o.control == 'cpg' else -1
        self.n_end = (int(round((o.warmup + o.duration) / self.h)) if o.duration > 0
                      else None)
        self.closed = False
        self._msg = {'cross': SectionCrossing, 'diag': DiagnosticArray}
        self._js = JointState(name=['left_hip', 'right_hip'])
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
        self.marker_every = (int(round(o.marker_period / self.h)) if o.marker_period > 0
                             else 0)
        self.pub_markers = None
        if self.marker_every:
            from visualization_msgs.msg import MarkerArray
            self.pub_markers = self.create_publisher(MarkerArray, '/walker/markers', 10)
        self.cmds = {leg: {} for leg in LEGS}
        self.subs = [self.create_subscription(
            HipEffortCommand, '/cpg_%s/command' % leg,
            lambda m, leg=leg: self._on_command(leg, m), latched_qos(depth)) for leg in LEGS]
        self.held = {leg: 0.0 for leg in LEGS}
        self.applied = {leg: (0.0, 0, NAN, NAN, NAN) for leg in LEGS}
        self.misses = 0
        self.late = 0
        self._miss_report = -1e9
        self._pub_wall = np.zeros(max(min(depth, 100000), 16), dtype=np.int64)
        self._pending_walker = None
        self.lookahead = 1          # N, learnt from the commands (step - feedback_step)
        self._last_up = None        # (t, x_hip) of the last upward section crossing
        self.max_stride_time = 10.0  # [s] as the offline loop: longer without a stride: stall
        self._wake = None           # future completed when period _want's commands are in
        self.wait_seconds = 0.0     # steady-clock time spent in the executor (waiting)
        self._want = 0
        y0 = self._initial_state()
        start = (dataclasses.replace(self.walker_params, slope=o.warmup_slope)
                 if self.n_warm > 0 else self.walker_params)
        self.walker = WalkerStepper(start, self.h, y0, rtol=o.rtol)
        # compile the bound integrator now (about 1.5 s), not inside the paced loop
        WalkerStepper(start, self.h, y0, rtol=o.rtol).step(0.0, 0.0)
        self.add_on_set_parameters_callback(self._on_set)

    # -- start-up -------------------------------------------------------------------------
    def _initial_state(self):
        from walker_sim.loop import closed_loop as cl
        from walker_sim.loop.passive_gait import default_initial_state
        cfg = cl.LoopConfig(walker=self.walker_params, warmup=self.opts.warmup,
                            warmup_slope=self.opts.warmup_slope,
                            control_period=self.opts.control_period)
        if self.opts.control == 'none':
            cfg = dataclasses.replace(cfg, warmup_slope=self.walker_params.slope)
        if self.opts.initial_state == 'stored':
            y0, _, desc = default_initial_state(cfg.warmup_walker)
        else:
            y0, desc = cl.initial_walker_state(cfg)
        self.get_logger().info('initial state: %s' % desc)
        return y0

    # -- parameters -----------------------------------------------------------------------
    def _on_set(self, params):
        new, reason = ros_params.check_changes(self.walker_params, params)
        if new is None:
            return ros_params.result(False, reason)
        if new is not self.walker_params:
            self.walker_params = new
            self._pending_walker = new      # applied at the next period boundary
            self.get_logger().info('parameters set: %s; applied from period %d' % (
                ', '.join('%s = %r' % (p.name, p.value) for p in params), self.walker.k))
        return ros_params.result(True)

    def _apply_pending(self):
        if self._pending_walker is None:
            return
        p = self._pending_walker
        if self.n_warm > 0 and not self.closed:
            p = dataclasses.replace(p, slope=self.opts.warmup_slope)
        self.walker.set_params(p)
        self._pending_walker = None

    # -- commands -------------------------------------------------------------------------
    def _on_command(self, leg, m):
        if not self.context.ok():
            return                  # shutting down
        now = time.time_ns()
        k = self.walker.k
        if m.step < k:
            self.late += 1          # it arrived after its period was applied (held)
            return
        self.cmds[leg][m.step] = (m.effort, _ns(m.sample_received), _ns(m.published), now,
                                  m.feedback_step)
        if m.sample_received.sec or m.sample_received.nanosec:
            self.lookahead = max(1, int(m.step - m.feedback_step))
        if self._wake is not None and not self._wake.done() and self._have(self._want):
            self._wake.set_result(True)

    def _take(self, leg, k):
        """The command for period k (and its latencies), or the held one (a miss)."""
        c = self.cmds[leg].pop(k, None)
        if c is None:
            self.misses += 1
            self.applied[leg] = (self.held[leg], self.applied[leg][1], NAN, NAN, NAN)
            return self.held[leg], False
        effort, received, published, here, fb = c
        if received > 0:
            sent = self._pub_wall[fb % len(self._pub_wall)]
            lat = ((received - sent) * 1e-9, (here - published) * 1e-9, (here - sent) * 1e-9)
        else:
            lat = (NAN, (here - published) * 1e-9, NAN)
        self.held[leg] = effort
        self.applied[leg] = (effort, k) + lat
        return effort, True

    def _have(self, k):
        return all(k in self.cmds[leg] for leg in LEGS)

    # -- publishing -----------------------------------------------------------------------
    def _publish_sample(self):
        k = self.walker.k
        t_ns = k * self.h_ns
        y = self.walker.y
        js = self._js            # message objects are refilled: publish serialises them
        _stamp(js.header.stamp, t_ns)
        js.position = [float(y[wm.TH_L]), float(y[wm.TH_R])]
        js.velocity = [float(y[wm.OM_L]), float(y[wm.OM_R])]
        js.effort = [self.applied['left'][0] if self.closed else 0.0,
                     self.applied['right'][0] if self.closed else 0.0]
        self._pub_wall[k % len(self._pub_wall)] = time.time_ns()
        self.pub_js.publish(js)
        ws = self._walker_state(k, t_ns, y)
        self.pub_ws.publish(ws)
        _stamp(self._clock_msg.clock, t_ns)
        self.pub_clock.publish(self._clock_msg)
        if self.marker_every and k % self.marker_every == 0:
            self.pub_markers.publish(self._markers(t_ns, y, ws))

    def _walker_state(self, k, t_ns, y):
        ws = self._ws
        _stamp(ws.header.stamp, t_ns)
        ws.step = k
        # one conversion of the state to Python floats (cheaper than indexing numpy 20 times)
        (x_h, y_h, th_r, th_l, vx, vy, om_r, om_l, w_g, w_r, w_l, e_r, e_l) = y.tolist()
        ws.x_hip, ws.y_hip, ws.vx_hip, ws.vy_hip = x_h, y_h, vx, vy
        ws.theta_right, ws.theta_left, ws.omega_right, ws.omega_left = th_r, th_l, om_r, om_l
        l = self.walker.params.leg_length
        ws.foot_x_right = x_h + l * math.sin(th_r)          # Eq. B.2
        ws.foot_y_right = y_h - l * math.cos(th_r)
        ws.foot_x_left = x_h + l * math.sin(th_l)
        ws.foot_y_left = y_h - l * math.cos(th_l)
        ws.stance_right, ws.stance_left = self.walker.model.stance_flags(self.walker.integ.s)
        e = self.walker.model.energy_into(y, self.walker.p, self._energy)
        ws.kinetic_energy = float(e[0])
        ws.potential_energy = float(e[1] + e[2])
        ws.ground_dissipated = -w_g
        ws.hip_work_right, ws.hip_work_left = w_r, w_l
        ws.energy_right, ws.energy_left = e_r, e_l
        ws.loop_closed = self.closed or self.opts.control == 'none'
        r, lft = self.applied['right'], self.applied['left']
        ws.moment_right, ws.moment_left = (r[0], lft[0]) if self.closed else (0.0, 0.0)
        ws.command_step_right, ws.command_step_left = r[1], lft[1]
        ws.state_latency_right, ws.command_latency_right, ws.round_trip_right = r[2:]
        ws.state_latency_left, ws.command_latency_left, ws.round_trip_left = lft[2:]
        ws.deadline_misses = self.misses
        return ws

    def _markers(self, t_ns, y, ws):
        """The walker as a stick figure in frame 'world' (z up, gravity -z): legs, hip,
        feet (green while in stance), and the sloped ground under it."""
        from geometry_msgs.msg import Point
        from std_msgs.msg import ColorRGBA
        from visualization_msgs.msg import Marker, MarkerArray
        a = self.walker.params.slope
        ca, sa = math.cos(a), math.sin(a)

        def world(x, yy):     # ground frame (x downhill along the ground, y normal) -> world
            return Point(x=x * ca + yy * sa, y=0.0, z=-x * sa + yy * ca)

        def marker(mid, mtype, scale, color, points=()):
            m = Marker()
            m.header.frame_id = 'world'
            _stamp(m.header.stamp, t_ns)
            m.ns = 'walker'
            m.id = mid
            m.type = mtype
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = scale
            m.color = ColorRGBA(r=color[0], g=color[1], b=color[2], a=1.0)
            m.points = list(points)
            return m
        hip = world(ws.x_hip, ws.y_hip)
        f_r = world(ws.foot_x_right, ws.foot_y_right)
        f_l = world(ws.foot_x_left, ws.foot_y_left)
        x0 = ws.x_hip
        out = MarkerArray()
        out.markers = [
            marker(0, Marker.LINE_STRIP, 0.01, (0.4, 0.4, 0.4),
                   [world(x0 - 2.0, 0.0), world(x0 + 2.0, 0.0)]),
            marker(1, Marker.LINE_LIST, 0.02, (0.85, 0.2, 0.2), [hip, f_r]),
            marker(2, Marker.LINE_LIST, 0.02, (0.2, 0.35, 0.85), [hip, f_l]),
        ]
        hm = marker(3, Marker.SPHERE, 0.12, (0.1, 0.1, 0.1))
        hm.pose.position = hip
        out.markers.append(hm)
        for mid, foot, stance in ((4, f_r, ws.stance_right), (5, f_l, ws.stance_left)):
            fm = marker(mid, Marker.SPHERE, 0.05,
                        (0.1, 0.7, 0.2) if stance else (0.6, 0.6, 0.6))
            fm.pose.position = foot
            out.markers.append(fm)
        return out

    def _publish_crossing(self, t, d, y):
        m = self._msg['cross']()
        _stamp(m.header.stamp, int(round(t * 1e9)))
        m.time = float(t)
        m.direction = int(d)
        # passive walking (control: none) has no warm start: its strides count from t = 0
        m.loop_closed = self.closed or self.opts.control == 'none'
        m.x_hip = float(y[wm.X_H])
        m.work_right, m.work_left = float(y[wm.W_HIP_R]), float(y[wm.W_HIP_L])
        m.energy_right, m.energy_left = float(y[wm.E_ABS_R]), float(y[wm.E_ABS_L])
        self.pub_cross.publish(m)

    def diagnose(self, level, message, **values):
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        arr = self._msg['diag']()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=level, name='walker_sim', message=message,
                              hardware_id='walker_sim')
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.pub_diag.publish(arr)

    # -- the loop -------------------------------------------------------------------------
    def _spin_until(self, executor, want, deadline):
        """Process callbacks until both commands of period ``want`` are in (None: never)
        or the steady clock passes ``deadline``. One executor call: entering the
        EventsExecutor costs about 0.1 ms (scripts/micro_costs.py)."""
        from rclpy.task import Future
        if want is not None and self._have(want):
            return
        self._want = want if want is not None else -1
        self._wake = Future()
        if want is None:
            self._want = 1 << 62        # never complete
        t0 = time.monotonic()
        executor.spin_until_future_complete(self._wake,
                                            timeout_sec=max(0.0, deadline - t0))
        self.wait_seconds += time.monotonic() - t0
        self._wake = None

    def wait_for_graph(self, executor) -> bool:
        o = self.opts
        t0 = time.monotonic()
        while time.monotonic() - t0 < o.connect_timeout:
            executor.spin_once(timeout_sec=0.02)
            ok = (self.pub_js.get_subscription_count() >= o.min_subscribers
                  and self.pub_ws.get_subscription_count() >= o.min_state_subscribers
                  and self.pub_clock.get_subscription_count() >= o.min_clock_subscribers)
            if o.control == 'cpg':
                ok = ok and all(s.get_publisher_count() >= 1 for s in self.subs)
            if ok:
                return True
        return False

    def run(self, executor) -> int:
        """Run the walker until ``duration`` is done; returns the exit code."""
        from diagnostic_msgs.msg import DiagnosticStatus
        o = self.opts
        if not self.wait_for_graph(executor):
            msg = ('the graph did not connect within %g s: /joint_states has %d of %d '
                   'subscribers, command publishers right/left %d/%d'
                   % (o.connect_timeout, self.pub_js.get_subscription_count(),
                      o.min_subscribers, self.subs[0].get_publisher_count(),
                      self.subs[1].get_publisher_count()))
            self.get_logger().error(msg)
            self.diagnose(DiagnosticStatus.ERROR, msg)
            return 4
        self.get_logger().info('graph connected; %s mode, h = %g s, warm start %g s'
                               % (o.mode, self.h, o.warmup))
        use_cpg = o.control == 'cpg'
        sign = HIP_MOMENT_SIGN
        realtime = o.mode == 'realtime'
        pace = self.h / o.speed_factor
        wall0 = time.monotonic()
        self._publish_sample()
        while self.n_end is None or self.walker.k < self.n_end:
            k = self.walker.k
            if use_cpg and k == self.n_warm and not self.closed:
                self.closed = True
                self.walker.set_params(self.walker_params)
            if use_cpg:
                if realtime:    # what arrived by now counts; later is a deadline miss
                    self._spin_until(executor, k, time.monotonic())
                elif not self._have(k):
                    # wait for period k, and collect the pipeline up to half its depth on
                    # the way, so that the executor is entered once per N/2 periods
                    t_wait = time.monotonic()
                    while not self._have(k):
                        self._spin_until(executor, k + max(0, self.lookahead // 2 - 1),
                                         time.monotonic() + 0.05)
                        if time.monotonic() - t_wait > o.stale_timeout:
                            missing = [leg for leg in LEGS if k not in self.cmds[leg]]
                            msg = ('stale command: no command for period %d (t = %.3f s) '
                                   'from cpg_%s within %g s; holding the previous one'
                                   % (k, k * self.h, '/cpg_'.join(missing), o.stale_timeout))
                            self.get_logger().error(msg)
                            self.diagnose(DiagnosticStatus.WARN, msg, period=k)
                            break
                m_r, ok_r = self._take('right', k)
                m_l, ok_l = self._take('left', k)
                if not (ok_r and ok_l) and realtime \
                        and time.monotonic() - self._miss_report > 1.0:
                    # at most one report per second (steady clock), with the running count
                    self._miss_report = time.monotonic()
                    self.diagnose(DiagnosticStatus.WARN, 'deadline miss at period %d '
                                  '(t = %.3f s): held the previous command; %d misses so '
                                  'far' % (k, k * self.h, self.misses), misses=self.misses)
            else:
                m_r = m_l = 0.0
            self._apply_pending()
            tau = (sign * m_r, sign * m_l) if self.closed else (0.0, 0.0)
            res = self.walker.step(*tau)
            for t, d, y in res.crossings:
                self._publish_crossing(t, d, y)
                if d > 0:
                    if self._last_up is not None and y[wm.X_H] <= self._last_up[1]:
                        res.status, res.message = -10, (
                            'the stride went backwards (S = %.4f m)'
                            % (y[wm.X_H] - self._last_up[1]))
                    self._last_up = (t, y[wm.X_H])
            counting = self.closed or o.control == 'none'
            t_close = self.n_warm * self.h if self.closed else 0.0
            since = max(self._last_up[0], t_close) if self._last_up is not None else t_close
            if counting and res.ok and self.walker.t - since > self.max_stride_time:
                res.status, res.message = -11, ('no stride completed within %g s'
                                                % self.max_stride_time)
            if not res.ok:
                reason = ('fall: the hip dropped below %.2f m at t = %.3f s'
                          % (self.walker.model.fall_height, self.walker.integ.t)
                          if res.status == 1 else
                          'stall: %s at t = %.3f s' % (res.message, self.walker.integ.t))
                if res.status == -4:
                    reason = ('stall: chattering contact at t = %.3f s (the walker came to '
                              'rest)' % self.walker.integ.t)
                self.get_logger().error('the walker stopped: %s' % reason)
                self.diagnose(DiagnosticStatus.ERROR, 'the walker stopped: %s' % reason)
                return 3
            if realtime:       # publish the next sample at its wall-clock time
                self._spin_until(executor, None, wall0 + (k + 1) * pace)
            self._publish_sample()
        loop_wall = time.monotonic() - wall0
        self.diagnose(DiagnosticStatus.OK, 'finished: %.3f s simulated' % self.walker.t,
                      deadline_misses=self.misses, late_commands=self.late,
                      periods=self.walker.k, loop_wall_seconds='%.6f' % loop_wall,
                      lookahead=self.lookahead,
                      wait_seconds='%.6f' % self.wait_seconds,
                      x_realtime='%.4f' % (self.walker.t / max(loop_wall, 1e-9)))
        self.get_logger().info('finished at t = %.3f s; deadline misses %d'
                               % (self.walker.t, self.misses))
        # the last messages must reach every reliable reader (a recorder may be seconds
        # behind): wait until they are acknowledged, for at most 10 s
        from rclpy.duration import Duration
        t0 = time.monotonic()
        for pub in (self.pub_cross, self.pub_js, self.pub_ws, self.pub_clock, self.pub_diag):
            left = max(0.1, 10.0 - (time.monotonic() - t0))
            pub.wait_for_all_acked(Duration(seconds=left))
        executor.spin_once(timeout_sec=0.05)
        return 0


def main(args=None):
    return run_node(WalkerSimNode, 'walker_sim', run=lambda node, ex: node.run(ex),
                    args=args)


if __name__ == '__main__':
    sys.exit(main())
