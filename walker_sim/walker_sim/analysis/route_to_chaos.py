"""The passive walker along the slope (Sect. 3.1, Figs. 3 to 5): attractors, the pitchfork
and period doublings located on the Floquet multipliers, the slope limits, Feigenbaum.

Point functions for :mod:`walker_sim.analysis.sweep` (module level, picklable inputs and
outputs: floats, lists, dicts and numpy arrays). Slopes in rad, K_h in N m/rad.

* :func:`attractor` (a chain point): the stable gait on one slope, from the state the
  previous slope's gait ended in: walk, find the period k (1, 2, 4, 8, 16), polish it by
  Newton on P^k; or, when the walk settles into none, record its last strides (chaos).
* :func:`locate_pitchfork` (a chain's first point): the symmetric gait (fixed point of the
  half-stride map H, so Newton cannot leave it) followed up the slope until a real
  multiplier of the stride map P (= mu_H^2) passes +1, that slope located on the
  multiplier; then the limping gait seeded past it for the next point.
* :func:`locate_period_doubling` (the next chain points): the stable k-stride gait
  followed up the slope by Newton on P^k until a multiplier passes -1, located on it; then
  the 2k-stride gait born there is found (simulated from the k-stride gait pushed along
  that multiplier's eigenvector) and handed on.
* :func:`locate_min_slope`: the smallest slope with a stable gait: the symmetric gait
  followed down by Newton on H until it no longer exists or is unstable (a fold, where a
  multiplier reaches +1), located by bisection on that.
* :func:`locate_max_slope`: the largest slope on which the walker, started from the
  attractor of a slope where it walks, walks ``strides`` strides without falling
  (bisection on the outcome: beyond the period doublings the gait is chaotic and has no
  multipliers; it ends where the chaotic attractor does).
* :func:`passive_gait_point`: the stable gait for one (slope, K_h) (Fig. 5).
* :func:`feigenbaum`: alpha_chaos from the period-doubling slopes, by Eq. 5 as printed and
  by the geometric series it stands for.

Located crossings use :func:`locate_crossing`: a bracket [a, b] with the sign change of
mu(alpha) - mu_c, narrowed by bisection or (default) by the Illinois variant of regula
falsi, which never leaves the bracket and falls back to a bisection step when one end
stalls; the result is the final bracket's root estimate and its width.
"""

from typing import Callable, List

import numpy as np

from walker_sim.analysis.sweep import PointFailure
from walker_sim.core import walker_model as wm
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import passive_gait, stride_map
from walker_sim.loop.stride_map import GaitError

#: Feigenbaum's constant delta (Eq. 4).
FEIGENBAUM_DELTA = 4.669201609102990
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


def _section_state(y) -> np.ndarray:
    return passive_gait.section_start(y)


def _start_state(state, params: WalkerParams):
    """A chain's state (a full section state) or, for None, the stored gait carried over
    to the slope by continuation."""
    if state is not None:
        return np.asarray(state, float)
    y0, _, _, err = passive_gait.continued_initial_state(params)
    if err is not None:
        raise PointFailure(err, {'slope': params.slope})
    return y0


# -- the attractor on one slope (Figs. 3, 4) ---------------------------------------------

def _genuine_period(gait: stride_map.PeriodicGait, tol: float) -> bool:
    """A k-stride fixed point that is not one of k/2 strides (its half-period states
    differ)."""
    k = gait.period
    if k == 1:
        return True
    z_half = gait.strides[k // 2 - 1].z_end
    return float(np.max(np.abs(z_half - gait.z))) > tol


def attractor(state, slope: float, hip_stiffness: float = 0.0, settle: int = 40,
              record: int = 48, rtol: float = 1e-9, periods=(1, 2, 4, 8, 16),
              tol: float = 1e-7, newton_tol: float = 1e-9):
    """The stable gait on this slope from ``state`` (None: the stored gait, continued).

    Walks ``settle`` strides; if the section states repeat with a period k of
    ``periods`` to ``tol`` (or, tried in order, to 1e3 tol; or else k = 1 and 2 are tried
    anyway, for a transient that decays slowly), Newton polishes the k-stride gait; a
    stable one that is not of a shorter period is the answer (kind 'periodic').
    Otherwise walks ``record`` more strides and returns them (kind 'aperiodic'). Raises
    PointFailure when the walker falls or stalls. Returns (value, next state)."""
    params = walker(slope, hip_stiffness)
    y0 = _start_state(state, params)
    strides, _, wr = walk_strides(params, y0, settle, rtol, with_theta=False)
    if not wr.walks:
        raise PointFailure(wr.reason, {'slope': slope, 'strides': len(strides)})
    zs = [s.z_end for s in strides]
    smap = stride_map.StrideMap(params, rtol=min(rtol, 1e-9))
    tried = []
    for loose in (1.0, 1e3, None):
        for k in periods:
            if k in tried:
                continue
            if loose is None:       # no repetition seen: a slow transient of period 1 or 2?
                if k > 2:
                    continue
            elif not stride_map.detect_period(zs, loose * tol, periods=(k,)):
                continue
            tried.append(k)
            try:
                g = stride_map.find_passive_fixed_point(smap, zs[-1], k=k, tol=newton_tol)
            except GaitError:
                continue
            if g.stable and _genuine_period(g, 1e3 * newton_tol):
                value = orbit_summary(params, g, rtol)
                value.update({'kind': 'periodic', 'slope': slope,
                              'hip_stiffness': hip_stiffness})
                return value, stride_map.full_state(g.z)
            if len(tried) >= 2:
                break
    y_last = _section_state(strides[-1].y_end)
    rec, th, wr = walk_strides(params, y_last, record, rtol)
    if not wr.walks:
        raise PointFailure(wr.reason, {'slope': slope, 'strides': settle + len(rec)})
    value = {'kind': 'aperiodic', 'slope': slope, 'hip_stiffness': hip_stiffness,
             'period': 0, 'stable': None, 'symmetric': False,
             'T': float(np.mean([s.T for s in rec])), 'S': float(np.mean([s.S for s in rec])),
             'strides': stride_rows(rec, th), 'multipliers': None,
             'periods_tried': tried}
    return value, _section_state(rec[-1].y_end)


# -- locating a crossing -----------------------------------------------------------------

def locate_crossing(f: Callable[[float], float], a: float, fa: float, b: float, fb: float,
                    tol: float, method: str = 'illinois', max_iter: int = 60):
    """Narrow a bracket [a, b] of a sign change of f (fa, fb of opposite signs) until it
    is narrower than tol. Returns (root estimate, lower end, upper end, evaluations).

    ``method='bisect'``: halve the bracket. ``'illinois'``: the regula falsi point (with
    the Illinois halving of the end that stays), kept tol/4 inside the bracket so that
    once the estimate has converged the next evaluation closes the bracket around it.
    The estimate is the secant root between the final ends."""
    if method not in ('bisect', 'illinois'):
        raise ValueError("method = %r; allowed: 'bisect', 'illinois'" % (method,))
    if not (fa * fb < 0.0):
        raise ValueError('no sign change: f(%.9g) = %.3g, f(%.9g) = %.3g' % (a, fa, b, fb))
    n = 0
    wa, wb = fa, fb          # the weights the interpolation uses (Illinois-halved)
    side = 0
    while abs(b - a) > tol and n < max_iter:
        lo, hi = min(a, b), max(a, b)
        if method == 'bisect':
            c = 0.5 * (a + b)
        else:
            c = (a * wb - b * wa) / (wb - wa)
            c = min(max(c, lo + 0.25 * tol), hi - 0.25 * tol)
        fc = f(c)
        n += 1
        if fc == 0.0:
            return float(c), float(c), float(c), n
        if (fc > 0.0) == (fb > 0.0):
            b, fb, wb = c, fc, fc
            if side == -1:
                wa *= 0.5
            side = -1
        else:
            a, fa, wa = c, fc, fc
            if side == 1:
                wb *= 0.5
            side = 1
    root = (a * fb - b * fa) / (fb - fa)
    lo, hi = min(a, b), max(a, b)
    return float(min(max(root, lo), hi)), float(lo), float(hi), n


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
        if check_period and not _genuine_period(g, 1e3 * self.newton_tol):
            raise GaitError('Newton fell back onto the %d-stride gait' % (self.k // 2))
        summary = orbit_summary(params, g, self.rtol, half=self.half)
        summary['slope'] = slope
        self.solutions[slope] = (g, summary)
        return g, summary

    def records(self) -> List[dict]:
        return [self.solutions[a][1] for a in sorted(self.solutions)]


def _mu_max_real(summary) -> float:
    return summary['mu_real_max']


def _mu_min_real(summary) -> float:
    return summary['mu_real_min']


def _march(branch: Branch, start: float, step: float, stop: float, crossed: Callable,
           check_period: bool = False):
    """Follow the branch from start in steps of ``step`` (sign = direction) until
    ``crossed(summary)``; returns the bracket (last slope before, first after)."""
    prev = start
    a = start + step
    halvings = 0
    while (a - stop) * np.sign(step) <= 1e-15:
        try:
            _, summ = branch.solve(a, check_period=check_period)
        except GaitError as e:
            if halvings >= 4:
                raise PointFailure('lost the %d-stride gait at %.7g rad: %s'
                                   % (branch.k, a, e), {'records': branch.records()})
            halvings += 1
            a = prev + 0.5 * (a - prev)
            continue
        if crossed(summ):
            return prev, a
        prev, halvings = a, 0
        a = a + step
    raise PointFailure('no crossing between %.6g and %.6g rad' % (start, stop),
                       {'records': branch.records()})


def _eigvec(gait: stride_map.PeriodicGait, target: float) -> np.ndarray:
    w, v = np.linalg.eig(gait.jacobian)
    i = int(np.argmin(np.abs(w - target)))
    vec = np.real(v[:, i])
    return vec / np.max(np.abs(vec))


def _settle_on_period(params: WalkerParams, z0, k: int, rtol: float, max_strides: int,
                      tol: float):
    """Walk from z0 until the section states repeat with period k (to tol, relative to
    their period-k/2 difference); returns the last section state z."""
    sim = stride_map.StrideSimulator(params, rtol=rtol)
    sim.start(stride_map.full_state(z0), on_section=True)
    zs = []
    for i in range(max_strides):
        st, kind, reason, _ = sim.next_stride(i)
        if st is None or kind != 'walking':
            raise PointFailure('branch switch at %.6g rad: %s' % (params.slope, reason))
        zs.append(st.z_end)
        if len(zs) > 2 * k and len(zs) % k == 0:
            new = np.max(np.abs(zs[-1] - zs[-1 - k]))
            split = np.max(np.abs(zs[-1] - zs[-1 - k // 2])) if k > 1 else 1.0
            if new < tol * max(split, 1e-12) or new < 1e-10:
                return zs[-1]
    return zs[-1]


# -- the pitchfork -----------------------------------------------------------------------

def locate_pitchfork(state, slope_start: float = 6e-3, step: float = 5e-4,
                     slope_stop: float = 1e-2, tol: float = 1e-8, rtol: float = 1e-10,
                     newton_tol: float = 1e-10, method: str = 'illinois',
                     switch_offset: float = 5e-4):
    """The slope where the symmetric gait's stride map gets a real multiplier +1 (the
    limping gaits branch off). Chain point: returns (value, state for
    :func:`locate_period_doubling`: the stable limping gait ``switch_offset`` past it)."""
    branch = Branch(1, True, rtol, newton_tol)
    params = walker(slope_start)
    y0 = _start_state(None, params)
    branch.solve(slope_start, z0=stride_map.reduce_state(y0))
    if not branch.solutions[slope_start][1]['stable']:
        raise PointFailure('the symmetric gait at %.6g rad is not stable' % slope_start)
    a, b = _march(branch, slope_start, step, slope_stop, lambda s: _mu_max_real(s) > 1.0)

    def f(alpha):
        return _mu_max_real(branch.solve(alpha)[1]) - 1.0
    fa, fb = f(a), f(b)
    root, lo, hi, n = locate_crossing(f, a, fa, b, fb, tol, method)
    # the limping gait past it: the symmetric one pushed along the antisymmetric mode
    alpha_s = root + switch_offset
    params_s = walker(alpha_s)
    g_s, _ = branch.solve(alpha_s)
    vec = _eigvec(g_s, -1.0)      # H's multiplier -1 <-> P's +1
    l = params_s.leg_length
    z0 = stride_map.lift_slow(stride_map.project_slow(g_s.z) + 1e-3 * vec,
                              stride_map.contact_offsets(g_s.z, l), l)
    z1 = _settle_on_period(params_s, z0, 1, rtol, 300, 1e-6)
    limp = Branch(1, False, rtol, newton_tol)
    g_l, summ_l = limp.solve(alpha_s, z0=z1)
    if not summ_l['stable'] or abs(2 * summ_l['strides'][0]['S1'] - summ_l['S']) < 1e-6:
        raise PointFailure('no stable limping gait found %.3g rad past the pitchfork'
                           % switch_offset)
    value = {'kind': 'pitchfork', 'slope': root, 'bracket': [lo, hi],
             'evaluations': n + 2, 'method': method, 'tol': tol,
             'mu_at_bracket': [branch.solve(lo)[1]['mu_real_max'],
                               branch.solve(hi)[1]['mu_real_max']],
             'symmetric_branch': branch.records(), 'limping_seed': summ_l}
    return value, {'slope': alpha_s, 'z': g_l.z, 'k': 1, 'history': [root]}


# -- the period doublings ----------------------------------------------------------------

def locate_period_doubling(state, n: int, tol: float = 1e-8, rtol: float = 1e-10,
                           newton_tol: float = 1e-10, method: str = 'illinois',
                           first_step: float = 2.5e-4, slope_stop: float = 1.2e-2,
                           switch_fraction: float = 0.3, switch: bool = True):
    """The n-th period doubling: the slope where the stable k = 2^(n-1)-stride gait of
    ``state`` (from :func:`locate_pitchfork` or the previous doubling) gets a real
    multiplier -1. Returns (value, state: the stable 2k-stride gait a fraction
    ``switch_fraction`` of the predicted next interval past it, for the next doubling;
    None with ``switch=False`` or when it is not found, which value['switch'] says)."""
    if state is None or 'z' not in state:
        raise PointFailure('no gait to follow (the previous bifurcation was not found)')
    k = int(state['k'])
    if k != 2 ** (n - 1):
        raise PointFailure('state holds a %d-stride gait, PD%d needs %d' % (k, n, 2 ** (n - 1)))
    history = list(state['history'])
    start = float(state['slope'])
    branch = Branch(k, False, rtol, newton_tol)
    g0, s0 = branch.solve(start, z0=np.asarray(state['z'], float), check_period=True)
    if not s0['stable']:
        raise PointFailure('the %d-stride gait at %.7g rad is not stable' % (k, start))
    # predicted distance to this doubling: the last interval over delta
    if len(history) >= 2:
        gap = (history[-1] - history[-2]) / FEIGENBAUM_DELTA
        step = max(0.35 * gap, 2 * tol)
    else:
        gap = None
        step = first_step
    a, b = _march(branch, start, step, slope_stop, lambda s: _mu_min_real(s) < -1.0,
                  check_period=True)

    def f(alpha):
        return _mu_min_real(branch.solve(alpha, check_period=True)[1]) + 1.0
    fa, fb = f(a), f(b)
    root, lo, hi, evals = locate_crossing(f, a, fa, b, fb, tol, method)
    history.append(root)
    value = {'kind': 'period_doubling', 'n': n, 'period_before': k, 'slope': root,
             'bracket': [lo, hi], 'evaluations': evals + 2, 'method': method, 'tol': tol,
             'predicted_gap': gap,
             'mu_at_bracket': [branch.solve(lo)[1]['mu_real_min'],
                               branch.solve(hi)[1]['mu_real_min']],
             'branch': branch.records(), 'switch': None}
    if not switch:
        return value, None
    try:
        alpha_s, g2, s2 = _switch_to_doubled(branch, history, 2 * k, tol, rtol, newton_tol,
                                             switch_fraction)
    except (GaitError, PointFailure) as e:
        value['switch'] = {'ok': False, 'reason': 'no stable %d-stride gait found past '
                           'PD%d: %s' % (2 * k, n, e)}
        return value, None
    value['switch'] = {'ok': True, 'slope': alpha_s, 'gait': s2}
    return value, {'slope': alpha_s, 'z': g2.z, 'k': 2 * k, 'history': history}


def _switch_to_doubled(branch: Branch, history, k2: int, tol, rtol, newton_tol,
                       switch_fraction):
    """The 2k-stride gait born at the last doubling of ``history``: at a fraction of the
    predicted next interval past it, the k-stride gait is pushed along its multiplier -1's
    eigenvector and walked until its section states repeat every 2k strides; Newton on
    P^2k polishes it (and must not fall back onto the k-stride gait)."""
    root = history[-1]
    next_gap = (history[-1] - history[-2]) / FEIGENBAUM_DELTA
    alpha_s = root + max(switch_fraction * next_gap, 5 * tol)
    params_s = walker(alpha_s)
    g_k = branch.solve(alpha_s, check_period=True)[0]
    vec = _eigvec(g_k, -1.0)
    l = params_s.leg_length
    z0 = stride_map.lift_slow(stride_map.project_slow(g_k.z) + 1e-4 * vec,
                              stride_map.contact_offsets(g_k.z, l), l)
    z1 = _settle_on_period(params_s, z0, k2, rtol, 40 * k2, 1e-3)
    double = Branch(k2, False, rtol, newton_tol)
    g2, s2 = double.solve(alpha_s, z0=z1, check_period=True)
    if not s2['stable']:
        raise PointFailure('the %d-stride gait at %.8g rad is unstable (|mu| %.3f)'
                           % (k2, alpha_s, s2['mu_abs_max']))
    return alpha_s, g2, s2


def cascade_point(state, which: str, **kw):
    """One point of the bifurcation chain: ``which='PF'`` (:func:`locate_pitchfork`) or
    ``'PD'`` with n (:func:`locate_period_doubling`)."""
    if which == 'PF':
        return locate_pitchfork(state, **kw)
    if which == 'PD':
        return locate_period_doubling(state, **kw)
    raise ValueError("which = %r; allowed: 'PF', 'PD'" % (which,))


def feigenbaum(pd_slopes: List[float], delta: float = FEIGENBAUM_DELTA) -> dict:
    """alpha_chaos from the period-doubling slopes alpha_PD,1..n (Eqs. 4, 5).

    ``eq5_literal``: Eq. 5 as printed, (alpha_n - alpha_{n-1}) / (delta - 1), which is the
    length of the remaining cascade, not a slope; ``geometric``: alpha_n + (alpha_n -
    alpha_{n-1}) / (delta - 1), the sum of the geometric series of intervals Eq. 4 implies
    (what Eq. 5 means with alpha_PD,n added); ``delta_estimates``: the ratios of successive
    intervals (Eq. 4 for finite n)."""
    a = [float(x) for x in pd_slopes]
    if len(a) < 2:
        return {'n': len(a), 'eq5_literal': None, 'geometric': None, 'delta_estimates': []}
    gap = a[-1] - a[-2]
    ratios = [(a[i] - a[i - 1]) / (a[i + 1] - a[i]) for i in range(1, len(a) - 1)]
    return {'n': len(a), 'eq5_literal': gap / (delta - 1.0),
            'geometric': a[-1] + gap / (delta - 1.0), 'delta_estimates': ratios,
            'delta': delta}


# -- the slope limits ---------------------------------------------------------------------

def locate_min_slope(state, slope_ok: float, slope_bad: float, tol: float = 1e-7,
                     rtol: float = 1e-10, newton_tol: float = 1e-10):
    """The smallest slope with a stable symmetric gait, by bisection between slope_ok
    (a stable gait; ``state`` its section state or None) and slope_bad (none): at each
    slope Newton on H from the nearest solution; 'stable gait' = Newton converges to a
    fixed point whose multipliers are all inside the unit circle. Also the fold's
    extrapolation: (1 - mu_max)^2 is linear in the slope near a fold; from the two
    stable solutions nearest to it."""
    branch = Branch(1, True, rtol, newton_tol)
    params = walker(slope_ok)
    y0 = _start_state(state, params)
    branch.solve(slope_ok, z0=stride_map.reduce_state(y0))
    if not branch.solutions[slope_ok][1]['stable']:
        raise PointFailure('no stable gait at the upper end %.6g rad' % slope_ok)

    def stable(alpha):
        try:
            return branch.solve(alpha)[1]['stable']
        except (GaitError, PointFailure):
            return False
    lo_ok, hi_bad = slope_ok, slope_bad
    if stable(hi_bad):
        raise PointFailure('the gait is still stable at the lower end %.6g rad' % slope_bad)
    n = 0
    while abs(lo_ok - hi_bad) > tol:
        mid = 0.5 * (lo_ok + hi_bad)
        n += 1
        if stable(mid):
            lo_ok = mid
        else:
            hi_bad = mid
    recs = [r for r in branch.records() if r['stable']]
    recs.sort(key=lambda r: abs(r['slope'] - lo_ok))
    fold = None
    near = [r for r in recs if abs(r['slope'] - lo_ok) > 4 * tol][:2]
    if len(near) == 2:
        (a1, m1), (a2, m2) = [(r['slope'], (1.0 - r['mu_abs_max']) ** 2) for r in near]
        if m1 != m2:
            fold = a1 - m1 * (a2 - a1) / (m2 - m1)
    value = {'kind': 'min_slope', 'slope': 0.5 * (lo_ok + hi_bad), 'bracket':
             sorted([lo_ok, hi_bad]), 'bisections': n, 'tol': tol,
             'fold_extrapolation': fold,
             'mu_at_limit': branch.solutions[lo_ok][1]['mu_abs_max'],
             'branch': branch.records()}
    return value, stride_map.full_state(branch.solutions[lo_ok][0].z)


def locate_max_slope(state, slope_ok: float, slope_bad: float, tol: float = 2e-6,
                     strides: int = 200, rtol: float = 1e-9):
    """The largest slope on which the walker keeps walking ``strides`` strides, by
    bisection between slope_ok (``state``: a section state of its attractor, or None)
    and slope_bad; each trial starts from the attractor state of the largest slope found
    walking so far (a continuation)."""
    y = _start_state(state, walker(slope_ok))
    lo, hi = slope_ok, slope_bad
    trials = []
    n = 0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        n += 1
        strides_done, _, wr = walk_strides(walker(mid), y, strides, rtol, with_theta=False)
        trials.append({'slope': mid, 'walks': wr.walks, 'strides': len(strides_done),
                       'reason': wr.reason})
        if wr.walks:
            lo = mid
            y = _section_state(strides_done[-1].y_end)
        else:
            hi = mid
    return ({'kind': 'max_slope', 'slope': 0.5 * (lo + hi), 'bracket': [lo, hi],
             'bisections': n, 'tol': tol, 'strides': strides, 'trials': trials}, y)


def min_slope_point(state, slope_ok: float, slope_bad: float, tol: float = 1e-7) -> dict:
    """:func:`locate_min_slope` as a sweep task (its value alone)."""
    return locate_min_slope(state, slope_ok, slope_bad, tol=tol)[0]


def max_slope_point(state, slope_ok: float, slope_bad: float, tol: float = 2e-6,
                    strides: int = 200) -> dict:
    """:func:`locate_max_slope` as a sweep task (its value alone)."""
    return locate_max_slope(state, slope_ok, slope_bad, tol=tol, strides=strides)[0]


# -- one passive gait (Fig. 5) -----------------------------------------------------------

def passive_gait_point(slope: float, hip_stiffness: float, max_strides: int = 150,
                       rtol: float = 1e-9) -> dict:
    """The stable passive gait at (slope, K_h): `cpgwalk passive`'s search."""
    params = walker(slope, hip_stiffness)
    res = passive_gait.find_passive_gait(params, max_strides=max_strides, rtol=rtol)
    if not res.walks:
        raise PointFailure(res.reason, {'slope': slope, 'hip_stiffness': hip_stiffness})
    d = res.as_dict()
    d.pop('transient', None)
    d.update({'slope': slope, 'hip_stiffness': hip_stiffness,
              'f_pend': params.pendulum_frequency()})
    return d
