"""`cpgwalk bench robustness`: what the metrics of `cpgwalk robustness` cost, each in
units of one stride of the same gait measured in the same command.

Rows (the gaits of docs/science/robustness.md at K_h = 10 N m/rad: the passive gait at
the default slope and the closed-loop fixed point of the default configuration):

* ``gsn passive`` / ``gsn cpg``: one Gait Sensitivity Norm (``loop.gait_sensitivity``:
  the linearised stride map by finite differences, then the Lyapunov solve); baseline one
  stride of the map it differences (``DisturbedStrideMap`` at rtol 1e-10, and
  ``DisturbedCoupledStrideMap`` at the map's rtol), undisturbed, each call with its
  setup (what a GSN pays per evaluation);
* ``step_down passive``: one bisection of the largest step down (``loop.limits``, the
  placement of ``paper.robustness_points``: stride 2, ``--quick`` 10 strides after it,
  else 40); baseline the time per stride of an undisturbed 20-stride
  ``loop.disturbed.walk`` (rtol 1e-9, what the trials integrate);
* ``rough passive``: the rough-ground walks of the steps-to-fall Monte Carlo
  (``loop.first_passage.passive_passage``, sigma 0.1 mm, which the gait survives, so every
  walk runs to its cap), the time per 1,000 steps; the same baseline.

Times are CPU seconds of this process, measured as `cpgwalk bench --passive` measures
them (``bench.timing.best_cpu``: a shared machine's load shows in wall time, not here); a
baseline is the best of several strides, a row the best of its repeats (1 with
``--quick``). The ratio is row / baseline: "one GSN costs N
strides". Finding the gaits is not timed.
"""


from walker_sim.bench.table import Column, emit, print_table
from walker_sim.bench.timing import best_cpu

#: the passive gait (K_h, slope), the roughness of the Monte Carlo rows [m] and its seed
HIP_STIFFNESS = 10.0
ROUGH_SIGMA = 1e-4
ROUGH_SEED = 1
#: the undisturbed walk whose time per stride is the walks' baseline
WALK_STRIDES = 20


def _gaits():
    """The passive gait (params, gait) and the closed loop's fixed point."""
    from walker_sim.core.walker_params import DEFAULT_SLOPE
    from walker_sim.loop import closed_loop as cl
    from walker_sim.loop import coupled_fixed_point as fpm
    from walker_sim.paper.robustness_points import _passive, passive_gait_task
    params, gait = _passive(passive_gait_task(HIP_STIFFNESS, DEFAULT_SLOPE))
    return params, gait, fpm.closed_loop_fixed_point(cl.LoopConfig())


def _baselines(params, gait, fp, repeats: int) -> dict:
    """One undisturbed stride of each map the rows integrate [CPU s]."""
    from walker_sim.loop import disturbed, stride_map
    from walker_sim.loop.coupled_stride_map import MAP_RTOL
    from walker_sim.loop.disturbed import DisturbedStrideMap
    from walker_sim.loop.disturbed_coupled import DisturbedCoupledStrideMap
    y0 = stride_map.full_state(gait.z)
    pm = DisturbedStrideMap(params, rtol=1e-10)
    cm = DisturbedCoupledStrideMap(fp.config, fp.layout.spacing, MAP_RTOL,
                                   interpolation=fp.interpolation)
    return {
        'passive_map': best_cpu(lambda: pm(gait.z, 0.0, 0.0), repeats)[0],
        'cpg_map': best_cpu(lambda: cm.disturbed_stride(fp.z, 0.0), repeats)[0],
        'passive_walk': best_cpu(lambda: disturbed.walk(params, y0, WALK_STRIDES,
                                                        period_hint=gait.T),
                                 repeats)[0] / WALK_STRIDES}


def run(quick: bool = False) -> dict:
    """The rows (module docstring) and their baselines."""
    from walker_sim.loop import first_passage as fpt
    from walker_sim.loop import gait_sensitivity as gs
    from walker_sim.loop import limits
    from walker_sim.paper.robustness_points import PLACEMENT
    repeats = 1 if quick else 3
    params, gait, fp = _gaits()
    base = _baselines(params, gait, fp, 3 if quick else 10)
    after = 10 if quick else limits.STRIDES_AFTER
    steps = 200 if quick else 1000
    rows = []

    def row(name, baseline, fn, per=1.0, **extra):
        t, value = best_cpu(fn, repeats)
        rows.append(dict(name=name, seconds=t * per, baseline=base[baseline],
                         baseline_name=baseline, ratio=t * per / base[baseline], **extra))
        return value

    r = row('gsn passive', 'passive_map', lambda: gs.passive_gsn(params, gait.z))
    rows[-1].update(strides=r.strides, gsn=r.as_dict().get('step_time'))
    r = row('gsn cpg', 'cpg_map', lambda: gs.coupled_gsn(fp.config, fp.z, fp.layout.spacing))
    rows[-1].update(strides=r.strides, gsn=r.as_dict().get('step_time'))
    trial = limits.passive_trial(params, gait, 'step_down', PLACEMENT, after)
    lim = row('step_down passive', 'passive_walk',
              lambda: limits.bisect_limit('step_down', trial), strides_after=after)
    rows[-1].update(limit=lim.limit, trials=len(lim.trials))
    p = row('rough passive (per 1000 steps)', 'passive_walk',
            lambda: fpt.passive_passage(params, gait, ROUGH_SIGMA, ROUGH_SEED, steps),
            per=1000.0 / steps, steps=steps, sigma=ROUGH_SIGMA)
    rows[-1]['passage'] = p.as_dict()
    return {'quick': bool(quick), 'repeats': repeats, 'baselines': base, 'rows': rows,
            'passive_T': float(gait.T), 'cpg_T': float(fp.stride.T)}


def _run(r) -> str:
    """What the row simulated: map evaluations (GSN), walks (bisection), steps."""
    if 'strides' in r:
        return '%d maps' % r['strides']
    if 'trials' in r:
        return '%d walks' % r['trials']
    return '%d steps' % r['passage'].get('steps', r['steps'])


def show(res: dict) -> None:
    print('Robustness metrics, K_h = %g N m/rad (passive T = %.3f s, CPG T = %.3f s); CPU '
          's of this process, best of %d; ratio: the row in strides of the baseline map'
          % (HIP_STIFFNESS, res['passive_T'], res['cpg_T'], res['repeats']))
    print_table((Column('metric', -31), Column('CPU s', 9), Column('baseline', -13),
                 Column('stride s', 9), Column('ratio', 9), Column('strides run', 12)), [
        [r['name'], '%.3f' % r['seconds'], r['baseline_name'], '%.4f' % r['baseline'],
         '%.0fx' % r['ratio'], _run(r)] for r in res['rows']])
    sd = next(r for r in res['rows'] if r['name'].startswith('step_down'))
    print('  step down: limit %.4f m in %d trials of %d strides after the step'
          % (sd['limit'], sd['trials'], sd['strides_after']))


def main(args) -> int:
    res = run(quick=getattr(args, 'quick', False))
    emit(res, args, show)
    return 0


if __name__ == '__main__':       # python -m walker_sim.bench.robustness [--quick]
    import sys
    show(run(quick='--quick' in sys.argv))
