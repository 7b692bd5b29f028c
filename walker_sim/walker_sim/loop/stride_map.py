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

Newton and the multipliers work in the three slow coordinates s = [theta, omega_r,
omega_l] (:data:`SLOW_NAMES`). The other three, y_h, vx_h and vy_h, are the stance foot's
state in the stiff contact: the foot's penetration and velocity relative to its contact
point (:func:`contact_offsets`), which the contact forces slave to the slow state within
the stride. The map is not differentiable in them on the scale of a finite difference: the
one-sided damper of Eq. A.1 (B_y only while the foot moves down) switches off when the
stance foot starts to rise during unloading, at a time that depends very sensitively on
its creep (time constant B_y / K_y = 0.1 s, velocity near zero), and from then on the foot
rings undamped at sqrt(K_y / m), about 300 rad/s, until heel strike. A change of y_h by
1e-6 m shifts that ringing's phase at heel strike, so P(z) wiggles in y_h with an envelope
proportional to the change, the same at rtol 1e-8 and 1e-12 (it is the model, not the
integrator). Finite differences in the full z therefore gave multipliers that depended on
the step (0.71 to 0.85 at slope 6e-3, where the transient decays by 0.583 per stride).
Differences taken in s, with the contact offsets held (:func:`lift_slow`), agree with the
simulated decay to 1e-3 for steps from 1e-4 to 1e-7; the three contact directions have
multipliers of about zero and are left out. ``find_passive_fixed_point(..., coordinates='full')``
keeps the old six-coordinate Newton.

:class:`HalfStrideMap` is the map from the upward crossing to the downward one with the
legs swapped (the walker is symmetric), H; the stride map is P = H o H. A symmetric gait is
a fixed point of H, so Newton on H stays on the symmetric branch through the pitchfork
where the limping gaits branch off, and there the stride map's multipliers are the
squares of H's.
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
#: The slow section coordinates Newton and the multipliers use (indices into z).
SLOW_NAMES = ('theta', 'omega_r', 'omega_l')
SLOW_INDEX = (1, 4, 5)


def full_state(z) -> np.ndarray:
    """Full walker state on the section from the reduced coordinates z (x_h = 0)."""
    return WalkerModel.state(0.0, z[0], z[1], z[1], z[2], z[3], z[4], z[5])


def reduce_state(y) -> np.ndarray:
    """Reduced section coordinates of a full state on the section."""
    return np.array([y[wm.Y_H], 0.5 * (y[wm.TH_R] + y[wm.TH_L]), y[wm.VX_H], y[wm.VY_H],
                     y[wm.OM_R], y[wm.OM_L]])


def mirror(z) -> np.ndarray:
    """The reduced section state with the legs swapped (z = [..., omega_r, omega_l])."""
    z = np.asarray(z, float)
    return np.array([z[0], z[1], z[2], z[3], z[5], z[4]])


def contact_offsets(z, leg_length: float = 1.0) -> np.ndarray:
    """The stance (left) foot's state on the section: [sink below the ground [m], x and y
    velocity [m/s]]: y_h = l cos(theta) - sink, vx_h = -l cos(theta) omega_l + u_x,
    vy_h = -l sin(theta) omega_l + u_y."""
    th, om = z[1], z[5]
    return np.array([leg_length * np.cos(th) - z[0], z[2] + leg_length * np.cos(th) * om,
                     z[3] + leg_length * np.sin(th) * om])


def project_slow(z) -> np.ndarray:
    """The slow coordinates s = [theta, omega_r, omega_l] of a section state."""
    return np.array([z[1], z[4], z[5]])


def lift_slow(s, offsets, leg_length: float = 1.0) -> np.ndarray:
    """The section state with slow coordinates s and the stance foot's contact offsets
    (:func:`contact_offsets`); lift_slow(project_slow(z), contact_offsets(z)) == z."""
    th, om_r, om_l = s
    l = leg_length
    return np.array([l * np.cos(th) - offsets[0], th, -l * np.cos(th) * om_l + offsets[1],
                     -l * np.sin(th) * om_l + offsets[2], om_r, om_l])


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

    def next_stride(self, index: int = 0, sample_times=None, half: bool = False):
        """Integrate to the next upward section crossing.

        Returns (stride or None, kind, reason, samples). Strides start at the previous
        upward crossing, so the first call after :meth:`start` from a state off the
        section returns the partial stride to the first crossing (flagged by the caller).
        Falls and stalls are the :class:`GaitWatchdog`'s verdicts. With ``half`` it stops
        at the next downward crossing instead and returns that half-stride (T = T1,
        S = S1), its end state as it is (legs not swapped).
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
                if half:
                    yh = res.event_y[-1]
                    st = Stride(index, t0, t_half - t0, x_half - y0[wm.X_H], t_half - t0,
                                x_half - y0[wm.X_H], reduce_state(yh), yh.copy())
                    if x_half <= y0[wm.X_H]:
                        return st, 'stall', ('stall: the half-stride went backwards '
                                             '(S = %.4f m)' % (x_half - y0[wm.X_H])), pieces
                    return st, 'walking', '', pieces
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


class HalfStrideMap:
    """The half-stride map H: from the upward crossing to the downward one, legs swapped
    (:func:`mirror`), so that H(z) is again a state just after an upward crossing and the
    stride map is P = H o H. Called like :class:`StrideMap`; the strides it returns are
    half-strides (T, S of the half)."""

    def __init__(self, params: WalkerParams, rtol: float = 1e-10, **kw):
        self.sim = StrideSimulator(params, rtol=rtol, **kw)

    def __call__(self, z, k: int = 1):
        strides = []
        for i in range(k):
            self.sim.start(full_state(z), on_section=True)
            st, kind, reason, _ = self.sim.next_stride(i, half=True)
            if st is None or kind != 'walking':
                raise GaitError(reason or 'the half-stride map left the walking region')
            z = mirror(st.z_end)
            st.z_end = z
            strides.append(st)
        return z, strides


class GaitError(RuntimeError):
    """The stride map could not be evaluated (the walker fell or stalled)."""


@dataclasses.dataclass
class PeriodicGait:
    """A fixed point of the k-stride map, with its strides and Floquet multipliers."""

    z: np.ndarray
    period: int
    strides: List[Stride]
    multipliers: np.ndarray   # complex eigenvalues of DP^k (slow coordinates, see above)
    residual: float
    newton_iterations: int
    jacobian: Optional[np.ndarray] = None   # DP^k in the coordinates of the multipliers
    coordinates: str = 'slow'               # 'slow' (s = SLOW_NAMES) or 'full' (z)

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


def _leg_length(smap) -> float:
    return float(smap.sim.params.leg_length)


def slow_jacobian(smap, z, k: int = 1, rel_step: float = 1e-5, central: bool = False):
    """Finite-difference Jacobian of P^k in the slow coordinates s at z, the stance
    foot's contact offsets held at those of z (see the module docstring): forward
    differences (3 more evaluations of P^k), or central ones (6; error O(step^2) instead
    of O(step), for multipliers near a bifurcation, where the map is strongly curved).

    Returns (P^k(z), its strides, the 3 x 3 Jacobian ds'/ds)."""
    z = np.asarray(z, float)
    l = _leg_length(smap)
    f0, strides = smap(z, k)
    off = contact_offsets(z, l)
    s0 = project_slow(z)
    p0 = project_slow(f0)
    jac = np.zeros((3, 3))
    for j in range(3):
        ds = rel_step * max(abs(s0[j]), 0.1)
        sp = s0.copy()
        sp[j] += ds
        fj, _ = smap(lift_slow(sp, off, l), k)
        if central:
            sm_ = s0.copy()
            sm_[j] -= ds
            fm, _ = smap(lift_slow(sm_, off, l), k)
            jac[:, j] = (project_slow(fj) - project_slow(fm)) / (2.0 * ds)
        else:
            jac[:, j] = (project_slow(fj) - p0) / ds
    return f0, strides, jac


def _newton_step_limit(dz, z):
    """Damp wild steps: a Newton step larger than 20 % of the state is cut back."""
    lim = 0.2 * max(float(np.max(np.abs(z))), 0.1)
    big = float(np.max(np.abs(dz)))
    return dz * (lim / big) if big > lim else dz


def find_passive_fixed_point(smap, z0, k: int = 1, tol: float = 1e-10,
                     max_iter: int = 12, coordinates: str = 'slow',
                     multiplier_step: float = 1e-4) -> PeriodicGait:
    """Newton's method on P^k(z) - z = 0 from z0 (``smap`` a :class:`StrideMap` or a
    :class:`HalfStrideMap`).

    ``coordinates='slow'`` (default): steps in the slow coordinates (forward differences),
    the contact offsets of the next iterate taken from the map's output (where the contact
    has relaxed them); converged when every one of the six coordinates of P^k(z) - z is
    below tol. The multipliers are then those of central differences of relative step
    ``multiplier_step``: near the period doublings the map is so curved that forward
    differences of step 1e-5 put the multiplier 4e-4 off (1e-4: 4e-3), while central
    differences of step 1e-5 to 1e-3 agree to 5e-5 at rtol 1e-9 to 1e-11.
    ``'full'``: the former Newton with forward differences in all six coordinates.
    """
    if coordinates not in ('slow', 'full'):
        raise ValueError("coordinates = %r; allowed: 'slow', 'full'" % (coordinates,))
    slow = coordinates == 'slow'
    l = _leg_length(smap) if slow else 1.0
    z = np.asarray(z0, float).copy()
    res = np.inf
    for it in range(1, max_iter + 2):
        if slow:
            f0, strides, jac = slow_jacobian(smap, z, k)
        else:
            f0, strides, jac = stride_jacobian(smap, z, k)
        r = f0 - z
        res = float(np.max(np.abs(r)))
        if res < tol or (it > max_iter and res < 1e3 * tol):
            if slow and multiplier_step:
                _, _, jac = slow_jacobian(smap, z, k, rel_step=multiplier_step, central=True)
            return PeriodicGait(z, k, strides, np.linalg.eigvals(jac), res,
                                min(it, max_iter), jac, coordinates)
        if it > max_iter:
            break
        if slow:
            s0 = project_slow(z)
            ds = np.linalg.solve(jac - np.eye(3), -(project_slow(f0) - s0))
            ds = _newton_step_limit(ds, s0)
            z = lift_slow(s0 + ds, contact_offsets(f0, l), l)
        else:
            dz = np.linalg.solve(jac - np.eye(len(z)), -r)
            z = z + _newton_step_limit(dz, z)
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
