"""The options of `cpgwalk bench`, checked where they are typed (``walker_sim.arg_types``:
the same one-line errors as every `cpgwalk` option)."""

from walker_sim.arg_types import finite_float, int_at_least


def _add_realtime(p) -> None:
    """The options `cpgwalk bench realtime` reads (``--duration`` also ``--lockstep``)."""
    p.add_argument('--duration', type=finite_float('--duration'), default=None,
                   help='closed-loop seconds of each graph run: realtime (default 600, the '
                        'goal\'s 10 minutes) and --lockstep (default 10, --quick 3)')
    p.add_argument('--warmup', type=finite_float('--warmup'), default=2.0,
                   help='realtime: warm start before the loop closes [s] (default 2)')
    p.add_argument('--rt-priority', type=int, default=80, choices=range(1, 100),
                   metavar='N', help='realtime: SCHED_FIFO priority of the graph and of '
                                     'the host measurement (default 80)')
    p.add_argument('--host-tool', choices=('auto', 'cyclictest', 'probe'), default='auto',
                   help='realtime: the host measurement (default: cyclictest if installed, '
                        'else our own probe thread)')
    p.add_argument('--baseline', action='store_true',
                   help='realtime: also run the graph at normal priority (twice as long)')
    p.add_argument('--keep', metavar='DIR', help='realtime: keep the raw files in DIR')


def add_arguments(p) -> None:
    """Every option of `cpgwalk bench` on the (sub)parser ``p``."""
    p.add_argument('target', nargs='?', choices=('integrator', 'realtime', 'robustness'),
                   default='integrator',
                   help='what to measure (default integrator); robustness: one GSN, one '
                        'step-down bisection and rough ground per 1,000 steps, each in '
                        'strides of its gait measured in the same command '
                        '(bench/robustness.py)')
    _add_realtime(p)
    p.add_argument('--quick', action='store_true', help='short runs (for tests)')
    p.add_argument('--no-graph', action='store_true', help='skip the node-graph part')
    p.add_argument('--bag', metavar='DIR',
                   help='only the bag-reading part, on this bag: bag info, metrics and '
                        'export by the older path and by the current one, with ratios')
    p.add_argument('--lockstep', action='store_true',
                   help='only the lockstep graph: separate processes before/after, composed, '
                        'and the offline loop (bench/lockstep.py)')
    p.add_argument('--passive', action='store_true',
                   help='only passive walking at K_h = 10, integrator settings before and '
                        'after (bench/passive.py)')
    p.add_argument('--stepper', action='store_true',
                   help='only walker_sim\'s integrator call per control period: through '
                        'the dispatcher (before), the compiled entry, bound '
                        '(bench/stepper.py)')
    p.add_argument('--repeat', type=int_at_least('--repeat', 1), default=1,
                   help='with --lockstep: rounds of runs, the best of each kept (default 1)')
    p.add_argument('--realtime-check', action='store_true',
                   help='with --lockstep: a short realtime run before and after')
    p.add_argument('--figures', action='store_true', help='the figures part alone: a fixed '
                   'point against its transient, the figure set on 1 and 2 workers')
    p.add_argument('--whole', action='store_true',
                   help='with robustness: the whole `cpgwalk robustness` (every study, a '
                        'fresh cache) on 1 worker and on 2, wall and CPU seconds of each '
                        'and the ratios of 2 workers against 1; --quick: its quick '
                        'resolution (bench/robustness_whole.py)')
    p.add_argument('--json', action='store_true')
