"""Strides, the Poincare stride map, periodic gaits and their stability (pure, offline).

The Poincare section is "legs side by side while the right leg swings forward": the
switching function theta_r - theta_l crosses zero upwards. One stride (two steps) is the
time between two such crossings; S is the hip's advance along the ground over it, T its
duration and v = S / T. The crossing the other way (left leg passing) splits the stride
into its two half-strides, which differ for an asymmetric (limping) gait.

On the section theta_r = theta_l, and x_h does not matter (the ground is uniform), so the
stride map acts on z = [y_h, theta, vx_h, vy_h, omega_r, omega_l]. A periodic gait is a
fixed point of P^k (k = 1 for the ordinary gait); Newton's method finds it, and the
eigenvalues of DP^k at it (the Floquet multipliers) say whether it is stable (all inside
the unit circle).
"""

import dataclasses
from typing import List, Optional

import numpy as np

from walker_sim.core import walker_model as wm
from walker_sim.core.gait_watchdog import DEFAULT_MAX_STRIDE_TIME, GaitWatchdog
from walker_sim.core.radau import Radau
from walker_sim.core.radau_status import ST_RECORDS
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams

Z_NAMES = ('y_h', 'theta', 'vx_h', 'vy_h', 'omega_r', 'omega_l')


def full_state(z) -> np.ndarray:
    """Full walker state on the section from the reduced coordinates z (x_h = 0)."""
    return WalkerModel.state(0.0, z[0], z[1], z[1], z[2], z[3], z[4], z[5])


def reduce_state(y) -> np.ndarray:
    """Reduced section coordinates of a full state on the section."""
    return np.array([y[wm.Y_H], 0.5 * (y[wm.TH_R] + y[wm.TH_L]), y[wm.VX_H], y[wm.VY_H],
                     y[wm.OM_R], y[wm.OM_L]])


@dataclasses.dataclass
class Stride:
    """One stride between two upward section crossings."""

    index: int
    t_start: float    # [s]
    T: float          # stride period [s]
    S: float          # stride length: hip advance along the ground [m]
    T1: float         # first half-stride (right leg passing to left leg passing) [s]
    S1: float         # [m]
    z_end: np.ndarray  # reduced section state at the end of the stride
    y_end: np.ndarray  # full state at the end of the stride (quadratures included)
    work_hip: tuple = (0.0, 0.0)       # net work of each hip input over the stride [J]
    energy_hip: tuple = (0.0, 0.0)     # integral of |tau omega| per hip [J]
    ground_work: float = 0.0           # work of the ground on the walker [J]

    @property
    def v(self) -> float:
        return self.S / self.T

    @property
    def f(self) -> float:
        return 1.0 / self.T

    def as_dict(self) -> dict:
        return {'index': self.index, 't_start': self.t_start, 'T': self.T, 'S': self.S,
                'v': self.v, 'f': self.f, 'T1': self.T1, 'S1': self.S1,
                'T2': self.T - self.T1, 'S2': self.S - self.S1}


@dataclasses.dataclass
class WalkResult:
    """Outcome of a simulated walk."""

    strides: List[Stride]
    walks: bool            # False when it fell or stalled
    reason: str            # why it stopped walking ('' when it did not)
    kind: str              # 'walking', 'fall' or 'stall'
    t_end: float
    samples: Optional[np.ndarray] = None  # dense states at sample_times, when requested


class StrideSimulator:
    """Simulate the passive walker stride by stride (from any state)."""

    def __init__(self, params: WalkerParams, rtol: float = 1e-9,
                 max_stride_time: float = DEFAULT_MAX_STRIDE_TIME, **integrator_options):
        self.params = params
        self.model = WalkerModel(params)
        self.p = self.model.param_vector()
        self.rtol = rtol
        self.max_stride_time = max_stride_time
        self.integ = Radau(self.model, rtol=rtol, **integrator_options)

    def start(self, y0, t0: float = 0.0, on_section: bool = False) -> None:
        """Start from state y0; on_section marks y0 as lying on the section (just crossed)."""
        self.integ.reset(t0, y0, self.p)
        if on_section:
            self.integ.s[wm.G_SECTION] = 1.0

    def next_stride(self, index: int = 0, sample_times=None):
        """Integrate to the next upward section crossing.

        Returns (stride or None, kind, reason, samples). Strides start at the previous
        upward crossing, so the first call after :meth:`start` from a state off the
        section returns the partial stride to the first crossing (flagged by the caller).
        Falls and stalls are the :class:`GaitWatchdog`'s verdicts.
        """
        integ = self.integ
        t0 = integ.t
        y0 = integ.y.copy()
        watchdog = GaitWatchdog(self.model.fall_height, self.max_stride_time)
        watchdog.arm(t0, y0[wm.X_H])
        t_half, x_half = None, None
        pieces = []
        while True:
            res = integ.advance(t0 + self.max_stride_time, self.p, sample_times=sample_times,
                                max_records=1)
            if res.samples is not None and len(res.samples):
                pieces.append(res.samples)
                sample_times = sample_times[len(res.samples):]
            if res.status != ST_RECORDS:
                v = watchdog.status(res.status, res.t, integ.y, integ.s)
                if v is None:       # cannot happen: the call ends at t0 + max_stride_time
                    raise RuntimeError('integrator returned %d without a verdict' % res.status)
                return None, v.kind, v.reason, pieces
            if res.event_dir[-1] < 0:          # the left leg passes: half a stride
                t_half = res.t
                x_half = res.event_y[-1][wm.X_H]
                continue
            y1 = res.event_y[-1]
            if t_half is None:
                t_half, x_half = res.t, y1[wm.X_H]
            st = Stride(index, t0, res.t - t0, y1[wm.X_H] - y0[wm.X_H], t_half - t0,
                        x_half - y0[wm.X_H], reduce_state(y1), y1.copy(),
                        (y1[wm.W_HIP_R] - y0[wm.W_HIP_R], y1[wm.W_HIP_L] - y0[wm.W_HIP_L]),
                        (y1[wm.E_ABS_R] - y0[wm.E_ABS_R], y1[wm.E_ABS_L] - y0[wm.E_ABS_L]),
                        y1[wm.W_GROUND] - y0[wm.W_GROUND])
            v = watchdog.crossing(res.t, +1, y1[wm.X_H])
            if v is not None:
                return st, v.kind, v.reason, pieces
            return st, 'walking', '', pieces

    def walk(self, y0, n_strides: int, on_section: bool = False, sample_times=None,
             callback=None) -> WalkResult:
        """Simulate up to n_strides strides from y0 (the first, partial one is dropped
        unless y0 is on the section)."""
        self.start(y0, on_section=on_section)
        strides = []
        pieces = []
        first = not on_section
        ts = None if sample_times is None else np.asarray(sample_times, float)
        kind, reason = 'walking', ''
        while len(strides) < n_strides:
            st, kind, reason, pc = self.next_stride(len(strides), ts)
            for piece in pc:
                pieces.append(piece)
                ts = ts[len(piece):]
            if st is None:
                break
            if first:
                first = False
                continue
            strides.append(st)
            if callback is not None:
                callback(st)
            if kind != 'walking':
                break
        samples = np.concatenate(pieces) if pieces else None
        return WalkResult(strides, kind == 'walking', reason, kind, self.integ.t, samples)


class StrideMap:
    """The Poincare stride map z -> z' and its period-k iterates."""

    def __init__(self, params: WalkerParams, rtol: float = 1e-10, **kw):
        self.sim = StrideSimulator(params, rtol=rtol, **kw)

    def __call__(self, z, k: int = 1):
        """Apply the map k times. Returns (z_k, strides) or raises GaitError."""
        self.sim.start(full_state(z), on_section=True)
        strides = []
        for i in range(k):
            st, kind, reason, _ = self.sim.next_stride(i)
            if st is None or kind != 'walking':
                raise GaitError(reason or 'the stride map left the walking region')
            strides.append(st)
        return strides[-1].z_end, strides


class GaitError(RuntimeError):
    """The stride map could not be evaluated (the walker fell or stalled)."""


@dataclasses.dataclass
class PeriodicGait:
    """A fixed point of the k-stride map, with its strides and Floquet multipliers."""

    z: np.ndarray
    period: int
    strides: List[Stride]
    multipliers: np.ndarray   # complex eigenvalues of DP^k
    residual: float
    newton_iterations: int

    @property
    def T(self) -> float:
        return sum(s.T for s in self.strides) / self.period

    @property
    def S(self) -> float:
        return sum(s.S for s in self.strides) / self.period

    @property
    def v(self) -> float:
        return self.S / self.T

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


def stride_jacobian(smap: StrideMap, z, k: int = 1, rel_step: float = 1e-6):
    """Forward-difference Jacobian of P^k at z (columns scaled to each coordinate)."""
    z = np.asarray(z, float)
    f0, strides = smap(z, k)
    jac = np.zeros((len(z), len(z)))
    for j in range(len(z)):
        dz = rel_step * max(abs(z[j]), 0.1)
        zp = z.copy()
        zp[j] += dz
        fj, _ = smap(zp, k)
        jac[:, j] = (fj - f0) / dz
    return f0, strides, jac


def find_fixed_point(smap: StrideMap, z0, k: int = 1, tol: float = 1e-10,
                     max_iter: int = 12) -> PeriodicGait:
    """Newton's method on P^k(z) - z = 0 from z0."""
    z = np.asarray(z0, float).copy()
    for it in range(1, max_iter + 1):
        f0, strides, jac = stride_jacobian(smap, z, k)
        r = f0 - z
        res = float(np.max(np.abs(r)))
        if res < tol:
            return PeriodicGait(z, k, strides, np.linalg.eigvals(jac), res, it)
        dz = np.linalg.solve(jac - np.eye(len(z)), -r)
        # damp wild steps: a Newton step larger than 20 % of the state is cut back
        lim = 0.2 * max(float(np.max(np.abs(z))), 0.1)
        big = float(np.max(np.abs(dz)))
        if big > lim:
            dz *= lim / big
        z = z + dz
    f0, strides, jac = stride_jacobian(smap, z, k)
    res = float(np.max(np.abs(f0 - z)))
    if res < 1e3 * tol:
        return PeriodicGait(z, k, strides, np.linalg.eigvals(jac), res, max_iter)
    raise GaitError('Newton on the %d-stride map did not converge (residual %.2e after %d '
                    'iterations)' % (k, res, max_iter))


def detect_period(zs: List[np.ndarray], tol: float, periods=(1, 2, 4, 8)) -> int:
    """Smallest k with z_n close to z_{n-k} over the last strides, or 0 if none."""
    for k in periods:
        if len(zs) < 2 * k + 1:
            continue
        ok = all(np.max(np.abs(zs[-1 - i] - zs[-1 - i - k])) < tol for i in range(k))
        if ok:
            return k
    return 0
