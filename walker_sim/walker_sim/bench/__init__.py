"""The benchmarks behind `cpgwalk bench`: one module per benchmark, beside the analyses.

Entry points: :func:`add_arguments` puts the options on a parser, :func:`run` runs the
benchmark they select and returns the exit code. Which module runs:

* (default) :mod:`.suite`: the integrator against scipy (:mod:`.integrator`), the closed
  loop (:mod:`.closed_loop`), the node graph (:mod:`.graph`) and recording
  (:mod:`.recording`); ``--bag DIR``: only reading that bag (:mod:`.recording`);
* ``--lockstep``: :mod:`.lockstep`; ``--passive``: :mod:`.passive`; ``--stepper``: :mod:`.stepper`; ``--figures``:
  :mod:`.figures`; ``realtime``: :mod:`.realtime` (with :mod:`.wakeup_probe`);
  ``robustness``: :mod:`.robustness` (``--whole``: :mod:`.robustness_whole`).

Shared by them: :mod:`.graph_run` starts a `cpgwalk run` for a benchmark and returns its
result, :mod:`.table` prints the tables. The graph is started as a subprocess of
``scripts/cpgwalk run``; nothing here imports the command line (walker_sim.cli).
"""

from walker_sim.bench.arguments import add_arguments


def run(args) -> int:
    """The benchmark ``args`` (from :func:`add_arguments`) select; its exit code (2: an
    option that the target does not take, with one line on stderr)."""
    if getattr(args, 'whole', False) and args.target != 'robustness':
        import sys
        from cpgwalk_common import exit_codes
        print('cpgwalk bench: error: --whole is an option of `cpgwalk bench robustness`, '
              'not of the target %s; allowed: cpgwalk bench robustness --whole [--quick]'
              % args.target, file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    if args.target == 'robustness' and getattr(args, 'whole', False):
        from walker_sim.bench import robustness_whole as chosen
    elif args.target == 'realtime':
        from walker_sim.bench import realtime as chosen
    elif args.target == 'robustness':
        from walker_sim.bench import robustness as chosen
    elif args.lockstep:
        from walker_sim.bench import lockstep as chosen
    elif getattr(args, 'stepper', False):
        from walker_sim.bench import stepper as chosen
    elif args.passive:
        from walker_sim.bench import passive as chosen
    elif getattr(args, 'figures', False):
        from walker_sim.bench import figures as chosen
    else:
        from walker_sim.bench import suite as chosen
    return chosen.main(args)


__all__ = ['add_arguments', 'run']
