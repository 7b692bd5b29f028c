"""The recorder node: every topic of the graph (or a given list) into a rosbag2 bag.

Raw subscriptions (the serialized CDR bytes go to the bag undeserialized), one per topic
as soon as it appears in the graph, with the QoS its publishers offer (reliable if they
all are, transient local if they all are, so latched topics come with their history).
Log time = receive time on the node's clock, as rosbag2 records it: the system clock, or
with ``use_sim_time:=true`` the sim time of ``/clock`` (0 before the first), which is how
`cpgwalk run --record` records, so that the whole bag has one time base; publish time =
the message's header stamp where it has one, else the receive time. The bag is
``walker_sim.bag.writer``'s:
chunks written when full and every ``flush_period`` s, so SIGKILL leaves everything up to
the last chunk readable; SIGINT and SIGTERM finish the file and write metadata.yaml (a
Ctrl-C waits for the message being written: metadata.yaml counts what the file holds).
At the end it prints one JSON line with the message count per topic, and with
``report_file`` set it writes the same object to that file (atomically: a temporary file,
then renamed), which `cpgwalk run --record` reads to compare the counts with what was
published.
"""

import importlib
import json
import os
import struct
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from cpgwalk_common.interrupts import uninterrupted
from cpgwalk_common.ros import params as ros_params
from walker_sim.node_options import RecorderOptions
from cpgwalk_common.ros.node_main import run_node
from cpgwalk_common.stamps import NS_PER_S, split_ns
from walker_sim.bag import writer as bw


_ENUM = {
    'history': {HistoryPolicy.KEEP_LAST: 'keep_last', HistoryPolicy.KEEP_ALL: 'keep_all',
                HistoryPolicy.SYSTEM_DEFAULT: 'system_default'},
    'reliability': {ReliabilityPolicy.RELIABLE: 'reliable',
                    ReliabilityPolicy.BEST_EFFORT: 'best_effort',
                    ReliabilityPolicy.SYSTEM_DEFAULT: 'system_default'},
    'durability': {DurabilityPolicy.VOLATILE: 'volatile',
                   DurabilityPolicy.TRANSIENT_LOCAL: 'transient_local',
                   DurabilityPolicy.SYSTEM_DEFAULT: 'system_default'},
    'liveliness': {LivelinessPolicy.AUTOMATIC: 'automatic',
                   LivelinessPolicy.MANUAL_BY_TOPIC: 'manual_by_topic',
                   LivelinessPolicy.SYSTEM_DEFAULT: 'system_default'},
}


def _duration(d) -> dict:
    sec, nsec = split_ns(d.nanoseconds)
    return {'sec': sec, 'nsec': nsec}


def offered_qos(profile: QoSProfile) -> dict:
    """A publisher's QoS as a rosbag2 v9 metadata entry."""
    return bw.qos_dict(_ENUM['history'].get(profile.history, 'unknown'), profile.depth,
                       _ENUM['reliability'].get(profile.reliability, 'unknown'),
                       _ENUM['durability'].get(profile.durability, 'unknown'),
                       _duration(profile.deadline), _duration(profile.lifespan),
                       _ENUM['liveliness'].get(profile.liveliness, 'unknown'),
                       _duration(profile.liveliness_lease_duration))


def message_class(type_name: str):
    pkg, _, name = type_name.split('/')
    return getattr(importlib.import_module('%s.msg' % pkg), name)


def has_header(cls) -> bool:
    fields = list(cls.get_fields_and_field_types().items())
    return bool(fields) and fields[0][1] == 'std_msgs/Header'


class RecorderNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.opts = ros_params.declare(self, RecorderOptions)
        if not self.opts.directory:
            raise ValueError('directory is empty; set -p directory:=PATH (a new folder)')
        report_dir = os.path.dirname(os.path.abspath(self.opts.report_file))
        if self.opts.report_file and not os.path.isdir(report_dir):
            raise ValueError('report_file = %r: the folder %s does not exist; allowed: a file '
                             'in an existing folder, or empty for none'
                             % (self.opts.report_file, report_dir))
        self.wanted = [t.strip() for t in self.opts.topics.split(',') if t.strip()]
        try:
            self.bag = bw.BagWriter(self.opts.directory, self.opts.compression,
                                    self.opts.chunk_size, self.opts.flush_period)
        except bw.BagError as e:
            raise ValueError(str(e))
        self.subs = {}
        self.skipped = {}
        # on the steady clock: with use_sim_time the node's own clock stands still until
        # the first /clock (and the walker waits for this recorder's subscriptions)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.opts.discovery_period, self._discover, clock=steady)
        self.create_timer(min(0.1, self.opts.flush_period), self._maybe_flush, clock=steady)
        self._discover()
        self.get_logger().info('recording %s into %s' % (
            ', '.join(self.wanted) if self.wanted else 'every topic', self.bag.path))

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or topic in self.skipped:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            if len(types) != 1:
                self.skipped[topic] = 'several types %s' % types
                self.get_logger().warn('not recording %s: it has several types %s'
                                       % (topic, types))
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            try:
                cls = message_class(types[0])
                qos_list = [offered_qos(p.qos_profile) for p in pubs]
                self.bag.add_topic(topic, types[0], qos_list)
            except (ImportError, AttributeError, FileNotFoundError, ValueError) as e:
                self.skipped[topic] = str(e)
                self.get_logger().warn('not recording %s: %s' % (topic, e))
                continue
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for p in pubs)
            latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for p in pubs)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.opts.depth,
                             reliability=(ReliabilityPolicy.RELIABLE if reliable
                                          else ReliabilityPolicy.BEST_EFFORT),
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            stamped = has_header(cls)
            self.subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic, h=stamped: self._on_message(t, h, data),
                qos, raw=True)

    def _on_message(self, topic, stamped, data):
        now = self.get_clock().now().nanoseconds   # the system clock, or sim time
        pub = now
        if stamped and len(data) >= 12:
            sec, nsec = struct.unpack_from('<iI', data, 4)   # after the CDR_LE encapsulation
            pub = sec * NS_PER_S + nsec
        with uninterrupted():        # Ctrl-C: the message and its count, or neither
            self.bag.write(topic, data, now, pub)

    def _maybe_flush(self):
        with uninterrupted():        # Ctrl-C: never half a chunk before the bag is finished
            self.bag.maybe_flush()

    def finish(self) -> dict:
        meta = self.bag.close()
        counts = {t['topic_metadata']['name']: t['message_count'] for t in
                  meta['rosbag2_bagfile_information']['topics_with_message_count']}
        return counts


def write_json_atomically(path: str, obj) -> None:
    """``obj`` as JSON into ``path``: a reader sees the old file or the whole new one."""
    tmp = '%s.tmp-%d' % (path, os.getpid())
    try:
        with open(tmp, 'w') as fh:
            json.dump(obj, fh)
            fh.write('\n')
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _finish(node):
    """Close the bag (summary, metadata.yaml), print the counts as one JSON line and write
    them to ``report_file`` if set."""
    counts = node.finish()
    report = {'bag': node.bag.directory, 'message_counts': counts, 'skipped': node.skipped}
    print(json.dumps(report), flush=True)
    if node.opts.report_file:
        try:
            write_json_atomically(node.opts.report_file, report)
        except OSError as e:
            print('recorder: error: could not write report_file %s: %s'
                  % (node.opts.report_file, e), file=sys.stderr, flush=True)


def main(args=None):
    return run_node(RecorderNode, 'recorder', on_exit=_finish, args=args,
                    schemas=((RecorderOptions, None),))


if __name__ == '__main__':
    sys.exit(main())
