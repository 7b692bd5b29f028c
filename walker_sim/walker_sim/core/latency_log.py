"""The loop's per-period latencies, kept from one section crossing to the next (pure).

walker_sim adds the latencies of the two commands it applied each closed-loop period and
hands the lists out with every crossing (``/gait/crossings``), where the monitor computes
the per-stride percentiles: the summary without a 1 kHz reader of ``/walker/state``.
"""

from typing import List, Tuple


class LatencyLog:
    """Latencies [s] since the last :meth:`take`, right and left leg interleaved."""

    def __init__(self):
        self.state: List[float] = []
        self.command: List[float] = []
        self.round_trip: List[float] = []

    def add(self, right, left) -> None:
        """One period: the ``Latency`` of the right and of the left leg's command."""
        self.state += (right.state, left.state)
        self.command += (right.command, left.command)
        self.round_trip += (right.round_trip, left.round_trip)

    def take(self) -> Tuple[List[float], List[float], List[float]]:
        """(state, command, round_trip) since the last take; starts empty again."""
        out = (self.state, self.command, self.round_trip)
        self.state, self.command, self.round_trip = [], [], []
        return out
