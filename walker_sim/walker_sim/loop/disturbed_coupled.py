"""The continuous coupling's stride map with the floor levels (pure): what the closed
loop's Gait Sensitivity Norm differentiates, and a continuous-coupling walk on a
disturbed floor.

:class:`DisturbedCoupledStrideMap` is ``coupled_stride_map.CoupledStrideMap`` (the state
z: walker, both CPGs, the delay line) with the floor-height differences of the stride's
two footfalls as inputs, P(z, e_1, e_2), by the floor rule of ``core.disturbance`` and in
coordinates relative to the stance foot's level, as ``loop.disturbed.DisturbedStrideMap``
for the passive walker: at the start (upward crossing) the left foot stands on level 0
and the right foot's footfall is assigned e_1, at the downward crossing the left foot's is
assigned e_1 + e_2, and z's y_h at the end is measured from that level. The levels are the
walker's floor entries of the coupled model's parameter vector (the coupled right-hand
side is the walker's, ``walker_rhs_core``); after each change the level-dependent
switching signs are set afresh (``core.disturbance.resync_signs``). The contact functions
are logged (``EV_SWITCH_LOG``: the same integration) so the heel strikes are exact
(``core.steps``). With e_1 = e_2 = 0 the stride is the parent map's.
"""

import dataclasses

import numpy as np

from walker_sim.core import radau_status as rs
from walker_sim.core import walker_model as wm
from walker_sim.core.disturbance import resync_signs
from walker_sim.core.gait_watchdog import GaitWatchdog
from walker_sim.core.steps import HeelStrikeDetector
from walker_sim.core.walker_model import WalkerModel
from walker_sim.loop.coupled_stride_map import CoupledStrideMap
from walker_sim.loop.stride_map import GaitError


@dataclasses.dataclass
class CoupledMapStride:
    """One stride of :class:`DisturbedCoupledStrideMap`: the end state (relative to the
    stance level), the crossings' times, the heel strikes (t, x_foot) and the hip's
    advance S."""

    z_end: np.ndarray
    T: float
    T1: float
    strike_r: tuple
    strike_l: tuple
    S: float


class DisturbedCoupledStrideMap(CoupledStrideMap):
    """The continuous coupling's stride map with two floor-height inputs (see the module
    docstring); the constructor's arguments are the parent's."""

    def __init__(self, cfg, *args, **kwargs):
        super().__init__(cfg, *args, **kwargs)
        # a new array: Radau's ev_kind may be the model class's own
        self.integ.ev_kind = np.ascontiguousarray(
            WalkerModel(cfg.walker, log_contacts=True).event_kind, dtype=np.int64)

    def _set_floor(self, right: float, left: float) -> None:
        self.p[wm.P_FLOOR_R] = right
        self.p[wm.P_FLOOR_L] = left
        integ = self.integ
        resync_signs(self.model.events, integ.t, integ.y, self.p, integ.s)

    def disturbed_stride(self, z, e1: float = 0.0, e2: float = 0.0) -> CoupledMapStride:
        """One stride from z with the footfalls e1 (right) and e1 + e2 (left) above the
        stance level; GaitError when it falls or stalls."""
        cfg = self.cfg
        self.load(z)
        self._io[1] = 0
        self._set_floor(e1, 0.0)
        hs = HeelStrikeDetector(cfg.walker.leg_length, cfg.walker.omega_ground)
        hs.crossing(+1)
        watchdog = GaitWatchdog(self.model.walker.fall_height, cfg.max_stride_time)
        watchdog.arm(0.0, 0.0)
        try:
            te, ye, t_half = self._to_section(hs, watchdog, cfg.max_stride_time, e1 + e2)
        finally:
            self.seconds += self.integ.t
        self.strides += 1
        strikes = {s.leg: (s.t, s.x_foot) for s in hs.strikes}
        if t_half is None or 0 not in strikes or 1 not in strikes:
            raise GaitError('the disturbed stride has no two heel strikes')
        z1 = self.read(te, ye)
        z1[0] -= e1 + e2
        return CoupledMapStride(z1, te, t_half, strikes[0], strikes[1], float(ye[wm.X_H]))

    def _to_section(self, hs, watchdog, t_limit: float, left_level: float):
        """Integrate to the upward crossing, the left footfall's level set at the downward
        one, the contact switches to ``hs``: (t, y) at the crossing and the downward
        crossing's time (None: there was none)."""
        integ = self.integ
        t_half = None
        while True:
            status = self._run(t_limit, 1)
            ev = integ.recorded_events(int(self._io[0]))
            end = None
            for te, ie, de, ye in ev:
                if ie != wm.G_SECTION:
                    hs.contact(te, ie, de, ye, self.p)
                    continue
                hs.crossing(de)
                if de < 0:
                    t_half = te
                    self._set_floor(self.p[wm.P_FLOOR_R], left_level)
                else:
                    end = (te, ye)
            if end is not None:
                v = watchdog.crossing(end[0], +1, end[1][wm.X_H])
                if v is not None:
                    raise GaitError(v.reason)
                return end[0], end[1], t_half
            if status == rs.ST_RECORDS or (status == rs.ST_DONE and integ.t < t_limit):
                continue
            v = watchdog.status(status, integ.t, integ.y, integ.s)
            if v is None:
                v = watchdog.status(status, t_limit, integ.y, integ.s)
            raise GaitError(v.reason if v is not None else
                            'integration stopped: %s' % rs.message(status))
