"""The node graph composed into one process: all four nodes on one executor (ROS layer).

What a ROS 2 component container does for C++ nodes, for this graph's Python nodes: the
same node classes (``WalkerSimNode``, two ``CpgNode`` s, ``MonitorNode``), each with its own
name, parameter file and ``-p`` overrides, in one process, one context (so one DDS
participant) and one ``EventsExecutor``. The messages still go through the rmw layer
(publish, serialise, the reader's history, take), on the same topics and QoS as the
separate processes, so any tool attached to the domain sees the same graph; what goes away
is the process hop: no transport between processes and one executor entry serves all four
nodes. walker_sim's loop drives the executor (``WalkerSimNode.run``), as it does in its own
process; the CPG and monitor callbacks run inside its waits. The numbers are the same as
the separate processes' and the offline loop's, to the bit (tests/test_graph.py).

Command line (what ``cpgwalk run --composed`` starts)::

    composed --node NAME --ros-args -r __node:=NAME [--params-file F] [-p P:=V ...]
             [--node NAME2 --ros-args ...] ...

one ``--node`` block per node (monitor, cpg_left, cpg_right, walker_sim); the ``--ros-args``
of a block apply to that node only. Exit code: walker_sim's (``cpgwalk_common.
exit_codes``); BAD_ARGUMENTS with one line ``NAME: error: ...`` when a node refuses its
parameters or the command line is wrong.
"""

import sys
from typing import List, Tuple

from cpgwalk_common import exit_codes

#: the nodes a composed process can hold (their classes are imported when needed)
KINDS = ('monitor', 'cpg_left', 'cpg_right', 'walker_sim')
PROG = 'composed'


class UsageError(ValueError):
    pass


def parse_blocks(argv: List[str]) -> List[Tuple[str, List[str]]]:
    """``[--node NAME ARGS...]...`` -> [(NAME, ARGS)]; UsageError if malformed."""
    blocks: List[Tuple[str, List[str]]] = []
    i = 0
    if not argv:
        raise UsageError('no --node blocks; usage: composed --node NAME --ros-args ... '
                         '[--node NAME --ros-args ...] with NAME one of %s' % ', '.join(KINDS))
    while i < len(argv):
        if argv[i] != '--node' or i + 1 >= len(argv):
            raise UsageError('expected --node NAME at %r; usage: composed --node NAME '
                             '--ros-args ... [--node ...]' % argv[i])
        name = argv[i + 1]
        if name not in KINDS:
            raise UsageError('--node %r: unknown node; allowed: %s' % (name, ', '.join(KINDS)))
        if any(n == name for n, _ in blocks):
            raise UsageError('--node %r given twice' % name)
        j = i + 2
        while j < len(argv) and argv[j] != '--node':
            j += 1
        blocks.append((name, argv[i + 2:j]))
        i = j
    if 'walker_sim' not in [n for n, _ in blocks]:
        raise UsageError('no --node walker_sim: the walker drives the composed graph')
    return blocks


def node_class(name: str):
    if name == 'walker_sim':
        from walker_sim.nodes.walker_sim_node import WalkerSimNode
        return WalkerSimNode
    if name == 'monitor':
        from walker_sim.nodes.monitor_node import MonitorNode
        return MonitorNode
    from cpg_controller.nodes.cpg_node import CpgNode
    return CpgNode


def command(executable: str, blocks: List[Tuple[str, List[str]]]) -> List[str]:
    """The command line of the composed process for (name, ros args) blocks."""
    cmd = [executable]
    for name, args in blocks:
        cmd += ['--node', name] + list(args)
    return cmd


def main(argv=None) -> int:
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from cpgwalk_common.ros.node_main import crash_traces, die_with_parent, warn_undeclared
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        blocks = parse_blocks(argv)
    except UsageError as e:
        print('%s: error: %s' % (PROG, e), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    crash_traces()
    code = die_with_parent(PROG)          # first: before rclpy starts any thread
    if code is not None:
        return code
    rclpy.init(args=[PROG])
    nodes = []
    name = PROG
    code = exit_codes.OK
    try:
        for name, args in blocks:
            node = node_class(name)(cli_args=args)
            nodes.append(node)
            warn_undeclared(node, name, args)
        name = PROG
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        walker = nodes[[n for n, _ in blocks].index('walker_sim')]
        code = walker.run(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = exit_codes.OK
    except (ValueError, ParameterException) as e:
        print('%s: error: %s' % (name, e), file=sys.stderr)
        code = exit_codes.BAD_ARGUMENTS
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
