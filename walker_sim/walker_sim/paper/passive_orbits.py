"""The passive walker's gaits as plain data, shared by the point functions of Figs. 3 to 5
(:mod:`walker_sim.paper.slope_points`, :mod:`walker_sim.paper.bifurcation_points`).

* :func:`walk_strides`: n strides from a section state, with the largest right-leg angle
  theta_r of each (from the dense output, refined by a parabola);
* :func:`orbit_summary`: a periodic gait as picklable data (T, S, v, its strides, the
  stride map's multipliers sorted by modulus);
* :class:`Branch`: a branch of fixed points (of the half-stride map H or of P^k) followed
  in slope by Newton, each solution kept for the plots;
* :func:`start_state`, :func:`section_state`, :func:`genuine_period`: a chain's starting
  state, a state put on the section, a k-stride gait that is not one of k/2 strides.

Slopes in rad, K_h in N m/rad.
"""

from typing import List

import numpy as np

from walker_sim.core import walker_model as wm
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import passive_gait, stride_map
from walker_sim.loop.stride_map import GaitError
from walker_sim.sweep.items import PointFailure

#: Sampling of the dense output for the largest leg angle per stride [s].
THETA_DT = 2e-3


def walker(slope: float, hip_stiffness: float = 0.0) -> WalkerParams:
    return WalkerParams(slope=float(slope), hip_stiffness=float(hip_stiffness))


# -- strides and their largest right-leg angle -------------------------------------------

def _parabola_max(t, y, i):
    """Largest value of y near its sample maximum i, by the parabola through i-1, i, i+1."""
    if i <= 0 or i >= len(y) - 1:
        return float(y[i])
    a, b, c = y[i - 1], y[i], y[i + 1]
    den = a - 2.0 * b + c
    if den >= 0.0:
        return float(b)
    return float(b - 0.125 * (c - a) ** 2 / den)


def walk_strides(params: WalkerParams, y0, n: int, rtol: float = 1e-9,
                 with_theta: bool = True, dt: float = THETA_DT):
    """Walk n strides from the section state y0 (full state, just crossed). Returns
    (strides, largest theta_r per stride or None, walk result)."""
    sim = stride_map.StrideSimulator(params, rtol=rtol)
    ts = None
    if with_theta:
        ts = np.arange(0.0, n * sim.max_stride_time + dt, dt)
    wr = sim.walk(y0, n, on_section=True, sample_times=ts)
    if not with_theta or wr.samples is None:
        return wr.strides, None, wr
    th = wr.samples[:, wm.TH_R]
    times = ts[:len(th)]
    out = []
    for st in wr.strides:
        i0 = int(np.searchsorted(times, st.t_start))
        i1 = int(np.searchsorted(times, st.t_start + st.T))
        if i1 - i0 < 3:
            out.append(float('nan'))
            continue
        i = i0 + int(np.argmax(th[i0:i1]))
        out.append(_parabola_max(times, th, i))
    return wr.strides, out, wr


def stride_rows(strides, theta_max=None) -> List[dict]:
    rows = []
    for i, st in enumerate(strides):
        rows.append({'T': st.T, 'S': st.S, 'v': st.v, 'S1': st.S1, 'T1': st.T1,
                     'theta_r_max': None if theta_max is None else theta_max[i]})
    return rows


def orbit_summary(params: WalkerParams, gait: stride_map.PeriodicGait,
                  rtol: float = 1e-9, half: bool = False) -> dict:
    """A periodic gait as plain data: T, S, v, its strides with the largest theta_r each
    (one walk of its period from the fixed point), the stride map's multipliers."""
    k = gait.period
    mu = np.asarray(gait.multipliers)
    if half:                      # a fixed point of H: one stride of P is two of H
        mu = mu * mu
        k = 1
    strides, th, wr = walk_strides(params, stride_map.full_state(gait.z), k, rtol)
    mu = mu[np.argsort(-np.abs(mu))]
    return {'period': k, 'symmetric': half, 'stable': bool(np.max(np.abs(mu)) < 1.0),
            'T': float(np.mean([s.T for s in strides])) if strides else gait.T,
            'S': float(np.mean([s.S for s in strides])) if strides else gait.S,
            'strides': stride_rows(strides, th),
            'multipliers': [[float(m.real), float(m.imag)] for m in mu],
            'mu_abs_max': float(np.max(np.abs(mu))),
            'mu_real_min': float(np.min(mu.real[np.abs(mu.imag) < 1e-9]))
            if np.any(np.abs(mu.imag) < 1e-9) else None,
            'mu_real_max': float(np.max(mu.real[np.abs(mu.imag) < 1e-9]))
            if np.any(np.abs(mu.imag) < 1e-9) else None,
            'residual': gait.residual}


def section_state(y) -> np.ndarray:
    """A stride's end state y as the start of a new walk (x_h and the quadratures zeroed)."""
    return passive_gait.section_start(y)


def start_state(state, params: WalkerParams):
    """A chain's state (a full section state) or, for None, the stored gait carried over
    to the slope by continuation."""
    if state is not None:
        return np.asarray(state, float)
    y0, _, _, err = passive_gait.continued_initial_state(params)
    if err is not None:
        raise PointFailure(err, {'slope': params.slope})
    return y0


def genuine_period(gait: stride_map.PeriodicGait, tol: float) -> bool:
    """A k-stride fixed point that is not one of k/2 strides (its half-period states
    differ)."""
    k = gait.period
    if k == 1:
        return True
    z_half = gait.strides[k // 2 - 1].z_end
    return float(np.max(np.abs(z_half - gait.z))) > tol


class Branch:
    """A branch of fixed points (of H or of P^k) followed in slope by Newton, each solved
    from the solution nearest in slope; every solution is kept for the plots."""

    def __init__(self, k: int, half: bool, rtol: float, newton_tol: float,
                 hip_stiffness: float = 0.0):
        self.k = k
        self.half = half
        self.rtol = rtol
        self.newton_tol = newton_tol
        self.hip_stiffness = hip_stiffness
        self.solutions = {}      # slope -> (gait, summary)

    def map_for(self, slope):
        params = walker(slope, self.hip_stiffness)
        cls = stride_map.HalfStrideMap if self.half else stride_map.StrideMap
        return params, cls(params, rtol=self.rtol)

    def guess(self, slope: float) -> np.ndarray:
        """The nearest solution, moved on along the line through the two nearest ones
        (a secant predictor) when slope is not much farther from them than they are
        from each other."""
        near = sorted(self.solutions, key=lambda a: abs(a - slope))
        z1 = self.solutions[near[0]][0].z
        if len(near) >= 2:
            a1, a2 = near[0], near[1]
            if abs(slope - a1) <= 2.0 * abs(a1 - a2):
                z2 = self.solutions[a2][0].z
                return z1 + (slope - a1) * (z1 - z2) / (a1 - a2)
        return z1

    def solve(self, slope: float, z0=None, check_period: bool = False):
        if slope in self.solutions:
            return self.solutions[slope]
        params, smap = self.map_for(slope)
        z = self.guess(slope) if z0 is None else z0
        g = stride_map.find_passive_fixed_point(smap, z, k=self.k, tol=self.newton_tol)
        if check_period and not genuine_period(g, 1e3 * self.newton_tol):
            raise GaitError('Newton fell back onto the %d-stride gait' % (self.k // 2))
        summary = orbit_summary(params, g, self.rtol, half=self.half)
        summary['slope'] = slope
        self.solutions[slope] = (g, summary)
        return g, summary

    def records(self) -> List[dict]:
        return [self.solutions[a][1] for a in sorted(self.solutions)]
