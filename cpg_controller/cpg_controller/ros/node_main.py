"""The `main()` every node of the workspace shares: build, spin, clean up (ROS layer).

Jazzy idiom (ros2/examples): init, construct the node, spin an EventsExecutor, catch
Ctrl-C / external shutdown, and always destroy the node and shut down. A node that refuses
its start-up parameters (``ValueError`` from the cores' validation, or rclpy's
``ParameterException`` for a wrong type) exits with code 2 and one line on stderr.
"""

import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException


def spin_forever(executor) -> int:
    """Process callbacks until shutdown (Ctrl-C, SIGTERM): spin in slices with a timeout,
    which returns reliably in this build (DESIGN section 7), and costs one executor entry
    per slice instead of one per event."""
    from rclpy.task import Future
    never = Future()
    while rclpy.ok():
        executor.spin_until_future_complete(never, timeout_sec=0.5)
    return 0


def run_node(factory, label: str, run=None, on_exit=None, args=None) -> int:
    """Run the node ``factory()`` builds; returns the process exit code.

    :param run: ``run(node, executor) -> code`` instead of spinning until shutdown.
    :param on_exit: ``on_exit(node)`` before the node is destroyed (e.g. close a file).
    """
    rclpy.init(args=args)
    code = 0
    node = None
    try:
        node = factory()
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        code = run(node, executor) if run is not None else spin_forever(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except (ValueError, ParameterException) as e:
        print('%s: error: %s' % (label, e), file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
