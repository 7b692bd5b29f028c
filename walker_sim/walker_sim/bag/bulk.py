"""Read the messages of chosen topics of an MCAP bag in bulk: numpy over the raw CDR.

The per-message path (:meth:`BagReader.messages`) builds a Python object per record and
per decoded message: about 10 us each, so 3 million messages of a 10-minute bag take half a
minute. Here the file is walked record by record only at the top level (a few thousand
chunks), in file order:

* each chunk's ``MessageIndex`` records (written right after it, so a killed recorder's
  file has them too) give, per channel, the offset of every message inside the chunk as
  one numpy array; a chunk holding no wanted channel is not decompressed at all;
* the messages of a wanted channel are gathered as rows of one ``uint8`` array per chunk,
  checked against the topic's fixed CDR layout (:func:`cpgwalk_common.codec.cdr.layout_of`,
  computed from the schema stored in the bag and the first message) and decoded as numpy
  columns (:mod:`walker_sim.bag.columns`).

Why the data section's records are located here and not by the mcap library: the library
parses every record of a chunk, and every entry of a message index, into a Python object
(several microseconds each), which is what the numpy gather avoids. ``scripts/bench_mcap.py
BAG`` reads the same topics both ways, checks the tables are equal and prints the ratio: on
a 10-minute bag of the paper's run (3.2 million messages, 239 MB) reading /walker/state took
4.1 s of CPU here and 42.7 s through ``mcap.reader.make_reader(...).iter_messages``
(10.4x; /joint_states 2.9 s against 39.9 s). What is not per message is the library's: the
summary (:func:`walker_sim.bag.reader.summary_of`), the Schema and Channel records, and
chunk decompression with its CRC check; only the framing (opcode, length) of the
top-level records and of the records inside a chunk, a chunk's message indexes and the
heads of its Message records are read here.

A topic whose messages do not all share one layout (a MarkerArray, diagnostics, or a
layout that changes mid-bag) is decoded message by message with its schema instead, so
the result is always the per-message one (``tests/test_bag_bulk.py`` checks both against
each other and against rclpy's deserialization). A chunk without its message index (the
last one of a killed recorder can lose it) is walked record by record. A file that ends
inside a record, or a chunk whose CRC does not match, ends the reading of that file with a
note in :attr:`BulkReader.damage`, as the per-message reader does.
"""

import dataclasses
import io
import os
import struct
from typing import Dict, Iterable, List, Optional, Tuple

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.stream_reader import CRCValidationError
import numpy as np

from cpgwalk_common.codec import cdr
from walker_sim.bag import columns
from walker_sim.bag.reader import (MCAP_MAGIC, TopicInfo, check_mcap, flatten, summary_of,
                                   unknown_opcode)
from walker_sim.bag.writer import BagError

# the opcodes the walk looks at, as plain ints (compared per record)
OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END = (
    int(op) for op in (Opcode.FOOTER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE,
                       Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.DATA_END))
#: bytes of a Message record before its data: opcode, length, channel, sequence, 2 times
MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8


def _definition_record(op, body):
    """The Schema or Channel record (mcap's record classes) whose body is ``body``."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema
    return (Schema if op == OP_SCHEMA else Channel).read(ReadDataStream(io.BytesIO(body)))


@dataclasses.dataclass
class Table:
    """The messages of one topic as columns, in file order.

    ``columns`` maps each field, named and ordered as :func:`reader.flatten` names them,
    to its values (numpy arrays for the fixed-layout path; lists, with None where a
    message lacks the field, for the per-message path). ``log_time`` and
    ``publish_time`` are int64 arrays [ns]. ``bulk`` says which path decoded it.
    """
    topic: str
    type: str
    log_time: np.ndarray
    publish_time: np.ndarray
    columns: Dict[str, object]
    bulk: bool

    def __len__(self):
        return len(self.log_time)

    def rows(self, names) -> Iterable[tuple]:
        """The given columns row by row, as Python values."""
        cols = [self.columns[n] for n in names]
        cols = [c.tolist() if hasattr(c, 'tolist') else c for c in cols]
        return zip(*cols)


class _TopicAcc:
    """What one wanted topic collects over the chunks."""

    def __init__(self, channel, schema, fields, each=False):
        # channel, schema: mcap's Channel and Schema records (schema None when missing)
        self.channel = channel
        self.schema = schema
        self.fields = fields
        self.layout: Optional[cdr.Layout] = None
        self.plan = None
        self.fixed = schema is not None and schema.encoding == 'ros2msg' and \
            channel.message_encoding == 'cdr' and not each
        self.why = '' if self.fixed else 'decoded message by message'
        self.lost = False          # stopped being fixed after some chunks: read again
        self.parts: Dict[str, List[np.ndarray]] = {}
        self.log: List[np.ndarray] = []
        self.pub: List[np.ndarray] = []
        self.raw: List[Tuple[int, int, bytes]] = []      # for the per-message path

    def add(self, buf: np.ndarray, offs: np.ndarray, rec_lens, log, pub):
        """The messages at record offsets ``offs`` (in file order) of the chunk ``buf``,
        with their record lengths and log and publish times [ns]."""
        lens = rec_lens - (MESSAGE_HEAD - 9)
        start = offs + MESSAGE_HEAD
        if len(lens) and (lens.min() < 0 or (start + lens).max() > len(buf)):
            raise _Damaged('a message record runs past its chunk')
        if self.lost:
            return
        was_fixed = self.fixed
        if self.fixed:
            if self.layout is None:
                first = bytes(buf[start[0]:start[0] + lens[0]])
                try:
                    self.layout = cdr.layout_of(self.schema.name, self.schema.data.decode(),
                                                first)
                except (cdr.CdrError, UnicodeDecodeError) as e:   # NotFixed among them
                    self.fixed, self.why = False, str(e)
            if self.fixed:
                L = self.layout.length
                if not (lens == L).all():
                    self.fixed, self.why = False, 'messages of different lengths'
                else:
                    if self.plan is None:
                        self.plan = columns.plan(self.layout, self.fields)
                    sub = buf[start[:, None] + self.plan[0]]
                    ok, cols = columns.decode(self.layout, sub, self.plan)
                    if not ok.all():
                        self.fixed, self.why = False, 'messages of different layouts'
                    else:
                        for k, v in cols.items():
                            self.parts.setdefault(k, []).append(v)
        if was_fixed and not self.fixed and self.log:
            self.lost = True       # the earlier chunks' bytes were not kept
            return
        if not self.fixed:
            self.raw.extend((int(a), int(b), buf[s:s + n].tobytes())
                            for a, b, s, n in zip(log.tolist(), pub.tolist(),
                                                  start.tolist(), lens.tolist()))
        self.log.append(log)
        self.pub.append(pub)

    def table(self) -> Table:
        log = np.concatenate(self.log) if self.log else np.zeros(0, np.int64)
        pub = np.concatenate(self.pub) if self.pub else np.zeros(0, np.int64)
        name = self.schema.name if self.schema else '?'
        if self.fixed and self.layout is not None:
            cols = {}
            n = len(log)
            consts = self.layout.string_values()
            for key in self.layout.order:
                if self.fields is not None and key not in self.fields:
                    continue
                if key in consts:
                    cols[key] = np.full(n, consts[key], dtype=object)
                else:
                    cols[key] = np.concatenate(self.parts[key])
            return Table(self.channel.topic, name, log, pub, cols, True)
        return _decode_each(self.channel, self.schema, self.raw, self.fields)


def _decode_each(channel, schema, raw, fields) -> Table:
    """The per-message path: each message decoded with its schema and flattened."""
    from mcap_ros2.decoder import DecoderFactory
    if schema is None:
        raise BagError('%s: no schema to decode its messages with' % channel.topic)
    try:
        dec = DecoderFactory().decoder_for(channel.message_encoding, schema)
    except Exception as e:      # the schema's text does not parse (a damaged summary)
        raise BagError('%s: its schema %s does not parse: %s: %s'
                       % (channel.topic, schema.name, type(e).__name__, e))
    if dec is None:
        raise BagError('no decoder for %s (message encoding %r, schema %s)'
                       % (channel.topic, channel.message_encoding, schema.encoding))
    rows = []
    for log_ns, _, data in raw:
        try:
            rows.append(flatten(dec(data)))
        except Exception as e:
            raise BagError('%s: a message at log time %d does not decode with its schema: '
                           '%s: %s' % (channel.topic, log_ns, type(e).__name__, e))
    keys = []
    seen = set()
    for row in rows:
        for k in row:
            if k not in seen:
                seen.add(k)
                keys.append(k)
    if fields is not None:
        keys = [k for k in keys if k in fields]
    cols = {k: [row.get(k) for row in rows] for k in keys}
    return Table(channel.topic, schema.name,
                 np.array([r[0] for r in raw], dtype=np.int64),
                 np.array([r[1] for r in raw], dtype=np.int64), cols, False)


def _heads(buf: np.ndarray, offs: np.ndarray):
    """(record length, channel id, log time, publish time) of the Message records at
    ``offs`` in ``buf``, as int64 arrays."""
    head = buf[offs[:, None] + np.arange(MESSAGE_HEAD)]
    rec_lens = head[:, 1:9].copy().view('<u8')[:, 0].astype(np.int64)
    cids = head[:, 9:11].copy().view('<u2')[:, 0].astype(np.int64)
    log = head[:, 15:23].copy().view('<u8')[:, 0].astype(np.int64)
    pub = head[:, 23:31].copy().view('<u8')[:, 0].astype(np.int64)
    return rec_lens, cids, log, pub


def _check_offsets(offs: np.ndarray, size: int) -> None:
    """_Damaged unless every message offset of an index (uint64 in the file, int64
    here: a huge one is negative) leaves room for a Message record's head in the chunk."""
    if len(offs) and (offs.min() < 0 or offs.max() + MESSAGE_HEAD > size):
        raise _Damaged('a message index points outside its chunk')


def _tiled(buf, index, size) -> bool:
    """Whether the indexed records, end to end, are the whole chunk (no gap that could
    hold a message the index lost; a chunk with Schema or Channel records has gaps)."""
    offs = np.sort(np.concatenate([a[:, 1] for a in index.values()]).astype(np.int64))
    if not len(offs) or offs[0] != 0 or offs.min() < 0 or offs.max() + MESSAGE_HEAD > size:
        return False
    ends = offs + 9 + buf[offs[:, None] + np.arange(1, 9)].copy().view('<u8')[:, 0].astype(
        np.int64)
    return bool((ends[:-1] == offs[1:]).all() and ends[-1] == size)


def _check_index(buf, offs, cids, log, want_cids, want_log) -> None:
    """_Damaged unless the records a message index points at are Message records of
    its channel with its log times: a damaged entry that pointed at another message
    would give that message's values in its place (found by tests/test_fuzz_inputs.py)."""
    if len(offs) and not ((buf[offs] == OP_MESSAGE).all() and (cids == want_cids).all()
                          and (log == want_log.astype(np.int64)).all()):
        raise _Damaged('a message index does not match the records of its chunk')


class BulkReader:
    """The topics of the bag files ``files`` (see the module docstring).

    After :meth:`read`, :attr:`topics` holds every topic's count, first and last log time
    (from the message indexes: all topics, not only those read), :attr:`damage` what
    could not be read, and :attr:`chunks` / :attr:`chunks_decompressed` how many there
    were and how many had a wanted topic.
    """

    def __init__(self, files: List[str], validate_crcs: bool = True):
        for f in files:
            check_mcap(f)
        self.files = files
        self.validate_crcs = validate_crcs
        self.topics: Dict[str, TopicInfo] = {}
        self.damage: List[str] = []

    def read(self, topics: List[str], fields: Optional[Dict[str, Iterable[str]]] = None
             ) -> Dict[str, Table]:
        """{topic: Table} for the wanted topics present in the bag (``fields``: per topic,
        the only columns wanted)."""
        self.schemas: Dict[int, object] = {}        # mcap Schema records by id
        self.channels: Dict[int, object] = {}       # mcap Channel records by id
        self.topics, self.damage = {}, []
        self.chunks = self.chunks_decompressed = 0
        want = set(topics)
        fields = {k: set(v) for k, v in (fields or {}).items()}
        acc: Dict[str, _TopicAcc] = {}
        for path in self.files:
            self._read_file(path, want, fields, acc)
        lost = [t for t, a in acc.items() if a.lost]
        if lost:
            # a layout that changed mid-bag: those topics again, message by message
            again = {t: _TopicAcc(acc[t].channel, acc[t].schema, fields.get(t), each=True)
                     for t in lost}
            topics, damage = self.topics, self.damage
            self.topics, self.damage = {}, []
            for path in self.files:
                self._read_file(path, set(lost), fields, again)
            self.topics, self.damage = topics, damage
            acc.update(again)
        return {topic: a.table() for topic, a in acc.items()}

    def _acc_for(self, cid, want, fields, acc) -> Optional[_TopicAcc]:
        ch = self.channels.get(cid)
        if ch is None:
            return None
        sch = self.schemas.get(ch.schema_id)
        self.topics.setdefault(ch.topic, TopicInfo(ch.topic, sch.name if sch else '?'))
        if ch.topic not in want:
            return None
        a = acc.get(ch.topic)
        if a is None:
            a = acc[ch.topic] = _TopicAcc(ch, sch, fields.get(ch.topic))
        return a

    def _read_file(self, path, want, fields, acc):
        with open(path, 'rb') as fh:
            data = memoryview(fh.read())
        self.summary_channels = self._summary_channels(path)
        self._walk(path, data, want, fields, acc)

    def _summary_channels(self, path) -> bool:
        """Schemas and channels from the file's summary section (read with the mcap
        library), when it has one that lists channels."""
        summary = summary_of(path)
        if summary is None or not summary.channels:
            return False
        self.schemas.update(summary.schemas)
        self.channels.update(summary.channels)
        return True

    def _definition(self, op, buf, body, ln):
        """A Schema or Channel record (body at ``body``, ``ln`` bytes) of ``buf`` noted."""
        try:
            rec = _definition_record(op, bytes(buf[body:body + ln]))
        except (McapError, struct.error, ValueError) as e:
            raise _Damaged('a %s record does not parse (%s)'
                           % ('schema' if op == OP_SCHEMA else 'channel', e)) from None
        (self.schemas if op == OP_SCHEMA else self.channels)[rec.id] = rec

    def _walk(self, path, buf, want, fields, acc):
        """The top-level records in file order: definitions at once, then the chunks
        (decompressed two at a time in threads, processed in order) and loose messages."""
        damage = []
        items = self._top_level(buf, damage)
        try:
            for item in self._decompressing(items, want):
                if item[0] == 'msg':
                    self._loose_message(buf, item[1], want, fields, acc)
                else:
                    self._chunk(item[1:], want, fields, acc)
        except _Damaged as e:
            damage = [str(e)]
        for what in damage[:1]:
            self.damage.append('%s is truncated or damaged (%s); read the messages of its '
                               'complete chunks only' % (os.path.basename(path), what))

    def _top_level(self, buf, damage) -> list:
        n = len(buf)
        pos = len(MCAP_MAGIC)
        items = []
        while True:
            if pos + 9 > n:
                damage.append('it ends inside a record' if pos != n else
                              'it ends without a footer')
                return items
            op = buf[pos]
            ln = struct.unpack_from('<Q', buf, pos + 1)[0]
            body = pos + 9
            if body + ln > n:
                damage.append('it ends inside a record')
                return items
            if op == OP_MESSAGE_INDEX and items and items[-1][0] == 'chunk':
                cid = struct.unpack_from('<H', buf, body)[0]
                cnt = struct.unpack_from('<I', buf, body + 2)[0] // 16
                if 6 + 16 * cnt > ln:
                    damage.append('a message index is longer than its record')
                    return items
                items[-1][2][cid] = np.frombuffer(buf, '<u8', 2 * cnt, body + 6) \
                    .reshape(cnt, 2)
            elif op == OP_CHUNK:
                items.append(('chunk', buf[body:body + ln], {}))
            elif op in (OP_SCHEMA, OP_CHANNEL):
                try:
                    self._definition(op, buf, body, ln)
                except _Damaged as e:
                    damage.append(str(e))
                    return items
            elif op == OP_MESSAGE:           # a message outside any chunk
                items.append(('msg', pos))
            elif op in (OP_DATA_END, OP_FOOTER):
                return items
            elif unknown_opcode(op):         # a damaged opcode byte: its record is lost
                damage.append('a record of unknown opcode 0x%02x at byte %d, %d bytes, was '
                              'skipped' % (op, pos, ln))
            pos = body + ln

    def _needed(self, index, want) -> bool:
        # Without the summary's channel list, every chunk is opened: a Channel record can
        # sit in a chunk whose messages are all on other channels.
        return not self.summary_channels or not index or any(
            c not in self.channels or self.channels[c].topic in want for c in index)

    def _decompressing(self, items, want, window=4):
        """The items in order, each needed chunk with its decompressed records appended;
        zstd and zlib release the GIL, so two threads decompress while one decodes."""
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(max_workers=2) as pool:
            futures = {}
            todo = [i for i, it in enumerate(items)
                    if it[0] == 'chunk' and self._needed(it[2], want)]
            nxt = 0
            for i, it in enumerate(items):
                while nxt < len(todo) and todo[nxt] < i + window:
                    futures[todo[nxt]] = pool.submit(self._decompress, items[todo[nxt]][1])
                    nxt += 1
                fut = futures.pop(i, None)
                if fut is None:
                    yield it
                else:
                    yield it + (fut.result(),)

    def _loose_message(self, buf, pos, want, fields, acc):
        cid = struct.unpack_from('<H', buf, pos + 9)[0]
        self._count(cid, np.array([struct.unpack_from('<Q', buf, pos + 15)[0]]))
        a = self._acc_for(cid, want, fields, acc)
        if a is not None:
            ln = struct.unpack_from('<Q', buf, pos + 1)[0]
            rec = np.frombuffer(buf, np.uint8, 9 + ln, pos)
            head = _heads(rec, np.array([0]))
            a.add(rec, np.array([0]), *head[:1], *head[2:])

    def _count(self, cid, log_times):
        ch = self.channels.get(cid)
        if ch is None:
            return
        sch = self.schemas.get(ch.schema_id)
        ti = self.topics.setdefault(ch.topic, TopicInfo(ch.topic, sch.name if sch else '?'))
        if len(log_times):
            ti.count += len(log_times)
            first, last = int(log_times[0]), int(log_times[-1])
            ti.first_ns = first if ti.first_ns is None else ti.first_ns
            ti.last_ns = last

    def _chunk(self, pending, want, fields, acc):
        """One chunk: ``pending`` is (chunk record body, {channel: message index}) or,
        from :meth:`_decompressing`, the same with the decompressed records appended."""
        body, index = pending[:2]
        self.chunks += 1
        if len(pending) == 2 and not self._needed(index, want):
            for cid, arr in index.items():
                self._count(cid, arr[np.argsort(arr[:, 1], kind='stable'), 0])
            return
        data = pending[2] if len(pending) > 2 else self._decompress(body)
        self.chunks_decompressed += 1
        buf = np.frombuffer(data, np.uint8)
        if index and self.summary_channels and all(c in self.channels for c in index) \
                and _tiled(buf, index, len(data)):
            # every channel is known and the index accounts for every byte of the chunk:
            # only the wanted channels' records are looked at (else, below, the gaps are
            # parsed: a damaged index that lost entries would lose messages silently)
            for cid, arr in index.items():
                if len(arr) > 1 and not (np.diff(arr[:, 1].astype(np.int64)) > 0).all():
                    arr = arr[np.argsort(arr[:, 1], kind='stable')]
                self._count(cid, arr[:, 0])
                ch = self.channels.get(cid)
                if ch is None or ch.topic not in want or not len(arr):
                    continue
                offs = arr[:, 1].astype(np.int64)
                _check_offsets(offs, len(data))
                rec_lens, cids, log, pub = _heads(buf, offs)
                _check_index(buf, offs, cids, log, np.full(len(offs), cid), arr[:, 0])
                self._acc_for(cid, want, fields, acc).add(buf, offs, rec_lens, log, pub)
            return
        if index:
            pairs = np.concatenate(list(index.values()))           # (log time, offset)
            owner = np.concatenate([np.full(len(a), c) for c, a in index.items()])
            order = np.argsort(pairs[:, 1], kind='stable')
            offs = pairs[order, 1].astype(np.int64)
            _check_offsets(offs, len(data))
            rec_lens, cids, log, pub = _heads(buf, offs)
            _check_index(buf, offs, cids, log, owner[order], pairs[order, 0])
            if self._other_records(data, offs, rec_lens):
                index = {}
        if not index:                  # no index, or one that misses messages
            index = self._walk_chunk(data)
            offs = np.sort(np.concatenate([a[:, 1] for a in index.values()]).astype(np.int64)
                           if index else np.zeros(0, np.int64))
            rec_lens, cids, log, pub = _heads(buf, offs)
        for cid in np.unique(cids).tolist():
            sel = cids == cid
            self._count(cid, log[sel])
            a = self._acc_for(cid, want, fields, acc)
            if a is not None:
                a.add(buf, offs[sel], rec_lens[sel], log[sel], pub[sel])

    def _other_records(self, data, offs, rec_lens) -> bool:
        """Parse the records of a chunk that are not indexed messages (Schema, Channel),
        found in the gaps between the indexed messages; True when a gap holds a message
        (the index is incomplete)."""
        ends = offs + 9 + rec_lens
        starts = np.concatenate([[0], ends])
        stops = np.concatenate([offs, [len(data)]])
        gap = starts != stops
        for a, b in zip(starts[gap].tolist(), stops[gap].tolist()):
            if b < a:
                raise _Damaged('records of a chunk overlap')
            if self._parse_range(data, a, b):
                return True
        return False

    def _parse_range(self, data, pos, end) -> bool:
        """Schema and Channel records in data[pos:end]; True if a message is among them."""
        while pos + 9 <= end:
            op = data[pos]
            ln = struct.unpack_from('<Q', data, pos + 1)[0]
            if pos + 9 + ln > end:
                raise _Damaged('a record inside a chunk ends past its place')
            if op in (OP_SCHEMA, OP_CHANNEL):
                self._definition(op, data, pos + 9, ln)
            elif op == OP_MESSAGE:
                return True
            pos += 9 + ln
        return False

    def _decompress(self, body) -> bytes:
        """The records of a chunk (its record body ``body``), decompressed and checked
        against the chunk's CRC by the mcap library."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import Chunk
        from mcap.stream_reader import get_chunk_data_stream
        try:
            chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
            stream, size = get_chunk_data_stream(chunk, validate_crc=self.validate_crcs)
            data = stream.read(size)
        except CRCValidationError:
            raise _Damaged('a chunk fails its CRC check') from None
        except Exception as e:     # the decompressors' own errors (zstd, lz4) among them
            raise _Damaged('a chunk does not decompress (%s: %s)'
                           % (type(e).__name__, e)) from None
        if len(data) != chunk.uncompressed_size:
            raise _Damaged('a chunk decompresses to %d bytes, not %d'
                           % (len(data), chunk.uncompressed_size))
        return data

    def _walk_chunk(self, data) -> Dict[int, np.ndarray]:
        """Record by record: Schema and Channel records, and the messages' offsets."""
        have_index = False
        found: Dict[int, List[Tuple[int, int]]] = {}
        pos, n = 0, len(data)
        while pos + 9 <= n:
            op = data[pos]
            ln = struct.unpack_from('<Q', data, pos + 1)[0]
            if pos + 9 + ln > n:
                raise _Damaged('a record inside a chunk ends past the chunk')
            if op in (OP_SCHEMA, OP_CHANNEL):
                self._definition(op, data, pos + 9, ln)
            elif op == OP_MESSAGE and not have_index:
                cid = struct.unpack_from('<H', data, pos + 9)[0]
                log = struct.unpack_from('<Q', data, pos + 15)[0]
                found.setdefault(cid, []).append((log, pos))
            pos += 9 + ln
        return {c: np.array(v, dtype=np.uint64).reshape(-1, 2) for c, v in found.items()}


class _Damaged(Exception):
    pass
