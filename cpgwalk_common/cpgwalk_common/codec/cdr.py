"""CDR, the ROS 2 wire format, in pure Python: the loop's messages fast, any message's layout.

One implementation of the byte rules serves two users:

* the 1 kHz loop's two messages, encoded and decoded with :mod:`struct` at fixed layouts
  (:class:`JointStateEncoder`, :class:`JointStateDecoder`, :class:`HipEffortCommandEncoder`,
  :class:`HipEffortCommandDecoder`, with :func:`decode_joint_state` and
  :func:`decode_hip_effort_command` for any other shape of those messages);
* the bag tools' bulk decoding: :func:`layout_of` walks one serialized message of any type
  along its ``ros2msg`` definition (parsed by :mod:`cpgwalk_common.codec.msgdef`) and
  returns where each primitive field lies (:class:`Layout`), so that thousands of
  messages of that layout decode as numpy columns at once (``walker_sim.bag.bulk``).

Why a codec of our own for the loop: in the lockstep graph every control period carries
one ``sensor_msgs/JointState`` (walker_sim -> both CPGs) and two
``cpg_msgs/HipEffortCommand`` (one per CPG -> walker_sim), and rclpy's own path for them is
the most expensive thing the nodes do per period: converting a Python message to C and
serialising it (publish: ~60 us with a reader, against ~28 us for bytes already
serialised), and building a Python message object from the received bytes (a
subscription: ~140 us of CPU per message, against ~65 us raw). Measured with
``scripts/micro_costs.py``; ``scripts/bench_codec.py`` times this module's calls against an
earlier revision. The nodes therefore publish these bytes (``Publisher.publish`` takes
serialised bytes) and subscribe raw (``raw=True``): same wire format, same values (the
doubles pass through bit for bit), any reader in the graph (a recorder, ``ros2 topic
echo``, Foxglove) sees ordinary messages.

The wire format is the one rmw_fastrtps writes (XCDR1, plain CDR, little endian; checked
against ``rclpy.serialization`` both ways in tests/test_cdr.py): a 4-byte encapsulation
header ``00 01 00 00``, then the fields in order, each primitive aligned to its size
relative to the end of that header; a string is a uint32 length (with the terminating NUL)
and the bytes with the NUL; a sequence a uint32 count and its elements (aligned as their
type when there is at least one). Big-endian input (header ``00 00``), the only other plain
encoding a ROS 2 writer may use, is decoded by the message decoders too.

The decoded messages are named tuples with the messages' field names (``header.stamp.sec``
and so on), so code that reads a message reads these the same way. Bytes that are not the
message they are said to be raise :class:`CdrError` (a ``ValueError``), never another
exception.
"""

import dataclasses
import struct
from typing import Dict, List, NamedTuple, Sequence, Tuple

from cpgwalk_common.codec import msgdef

ENCAPSULATION_LE = b'\x00\x01\x00\x00'
#: the first two bytes of the encapsulation header of plain CDR, little endian (CDR_LE)
CDR_LE = ENCAPSULATION_LE[:2]
#: the names walker_sim puts in /joint_states, in the order of its arrays
WALKER_JOINT_NAMES = ('left_hip', 'right_hip')
_HEADER = 4

#: primitive type -> (numpy dtype of its little-endian bytes, size [bytes]); CDR aligns
#: each to its size
PRIMITIVES = {
    'bool': ('?', 1), 'byte': ('u1', 1), 'char': ('u1', 1), 'uint8': ('u1', 1),
    'int8': ('i1', 1), 'int16': ('<i2', 2), 'uint16': ('<u2', 2), 'int32': ('<i4', 4),
    'uint32': ('<u4', 4), 'int64': ('<i8', 8), 'uint64': ('<u8', 8),
    'float32': ('<f4', 4), 'float64': ('<f8', 8)}


class Stamp(NamedTuple):
    sec: int
    nanosec: int


class Header(NamedTuple):
    stamp: Stamp
    frame_id: str


class JointStateView(NamedTuple):
    """A decoded sensor_msgs/JointState."""

    header: Header
    name: Tuple[str, ...]
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]
    effort: Tuple[float, ...]


class HipEffortCommandView(NamedTuple):
    """A decoded cpg_msgs/HipEffortCommand."""

    header: Header
    joint_name: str
    step: int
    effort: float
    feedback_stamp: Stamp
    feedback_step: int
    sample_received: Stamp
    published: Stamp


class CdrError(ValueError):
    """Bytes that are not the message they were said to be."""


class NotFixed(CdrError):
    """The message cannot be decoded by a fixed layout (its type or encoding); the text
    says why. Callers fall back to decoding message by message."""


# -- decoding -----------------------------------------------------------------------------


class Cursor:
    """A read position in CDR bytes; alignment counts from the end of the 4-byte header.
    Every decoder here reads through one."""

    __slots__ = ('buf', 'off', 'e')

    def __init__(self, buf):
        if len(buf) < _HEADER or buf[0] != 0 or buf[1] not in (0, 1):
            raise CdrError('not plain CDR (encapsulation %r)' % bytes(buf[:4]))
        self.buf, self.off = buf, _HEADER
        self.e = '<' if buf[1] == 1 else '>'

    def align(self, n):
        self.off += (-(self.off - _HEADER)) % n

    def take(self, n) -> int:
        """The offset of the next ``n`` bytes, which are passed over; CdrError when the
        message ends before them."""
        start = self.off
        if start + n > len(self.buf):
            raise CdrError('the message ends at byte %d, inside %d bytes from byte %d'
                           % (len(self.buf), n, start))
        self.off = start + n
        return start

    def prim(self, code, size):
        self.align(size)
        (v,) = struct.unpack_from(self.e + code, self.buf, self.off)
        self.off += size
        return v

    def stamp(self):
        self.align(4)
        sec, nsec = struct.unpack_from(self.e + 'iI', self.buf, self.off)
        self.off += 8
        return Stamp(sec, nsec)

    def string_span(self) -> Tuple[int, int]:
        """(offset, length with the NUL) of the next string, passed over."""
        n = self.prim('I', 4)
        if n == 0 or self.off + n > len(self.buf) or self.buf[self.off + n - 1] != 0:
            raise CdrError('a string of length %d at byte %d does not fit or has no NUL'
                           % (n, self.off))
        start = self.off
        self.off += n
        return start, n

    def string(self):
        start, n = self.string_span()
        return bytes(self.buf[start:start + n - 1]).decode('utf-8')

    def doubles(self):
        n = self.prim('I', 4)
        if n == 0:
            return ()
        self.align(8)
        end = self.off + 8 * n
        if end > len(self.buf):
            raise CdrError('a sequence of %d doubles at byte %d does not fit' % (n, self.off))
        v = struct.unpack_from('%s%dd' % (self.e, n), self.buf, self.off)
        self.off = end
        return v

    def strings(self):
        n = self.prim('I', 4)
        if n > len(self.buf):
            raise CdrError('a sequence of %d strings in %d bytes' % (n, len(self.buf)))
        return tuple(self.string() for _ in range(n))

    def header(self):
        return Header(self.stamp(), self.string())


def decode_joint_state(buf) -> JointStateView:
    """sensor_msgs/JointState from its CDR bytes; CdrError if they are not one."""
    try:
        r = Cursor(buf)
        return JointStateView(r.header(), r.strings(), r.doubles(), r.doubles(), r.doubles())
    except (struct.error, UnicodeDecodeError) as e:
        raise CdrError('not a JointState: %s' % e) from None


def decode_hip_effort_command(buf) -> HipEffortCommandView:
    """cpg_msgs/HipEffortCommand from its CDR bytes; CdrError if they are not one."""
    try:
        r = Cursor(buf)
        header = r.header()
        name = r.string()
        step = r.prim('Q', 8)
        effort = r.prim('d', 8)
        fb_stamp = r.stamp()
        fb_step = r.prim('Q', 8)
        return HipEffortCommandView(header, name, step, effort, fb_stamp, fb_step,
                                    r.stamp(), r.stamp())
    except (struct.error, UnicodeDecodeError) as e:
        raise CdrError('not a HipEffortCommand: %s' % e) from None


# -- encoding -----------------------------------------------------------------------------


class _Format:
    """A struct format built field by field with CDR's alignment (little endian)."""

    def __init__(self):
        self.fmt, self.off = ['<'], 0

    def _align(self, n):
        pad = (-self.off) % n
        if pad:
            self.fmt.append('%dx' % pad)
            self.off += pad

    def prim(self, code, size):
        self._align(size)
        self.fmt.append(code)
        self.off += size

    def string(self, text):
        data = text.encode('utf-8') + b'\0'
        self.prim('I', 4)
        self.fmt.append('%ds' % len(data))
        self.off += len(data)
        return [len(data), data]

    def doubles(self, n):
        self.prim('I', 4)
        if n:
            self._align(8)
            self.fmt.append('%dd' % n)
            self.off += 8 * n

    def compile(self):
        return struct.Struct(''.join(self.fmt))


class JointStateEncoder:
    """JointState bytes for fixed joint names and an empty frame_id: ``encode(stamp_ns,
    position, velocity, effort)`` with as many values as names in each."""

    def __init__(self, names: Sequence[str], frame_id: str = ''):
        lay = _Format()
        lay.prim('i', 4)
        lay.prim('I', 4)
        self._frame = lay.string(frame_id)
        lay.prim('I', 4)
        self._names = [len(names)]
        for n in names:
            self._names += lay.string(n)
        self.n = len(names)
        for _ in range(3):
            lay.doubles(self.n)
        self._struct = lay.compile()

    def encode(self, stamp_ns: int, position, velocity, effort) -> bytes:
        if not (len(position) == len(velocity) == len(effort) == self.n):
            raise ValueError('JointState: %d names but %d/%d/%d values' % (
                self.n, len(position), len(velocity), len(effort)))
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return ENCAPSULATION_LE + self._struct.pack(
            sec, nsec, *self._frame, *self._names, self.n, *position, self.n, *velocity,
            self.n, *effort)


class HipEffortCommandEncoder:
    """HipEffortCommand bytes for one joint name and an empty frame_id."""

    def __init__(self, joint_name: str, frame_id: str = ''):
        lay = _Format()
        lay.prim('i', 4)
        lay.prim('I', 4)
        self._frame = lay.string(frame_id)
        self._name = lay.string(joint_name)
        lay.prim('Q', 8)
        lay.prim('d', 8)
        lay.prim('i', 4)
        lay.prim('I', 4)
        lay.prim('Q', 8)
        for _ in range(2):
            lay.prim('i', 4)
            lay.prim('I', 4)
        self._struct = lay.compile()

    def encode(self, stamp_ns: int, step: int, effort: float, feedback_ns: int,
               feedback_step: int, received_ns: int, published_ns: int) -> bytes:
        s = divmod(int(stamp_ns), 1_000_000_000)
        fb = divmod(int(feedback_ns), 1_000_000_000)
        rc = divmod(int(received_ns), 1_000_000_000)
        pb = divmod(int(published_ns), 1_000_000_000)
        return ENCAPSULATION_LE + self._struct.pack(
            s[0], s[1], *self._frame, *self._name, int(step), float(effort), fb[0], fb[1],
            int(feedback_step), rc[0], rc[1], pb[0], pb[1])


# -- decoding the expected layout in one call ---------------------------------------------


class JointStateDecoder:
    """:func:`decode_joint_state` with a fast path for the layout the walker sends (these
    joint names, an empty frame_id, one value per name in each array): one
    ``struct.unpack_from`` and a comparison of the constant fields (padding bytes are
    skipped, so it reads rclpy's bytes as well as ours); any other message goes the
    general way."""

    def __init__(self, names: Sequence[str], frame_id: str = ''):
        self._enc = JointStateEncoder(names, frame_id)
        self._const = tuple(self._enc._frame) + tuple(self._enc._names)
        self._nc = len(self._const)
        self.n = len(names)
        self.names = tuple(names)
        self.frame_id = frame_id

    def decode(self, buf) -> JointStateView:
        st = self._enc._struct
        if len(buf) >= 4 + st.size and buf[0] == 0 and buf[1] == 1:
            v = st.unpack_from(buf, 4)
            n, c = self.n, self._nc
            if v[2:2 + c] == self._const and v[2 + c] == v[3 + c + n] == v[4 + c + 2 * n] == n:
                a = 3 + c
                return JointStateView(Header(Stamp(v[0], v[1]), self.frame_id), self.names,
                                      v[a:a + n], v[a + n + 1:a + 2 * n + 1],
                                      v[a + 2 * n + 2:a + 3 * n + 2])
        return decode_joint_state(buf)


class HipEffortCommandDecoder:
    """:func:`decode_hip_effort_command` with the same kind of fast path for one joint
    name and an empty frame_id."""

    def __init__(self, joint_name: str, frame_id: str = ''):
        self._enc = HipEffortCommandEncoder(joint_name, frame_id)
        self._const = tuple(self._enc._frame) + tuple(self._enc._name)
        self.joint_name, self.frame_id = joint_name, frame_id

    def decode(self, buf) -> HipEffortCommandView:
        st = self._enc._struct
        if len(buf) >= 4 + st.size and buf[0] == 0 and buf[1] == 1:
            v = st.unpack_from(buf, 4)
            if v[2:6] == self._const:
                return HipEffortCommandView(
                    Header(Stamp(v[0], v[1]), self.frame_id), self.joint_name, v[6], v[7],
                    Stamp(v[8], v[9]), v[10], Stamp(v[11], v[12]), Stamp(v[13], v[14]))
        return decode_hip_effort_command(buf)


# -- layouts from definitions: the bag tools' bulk decoding --------------------------------
#
# Most messages of this graph have the same byte layout every time: only primitives, or
# strings and sequences whose contents never change on a topic (a JointState's names and
# its three arrays of two, a header's empty ``frame_id``). For such a topic the offset of
# every primitive field is the same in every message, so the messages of a topic stacked
# as the rows of one ``uint8`` array decode as columns at once.


@dataclasses.dataclass
class Layout:
    """Where the fields of one serialized message lie: every primitive field with its
    offset and numpy dtype, in definition order and named as ``walker_sim.bag.reader.
    flatten`` names them (``header.stamp.sec``, ``position[1]``), and the byte ranges that
    describe the structure (string lengths and contents, sequence lengths, the
    encapsulation header). Another message of the same length has the same layout exactly
    when those ranges hold the same bytes as :attr:`reference`: then every length prefix,
    and so every later offset, is the same. Offsets count from the start of the serialized
    message (the 4-byte encapsulation header included)."""
    length: int
    names: List[str]
    dtypes: List[str]
    offsets: List[int]
    strings: Dict[str, Tuple[int, int]]          # name -> (offset, length) of a string
    structure: List[Tuple[int, int]]             # (offset, length) of the fixed bytes
    order: List[str]                             # every field, strings too, as flatten
    reference: bytes                             # the message the layout was taken from

    def string_values(self) -> Dict[str, str]:
        """The constant strings (the same in every message of this layout)."""
        return {k: self.reference[o:o + n].decode('utf-8', 'replace')
                for k, (o, n) in self.strings.items()}


#: how deep message types may nest in a layout (a definition that refers to itself stops)
MAX_DEPTH = 64


class _Walk:
    """One message read along its definition, collecting the parts of its Layout."""

    def __init__(self, types: Dict[str, List[msgdef.Field]], data: bytes):
        self.types = types
        self.cur = Cursor(data)
        self.names, self.dtypes, self.offsets, self.order = [], [], [], []
        self.strings: Dict[str, Tuple[int, int]] = {}
        self.structure: List[Tuple[int, int]] = []

    def u32(self) -> int:
        cur = self.cur
        cur.align(4)
        start = cur.take(4)
        self.structure.append((start, 4))
        return struct.unpack_from('<I', cur.buf, start)[0]

    def primitive(self, typ, name):
        dt, size = PRIMITIVES[typ]
        self.cur.align(size)
        self.names.append(name)
        self.order.append(name)
        self.dtypes.append(dt)
        self.offsets.append(self.cur.take(size))

    def string(self, name):
        self.cur.align(4)
        self.structure.append((self.cur.off, 4))
        start, n = self.cur.string_span()
        self.strings[name] = (start, n - 1)
        self.order.append(name)
        self.structure.append((start, n))

    def value(self, typ, name, depth):
        if typ in PRIMITIVES:
            self.primitive(typ, name)
        elif typ == 'string':
            self.string(name)
        elif typ == 'wstring':
            raise NotFixed('wstring field %s' % name)
        else:
            self.message(typ, name, depth + 1)

    def message(self, typ, name, depth):
        fields = self.types.get(typ)
        if fields is None:
            raise NotFixed('no definition of %s in the schema' % typ)
        if depth > MAX_DEPTH:
            raise NotFixed('%s nests more than %d messages deep' % (typ, MAX_DEPTH))
        for f in fields:
            key = '%s.%s' % (name, f.name) if name else f.name
            if f.array is None:
                self.value(f.type, key, depth)
            elif f.type in ('uint8', 'byte', 'char'):
                # decoded as one bytes object (one hex column), not element-wise
                raise NotFixed('byte array %s' % key)
            else:
                count = f.size if f.array == 'fixed' else self.u32()
                if count > len(self.cur.buf) - self.cur.off:
                    raise CdrError('a sequence of %d at byte %d is longer than the message'
                                   % (count, self.cur.off))
                for i in range(count):
                    self.value(f.type, '%s[%d]' % (key, i), depth)


def layout_of(type_name: str, definition: str, data: bytes) -> Layout:
    """The :class:`Layout` of the serialized message ``data`` of type ``type_name``
    ('pkg/msg/Type'), whose concatenated ``ros2msg`` definition is ``definition``. Raises
    :class:`NotFixed` for an encoding other than plain little-endian CDR, a ``wstring``
    or a byte array, and :class:`CdrError` for bytes that do not fit the definition."""
    if len(data) < 4 or data[:2] != CDR_LE:
        raise NotFixed('encapsulation %s is not plain little-endian CDR'
                       % data[:2].hex() if len(data) >= 2 else 'message shorter than 4 bytes')
    try:
        types = msgdef.parse_definition(type_name, definition)
    except msgdef.DefinitionError as e:
        raise NotFixed(str(e)) from None
    walk = _Walk(types, data)
    try:
        walk.message(msgdef.type_key(type_name), '', 0)
    except struct.error as e:           # a length prefix past the end
        raise CdrError('the message is shorter than its definition says: %s' % e) from None
    end = walk.cur.off
    if end != len(data):
        # CDR may pad the end to 4 or 8; anything more is not this definition
        if len(data) - end >= 8 or any(data[end:]):
            raise CdrError('%d bytes past the end of the definition' % (len(data) - end))
    return Layout(len(data), walk.names, walk.dtypes, walk.offsets, walk.strings,
                  _merge(walk.structure + [(0, 4)]), walk.order, bytes(data))


def _merge(ranges):
    """Adjacent or overlapping (offset, length) ranges joined, sorted."""
    out = []
    for off, n in sorted(ranges):
        if out and off <= out[-1][0] + out[-1][1]:
            end = max(out[-1][0] + out[-1][1], off + n)
            out[-1] = (out[-1][0], end - out[-1][0])
        else:
            out.append((off, n))
    return out
