"""The `main()` every node of the workspace shares: build, spin, clean up (ROS layer).

Jazzy idiom (ros2/examples): init, construct the node, spin an EventsExecutor, catch
Ctrl-C / external shutdown, and always destroy the node and shut down. Ctrl-C raises
inside a callback as usual, except in its ``interrupts.uninterrupted`` blocks. A node that refuses
its start-up parameters (``ValueError`` from the cores' validation, or rclpy's
``ParameterException`` for a wrong type) exits with code 2 and one line on stderr.

At start-up it says which parameter overrides of its command line it does not declare
(rcl would ignore them silently), a parameter file that is not valid YAML ends it with
exit code 2 and the file, line and column, and ``--help`` prints the node's parameters
(type, default, unit, range, live or read-only) instead of starting it.

A node started by `cpgwalk run` dies with it: the orchestrator puts its PID in
``CPGWALK_PARENT_PID``, and the node, before anything else, asks the kernel for SIGTERM
when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``; set here rather than in a
``preexec_fn``, which can deadlock when the parent forks with DDS threads running), then
checks that this parent is still the one that started it.

Once the node is built, it declares and applies its realtime settings (SCHED_FIFO priority,
memory locking, CPU affinity, garbage collection on a timer: ``ros.realtime``) before it
spins, so that everything after start-up runs with them.
"""

import faulthandler
import os
import signal
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from cpgwalk_common.schema import specs
from cpgwalk_common import exit_codes
from cpgwalk_common import interrupts
from cpgwalk_common import params_file as overrides
from cpgwalk_common.ros import realtime
from cpgwalk_common.parent_pid import PARENT_PID_ENV

PR_SET_PDEATHSIG = 1


def crash_traces() -> None:
    """A node ended by a fatal signal (SIGSEGV, SIGABRT, SIGBUS in an rmw or executor
    thread) writes every thread's Python stack to stderr, which is its log, instead of
    vanishing after its start-up lines."""
    faulthandler.enable(all_threads=True)


def die_with_parent(label: str):
    """If ``CPGWALK_PARENT_PID`` is set: SIGTERM to this process when its parent dies.

    Returns None to go on, or the exit code to stop with at once: OK when the parent
    already died before the request took effect (nobody waits for this node any more),
    BAD_ARGUMENTS when the variable is not a process id.
    """
    text = os.environ.get(PARENT_PID_ENV, '').strip()
    if not text:
        return None
    try:
        parent = int(text)
    except ValueError:
        parent = 0
    if parent <= 0:
        print('%s: error: %s = %r is not allowed; allowed: the PID of the process that '
              'starts this node (a positive integer), or unset'
              % (label, PARENT_PID_ENV, os.environ[PARENT_PID_ENV]), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    if sys.platform.startswith('linux'):
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:
        print('%s: its parent (pid %d) has already exited; not starting' % (label, parent),
              file=sys.stderr, flush=True)
        return exit_codes.OK
    return None


def spin_forever(executor) -> int:
    """Process callbacks until shutdown (Ctrl-C, SIGTERM): spin in slices with a timeout,
    which returns reliably in this build (see the README's performance notes), and costs one executor entry
    per slice instead of one per event."""
    from rclpy.task import Future
    never = Future()
    while rclpy.ok():
        executor.spin_until_future_complete(never, timeout_sec=0.5)
    return 0


def help_text(label: str, schemas) -> str:
    """The node's parameters, one per line, from its core schemas ((dataclass, defaults))."""
    lines = ['usage: %s [--ros-args [-p NAME:=VALUE] [--params-file FILE] [-r __node:=NAME]]'
             % label, '', 'parameters (ROS 2; live ones can be set while it runs):']
    for cls, defaults in schemas:
        for spec in specs(cls):
            default = getattr(defaults, spec.name) if defaults is not None else spec.default
            lines.append('  %s (%s, default %r, %s): %s' % (
                spec.name, spec.type.__name__, default, 'live' if spec.live else 'read-only',
                spec.describe()))
    return '\n'.join(lines)


def _init(label: str, args) -> int:
    """rclpy.init; a parameter file rcl cannot parse gives one line and BAD_ARGUMENTS."""
    from rclpy._rclpy_pybind11 import RCLError
    try:
        rclpy.init(args=args)
    except RCLError as e:
        why = str(e).split(', at ')[0]
        for path in overrides.params_files(sys.argv if args is None else args):
            try:
                overrides.load_params_file(path)
            except overrides.ParamFileError as pe:
                why = str(pe)
        print('%s: error: %s' % (label, why), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    return exit_codes.OK


def warn_undeclared(node, label: str, args) -> None:
    """Say which command-line parameter overrides the node does not declare."""
    argv = sys.argv if args is None else args
    try:
        lines = overrides.undeclared(argv, node.get_name(),
                                     node.get_parameters_by_prefix('').keys())
    except overrides.ParamFileError:
        return                  # rcl parsed it; what it means is rcl's business
    for line in lines:
        msg = 'parameter override not declared by this node, ignored: %s' % line
        node.get_logger().warning(msg)
        print('%s: warning: %s' % (label, msg), file=sys.stderr, flush=True)


def run_node(factory, label: str, run=None, on_exit=None, args=None, schemas=()) -> int:
    """Run the node ``factory()`` builds; returns the process exit code.

    :param run: ``run(node, executor) -> code`` instead of spinning until shutdown.
    :param on_exit: ``on_exit(node)`` before the node is destroyed (e.g. close a file).
    :param schemas: ((dataclass, defaults or None), ...) the node declares, for ``--help``.
    """
    argv = sys.argv[1:] if args is None else list(args)
    schemas = tuple(schemas) + ((realtime.RealtimeOptions, None),)
    head = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '-h' in head or '--help' in head:
        try:
            print(help_text(label, schemas), flush=True)
        except BrokenPipeError:      # `cpg --help | head`
            pass
        return exit_codes.OK
    crash_traces()
    code = die_with_parent(label)      # first: before rclpy starts any thread
    if code is not None:
        return code
    interrupts.install()               # before rclpy.init, which chains to it
    code = _init(label, args)
    if code != exit_codes.OK:
        return code
    node = rt = None
    try:
        node = factory()
        rt = realtime.Realtime(node)        # every node's realtime settings (README)
        warn_undeclared(node, label, args)
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        rt.apply()                          # start-up done: from here on it is the loop
        code = run(node, executor) if run is not None else spin_forever(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = exit_codes.OK
    except (ValueError, ParameterException) as e:
        print('%s: error: %s' % (label, e), file=sys.stderr)
        code = exit_codes.BAD_ARGUMENTS
    finally:
        if node is not None:
            if rt is not None:
                rt.close()
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
