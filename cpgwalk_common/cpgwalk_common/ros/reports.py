"""Event reports on /diagnostics that a node sends right after it started.

/diagnostics is volatile (as in ROS 2's diagnostic_updater): a message published before a
reader has matched the publisher is gone. A node that was just (re)started -- a respawned
CPG re-synchronising on its first sample -- may publish its report before discovery has
matched the orchestrator's reader, which then never hears of it (seen on a loaded
machine: the outage was reported as "not back by the end" while the walker applied the
node's commands again). :class:`EventReporter` publishes a report at once when the
publisher has a reader, else holds it and sends it as soon as one has matched, or when
``hold_s`` seconds have passed (then to whoever is there).
"""

from typing import List, Tuple

from rclpy.clock import Clock, ClockType

HOLD_S = 5.0            # how long a report waits for a reader
CHECK_PERIOD = 0.05     # s between checks while a report waits


class EventReporter:
    """``publish(arr)`` now, or as soon as ``pub`` has a reader (see the module docstring)."""

    def __init__(self, node, pub, hold_s: float = HOLD_S):
        self.node, self.pub, self.hold_s = node, pub, hold_s
        self._clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._waiting: List[Tuple[int, object]] = []    # (deadline ns, message)
        self._timer = None

    def publish(self, arr) -> None:
        if self.pub.get_subscription_count() > 0 and not self._waiting:
            self.pub.publish(arr)
            return
        deadline = self._clock.now().nanoseconds + int(self.hold_s * 1e9)
        self._waiting.append((deadline, arr))
        if self._timer is None:
            self._timer = self.node.create_timer(CHECK_PERIOD, self._flush, clock=self._clock)

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    def _flush(self) -> None:
        now = self._clock.now().nanoseconds
        if self.pub.get_subscription_count() == 0 and all(d > now for d, _ in self._waiting):
            return
        for _, arr in self._waiting:
            self.pub.publish(arr)
        self._waiting = []
        self._timer.cancel()
        self.node.destroy_timer(self._timer)
        self._timer = None
