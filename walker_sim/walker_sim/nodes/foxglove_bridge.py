"""The Foxglove bridge node: the running graph served live to Foxglove over WebSocket.

The ``foxglove-sdk`` package serves the Foxglove WebSocket protocol; this node gives it
one channel per topic (``topics``, by default the stick figure and ``/tf_static``, joint
states, walker state, commands, CPG states, metrics, crossings, diagnostics, ``/clock``)
as it appears in the graph: message encoding ``cdr``, schema ``ros2msg`` with the type's
full concatenated definition (as in the bags, ``cpgwalk_common.codec.msgdef``), so
Foxglove decodes every message itself. Raw subscriptions (the CDR bytes go out undeserialized)
with the QoS the publishers offer, as the recorder subscribes; a latched topic
(``/tf_static``, the crossings) comes with its history, and the bridge keeps that history
and sends it again whenever a client subscribes to the channel (a latched message, such as
the one /tf_static, reached the bridge before the client came: without the replay the
client would never see it; the others then get it twice, which a latched topic allows).
Log time: the receive time on the
node's clock (sim time with ``use_sim_time:=true``, as `cpgwalk run --foxglove` starts
it). Open ``ws://HOST:PORT`` in Foxglove (Open connection, Foxglove WebSocket) and load
``config/foxglove_layout.json``.
"""

import collections
import sys
import threading

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cpgwalk_common.codec import msgdef
from cpgwalk_common.ros import params as ros_params
from cpgwalk_common.ros.node_main import run_node
from walker_sim.node_options import FoxgloveOptions
from walker_sim.nodes.recorder_node import message_class

LATCHED_DEPTH = 100     # messages of a latched topic kept for clients that come later
REPLAY_PERIOD = 0.1     # s: how soon a new subscriber gets the latched history


class _Subscriptions:
    """The server's listener: tells the node which channels clients subscribe to."""

    def __init__(self, node):
        self.node = node

    def on_subscribe(self, client, channel):
        self.node.subscribed(channel.topic)


class FoxgloveBridgeNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('foxglove_bridge', **kwargs)
        self.opts = ros_params.declare(self, FoxgloveOptions)
        import foxglove
        self._fox = foxglove
        self.wanted = [t.strip() for t in self.opts.topics.split(',') if t.strip()]
        self.latched = {}           # topic -> deque of (log time, CDR bytes)
        self._replay = set()        # topics a client subscribed to since the last replay
        self._replay_lock = threading.Lock()
        try:
            self.server = foxglove.start_server(name='cpgwalk', host=self.opts.host,
                                                port=self.opts.port,
                                                server_listener=_Subscriptions(self))
        except Exception as e:        # the port is taken, the address not ours
            raise ValueError('cannot serve Foxglove on %s:%d: %s'
                             % (self.opts.host, self.opts.port, e))
        self.port = self.server.port
        self.channels = {}
        self.subs = {}
        self.skipped = {}
        self.create_timer(self.opts.discovery_period, self._discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(REPLAY_PERIOD, self._replay_latched,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._discover()
        # one line the orchestrator and a user can read the address from
        print('foxglove: serving ws://%s:%d (%s)' % (
            self.opts.host, self.port, ', '.join(self.wanted) if self.wanted else
            'every topic'), flush=True)

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or topic in self.skipped:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if len(types) != 1 or not pubs:
                continue
            try:
                cls = message_class(types[0])
                text = msgdef.definition(types[0])
            except (ImportError, AttributeError, FileNotFoundError, ValueError) as e:
                self.skipped[topic] = str(e)
                self.get_logger().warn('not serving %s: %s' % (topic, e))
                continue
            schema = self._fox.Schema(name=types[0], encoding='ros2msg', data=text.encode())
            ch = self._fox.Channel(topic, schema=schema, message_encoding='cdr')
            self.channels[topic] = ch
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for p in pubs)
            latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for p in pubs)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=(ReliabilityPolicy.RELIABLE if reliable
                                          else ReliabilityPolicy.BEST_EFFORT),
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            if latched:
                self.latched[topic] = collections.deque(maxlen=LATCHED_DEPTH)
            self.subs[topic] = self.create_subscription(
                cls, topic, lambda data, c=ch, t=topic: self._forward(c, t, data), qos,
                raw=True)

    def _forward(self, channel, topic, data):
        data, now = bytes(data), self.get_clock().now().nanoseconds
        if topic in self.latched:
            self.latched[topic].append((now, data))
        channel.log(data, log_time=now)

    def subscribed(self, topic):
        """A client subscribed to ``topic`` (called on the server's thread)."""
        with self._replay_lock:
            self._replay.add(topic)

    def _replay_latched(self):
        with self._replay_lock:
            topics, self._replay = self._replay, set()
        for topic in topics:
            for log_time, data in self.latched.get(topic, ()):
                self.channels[topic].log(data, log_time=log_time)

    def finish(self):
        self.server.stop()


def main(args=None):
    return run_node(FoxgloveBridgeNode, 'foxglove_bridge', on_exit=lambda n: n.finish(),
                    args=args, schemas=((FoxgloveOptions, None),))


if __name__ == '__main__':
    sys.exit(main())
