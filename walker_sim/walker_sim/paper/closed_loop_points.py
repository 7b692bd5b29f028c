"""The CPG-driven walker along K_h, g_p, tau_c and u0 (Sect. 3.2, 3.3, Figs. 6 to 10):
point functions for :mod:`walker_sim.sweep`, on the closed loop's fixed points.

Every gait is a fixed point of the stride map of the continuous coupling
(``loop.coupled_stride_map.CoupledStrideMap``, level ground unless said), found by
``loop.coupled_newton.closed_loop_newton`` (``jacobian='krylov'``) from the previous point
of its chain (its state z and the Jacobian carried on), then again from there with the
delay line joined onto the exact history of the stride from it, until it returns to itself
on its own exact history (``loop.coupled_stride_map``, modelling choice 3: a heel strike in
a long delay line, as in Fig. 9); a chain's first point starts from the warm start by
``loop.coupled_fixed_point.closed_loop_fixed_point``. Stability is the Floquet multipliers'
(largest |mu| < 1), never how long a walk lasted.

* :func:`base_point` (task): the paper's default gait from its warm start, the seed of
  every closed-loop chain.
* :func:`speed_matched_point` (chain point, Figs. 6 to 8): at one K_h, the g_p for which
  the closed loop walks at the passive walker's speed (Fig. 5, on the default slope)
  there, by a safeguarded secant in log g_p on fixed points; curves ``default`` (g_d, g_i
  follow g_p), ``no_di`` (g_d = g_i = 0) and ``no_delay`` (g_d = g_i = tau_c = 0). Their
  first point (K_h = 10, :func:`speed_matched_start`) is reached from the default gait by
  a homotopy (g_d, g_i scaled down to 0, then tau_c down to 0), speed-matched at every
  step; :func:`speed_edge` bisects for the smallest K_h with a stable speed-matched gait.
* :func:`gait_point` (chain point, Figs. 9, 10, Sect. 3.3): the fixed point for one set of
  parameters (tau_c, g_d rule, K_h, g_p, u0), continued from the previous.
* :func:`stability_edge` (task): bisection between a stable point and one that is
  unstable or has no fixed point, on |mu|max - 1 (regula falsi when both ends have
  multipliers, plain bisection when one end has no fixed point).
* :func:`fig6_point` (task, Fig. 6): theta_r, omega_r and M_r over one stride of a fixed
  point (:func:`orbit_series`), and of the passive gait at the same K_h.
"""

import dataclasses
import math
from typing import Optional

import numpy as np

from cpg_controller.core import cpg_core
from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core import walker_model as wm
from walker_sim.loop import coupled_fixed_point as fp
from walker_sim.loop import coupled_jacobian as cj
from walker_sim.loop import coupled_model as cm
from walker_sim.loop import coupled_newton as cs
from walker_sim.loop import stride_map
from walker_sim.loop.config import LoopConfig
from walker_sim.loop.stride_map import GaitError
from walker_sim.paper.numbers import DEFAULT_SLOPE
from walker_sim.paper.passive_orbits import walker
from walker_sim.paper.slope_points import passive_gait_point
from walker_sim.sweep.items import PointFailure

#: Appendix C's default afferent strength (Fig. 7's bottom panel is g_p relative to it).
G_P_DEFAULT = CpgParams().g_p
#: How many fixed points a speed match may evaluate.
MAX_EVALS = 14


def loop_config(hip_stiffness: float, g_p: float, u0: float = 1.0, tau_c: float = 0.05,
                di: float = 1.0, g_d: Optional[float] = None, follows_delay: bool = False,
                slope: float = 0.0) -> LoopConfig:
    """The closed loop for these parameters: g_d and g_i follow g_p times ``di`` (1: the
    paper's rules, 0: none), or g_d is given; ``follows_delay``: g_d = 0.08 g_p tau_c/50 ms."""
    base = CpgParams(g_p=float(g_p), u0=float(u0), tau_c=float(tau_c),
                     g_d_follows_delay=bool(follows_delay))
    gd = base.g_d_effective * di if g_d is None else float(g_d)
    gi = base.g_i_effective * di
    cpg = dataclasses.replace(base, g_d=float(gd), g_i=float(gi))
    walker = dataclasses.replace(fp.LoopConfig().walker, hip_stiffness=float(hip_stiffness),
                                 slope=float(slope))
    return LoopConfig(walker=walker, cpg_right=cpg, cpg_left=cpg, coupling='continuous')


# -- carrying a fixed point to a new configuration ---------------------------------------

def _start(state, cfg: LoopConfig):
    """(map, z0, A0) for cfg from a chain state (None: the warm start and the full
    fixed-point search of ``loop.coupled_fixed_point``)."""
    smap = fp.CoupledStrideMap(cfg)
    if state is None:
        try:
            r = fp.closed_loop_fixed_point(cfg)
        except GaitError as e:
            raise PointFailure('no gait from the warm start: %s' % e) from None
        sc = smap.layout.scales(r.z)
        return smap, r.z, (r.jacobian * sc[None, :]) / sc[:, None]
    z, A = np.asarray(state['z'], float), state['A']
    lay = smap.layout
    if lay.size == len(z) and abs(lay.spacing - state['spacing']) < 1e-15:
        return smap, z, A
    # a new delay line (tau_c changed): resample the old orbit; keep the walker-CPG block
    old = fp.CoupledStrideMap(state['cfg'], state['spacing'])
    zn = np.empty(lay.size)
    zn[:fp.Z_DELAY] = z[:fp.Z_DELAY]
    if lay.n_delay:
        try:
            zn[fp.Z_DELAY:] = old.orbit_history(z, lay.spacing * np.arange(
                1, lay.n_delay + 1)).ravel()
        except GaitError as e:
            raise PointFailure('the previous gait does not walk: %s' % e) from None
    return smap, zn, remap_jacobian(A, len(z), state['spacing'], lay)


def remap_jacobian(A, n_old_size, h_old, lay):
    """The scaled Jacobian of a map with another delay line, as a start for Newton: the
    walker-CPG block kept; a delay sample at lag j' h_new takes the row of the old sample
    nearest in lag, and its column scaled by h_new / h_old (a sample's weight in the
    history is proportional to the spacing); no old sample (tau_c was 0): zeros."""
    n_old = (n_old_size - fp.Z_DELAY) // 4
    An = np.zeros((lay.size, lay.size))
    An[:fp.Z_DELAY, :fp.Z_DELAY] = A[:fp.Z_DELAY, :fp.Z_DELAY]
    if n_old == 0 or lay.n_delay == 0:
        return An
    j_new = np.arange(1, lay.n_delay + 1)
    j_old = np.clip(np.rint(j_new * lay.spacing / h_old).astype(int), 1, n_old)
    idx_new = np.concatenate([np.arange(fp.Z_DELAY)] + [
        fp.Z_DELAY + c * lay.n_delay + j_new - 1 for c in range(4)])
    idx_old = np.concatenate([np.arange(fp.Z_DELAY)] + [
        fp.Z_DELAY + c * n_old + j_old - 1 for c in range(4)])
    col_scale = np.ones(len(idx_new))
    col_scale[fp.Z_DELAY:] = lay.spacing / h_old
    An[np.ix_(idx_new, idx_new)] = A[np.ix_(idx_old, idx_old)] * col_scale[None, :]
    return An


def _state(sol: cs.FixedPoint, smap, cfg, **extra) -> dict:
    d = {'z': sol.z, 'A': sol.A, 'spacing': smap.layout.spacing, 'cfg': cfg}
    d.update(extra)
    return d


def _solve(state, cfg, multipliers=True):
    smap, z0, A0 = _start(state, cfg)
    try:
        sol = cs.closed_loop_newton(smap, z0, 'krylov', A0=A0,
                                    multipliers=multipliers and not smap.layout.n_delay)
        if smap.layout.n_delay:
            sol = _on_exact_history(smap, sol, multipliers)
    except GaitError as e:
        raise PointFailure(str(e)) from None
    return sol, smap


def _on_exact_history(smap, sol, multipliers):
    """sol solved again from itself with the delay line joined onto the exact history of
    the stride from it, until it returns to itself there (no Newton step: a heel strike
    in the delay line, ``loop.coupled_stride_map`` modelling choice 3); then its
    multipliers. Strides, seconds and iterations are those of all the passes."""
    strides, newton_strides = sol.strides_simulated, sol.newton_strides
    seconds, iterations = sol.seconds_simulated, sol.newton_iterations
    residuals = list(sol.residuals)
    for _ in range(fp.MAX_POLISH + 1):
        sec0 = smap.seconds
        smap.keep_reference(sol.z)
        sol = cs.closed_loop_newton(smap, sol.z, 'krylov', A0=sol.A, multipliers=False)
        strides += 1 + sol.strides_simulated            # keep_reference's stride too
        newton_strides += 1 + sol.newton_strides
        seconds += smap.seconds - sec0
        iterations += sol.newton_iterations
        residuals += sol.residuals
        if sol.newton_iterations == 0:
            break
    else:
        raise PointFailure('the fixed point does not settle on its own exact history')
    sol.strides_simulated, sol.newton_strides = strides, newton_strides
    sol.seconds_simulated, sol.newton_iterations = seconds, iterations
    sol.residuals = residuals
    return cj.floquet(smap, sol) if multipliers else sol


def summary(sol: cs.FixedPoint, cfg: LoopConfig) -> dict:
    m = sol.stride
    mass = cfg.walker.total_mass
    c = cfg.cpg_right
    d = {k: float(getattr(m, k)) for k in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m',
                                            'T1', 'S1')}
    d['W_m'] = d['W'] / (mass * d['S'])          # J/(kg m), as E_m (Eq. 3)
    d.update(hip_stiffness=cfg.walker.hip_stiffness, slope=cfg.walker.slope, g_p=c.g_p,
             g_d=c.g_d_effective, g_i=c.g_i_effective, tau_c=c.tau_c, u0=c.u0,
             residual=sol.residual, newton_iterations=sol.newton_iterations,
             strides_simulated=sol.strides_simulated, newton_strides=sol.newton_strides)
    if sol.multipliers is not None:
        mu = sol.multipliers
        d.update(multipliers=[float(a) for a in np.abs(mu)[:8]],
                 multipliers_complex=[[float(x.real), float(x.imag)] for x in mu[:8]],
                 mu_max=sol.mu_max, stable=sol.stable)
    return d


# -- speed matching (Figs. 6 to 8) ----------------------------------------------------------

CURVES = {'default': {'di': 1.0, 'tau_c': 0.05},
          'no_di': {'di': 0.0, 'tau_c': 0.05},
          'no_delay': {'di': 0.0, 'tau_c': 0.0}}


def match_speed(state, make_cfg, g0: float, v_target: float, rtol_v: float = 1e-5,
                dlogv_dlogg: Optional[float] = None, multipliers: bool = True):
    """The g_p with v(g_p) = v_target (relative tolerance rtol_v), by a secant in log g_p,
    safeguarded (steps of at most a factor 2; a bracket once v_target is passed; a step
    that has no fixed point is halved). Returns (Solution, cfg, smap, evals, slope d log v
    / d log g_p)."""
    x = math.log(g0)
    evals = []                # (x, v - v_target, state)
    lo = hi = None            # bracket ends (x, err)
    slope = dlogv_dlogg if dlogv_dlogg and dlogv_dlogg > 0 else 0.3
    cur, last_good = state, None
    older = None              # (x, z) of the fixed point before cur (for the predictor)
    step_fail = 0
    while len(evals) < MAX_EVALS:
        cfg = make_cfg(math.exp(x))
        start = _predicted(cur, older, last_good, x)
        try:
            try:
                sol, smap = _solve(start, cfg, multipliers=False)
            except PointFailure:
                if start is cur:
                    raise
                sol, smap = _solve(cur, cfg, multipliers=False)
        except PointFailure as e:
            if last_good is None:
                raise
            step_fail += 1
            if step_fail > 4:
                raise PointFailure('speed match: no fixed point near g_p = %.4g (%s)'
                                   % (math.exp(x), e.reason)) from None
            x = 0.5 * (x + last_good[0])
            continue
        v = sol.stride.v
        err = math.log(v / v_target)
        evals.append((x, err))
        if last_good is not None and cur is not None:
            older = (last_good[0], np.asarray(cur['z'], float))
        last_good = (x, err)
        cur = _state(sol, smap, cfg)
        if abs(err) < rtol_v:
            break
        if err < 0:
            lo = (x, err) if lo is None or x > lo[0] else lo
        else:
            hi = (x, err) if hi is None or x < hi[0] else hi
        if len(evals) >= 2:
            (x1, e1), (x2, e2) = evals[-2], evals[-1]
            if x2 != x1 and (e2 - e1) / (x2 - x1) > 0:
                slope = (e2 - e1) / (x2 - x1)
        xn = x - err / slope
        if lo is not None and hi is not None:
            a, b = lo[0], hi[0]
            if not (min(a, b) < xn < max(a, b)):   # regula falsi inside the bracket
                xn = lo[0] - lo[1] * (hi[0] - lo[0]) / (hi[1] - lo[1])
        xn = min(max(xn, x - math.log(2.0)), x + math.log(2.0))
        step_fail = 0
        x = xn
    else:
        raise PointFailure('speed match did not converge in %d fixed points (v off by '
                           '%.2e relative)' % (MAX_EVALS, math.expm1(evals[-1][1])))
    if multipliers:
        cj.floquet(smap, sol)
    return sol, cfg, smap, len(evals), slope


def _predicted(cur, older, last, x):
    """The chain state ``cur`` (the fixed point at log g_p = last[0]) with its z moved
    along the secant through the fixed point before it (``older``) to log g_p = x: a
    first-order predictor for Newton's start. ``cur`` itself when there is no secant, the
    layouts differ or x is more than twice the secant's length away."""
    if older is None or last is None or cur is None:
        return cur
    x0, z0 = older
    x1, z1 = last[0], np.asarray(cur['z'], float)
    if z0.shape != z1.shape or x1 == x0 or abs(x - x1) > 2.0 * abs(x1 - x0):
        return cur
    return dict(cur, z=z1 + (z1 - z0) * ((x - x1) / (x1 - x0)))


def speed_matched_point(state, curve: str, hip_stiffness: float, v_target: float,
                        g_p_start: float = 19.0, rtol_v: float = 1e-5,
                        max_halvings: int = 3):
    """One K_h of a Fig. 7 curve: g_p such that the fixed point walks at v_target. From
    the previous K_h's point (``state``); where that fails, the K_h step is halved (the
    intermediate points, their passive speed interpolated linearly, are not reported)."""
    if state is None or 'kh' not in state:      # a chain's first point (seed: base_point)
        state, g0, dl = _homotopy_start(curve, hip_stiffness, v_target, g_p_start, rtol_v,
                                        state)
        state.update(kh=hip_stiffness, v_target=v_target, g_p=g0, dlog=dl, hist=[])
    target, halvings = float(hip_stiffness), 0
    while True:
        frac = 1.0 if state['kh'] == hip_stiffness else \
            (target - state['kh']) / (hip_stiffness - state['kh'])
        vt = state['v_target'] + frac * (v_target - state['v_target'])
        try:
            out, new = _speed_matched_step(state, curve, target, vt, rtol_v)
        except PointFailure as e:
            if halvings >= max_halvings or target == state['kh']:
                raise PointFailure('%s (at K_h = %g after halving the K_h step %d times; '
                                   'the last gait at K_h = %g)' % (e.reason, target, halvings,
                                                                   state['kh'])) from None
            halvings += 1
            target = 0.5 * (state['kh'] + target)
            continue
        if target == hip_stiffness:
            out['kh_halvings'] = halvings
            return out, new
        state, target = new, float(hip_stiffness)


def speed_matched_start(state, curve: str, hip_stiffness: float, v_target: float) -> dict:
    """The first point of a Fig. 7 curve as a task (its up and down chains start from its
    state): :func:`speed_matched_point` from the chain seed ``state``."""
    out, st = speed_matched_point(state, curve, hip_stiffness, v_target)
    return {'summary': out, 'state': st}


def _speed_matched_step(state, curve, hip_stiffness, v_target, rtol_v):
    spec = CURVES[curve]
    g0 = state['g_p']
    hist = state.get('hist') or []
    z_prev = np.asarray(state['z'], float)
    if hist and hist[-1][0] != state['kh']:       # extrapolate log g_p and z linearly in K_h
        k1, g1 = hist[-1][:2]
        frac = (hip_stiffness - state['kh']) / (state['kh'] - k1)
        slope = (math.log(g0) - math.log(g1)) / (state['kh'] - k1)
        g0 = g0 * math.exp(max(-0.7, min(0.7, slope * (hip_stiffness - state['kh']))))
        z1 = np.asarray(state['z'], float)
        if len(hist[-1]) > 2 and np.shape(hist[-1][2]) == z1.shape and abs(frac) <= 2.0:
            state = dict(state, z=z1 + (z1 - hist[-1][2]) * frac)

    def make(g):
        return loop_config(hip_stiffness, g, tau_c=spec['tau_c'], di=spec['di'])
    sol, cfg, smap, n, slope = match_speed(state, make, g0, v_target, rtol_v,
                                           state.get('dlog'))
    out = summary(sol, cfg)
    g = cfg.cpg_right.g_p
    out.update(curve=curve, v_target=v_target, speed_evals=n, g_p_relative=g / G_P_DEFAULT)
    return out, _state(sol, smap, cfg, g_p=g, dlog=slope, kh=hip_stiffness,
                       v_target=v_target,
                       hist=(hist + [(state['kh'], state['g_p'], z_prev)])[-2:])


def _homotopy_start(curve, hip_stiffness, v_target, g_p_start, rtol_v, state=None):
    """The chain state at the first K_h of a curve: the default gait (from ``state``,
    else the warm start), then g_d, g_i scaled down to 0 and tau_c down to 0 as the curve
    needs, speed-matched at each step."""
    g, dl = g_p_start, None
    steps = [('di', 1.0, 0.05)]
    if curve in ('no_di', 'no_delay'):
        steps += [('di', d, 0.05) for d in (0.5, 0.2, 0.0)]
    if curve == 'no_delay':
        steps += [('tau', 0.0, t) for t in (0.03, 0.01, 0.0)]
    for _, di, tau in steps:
        def make(gp, di=di, tau=tau):
            return loop_config(hip_stiffness, gp, tau_c=tau, di=di)
        try:
            sol, cfg, smap, _, dl = match_speed(state, make, g, v_target, 1e-3, dl,
                                                multipliers=False)
        except PointFailure as e:
            raise PointFailure('homotopy to %s: at g_d, g_i x %g, tau_c %g: %s'
                               % (curve, di, tau, e.reason)) from None
        g = cfg.cpg_right.g_p
        state = _state(sol, smap, cfg)
    return state, g, dl


# -- plain continuation (Figs. 9, 10, Sect. 3.3) ----------------------------------------

GAIT_PARAMS = ('hip_stiffness', 'g_p', 'u0', 'tau_c', 'gd_scale')


def gait_point(state, hip_stiffness: float = 10.0, g_p: float = 19.0, u0: float = 1.0,
               tau_c: float = 0.05, gd_rule: str = 'default', gd_scale: float = 1.0,
               require_stable: bool = True, max_halvings: int = 4):
    """The fixed point at these parameters, from the previous point's. ``gd_rule``:
    'default' (0.08 g_p, times ``gd_scale``), 'zero' (g_d = 0), 'delay' (0.08 g_p
    tau_c / 50 ms). Where Newton fails from the previous point, the step (all parameters
    together, linearly) is halved up to ``max_halvings`` times; the intermediate points
    are not reported. An unstable fixed point is a PointFailure ('unstable', its summary
    as the data) when ``require_stable``, so that a chain stops at the end of the stable
    range."""
    want = dict(hip_stiffness=float(hip_stiffness), g_p=float(g_p), u0=float(u0),
                tau_c=float(tau_c), gd_scale=float(gd_scale))
    prev = (state or {}).get('params')
    if prev is None or prev.get('gd_rule') != gd_rule:
        max_halvings = 0
    frac, halvings = 1.0, 0
    while True:
        target = want if frac == 1.0 else {
            k: prev[k] + frac * (want[k] - prev[k]) for k in GAIT_PARAMS}
        if frac != 1.0 and abs(target['tau_c'] - prev['tau_c']) > 0:
            target['tau_c'] = _whole_ms(target['tau_c'])
        cfg = _gd_config(target['hip_stiffness'], target['g_p'], target['u0'],
                         target['tau_c'], gd_rule, target['gd_scale'])
        try:
            sol, smap = _solve(state, cfg)
        except PointFailure as e:
            if halvings >= max_halvings:
                raise PointFailure('%s%s' % (e.reason, (' (after halving the step %d times)'
                                                        % halvings) if halvings else ''))
            halvings += 1
            frac *= 0.5
            continue
        if frac == 1.0:
            break
        state = _state(sol, smap, cfg, params=dict(target, gd_rule=gd_rule))
        prev, frac = state['params'], 1.0
    out = summary(sol, cfg)
    out.update(gd_rule=gd_rule, gd_scale=float(gd_scale), halvings=halvings)
    if require_stable and not out['stable']:
        raise PointFailure('unstable: |mu|max = %.5f' % out['mu_max'], out)
    return out, _state(sol, smap, cfg, params=dict(want, gd_rule=gd_rule))


def _whole_ms(tau):
    """tau rounded to 1 ms (the delay line is then a whole number of samples of a
    spacing near 5 ms)."""
    return round(tau * 1000.0) / 1000.0


def _gd_config(hip_stiffness, g_p, u0, tau_c, gd_rule, gd_scale=1.0):
    if gd_rule not in ('default', 'zero', 'delay'):
        raise ValueError("gd_rule = %r; allowed: 'default', 'zero', 'delay'" % (gd_rule,))
    if gd_rule == 'zero':
        gd = 0.0
    elif gd_rule == 'default':
        gd = 0.08 * g_p * gd_scale
    else:
        gd = None
    return loop_config(hip_stiffness, g_p, u0, tau_c, g_d=gd,
                       follows_delay=gd_rule == 'delay')


def stability_edge(state, name: str, ok_value: float, bad_value: float,
                   bad_mu: Optional[float], tol: float, fixed: dict):
    """The value of ``name`` (a gait_point parameter) where the gait stops being stable,
    between ``ok_value`` (stable; ``state`` is its chain state) and ``bad_value``
    (unstable with |mu|max = bad_mu, or no fixed point: bad_mu None). Regula falsi
    (Illinois) on |mu|max - 1 while both ends have multipliers, else bisection on "a
    stable fixed point exists". Returns the edge, the bracket, |mu|max at its ends and
    how the last bad end failed."""
    a, b = float(ok_value), float(bad_value)
    good = state
    mu_a = None
    mu_b = bad_mu
    reason_b = 'unstable (|mu|max %.5f)' % bad_mu if bad_mu is not None else 'no fixed point'
    side = 0
    steps = 0
    while abs(b - a) > tol and steps < 30:
        steps += 1
        if mu_a is not None and mu_b is not None and mu_b > 1.0 > mu_a:
            fa, fb = mu_a - 1.0, mu_b - 1.0
            if side == 1:
                fb *= 0.5
            elif side == -1:
                fa *= 0.5
            c = b - fb * (b - a) / (fb - fa)
            if not (min(a, b) < c < max(a, b)):
                c = 0.5 * (a + b)
        else:
            c = 0.5 * (a + b)
        try:
            out, st = gait_point(good, **dict(fixed, **{name: c}))
            mu_c, ok = out['mu_max'], True
        except PointFailure as e:
            mu_c, ok, st = (e.data or {}).get('mu_max'), False, None
            reason_c = e.reason
        if ok:
            a, mu_a, good = c, mu_c, st
            side = -1 if side != -1 else -2
        else:
            b, mu_b = c, mu_c
            reason_b = reason_c
            side = 1 if side != 1 else 2
    if mu_a is not None and mu_b is not None and mu_b > 1.0 > mu_a:
        edge = a + (1.0 - mu_a) * (b - a) / (mu_b - mu_a)
        how = 'multiplier'
    else:
        edge = 0.5 * (a + b)
        how = 'existence'
    return {'edge': float(edge), 'bracket': [float(a), float(b)], 'mu_at_bracket':
            [mu_a, mu_b], 'bad_reason': reason_b, 'located_by': how, 'tol': tol,
            'evaluations': steps}


def speed_edge(state, curve: str, ok_value: float, bad_value: float, v_of_kh: dict,
               tol: float):
    """The smallest K_h of a speed-matched curve with a stable gait: bisection between a
    stable speed-matched point (``state``) and one without a stable gait; the passive
    speed at intermediate K_h is interpolated (linear in K_h) from ``v_of_kh``.
    ``ok_point``: the summary of the lowest stable gait the bisection found (None when
    every midpoint was unstable or had no fixed point)."""
    ks = sorted(v_of_kh)
    a, b = float(ok_value), float(bad_value)
    good = state
    mu_a, ok_point = None, None
    reason = 'no stable gait'
    while abs(b - a) > tol:
        c = 0.5 * (a + b)
        vt = float(np.interp(c, ks, [v_of_kh[k] for k in ks]))
        try:
            out, st = speed_matched_point(good, curve, c, vt)
        except PointFailure as e:
            out, reason = None, e.reason
        if out is not None and out['stable']:
            a, good, mu_a, ok_point = c, st, out['mu_max'], out
        else:
            b = c
            if out is not None:
                reason = 'unstable (|mu|max %.5f)' % out['mu_max']
    return {'edge': 0.5 * (a + b), 'bracket': [a, b], 'mu_at_ok': mu_a,
            'bad_reason': reason, 'tol': tol, 'ok_point': ok_point}


def base_point() -> dict:
    """The paper's default gait (K_h = 10, g_p = 19, level ground) from its warm start:
    the seed of every closed-loop chain (so the warm start is simulated once)."""
    out, state = gait_point(None, hip_stiffness=10.0, g_p=19.0)
    return {'summary': out, 'state': state}


# -- one stride as time series (Fig. 6) --------------------------------------------------

def orbit_series(z, cfg: LoopConfig, spacing: float, n: int = 400) -> dict:
    """theta_r, omega_r and M_r over one stride from the fixed point z (t from the
    section), at n + 1 times: on the exact history of the stride from z, as its fixed
    point was solved (``loop.coupled_stride_map``, modelling choice 3)."""
    smap = fp.CoupledStrideMap(cfg, spacing)
    if smap.layout.n_delay:
        smap.keep_reference(z)
    T = smap.stride(z).metrics.T
    ts = np.linspace(0.0, T * (1.0 - 1e-9), n + 1)
    smap.load(z)
    smap._io[1] = 0
    smap._ts = np.ascontiguousarray(ts)
    smap._ys = np.full((len(ts), cm.N_STATE), np.nan)
    from walker_sim.core.gait_watchdog import GaitWatchdog
    wd = GaitWatchdog(smap.model.walker.fall_height, cfg.max_stride_time)
    wd.arm(0.0, 0.0)
    smap._stride(0, 0.0, smap.integ.y.copy(), wd)
    ys = smap._ys.copy()
    c = cfg.cpg_right
    M = np.array([cpg_core.moment(y[cm.CPG_R + cpg_core.U_F], y[cm.CPG_R + cpg_core.U_E],
                                  c.k_ee, c.k_ef) for y in ys])
    return {'t': ts.tolist(), 'theta_r': ys[:, wm.TH_R].tolist(),
            'omega_r': ys[:, wm.OM_R].tolist(), 'M_r': M.tolist(), 'T': float(T)}


def fig6_point(state, hip_stiffness: float, v_target: float) -> dict:
    """Fig. 6 at one K_h: the speed-matched default CPG gait's stride (from ``state``,
    the chain state of the Fig. 7 default curve there) and the passive gait's."""
    cpg = orbit_series(state['z'], state['cfg'], state['spacing'])
    pas = passive_gait_point(DEFAULT_SLOPE, hip_stiffness)
    params = walker(DEFAULT_SLOPE, hip_stiffness)
    z = np.array([pas['fixed_point'][k] for k in stride_map.Z_NAMES])
    sim = stride_map.StrideSimulator(params, rtol=1e-10)
    ts = np.linspace(0.0, pas['T'] * (1 - 1e-9), 401)
    wr = sim.walk(stride_map.full_state(z), 1, on_section=True, sample_times=ts)
    ys = wr.samples
    passive = {'t': ts[:len(ys)].tolist(), 'theta_r': ys[:, wm.TH_R].tolist(),
               'omega_r': ys[:, wm.OM_R].tolist(), 'M_r': [0.0] * len(ys), 'T': pas['T']}
    return {'hip_stiffness': hip_stiffness, 'cpg': cpg, 'passive': passive,
            'v_target': v_target}
