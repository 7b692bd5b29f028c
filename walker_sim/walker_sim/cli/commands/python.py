"""`cpgwalk python`: run a Python script or module with the workspace environment."""

import argparse
import runpy
import sys

from cpgwalk_common import exit_codes


def add_parser(sub):
    p = sub.add_parser('python', help='run a script with the workspace environment')
    p.add_argument('script')
    p.add_argument('args', nargs=argparse.REMAINDER)
    p.set_defaults(func=run)


def run(args):
    sys.argv = [args.script] + args.args
    if args.script == '-m':
        if not args.args:
            raise SystemExit('cpgwalk python -m MODULE [ARGS]')
        sys.argv = args.args
        runpy.run_module(args.args[0], run_name='__main__', alter_sys=True)
    else:
        runpy.run_path(args.script, run_name='__main__')
    return exit_codes.OK
