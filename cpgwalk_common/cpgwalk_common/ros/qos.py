"""The QoS profiles of the graph's topics (ROS layer), in one place; README: Topics and QoS."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def sample_qos(depth: int) -> QoSProfile:
    """Per-period topics (/joint_states, /walker/state, /clock): reliable, keep last
    ``depth`` (>= N + 1: README, Performance notes), volatile."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos(depth: int = 1000) -> QoSProfile:
    """Reliable and transient local: the commands (the walker gets the pre-commands of the
    defined history even when it subscribes after they went out) and the low-rate event
    topics (crossings, metrics), which late readers get with their history."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def best_effort_qos(depth: int) -> QoSProfile:
    """A reader for which a lost sample is harmless (the monitor's /walker/state)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT)
