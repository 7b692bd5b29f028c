"""Passive dynamic walking: find the stable periodic gait for a slope and hip stiffness.

Recipe (what ``cpgwalk passive`` runs):

1. Start from the default initial state: the passive fixed point stored in ``gait_table``
   nearest to the requested (K_h, slope) (computed by ``scripts/make_gait_table.py`` from
   one heel-strike state, :func:`heel_strike_state`, by continuation), or the heel-strike
   state itself when the table is empty. When the requested slope is more than
   ``CONTINUATION_STEP`` away from the stored one, follow the gait there by continuation
   in slope (:func:`continued_initial_state`): walk ``CONTINUATION_STRIDES`` strides on
   each intermediate slope, each from where the last one ended, so that the walker stays
   on the stable branch as it bends through the pitchfork and the period doublings.
   Started cold on a steep slope from a gait of a shallow one, the transient is violent:
   from the stored gait of slope 5e-3 on 1.05e-2 the fourth stride ends with the swing
   leg still turning forward (omega > omega_G) when its foot reaches the ground, so the
   foot passes into it without a force (Appendix A's clearance rule), is 8.7 mm deep when
   the leg slows below omega_G, and the 870 N of K_y then throw the walker 0.65 m up; it
   lands, rolls back and comes to rest on both feet, where the Zeno guard stops it
   ("chattering"). Followed by continuation it walks there, chaotically, up to 1.13e-2.
2. Simulate up to ``max_strides`` strides and count the strides of the transient: the
   walk has converged once a stride's section state differs from the one k strides
   earlier by less than ``conv_tol`` (k = 1, or 2, 4, 8 for a period-doubled gait).
3. Polish with Newton on the k-stride map and compute the Floquet multipliers.

A fall or a stall during the transient means there is no gait from that state; the reason
says which and when. A walk that neither falls nor settles into a stable periodic gait
walks aperiodically (the chaotic gaits beyond the period-doubling cascade of Fig. 4):
``walks`` is true, ``gait`` None, ``aperiodic`` true, and T, S, v are the means of the
last strides.
"""

import dataclasses
from typing import Callable, List, Optional

import numpy as np

from walker_sim.core import walker_model as wm
from walker_sim.loop import stride_map
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import DEFAULT_SLOPE, WalkerParams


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


#: Largest slope step [rad] of the continuation from the stored gait to the requested slope.
CONTINUATION_STEP = 5e-4
#: Strides walked on each intermediate slope of that continuation.
CONTINUATION_STRIDES = 12


def nearest_stored_gait(params: WalkerParams):
    """The ``gait_table`` row (K_h, slope, z, T, S, |mu|) nearest to params, or None."""
    try:
        from walker_sim.loop.gait_table import TABLE
    except ImportError:
        TABLE = []
    if not TABLE:
        return None

    def dist(row):
        return (abs(row[0] - params.hip_stiffness) / 10.0
                + abs(row[1] - params.slope) / DEFAULT_SLOPE)
    return min(TABLE, key=dist)


def default_initial_state(params: WalkerParams):
    """(state, on_section, description) to start the passive search from."""
    row = nearest_stored_gait(params)
    if row is not None:
        return (stride_map.full_state(np.array(row[2])), True,
                'stored passive gait at K_h = %g N m/rad, slope = %g rad' % (row[0], row[1]))
    return heel_strike_state(params), False, 'heel-strike state (theta0 = 0.13 rad)'


def continuation_slopes(slope_from: float, slope_to: float,
                        step: float = CONTINUATION_STEP) -> List[float]:
    """The intermediate slopes (excluding both ends) of steps of at most ``step``."""
    n = int(np.ceil(abs(slope_to - slope_from) / step - 1e-9))
    return [float(a) for a in np.linspace(slope_from, slope_to, n + 1)[1:-1]] if n > 1 else []


def continued_initial_state(params: WalkerParams, rtol: float = 1e-9,
                            step: float = CONTINUATION_STEP,
                            strides: int = CONTINUATION_STRIDES):
    """(state, on_section, description, error): :func:`default_initial_state`, carried
    over to params.slope by continuation in slope when the stored gait's slope is more
    than ``step`` away (K_h is the stored row's throughout, then params'). ``error`` is
    None, or why the walker did not make it (it fell or stalled on an intermediate
    slope); the state is then the last one it reached."""
    y0, on_section, desc = default_initial_state(params)
    row = nearest_stored_gait(params)
    if row is None or not on_section:
        return y0, on_section, desc, None
    path = continuation_slopes(row[1], params.slope, step)
    if not path:
        return y0, on_section, desc, None
    y = y0
    for slope in path:
        pr = dataclasses.replace(params, slope=slope)
        wr = stride_map.StrideSimulator(pr, rtol=rtol).walk(y, strides, on_section=True)
        if not wr.walks or not wr.strides:
            return y, True, desc, ('%s while following the gait from slope %g to %g rad '
                                   '(at %g rad)' % (wr.reason, row[1], params.slope, slope))
        y = section_start(wr.strides[-1].y_end)
    return y, True, ('%s, followed by continuation in slope over %d intermediate slopes '
                     '(%d strides each)' % (desc, len(path), strides)), None


def section_start(y_end) -> np.ndarray:
    """A stride's end state as the start of a new walk: x_h and the quadratures zeroed."""
    y = np.zeros_like(np.asarray(y_end, float))
    y[:wm.N_DYN] = y_end[:wm.N_DYN]
    y[wm.X_H] = 0.0
    return y


#: Strides whose means report an aperiodic walk.
APERIODIC_MEAN_STRIDES = 32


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
    aperiodic: bool = False      # walks, but settles into no stable periodic gait

    def as_dict(self) -> dict:
        d = {'walks': self.walks, 'reason': self.reason,
             'initial_state': self.initial_state,
             'strides_to_converge': self.strides_to_converge,
             'aperiodic': self.aperiodic,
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
        elif self.aperiodic:
            last = self.strides[-APERIODIC_MEAN_STRIDES:]
            T = float(np.mean([s.T for s in last]))
            S = float(np.mean([s.S for s in last]))
            d.update({'T': T, 'S': S, 'v': S / T, 'f': 1.0 / T, 'period': None,
                      'stable': None, 'multipliers': None, 'mean_of_strides': len(last),
                      'S_range': [float(min(s.S for s in last)),
                                  float(max(s.S for s in last))]})
        else:
            d.update({'T': None, 'S': None, 'v': None, 'f': None, 'multipliers': None})
        return d


def find_passive_gait(params: WalkerParams, max_strides: int = 100, conv_tol: float = 1e-7,
                      rtol: float = 1e-9, on_stride: Optional[Callable] = None,
                      sample_dt: Optional[float] = None,
                      y0=None) -> PassiveResult:
    """Simulate the transient from the default initial state (carried over to the slope
    by continuation), then Newton-polish the gait.

    :param on_stride: called with each transient :class:`stride_map.Stride` as it completes.
    :param sample_dt: also return the dense trajectory at this spacing [s] (for plots).
    """
    if y0 is None:
        y0, on_section, desc, error = continued_initial_state(params, rtol=rtol)
        if error is not None:
            return PassiveResult(False, 'no periodic gait from the %s: %s' % (desc, error),
                                 [], None, None, desc)
    else:
        on_section, desc = False, 'given state'
    sim = stride_map.StrideSimulator(params, rtol=rtol)
    ts = None
    if sample_dt is not None:
        ts = np.arange(0.0, max_strides * sim.max_stride_time, sample_dt)
    tr = _walk_transient(sim, y0, on_section, max_strides, conv_tol, on_stride, ts)
    samples = np.concatenate(tr.pieces) if tr.pieces else None
    n_samples = 0 if samples is None else len(samples)
    sample_times = None if sample_dt is None else np.arange(n_samples) * sample_dt
    out = dict(strides=tr.strides, initial_state=desc, samples=samples,
               sample_times=sample_times)
    if not tr.walks:
        return PassiveResult(False, 'no periodic gait from the %s: %s' % (desc, tr.reason),
                             strides_to_converge=None, gait=None, **out)
    return _polished_gait(params, tr, conv_tol, out)


@dataclasses.dataclass
class _Transient:
    """What :func:`_walk_transient` saw: the strides (the first, partial one left out),
    their end states, the dense-output pieces, and where it stopped."""

    strides: List[stride_map.Stride]
    zs: List[np.ndarray]
    pieces: List[np.ndarray]
    walks: bool
    reason: str
    period: int                    # 0: no period detected within max_strides
    converged_at: Optional[int]    # strides until the period was detected


def _walk_transient(sim, y0, on_section, max_strides, conv_tol, on_stride, ts) -> _Transient:
    """Walk from y0 until the strides repeat with a period of 1, 2, 4 or 8 (within
    ``conv_tol``), the walker falls or stalls, or ``max_strides`` strides are done."""
    tr = _Transient([], [], [], True, '', 0, None)
    sim.start(y0, on_section=on_section)
    first = not on_section
    while len(tr.strides) < max_strides:
        st, kind, why, pc = sim.next_stride(len(tr.strides), ts)
        for piece in pc:
            tr.pieces.append(piece)
            ts = ts[len(piece):]
        if st is None or kind != 'walking':
            tr.walks, tr.reason = False, why
            break
        if first:
            first = False
            continue
        tr.strides.append(st)
        tr.zs.append(st.z_end)
        if on_stride is not None:
            on_stride(st)
        k = stride_map.detect_period(tr.zs, conv_tol)
        if k:
            tr.period = k
            tr.converged_at = len(tr.strides)
            break
    return tr


def _polished_gait(params, tr: _Transient, conv_tol, out) -> PassiveResult:
    """The verdict on a transient that walked: Newton on the k-stride map from its last
    state (k its period, or a period within 1e3 conv_tol), and whether its multipliers
    make that gait stable."""
    period, strides = tr.period, tr.strides
    candidate = period or stride_map.detect_period(tr.zs, 1e3 * conv_tol)
    aperiodic = ('walks, but aperiodically: no stable periodic gait of 1, 2, 4 or 8 '
                 'strides within %d strides (the chaotic gait of Fig. 4); T, S, v are the '
                 'means of the last %d' % (len(strides),
                                           min(len(strides), APERIODIC_MEAN_STRIDES)))
    if not candidate:
        return PassiveResult(True, aperiodic, strides_to_converge=None, gait=None,
                             aperiodic=True, **out)
    try:
        g = stride_map.find_passive_fixed_point(stride_map.StrideMap(params), tr.zs[-1],
                                                k=candidate)
    except stride_map.GaitError as e:
        if period:
            return PassiveResult(False, 'the walk settled into a period-%d gait but Newton '
                                 'failed: %s' % (period, e), strides_to_converge=None,
                                 gait=None, **out)
        return PassiveResult(True, aperiodic + ' (Newton on the %d-stride map: %s)'
                             % (candidate, e), strides_to_converge=None, gait=None,
                             aperiodic=True, **out)
    if not g.stable:
        unstable = ('the periodic gait found is unstable (largest |multiplier| %.3f)'
                    % float(np.max(np.abs(g.multipliers))))
        if period:
            return PassiveResult(False, unstable, strides_to_converge=tr.converged_at,
                                 gait=g, **out)
        return PassiveResult(True, '%s; %s near which it walks' % (aperiodic, unstable),
                             strides_to_converge=None, gait=None, aperiodic=True, **out)
    return PassiveResult(True, '', strides_to_converge=tr.converged_at, gait=g, **out)
