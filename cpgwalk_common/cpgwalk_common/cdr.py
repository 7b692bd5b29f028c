"""The two messages of the 1 kHz loop, encoded and decoded as CDR bytes in pure Python.

Why: in the lockstep graph every control period carries one ``sensor_msgs/JointState``
(walker_sim -> both CPGs) and two ``cpg_msgs/HipEffortCommand`` (one per CPG -> walker_sim),
and rclpy's own path for them is the most expensive thing the nodes do per period:
converting a Python message to C and serialising it (publish: ~60 us with a reader,
against ~28 us for bytes already serialised), and building a Python message object from
the received bytes (a subscription: ~140 us of CPU per message, against ~65 us raw).
Measured with ``scripts/micro_costs.py``. The nodes therefore publish these bytes
(``Publisher.publish`` takes serialised bytes) and subscribe raw (``raw=True``), and this
module packs and unpacks them with :mod:`struct`: same wire format, same values (the
doubles pass through bit for bit), any reader in the graph (a recorder, ``ros2 topic
echo``, Foxglove) sees ordinary messages.

The wire format is the one rmw_fastrtps writes for these types (XCDR1, plain CDR,
little endian; checked against ``rclpy.serialization`` both ways in tests/test_cdr.py):
a 4-byte encapsulation header ``00 01 00 00``, then the fields in order, each primitive
aligned to its size relative to the end of that header; a string is a uint32 length
(with the terminating NUL) and the bytes with the NUL; a sequence a uint32 count and its
elements (doubles aligned to 8 when there is at least one). Big-endian input (header
``00 00``), the only other plain encoding a ROS 2 writer may use, is decoded too.

The decoded messages are named tuples with the messages' field names (``header.stamp.sec``
and so on), so code that reads a message reads these the same way.
"""

import struct
from typing import NamedTuple, Sequence, Tuple

ENCAPSULATION_LE = b'\x00\x01\x00\x00'
#: the names walker_sim puts in /joint_states, in the order of its arrays
WALKER_JOINT_NAMES = ('left_hip', 'right_hip')
_HEADER = 4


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


# -- decoding -----------------------------------------------------------------------------


class _Reader:
    __slots__ = ('buf', 'off', 'e')

    def __init__(self, buf):
        if len(buf) < _HEADER or buf[0] != 0 or buf[1] not in (0, 1):
            raise CdrError('not plain CDR (encapsulation %r)' % bytes(buf[:4]))
        self.buf, self.off = buf, _HEADER
        self.e = '<' if buf[1] == 1 else '>'

    def _align(self, n):
        self.off += (-(self.off - _HEADER)) % n

    def prim(self, code, size):
        self._align(size)
        (v,) = struct.unpack_from(self.e + code, self.buf, self.off)
        self.off += size
        return v

    def stamp(self):
        self._align(4)
        sec, nsec = struct.unpack_from(self.e + 'iI', self.buf, self.off)
        self.off += 8
        return Stamp(sec, nsec)

    def string(self):
        n = self.prim('I', 4)
        if n == 0 or self.off + n > len(self.buf) or self.buf[self.off + n - 1] != 0:
            raise CdrError('a string of length %d at byte %d does not fit or has no NUL'
                           % (n, self.off))
        s = bytes(self.buf[self.off:self.off + n - 1]).decode('utf-8')
        self.off += n
        return s

    def doubles(self):
        n = self.prim('I', 4)
        if n == 0:
            return ()
        self._align(8)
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
        r = _Reader(buf)
        return JointStateView(r.header(), r.strings(), r.doubles(), r.doubles(), r.doubles())
    except (struct.error, UnicodeDecodeError) as e:
        raise CdrError('not a JointState: %s' % e) from None


def decode_hip_effort_command(buf) -> HipEffortCommandView:
    """cpg_msgs/HipEffortCommand from its CDR bytes; CdrError if they are not one."""
    try:
        r = _Reader(buf)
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


class _Layout:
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
        lay = _Layout()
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
        lay = _Layout()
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
