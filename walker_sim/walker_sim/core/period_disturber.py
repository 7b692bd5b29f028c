"""A disturbance applied at control-period boundaries: the offline sampled loop's and
walker_sim's one implementation (pure Python + numpy, no ROS).

The sampled loop (``loop.sampled``) and the node graph (``core.sim_driver``) can change the
walker's parameter vector only between two control periods. A :class:`PeriodDisturber`
keeps a ``core.disturbance.Schedule`` (fed every section crossing) and, at the start of
each period k, writes what is due into the kernel's parameter vector:

* a floor level assigned at a section crossing inside period k - 1 applies from period k
  (the signs of the level-dependent switching functions resynchronised,
  ``disturbance.resync_signs``);
* the push acts over periods k_on <= k < k_off, k_on the first period at or after its
  start t_on and k_off - k_on = round(duration / h) (at least one period).

Each change is also reported as a :class:`Note` (what walker_sim publishes on
``/walker_sim/disturbance``). :meth:`PeriodDisturber.request` adds a step or a push while
the walk runs (walker_sim's ``~/disturb`` service): it is checked first and, refused,
changes nothing.
"""

import dataclasses
import math
from typing import List, NamedTuple, Optional, Tuple

from walker_sim.core import disturbance as dm
from walker_sim.core.disturbance import Disturbance, Schedule, resync_signs
from walker_sim.core.steps import HeelStrikeDetector

#: the kinds :meth:`PeriodDisturber.request` takes
KINDS = ('step', 'push')


class Note(NamedTuple):
    """A disturbance taking effect at a control period."""

    period: int          # k: from t_k = k h on
    stride: int          # the stride it belongs to (from the first after the loop closed)
    kind: str            # step | push | rough
    magnitude: float     # step, rough: the footfall's floor-height difference [m]; push [N]
    duration: float      # push: how long it acts [s] (whole periods); else 0
    floor: Tuple[float, float]   # (h_r, h_l) from this period on [m]


class PeriodDisturber:
    """A :class:`Disturbance` along a walk advanced period by period (see the module
    docstring).

    :param control_period: h [s].
    :param heel_strikes: also detect the heel strikes (``core.steps``) from the logged
        contact switches given to :meth:`contact`; needs ``walker`` (its leg length and
        omega_G).
    """

    def __init__(self, control_period: float, dist: Disturbance = dm.NONE,
                 walker=None, heel_strikes: bool = False):
        self.h = float(control_period)
        self.sched = Schedule(dist)
        self.hs = (HeelStrikeDetector(walker.leg_length, walker.omega_ground)
                   if heel_strikes else None)
        self.floor_due = False
        self._floor_notes: List[Tuple[int, str, float]] = []   # (stride, kind, e)
        self._push_noted: Optional[int] = None      # the k_on already noted

    # -- feeding ---------------------------------------------------------------------------
    def crossing(self, t: float, direction: int, armed: bool = True) -> None:
        """A section crossing inside the period just integrated."""
        if self.hs is not None:
            self.hs.crossing(direction)
        s = self.sched
        count = s.count
        changed = s.crossing(t, direction, armed=armed)
        if s.count != count:            # an armed crossing assigned a footfall's level
            c = s.count
            e = s.differences[-1]
            d = s.dist
            if d.step != 0.0 and c == 2 * d.step_at_stride:
                self._floor_notes.append((c // 2, 'step', e))
            elif d.rough > 0.0:
                self._floor_notes.append((c // 2, 'rough', e))
        if changed:
            self.floor_due = True

    def contact(self, t, index, sign, y, p) -> None:
        """A logged contact switch (for the heel strikes)."""
        if self.hs is not None:
            self.hs.contact(t, index, sign, y, p)

    # -- applying --------------------------------------------------------------------------
    def push_periods(self) -> Optional[Tuple[int, int]]:
        """(k_on, k_off): the push acts over periods k_on <= k < k_off; None before the
        push is placed."""
        w = self.sched.push_window
        if w is None:
            return None
        k_on = int(math.ceil(w[0] / self.h - 1e-9))
        return k_on, k_on + max(1, int(round(self.sched.dist.push_duration / self.h)))

    def period(self, k: int) -> int:
        """The first period after k at which the push switches (a batch ends there)."""
        kk = self.push_periods()
        for edge in (kk or ()):
            if edge > k:
                return edge
        return 2 ** 62

    def apply(self, integ, p, k: int) -> List[Note]:
        """Write the floor levels and the push due at period k into p (``integ``: the
        Radau integrator whose switching signs follow a new level); the changes that take
        effect at k."""
        kk = self.push_periods()
        on = kk is not None and kk[0] <= k < kk[1]
        self.sched.write(p, self.sched.dist.push if on else 0.0)
        notes = []
        floor = (self.sched.floor[0], self.sched.floor[1])
        if self.floor_due:
            resync_signs(integ.model.events, integ.t, integ.y, p, integ.s)
            self.floor_due = False
        for stride, kind, e in self._floor_notes:
            notes.append(Note(k, stride, kind, e, 0.0, floor))
        self._floor_notes = []
        if on and self._push_noted != kk[0]:
            self._push_noted = kk[0]
            d = self.sched.dist
            notes.append(Note(k, d.push_at_stride, 'push', d.push, (kk[1] - kk[0]) * self.h,
                              floor))
        return notes

    # -- live requests ---------------------------------------------------------------------
    @property
    def next_stride(self) -> int:
        """The first stride whose section crossing is still to come."""
        return self.sched.count // 2 + 1 if self.sched.started else 0

    def request(self, kind: str, magnitude: float, duration: float = 0.1,
                phase: float = 0.0, at_stride: int = 0, k: int = 0) -> Tuple[bool, str, int]:
        """A step or a push at stride ``at_stride`` (0: the next) while the walk runs
        (``k``: the period about to be integrated): (accepted, reason, stride). Refused
        (nothing changed) when a value is out of range, the stride has begun, or one of
        that kind is still to come or acting."""
        if kind not in KINDS:
            return False, 'kind = %r is not allowed; allowed: %s' % (kind, ' | '.join(KINDS)), 0
        nxt = self.next_stride
        stride = nxt if at_stride == 0 else int(at_stride)
        if stride < nxt:
            return False, ('at_stride = %d has begun already; allowed: 0 (the next) or >= %d'
                           % (at_stride, nxt)), stride
        if not (isinstance(magnitude, (int, float)) and math.isfinite(magnitude)) \
                or magnitude == 0.0:
            return False, ('magnitude = %r is not allowed; allowed: a finite non-zero %s'
                           % (magnitude, 'D [m], |D| <= %g' % dm.MAX_STEP if kind == 'step'
                              else 'F [N], |F| <= %g' % dm.MAX_PUSH)), stride
        d = self.sched.dist
        try:
            if kind == 'step':
                new = dataclasses.replace(d, step=float(magnitude), step_at_stride=stride)
            else:
                new = dataclasses.replace(d, push=float(magnitude),
                                          push_duration=float(duration),
                                          push_phase=float(phase), push_at_stride=stride)
        except ValueError as e:     # the schema's range, naming the field
            return False, str(e), stride
        busy = self._busy(kind, k)
        if busy:
            return False, busy, stride
        self.sched.dist = new
        if kind == 'push':
            self.sched.push_window = None
        return True, '', stride

    def _busy(self, kind: str, k: int) -> str:
        """Why a new one of ``kind`` cannot be taken now ('' if it can)."""
        d, s = self.sched.dist, self.sched
        if kind == 'step' and d.step != 0.0 and 2 * d.step_at_stride > s.count:
            return ('a step of %g m at stride %d is still to come; one step at a time'
                    % (d.step, d.step_at_stride))
        if kind == 'push' and d.push != 0.0:
            kk = self.push_periods()
            if (kk is None and 2 * d.push_at_stride > s.count) or \
                    (kk is not None and k < kk[1]):
                return ('a push of %g N at stride %d is still to come or acting; one push '
                        'at a time' % (d.push, d.push_at_stride))
        return ''
