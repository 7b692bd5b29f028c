"""Point functions of the passive walker's route to chaos (Sect. 3.1, Fig. 4): the
pitchfork and the period doublings located on the Floquet multipliers, and Feigenbaum's
estimate of the onset of chaos; for :mod:`walker_sim.sweep` (module level, picklable
inputs and outputs). Slopes in rad.

* :func:`locate_pitchfork` (a chain's first point): the symmetric gait (fixed point of the
  half-stride map H, so Newton cannot leave it) followed up the slope until a real
  multiplier of the stride map P (= mu_H^2) passes +1, that slope located on the
  multiplier; then the limping gait seeded past it for the next point.
* :func:`locate_period_doubling` (the next chain points): the stable k-stride gait
  followed up the slope by Newton on P^k until a multiplier passes -1, located on it; then
  the 2k-stride gait born there is found (simulated from the k-stride gait pushed along
  that multiplier's eigenvector) and handed on.
* :func:`cascade_point`: either, as one chain of the sweep.
* :func:`feigenbaum`: alpha_chaos from the period-doubling slopes, by Eq. 5 as printed and
  by the geometric series it stands for.

Located crossings use :func:`locate_crossing`: a bracket [a, b] with the sign change of
mu(alpha) - mu_c, narrowed by bisection or (default) by the Illinois variant of regula
falsi, which never leaves the bracket and falls back to a bisection step when one end
stalls; the result is the final bracket's root estimate and its width.
"""

from typing import Callable, List

import numpy as np

from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import stride_map
from walker_sim.loop.stride_map import GaitError
from walker_sim.paper.passive_orbits import Branch, start_state, walker
from walker_sim.sweep.items import PointFailure

#: Feigenbaum's constant delta (Eq. 4) to double precision (the value the paper prints,
#: rounded: :data:`walker_sim.paper.numbers.FEIGENBAUM_DELTA`).
FEIGENBAUM_DELTA = 4.669201609102990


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
    y0 = start_state(None, params)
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
