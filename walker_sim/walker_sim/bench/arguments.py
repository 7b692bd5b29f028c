"""The options of `cpgwalk bench realtime` (analysis.bench_realtime), kept apart from the
CLI module so that adding them there is one line."""


def add_arguments(p) -> None:
    from walker_sim.cli.main import _finite_float
    p.add_argument('--duration', type=_finite_float('--duration'), default=None,
                   help='closed-loop seconds of each graph run: realtime (default 600, the '
                        'goal\'s 10 minutes) and --lockstep (default 10, --quick 3)')
    p.add_argument('--warmup', type=_finite_float('--warmup'), default=2.0,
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
