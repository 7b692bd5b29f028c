"""`cpgwalk bench`: integrator speed and accuracy against scipy's Radau, and the graph's
timing (``bench realtime``, ``--lockstep``, ``--passive``, ``--bag``, ``--figures``); the
options and the benchmarks themselves are the :mod:`walker_sim.bench` package's."""


def add_parser(sub):
    from walker_sim import bench
    p = sub.add_parser('bench', help='integrator speed and accuracy against scipy Radau; '
                                     '`bench realtime`: the graph\'s realtime timing beside '
                                     'the host\'s wake-up latency')
    bench.add_arguments(p)
    p.set_defaults(func=run)


def run(args):
    from walker_sim import bench
    return bench.run(args)
