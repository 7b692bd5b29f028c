"""Point functions of the passive walker along the slope and the hip stiffness (Sect. 3.1,
Figs. 3 and 5), for :mod:`walker_sim.sweep` (module level, picklable inputs and outputs:
floats, lists, dicts and numpy arrays). Slopes in rad, K_h in N m/rad.

* :func:`attractor` (a chain point): the stable gait on one slope, from the state the
  previous slope's gait ended in: walk, find the period k (1, 2, 4, 8, 16), polish it by
  Newton on P^k; or, when the walk settles into none, record its last strides (chaos).
* :func:`locate_min_slope`: the smallest slope with a stable gait: the symmetric gait
  followed down by Newton on H until it no longer exists or is unstable (a fold, where a
  multiplier reaches +1), located by bisection on that.
* :func:`locate_max_slope`: the largest slope on which the walker, started from the
  attractor of a slope where it walks, walks ``strides`` strides without falling
  (bisection on the outcome: beyond the period doublings the gait is chaotic and has no
  multipliers; it ends where the chaotic attractor does).
* :func:`passive_gait_point`: the stable gait for one (slope, K_h) (Fig. 5).
"""

import numpy as np

from walker_sim.loop import passive_gait, stride_map
from walker_sim.loop.stride_map import GaitError
from walker_sim.paper.passive_orbits import (Branch, genuine_period, orbit_summary,
                                             section_state, start_state, stride_rows,
                                             walk_strides, walker)
from walker_sim.sweep.items import PointFailure


# -- the attractor on one slope (Figs. 3, 4) ---------------------------------------------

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
    y0 = start_state(state, params)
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
            if g.stable and genuine_period(g, 1e3 * newton_tol):
                value = orbit_summary(params, g, rtol)
                value.update({'kind': 'periodic', 'slope': slope,
                              'hip_stiffness': hip_stiffness})
                return value, stride_map.full_state(g.z)
            if len(tried) >= 2:
                break
    y_last = section_state(strides[-1].y_end)
    rec, th, wr = walk_strides(params, y_last, record, rtol)
    if not wr.walks:
        raise PointFailure(wr.reason, {'slope': slope, 'strides': settle + len(rec)})
    value = {'kind': 'aperiodic', 'slope': slope, 'hip_stiffness': hip_stiffness,
             'period': 0, 'stable': None, 'symmetric': False,
             'T': float(np.mean([s.T for s in rec])), 'S': float(np.mean([s.S for s in rec])),
             'strides': stride_rows(rec, th), 'multipliers': None,
             'periods_tried': tried}
    return value, section_state(rec[-1].y_end)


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
    y0 = start_state(state, params)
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
    y = start_state(state, walker(slope_ok))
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
            y = section_state(strides_done[-1].y_end)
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
