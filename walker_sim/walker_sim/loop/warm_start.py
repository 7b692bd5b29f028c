"""The warm start of the closed loop: where a run starts (pure).

CPG transients on level ground last tens of seconds and a cold start with zero CPG state
may fall. So a run starts from the passive gait with the same K_h on the slope
``warmup_slope`` (2.6e-3 rad, where the passive walker walks for every K_h of Fig. 5), and
for ``warmup`` seconds the CPGs are driven by the walking legs in open loop (their moments
are computed but not applied). At t = warmup the loop closes and the slope switches to the
requested one. Strides are counted from the first section crossing after closing.
``warmup = 0`` closes the loop at once (cold start). The walker_sim node starts the same
way (it calls :func:`initial_walker_state`).
"""

from walker_sim.loop import stride_map
from walker_sim.loop.config import LoopConfig
from walker_sim.loop.passive_gait import default_initial_state, find_passive_gait


def initial_walker_state(cfg: LoopConfig):
    """(state, description): the passive gait for the warm start (K_h of the run, slope
    ``warmup_slope``) on the section, or the stored state nearest to it when the search
    fails."""
    res = find_passive_gait(cfg.warmup_walker, max_strides=60, conv_tol=1e-6)
    if res.gait is not None:
        return stride_map.full_state(res.gait.z), 'passive gait at K_h = %g, slope = %g' % (
            cfg.walker.hip_stiffness, cfg.warmup_slope)
    y0, _, desc = default_initial_state(cfg.warmup_walker)
    return y0, desc


def stored_walker_state(cfg: LoopConfig):
    """(state, description): the stored passive fixed point nearest to the warm start's
    (K_h, warmup_slope), without a search (fast; the node's ``initial_state: stored``)."""
    y0, _, desc = default_initial_state(cfg.warmup_walker)
    return y0, desc
