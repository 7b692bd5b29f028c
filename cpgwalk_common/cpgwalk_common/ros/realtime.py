"""A node's realtime settings applied on the node (ROS side): declared from
:class:`~cpgwalk_common.realtime_options.RealtimeOptions`, the host's part applied by
:func:`cpgwalk_common.realtime.apply_host`, garbage collection moved out of the callbacks
onto a timer (:class:`GcTimer`), and refusals logged and reported on ``/diagnostics``."""

import gc
import sys
import time
from typing import List

from cpgwalk_common.realtime import apply_host, HostOps, Setting
from cpgwalk_common.realtime_options import RealtimeOptions

FULL_EVERY = 60        # every 60th collection is a full one (generation 2)
REPORT_HOLD = 30.0     # [s] the refusals wait this long on /diagnostics for a reader


class GcTimer:
    """Garbage collection out of the callbacks: freeze, disable, collect on a timer: the
    young generations at each tick, everything at every :data:`FULL_EVERY`-th (what a
    node keeps for long, such as the monitor's strides, is scanned only then)."""

    def __init__(self, node, period: float):
        self.ticks = 0
        self.count = 0
        self.total = 0.0          # [s]
        self.longest = 0.0        # [s]
        gc.collect()
        gc.freeze()
        gc.disable()
        self.frozen = gc.get_freeze_count()
        self.timer = node.create_timer(period, self.collect)

    def collect(self) -> None:
        self.ticks += 1
        t0 = time.perf_counter()
        gc.collect(2 if self.ticks % FULL_EVERY == 0 else 1)
        dt = time.perf_counter() - t0
        self.count += 1
        self.total += dt
        self.longest = max(self.longest, dt)

    def summary(self) -> str:
        return ('%d collections, longest %.3f ms, mean %.3f ms (%d start-up objects frozen)'
                % (self.count, 1e3 * self.longest, 1e3 * self.total / max(self.count, 1),
                   self.frozen))


class Realtime:
    """A node's realtime settings: declared at construction, applied by :meth:`apply`."""

    def __init__(self, node):
        from cpgwalk_common.ros import params as ros_params
        self.node = node
        self.opts = ros_params.declare(node, RealtimeOptions)
        self.settings: List[Setting] = []
        self.gc = None

    def apply(self, ops: HostOps = None) -> List[Setting]:
        """Apply every setting asked for; log (and report) each, refusals as warnings."""
        log = self.node.get_logger()
        self.settings = apply_host(self.opts, ops)
        if self.opts.gc_period > 0:
            self.gc = GcTimer(self.node, self.opts.gc_period)
            self.settings.append(Setting('gc_period', True, 'gc frozen (%d objects), '
                                         'collected every %g s from a timer'
                                         % (self.gc.frozen, self.opts.gc_period)))
        for s in self.settings:
            if s.ok:
                log.info('realtime: %s: %s' % (s.name, s.detail))
            else:
                log.warning('realtime: %s: %s' % (s.name, s.detail))
        if any(not s.ok for s in self.settings):
            # on /diagnostics as soon as a reader has matched (ros.reports: a report sent
            # before would be lost; a fixed delay was not enough on a loaded machine)
            from diagnostic_msgs.msg import DiagnosticArray
            from cpgwalk_common.ros.reports import EventReporter
            self._pub = self.node.create_publisher(DiagnosticArray, '/diagnostics', 10)
            self._reports = EventReporter(self.node, self._pub, hold_s=REPORT_HOLD)
            self._report()
        return self.settings

    def _report(self) -> None:
        refused = [s for s in self.settings if not s.ok]
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        name = self.node.get_name()
        st = DiagnosticStatus(level=DiagnosticStatus.WARN, name=name, hardware_id=name,
                              message='realtime settings refused by the host: %s' % '; '.join(
                                  '%s: %s' % (s.name, s.detail) for s in refused))
        st.values = [KeyValue(key='event', value='realtime_refused')] + [
            KeyValue(key=s.name, value=('applied: ' if s.ok else 'refused: ') + s.detail)
            for s in self.settings]
        arr.status = [st]
        self._reports.publish(arr)

    def close(self) -> None:
        """Log the collector's record (and turn automatic collection back on)."""
        if self.gc is not None:
            text = 'realtime: gc: %s' % self.gc.summary()
            if self.node.context.ok():
                self.node.get_logger().info(text)
            else:                   # shut down (Ctrl-C): /rosout is gone, the log is not
                print('[%s] %s' % (self.node.get_name(), text), file=sys.stderr, flush=True)
            gc.enable()
