"""Point functions of `cpgwalk robustness` (module level, for the sweep's workers).

A gait is a plain dict (it pickles and hashes for the cache): ``{'kind': 'passive',
'hip_stiffness', 'slope', 'z', 'T', 'S'}`` (the passive gait's section state) or
``{'kind': 'cpg', 'cfg', 'z', 'spacing', 'T', 'S', 'E_exp', 'mass'}`` (a closed-loop
fixed point of the continuous coupling, a chain state of
:mod:`walker_sim.paper.closed_loop_points`). :func:`metric_point` computes one metric
of one gait:

* ``gsn``: the Gait Sensitivity Norm of the step time [s/m] (``loop.gait_sensitivity``);
* ``step_down``, ``step_up``, ``push_forward``, ``push_backward``: the largest
  disturbance survived (``loop.limits``; steps and pushes at stride 2, pushes of 0.1 s at
  phase 0.5, as in docs/science/robustness.md), with ``strides_after`` strides to survive;
* ``passages``: walks on rough ground of ``sigma`` for the seeds ``seeds`` to a fall or
  ``cap`` steps (``loop.first_passage``), the Monte Carlo batch of the steps to fall;
* ``recovery``: strides back within 1 % in T and S after a floor step of ``size`` at
  stride 2, and the extra E_m (``loop.first_passage.recovery``).
"""

import types

import numpy as np

from walker_sim.core.disturbance import Disturbance
from walker_sim.loop import first_passage as fpt
from walker_sim.loop import limits
from walker_sim.loop import passive_gait
from walker_sim.paper.passive_orbits import walker
from walker_sim.sweep.items import PointFailure

#: where the limits and the recovery put their disturbance
PLACEMENT = Disturbance(step_at_stride=2, push_at_stride=2, push_phase=0.5,
                        push_duration=0.1)
METRICS = ('gsn',) + limits.KINDS + ('passages', 'recovery')


def passive_gait_task(hip_stiffness: float, slope: float) -> dict:
    """The stable passive gait at (slope, K_h) as a gait dict, with its speed."""
    params = walker(slope, hip_stiffness)
    res = passive_gait.find_passive_gait(params, max_strides=150, rtol=1e-9)
    if not res.walks or res.gait is None:
        raise PointFailure(res.reason or 'no periodic gait',
                           {'hip_stiffness': hip_stiffness})
    g = res.gait
    return {'kind': 'passive', 'hip_stiffness': float(hip_stiffness), 'slope': float(slope),
            'z': np.asarray(g.z, float), 'T': float(g.T), 'S': float(g.S),
            'v': float(g.S / g.T), 'E_exp': 0.0, 'E_m': 0.0}


def cpg_gait(summary: dict, state: dict) -> dict:
    """A closed-loop chain point (its summary and state) as a gait dict."""
    cfg = state['cfg']
    return {'kind': 'cpg', 'cfg': cfg, 'z': np.asarray(state['z'], float),
            'spacing': float(state['spacing']), 'T': summary['T'], 'S': summary['S'],
            'v': summary['v'], 'E_exp': summary['E_exp'], 'E_m': summary['E_m'],
            'hip_stiffness': cfg.walker.hip_stiffness, 'g_p': cfg.cpg_right.g_p,
            'u0': cfg.cpg_right.u0, 'tau_c': cfg.cpg_right.tau_c,
            'g_d': cfg.cpg_right.g_d_effective, 'mass': cfg.walker.total_mass}


def _passive(gait):
    params = walker(gait['slope'], gait['hip_stiffness'])
    return params, types.SimpleNamespace(z=np.asarray(gait['z'], float), T=gait['T'],
                                         S=gait['S'])


def _fixed_point(gait):
    return fpt.fixed_point_of(gait['cfg'], gait['z'], gait['spacing'])


def metric_point(gait: dict, metric: str, strides_after: int = 40, sigma: float = 0.0,
                 seeds=(), cap: int = 0, size: float = 0.0) -> dict:
    """One metric of one gait (module docstring); the value is a dict."""
    if metric not in METRICS:
        raise ValueError('metric = %r; allowed: %s' % (metric, ', '.join(METRICS)))
    passive = gait['kind'] == 'passive'
    if metric == 'gsn':
        from walker_sim.loop import gait_sensitivity as gs
        if passive:
            params, g = _passive(gait)
            r = gs.passive_gsn(params, g.z)
        else:
            r = gs.coupled_gsn(gait['cfg'], gait['z'], gait['spacing'])
        d = r.as_dict()
        return {'gsn': (d.get('step_time') if d else None), 'detail': d}
    if metric in limits.KINDS:
        if passive:
            params, g = _passive(gait)
            trial = limits.passive_trial(params, g, metric, PLACEMENT, strides_after)
        else:
            trial = limits.fixed_point_trial(_fixed_point(gait), metric, PLACEMENT,
                                             strides_after)
        lim = limits.bisect_limit(metric, trial)
        return {'limit': lim.limit, 'bracket': list(lim.bracket), 'unit': lim.unit,
                'trials': len(lim.trials)}
    if metric == 'passages':
        return {'passages': [_passage(gait, sigma, s, cap).as_dict() for s in seeds]}
    return _recovery(gait, size, strides_after)


def _passage(gait, sigma, seed, cap):
    if gait['kind'] == 'passive':
        params, g = _passive(gait)
        return fpt.passive_passage(params, g, sigma, seed, cap)
    return fpt.coupled_passage(_fixed_point(gait), sigma, seed, cap)


def _recovery(gait, size, strides_after):
    import dataclasses
    dist = dataclasses.replace(PLACEMENT, step=float(size))
    n = dist.step_at_stride + 1 + strides_after
    if gait['kind'] == 'passive':
        from walker_sim.loop import disturbed, stride_map
        params, g = _passive(gait)
        w = disturbed.walk(params, stride_map.full_state(g.z), n, dist, period_hint=g.T)
        walks, strides, reason = w.walks, w.strides, w.reason
        rec = fpt.recovery(strides, dist.step_at_stride, g.T, g.S, energy=False)
    else:
        from walker_sim.loop.continuous_disturbed import run_from_fixed_point
        fp = _fixed_point(gait)
        res = run_from_fixed_point(fp, (n + 0.25) * fp.stride.T, dist)
        walks, strides, reason = res.walks, res.strides, res.reason
        m = fp.stride
        rec = fpt.recovery(strides, dist.step_at_stride, m.T, m.S, m.E_exp,
                           gait['cfg'].walker.total_mass)
    if not walks:
        raise PointFailure('fell after the step of %g m: %s' % (size, reason))
    out = rec.as_dict()
    out['size'] = float(size)
    return out
