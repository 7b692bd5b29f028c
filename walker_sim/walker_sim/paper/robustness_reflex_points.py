"""Point functions of `cpgwalk robustness`'s reflex study (module level, for the sweep's
workers): the metrics of the paper's default configuration in the sampled loop, the CPG
alone or with the reflex (``core.reflex``) at a scale of the recommended setting's gains.

A gait of the study is the sampled loop of ``LoopConfig()`` (K_h 10, g_p 19, tau_c 50 ms,
h 1 ms, level ground, the 20 s warm start) with the reflex ``rx.RECOMMENDED`` whose gains
k_p and k_d are multiplied by ``scale`` (its shape, scales and M_max unchanged; scale 0:
no reflex, the CPG alone) and the built-in reference of that configuration
(``rx.paper_reference``). Every metric disturbs it at stride ``AT`` (60), where the gait
has nearly converged, from one :class:`loop.checkpoint.Checkpoint` per gait and worker
process (the 60 undisturbed strides are run once; the walks continue a copy):

* ``gait``: the last stride before the checkpoint (T, S, v, E_m, eta);
* ``step_down``, ``step_up``, ``push_forward``, ``push_backward``: ``loop.limits``'s
  bisection, the disturbance at stride 60 (pushes of 0.1 s at phase 0.5, as the other
  studies place them at stride 2), survived = no fall or stall in ``strides_after``
  strides after it;
* ``passages``: walks on rough ground of ``sigma`` from the checkpoint (the seeds
  ``seeds``) to a fall or ``cap`` steps;
* ``recovery``: strides back within 1 % in T and S after a floor step of ``size`` at
  stride 60 and the extra E_m (``loop.first_passage.recovery``; it includes the reflex's
  share of the hip moment, which is part of the one command).
"""

import dataclasses
import functools

from cpg_controller.core import reflex as rx
from walker_sim.loop import checkpoint as ckm
from walker_sim.loop import limits
from walker_sim.loop import reflex_reference as rr
from walker_sim.loop.config import LoopConfig
from walker_sim.paper.robustness_points import PLACEMENT
from walker_sim.sweep.items import PointFailure

#: the stride the disturbances come at (after the warm start; the gait has converged to
#: 1e-3 there, reflex.md)
AT = 60
#: where the limits and the recovery put their disturbance
SAMPLED_PLACEMENT = dataclasses.replace(PLACEMENT, step_at_stride=AT, push_at_stride=AT)
METRICS = ('gait',) + limits.KINDS + ('passages', 'recovery')


def reflex_params(scale: float) -> rx.ReflexParams:
    """The recommended setting with its gains times ``scale`` (0: the reflex is off)."""
    r = rx.RECOMMENDED
    if scale == 0.0:
        return dataclasses.replace(r, reflex=False)
    return dataclasses.replace(r, reflex_k_p=scale * r.reflex_k_p,
                               reflex_k_d=scale * r.reflex_k_d)


def config(scale: float) -> LoopConfig:
    """The study's configuration at this gain scale (0: the CPG alone, no reflex)."""
    if scale == 0.0:
        return LoopConfig()
    refs = (rx.paper_reference('right'), rx.paper_reference('left'))
    return rr.with_reflex(LoopConfig(), reflex_params(scale), refs)


@functools.lru_cache(maxsize=4)
def checkpoint(scale: float) -> ckm.Checkpoint:
    """The gait's checkpoint before stride AT (once per process and scale; the walks
    copy it)."""
    return ckm.Checkpoint(config(scale), AT)


def reflex_metric_point(scale: float, metric: str, strides_after: int = 20,
                        sigma: float = 0.0, seeds=(), cap: int = 0,
                        size: float = 0.0) -> dict:
    """One metric of the gait at this gain scale (module docstring); a dict."""
    if metric not in METRICS:
        raise ValueError('metric = %r; allowed: %s' % (metric, ', '.join(METRICS)))
    try:
        ck = checkpoint(float(scale))
    except ckm.NoGait as e:
        raise PointFailure(str(e), {'scale': scale})
    if metric == 'gait':
        g = ck.gait
        return {'index': g.index, 'T': g.T, 'S': g.S, 'v': g.v, 'E_exp': g.E_exp,
                'E_m': g.E_m, 'eta': g.eta, 'W': g.W}
    if metric in limits.KINDS:
        lim = limits.bisect_limit(metric, ck.trial(metric, SAMPLED_PLACEMENT, strides_after))
        return {'limit': lim.limit, 'bracket': list(lim.bracket), 'unit': lim.unit,
                'trials': len(lim.trials)}
    if metric == 'passages':
        return {'passages': [ck.passage(sigma, s, cap).as_dict() for s in seeds]}
    try:
        rec = ck.recovery(size, strides_after)
    except ValueError as e:
        raise PointFailure(str(e), {'scale': scale})
    out = rec.as_dict()
    out['size'] = float(size)
    return out
