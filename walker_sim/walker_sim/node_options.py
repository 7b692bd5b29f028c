"""Node-level parameters of walker_sim, monitor and recorder, as core schemas (pure: no ROS
import).

The physics are ``core.walker_params.WalkerParams`` (walker_sim declares both). Kept apart
from the nodes so that tools (``cli.run.graph_config``) can check a parameter file or a
``--set`` against them without starting ROS.
"""

import dataclasses

from cpg_controller.core.cpg_params import CpgParams
from cpg_controller.node_options import COMMAND_INTERFACES
from cpgwalk_common.topic_names import check_controller_name
from cpgwalk_common.schema import param, validate
from walker_sim.bag import writer as bw
from walker_sim.core import disturbance as dm
from walker_sim.core.walker_params import DEFAULT_SLOPE, WalkerParams


@dataclasses.dataclass(frozen=True)
class SimNodeOptions:
    """Node-level parameters of walker_sim (the physics are WalkerParams)."""

    control_period: float = param(1e-3, 's', 'Control period h: one sample and one command '
                                  'per leg per period.', 0.0, 0.1, low_open=True)
    mode: str = param('lockstep', '-', 'lockstep: wait for every command; realtime: paced '
                      'by the wall clock, late commands are deadline misses.',
                      choices=('lockstep', 'realtime'))
    speed_factor: float = param(1.0, '-', 'Realtime mode: sim seconds per wall second.',
                                0.0, 100.0, low_open=True)
    control: str = param('cpg', '-', 'cpg: apply the CPG commands after the warm start; '
                         'none: passive walking, commands are not waited for.',
                         choices=('cpg', 'none'))
    warmup: float = param(20.0, 's', 'Open-loop warm start before the loop closes.', 0.0,
                          1e4)
    warmup_slope: float = param(DEFAULT_SLOPE, 'rad', 'Slope of the passive gait during the warm '
                                'start.', -0.2, 0.2)
    duration: float = param(0.0, 's', 'Closed-loop sim time after the warm start; 0 runs '
                            'until stopped.', 0.0, 1e7)
    initial_state: str = param('passive_gait', '-', 'passive_gait: the stable passive gait '
                               'for (K_h, warmup_slope), found at start-up; stored: the '
                               'nearest stored passive fixed point.',
                               choices=('passive_gait', 'stored'))
    rtol: float = param(1e-8, '-', 'Integrator tolerance.', 1e-13, 1e-3)
    min_subscribers: int = param(2, '-', 'Start once /joint_states has this many '
                                 'subscribers (the two CPGs).', 0, 100)
    connect_timeout: float = param(60.0, 's', 'Give up when the graph has not connected '
                                   'after this long (steady clock).', 0.0, 1e4,
                                   low_open=True)
    stale_timeout: float = param(5.0, 's', 'Lockstep: report a command missing this long '
                                 '(steady clock) as stale and hold the previous one.', 0.0,
                                 1e4, low_open=True)
    qos_depth: int = param(10000, '-', 'History depth of the sample topics and of the '
                           'command subscriptions (>= N + 1; deep enough that a reader which '
                           'falls seconds behind, such as a recorder starting up, loses '
                           'nothing).', 1, 1000000)
    min_state_subscribers: int = param(0, '-', 'Start once /walker/state has this many '
                                       'subscribers (1 with a recorder; +1 for a monitor '
                                       'with latency_source walker_state).', 0, 100)
    min_clock_subscribers: int = param(0, '-', 'Start once /clock has this many '
                                       'subscribers (1 with a recorder).', 0, 100)
    report_reader: str = param('', '-', 'Start once the node of this name reads '
                               '/diagnostics, where the final report goes (cpgwalk run: '
                               'its own node, cpgwalk_run); empty: do not wait.')
    max_miss_fraction: float = param(1e-3, '-', 'A run whose closed-loop leg-periods (one '
                                     'per hip and period) missed their command in more '
                                     'than this fraction is marked not valid (its numbers '
                                     'are not the delayed model\'s).',
                                     0.0, 1.0)
    publish_unread: bool = param(False, '-', 'Fill and publish /walker/state and /clock '
                                 'also while they have no subscriber (looked up every 50 '
                                 'periods); false: skip them then (a reader gets every '
                                 'sample from at most 50 periods after it matched).')
    marker_period: float = param(0.04, 's', 'Sim-time period of the stick figure on '
                                 '/walker/markers (visualization_msgs/MarkerArray); 0: '
                                 'off.', 0.0, 10.0)
    fast_codec: bool = param(True, '-', 'Publish /joint_states and read the commands as '
                             'CDR bytes packed by the workspace (cpgwalk_common.codec.cdr: the '
                             'same messages, about 3x cheaper per period); false: through '
                             'rclpy message objects.')
    command_interface: str = param('stamped', '-', 'stamped: the hips\' commands are '
                                   'cpg_msgs/HipEffortCommand on /cpg_<leg>/command, each '
                                   'stamped for its period; ros2_control: a one-element '
                                   'std_msgs/Float64MultiArray of joint effort on '
                                   '/<effort_controller>/commands per hip, the newest applied '
                                   'each period, as an effort controller of ros2_control '
                                   'takes it (core.forward_command).',
                                   choices=COMMAND_INTERFACES)
    effort_controller: str = param('{leg}_hip_effort_controller', '-', 'ros2_control: the '
                                   'effort controller of each hip ({leg}: right or left); its '
                                   'commands come on /<name>/commands.',
                                   convert=check_controller_name)
    autostart: bool = param(True, '-', 'Managed lifecycle: configure and activate at '
                            'start-up; false: wait for a lifecycle manager (configure '
                            'builds the model and the topics, activate starts the loop and '
                            'applies commands, deactivate is the safe state: zero torque).')

    def __post_init__(self):
        validate(self)


@dataclasses.dataclass(frozen=True)
class SimDisturbanceOptions:
    """walker_sim's disturbances set at start (``core.disturbance``; strides counted from
    the first after the loop closes, passive: from the start). Read-only: a step or a push
    while it runs goes through the ``~/disturb`` service."""

    step: float = param(0.0, 'm', 'Floor step D perpendicular to the slope, negative down, '
                        'at stride step_at_stride (0: none).', -dm.MAX_STEP, dm.MAX_STEP)
    step_at_stride: int = param(2, '-', 'Stride whose section crossing assigns the first '
                                'footfall on the stepped level.', 0, 10 ** 9)
    push: float = param(0.0, 'N', 'Horizontal force on the hip along the walking '
                        'direction, negative backwards (0: none).', -dm.MAX_PUSH, dm.MAX_PUSH)
    push_duration: float = param(0.1, 's', 'How long the push lasts (rounded to whole '
                                 'control periods, at least one).', 0.0, 10.0, low_open=True)
    push_at_stride: int = param(2, '-', 'Stride in which the push starts.', 0, 10 ** 9)
    push_phase: float = param(0.0, '-', 'Start of the push, as a fraction of the previous '
                              'stride\'s period after the stride\'s section crossing.', 0.0,
                              1.0, high_open=True)
    rough_sigma: float = param(0.0, 'm', 'Rough ground: standard deviation of the '
                               'floor-height difference per footfall (i.i.d. normal; 0: '
                               'level).', 0.0, dm.MAX_ROUGH)
    rough_seed: int = param(0, '-', 'Seed of the rough ground.', 0, 2 ** 63 - 1)

    def __post_init__(self):
        validate(self)

    def disturbance(self) -> dm.Disturbance:
        return dm.Disturbance(step=self.step, step_at_stride=self.step_at_stride,
                              push=self.push, push_duration=self.push_duration,
                              push_at_stride=self.push_at_stride, push_phase=self.push_phase,
                              rough=self.rough_sigma, seed=self.rough_seed)


@dataclasses.dataclass(frozen=True)
class MonitorOptions:
    """Parameters of the monitor node."""

    tau_c: float = param(CpgParams().tau_c, 's', 'Feedback delay of the loop, the budget the '
                         'slack is measured against.', 0.0, 1.0)
    total_mass: float = param(WalkerParams().total_mass, 'kg', 'Walker mass 2 m_f + m_h for '
                              'E_m (Eq. 3).', 0.0, 1e3, low_open=True)
    convergence_tol: float = param(1e-4, '-', 'Relative tolerance of the converged flag.',
                                   0.0, 1.0, low_open=True)
    qos_depth: int = param(1000, '-', 'Queue depth of /walker/state.', 1, 100000)
    latency_source: str = param('crossings', '-', 'Where the per-stride latencies come '
                                'from: crossings (the lists each /gait/crossings message '
                                'carries) or walker_state (the 1 kHz /walker/state, the '
                                'old way: one more 1 kHz reader).',
                                choices=('crossings', 'walker_state'))
    mode: str = param('realtime', '-', 'The walker\'s mode: in realtime a negative slack '
                      '(a round trip longer than tau_c) is a WARN; in lockstep it is queueing '
                      '(the walker runs ahead) and reported at OK.',
                      choices=('lockstep', 'realtime'))
    recovery_tol: float = param(0.01, '-', 'Relative tolerance of T and S for "recovered" '
                                'after a disturbance (core.recovery).', 0.0, 1.0,
                                low_open=True)

    def __post_init__(self):
        validate(self)


@dataclasses.dataclass(frozen=True)
class RecorderOptions:
    """Parameters of the recorder node."""

    directory: str = param('', '-', 'Bag directory to create (must not exist or be empty).')
    topics: str = param('', '-', 'Comma-separated topics to record; empty: every topic.')
    compression: str = param('zstd', '-', 'Chunk compression.', choices=bw.COMPRESSIONS)
    chunk_size: int = param(1 << 20, 'B', 'Uncompressed chunk size.', 1024, 1 << 30)
    flush_period: float = param(1.0, 's', 'Write the open chunk at least this often (wall '
                                'clock).', 0.01, 3600.0)
    discovery_period: float = param(0.2, 's', 'How often to look for new topics.', 0.01,
                                    60.0)
    depth: int = param(10000, '-', 'Queue depth of each subscription (10 s of a 1 kHz '
                       'topic: a recorder busy starting up must not overflow it).', 1, 1000000)
    report_file: str = param('', '-', 'On shutdown, write the bag path and the message count '
                             'per topic as JSON to this file (in an existing folder); '
                             'empty: none.')

    def __post_init__(self):
        validate(self)


#: what the live view serves by default: the stick figure and its frame, the legs'
#: states, the commands, the metrics and the diagnostics
FOXGLOVE_TOPICS = ('/walker/markers,/tf_static,/joint_states,/walker/state,'
                   '/cpg_left/command,/cpg_right/command,/cpg_left/state,/cpg_right/state,'
                   '/gait/metrics,/gait/crossings,/diagnostics,/clock,'
                   '/walker_sim/disturbance')


@dataclasses.dataclass(frozen=True)
class FoxgloveOptions:
    """Parameters of the Foxglove bridge node."""

    port: int = param(8765, '-', 'TCP port of the Foxglove WebSocket server (0: any free '
                      'one, printed at start-up).', 0, 65535)
    host: str = param('127.0.0.1', '-', 'Address to listen on (127.0.0.1: this machine '
                      'only).')
    topics: str = param(FOXGLOVE_TOPICS, '-', 'Comma-separated topics to serve; empty: '
                        'every topic.')
    discovery_period: float = param(0.2, 's', 'How often to look for new topics.', 0.01,
                                    60.0)

    def __post_init__(self):
        validate(self)
