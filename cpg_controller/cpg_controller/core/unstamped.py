"""The CPG's side of the ros2_control contract (pure: no ROS): commands without stamps.

The stamped pipeline (README: "Timing") sends the command of period k + N as soon as the
sample of period k is in, stamped t_{k+N}, and the plant applies it over exactly that
period. An effort controller of ros2_control (effort_controllers/JointGroupEffortController)
takes a std_msgs/Float64MultiArray without a stamp and applies the newest value at its
next update, for as long as no other comes. So the CPG keeps the delay itself:

* it computes the command of period p = k + N from the sample of period k as before
  (``core.cpg_core.CpgStepper``) and keeps it in a :class:`ReleaseQueue`;
* it releases the command of period p when the sample of period p - ``lead`` arrives
  (default lead 1: a state read in the plant's cycle j reaches the controller during
  cycle j, and a command sent then acts from cycle j + 1, as ros2_control's controller
  manager reads, updates and writes once per cycle);
* so the command acting over [t_p, t_{p+1}) came from the sample of t_{p-N}: the feedback
  delay is tau_c = N h, held by the JointState stamps alone, if the reply makes it within
  one period. A later reply acts a period later (the delay is then tau_c + h), which only
  the plant can see (walker_sim measures it: ``feedback_delay_ms``).

:class:`FeedbackWatchdog` is the controller-side watchdog the forward controllers lack
(they keep the last command forever): no fresh joint state for ``cmd_timeout`` (steady
clock) trips it once; the node then publishes zero effort once and nothing more until
the joint states come back.
"""

import math
from typing import Dict, Optional, Tuple

class ReleaseQueue:
    """Commands computed ahead, per period, released when due (see the module docstring).

    :param lead: a command of period p goes out with the sample of period p - lead.
    """

    def __init__(self, lead: int = 1):
        if int(lead) < 1:
            raise ValueError('lead = %r; allowed: 1 or more periods' % (lead,))
        self.lead = int(lead)
        self._q: Dict[int, Tuple[float, int, int]] = {}
        self.dropped = 0        # commands overtaken before they were due (samples lost)

    def put(self, period: int, effort: float, feedback_step: int, received_ns: int = 0
            ) -> None:
        """The command of ``period``: M [N m] computed from the sample ``feedback_step``
        (-1: from the defined history), which the node received at ``received_ns``."""
        self._q[int(period)] = (float(effort), int(feedback_step), int(received_ns))

    def clear(self) -> None:
        """Forget every queued command (a re-synchronisation replaces them)."""
        self._q.clear()

    def due(self, sample: int) -> Optional[Tuple[int, float, int, int]]:
        """The sample of period ``sample`` arrived: the newest command due by now,
        (period, M, feedback_step, received_ns), or None. Older ones still queued are
        overtaken (the plant only ever applies the newest) and counted as dropped."""
        return self.take_through(sample + self.lead)

    def take_through(self, period: int) -> Optional[Tuple[int, float, int, int]]:
        """The newest queued command of a period <= ``period`` (removed with every older
        one), or None."""
        older = [p for p in self._q if p <= period]
        if not older:
            return None
        newest = max(older)
        for p in older:
            if p != newest:
                del self._q[p]
                self.dropped += 1
        return (newest,) + self._q.pop(newest)

    def __len__(self) -> int:
        return len(self._q)


class FeedbackWatchdog:
    """Trips once when the joint states stop (steady clock, seconds passed in).

    :param timeout: the longest time without a fresh joint state [s]; 0: off.
    """

    def __init__(self, timeout: float):
        if not (timeout >= 0.0 and math.isfinite(timeout)):
            raise ValueError('cmd_timeout = %r; allowed: a finite number of seconds >= 0 '
                             '(0: off)' % (timeout,))
        self.timeout = float(timeout)
        self.last = math.nan        # steady time of the last fresh joint state [s]
        self.tripped = False
        self.trips = 0

    def fresh(self, now: float) -> bool:
        """A fresh joint state at ``now``; True when this ends a trip."""
        self.last = now
        was, self.tripped = self.tripped, False
        return was

    def check(self, now: float) -> bool:
        """True exactly once per silence: the first check more than ``timeout`` after the
        last fresh joint state (never before the first one, never when off)."""
        if self.tripped or self.timeout == 0.0 or math.isnan(self.last):
            return False
        if now - self.last > self.timeout:
            self.tripped = True
            self.trips += 1
            return True
        return False
