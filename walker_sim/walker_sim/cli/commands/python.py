"""`cpgwalk python`: run a Python script or module with the workspace environment."""

import argparse
import importlib.util
import os
import runpy
import sys

from cpgwalk_common import exit_codes
from walker_sim.cli.validators import usage_error


def add_parser(sub):
    p = sub.add_parser('python', help='run a script with the workspace environment')
    p.add_argument('script', help='a Python file (or a folder with __main__.py), or -m '
                                  'MODULE; its exit code is the command\'s')
    p.add_argument('args', nargs=argparse.REMAINDER)
    p.set_defaults(func=run)


def script_is_positional(argv):
    """`cpgwalk python -m MODULE ...` and `cpgwalk python -c ...`: the words after
    ``python`` are the script's, options included (argparse would take ``-m`` for an
    option of its own): put '--' before them."""
    if len(argv) >= 2 and argv[0] == 'python' and argv[1].startswith('-') \
            and argv[1] not in ('-h', '--help', '--'):
        return argv[:1] + ['--'] + argv[1:]
    return argv


def _module_exists(name) -> bool:
    """Whether ``python -m name`` would find something to run (a parent package that
    cannot be imported counts as not found)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _check_compiles(path) -> None:
    """A file that is not Python (unreadable, binary, a syntax error) is a usage error
    naming the file and the line, rather than a traceback through runpy."""
    try:
        with open(path, 'rb') as fh:
            source = fh.read()
        compile(source, path, 'exec', dont_inherit=True)
    except OSError as e:
        usage_error('python %s cannot be read: %s' % (path, e.strerror or e))
    except SyntaxError as e:
        usage_error('python %s is not a Python script: line %s: %s'
                    % (path, e.lineno if e.lineno is not None else '?', e.msg))
    except ValueError as e:         # null bytes
        usage_error('python %s is not a Python script: %s' % (path, e))


def run(args):
    """The script or module runs in this process; what cannot be found is one line and
    exit BAD_ARGUMENTS, before anything of it runs."""
    sys.argv = [args.script] + args.args
    if args.script == '-m':
        if not args.args:
            usage_error('python -m needs a MODULE; allowed: cpgwalk python -m MODULE [ARGS]')
        if not _module_exists(args.args[0]):
            usage_error('python -m %s: no module named %r on the workspace\'s path'
                        % (args.args[0], args.args[0]))
        sys.argv = args.args
        runpy.run_module(args.args[0], run_name='__main__', alter_sys=True)
        return exit_codes.OK
    path = args.script
    if path.startswith('-'):
        usage_error('python %s is not supported; allowed: a Python file, a folder with '
                    '__main__.py, or -m MODULE' % path)
    if os.path.isdir(path) and not os.path.isfile(os.path.join(path, '__main__.py')):
        usage_error('python %s is a folder without __main__.py; allowed: a Python file, a '
                    'folder with __main__.py, or -m MODULE' % path)
    if not os.path.exists(path):
        usage_error('python %s: no such file; allowed: a Python file, a folder with '
                    '__main__.py, or -m MODULE' % path)
    if os.path.isfile(path):
        _check_compiles(path)
    runpy.run_path(path, run_name='__main__')
    return exit_codes.OK
