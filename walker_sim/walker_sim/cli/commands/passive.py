"""`cpgwalk passive`: find the stable passive gait for a slope and hip stiffness."""

import json
import sys
import time

from cpgwalk_common import exit_codes
from walker_sim.cli import disturbance_options
from walker_sim.cli.commands.common import print_stride, write_plot
from walker_sim.arg_types import finite_float, int_at_least
from walker_sim.cli.validators import walker_params, writable_file
from walker_sim.core.walker_params import DEFAULT_SLOPE
from walker_sim.json_util import json_default


def add_parser(sub):
    p = sub.add_parser('passive', help='find the stable passive gait')
    p.add_argument('--slope', type=finite_float('--slope'), default=DEFAULT_SLOPE,
                   help='ground slope alpha [rad], positive downhill (default 2.6e-3)')
    p.add_argument('--hip-stiffness', type=finite_float('--hip-stiffness'), default=0.0,
                   help='hip spring K_h [N m/rad] (default 0)')
    p.add_argument('--strides', type=int_at_least('--strides', 1), default=150,
                   help='most strides simulated for the transient (default 150)')
    p.add_argument('--plot', metavar='FILE.png', type=writable_file('--plot', plot=True),
                   help='write a plot of the gait (format from the extension: png, pdf, '
                        'svg, ...; checked before the run)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--transient', action='store_true',
                   help='with --json: include the per-stride transient list')
    disturbance_options.add_arguments(p, 'the first stride on the gait found; with a '
                                      'disturbance, --strides strides are walked from the '
                                      'gait with it')
    disturbance_options.add_metric_arguments(
        p, 'the gait found (period 1 only)', ' (walked from the gait found)')
    p.set_defaults(func=run)


def run(args):
    from walker_sim.loop import passive_gait
    params = walker_params(args)
    dist = disturbance_options.disturbance(args, params.leg_length)
    if args.limit:
        disturbance_options.limit_placement(args, dist)
    t0 = time.perf_counter()
    res = passive_gait.find_passive_gait(params, max_strides=args.strides,
                                         on_stride=None if args.json else print_stride,
                                         sample_dt=0.002 if args.plot else None)
    dw = _disturbed_walk(res, params, dist, args.strides)
    wall = time.perf_counter() - t0
    d = res.as_dict()
    d.update({'slope': params.slope, 'hip_stiffness': params.hip_stiffness,
              'pendulum_frequency': params.pendulum_frequency(), 'wall_seconds': wall})
    if dw is not None:
        d['steps'] = [s.as_dict() for s in dw.steps]
        if dist.active:
            d['disturbance'] = dist.as_dict()
            d['disturbed'] = dw.as_dict()
    if args.gsn:
        d['gsn'] = _gsn(res, params)
    if args.limit and res.gait is not None:
        from walker_sim.loop import limits
        lim = limits.bisect_limit(args.limit, limits.passive_trial(
            params, res.gait, args.limit, dist, args.limit_strides))
        add_limit(d, lim)
    plot = args.plot if args.plot and res.samples is not None else None
    if plot:
        d['plot'] = plot        # the file it is written to next
    # the results first: a plot that fails to write must not lose them
    if args.json:
        if not args.transient:
            d.pop('transient')
        print(json.dumps(d, default=json_default), flush=True)
        if args.gsn:
            gsn_note(d['gsn'])
    else:
        _print_result(res, d, params)
        if dist.active and dw is not None:
            _print_disturbed(dw)
        if args.gsn:
            print_gsn(d['gsn'])
        if 'limit' in d:
            print_limit(d)
    code = exit_codes.OK if res.walks else exit_codes.NO_GAIT
    if dist.active and (dw is None or not dw.walks):
        code = exit_codes.NO_GAIT
    if plot:
        failed = _plot(plot, res, params)
        if failed:
            return failed
        if not args.json:
            print('plot written to %s' % plot)
    return code


def _disturbed_walk(res, params, dist, strides):
    """The walk from the gait found under the disturbance (``strides`` strides), or two
    strides of the gait itself for its steps; None without a gait."""
    from walker_sim.loop import disturbed, stride_map
    g = res.gait
    if g is None:
        return None
    n = strides if dist.active else 2
    return disturbed.walk(params, stride_map.full_state(g.z), n, dist, period_hint=g.T)


def _gsn(res, params) -> dict:
    """The GSN of the gait found (``loop.gait_sensitivity``), or why there is none: no
    gait, an aperiodic walk, or a gait of period 2 or more (the lifted system is that of
    one stride of the map; docs/science/robustness.md)."""
    from walker_sim.loop import gait_sensitivity
    g = res.gait
    if g is None:
        return gsn_none('no periodic gait: the walk is aperiodic' if res.aperiodic
                        else 'no gait')
    if g.period != 1:
        return gsn_none('the gait found is period %d, and --gsn takes period-1 gaits only'
                        % g.period)
    return gait_sensitivity.passive_gsn(params, g.z).as_dict()


def gsn_none(reason: str) -> dict:
    """The `gsn` object of a gait without a norm: the norms null (as for an unstable
    gait) and why."""
    from walker_sim.loop.gsn import INDICATORS
    d = {k: None for k in INDICATORS}
    d['reason'] = reason
    return d


def gsn_note(d) -> None:
    """With --json: the one line on stderr that says why `gsn` has no norm (the JSON on
    stdout has it as `gsn.reason`); nothing when it has one."""
    if d.get('step_time') is None:
        print('cpgwalk: --gsn: %s' % gsn_line(d), file=sys.stderr, flush=True)


def gsn_line(d) -> str:
    """'none: why' for a `gsn` object without a norm."""
    return 'none: %s' % d.get('reason', 'the gait is not stable')


def add_limit(d, lim) -> None:
    """--limit's keys of --json: `limit` [m or N], `limit_bracket`, `limit_trials`."""
    d['limit'] = lim.limit
    d['limit_kind'] = lim.kind
    d['limit_unit'] = lim.unit
    d['limit_bracket'] = list(lim.bracket)
    d['limit_trials'] = lim.as_dict()['trials']


def print_limit(d) -> None:
    lo, hi = d['limit_bracket']
    print('limit %s: %.6g %s survived; %s (%d walks)'
          % (d['limit_kind'], d['limit'], d['limit_unit'],
             'no failure up to the largest allowed size' if hi is None else
             '%.6g %s not' % (hi, d['limit_unit']), len(d['limit_trials'])), flush=True)


def print_gsn(d) -> None:
    """The text form of a `gsn` object."""
    if d.get('step_time') is None:
        print('Gait Sensitivity Norm: %s' % gsn_line(d), flush=True)
        return
    print('Gait Sensitivity Norm (per metre of floor-height difference per footfall): '
          'step time %.4g s/m, stride length %.4g m/m, speed %.4g (m/s)/m'
          % (d['step_time'], d['stride_length'], d['speed']), flush=True)


def _print_disturbed(dw):
    print('disturbed walk from the gait: %d strides, %s'
          % (len(dw.strides), 'walks' if dw.walks else dw.reason))
    for st in dw.strides[:12]:
        print('  stride %3d  T = %.5f s  S = %.5f m' % (st.index, st.T, st.S))
    sys.stdout.flush()


def _print_result(res, d, params):
    """The text after the strides: the gait found (or why there is none)."""
    print()
    if res.aperiodic:
        print('aperiodic walking (from the %s):' % res.initial_state)
        print('  %s' % res.reason)
        print('  mean T = %.6f s   S = %.6f m (%.6f .. %.6f)   v = %.6f m/s'
              % (d['T'], d['S'], d['S_range'][0], d['S_range'][1], d['v']))
    elif not res.walks and res.gait is None:
        print('no stable gait: %s' % res.reason)
    else:
        g = res.gait
        print('periodic gait (period %d stride%s, from the %s):'
              % (g.period, 's' if g.period > 1 else '', res.initial_state))
        print('  T = %.6f s   S = %.6f m   v = %.6f m/s   f = 1/T = %.6f 1/s'
              % (g.T, g.S, g.v, 1.0 / g.T))
        print('  free swing-leg pendulum frequency f_pend = %.4f 1/s'
              % params.pendulum_frequency())
        for i, s in enumerate(g.strides):
            print('  half-strides of stride %d: (T %.6f s, S %.6f m) and (T %.6f s, S %.6f m)'
                  % (i + 1, s.T1, s.S1, s.T - s.T1, s.S - s.S1))
        print('  Floquet multipliers |mu|: %s'
              % ', '.join('%.4g' % m for m in d['multipliers']))
        print('  %s; transient: %s strides'
              % ('stable' if g.stable else 'UNSTABLE: ' + res.reason,
                 res.strides_to_converge))
    sys.stdout.flush()


def _plot(plot, res, params):
    """Write the gait plot; None, or the exit code of a plot that could not be written."""
    from walker_sim.plots import plot_passive
    g = res.gait
    title = ('passive walker: slope %g rad, K_h %g N m/rad, from the %s\n%s'
             % (params.slope, params.hip_stiffness, res.initial_state,
                'periodic gait T = %.6f s, S = %.6f m' % (g.T, g.S) if g is not None
                else 'no stable gait: %s' % res.reason))
    return write_plot('--plot', plot, lambda path: plot_passive(
        path, res.sample_times, res.samples, res.strides, title,
        last_seconds=max(6.0, 3 * (g.T if g else 2.0))))
