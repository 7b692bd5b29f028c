"""The walker side's buffer of hip commands, with the loop's latency bookkeeping (pure).

The CPG nodes send each leg's command for period k ahead of time (the pipeline of N
periods; README: "Timing"). The walker puts every command that
arrives into this buffer (:meth:`CommandBuffer.put`), asks whether period k is complete
(:meth:`have`) and takes each leg's command for k when it integrates that period
(:meth:`take`): the fresh command, or the previous one held (zero-order hold) and counted
as a deadline miss. Times are integer nanoseconds of the system clock (comparable across
processes on one host); no ROS, no clock of its own: callers pass the times in.
"""

import math
from typing import Dict, List, NamedTuple, Sequence

NAN = math.nan
LEGS = ('right', 'left')


# NamedTuples, not frozen dataclasses: as immutable, and several of each are made every
# control period (a frozen dataclass's __init__ cost about 4 % of the composed graph's CPU)
class Latency(NamedTuple):
    """Transport latencies of one applied command [s] (NaN: not measured)."""

    state: float = NAN        # sample published by the walker -> received by the CPG
    command: float = NAN      # command published by the CPG -> received by the walker
    round_trip: float = NAN   # sample published -> its command received


NO_LATENCY = Latency()


class Applied(NamedTuple):
    """The command a leg applies over one period."""

    effort: float             # M [N m]
    step: int                 # the period the command was made for (held: an earlier one)
    latency: Latency
    fresh: bool               # False: the previous command held (a deadline miss)


class _Pending(NamedTuple):
    effort: float
    feedback_step: int        # the period of the sample it was computed from (-1: history)
    sample_received_ns: int   # when the CPG received that sample (0: history command)
    published_ns: int         # when the CPG published the command
    received_ns: int          # when the walker received it


class CommandBuffer:
    """Commands per leg and period, and what was applied (see the module docstring).

    :param ring: how many sample publication times are remembered for the round trip
        (at least the pipeline depth).
    """

    def __init__(self, legs: Sequence[str] = LEGS, ring: int = 10000):
        self.legs = tuple(legs)
        self._pending: Dict[str, Dict[int, _Pending]] = {leg: {} for leg in self.legs}
        self._queues = tuple(self._pending[leg] for leg in self.legs)     # for have()
        self.applied = {leg: Applied(0.0, 0, NO_LATENCY, False) for leg in self.legs}
        self.misses = 0           # leg-periods applied with a held command
        self.late = 0             # commands that arrived after their period was applied
        self.lookahead = 1        # N, learnt from the commands (step - feedback_step)
        self._sent = [0] * max(16, int(ring))

    def sample_published(self, k: int, wall_ns: int) -> None:
        """The walker published the sample of period k at wall time ``wall_ns``."""
        self._sent[k % len(self._sent)] = wall_ns

    def put(self, leg: str, step: int, effort: float, feedback_step: int,
            sample_received_ns: int, published_ns: int, received_ns: int,
            next_period: int) -> bool:
        """A command for period ``step`` arrived; ``next_period`` is the first period not
        yet applied. False (and counted as late) when its period is already past."""
        if step < next_period:
            self.late += 1
            return False
        self._pending[leg][step] = _Pending(effort, feedback_step, sample_received_ns,
                                            published_ns, received_ns)
        if sample_received_ns > 0:
            self.lookahead = max(1, int(step - feedback_step))
        return True

    def have(self, k: int) -> bool:
        """Both legs' commands for period k are in."""
        for pending in self._queues:
            if k not in pending:
                return False
        return True

    def missing(self, k: int) -> List[str]:
        """The legs whose command for period k is not in."""
        return [leg for leg in self.legs if k not in self._pending[leg]]

    def take(self, leg: str, k: int) -> Applied:
        """Leg's command for period k, or the previous one held (a deadline miss)."""
        c = self._pending[leg].pop(k, None)
        prev = self.applied[leg]
        if c is None:
            self.misses += 1
            self.applied[leg] = Applied(prev.effort, prev.step, NO_LATENCY, False)
            return self.applied[leg]
        if c.sample_received_ns > 0:
            sent = self._sent[c.feedback_step % len(self._sent)]
            lat = Latency((c.sample_received_ns - sent) * 1e-9,
                          (c.received_ns - c.published_ns) * 1e-9,
                          (c.received_ns - sent) * 1e-9)
        else:                     # a command of the defined history: no sample behind it
            lat = Latency(command=(c.received_ns - c.published_ns) * 1e-9)
        self.applied[leg] = Applied(c.effort, k, lat, True)
        return self.applied[leg]

    def drop(self, k: int) -> None:
        """Discard every leg's command for period k unapplied (walker_sim inactive: the
        safe state); not a deadline miss."""
        for leg in self.legs:
            self._pending[leg].pop(k, None)

    def queued(self, leg: str, step: int) -> bool:
        """A command for (leg, step) is waiting to be applied."""
        return step in self._pending[leg]
