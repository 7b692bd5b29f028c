"""What `cpgwalk figures` and `cpgwalk robustness` share: the sweep options (``--only``,
``--claim``, ``--out``, ``--cache``, ``--quick``, ``--scheduler``, ``--workers``,
``--cached-only``, ``--json``), their checks, and the run itself on the sweep engine: the
figures, the claims, ``claims.md``/``claims.json``, the summary of the failed points and
the printed result. Each command is a :class:`SweepCommand` (its tables and words)."""

import dataclasses
import json
import os
import sys
import textwrap
import time
from typing import Optional

from cpgwalk_common import exit_codes
from walker_sim.arg_types import int_at_least
from walker_sim.cli.validators import folder_problem, scheduler, usage_error
from walker_sim.json_util import json_default, json_safe

#: seconds to wait for the scheduler of ``--scheduler ADDRESS`` to answer (distributed's
#: default is 30; a scheduler that is up answers a connect within milliseconds)
CONNECT_TIMEOUT = 5.0


@dataclasses.dataclass(frozen=True)
class SweepCommand:
    """One command on the sweep engine. The tables are the registry's (None: the paper's
    figures, claims and products, ``paper.registry``)."""

    name: str                          # the command, also the log's prefix
    figures: Optional[dict] = None     # key -> figure
    claims: Optional[tuple] = None     # the claims table
    products: Optional[dict] = None    # name -> product
    title: str = 'Claims of Sect. 3: the paper against this model'   # of claims.md

    def log(self, msg: str) -> None:
        print('[%s] %s' % (self.name, msg), file=sys.stderr, flush=True)


def add_arguments(p, *, only_metavar: str, only_help: str, claim_help: str,
                  out_default: str, out_files: str, quick_help: str) -> None:
    """The sweep options, with the words of the command (``out_files``: what ``--out``
    holds; the rest: the help of the option it names)."""
    p.add_argument('--only', metavar=only_metavar, help=only_help)
    p.add_argument('--claim', action='append', metavar='KEY', help=claim_help)
    p.add_argument('--out', default=out_default, metavar='DIR',
                   help='output folder for %s (default ./%s)' % (out_files, out_default))
    p.add_argument('--cache', metavar='DIR', help='point cache (default DIR/cache)')
    p.add_argument('--quick', action='store_true', help=quick_help)
    p.add_argument('--scheduler', type=scheduler, default='local',
                   help="'local' (a LocalCluster, default), 'inline' (no Dask) or a "
                        "scheduler address tcp://HOST:8786 (one that does not answer "
                        "within %g s is exit code 4)" % CONNECT_TIMEOUT)
    p.add_argument('--workers', type=int_at_least('--workers', 1), default=None,
                   help='LocalCluster worker processes, one thread each (default: cores)')
    p.add_argument('--cached-only', action='store_true',
                   help='compute nothing: draw from the points in the cache (the rest are '
                        'failures saying so), e.g. while a long run is stopped')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object: claims, files written, timing')


def _interruptible():
    """Ctrl-C and SIGTERM stop a long computation cleanly (KeyboardInterrupt), also when
    this process was started with SIGINT ignored (a background job of a script)."""
    import signal

    def stop(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, stop)


def _scheduler_unreachable(address):
    """'' when a Dask scheduler answers at ``address`` within CONNECT_TIMEOUT, else why
    not. Asked before anything starts: the sweep's own client would wait distributed's
    30 s and end in a traceback."""
    from distributed import Client
    try:
        Client(address, timeout=CONNECT_TIMEOUT).close()
    except (OSError, ValueError, TypeError) as e:   # timed out, refused, a bad address
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        return 'no Dask scheduler within %g s%s' % (
            CONNECT_TIMEOUT, '' if why.startswith('Timed out') else ': %s' % why)
    return ''


#: the kinds of failed points ("failed N" in the progress bar counts them all), in the
#: order the summary names them, with what each means
FAILURE_KINDS = (
    ('no_gait', 'no stable gait there (the walker fell or stalled, or no stable fixed '
                'point): expected past the ends of a range, where a chain finds its edge; '
                'drawn as gaps'),
    ('skipped', 'skipped: their chain had stopped after failures in a row'),
    ('not_cached', 'not computed: not in the cache (--cached-only)'),
    ('error', 'errors: an exception in the code, not a result (not cached: a rerun tries '
              'again)'),
)


def failure_kind(result) -> str:
    """Which of FAILURE_KINDS a failed point is (``sweep.items.PointResult``)."""
    if result.reason.startswith('skipped'):
        return 'skipped'
    if result.reason.startswith('not computed: not in the cache'):
        return 'not_cached'
    return 'error' if not result.deterministic else 'no_gait'


def _tallied(base):
    """The sweep class, which also keeps the failed points of every run by kind (the
    engine counts them in one number); defined here, not in the engine, whose source is
    part of every cached point's code version."""
    class Tallied(base):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.failures = {kind: [] for kind, _ in FAILURE_KINDS}

        def run(self, items, label=''):
            out = super().run(items, label=label)
            for res in out:
                for pt in res if isinstance(res, list) else [res]:
                    if not pt.ok:
                        self.failures[failure_kind(pt)].append(pt)
            return out
    return Tallied


def _failure_lines(failures):
    """What the failed points were: a line per kind there is, and up to two examples of
    each (the chain or product, the point's first parameter, the reason)."""
    lines = []
    for kind, meaning in FAILURE_KINDS:
        got = failures.get(kind) or []
        if not got:
            continue
        lines += textwrap.wrap('%d failed: %s' % (len(got), meaning), 88,
                               initial_indent='  ', subsequent_indent='    ')
        for res in got[:2]:
            first = next(iter(res.params.items()), None)
            where = ' at %s = %r' % first if first else ''
            why = res.reason.splitlines()[0]
            lines.append('    e.g. %s%s: %s' % (res.label or 'a point', where,
                                                why if len(why) < 50 else why[:47] + '...'))
    return lines


def _checked(args, cmd: SweepCommand):
    """The figure keys, the claim keys and the products those claims need; a bad
    ``--only``, ``--claim``, ``--out`` or ``--cache`` is a usage error naming it."""
    from walker_sim.paper import claims, figures
    try:
        keys = [] if (args.claim and not args.only) else figures.parse_only(
            args.only, cmd.figures)
    except ValueError as e:
        usage_error('--only: %s' % e)
    keys = list(dict.fromkeys(keys))             # --only 3,3: fig3 once
    claim_keys = list(dict.fromkeys(args.claim or []))
    try:
        needs = claims.claims_needs(claim_keys, quick=args.quick, table=cmd.claims)
    except ValueError as e:
        usage_error('--claim: %s' % e)
    for option, folder in (('--out', args.out), ('--cache', args.cache)):
        bad = folder and folder_problem(option, folder)
        if bad:
            usage_error(bad)
    return keys, claim_keys, needs


def run(args, cmd: SweepCommand) -> int:
    """The command's figures (CSV + PNG) and claims, computed on the sweep engine; its
    exit code (2 bad input, 4 no scheduler at ``--scheduler``, 130 interrupted)."""
    from walker_sim.paper import claims, figures
    from walker_sim.sweep.engine import Sweep
    keys, claim_keys, needs = _checked(args, cmd)
    if args.scheduler not in ('local', 'inline') and not args.cached_only:
        why = _scheduler_unreachable(args.scheduler)
        if why:
            print('cpgwalk: error: --scheduler %s: nothing answers there (%s); allowed: the '
                  'address of a running Dask scheduler (`dask scheduler` prints it), local '
                  'or inline' % (args.scheduler, why), file=sys.stderr)
            return exit_codes.NOT_CONNECTED
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    sweep = _tallied(Sweep)(out, cache_dir=args.cache, scheduler=args.scheduler,
                            workers=args.workers)
    sweep.cached_only = bool(args.cached_only)
    ctx = figures.Context(sweep, out, quick=args.quick, log=cmd.log, products=cmd.products)
    files = []
    _interruptible()
    try:
        with sweep:
            if keys:
                files += figures.make_figures(ctx, keys, cmd.figures)
            if needs:
                ctx.compute(needs)
    except KeyboardInterrupt:
        cmd.log('interrupted: the points finished so far are cached in %s; the same '
                'command resumes from them' % sweep.cache_dir)
        return exit_codes.INTERRUPTED
    wall = time.perf_counter() - t0
    rows = claims.evaluate(ctx, claim_keys or None, table=cmd.claims)
    meta = {'figures': keys, 'quick': args.quick, 'workers': sweep.workers,
            'scheduler': args.scheduler, 'wall_seconds': round(wall, 1),
            'product_seconds': {k: round(v, 1) for k, v in ctx.seconds.items()},
            'points': sweep.totals, 'warm_seconds': [round(x, 2) for x in sweep.warm_seconds],
            'cache': sweep.cache_dir}
    if not claim_keys:
        md, js = os.path.join(out, 'claims.md'), os.path.join(out, 'claims.json')
        claims.write(rows, md, js, meta, title=cmd.title, command='cpgwalk %s' % cmd.name)
        files += [md, js]
    cmd.log('wall time %.1f s (%s points computed, %s from the cache, %s failed) on %d '
            'worker%s' % (wall, sweep.totals['computed'], sweep.totals['cached'],
                          sweep.totals['failed'], sweep.workers,
                          's' if sweep.workers > 1 else ''))
    for line in _failure_lines(sweep.failures):
        cmd.log(line)
    _print_result(args, rows, claim_keys, files, meta)
    return exit_codes.OK


def _print_result(args, rows, claim_keys, files, meta):
    """The claims and the files written: one JSON object, or a line each."""
    from walker_sim.paper import claims
    if args.json:
        print(json.dumps(json_safe({'claims': rows, 'files': files, 'meta': meta}),
                         default=json_default))
        return
    for r in rows.values():
        if claim_keys or r['ours'] is not None:
            print('%-26s paper %-10s ours %-12s %s' % (
                r['key'], claims.fmt_value(r['paper']), claims.fmt_value(r['ours']),
                '' if r['agrees'] is None else ('agrees' if r['agrees'] else 'differs')))
    for f in files:
        print('wrote %s' % f)
