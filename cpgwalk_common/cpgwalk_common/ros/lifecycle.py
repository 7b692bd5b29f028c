"""Managed lifecycle of a controller node (ROS layer: rclpy.lifecycle).

A node built on :class:`ManagedController` goes through the ROS 2 managed-node states as
a hardware controller does: unconfigured -> (configure) inactive -> (activate) active ->
(deactivate) inactive -> (cleanup) unconfigured, or shutdown from any of them. The
services are the standard ones (``~/change_state``, ``~/get_state``, ...,
``lifecycle_msgs``), so any lifecycle manager can drive it.

What the states mean here: the node is built (parameters, subscriptions, the CPG) at
construction; configure checks nothing more and activate lets its commands out. Only an
active controller publishes commands. An inactive one keeps stepping its CPG with every
sample (its state stays in step with the leg, so activating it again needs no re-sync)
but sends nothing; the walker's command watchdog then treats that hip as silent and puts
it in the safe state. With the parameter ``autostart`` (default true) the node configures
and activates itself at start-up, which is how ``cpgwalk run`` and the tests use it.
"""

from rclpy._rclpy_pybind11 import RCLError
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.lifecycle.node import LifecycleNodeMixin


class ManagedController(LifecycleNode):
    """A LifecycleNode whose commands go out only while active (see the module
    docstring). Subclasses check :attr:`active` before publishing a command."""

    def __init__(self, node_name, **kwargs):
        super().__init__(node_name, **kwargs)
        self.active = False

    def _LifecycleNodeMixin__change_state(self, transition_id):
        """A transition not allowed from the current state (configure while active, ...)
        is refused, ``success: false``, and the node goes on unchanged. rclpy Jazzy's
        ``~/change_state`` raises RCLError out of the service callback instead, which ends
        the node's spin: a bad request from any lifecycle client would kill the driver.
        (This overrides rclpy's private ``LifecycleNodeMixin.__change_state``, the one
        place every transition goes through.)"""
        try:
            return LifecycleNodeMixin._LifecycleNodeMixin__change_state(self, transition_id)
        except RCLError:
            self.get_logger().error(
                'lifecycle transition %d refused: not allowed from the state %s; allowed: %s'
                % (transition_id, self._state_machine.current_state[1], ', '.join(
                    '%d (%s)' % (t[0], t[1])
                    for t in self._state_machine.available_transitions) or 'none'))
            return TransitionCallbackReturn.FAILURE

    def autostart(self) -> None:
        """Configure and activate at once (the ``autostart`` parameter)."""
        self.trigger_configure()
        self.trigger_activate()

    def on_configure(self, state):
        self.get_logger().info('configured (inactive: stepping, sending no commands)')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        self.active = True
        self.get_logger().info('activated: sending commands')
        return super().on_activate(state)

    def on_deactivate(self, state):
        self.active = False
        self.get_logger().warning('deactivated: sending no commands')
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        self.active = False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        self.active = False
        return TransitionCallbackReturn.SUCCESS
