"""Heel strikes and steps from the integrator's event log (pure Python + numpy, no ROS).

A step runs from one heel strike to the next. The heel strike of leg j is the first
instant its foot enters stance (Appendix A: below its floor level and turning slower than
omega_G) after the section crossing at which leg j swings (upward crossing: the right
leg, downward: the left). A walker model built with ``log_contacts=True`` logs every
switch of the feet's contact functions with its exact time and state, so the heel strike
is known to the integrator's switch tolerance (1e-12 s), not to a sample spacing; the
integration is the same to the bit as without the log.

Step k (k >= 1) is the interval between heel strikes k - 1 and k: its duration ``time``
[s] and its ``length`` [m], the distance along the ground from the foot that struck at
k - 1 to the one that struck at k (x_fj = x_h + l sin theta_j at each strike; the stance
foot does not slip measurably: B_x = 1e6 N s/m).
"""

import dataclasses
from typing import List, Optional

import numpy as np

from walker_sim.core import walker_layout as wl


@dataclasses.dataclass(frozen=True)
class HeelStrike:
    t: float         # [s]
    leg: int         # 0 right, 1 left
    x_foot: float    # foot position along the ground [m]


@dataclasses.dataclass(frozen=True)
class Step:
    index: int
    t_start: float   # the heel strike that starts it [s]
    time: float      # duration [s]
    length: float    # [m]

    def as_dict(self) -> dict:
        return {'index': self.index, 't_start': self.t_start, 'time': self.time,
                'length': self.length}


class HeelStrikeDetector:
    """Heel strikes from the logged contact switches and the section crossings, fed in
    time order (:meth:`crossing`, :meth:`contact`)."""

    def __init__(self, leg_length: float, omega_ground: float):
        self.l = float(leg_length)
        self.omega_g = float(omega_ground)
        self.swinging = [False, False]
        self.strikes: List[HeelStrike] = []

    def crossing(self, direction: int) -> None:
        """A section crossing: the right leg swings after an upward one, the left after a
        downward one."""
        self.swinging[0 if direction > 0 else 1] = True

    def contact(self, t: float, index: int, sign: float, y, p) -> Optional[HeelStrike]:
        """A logged switch of contact function ``index`` (foot height or omega - omega_G of
        one leg) to ``sign`` at (t, y) under the parameter vector p."""
        leg = index // 3
        if leg > 1 or index % 3 == 2 or not self.swinging[leg]:
            return None
        th = y[wl.TH_R + leg]
        height = y[wl.Y_H] - self.l * np.cos(th) - p[wl.P_FLOOR_R + leg]
        slow = y[wl.OM_R + leg] - self.omega_g
        below = sign < 0 if index % 3 == 0 else height < 0.0
        turning = sign < 0 if index % 3 == 1 else slow < 0.0
        if not (below and turning):
            return None
        self.swinging[leg] = False
        hs = HeelStrike(float(t), leg, float(y[wl.X_H] + self.l * np.sin(th)))
        self.strikes.append(hs)
        return hs

    def feed(self, events, p) -> None:
        """Feed a list of logged events (t, index, direction, y) in time order: section
        crossings and contact switches; others are ignored."""
        for t, i, d, y in events:
            if i == wl.G_SECTION:
                self.crossing(d)
            elif i in (wl.G_YF_R, wl.G_OM_R, wl.G_YF_L, wl.G_OM_L):
                self.contact(t, i, d, y, p)

    def steps(self, since: float = -np.inf) -> List[Step]:
        """The steps between the heel strikes (those starting at or after ``since``)."""
        out = []
        hs = self.strikes
        for a, b in zip(hs[:-1], hs[1:]):
            if a.t >= since:
                out.append(Step(len(out), a.t, b.t - a.t, b.x_foot - a.x_foot))
        return out
