"""`cpgwalk`: one entry point for the offline analyses, the node graph and its bags.

Run through ``scripts/cpgwalk SUBCOMMAND ...`` which sets up the workspace environment.
Subcommands (one module each in :mod:`walker_sim.cli.commands`):

* ``passive``: find the stable passive gait for a slope and hip stiffness.
* ``passive-walk`` (old name ``demo``, still accepted): walk passively offline, print
  each stride, write a plot. (``scripts/demo`` is something else: the node graph.)
* ``cpg-frequency``: the endogenous frequency of the uncoupled CPG (Appendix C).
* ``closed-loop``: the walker driven by two CPGs, offline (Sect. 3.2, 3.3).
* ``run``: the ROS 2 node graph (walker_sim, cpg_left, cpg_right, monitor) as processes.
* ``param``: get, set or list a running node's parameters (like ``ros2 param``).
* ``disturb``: a floor step or a push on the running graph (walker_sim's ``~/disturb``).
* ``record``: record the graph running on the domain into a rosbag2 bag.
* ``bag``: ``info``, ``export``, ``plot``, ``metrics`` of a recorded bag (no ROS needed).
* ``bench``: integrator speed and accuracy against scipy's Radau.
* ``figures``: the paper's figures (Figs. 3 to 10) and the claims table, on Dask.
* ``robustness``: the robustness studies of Sect. 4.2 and their claims table, on Dask.
* ``python``: run a Python script or module with the workspace environment.
"""

import sys

from cpgwalk_common import exit_codes
from walker_sim.cli.commands import (bag, bench, closed_loop, cpg_frequency, disturb,
                                     figures, param, passive, passive_walk, python, record,
                                     robustness, run)
from walker_sim.cli import validators
from walker_sim.cli.validators import Parser

#: the subcommands' modules, in the order ``cpgwalk --help`` lists them
COMMANDS = (passive, passive_walk, cpg_frequency, closed_loop, run, param, disturb, record,
            bag, bench, figures, robustness, python)


def build_parser():
    """The `cpgwalk` parser: each command's ``add_parser``; ``args.func`` runs it."""
    ap = Parser(prog='cpgwalk', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    ap.commands = sub.choices       # name -> its parser
    return ap


def main(argv=None):
    """`cpgwalk ARGS`: parse, run the command; its exit code."""
    argv = param.value_is_positional(list(sys.argv[1:] if argv is None else argv))
    argv = python.script_is_positional(argv)
    ap = build_parser()
    args = ap.parse_args(argv)
    validators.OPTIONS.update(ap.commands[args.command]._option_string_actions)
    try:
        code = args.func(args)
        sys.stdout.flush()          # a reader gone is seen here, not at the exit's flush
        return code
    except BrokenPipeError:
        return _reader_left()
    except KeyboardInterrupt:      # a command without its own handler: no traceback
        print('cpgwalk: interrupted', file=sys.stderr)
        return exit_codes.INTERRUPTED


def _reader_left() -> int:
    """The reader of stdout closed it (``cpgwalk bag export ... | head``): end quietly,
    as a Unix tool that SIGPIPE stops does (exit 128 + SIGPIPE). stdout goes to
    /dev/null first, so that the interpreter's last flush at exit finds nothing to
    complain about."""
    import os
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return exit_codes.PIPE_CLOSED
