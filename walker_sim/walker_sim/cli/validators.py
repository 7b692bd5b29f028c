"""What every `cpgwalk` command shares about its arguments: the checks and the error line.

A bad argument is one line on stderr and exit code ``BAD_ARGUMENTS`` (2), whether argparse
finds it (:class:`Parser`, with the ``type=`` converters below) or a command does once the
arguments are parsed (:func:`usage_error`). The converters' messages name their option and
what is allowed ("--rtol = 0 is out of range; allowed: 0 < rtol < 1e-2"), and they run when
the arguments are parsed, so nothing is computed before a bad one is refused.
"""

import argparse
import os
import re
import sys
import tempfile

from cpgwalk_common import exit_codes
from cpgwalk_common.schema import ParamValueError


class Parser(argparse.ArgumentParser):
    """argparse whose errors are one line on stderr and exit BAD_ARGUMENTS (2).

    argparse prints the usage before the message; the README promises one line naming the
    option and what is allowed, so the usage is left to ``--help``. Messages of this
    module's validators name their option already ("--rtol = 0 is out of range; ..."),
    so argparse's "argument --rtol: " prefix is dropped there."""

    def error(self, message):
        m = re.match(r'argument (\S+): (.*)$', message, re.S)
        if m and any(m.group(2).startswith(opt) for opt in m.group(1).split('/')):
            message = m.group(2)
        else:
            message += ' (see %s --help)' % self.prog
        print('%s: error: %s' % (self.prog, message.replace('\n', ' ')), file=sys.stderr)
        raise SystemExit(exit_codes.BAD_ARGUMENTS)


#: the option strings of the command being run (``main`` fills it once the arguments are
#: parsed): a schema's error about a field names the option that sets it
OPTIONS = set()


def as_typed(error) -> str:
    """The text of an error, a schema's :class:`ParamValueError` in the spelling the user
    typed: ``--tau-c = 0.3 ...`` where the command has the option ``--tau-c`` for the
    field ``tau_c``, else the field's bare name (never the schema's class, which nobody
    typed)."""
    if isinstance(error, ParamValueError):
        option = '--' + error.name.replace('_', '-')
        return error.named(option if option in OPTIONS else error.name)
    return str(error)


def usage_error(message):
    """Exit BAD_ARGUMENTS (2) with one line on stderr, as argparse does; ``message`` may
    be an exception (see :func:`as_typed`)."""
    print('cpgwalk: error: %s' % as_typed(message), file=sys.stderr)
    raise SystemExit(exit_codes.BAD_ARGUMENTS)


def port(text):
    """argparse type of ``--foxglove``: a TCP port."""
    try:
        number = int(text)
    except ValueError:
        number = -1
    if not 1 <= number <= 65535:
        raise argparse.ArgumentTypeError('--foxglove = %r; allowed: a TCP port from 1 to '
                                         '65535' % text)
    return number


def scheduler(text):
    """argparse type of ``--scheduler``: 'local', 'inline' or a Dask scheduler address
    (``[tcp://|tls://]HOST:PORT`` with a port from 1 to 65535; other protocols as given)."""
    if text in ('local', 'inline'):
        return text
    scheme, sep, rest = text.rpartition('://')
    if sep and scheme not in ('tcp', 'tls'):
        if scheme:
            return text             # ucx://, inproc://, ...: distributed judges them
    elif ':' in rest:
        host, _, port_text = rest.rpartition(':')
        if host and port_text.isdigit() and 1 <= int(port_text) <= 65535:
            return text
    raise argparse.ArgumentTypeError("--scheduler = %r; allowed: local, inline or a scheduler "
                                     "address such as tcp://HOST:8786" % text)


def _plot_extension(name, text, path):
    """The ArgumentTypeError for a plot file whose extension matplotlib cannot write, or
    None when it can."""
    from walker_sim.plots import writable_formats
    formats = writable_formats()
    ext = os.path.splitext(path)[1].lstrip('.').lower()
    allowed = 'a file name ending in %s' % ', '.join('.' + f for f in formats)
    if not ext:
        return argparse.ArgumentTypeError(
            '%s = %r has no extension to name the plot format; allowed: %s'
            % (name, text, allowed))
    if ext not in formats:
        return argparse.ArgumentTypeError(
            '%s = %r: matplotlib cannot write .%s files; allowed: %s'
            % (name, text, ext, allowed))
    return None


def writable_file(name, plot=False):
    """argparse type: an output file this process can create or overwrite, checked when
    the arguments are parsed, i.e. before anything is computed. With ``plot`` the
    extension must name a format matplotlib writes. Returns the name as given."""
    def conv(text):
        path = os.path.abspath(os.path.expanduser(text))
        if os.path.isdir(path):
            raise argparse.ArgumentTypeError('%s = %r is a folder; allowed: a file name'
                                             % (name, text))
        if plot:
            bad = _plot_extension(name, text, path)
            if bad is not None:
                raise bad
        folder = os.path.dirname(path)
        if not os.path.isdir(folder):
            raise argparse.ArgumentTypeError(
                '%s = %r: the folder %s %s; allowed: a file in an existing, writable folder'
                % (name, text, folder, 'is not a folder' if os.path.exists(folder)
                   else 'does not exist'))
        try:        # a real write: os.access says yes to root on a read-only mount
            fd, probe = tempfile.mkstemp(dir=folder, prefix='.cpgwalk-write-test-')
            os.close(fd)
            os.unlink(probe)
        except OSError as e:
            raise argparse.ArgumentTypeError(
                '%s = %r: cannot create a file in the folder %s (%s); allowed: a file in a '
                'writable folder' % (name, text, folder, e.strerror or e))
        if os.path.exists(path) and not os.access(path, os.W_OK):
            raise argparse.ArgumentTypeError('%s = %r exists and is not writable'
                                             % (name, text))
        return text
    return conv


def folder_problem(option, path):
    """Why ``path`` cannot be (or become) a folder this process writes into, naming
    ``option``; None when it can. The folder may not exist yet: then the nearest folder
    above it that exists must take a new entry (a real write, as in :func:`writable_file`)."""
    full = os.path.abspath(os.path.expanduser(path))
    if os.path.exists(full) and not os.path.isdir(full):
        return '%s %s is a file; allowed: a folder (new or existing)' % (option, path)
    probe_in = full
    while not os.path.isdir(probe_in):
        parent = os.path.dirname(probe_in)
        if parent == probe_in:
            break
        if os.path.exists(parent) and not os.path.isdir(parent):
            return ('%s %s: %s is a file, so no folder can be made below it; allowed: a '
                    'folder in a writable place' % (option, path, parent))
        probe_in = parent
    try:
        fd, probe = tempfile.mkstemp(dir=probe_in, prefix='.cpgwalk-write-test-')
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        return ('%s %s: cannot write into %s (%s); allowed: a folder in a writable place'
                % (option, path, probe_in, e.strerror or e))
    return None


def walker_params(args):
    """The WalkerParams of ``--slope`` and ``--hip-stiffness``; a value the schema does not
    allow is a usage error."""
    from walker_sim.core.walker_params import WalkerParams
    try:
        return WalkerParams(slope=args.slope, hip_stiffness=args.hip_stiffness)
    except ValueError as e:
        usage_error(e)
