"""The passive walker under disturbances: a walk, and the disturbed stride map (pure).

:func:`walk` simulates the passive walker stride by stride from a state on the section
(the gait's fixed point, typically) with a :class:`core.disturbance.Disturbance`: floor
levels change at the section crossings, the push switches on and off at its times (the
integrator stops there), and heel strikes are read off the event log (``core.steps``).

:class:`DisturbedStrideMap` is the stride map with the floor-height differences of the
stride's two footfalls as inputs, P(z, e_1, e_2), in coordinates relative to the stance
foot's level (the ground is the same everywhere up to its level, so the map is
autonomous): at the start (upward crossing) the stance (left) foot is on level 0 and the
right foot's next footfall is assigned level e_1; at the downward crossing the left foot's
is assigned e_1 + e_2; at the end the state's y_h is measured from that level again. It
returns the stride's end state and its events (heel strikes, crossings), which the Gait
Sensitivity Norm differentiates (``loop.gait_sensitivity``).
"""

import dataclasses
from typing import List, Optional

import numpy as np

from walker_sim.core import walker_model as wm
from walker_sim.core.disturbance import NONE, Disturbance, Schedule, resync_signs
from walker_sim.core.gait_watchdog import DEFAULT_MAX_STRIDE_TIME, GaitWatchdog
from walker_sim.core.radau import Radau
from walker_sim.core.radau_status import ST_DONE, ST_RECORDS
from walker_sim.core.steps import HeelStrikeDetector, Step
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import stride_map
from walker_sim.loop.stride_map import Stride


@dataclasses.dataclass
class DisturbedWalk:
    """What :func:`walk` did."""

    strides: List[Stride]
    steps: List[Step]
    walks: bool
    kind: str                 # 'walking', 'fall' or 'stall'
    reason: str
    t_end: float
    differences: List[float]  # floor-height difference of each footfall [m]
    footfalls: list           # (t, leg, level) of each assigned footfall
    end_state: Optional[np.ndarray] = None

    def as_dict(self) -> dict:
        return {'walks': self.walks, 'kind': self.kind, 'reason': self.reason,
                't_end': self.t_end, 'strides': [s.as_dict() for s in self.strides],
                'steps': [s.as_dict() for s in self.steps],
                'floor_differences': list(self.differences)}


class _Walker:
    """The integrator, the schedule and the heel-strike detector of one disturbed walk."""

    def __init__(self, params: WalkerParams, dist: Disturbance, period_hint, rtol,
                 max_stride_time):
        self.model = WalkerModel(params, log_contacts=True)
        self.p = self.model.param_vector()
        self.integ = Radau(self.model, rtol=rtol)
        self.sched = Schedule(dist, period_hint)
        self.hs = HeelStrikeDetector(params.leg_length, params.omega_ground)
        self.watchdog = GaitWatchdog(self.model.fall_height, max_stride_time)
        self.max_stride_time = max_stride_time

    def start(self, y0, t0: float = 0.0) -> None:
        """Start on the section at t0 (y0 just after an upward crossing): crossing 0."""
        integ = self.integ
        integ.reset(t0, y0, self.p)
        integ.s[wm.G_SECTION] = 1.0
        self.watchdog.arm(t0, y0[wm.X_H])
        self.on_crossing(t0, +1, integ.y)

    def on_crossing(self, t, d, y) -> None:
        self.hs.crossing(d)
        if self.sched.on_crossing(t, d, self.p):
            resync_signs(self.model.events, t, y, self.p, self.integ.s)

    def advance(self, t_limit: float):
        """Integrate to the next section crossing (or t_limit): (status, t, direction,
        state at the crossing or None)."""
        integ = self.integ
        while True:
            t_sw = self.sched.next_push_change(integ.t)
            res = integ.advance(min(t_limit, t_sw), self.p, max_records=1)
            self.hs.feed([(t, i, d, y) for t, i, d, y in zip(res.event_t, res.event_index,
                                                            res.event_dir, res.event_y)
                          if i != wm.G_SECTION], self.p)
            if res.status == ST_RECORDS:
                return res.status, res.t, int(res.event_dir[-1]), res.event_y[-1]
            if res.status == ST_DONE and res.t < t_limit:     # the push switched
                self.p[wm.P_PUSH] = self.sched.push_at(res.t)
                continue
            return res.status, res.t, 0, None


def walk(params: WalkerParams, y0, n_strides: int, dist: Disturbance = NONE,
         period_hint: Optional[float] = None, rtol: float = 1e-9,
         max_stride_time: float = DEFAULT_MAX_STRIDE_TIME) -> DisturbedWalk:
    """Walk up to n_strides strides from y0 on the section (just after an upward
    crossing: stride 0 starts there) under ``dist``; stops at a fall or a stall."""
    w = _Walker(params, dist, period_hint, rtol, max_stride_time)
    w.start(y0)
    integ = w.integ
    strides: List[Stride] = []
    t0, ya = integ.t, integ.y.copy()
    half = None
    verdict = None
    while len(strides) < n_strides:
        status, t, d, ye = w.advance(t0 + max_stride_time)
        if status != ST_RECORDS:
            verdict = w.watchdog.status(status, t, integ.y, integ.s)
            if verdict is None:
                verdict = w.watchdog.status(status, t0 + max_stride_time, integ.y, integ.s)
            break
        w.on_crossing(t, d, ye)
        verdict = w.watchdog.crossing(t, d, ye[wm.X_H])
        if d < 0:
            half = (t, ye[wm.X_H])
            continue
        strides.append(_stride(len(strides), t0, ya, t, ye, half))
        t0, ya, half = t, ye.copy(), None
        if verdict is not None:
            break
    kind = 'walking' if verdict is None else verdict.kind
    return DisturbedWalk(strides, w.hs.steps(), verdict is None, kind,
                         '' if verdict is None else verdict.reason, integ.t,
                         list(w.sched.differences), list(w.sched.footfalls), integ.y.copy())


def _stride(index, t0, y0, t1, y1, half) -> Stride:
    th, xh = (t1, y1[wm.X_H]) if half is None else half
    return Stride(index, t0, t1 - t0, y1[wm.X_H] - y0[wm.X_H], th - t0, xh - y0[wm.X_H],
                  stride_map.reduce_state(y1), y1.copy(),
                  (y1[wm.W_HIP_R] - y0[wm.W_HIP_R], y1[wm.W_HIP_L] - y0[wm.W_HIP_L]),
                  (y1[wm.E_ABS_R] - y0[wm.E_ABS_R], y1[wm.E_ABS_L] - y0[wm.E_ABS_L]),
                  y1[wm.W_GROUND] - y0[wm.W_GROUND])


@dataclasses.dataclass
class MapStride:
    """One stride of :class:`DisturbedStrideMap`: the end state (relative to the stance
    level), the section crossings' times, the heel strikes (t, x_foot) of the right and
    the left foot, and the hip's advance S (x_h at the end; it starts at 0)."""

    z_end: np.ndarray
    T: float
    T1: float
    strike_r: tuple
    strike_l: tuple
    S: float = float('nan')


class DisturbedStrideMap:
    """The passive stride map with the two footfalls' floor-height differences as inputs
    (see the module docstring)."""

    def __init__(self, params: WalkerParams, rtol: float = 1e-10,
                 max_stride_time: float = DEFAULT_MAX_STRIDE_TIME):
        self.params = params
        self.rtol = rtol
        self.max_stride_time = max_stride_time

    def __call__(self, z, e1: float = 0.0, e2: float = 0.0) -> MapStride:
        w = _Walker(self.params, NONE, None, self.rtol, self.max_stride_time)
        w.start(stride_map.full_state(z))
        # the footfalls: the right one at e1 above the stance level, then the left one
        w.sched.floor = [e1, 0.0]
        w.sched.write(w.p, 0.0)
        resync_signs(w.model.events, 0.0, w.integ.y, w.p, w.integ.s)
        t_half = None
        while True:
            status, t, d, ye = w.advance(self.max_stride_time)
            if status != ST_RECORDS:
                raise stride_map.GaitError('the disturbed stride map left the walking '
                                           'region (integrator status %d)' % status)
            w.hs.crossing(d)
            if d < 0:
                t_half = t
                w.sched.floor = [e1, e1 + e2]
                w.sched.write(w.p, 0.0)
                resync_signs(w.model.events, t, ye, w.p, w.integ.s)
                continue
            break
        strikes = {hs.leg: (hs.t, hs.x_foot) for hs in w.hs.strikes}
        if t_half is None or 0 not in strikes or 1 not in strikes:
            raise stride_map.GaitError('the disturbed stride has no two heel strikes')
        z1 = stride_map.reduce_state(ye)
        z1[0] -= e1 + e2
        return MapStride(z1, t, t_half, strikes[0], strikes[1], float(ye[wm.X_H]))

