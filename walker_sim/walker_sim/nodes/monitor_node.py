"""The gait monitor node: per-stride metrics and the loop's measured delays.

A thin ROS adapter over ``core.gait_metrics``: the exact Poincare-section crossings from
``/gait/crossings`` go into a :class:`StrideTracker` (the same one the offline closed loop
uses), so the published S, T, v, W, E_exp, eta and E_m equal the offline model's. The
latencies the walker measured for every applied command (carried by each crossing for the
periods since the previous one; with ``latency_source: walker_state`` read from the 1 kHz
``/walker/state`` instead, as before) are summarised per stride: p50/p99 of sample -> CPG
and CPG -> walker, the smallest slack left inside tau_c (tau_c minus the worst round trip)
and the deadline misses. Publishes
``cpg_msgs/GaitMetrics`` on ``/gait/metrics`` and a status per stride on ``/diagnostics``
(WARN when the stride had deadline misses, or in realtime a negative slack).

Recovery: every step or push on ``/walker_sim/disturbance`` is watched
(``core.recovery``) until the strides are back within ``recovery_tol`` of the gait before
it, or the walker falls (walker_sim's final ERROR on ``/diagnostics``); the outcome is one
status ``monitor/recovery`` on ``/diagnostics`` (OK recovered, with the strides it took and
the extra energy; ERROR fell; WARN not recovered), its key-values ``outcome``, ``kind``,
``magnitude``, ``stride``, ``time`` (when the disturbance took effect [s]), ``strides``,
``extra_energy`` [J] and ``extra_cost`` [J/(kg m)].
"""

import math
import sys

from cpg_msgs.msg import Disturbance, GaitMetrics, SectionCrossing, WalkerState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.node import Node

from cpgwalk_common.ros import params as ros_params
from cpgwalk_common.ros.node_main import run_node
from cpgwalk_common.ros.qos import best_effort_qos, latched_qos
from walker_sim.core.gait_metrics import Crossing, StrideTracker, converged
from walker_sim.core.recovery import RecoveryTracker
from walker_sim.node_options import MonitorOptions


def percentiles(values, qs=(50.0, 99.0)):
    """The qs percentiles of the finite values (NaN each when there is none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return tuple(math.nan for _ in qs)
    return tuple(float(x) for x in np.percentile(v, qs))


class MonitorNode(Node):
    """Gait metrics per stride (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('monitor', **kwargs)
        self.opts = ros_params.declare(self, MonitorOptions)
        self.tracker = StrideTracker(self.opts.total_mass)
        self.lat_state, self.lat_cmd, self.round_trip = [], [], []
        self.misses_total = 0
        self.misses_at_stride = 0
        self.pub = self.create_publisher(GaitMetrics, '/gait/metrics', latched_qos())
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(SectionCrossing, '/gait/crossings', self._on_crossing,
                                 latched_qos())
        self.recovery = RecoveryTracker(self.opts.recovery_tol)
        self.create_subscription(Disturbance, '/walker_sim/disturbance', self._on_disturbance,
                                 latched_qos())
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)
        self.from_crossings = self.opts.latency_source == 'crossings'
        if not self.from_crossings:
            # best effort: a lost state only drops one latency sample, and a best-effort
            # reader spares the 1 kHz walker the acknowledgements
            self.create_subscription(WalkerState, '/walker/state', self._on_state,
                                     best_effort_qos(self.opts.qos_depth))

    def _on_state(self, m):
        if not m.loop_closed:
            return
        self.lat_state += [m.state_latency_right, m.state_latency_left]
        self.lat_cmd += [m.command_latency_right, m.command_latency_left]
        self.round_trip += [m.round_trip_right, m.round_trip_left]
        self.misses_total = m.deadline_misses

    def _on_crossing(self, m):
        if not m.loop_closed:
            return
        if self.from_crossings:     # the periods since the previous crossing
            self.lat_state.extend(m.state_latency)
            self.lat_cmd.extend(m.command_latency)
            self.round_trip.extend(m.round_trip)
            self.misses_total = m.deadline_misses
        last = self.tracker.last_crossing_time
        if last is not None and m.time <= last:
            # sim time went back: a new walker run; start over
            self.get_logger().warn('crossing at t = %.3f s after one at %.3f s: a new run; '
                                   'starting the stride count over' % (m.time, last))
            self.tracker = StrideTracker(self.opts.total_mass)
            last = None
        if last is None and m.direction > 0:
            # the first stride starts here: the loop statistics count from now on
            self.lat_state, self.lat_cmd, self.round_trip = [], [], []
            self.misses_at_stride = self.misses_total
        st = self.tracker.add(Crossing(m.time, int(m.direction), m.x_hip, m.work_right,
                                       m.work_left, m.energy_right, m.energy_left))
        if st is None:
            return
        out = GaitMetrics()
        out.header.stamp = m.header.stamp
        out.stride_index = st.index
        out.t_start, out.t_end = st.t_start, st.t_end
        out.stride_length, out.stride_period, out.speed = st.S, st.T, st.v
        out.stride_frequency = st.f
        out.work_right, out.work_left, out.work = st.W_r, st.W_l, st.W
        out.energy_right, out.energy_left = st.E_r, st.E_l
        out.energy_expenditure = st.E_exp
        out.efficiency = st.eta
        out.cost_per_distance = st.E_m
        out.latency_state_p50, out.latency_state_p99 = percentiles(self.lat_state)
        out.latency_command_p50, out.latency_command_p99 = percentiles(self.lat_cmd)
        out.round_trip_p50, out.round_trip_p99 = percentiles(self.round_trip)
        rt = np.asarray(self.round_trip, dtype=float)
        rt = rt[np.isfinite(rt)]
        out.slack_min = self.opts.tau_c - float(rt.max()) if len(rt) else math.nan
        out.deadline_misses = self.misses_total - self.misses_at_stride
        out.converged = converged(self.tracker.strides, self.opts.convergence_tol)
        self.misses_at_stride = self.misses_total
        self.lat_state, self.lat_cmd, self.round_trip = [], [], []
        self.pub.publish(out)
        self._diagnose(out)
        self._recovered(self.recovery.stride(st))

    # -- recovery -------------------------------------------------------------------------
    def _on_disturbance(self, m):
        self.recovery.disturbance(m.kind, m.magnitude, m.time, m.stride)

    def _on_diagnostics(self, arr):
        for st in arr.status:
            if st.name == 'walker_sim' and st.level == DiagnosticStatus.ERROR and any(
                    kv.key == 'outcome' and kv.value not in ('finished', 'not_connected')
                    for kv in st.values):
                self._recovered(self.recovery.fall())

    def _recovered(self, ended):
        for w in ended:
            level = {'recovered': DiagnosticStatus.OK, 'fell': DiagnosticStatus.ERROR}.get(
                w.outcome, DiagnosticStatus.WARN)
            self.get_logger().info(w.message())
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            st = DiagnosticStatus(level=level, name='monitor/recovery', message=w.message(),
                                  hardware_id='monitor')
            st.values = [KeyValue(key=k, value=str(v)) for k, v in (
                ('outcome', w.outcome), ('kind', w.kind), ('magnitude', w.magnitude),
                ('stride', w.stride), ('time', repr(float(w.t))), ('strides', w.strides),
                ('extra_energy', '%.9g' % w.extra_energy),
                ('extra_cost', '%.9g' % w.extra_cost))]
            arr.status = [st]
            self.pub_diag.publish(arr)

    def _diagnose(self, out):
        level = DiagnosticStatus.OK
        msg = 'stride %d: S %.4f m, T %.4f s, eta %.2f %%' % (
            out.stride_index, out.stride_length, out.stride_period, out.efficiency)
        # a deadline miss breaks the delayed model; in realtime a negative slack (a round
        # trip longer than tau_c) is one on its way. In lockstep the walker runs ahead and
        # messages queue: a negative slack there is queueing, no fault.
        negative = self.opts.mode == 'realtime' and out.slack_min < 0.0
        if out.deadline_misses > 0 or negative:
            level = DiagnosticStatus.WARN
            msg += '; %d deadline misses, slack %.2f ms' % (out.deadline_misses,
                                                             1e3 * out.slack_min)
        arr = DiagnosticArray()
        arr.header.stamp = out.header.stamp
        st = DiagnosticStatus(level=level, name='monitor', message=msg, hardware_id='monitor')
        st.values = [KeyValue(key='deadline_misses', value=str(out.deadline_misses)),
                     KeyValue(key='slack_min', value='%.6f' % out.slack_min)]
        arr.status = [st]
        self.pub_diag.publish(arr)


def main(args=None):
    return run_node(MonitorNode, 'monitor', args=args, schemas=((MonitorOptions, None),))


if __name__ == '__main__':
    sys.exit(main())
