"""A rosbag2 (Jazzy, metadata version 9) bag with MCAP storage, written without ROS.

``BagWriter(dir)`` creates ``dir/`` with ``<name>_0.mcap`` (profile ``ros2``; schemas
``ros2msg`` with the full concatenated definitions; channels ``cdr`` with their offered
QoS in the metadata, as rosbag2's MCAP plugin writes them) and, on :meth:`close`,
``metadata.yaml`` plus the same YAML in an MCAP metadata record named ``rosbag2``.
Messages go into chunks that are written out when full and at least every
``flush_period`` seconds (:meth:`maybe_flush`), so a killed recorder leaves every chunk
written so far readable; only :meth:`close` writes the summary and ``metadata.yaml``.
"""

import dataclasses
import os
import time
from typing import Dict, List

import yaml

from cpgwalk_common.codec import msgdef

INFINITE = {'sec': 9223372036, 'nsec': 854775807}   # rmw's RMW_DURATION_INFINITE
COMPRESSIONS = ('none', 'zstd', 'lz4')


def qos_dict(history='keep_last', depth=10, reliability='reliable', durability='volatile',
             deadline=None, lifespan=None, liveliness='automatic', lease=None) -> dict:
    """One offered-QoS entry as rosbag2 v9 writes it (string enums)."""
    return {'history': history, 'depth': int(depth), 'reliability': reliability,
            'durability': durability, 'deadline': dict(deadline or INFINITE),
            'lifespan': dict(lifespan or INFINITE), 'liveliness': liveliness,
            'liveliness_lease_duration': dict(lease or INFINITE),
            'avoid_ros_namespace_conventions': False}


@dataclasses.dataclass
class TopicStats:
    name: str
    type: str
    qos: List[dict]
    channel_id: int
    count: int = 0
    bytes: int = 0


class BagError(Exception):
    """A bag cannot be written or read; the message says why."""


class BagWriter:
    """See the module docstring."""

    def __init__(self, directory: str, compression: str = 'zstd', chunk_size: int = 1 << 20,
                 flush_period: float = 1.0):
        from mcap.writer import CompressionType, Writer
        if compression not in COMPRESSIONS:
            raise BagError('compression %r; allowed: %s' % (compression, ', '.join(COMPRESSIONS)))
        directory = os.path.abspath(directory)
        if os.path.exists(directory) and (not os.path.isdir(directory) or
                                          os.listdir(directory)):
            raise BagError('%s already exists and is not an empty directory; a bag needs a '
                           'new one' % directory)
        os.makedirs(directory, exist_ok=True)
        self.directory = directory
        self.file_name = '%s_0.mcap' % os.path.basename(directory.rstrip('/'))
        self.path = os.path.join(directory, self.file_name)
        self._fh = open(self.path, 'wb')
        ctype = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                 'lz4': CompressionType.LZ4}[compression]
        self._w = Writer(self._fh, chunk_size=chunk_size, compression=ctype)
        self._w.start(profile='ros2', library='cpgwalk-recorder (mcap-python)')
        self.topics: Dict[str, TopicStats] = {}
        self._schemas: Dict[str, int] = {}
        self.first_ns = None
        self.last_ns = None
        self.flush_period = flush_period
        self._last_flush = time.monotonic()
        self.closed = False

    def add_topic(self, name: str, type_name: str, qos: List[dict]) -> int:
        """Register a topic (type like 'sensor_msgs/msg/JointState'); returns its channel."""
        if name in self.topics:
            return self.topics[name].channel_id
        sid = self._schemas.get(type_name)
        if sid is None:
            text = msgdef.definition(type_name)
            sid = self._w.register_schema(name=type_name, encoding='ros2msg',
                                          data=text.encode())
            self._schemas[type_name] = sid
        meta = {'offered_qos_profiles': yaml.safe_dump(qos, sort_keys=False),
                'topic_type_hash': ''}
        cid = self._w.register_channel(topic=name, message_encoding='cdr', schema_id=sid,
                                       metadata=meta)
        self.topics[name] = TopicStats(name, type_name, qos, cid)
        return cid

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        st = self.topics[topic]
        self._w.add_message(channel_id=st.channel_id, log_time=log_time_ns, data=data,
                            publish_time=publish_time_ns, sequence=st.count)
        st.count += 1
        st.bytes += len(data)
        if self.first_ns is None or log_time_ns < self.first_ns:
            self.first_ns = log_time_ns
        if self.last_ns is None or log_time_ns > self.last_ns:
            self.last_ns = log_time_ns

    def maybe_flush(self) -> None:
        """Write the open chunk out if ``flush_period`` has passed since the last time."""
        if time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def flush(self) -> None:
        self._w.flush()
        self._last_flush = time.monotonic()

    def metadata(self) -> dict:
        start = self.first_ns or 0
        dur = (self.last_ns - start) if self.last_ns is not None else 0
        total = sum(t.count for t in self.topics.values())
        return {'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': int(dur)},
            'starting_time': {'nanoseconds_since_epoch': int(start)},
            'message_count': int(total),
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': ''},
                 'message_count': int(t.count)} for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{'path': self.file_name,
                       'starting_time': {'nanoseconds_since_epoch': int(start)},
                       'duration': {'nanoseconds': int(dur)},
                       'message_count': int(total)}],
            'custom_data': None,
            'ros_distro': 'jazzy'}}

    def close(self) -> dict:
        """Finish the MCAP file (summary, footer) and write metadata.yaml; idempotent."""
        if self.closed:
            return self.metadata()
        meta = self.metadata()
        text = yaml.safe_dump(meta, sort_keys=False)
        self._w.add_metadata('rosbag2', {'serialized_metadata': text})
        self._w.finish()
        self._fh.close()
        tmp = os.path.join(self.directory, 'metadata.yaml.tmp')
        with open(tmp, 'w') as fh:
            fh.write(text)
        os.replace(tmp, os.path.join(self.directory, 'metadata.yaml'))
        self.closed = True
        return meta
