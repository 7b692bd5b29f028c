"""`cpgwalk figures`: the paper's figures (CSV + PNG) and the claims table, computed on
the sweep engine (Dask); the options and the run are :mod:`walker_sim.cli.sweep_command`'s,
shared with `cpgwalk robustness`."""

from walker_sim.cli import sweep_command

#: the paper's figures, claims and products (the registry's defaults)
COMMAND = sweep_command.SweepCommand('figures')


def add_parser(sub):
    p = sub.add_parser('figures', help="the paper's figures and the claims table, on Dask",
                       description="The paper's figures (figN.png, figN.csv) and the claims "
                                   "table. The progress bar's 'failed N' counts every point "
                                   "without a result: mostly points where the model has no "
                                   "stable gait (expected where a curve ends: a chain finds "
                                   "its edge so; drawn as a gap), and the points of a chain "
                                   "skipped after it stopped; the summary at the end says "
                                   "how many of each, and names any error.")
    sweep_command.add_arguments(
        p, only_metavar='3,4,5', only_help='comma-separated figures (default: all '
                                           'registered)',
        claim_help='compute and print one claim alone (repeatable); with --only, besides '
                   'the figures',
        out_default='figures', out_files='figN.png, figN.csv, claims.md, claims.json',
        quick_help='coarse grids (CI): all figures in about 10 to 16 minutes on 2 workers '
                   'from a fresh cache (570 s and about 960 s measured on a 2-core host, '
                   'the second at a load of 5), 15 to 21 on one; --only 3 about a minute; '
                   'a rerun from the cache seconds')
    p.set_defaults(func=run)


def run(args):
    """Figures (CSV + PNG) and the claims table, computed on the sweep engine."""
    return sweep_command.run(args, COMMAND)
