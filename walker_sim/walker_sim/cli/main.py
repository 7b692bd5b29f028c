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
* ``python``: run a Python script or module with the workspace environment.
"""

import sys

from walker_sim.cli.commands import (bag, bench, closed_loop, cpg_frequency, disturb,
                                     figures, param, passive, passive_walk, python, record, run)
from walker_sim.cli.validators import Parser

#: the subcommands' modules, in the order ``cpgwalk --help`` lists them
COMMANDS = (passive, passive_walk, cpg_frequency, closed_loop, run, param, disturb, record,
            bag, bench, figures, python)


def build_parser():
    """The `cpgwalk` parser: each command's ``add_parser``; ``args.func`` runs it."""
    ap = Parser(prog='cpgwalk', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return ap


def main(argv=None):
    """`cpgwalk ARGS`: parse, run the command; its exit code."""
    argv = param.value_is_positional(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(argv)
    return args.func(args)
