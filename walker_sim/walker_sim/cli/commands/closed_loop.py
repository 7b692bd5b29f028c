"""`cpgwalk closed-loop`: the walker driven by two CPGs, offline (Sect. 3.2, 3.3).

Two ways to the gait: a transient (the warm start, then the closed loop for
``--duration``, the sampled or the continuous coupling), or with ``--fixed-point`` the
gait as a fixed point of the continuous coupling's stride map (Newton) with its Floquet
multipliers. Both report the same keys (``--json``), the fixed point its own besides.
"""

import json
import time

from cpg_controller.core.cpg_params import CpgParams
from cpgwalk_common import exit_codes
from cpgwalk_common.schema import spec_map
from walker_sim.cli import disturbance_options, reflex_options
from walker_sim.cli.commands.common import write_plot
from walker_sim.cli.commands.passive import (add_limit, gsn_none, gsn_note, print_gsn,
                                              print_limit)
from walker_sim.arg_types import finite_float, float_in, positive
from walker_sim.cli.validators import usage_error, walker_params, writable_file
from walker_sim.json_util import json_default, json_safe
from walker_sim.node_options import SimNodeOptions

_CPG = CpgParams()                                  # Appendix C defaults
#: the longest --duration: walker_sim's bound on its parameter ``duration`` (the graph's
#: run takes the same), so that an offline run cannot be asked to go on for ever
LONGEST_DURATION = spec_map(SimNodeOptions)['duration'].high
#: the per-stride keys of a run's result, the last stride's (or the fixed point's)
STRIDE_KEYS = ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m')


def add_parser(sub):
    p = sub.add_parser('closed-loop', help='the walker driven by two CPGs, offline')
    p.add_argument('--hip-stiffness', type=finite_float('--hip-stiffness'), default=10.0,
                   help='hip spring K_h [N m/rad] (default 10)')
    p.add_argument('--slope', type=finite_float('--slope'), default=0.0,
                   help='ground slope [rad] once the loop is closed (default 0: level)')
    p.add_argument('--g-p', type=finite_float('--g-p'), default=19.0,
                   help='afferent gain g_p [1/rad] (default 19); g_d, g_i follow it')
    p.add_argument('--u0', type=finite_float('--u0'), default=1.0,
                   help='tonic supra-spinal input u0 (default 1)')
    p.add_argument('--k-ee', type=finite_float('--k-ee'), default=_CPG.k_ee,
                   help='efferent gain k_eE [N m] (default 0.04; k_eF = 0.1 k_eE)')
    p.add_argument('--tau-c', type=finite_float('--tau-c'), default=_CPG.tau_c,
                   help='feedback delay tau_c [s] (default %g)' % _CPG.tau_c)
    p.add_argument('--g-d', type=finite_float('--g-d'), default=None,
                   help='velocity gain g_d [s/rad] (default: 0.08 g_p)')
    p.add_argument('--g-i', type=finite_float('--g-i'), default=None,
                   help='integral gain g_i [1/(rad s)] (default: 2 pi 0.62 g_p)')
    p.add_argument('--g-d-follows-delay', action='store_true',
                   help='g_d = 0.08 g_p tau_c / 0.05 (Sect. 3.2.3)')
    p.add_argument('--coupling', choices=('sampled', 'continuous'), default='sampled')
    p.add_argument('--control-period', type=positive('--control-period', ' s'),
                   default=1e-3, metavar='H',
                   help='control period h [s] of the sampled coupling, > 0, with tau_c a '
                        'whole number of periods (default 1e-3)')
    p.add_argument('--duration', default=30.0,
                   type=float_in('--duration', '0 < duration <= %g s' % LONGEST_DURATION,
                                 lambda v: 0.0 < v <= LONGEST_DURATION),
                   help='closed-loop time after the warm start [s], > 0 and at most %g, '
                        'walker_sim\'s own bound (default 30)' % LONGEST_DURATION)
    p.add_argument('--warmup', type=float_in('--warmup', 'warmup >= 0 s',
                                             lambda v: v >= 0.0), default=20.0,
                   help='open-loop warm start on the passive slope [s], >= 0, a whole '
                        'number of control periods (default 20; 0: cold start)')
    _add_solver_arguments(p)
    disturbance_options.add_arguments(p, 'the first after the loop closes; sampled '
                                      'coupling: a level or a push applies from the first '
                                      'control period at or after its time')
    disturbance_options.add_metric_arguments(
        p, 'the gait as a fixed point of the continuous coupling\'s stride map (found as '
        '--fixed-point does, also without it)', ' and walks for the whole --duration '
        '(sampled coupling, from the warm start; --duration must cover them)')
    reflex_options.add_arguments(p)
    p.add_argument('--json', action='store_true', help='print one JSON object (with '
                   '`steps`, heel strike to heel strike, for the sampled coupling; with '
                   '--reflex, `reflex`: its parameters, reference and residual on the gait)')
    p.set_defaults(func=run)


def _add_solver_arguments(p):
    """--until-converged, --rtol, --plot and the --fixed-point options."""
    p.add_argument('--until-converged', default=None, metavar='RTOL',
                   type=float_in('--until-converged', '0 < RTOL < 1',
                                 lambda v: 0.0 < v < 1.0),
                   help='0 < RTOL < 1: stop as soon as T, S and E_exp are each estimated '
                        'to be within RTOL (relative) of the value they converge to, by '
                        'extrapolating the geometric decay of their net change over the '
                        'last two windows of 10 strides (so after 21 strides at the '
                        'earliest; not "two strides agree"). Default: run the whole '
                        '--duration; `converged` then uses RTOL = 1e-4')
    p.add_argument('--rtol', type=float_in('--rtol', '0 < rtol < 1e-2',
                                           lambda v: 0.0 < v < 1e-2), default=None,
                   help='integrator tolerance, 0 < rtol < 1e-2 (default 1e-8; 1e-10 with '
                        '--fixed-point)')
    p.add_argument('--plot', metavar='FILE.png', type=writable_file('--plot', plot=True),
                   help='theta, omega, M of both legs over the last stride (Fig. 6) and '
                        'S, v, T, eta, E_m per stride (format from the extension: png, '
                        'pdf, svg, ...; checked before the run)')
    p.add_argument('--fixed-point', action='store_true',
                   help='the gait as a fixed point of the stride map of the continuous '
                        'coupling (Newton, Floquet multipliers) instead of a transient; '
                        '--until-converged is then the start transient\'s tolerance '
                        '(default 1e-2) and --duration its longest closed-loop time; with '
                        'a disturbance the continuous coupling then walks --duration '
                        'seconds from the fixed point under it (stride 0 starts there), '
                        'and --limit walks from it')
    p.add_argument('--history-spacing', type=positive('--history-spacing', ' s'),
                   default=None, metavar='H',
                   help='with --fixed-point: spacing of the delay-line samples [s] '
                        '(default tau_c / ceil(tau_c / 5 ms); tau_c must be a whole number '
                        'of it)')
    p.add_argument('--newton-tol', type=positive('--newton-tol', ''), default=None,
                   help='with --fixed-point: residual tolerance of Newton (default 1e-8)')


def run(args):
    """The CPG-driven walker offline: warm start, then the closed loop for --duration."""
    walker, cpg, cfg = _config(args)
    reflex_options.params(args)             # its usage errors before any computing
    if args.reflex and (cfg.coupling != 'sampled' or args.fixed_point):
        usage_error('--reflex needs the sampled coupling (without --fixed-point): the '
                    'continuous coupling has no reflex yet')
    if args.reflex and args.gsn and (args.reflex_power or reflex_options.rx.RECOMMENDED.reflex_power) <= 1.0:
        usage_error('--gsn with --reflex needs --reflex-power > 1 (a linear reflex changes '
                    'the linearised gait, and the GSN\'s stride map has no reflex yet)')
    dist = disturbance_options.disturbance(args, walker.leg_length)
    if dist.active and args.plot and cfg.coupling != 'sampled':
        usage_error('--plot with a disturbance needs the sampled coupling')
    args.disturbance = dist
    if args.limit:
        disturbance_options.limit_placement(args, dist)
        if not args.fixed_point and cfg.coupling != 'sampled':
            usage_error('--limit needs the sampled coupling or --fixed-point (for now)')
    if args.fixed_point:
        return _fixed_point(args, cfg)
    for flag, given in (('--history-spacing', args.history_spacing is not None),
                        ('--newton-tol', args.newton_tol is not None)):
        if given:
            usage_error('%s needs --fixed-point' % flag)
    cfg, args.reflex_info = reflex_options.configure(args, cfg)
    return _transient(args, walker, cpg, cfg)


def _config(args):
    """(walker, cpg, LoopConfig) of the arguments; a value they do not allow is a usage
    error (also tau_c not a whole number of control periods, for the sampled coupling)."""
    from walker_sim.loop import closed_loop as cl
    nan = float('nan')
    try:
        walker = walker_params(args)
        cpg = CpgParams(g_p=args.g_p, u0=args.u0, k_ee=args.k_ee, tau_c=args.tau_c,
                        g_d=nan if args.g_d is None else args.g_d,
                        g_i=nan if args.g_i is None else args.g_i,
                        g_d_follows_delay=args.g_d_follows_delay)
        cfg = cl.LoopConfig(walker=walker, cpg_right=cpg, cpg_left=cpg,
                            coupling=args.coupling, control_period=args.control_period,
                            warmup=args.warmup,
                            rtol=args.rtol if args.rtol is not None else 1e-8)
        from cpg_controller.core.cpg_core import delay_samples
        if cfg.coupling == 'sampled' and not args.fixed_point:
            delay_samples(cpg.tau_c, cfg.control_period)
    except ValueError as e:
        text = str(e)
        for field, option, value in (('warmup', '--warmup', args.warmup),
                                     ('tau_c', '--tau-c', args.tau_c)):
            if text.startswith(field + ' =') and 'whole number of control periods' in text:
                usage_error('%s %g s is not a whole number of control periods '
                            '(--control-period %g s)' % (option, value, args.control_period))
        usage_error(e)
    return walker, cpg, cfg


def _print_loop_stride(st):
    print('stride %3d  t=%8.3f s  T=%.5f s  S=%.5f m  v=%.5f m/s  W=%.3e J  E_exp=%.3e J  '
          'eta=%7.3f %%  E_m=%.5f J/(kg m)' % (st.index, st.t_end, st.T, st.S, st.v, st.W,
                                               st.E_exp, st.eta, st.E_m), flush=True)


def loop_params(walker, cpg):
    """The parameters of a closed-loop run, as closed-loop --json reports them."""
    return {'hip_stiffness': walker.hip_stiffness, 'slope': walker.slope, 'g_p': cpg.g_p,
            'g_d': cpg.g_d_effective, 'g_i': cpg.g_i_effective, 'u0': cpg.u0,
            'k_ee': cpg.k_ee, 'tau_c': cpg.tau_c}


def _transient(args, walker, cpg, cfg):
    """closed-loop without --fixed-point: the warm start, then the closed loop."""
    from walker_sim.loop import closed_loop as cl
    t0 = time.perf_counter()
    y0, desc = cl.initial_walker_state(cfg)
    if not args.json:
        print('closed loop (%s coupling, h = %g s): slope %g rad, K_h %g N m/rad, g_p %g, '
              'u0 %g, tau_c %g s; warm start: %g s open loop from the %s'
              % (cfg.coupling, cfg.control_period, walker.slope, walker.hip_stiffness,
                 cpg.g_p, cpg.u0, cpg.tau_c, cfg.warmup, desc), flush=True)
        if cfg.has_reflex:
            rp = cfg.reflex_right.params
            print('reflex on both legs: k_p %g N m/rad, k_d %g N m s/rad, power %g, scales '
                  '%g rad, %g rad/s, max %g N m' % (rp.reflex_k_p, rp.reflex_k_d,
                                                    rp.reflex_power, rp.reflex_angle_scale,
                                                    rp.reflex_velocity_scale, rp.reflex_max),
                  flush=True)
    extra = {}
    if (cfg.coupling == 'sampled' and args.json) or args.disturbance.active:
        extra = {'steps': True, 'disturbance': args.disturbance}
    res = cl.run(cfg, args.duration, y0=y0, trace=bool(args.plot),
                 on_stride=None if args.json else _print_loop_stride,
                 until_converged=args.until_converged, **extra)
    wall = time.perf_counter() - t0
    d = transient_result(cfg, walker, cpg, res, wall)
    if res.steps is not None:
        d['steps'] = [s.as_dict() for s in res.steps]
    if args.disturbance.active:
        d['disturbance'] = args.disturbance.as_dict()
        d['floor_differences'] = res.floor_differences
    if args.reflex_info is not None:
        d['reflex'] = args.reflex_info
    if args.gsn:
        d['gsn'] = _gsn(_without_reflex(cfg))
        if cfg.has_reflex:
            d['gsn']['reflex'] = ('the CPG-only gait\'s: the reflex (power > 1) has zero '
                                  'value and slope on the gait, so the linearised stride '
                                  'map is the CPG\'s')
    if args.limit:
        _limit(args, cfg, res, d)
    if args.plot:
        d['plot'] = args.plot   # the file it is written to next
    # the results first: a plot that fails to write must not lose them
    if args.json:
        print(json.dumps(json_safe(d), default=json_default), flush=True)
        if args.gsn:
            gsn_note(d['gsn'])
    else:
        _print_transient(res, wall)
        if args.gsn:
            print_gsn(d['gsn'])
        if 'limit' in d:
            print_limit(d)
    code = exit_codes.OK if res.walks else exit_codes.NO_GAIT
    if args.plot:
        failed = _plot(args.plot, cfg, walker, cpg, res)
        if failed:
            return failed
        if not args.json:
            print('plot written to %s' % args.plot)
    return code


def _without_reflex(cfg):
    import dataclasses
    return dataclasses.replace(cfg, reflex_right=None, reflex_left=None)


def transient_result(cfg, walker, cpg, res, wall):
    """closed-loop's --json object of a transient (without the plot's key)."""
    last = res.last
    d = {'walks': res.walks, 'reason': res.reason, 'kind': res.kind,
         'converged': res.converged, 'coupling': cfg.coupling,
         'control_period': cfg.control_period, 'warmup': cfg.warmup,
         't_closed': res.t_closed, 't_end': res.t_end, 'wall_seconds': wall,
         'params': loop_params(walker, cpg),
         'f_pendulum': walker.pendulum_frequency()}
    for key in STRIDE_KEYS:
        d[key] = getattr(last, key) if last is not None else None
    d['strides'] = [st.as_dict() for st in res.strides]
    return d


def _print_transient(res, wall):
    last = res.last
    if not res.walks:
        print('the walker stopped: %s' % res.reason)
    if last is not None:
        print('last stride (%s): T = %.5f s (f = %.4f 1/s), S = %.5f m, v = %.5f m/s, '
              'W = %.4e J, E_exp = %.4e J, eta = %.3f %%, E_m = %.5f J/(kg m)'
              % ('converged' if res.converged else 'not converged', last.T, last.f,
                 last.S, last.v, last.W, last.E_exp, last.eta, last.E_m))
    print('%.1f s simulated in %.2f s wall' % (res.t_end, wall), flush=True)


def _plot(plot, cfg, walker, cpg, res):
    """Fig. 6 and the per-stride metrics; None, or the exit code of a failed write."""
    from walker_sim.plots import plot_closed_loop
    title = ('CPG walker, closed loop: %s coupling, h = %g s, rtol %g, %g s warm start\n'
             'K_h %g N m/rad, slope %g rad, g_p %g, g_d %.4g, g_i %.4g, u0 %g, '
             'k_eE %g N m, tau_c %g s'
             % (cfg.coupling, cfg.control_period, cfg.rtol, cfg.warmup,
                walker.hip_stiffness, walker.slope, cpg.g_p, cpg.g_d_effective,
                cpg.g_i_effective, cpg.u0, cpg.k_ee, cpg.tau_c))
    return write_plot('--plot', plot, lambda path: plot_closed_loop(path, res, title))


def _fixed_point(args, cfg):
    """closed-loop --fixed-point: the gait as a fixed point of the continuous coupling's
    stride map (Newton) with its Floquet multipliers, instead of a long transient."""
    from walker_sim.loop import coupled_fixed_point as fp
    if args.plot:
        usage_error('--plot is not available with --fixed-point (run closed-loop without '
                    'it for the plot)')
    rtol = fp.MAP_RTOL if args.rtol is None else args.rtol
    newton = {} if args.newton_tol is None else {'tol': args.newton_tol}
    start_tol = 1e-2 if args.until_converged is None else args.until_converged
    walker, cpg = cfg.walker, cfg.cpg_right
    t0 = time.perf_counter()
    try:
        smap = fp.CoupledStrideMap(cfg, args.history_spacing, rtol)   # checks the layout
    except ValueError as e:
        usage_error(e)
    lay = smap.layout
    if not args.json:
        print('closed-loop fixed point (continuous coupling; delay line of %d samples at '
              'h = %.4g s, %s; rtol %g): slope %g rad, K_h %g N m/rad, g_p %g, u0 %g, '
              'tau_c %g s; Newton from a warm start of %g s and a continuous transient to '
              '%g' % (lay.n_delay, lay.spacing, smap.interpolation, rtol, walker.slope,
                      walker.hip_stiffness, cpg.g_p, cpg.u0, cpg.tau_c, cfg.warmup,
                      start_tol), flush=True)
    res, reason, seconds = None, '', 0.0
    try:
        res = fp.closed_loop_fixed_point(cfg, spacing=args.history_spacing, rtol=rtol,
                                         until_converged=start_tol,
                                         max_duration=args.duration, **newton)
    except fp.GaitError as e:
        reason = 'no fixed point: %s' % e
        seconds = getattr(e, 'seconds_simulated', 0.0)
    wall = time.perf_counter() - t0
    walks = res is not None and res.stable
    if res is not None and not res.stable:
        reason = 'the fixed point is unstable (largest |mu| = %.4f)' % res.abs_multipliers[0]
    d = fixed_point_result(cfg, res, walks, reason, seconds, wall)
    if args.gsn:
        d['gsn'] = _gsn(cfg, res, args.history_spacing, rtol)
    code = exit_codes.OK if walks else exit_codes.NO_GAIT
    if walks and args.disturbance.active:
        code = _disturbed_from_fixed_point(args, res, d)
    if walks and args.limit:
        from walker_sim.loop import limits
        add_limit(d, limits.bisect_limit(args.limit, limits.fixed_point_trial(
            res, args.limit, args.disturbance, args.limit_strides)))
    if args.json:
        print(json.dumps(json_safe(d), default=json_default))
        if args.gsn:
            gsn_note(d['gsn'])
    else:
        _print_fixed_point(res, wall)
        if not walks:
            print('no gait: %s' % reason)
            if res is None:
                print('%.1f s simulated in %.2f s wall' % (seconds, wall))
        if args.gsn:
            print_gsn(d['gsn'])
        if 'disturbed' in d:
            print('disturbed walk from the fixed point: %d strides, %s'
                  % (len(d['disturbed']['strides']), 'walks' if d['disturbed']['walks']
                     else d['disturbed']['reason']))
        if 'limit' in d:
            print_limit(d)
    return code


def fixed_point_result(cfg, res, walks, reason, seconds, wall):
    """closed-loop's keys for a fixed point (its one stride), and the fixed point's own."""
    d = {'walks': walks, 'reason': reason,
         'kind': 'walking' if walks else ('unstable' if res is not None else 'no_gait'),
         'converged': res is not None, 'coupling': 'continuous', 'fixed_point_method':
         'newton', 'warmup': cfg.warmup, 'wall_seconds': wall,
         'params': loop_params(cfg.walker, cfg.cpg_right),
         'f_pendulum': cfg.walker.pendulum_frequency()}
    for key in STRIDE_KEYS:
        d[key] = getattr(res.stride, key) if res is not None else None
    d['strides'] = [res.stride.as_dict()] if res is not None else []
    if res is not None:
        d.update(res.summary())
    else:
        d.update(multipliers=None, stable=False, seconds_simulated=seconds)
    return d


def _print_fixed_point(res, wall):
    if res is None:
        return
    st = res.stride
    print('fixed point: T = %.6f s (f = %.4f 1/s), S = %.6f m, v = %.6f m/s, W = %.4e J, '
          'E_exp = %.4e J, eta = %.4f %%, E_m = %.5f J/(kg m)'
          % (st.T, st.f, st.S, st.v, st.W, st.E_exp, st.eta, st.E_m))
    mu = res.abs_multipliers
    print('Floquet multipliers |mu| (largest first, %d of %d): %s'
          % (min(8, len(mu)), len(mu), ' '.join('%.4f' % m for m in mu[:8])))
    print('%s: largest |mu| = %.4f; residual %.1e after %d Newton iterations, %d '
          'Jacobians' % ('stable' if res.stable else 'unstable', mu[0], res.residual,
                         res.newton_iterations, res.jacobians))
    print('%.1f s simulated (%.1f s of them the start transient) in %.2f s wall'
          % (res.seconds_simulated, res.seconds_start, wall))


def _gsn(cfg, res=None, spacing=None, rtol=None) -> dict:
    """The GSN of the continuous coupling's fixed point ``res`` (found here when None), or
    why there is none."""
    from walker_sim.loop import coupled_fixed_point as fp
    from walker_sim.loop import gait_sensitivity
    if res is None:
        try:
            res = fp.closed_loop_fixed_point(cfg)
        except fp.GaitError as e:
            return gsn_none('no fixed point: %s' % e)
    if not res.stable:
        return gsn_none('the fixed point is unstable')
    try:
        return gait_sensitivity.coupled_gsn(cfg, res.z, spacing, rtol,
                                            res.interpolation).as_dict()
    except fp.GaitError as e:
        return gsn_none('the stride map failed near the fixed point: %s' % e)


def _limit(args, cfg, res, d) -> None:
    """--limit on the sampled loop: the run ``res`` (undisturbed) is the reference."""
    from walker_sim.loop import limits
    if not res.walks:
        d['limit'] = None
        d['limit_reason'] = 'the undisturbed run does not walk: %s' % res.reason
        return
    try:
        trial = limits.sampled_trial(cfg, args.duration, res, args.limit, args.disturbance,
                                     args.limit_strides)
    except ValueError as e:
        usage_error(e)
    add_limit(d, limits.bisect_limit(args.limit, trial))


def _disturbed_from_fixed_point(args, res, d) -> int:
    """--fixed-point with a disturbance: the continuous coupling walked --duration seconds
    from the fixed point under it; its exit code."""
    from walker_sim.loop.continuous_disturbed import run_from_fixed_point
    dr = run_from_fixed_point(res, args.duration, args.disturbance)
    d['disturbance'] = args.disturbance.as_dict()
    d['disturbed'] = {'walks': dr.walks, 'reason': dr.reason, 'kind': dr.kind,
                      't_end': dr.t_end, 'strides': [st.as_dict() for st in dr.strides],
                      'steps': [st.as_dict() for st in dr.steps],
                      'floor_differences': dr.floor_differences}
    return exit_codes.OK if dr.walks else exit_codes.NO_GAIT
