"""`cpgwalk bag`: ``info``, ``export``, ``plot``, ``metrics`` of a recorded bag (no ROS
needed; the work is ``walker_sim.bag.tools``)."""

import os
import sys

from cpgwalk_common import exit_codes
from walker_sim.arg_types import int_at_least, positive
from walker_sim.cli.validators import usage_error, writable_file
from walker_sim.core.walker_params import WalkerParams

DEFAULT_TOTAL_MASS = WalkerParams().total_mass      # 2 m_f + m_h [kg]


def add_parser(sub):
    p = sub.add_parser('bag', help='inspect a recorded bag (info, export, plot, metrics)')
    bsub = p.add_subparsers(dest='bag_command', required=True)
    q = bsub.add_parser('info', help='duration, start, end; per topic type, count, rate, '
                                     'size')
    q.add_argument('path', help='bag directory, or an .mcap file')
    q.add_argument('--json', action='store_true')
    q.add_argument('--scan', action='store_true',
                   help='read every record instead of the MCAP summary (also gives the '
                        'size per topic; what is done anyway when a file has no summary)')
    q = bsub.add_parser('export', help="one topic's decoded messages as CSV or Parquet")
    q.add_argument('path')
    q.add_argument('--topic', required=True)
    q.add_argument('--format', choices=('csv', 'parquet'), default='csv',
                   help='csv (default) or parquet (needs --out)')
    q.add_argument('--out', metavar='FILE', type=writable_file('--out'),
                   help='output file, a new one unless --force (default for csv: stdout; a '
                        'reader that stops early, as `| head` does, ends the export quietly '
                        'with exit code 141)')
    q.add_argument('--csv', metavar='FILE', type=writable_file('--csv'),
                   help='the same as --format csv --out FILE')
    q.add_argument('--force', action='store_true',
                   help='overwrite an existing --out/--csv file (without it, one is refused: '
                        'exit 2, nothing written)')
    q.add_argument('--per-message', action='store_true',
                   help='decode message by message (the older, slower path; same table)')
    _add_plot_and_metrics(bsub)
    p.set_defaults(func=run)


def _add_plot_and_metrics(bsub):
    q = bsub.add_parser('plot', help='one stride as in Fig. 6 (theta, omega, M of each '
                                     'leg); S, v, T, eta, E_m and latencies per stride')
    q.add_argument('path')
    q.add_argument('--out', default='bag.png', metavar='FILE.png',
                   type=writable_file('--out', plot=True),
                   help='the plot to write (default bag.png; format from the extension: '
                        'png, pdf, svg, ...)')
    q.add_argument('--stride', type=int_at_least('--stride', 0), default=None,
                   metavar='N',
                   help='the stride to draw, by its index as `bag metrics` prints it '
                        '(default: the last complete one)')
    q = bsub.add_parser('metrics', help='recompute the stride metrics and compare with '
                                        '/gait/metrics')
    q.add_argument('path')
    q.add_argument('--json', action='store_true')
    q.add_argument('--total-mass', type=positive('--total-mass', ' kg'),
                   default=DEFAULT_TOTAL_MASS,
                   help='2 m_f + m_h [kg] for E_m (default %g, the WalkerParams default)'
                   % DEFAULT_TOTAL_MASS)
    q.add_argument('--per-message', action='store_true',
                   help='decode message by message (the older, slower path; same numbers)')


def _check_new_file(args) -> None:
    """An export's output file must be new, as --record's bag folder must be, unless
    --force: nothing the user had is overwritten by a mistyped name."""
    for option, path in (('--out', args.out), ('--csv', args.csv)):
        if path and os.path.exists(path) and not args.force:
            usage_error('%s %s exists; allowed: a new file, or --force to overwrite it'
                        % (option, path))


def run(args):
    """Exit codes: 0 done; 1 the bag holds no gait to report (no stride); 2 a bad bag, a
    bag without what the command needs, or an output that could not be written."""
    from walker_sim.bag import tools
    from walker_sim.bag.writer import BagError
    try:
        if args.bag_command == 'info':
            return tools.info(args.path, args.json, args.scan)
        if args.bag_command == 'export':
            _check_new_file(args)
            return tools.export(args.path, args.topic, args.out or args.csv, args.format,
                                args.per_message)
        if args.bag_command == 'plot':
            return tools.plot(args.path, args.out, args.stride)
        return tools.metrics(args.path, args.json, args.total_mass, args.per_message)
    except tools.NoStride as e:
        print('cpgwalk: %s' % e, file=sys.stderr)
        return exit_codes.NO_GAIT
    except BrokenPipeError:
        raise           # the reader of stdout left (| head): cli.main ends quietly
    except BagError as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    except OSError as e:        # the bag unreadable, or an output that cannot be written
        where = e.filename or (getattr(args, 'out', None) or getattr(args, 'csv', None))
        print('cpgwalk: error: %s%s' % ('%s: ' % where if where else '',
                                        e.strerror or e), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
