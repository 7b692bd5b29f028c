"""Node-level parameters of the CPG node, as a core schema (pure: no ROS import).

The CPG's own parameters are ``core.cpg_params.CpgParams``; these are the node's
(which leg, the control period, publication rates, queue depths). Kept apart from the node
so that tools can check a parameter file against them without starting ROS.
"""

import dataclasses

from cpgwalk_common.schema import param, validate
from cpgwalk_common.topic_names import check_controller_name

#: the command interfaces (cpg_controller.core.unstamped)
COMMAND_INTERFACES = ('stamped', 'ros2_control')


@dataclasses.dataclass(frozen=True)
class CpgNodeOptions:
    """Node-level parameters of the CPG node (the CPG's own are CpgParams)."""

    leg: str = param('left', '-', 'Which leg this CPG drives (joint left_hip or right_hip).',
                     choices=('left', 'right'))
    control_period: float = param(1e-3, 's', 'Control period h; tau_c must be a whole '
                                  'number of periods.', 0.0, 0.1, low_open=True)
    state_decimation: int = param(10, '-', 'Publish the internal state every n-th sample.',
                                  1, 100000)
    qos_depth: int = param(1000, '-', 'Queue depth of the sample and command topics (at '
                           'least N + 1).', 1, 100000)
    apply_from_sample: int = param(-1, '-', 'Set in the same atomic request as a live change: '
                                   'apply that change from this sample (control period) '
                                   'on, so that several nodes change at one period '
                                   '(cpgwalk param set cpg_left,cpg_right ...); -1: from '
                                   'the next sample. Alone: moves the change that waits '
                                   'to this sample.', -1, 1 << 62, live=True)
    fast_codec: bool = param(True, '-', 'Read /joint_states and publish the commands as '
                             'CDR bytes packed by the workspace (cpgwalk_common.codec.cdr: the '
                             'same messages, about 3x cheaper per sample); false: through '
                             'rclpy message objects.')
    autostart: bool = param(True, '-', 'Managed lifecycle: configure and activate at '
                            'start-up; false: wait for a lifecycle manager (only an active '
                            'CPG sends commands).')
    ramp_time: float = param(0.0, 's', 'Live changes of u0, g_p and k_ee go linearly to the '
                             'new value over this time (core.ramp); 0: a step.', 0.0, 60.0,
                             live=True)

    command_interface: str = param('stamped', '-', 'stamped: cpg_msgs/HipEffortCommand on '
                                   '~/command, N periods ahead, for walker_sim\'s pipeline; '
                                   'ros2_control: a one-element std_msgs/Float64MultiArray on '
                                   '/<effort_controller>/commands, released one period ahead '
                                   '(the node keeps the delay tau_c itself), as a '
                                   'JointGroupEffortController takes it.',
                                   choices=COMMAND_INTERFACES)
    joint: str = param('{leg}_hip', '-', 'The joint this CPG reads from /joint_states (by '
                       'name, any order; {leg}: right or left).')
    effort_controller: str = param('{leg}_hip_effort_controller', '-', 'ros2_control: the '
                                   'effort controller whose /<name>/commands takes this '
                                   'hip\'s effort ({leg}: right or left).',
                                   convert=check_controller_name)
    cmd_timeout: float = param(0.05, 's', 'ros2_control: with no fresh joint state for this '
                               'long (steady clock) publish zero effort once, then nothing '
                               'until the joint states come back (the forward controller '
                               'keeps the last command forever); 0: off.', 0.0, 60.0)

    def __post_init__(self):
        validate(self)

    def joint_name(self) -> str:
        """The joint, {leg} substituted."""
        return self.joint.replace('{leg}', self.leg)

    def commands_topic(self) -> str:
        """ros2_control: the effort controller's command topic, {leg} substituted."""
        return '/%s/commands' % self.effort_controller.replace('{leg}', self.leg).lstrip('/')
