"""Recovery after a disturbance, stride by stride (pure Python, no ROS): what the monitor
reports for each disturbance walker_sim applies.

The gait before a disturbance at time t_d is the last stride that ended at or before t_d
(its period T_ref, length S_ref, expenditure E_ref and cost E_m,ref). The strides from the
first that ends after t_d are the disturbed ones; the walker is **recovered** at the first
of them whose period and length are both within the relative tolerance ``tol`` of the
gait's:

    |T_i - T_ref| <= tol T_ref   and   |S_i - S_ref| <= tol S_ref.

``strides`` is the number of disturbed strides before that one (0: the stride with the
disturbance was within tolerance already); the extra energy is what those strides cost
beyond the gait, sum_i (E_exp,i - E_ref) [J], and the extra cost of transport
sum_i (E_m,i - E_m,ref) [J/(kg m)] over the same strides. A fall or a stall before
recovery ends the watch as ``fell``. The tolerance is ``loop.limits.RECOVERY_TOL``'s 1 %
by default.
"""

import dataclasses
from typing import List, Optional

#: default relative tolerance of T and S for "recovered" (loop.limits.RECOVERY_TOL's)
RECOVERY_TOL = 0.01
#: give up watching after this many disturbed strides (reported as not recovered)
MAX_STRIDES = 200


@dataclasses.dataclass
class Recovery:
    """One disturbance's watch."""

    kind: str
    magnitude: float
    t: float                      # when it took effect [s]
    stride: int                   # the stride it belongs to
    ref: Optional[object] = None  # the gait's stride before it (core.gait_metrics.Stride)
    strides: int = 0              # disturbed strides so far out of tolerance
    extra_energy: float = 0.0     # [J]
    extra_cost: float = 0.0       # [J/(kg m)]
    outcome: str = 'watching'     # watching | recovered | fell | not_recovered

    @property
    def done(self) -> bool:
        return self.outcome != 'watching'

    def message(self) -> str:
        what = '%s %g %s at stride %d' % (self.kind, self.magnitude,
                                          'N' if self.kind == 'push' else 'm', self.stride)
        if self.outcome == 'recovered':
            return ('recovered from the %s in %d strides; extra energy %.4g J, extra E_m '
                    '%.4g J/(kg m)' % (what, self.strides, self.extra_energy,
                                       self.extra_cost))
        if self.outcome == 'fell':
            return 'fell after the %s, %d strides later' % (what, self.strides)
        return 'not recovered from the %s after %d strides' % (what, self.strides)


class RecoveryTracker:
    """Disturbances (:meth:`disturbance`) and strides (:meth:`stride`) in time order; each
    call returns the watches it ended."""

    def __init__(self, tol: float = RECOVERY_TOL, max_strides: int = MAX_STRIDES):
        self.tol = float(tol)
        self.max_strides = int(max_strides)
        self.last = None                  # the last stride seen
        self.watching: List[Recovery] = []
        self.finished: List[Recovery] = []

    def disturbance(self, kind: str, magnitude: float, t: float, stride: int) -> None:
        """A disturbance took effect at t (rough-ground footfalls are not watched)."""
        if kind == 'rough':
            return
        self.watching.append(Recovery(kind, magnitude, t, stride, ref=self.last))

    def stride(self, st) -> List[Recovery]:
        """A stride ended (``core.gait_metrics.Stride``)."""
        ended = []
        for w in self.watching:
            if st.t_end <= w.t:
                continue
            if w.ref is None:           # no stride before it: the first one is the gait
                w.ref = st
                continue
            if self._within(st, w.ref):
                w.outcome = 'recovered'
            else:
                w.strides += 1
                w.extra_energy += st.E_exp - w.ref.E_exp
                w.extra_cost += st.E_m - w.ref.E_m
                if w.strides >= self.max_strides:
                    w.outcome = 'not_recovered'
            if w.done:
                ended.append(w)
        self.last = st
        return self._end(ended)

    def fall(self) -> List[Recovery]:
        """The walker fell or stalled: every watch still open ends as a fall."""
        for w in self.watching:
            w.outcome = 'fell'
        return self._end(list(self.watching))

    def _within(self, st, ref) -> bool:
        return (abs(st.T - ref.T) <= self.tol * ref.T
                and abs(st.S - ref.S) <= self.tol * abs(ref.S))

    def _end(self, ended):
        self.watching = [w for w in self.watching if not w.done]
        self.finished += ended
        return ended
