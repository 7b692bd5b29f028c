"""`cpgwalk robustness`: the robustness studies of issue 20 (Sect. 4.2), figures (CSV +
PNG) and a claims table, on the sweep engine (Dask) as `cpgwalk figures`."""

import os
import sys
import time

from cpgwalk_common import exit_codes
from walker_sim.cli.commands.figures import _interruptible, _print_result
from walker_sim.cli.validators import scheduler, usage_error


def add_parser(sub):
    p = sub.add_parser('robustness', help='robustness studies (Sect. 4.2): GSN, largest '
                                          'steps and pushes, steps to fall, recovery, on Dask')
    p.add_argument('--only', metavar='robust_kh,robust_speed,robust_delay',
                   help='comma-separated studies by their figure: robust_kh (CPG against '
                        'passive across K_h), robust_speed (along the speed control by '
                        'u0), robust_delay (against tau_c, Fig. 9\'s rules of g_d); '
                        'default: all of them')
    p.add_argument('--claim', action='append', metavar='KEY',
                   help='compute and print one claim alone (repeatable), e.g. gsn_passive, '
                        'steps_to_fall_cpg, more_robust_cpg, robustness_rises_with_stride, '
                        'velocity_feedback_walks_long_delays; with --only, besides the '
                        'figures')
    p.add_argument('--out', default='robustness', metavar='DIR',
                   help='output folder for fig<key>.png/.csv, claims.md, claims.json '
                        '(default ./robustness)')
    p.add_argument('--cache', metavar='DIR', help='point cache (default DIR/cache)')
    p.add_argument('--quick', action='store_true',
                   help='one K_h, three u0, two delays per rule of g_d, few and short walks '
                        '(CI): minutes on 2 workers')
    p.add_argument('--scheduler', type=scheduler, default='local',
                   help="'local' (a LocalCluster, default), 'inline' (no Dask) or a "
                        "scheduler address tcp://HOST:8786")
    p.add_argument('--workers', type=int, default=None,
                   help='LocalCluster worker processes, one thread each (default: cores)')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object: claims, files written, timing')
    p.set_defaults(func=run)


def _log(msg):
    print('[robustness] %s' % msg, file=sys.stderr, flush=True)


def run(args):
    """The studies' figures and claims, computed on the sweep engine."""
    from walker_sim.paper import claims, figures
    from walker_sim.paper import robustness_registry as reg
    from walker_sim.sweep.engine import Sweep
    try:
        keys = [] if (args.claim and not args.only) else figures.parse_only(
            args.only, reg.FIGURES)
        claim_keys = list(args.claim or [])
        needs = claims.claims_needs(claim_keys, quick=args.quick, table=reg.CLAIMS)
    except ValueError as e:
        usage_error(str(e).replace('no figure', '--only: no figure').replace(
            'no claim', '--claim: no claim'))
    if args.workers is not None and args.workers < 1:
        usage_error('--workers must be at least 1, got %d' % args.workers)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    sweep = Sweep(out, cache_dir=args.cache, scheduler=args.scheduler, workers=args.workers)
    ctx = figures.Context(sweep, out, quick=args.quick, log=_log, products=reg.PRODUCTS)
    files = []
    _interruptible()
    try:
        with sweep:
            if keys:
                files += figures.make_figures(ctx, keys, reg.FIGURES)
            if needs:
                ctx.compute(needs)
    except KeyboardInterrupt:
        _log('interrupted: the points finished so far are cached in %s; the same command '
             'resumes from them' % sweep.cache_dir)
        return exit_codes.INTERRUPTED
    wall = time.perf_counter() - t0
    rows = claims.evaluate(ctx, claim_keys or None, table=reg.CLAIMS)
    meta = {'figures': keys, 'quick': args.quick, 'workers': sweep.workers,
            'scheduler': args.scheduler, 'wall_seconds': round(wall, 1),
            'product_seconds': {k: round(v, 1) for k, v in ctx.seconds.items()},
            'points': sweep.totals, 'cache': sweep.cache_dir}
    if not claim_keys:
        md, js = os.path.join(out, 'claims.md'), os.path.join(out, 'claims.json')
        claims.write(rows, md, js, meta, title='Robustness claims (Sect. 4.2): passive and '
                     'CPG walking', command='cpgwalk robustness')
        files += [md, js]
    _log('wall time %.1f s (%s points computed, %s from the cache, %s failed) on %d worker%s'
         % (wall, sweep.totals['computed'], sweep.totals['cached'], sweep.totals['failed'],
            sweep.workers, 's' if sweep.workers > 1 else ''))
    _print_result(args, rows, claim_keys, files, meta)
    return exit_codes.OK
