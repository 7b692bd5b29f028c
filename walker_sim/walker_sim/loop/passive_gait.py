"""Passive dynamic walking: find the stable periodic gait for a slope and hip stiffness.

Recipe (what ``cpgwalk passive`` runs):

1. Start from the default initial state: the passive fixed point stored in ``gait_table``
   nearest to the requested (K_h, slope) (computed by ``scripts/make_gait_table.py`` from
   one heel-strike state, :func:`heel_strike_state`, by continuation), or the heel-strike
   state itself when the table is empty.
2. Simulate up to ``max_strides`` strides and count the strides of the transient: the
   walk has converged once a stride's section state differs from the one k strides
   earlier by less than ``conv_tol`` (k = 1, or 2, 4, 8 for a period-doubled gait).
3. Polish with Newton on the k-stride map and compute the Floquet multipliers.

A fall or a stall during the transient means there is no gait from that state; the reason
says which and when.
"""

import dataclasses
from typing import Callable, List, Optional

import numpy as np

from walker_sim.loop import stride_map
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams


def heel_strike_state(params: WalkerParams, theta0: float = 0.13,
                      omega0: float = -0.44, swing_ratio: float = 0.6) -> np.ndarray:
    """A state at left heel strike: left foot ahead at theta0 turning at omega0 (< 0), the
    hip moving on the circle around that foot, the right leg behind at -theta0 turning at
    swing_ratio * omega0, the stance foot sunk by its static depth m g / K_y."""
    l = params.leg_length
    sink = params.total_mass * params.gravity / params.ground_stiffness
    return WalkerModel.state(
        x_h=0.0, y_h=l * np.cos(theta0) - sink, theta_r=-theta0, theta_l=theta0,
        vx_h=-l * np.cos(theta0) * omega0, vy_h=-l * np.sin(theta0) * omega0,
        omega_r=swing_ratio * omega0, omega_l=omega0)


def default_initial_state(params: WalkerParams):
    """(state, on_section, description) to start the passive search from."""
    try:
        from walker_sim.loop.gait_table import TABLE
    except ImportError:
        TABLE = []
    if TABLE:
        def dist(row):
            return (abs(row[0] - params.hip_stiffness) / 10.0
                    + abs(row[1] - params.slope) / 2.6e-3)
        row = min(TABLE, key=dist)
        return (stride_map.full_state(np.array(row[2])), True,
                'stored passive gait at K_h = %g N m/rad, slope = %g rad' % (row[0], row[1]))
    return heel_strike_state(params), False, 'heel-strike state (theta0 = 0.13 rad)'


@dataclasses.dataclass
class PassiveResult:
    walks: bool
    reason: str
    strides: List[stride_map.Stride]
    strides_to_converge: Optional[int]
    gait: Optional[stride_map.PeriodicGait]
    initial_state: str
    samples: Optional[np.ndarray] = None
    sample_times: Optional[np.ndarray] = None

    def as_dict(self) -> dict:
        d = {'walks': self.walks, 'reason': self.reason,
             'initial_state': self.initial_state,
             'strides_to_converge': self.strides_to_converge,
             'transient': [s.as_dict() for s in self.strides]}
        g = self.gait
        if g is not None:
            mu = np.asarray(g.multipliers)
            order = np.argsort(-np.abs(mu))
            d.update({'T': g.T, 'S': g.S, 'v': g.v, 'f': 1.0 / g.T, 'period': g.period,
                      'stable': g.stable,
                      'multipliers': [float(abs(mu[i])) for i in order],
                      'multipliers_complex': [[float(mu[i].real), float(mu[i].imag)]
                                              for i in order],
                      'fixed_point': dict(zip(stride_map.Z_NAMES, map(float, g.z))),
                      'half_strides': [{'T': s.T1, 'S': s.S1, 'T2': s.T - s.T1,
                                        'S2': s.S - s.S1} for s in g.strides],
                      'newton_residual': g.residual})
        else:
            d.update({'T': None, 'S': None, 'v': None, 'f': None, 'multipliers': None})
        return d


def find_passive_gait(params: WalkerParams, max_strides: int = 100, conv_tol: float = 1e-7,
                      rtol: float = 1e-9, on_stride: Optional[Callable] = None,
                      sample_dt: Optional[float] = None,
                      y0=None) -> PassiveResult:
    """Simulate the transient from the default initial state, then Newton-polish the gait.

    :param on_stride: called with each transient :class:`stride_map.Stride` as it completes.
    :param sample_dt: also return the dense trajectory at this spacing [s] (for plots).
    """
    if y0 is None:
        y0, on_section, desc = default_initial_state(params)
    else:
        on_section, desc = False, 'given state'
    sim = stride_map.StrideSimulator(params, rtol=rtol)
    ts = None
    if sample_dt is not None:
        ts = np.arange(0.0, max_strides * sim.max_stride_time, sample_dt)
    strides: List[stride_map.Stride] = []
    zs = []
    converged_at = None
    period = 0
    sim.start(y0, on_section=on_section)
    first = not on_section
    pieces = []
    reason = ''
    walks = True
    while len(strides) < max_strides:
        st, kind, why, pc = sim.next_stride(len(strides), ts)
        for piece in pc:
            pieces.append(piece)
            ts = ts[len(piece):]
        if st is None or kind != 'walking':
            walks, reason = False, why
            break
        if first:
            first = False
            continue
        strides.append(st)
        zs.append(st.z_end)
        if on_stride is not None:
            on_stride(st)
        k = stride_map.detect_period(zs, conv_tol)
        if k:
            period = k
            converged_at = len(strides)
            break
    samples = np.concatenate(pieces) if pieces else None
    n_samples = 0 if samples is None else len(samples)
    sample_times = None if sample_dt is None else np.arange(n_samples) * sample_dt
    if not walks:
        return PassiveResult(False, 'no periodic gait from the %s: %s' % (desc, reason),
                             strides, None, None, desc, samples, sample_times)
    if not period:
        period = stride_map.detect_period(zs, 1e3 * conv_tol) or 1
    try:
        g = stride_map.find_fixed_point(stride_map.StrideMap(params), zs[-1], k=period)
    except stride_map.GaitError as e:
        return PassiveResult(False, 'the walk did not settle into a periodic gait in %d '
                             'strides and Newton failed: %s' % (len(strides), e), strides,
                             None, None, desc, samples, sample_times)
    if not g.stable:
        return PassiveResult(False, 'the periodic gait found is unstable (largest |multiplier|'
                             ' %.3f)' % float(np.max(np.abs(g.multipliers))), strides,
                             converged_at, g, desc, samples, sample_times)
    return PassiveResult(True, '', strides, converged_at, g, desc, samples, sample_times)
