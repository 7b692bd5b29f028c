"""The closed loop's gait as a fixed point of its stride map, from a configuration (pure):
where Newton starts, and the fixed point followed along a parameter.

:func:`closed_loop_fixed_point` (what ``cpgwalk closed-loop --fixed-point`` runs) builds
the map of ``coupled_stride_map`` for a ``LoopConfig``, finds a start (a continuous
transient from the warm start until its strides are roughly converged, a nearby fixed
point with its delay line resampled when the layout differs, or a given state) and runs
``coupled_newton.closed_loop_newton`` from it, by default with full forward-difference
Jacobians; with a delay line, then again from that fixed point (and its Jacobian) on the
exact history of the stride from it, until it returns to itself on its own exact history
(``coupled_stride_map``, modelling choice 3: a heel strike in a long delay line, which no
interpolation of the samples follows). :func:`continue_fixed_points` follows a fixed
point through a list of values of one parameter, each point started from the previous
one, halving the step where Newton fails. Stability is the multipliers'
(``coupled_jacobian.stable``).
"""

import dataclasses
import time
from typing import List, Optional, Sequence

import numpy as np

from walker_sim.loop.config import LoopConfig
from walker_sim.loop.coupled_jacobian import scaled_residual
from walker_sim.loop.coupled_newton import (NEWTON_TOL, FixedPoint, FixedPointError,
                                            closed_loop_newton)
from walker_sim.loop.coupled_stride_map import (MAP_RTOL, Z_DELAY, CoupledStrideMap,
                                                default_spacing, delay_line_length,
                                                transient_start)
from walker_sim.loop.stride_map import GaitError

#: Newton passes on the fixed point's own exact history at most (modelling choice 3 of
#: ``coupled_stride_map``): one at tau_c = 0.05 and 0.15 s, two at 0.27 s
MAX_POLISH = 4


def closed_loop_fixed_point(cfg: LoopConfig, start=None, spacing: Optional[float] = None,
                            rtol: float = MAP_RTOL, until_converged: float = 1e-2,
                            interpolation: str = 'cubic', y0=None,
                            max_duration: float = 30.0, exact_history: bool = True,
                            **newton) -> FixedPoint:
    """The closed loop's periodic gait (continuous coupling) as a fixed point of its
    stride map, with its Floquet multipliers.

    :param start: where Newton starts: None (the warm start of ``cfg`` and a continuous
        transient until its strides are within ``until_converged`` of their limit), a
        :class:`FixedPoint` (e.g. of a nearby configuration; its delay line is resampled
        when the layout differs) or a state z of this map's layout.
    :param spacing: the delay line's sample spacing h [s] (default
        ``coupled_stride_map.default_spacing``).
    :param until_converged, max_duration: when the start transient stops (its strides
        within this relative distance of their limit, at most this many closed-loop
        seconds); Newton needs no more than a rough start.
    :param exact_history: join the delay line's samples onto the exact history of the
        orbit (``CoupledStrideMap.keep_reference``; the fixed point is then the continuous
        coupling's periodic gait, whatever the spacing and the interpolation), or (False)
        interpolate the samples alone (the fixed point then carries the interpolation's
        error: ``coupled_stride_map``, modelling choices 2 and 3).
    :param newton: options of ``coupled_newton.closed_loop_newton`` (jacobian, tol,
        max_iter, rel_step, ...).
    Raises FixedPointError (a GaitError) when there is no gait, ValueError for bad input.
    """
    t_wall = time.perf_counter()
    smap = CoupledStrideMap(cfg, spacing, rtol, interpolation=interpolation)
    try:
        z0, sec0, desc = _start_state(smap, start, y0, until_converged, max_duration)
        if exact_history and smap.layout.n_delay:
            res = _on_exact_history(smap, z0, sec0, desc, newton)
        else:
            res = closed_loop_newton(smap, z0, seconds_start=sec0, start=desc, **newton)
    except GaitError as e:
        err = e if isinstance(e, FixedPointError) else FixedPointError(
            'no gait to start from: %s' % e)
        err.seconds_simulated = smap.seconds
        raise err from None
    res.wall_seconds = time.perf_counter() - t_wall
    return res


def _on_exact_history(smap, z0, seconds_start, start, newton) -> FixedPoint:
    """Newton from z0 with the samples interpolated alone, then again from each result
    (and its Jacobian) with them joined onto the result's own exact history, until the
    residual on its own history is below tol (at most MAX_POLISH passes; each takes the
    error from about 1e-3 to 1e-6 and on at tau_c = 0.27 s). One FixedPoint for it all,
    with that residual and the stride on that history."""
    sec, strides = smap.seconds, smap.strides
    tol = newton.get('tol', NEWTON_TOL)
    res = closed_loop_newton(smap, z0, seconds_start=seconds_start, start=start, **newton)
    passes = [res]
    while True:
        smap.keep_reference(res.z)
        st = smap.stride(res.z)
        residual = scaled_residual(res.z, st.z_end, res.scales)
        if residual < tol:
            break
        if len(passes) > MAX_POLISH:
            raise FixedPointError('the fixed point does not settle on its own exact history:'
                                  ' residual %.2e after %d passes' % (residual, MAX_POLISH))
        kw = dict(newton)
        if newton.get('jacobian', 'forward') == 'krylov':
            kw['A0'] = res.A
        else:
            kw['DP0'] = res.jacobian
        res = closed_loop_newton(smap, res.z, **kw)
        passes.append(res)
    return dataclasses.replace(
        res, map_stride=st, residual=residual, start=start, seconds_start=seconds_start,
        seconds_simulated=seconds_start + smap.seconds - sec,
        strides_simulated=smap.strides - strides,
        newton_strides=sum(r.newton_strides for r in passes),
        newton_iterations=sum(r.newton_iterations for r in passes),
        jacobians=sum(r.jacobians for r in passes),
        residuals=[x for r in passes for x in r.residuals])


def _start_state(smap, start, y0, until_converged, max_duration):
    """(z0, seconds simulated for it, description) for :func:`closed_loop_fixed_point`."""
    if start is None:
        ts = transient_start(smap, y0, until_converged, max_duration)
        return ts.z, ts.seconds, (
            'continuous transient from the warm start, %.1f s (%d closed-loop strides, '
            '%s to %g)' % (ts.seconds, len(ts.strides),
                           'converged' if ts.converged else 'not converged',
                           until_converged))
    if isinstance(start, FixedPoint):
        sec0 = smap.seconds
        z0 = adapt_state(start, smap)
        return z0, smap.seconds - sec0, 'the fixed point of a nearby configuration'
    z0 = np.asarray(start, float)
    if z0.shape != (smap.layout.size,):
        raise ValueError('start has shape %s, expected (%d,): the state of a map with %d '
                         'delay samples' % (z0.shape, smap.layout.size, smap.layout.n_delay))
    return z0, 0.0, 'a given state'


def adapt_state(fp: FixedPoint, smap: CoupledStrideMap) -> np.ndarray:
    """The fixed point ``fp`` as a state of ``smap``'s layout: unchanged when the layouts
    agree, else the delay line resampled from fp's periodic orbit (a changed tau_c or h).
    """
    lay = smap.layout
    if lay == fp.layout:
        return fp.z.copy()
    old = CoupledStrideMap(fp.config, fp.layout.spacing, fp.rtol,
                           interpolation=fp.interpolation)
    z = np.empty(lay.size)
    z[:Z_DELAY] = fp.z[:Z_DELAY]
    if lay.n_delay:
        z[Z_DELAY:] = old.orbit_history(fp.z, lay.spacing * np.arange(1, lay.n_delay + 1)
                                        ).ravel()
    smap.seconds += old.seconds
    return z


#: the parameters :func:`continue_fixed_points` follows, with their other names
CONTINUATION_PARAMETERS = {'hip_stiffness': 'walker', 'slope': 'walker', 'g_p': 'cpg',
                           'tau_c': 'cpg', 'u0': 'cpg'}
ALIASES = {'K_h': 'hip_stiffness', 'k_h': 'hip_stiffness', 'alpha': 'slope'}


def with_parameter(cfg: LoopConfig, name: str, value: float) -> LoopConfig:
    """``cfg`` with one parameter changed (both CPGs for a CPG parameter). ValueError with
    the field, the value and what is allowed when the value is out of range."""
    parameter_value(cfg, name)                  # refuses an unknown name
    key = ALIASES.get(name, name)
    if CONTINUATION_PARAMETERS[key] == 'walker':
        return dataclasses.replace(cfg, walker=dataclasses.replace(cfg.walker,
                                                                   **{key: float(value)}))
    return dataclasses.replace(cfg, cpg_right=dataclasses.replace(cfg.cpg_right,
                                                                  **{key: float(value)}),
                               cpg_left=dataclasses.replace(cfg.cpg_left,
                                                            **{key: float(value)}))


def parameter_value(cfg: LoopConfig, name: str) -> float:
    """The value of a continuation parameter in ``cfg`` (the right CPG's for a CPG one)."""
    key = ALIASES.get(name, name)
    part = CONTINUATION_PARAMETERS.get(key)
    if part is None:
        raise ValueError('parameter %r cannot be followed; allowed: %s' % (
            name, ', '.join(list(CONTINUATION_PARAMETERS) + list(ALIASES))))
    return float(getattr(cfg.walker if part == 'walker' else cfg.cpg_right, key))


@dataclasses.dataclass
class ContinuationPoint:
    """One requested value of a continuation: its fixed point, or why there is none."""

    value: float
    result: Optional[FixedPoint]
    reason: str = ''            # why there is no result ('' when there is)
    halvings: int = 0           # steps halved on the way to this value

    @property
    def ok(self) -> bool:
        return self.result is not None


def continue_fixed_points(base_cfg: LoopConfig, name: str, values: Sequence[float],
                          start=None, spacing: Optional[float] = None,
                          rtol: float = MAP_RTOL, max_halvings: int = 4,
                          on_point=None, **newton) -> List[ContinuationPoint]:
    """Follow the closed loop's fixed point along one parameter (``hip_stiffness`` or
    ``K_h``, ``slope``, ``g_p``, ``tau_c``, ``u0``) through ``values``, in order.

    Each point starts from the previous fixed point (its delay line resampled when tau_c
    changes the layout); where Newton fails, the step from the last fixed point is halved
    (at most ``max_halvings`` times, the intermediate fixed points are not reported), and
    a value still without a fixed point is reported with the reason, the next one starting
    again from the last fixed point found. Stability is the multipliers' (an unstable
    fixed point is a result, with ``stable`` False), never a walk's duration.

    :param start: the first point's start: None (its warm start), a :class:`FixedPoint`
        or a state z (see :func:`closed_loop_fixed_point`).
    :param spacing: the delay-line spacing (default ``coupled_stride_map.default_spacing`` of
        each tau_c).
    :param on_point: called with each :class:`ContinuationPoint` as it is done.
    :returns: one :class:`ContinuationPoint` per value.
    """
    values = [float(v) for v in values]
    cfgs = [with_parameter(base_cfg, name, v) for v in values]    # refuse bad values first
    for c in cfgs:                      # and delay lines that do not fit the spacing
        delay_line_length(c.cpg_right.tau_c, spacing or default_spacing(c.cpg_right.tau_c))
    out = []
    prev = start
    prev_value = parameter_value(start.config, name) if isinstance(start, FixedPoint) else None
    for v, cfg in zip(values, cfgs):
        point = _continue_to(base_cfg, name, prev, prev_value, v, cfg, spacing, rtol,
                             max_halvings, newton)
        out.append(point)
        if point.ok:
            prev, prev_value = point.result, v
        if on_point is not None:
            on_point(point)
    return out


def _continue_to(base_cfg, name, prev, prev_value, value, cfg, spacing, rtol, max_halvings,
                 newton) -> ContinuationPoint:
    """The fixed point at ``value`` from ``prev`` (at ``prev_value``), halving the step
    where Newton fails."""
    if not isinstance(prev, FixedPoint):             # the first point: no step to halve
        try:
            return ContinuationPoint(value, closed_loop_fixed_point(
                cfg, prev, spacing, rtol, **newton))
        except GaitError as e:
            return ContinuationPoint(value, None, str(e))
    target, halvings, reason = value, 0, ''
    while True:
        c = cfg if target == value else with_parameter(base_cfg, name, target)
        try:
            res = closed_loop_fixed_point(c, prev, spacing, rtol, **newton)
        except GaitError as e:
            reason = str(e)
            if halvings >= max_halvings:
                return ContinuationPoint(value, None, '%s (at %s = %g, after halving the '
                                         'step %d times; the last fixed point: %s = %g)'
                                         % (reason, name, target, halvings, name,
                                            prev_value), halvings)
            halvings += 1
            target = 0.5 * (prev_value + target)
            continue
        if target == value:
            return ContinuationPoint(value, res, '', halvings)
        prev, prev_value, target = res, target, value      # an intermediate point
