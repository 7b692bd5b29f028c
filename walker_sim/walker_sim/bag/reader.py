"""Read rosbag2 bags with MCAP storage without ROS (mcap, mcap-ros2-support, numpy).

``BagReader(path)`` takes a bag directory (``metadata.yaml`` and the ``.mcap`` files it
lists; without ``metadata.yaml``, as a killed recorder leaves it, the ``.mcap`` files in
it, with a warning) or an ``.mcap`` file directly (which may have no summary). A file
that is not MCAP at all (empty, other magic bytes) is a :class:`BagError` at once. It
reads the files front to back with mcap's streaming reader, so a truncated file yields
every message of its complete chunks and then sets :attr:`BagReader.warning`, rather
than failing. Messages are decoded with the ``ros2msg`` schemas stored in the file (no
ROS message packages needed). ``bag info`` reads only each file's summary section
(:func:`read_summary`, through mcap's seeking reader) when every file has one.
"""

import dataclasses
import math
import os
import re
import struct
from typing import Dict, Iterator, List, Optional, Tuple

import yaml

from walker_sim.bag.writer import BagError


@dataclasses.dataclass
class TopicInfo:
    name: str
    type: str
    count: int = 0
    bytes: int = 0
    first_ns: Optional[int] = None
    last_ns: Optional[int] = None


MCAP_MAGIC = b'\x89MCAP0\r\n'
HEADER_OPCODE = 0x01


#: the opcodes the MCAP specification defines (0x01 to 0x0F); 0x10 to 0x7F are reserved for
#: it and 0x80 and above for user records, which a reader skips by the specification. A
#: reserved opcode that is not defined is a damaged record (a chunk's opcode byte hit):
#: its messages would be skipped silently
MCAP_OPCODES = frozenset(range(0x01, 0x10))


def unknown_opcode(op: int) -> bool:
    """A top-level record opcode that no MCAP writer writes: damage, not a user record."""
    return op < 0x80 and op not in MCAP_OPCODES


def _checked_stream_reader(fh):
    """mcap's StreamReader, which skips records of unknown opcode (as the specification
    says), with those opcodes noted in ``.skipped`` [(opcode, length)] so that a damaged
    opcode byte is not a silent loss of its chunk."""
    from mcap.stream_reader import StreamReader

    class Checked(StreamReader):
        def _read_record(self, opcode, length):
            rec = super()._read_record(opcode, length)
            if rec is None and unknown_opcode(opcode):
                self.skipped.append((opcode, length))
            return rec
    r = Checked(fh, validate_crcs=True)
    r.skipped = []
    return r


def summary_counts(path: str) -> Optional[Dict[int, int]]:
    """{channel id: messages} from the file's summary statistics; None without them."""
    summary = summary_of(path)
    if summary is None or summary.statistics is None:
        return None
    return {int(c): int(n) for c, n in summary.statistics.channel_message_counts.items()}


def check_mcap(path: str) -> None:
    """BagError unless the file at least starts like an MCAP file: the magic bytes, then a
    Header record. (Past that, damage is the reader's to find: a truncated file is read
    up to its last complete chunk.)"""
    with open(path, 'rb') as fh:
        head = fh.read(len(MCAP_MAGIC) + 1)
    n = len(MCAP_MAGIC)
    if not head:
        raise BagError('%s is empty (0 bytes), not an MCAP file' % path)
    if len(head) < n and MCAP_MAGIC.startswith(head):
        raise BagError('%s is not an MCAP file: it ends after %d bytes, within the magic'
                       % (path, len(head)))
    if head[:n] != MCAP_MAGIC:
        raise BagError('%s is not an MCAP file: it does not start with the MCAP magic '
                       '(first bytes %s, expected %s)' % (path, head[:n].hex(' '),
                                                          MCAP_MAGIC.hex(' ')))
    if len(head) > n and head[n] != HEADER_OPCODE:
        raise BagError('%s is not a valid MCAP file: the magic is not followed by a header '
                       'record (opcode 0x%02x instead of 0x01)' % (path, head[n]))


def summary_of(path: str):
    """The MCAP summary section of the file (mcap's ``Summary``: schemas, channels,
    statistics, chunk indexes), read from its end with the mcap library; None when there is
    none: a file that does not end with the MCAP magic (a recording that did not finish),
    whose footer says it has no summary, or whose summary does not parse."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    n = len(MCAP_MAGIC)
    with open(path, 'rb') as fh:
        size = fh.seek(0, os.SEEK_END)
        if size < 2 * n + 1:
            return None
        fh.seek(size - n)
        if fh.read(n) != MCAP_MAGIC:
            return None
        fh.seek(0)
        try:
            return make_reader(fh).get_summary()
        except (McapError, OSError, ValueError, struct.error, MemoryError):
            return None
        except Exception:       # the library's own errors on damaged bytes (a decompressor's)
            return None


def read_summary(path: str) -> Optional[dict]:
    """What ``bag info`` needs from the file's summary (:func:`summary_of`), without
    touching the data: {'message_count', 'start_ns', 'end_ns', 'chunk_count', 'topics':
    {topic: {'type', 'count'}}}; None when the file has no summary or no statistics."""
    summary = summary_of(path)
    if summary is None or summary.statistics is None:
        return None
    st = summary.statistics
    topics = {}
    for cid, c in summary.channels.items():
        sch = summary.schemas.get(c.schema_id)
        t = topics.setdefault(c.topic, {'type': sch.name if sch else '?', 'count': 0})
        t['count'] += int(st.channel_message_counts.get(cid, 0))
    count = st.message_count
    return {'message_count': int(count),
            'start_ns': int(st.message_start_time) if count else None,
            'end_ns': int(st.message_end_time) if count else None,
            'chunk_count': int(st.chunk_count), 'topics': topics}


def _file_order(name: str):
    """rosbag2 names the files of a bag <name>_0.mcap, <name>_1.mcap, ...: numeric order."""
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', name)]


class BagReader:
    """See the module docstring.

    :attr:`warning` says what was not read cleanly (empty when all was): a damaged or
    truncated file (also in :attr:`truncated`), or a folder without ``metadata.yaml``.
    """

    def __init__(self, path: str):
        path = os.path.abspath(path)
        if not os.path.exists(path):
            raise BagError('%s does not exist' % path)
        self.metadata = None
        self.notes: List[str] = []      # about the bag as a whole (no metadata.yaml)
        self.damage: List[str] = []     # per file, from the last read
        if os.path.isdir(path):
            meta = os.path.join(path, 'metadata.yaml')
            if not os.path.isfile(meta):
                mcaps = sorted((f for f in os.listdir(path) if f.endswith('.mcap')
                                and os.path.isfile(os.path.join(path, f))), key=_file_order)
                if not mcaps:
                    raise BagError('%s is not a rosbag2 bag: it has no metadata.yaml and no '
                                   '.mcap file' % path)
                self.files = [os.path.join(path, f) for f in mcaps]
                self.notes.append(
                    '%s has no metadata.yaml (a recording that did not finish, e.g. a killed '
                    'recorder); reading %s' % (path, ', '.join(mcaps)))
            else:
                self.metadata = self._read_metadata(meta)
                self.files = [os.path.join(path, f)
                              for f in self.metadata['relative_file_paths']]
                for f in self.files:
                    if not os.path.isfile(f):
                        raise BagError('%s lists %s, which does not exist' % (meta, f))
        elif path.endswith('.mcap'):
            self.files = [path]
        else:
            raise BagError('%s is neither a bag directory nor an .mcap file' % path)
        for f in self.files:
            check_mcap(f)
        self.path = path
        self.topics: Dict[str, TopicInfo] = {}

    @staticmethod
    def _read_metadata(meta: str) -> dict:
        try:
            with open(meta) as fh:
                doc = yaml.safe_load(fh)
            info = doc['rosbag2_bagfile_information']
            files = info['relative_file_paths']
            if not isinstance(files, list) or not files:
                raise TypeError('relative_file_paths is not a list of files')
        except (yaml.YAMLError, KeyError, TypeError, RecursionError) as e:
            raise BagError('%s is not a rosbag2 metadata file: %s: %s'
                           % (meta, type(e).__name__, e))
        if info.get('storage_identifier') != 'mcap':
            raise BagError('%s: storage %r; only mcap bags are supported'
                           % (meta, info.get('storage_identifier')))
        return info

    @property
    def warning(self) -> str:
        return '; '.join(self.notes + self.damage)

    @property
    def truncated(self) -> bool:
        """The last read stopped early in some file (truncated or damaged)."""
        return bool(self.damage)

    def listed_topics(self) -> Optional[Dict[str, int]]:
        """{topic: message count} from metadata.yaml without reading the files, or None
        when the bag has no metadata.yaml."""
        if self.metadata is None:
            return None
        out = {}
        for t in self.metadata.get('topics_with_message_count') or []:
            try:
                out[t['topic_metadata']['name']] = int(t.get('message_count', 0))
            except (KeyError, TypeError, ValueError):
                continue
        return out

    def raw(self, topics: Optional[List[str]] = None
            ) -> Iterator[Tuple[str, int, int, bytes]]:
        """(topic, log_time_ns, publish_time_ns, cdr bytes) in file order."""
        from mcap.exceptions import EndOfFile
        from mcap.records import Channel, Message, Schema
        want = set(topics) if topics else None
        self._schemas, self._channels = {}, {}
        self.topics = {}
        self.damage = []
        for path in self.files:
            read = {}                   # messages read per channel id, for the summary
            with open(path, 'rb') as fh:
                stream = _checked_stream_reader(fh)
                try:
                    for rec in stream.records:
                        if isinstance(rec, Schema):
                            self._schemas[rec.id] = rec
                        elif isinstance(rec, Channel):
                            self._channels[rec.id] = rec
                            sch = self._schemas.get(rec.schema_id)
                            self.topics.setdefault(rec.topic, TopicInfo(
                                rec.topic, sch.name if sch else '?'))
                        elif isinstance(rec, Message):
                            ch = self._channels[rec.channel_id]
                            ti = self.topics[ch.topic]
                            ti.count += 1
                            ti.bytes += len(rec.data)
                            if ti.first_ns is None:
                                ti.first_ns = rec.log_time
                            ti.last_ns = rec.log_time
                            read[rec.channel_id] = read.get(rec.channel_id, 0) + 1
                            if want is None or ch.topic in want:
                                self.last_channel = rec.channel_id
                                yield ch.topic, rec.log_time, rec.publish_time, rec.data
                except Exception as e:      # the mcap library's errors on damaged bytes,
                    # its decompressors' (ZstdError) and a length it cannot allocate among them
                    if isinstance(e, KeyError):
                        what = 'a message on an unknown channel %s' % e
                    elif isinstance(e, (EOFError, EndOfFile)) or not str(e):
                        what = 'it ends inside a record'
                    else:
                        what = '%s: %s' % (type(e).__name__, e)
                    self.damage.append('%s is truncated or damaged (%s); read the messages '
                                       'of its complete chunks only'
                                       % (os.path.basename(path), what))
                else:
                    self._check_complete(path, stream.skipped, read)

    def _check_complete(self, path, skipped, read) -> None:
        """A file read to its end without an error can still have lost messages: a record
        of an opcode no writer writes was skipped, or fewer messages were read than its
        summary counts. Either is damage, said."""
        name = os.path.basename(path)
        for op, length in skipped[:1]:
            self.damage.append('%s is damaged (a record of unknown opcode 0x%02x, %d bytes, '
                               'was skipped: its messages, if it held any, are not read)'
                               % (name, op, length))
        want = summary_counts(path)
        if want is None:
            return
        short = {c: n - read.get(c, 0) for c, n in want.items() if read.get(c, 0) < n}
        if short:
            lost = sum(short.values())
            self.damage.append('%s is damaged: its summary counts %d messages, %d of them '
                               'were not found' % (name, sum(want.values()), lost))

    def messages(self, topics: Optional[List[str]] = None):
        """(topic, log_time_ns, publish_time_ns, decoded message) in file order."""
        from mcap_ros2.decoder import DecoderFactory
        factory = DecoderFactory()
        decoders = {}
        for topic, log_ns, pub_ns, data in self.raw(topics):
            cid = self.last_channel
            dec = decoders.get(cid)
            if dec is None:
                ch = self._channels[cid]
                sch = self._schemas.get(ch.schema_id)
                try:
                    dec = factory.decoder_for(ch.message_encoding, sch) if sch else None
                except Exception as e:      # a schema text that does not parse
                    raise BagError('%s: its schema does not parse: %s: %s'
                                   % (topic, type(e).__name__, e))
                if dec is None:
                    raise BagError('no decoder for %s (message encoding %r, schema %s)'
                                   % (topic, ch.message_encoding,
                                      sch.encoding if sch else 'missing'))
                decoders[cid] = dec
            try:
                msg = dec(data)
            except Exception as e:     # a message its schema cannot decode
                raise BagError('%s: a message at log time %d does not decode with its '
                               'schema: %s: %s' % (topic, log_ns, type(e).__name__, e))
            yield topic, log_ns, pub_ns, msg

    def scan(self) -> Dict[str, TopicInfo]:
        """Read everything once (counts, sizes, times per topic)."""
        for _ in self.raw(['\0none']):
            pass
        return self.topics

    def info(self, scan: bool = False) -> dict:
        """Files, size, duration, start and end, and per topic type, count, rate and size.

        From each file's MCAP summary (statistics and channels, read from the end of the
        file: milliseconds for any size) when every file has one, else, or with ``scan``,
        by reading every record (:meth:`scan`; a recorder that was killed leaves no
        summary). Per-topic sizes are known only from a scan (``bytes`` None otherwise);
        ``source`` says which it was."""
        if not scan:
            out = self._info_from_summary()
            if out is not None:
                return out
        topics = self.scan()
        firsts = [t.first_ns for t in topics.values() if t.first_ns is not None]
        lasts = [t.last_ns for t in topics.values() if t.last_ns is not None]
        start, end = (min(firsts), max(lasts)) if firsts else (None, None)
        dur = (end - start) * 1e-9 if firsts else 0.0
        out = {'path': self.path, 'files': self.files,
               'file_bytes': sum(os.path.getsize(f) for f in self.files),
               'storage': 'mcap', 'duration': dur, 'start_ns': start, 'end_ns': end,
               'message_count': sum(t.count for t in topics.values()),
               'truncated': self.truncated, 'warning': self.warning, 'source': 'scan',
               'topics': []}
        for t in sorted(topics.values(), key=lambda t: t.name):
            out['topics'].append({'name': t.name, 'type': t.type, 'count': t.count,
                                  'rate': t.count / dur if dur > 0 else math.nan,
                                  'bytes': t.bytes})
        return out

    def _info_from_summary(self) -> Optional[dict]:
        sums = [read_summary(f) for f in self.files]
        if any(x is None for x in sums):
            return None
        self.damage = []
        topics: Dict[str, dict] = {}
        for x in sums:
            for name, t in x['topics'].items():
                topics.setdefault(name, {'type': t['type'], 'count': 0})['count'] += t['count']
        firsts = [x['start_ns'] for x in sums if x['start_ns'] is not None]
        lasts = [x['end_ns'] for x in sums if x['end_ns'] is not None]
        start, end = (min(firsts), max(lasts)) if firsts else (None, None)
        dur = (end - start) * 1e-9 if firsts else 0.0
        self.topics = {n: TopicInfo(n, t['type'], t['count']) for n, t in topics.items()}
        out = {'path': self.path, 'files': self.files,
               'file_bytes': sum(os.path.getsize(f) for f in self.files),
               'storage': 'mcap', 'duration': dur, 'start_ns': start, 'end_ns': end,
               'message_count': sum(x['message_count'] for x in sums),
               'truncated': False, 'warning': self.warning, 'source': 'summary',
               'topics': []}
        for name in sorted(topics):
            t = topics[name]
            out['topics'].append({'name': name, 'type': t['type'], 'count': t['count'],
                                  'rate': t['count'] / dur if dur > 0 else math.nan,
                                  'bytes': None})
        return out


def flatten(msg, prefix='') -> Dict[str, object]:
    """A decoded message as {dotted.field[i]: value}, primitives only."""
    out = {}
    slots = getattr(msg, '__slots__', None)
    fields = slots if slots else list(vars(msg).keys()) if hasattr(msg, '__dict__') else None
    if fields is None:
        out[prefix] = msg
        return out
    for f in fields:
        if f.startswith('_'):
            continue
        v = getattr(msg, f)
        key = '%s.%s' % (prefix, f) if prefix else f
        if isinstance(v, (list, tuple)) or (hasattr(v, 'shape') and hasattr(v, 'tolist')):
            seq = v.tolist() if hasattr(v, 'tolist') else v
            for i, item in enumerate(seq):
                if hasattr(item, '__slots__') or hasattr(item, '__dict__'):
                    out.update(flatten(item, '%s[%d]' % (key, i)))
                else:
                    out['%s[%d]' % (key, i)] = item
        elif isinstance(v, (bytes, bytearray)):
            out[key] = v.hex()
        elif hasattr(v, '__slots__') or hasattr(v, '__dict__'):
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out
