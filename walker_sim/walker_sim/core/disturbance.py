"""Disturbances of the walker as named parts of the model (pure Python + numpy, no ROS).

Three disturbances, declared with their units and ranges in :class:`Disturbance` (the
parameter schema) and applied by the drivers through three entries of the kernel's
parameter vector (``walker_layout``: each foot's floor level h_r, h_l and the push F_x):

* a **step** in the floor of D metres (perpendicular to the slope, negative down) at stride
  N: the footfall whose level is assigned at stride N's section crossing and every
  footfall after it are D above the level before;
* a **push**: a horizontal force F [N] on the hip along x (the walking direction; negative
  pushes backwards) for ``push_duration`` seconds, starting at phase P of stride N:
  t_on = t_N + P T_{N-1}, with t_N stride N's section crossing and T_{N-1} the duration of
  the stride before it (the gait's period when there is none);
* **rough ground**: every footfall on a level of its own, the previous footfall's level
  plus an independent N(0, sigma^2) draw (``numpy.random.default_rng(seed)``, one draw
  per footfall in order: reproducible).

The floor rule. Foot j's contact (Eqs. A.1-A.2) is measured from its own level h_j. The
swing foot's level is assigned at the leg-passing crossing of the Poincare section
(theta_r - theta_l = 0, mid-swing, both directions): at the upward crossing the right leg
swings forward, at the downward one the left. So the level changes while that foot is in
the air and the stance foot's ground never moves under it. Footfall c (c = 0, 1, ...: the
crossings counted from stride 0's, which is c = 0, upward; stride N's is c = 2N) lands on

    h(c) = h(c - 1) + e_c,     e_c = D [c = 2 N_step] + sigma xi_c,   xi_c ~ N(0, 1),

h(-1) = 0 the level the walk starts on; e_c is the floor-height difference per step that
the Gait Sensitivity Norm takes as its input. The fall threshold follows the floor: the
hip falls when it goes below ``fall_height`` above the lower of the two levels.

A driver that changes a level between integrator calls calls :func:`resync_signs`: the
switching functions that depend on the levels (each foot's height above its floor, the
fall threshold) take the signs of the new levels before integration goes on, so the
integrator starts in the mode the new floor implies (a foot below its new level is in the
ground) instead of locating a crossing that happened between two calls. A force changes
no switching function; the integrator evaluates the right-hand side afresh at the start
of every call.
"""

import dataclasses
import math
from typing import List, Optional, Tuple

import numpy as np

from cpgwalk_common.schema import param, validate
from walker_sim.core import walker_layout as wl

#: largest |step| [m]: one leg length of the paper's walker (a larger step is no step)
MAX_STEP = 1.0
#: largest |push| [N] (1000 times the weight of the paper's walker)
MAX_PUSH = 1e4
#: largest rough-ground standard deviation [m]
MAX_ROUGH = 0.1


@dataclasses.dataclass(frozen=True)
class Disturbance:
    """The disturbances of one run (all off by default)."""

    step: float = param(0.0, 'm', 'Floor step D perpendicular to the slope, negative down: '
                        'the footfalls from stride step_at_stride on are D above the '
                        'level before.', -MAX_STEP, MAX_STEP)
    step_at_stride: int = param(0, '-', 'Stride whose section crossing assigns the first '
                                'footfall on the new level.', 0, 10 ** 9)
    push: float = param(0.0, 'N', 'Horizontal force F on the hip along the walking '
                        'direction, negative backwards.', -MAX_PUSH, MAX_PUSH)
    push_duration: float = param(0.1, 's', 'How long the push lasts.', 0.0, 10.0,
                                 low_open=True)
    push_at_stride: int = param(0, '-', 'Stride in which the push starts.', 0, 10 ** 9)
    push_phase: float = param(0.0, '-', 'Start of the push in stride push_at_stride, as a '
                              'fraction of the previous stride\'s period after its '
                              'section crossing.', 0.0, 1.0, high_open=True)
    rough: float = param(0.0, 'm', 'Rough ground: standard deviation sigma of the '
                         'floor-height difference per footfall (i.i.d. normal).', 0.0,
                         MAX_ROUGH)
    seed: int = param(0, '-', 'Seed of the rough ground\'s random levels.', 0, 2 ** 63 - 1)

    def __post_init__(self):
        validate(self)

    @property
    def active(self) -> bool:
        """True when any disturbance is on."""
        return self.step != 0.0 or self.push != 0.0 or self.rough > 0.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


NONE = Disturbance()


def resync_signs(events, t: float, y, p, s) -> None:
    """After the floor levels in p changed: the signs s of the level-dependent switching
    functions (both feet's heights above their floors, the fall threshold) from their
    values at (t, y) under p; a value of exactly 0 keeps its sign."""
    g = np.zeros(s.shape[0])
    events(t, np.ascontiguousarray(y[:], dtype=float), p, g)
    for i in (wl.G_YF_R, wl.G_YF_L, wl.G_FALL):
        if g[i] > 0.0:
            s[i] = 1.0
        elif g[i] < 0.0:
            s[i] = -1.0


class Schedule:
    """A :class:`Disturbance` as it unfolds along a walk: fed every section crossing
    (:meth:`crossing`), it keeps the two floor levels and says when the push is on.

    :param period_hint: the stride period [s] used for T_{N-1} when stride N = 0 has no
        stride before it in this walk (the gait's period).
    """

    def __init__(self, dist: Disturbance = NONE, period_hint: Optional[float] = None):
        self.dist = dist
        self.period_hint = period_hint
        self.rng = np.random.default_rng(dist.seed) if dist.rough > 0.0 else None
        self.floor = [0.0, 0.0]          # h_r, h_l [m]
        self.level = 0.0                 # the last footfall's level [m]
        self.footfalls: List[Tuple[float, int, float]] = []   # (t, leg, level) assigned
        self.differences: List[float] = []   # e_c per footfall [m]
        self.count = -1                  # crossings since stride 0's (-1: none yet)
        self.up_times: List[float] = []  # upward crossing times (armed or not)
        self.push_window: Optional[Tuple[float, float]] = None   # [t_on, t_off) [s]

    @property
    def started(self) -> bool:
        return self.count >= 0

    def crossing(self, t: float, direction: int, armed: bool = True) -> bool:
        """A section crossing at t (direction +1: the right leg passes forward and swings,
        -1: the left). Unarmed crossings (before the disturbed walk starts, e.g. during a
        warm start) only count for T_{N-1}. Returns True when a floor level changed."""
        if direction > 0:
            self.up_times.append(float(t))
        if not armed or (self.count < 0 and direction < 0):
            return False
        self.count += 1
        c = self.count
        stride = c // 2
        if direction > 0 and stride == self.dist.push_at_stride and self.dist.push != 0.0:
            prev = self._previous_period()
            t_on = float(t) + self.dist.push_phase * prev
            self.push_window = (t_on, t_on + self.dist.push_duration)
        e = 0.0
        if self.dist.step != 0.0 and c == 2 * self.dist.step_at_stride:
            e += self.dist.step
        if self.rng is not None:
            e += self.dist.rough * float(self.rng.standard_normal())
        leg = 0 if direction > 0 else 1
        new = self.level + e
        self.differences.append(e)
        self.level = new
        self.footfalls.append((float(t), leg, new))
        changed = self.floor[leg] != new
        self.floor[leg] = new
        return changed

    def _previous_period(self) -> float:
        if len(self.up_times) >= 2:
            return self.up_times[-1] - self.up_times[-2]
        if self.period_hint is None:
            raise ValueError('a push at stride 0 needs the period of the stride before '
                             'it (period_hint)')
        return float(self.period_hint)

    def push_at(self, t: float) -> float:
        """The push force at time t [N] (on over [t_on, t_off))."""
        w = self.push_window
        if w is None or not (w[0] <= t < w[1]):
            return 0.0
        return self.dist.push

    def next_push_change(self, t: float) -> float:
        """The next time after t at which the push switches on or off (inf: none)."""
        w = self.push_window
        if w is None:
            return math.inf
        for edge in w:
            if edge > t:
                return edge
        return math.inf

    def on_crossing(self, t: float, direction: int, p, armed: bool = True) -> bool:
        """:meth:`crossing`, and the floor levels and the push at t written into p when
        either changed there (a push at phase 0 switches on at the crossing itself, which no
        later switch time would). Returns True when a floor level changed (the caller then
        re-syncs the contact functions' signs)."""
        changed = self.crossing(t, direction, armed)
        push = self.push_at(t)
        if changed or push != p[wl.P_PUSH]:
            self.write(p, push)
        return changed

    def write(self, p, push: float) -> None:
        """Write the floor levels and the push into the kernel's parameter vector p."""
        p[wl.P_FLOOR_R] = self.floor[0]
        p[wl.P_FLOOR_L] = self.floor[1]
        p[wl.P_PUSH] = push
