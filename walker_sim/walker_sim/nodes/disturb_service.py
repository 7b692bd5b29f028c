"""walker_sim's disturbances over ROS: the ``~/disturb`` service and the
``/walker_sim/disturbance`` topic (a thin adapter over ``core.period_disturber``).

The disturbances set at start are walker_sim's parameters (``node_options.
SimDisturbanceOptions``: ``step``, ``push``, ``rough_sigma``, ...); a step or a push while
it runs is a ``cpg_msgs/srv/Disturb`` request, taken between two control periods (the
service is served while the loop waits for commands) and applied by the same
``PeriodDisturber`` as the offline sampled loop's. Refused, with the reason and nothing
changed, while walker_sim is not active (unconfigured, inactive, shutting down: a
lifecycle transition runs to its end before a request is looked at) and for values out of
range. Every disturbance that takes effect is one ``cpg_msgs/msg/Disturbance`` on
``/walker_sim/disturbance`` (reliable, transient local: a recorder or a late reader gets
them all).
"""

from cpg_msgs.msg import Disturbance as DisturbanceMsg
from cpg_msgs.srv import Disturb

from cpgwalk_common.ros.qos import latched_qos
from cpgwalk_common.stamps import set_stamp

#: the topic the applied disturbances go out on
TOPIC = '/walker_sim/disturbance'


class DisturbService:
    """The service and the topic of one walker_sim node (``node``: its ``driver`` holds the
    ``PeriodDisturber``; ``node.active`` its lifecycle)."""

    def __init__(self, node):
        self.node = node
        self.pub = None
        self.requests = 0           # accepted requests
        self.service = node.create_service(Disturb, '~/disturb', self._on_request)

    def open(self) -> None:
        """Create the topic (configure)."""
        self.pub = self.node.create_publisher(DisturbanceMsg, TOPIC, latched_qos(1000))

    def close(self) -> None:
        if self.pub is not None:
            self.node.destroy_publisher(self.pub)
        self.pub = None

    def publish(self, note) -> None:
        """A disturbance took effect (``core.period_disturber.Note``)."""
        if self.pub is None:
            return
        node = self.node
        m = DisturbanceMsg()
        set_stamp(m.header.stamp, note.period * node.h_ns)
        m.time = note.period * node.h
        m.period, m.stride, m.kind = int(note.period), int(note.stride), note.kind
        m.magnitude, m.duration = float(note.magnitude), float(note.duration)
        m.floor_right, m.floor_left = float(note.floor[0]), float(note.floor[1])
        self.pub.publish(m)
        node.get_logger().info('disturbance: %s %g %s at period %d (stride %d)' % (
            note.kind, note.magnitude, 'N' if note.kind == 'push' else 'm', note.period,
            note.stride))

    def _on_request(self, req, res):
        node = self.node
        dist = None if node.driver is None else node.driver.disturber
        if not node.active or dist is None or node.stop_requested:
            res.accepted, res.stride = False, 0
            res.reason = ('walker_sim is %s: a disturbance is taken only while it is active'
                          % _state(node))
        else:
            ok, why, stride = dist.request(req.kind, req.magnitude, req.duration, req.phase,
                                           req.at_stride, k=node.walker.k)
            res.accepted, res.reason, res.stride = ok, why, stride
            if ok:
                self.requests += 1
        log = node.get_logger()
        if res.accepted:
            log.info('disturb: %s %g at stride %d accepted' % (req.kind, req.magnitude,
                                                               res.stride))
        else:
            log.error('disturb refused: %s' % res.reason)
        return res


def _state(node) -> str:
    """The lifecycle state's label, for a refusal."""
    try:
        return node._state_machine.current_state[1]
    except Exception:           # noqa: BLE001 (an rclpy without the state machine)
        return 'not active'
