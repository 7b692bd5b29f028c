"""What comes in from a link or a disk, fuzzed (hypothesis): the loop's CDR decoders, the
params-file reader, the bag readers. No rclpy, no graph.

Each decoder gets random bytes and mutations of valid inputs (bytes replaced, a uint32
length overwritten, cut, extended, big-endian re-encodings) and must either decode or
refuse with its own clean error (``CdrError``, ``ParamFileError``, ``BagError`` or a note
in the reader's ``damage``), quickly, and never take a wrong value as right:

* CDR: whatever a decoder returns is what the bytes say. An independent encoder (written
  here, from the CDR rules, not from the codec) re-encodes the decoded message in the
  input's byte order; every byte it writes that is not padding must equal the input's
  byte at that place. The fast decoders must give exactly what the general ones give.
* params files: a valid file of generated parameters reads back to exactly those values;
  any bytes give a mapping or one ``ParamFileError`` line naming the file.
* bags: a bag of known messages, mutated on disk, yields only messages it holds, in
  order (the CRCs of the chunks catch changed bytes), and says what it could not read.

The suite runs about ``BASE`` examples per decoder and property (seconds in all); a
longer search multiplies them: ``CPGWALK_FUZZ_FACTOR=50 scripts/test
tests/test_fuzz_inputs.py`` (docs: "Testing").
"""

import datetime
import math
import os
import random
import struct

from hypothesis import given, HealthCheck, settings, strategies as st
import pytest

from cpgwalk_common.codec import cdr

FACTOR = float(os.environ.get('CPGWALK_FUZZ_FACTOR', '1'))


def examples(n: int) -> settings:
    """``n`` examples (times CPGWALK_FUZZ_FACTOR), no example database, a deadline per
    example that a hang would exceed."""
    return settings(max_examples=max(1, int(n * FACTOR)), database=None,
                    deadline=datetime.timedelta(seconds=2),
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])


NS = 1_000_000_000
NAME = st.text(st.characters(exclude_categories=('Cs',)), max_size=10)


# -- an independent CDR writer: what the decoded values look like as bytes ------------------


class RefCdr:
    """Plain CDR in byte order ``e`` ('<' or '>'), each written byte marked as meaningful
    or padding (``mask``): the encapsulation's options bytes and the alignment padding
    are the writer's to choose, so a decoder ignores them."""

    def __init__(self, e: str):
        self.e = e
        self.out = bytearray(b'\x00\x01' if e == '<' else b'\x00\x00') + bytearray(2)
        self.mask = [True, True, False, False]

    def _put(self, data: bytes, meaningful=True):
        self.out += data
        self.mask += [meaningful] * len(data)

    def align(self, n):
        self._put(bytes((-(len(self.out) - 4)) % n), False)

    def prim(self, code, v):
        size = struct.calcsize(code)
        self.align(size)
        self._put(struct.pack(self.e + code, v))

    def string(self, text):
        data = text.encode('utf-8') + b'\0'
        self.prim('I', len(data))
        self._put(data)

    def doubles(self, values):
        self.prim('I', len(values))
        if values:
            self.align(8)
            self._put(struct.pack('%s%dd' % (self.e, len(values)), *values))

    def stamp(self, s):
        self.prim('i', s.sec)
        self.prim('I', s.nanosec)

    def joint_state(self, v):
        self.stamp(v.header.stamp)
        self.string(v.header.frame_id)
        self.prim('I', len(v.name))
        for n in v.name:
            self.string(n)
        for seq in (v.position, v.velocity, v.effort):
            self.doubles(list(seq))
        return self

    def command(self, v):
        self.stamp(v.header.stamp)
        self.string(v.header.frame_id)
        self.string(v.joint_name)
        self.prim('Q', v.step)
        self.prim('d', v.effort)
        self.stamp(v.feedback_stamp)
        self.prim('Q', v.feedback_step)
        self.stamp(v.sample_received)
        self.stamp(v.published)
        return self

    def says(self, data: bytes) -> bool:
        """The input holds these bytes wherever they are meaningful."""
        return len(data) >= len(self.out) and all(
            data[i] == b for i, (b, m) in enumerate(zip(self.out, self.mask)) if m)


def _same(a, b) -> bool:
    """Two decoded messages are equal, doubles bit for bit (NaN payloads included)."""
    def norm(x):
        if isinstance(x, float):
            return struct.pack('<d', x)
        if isinstance(x, tuple):
            return tuple(norm(y) for y in x)
        return x
    return norm(tuple(a)) == norm(tuple(b))


# -- inputs -------------------------------------------------------------------------------


# hypothesis costs about 0.3 ms per draw here: the values come from one draw of bytes each
NAMES = st.sampled_from(['', 'left_hip', 'right_hip', 'a', 'h\u00fcfte', '\u811a', 'x' * 40,
                         'tab\tand space']) | NAME


def _doubles(raw: bytes):
    return struct.unpack('<%dd' % (len(raw) // 8), raw)


def _stamps(raw: bytes):
    return [cdr.Stamp(*struct.unpack('<iI', raw[i:i + 8])) for i in range(0, len(raw), 8)]


@st.composite
def joint_state_views(draw):
    names = tuple(draw(st.lists(NAMES, max_size=3)))
    n = len(names)
    vals = _doubles(draw(st.binary(min_size=24 * n, max_size=24 * n)))
    stamp, = _stamps(draw(st.binary(min_size=8, max_size=8)))
    return cdr.JointStateView(cdr.Header(stamp, draw(NAMES)), names, vals[:n],
                              vals[n:2 * n], vals[2 * n:])


@st.composite
def command_views(draw):
    raw = draw(st.binary(min_size=56, max_size=56))
    st1, st2, st3, st4 = _stamps(raw[:32])
    step, fb_step = struct.unpack('<QQ', raw[32:48])
    effort, = _doubles(raw[48:])
    return cdr.HipEffortCommandView(cdr.Header(st1, draw(NAMES)), draw(NAMES), step, effort,
                                    st2, fb_step, st3, st4)


def _walker_sample(draw):
    """The walker's own /joint_states bytes (the fast path's layout)."""
    vals = _doubles(draw(st.binary(min_size=48, max_size=48)))
    return cdr.JointStateEncoder(cdr.WALKER_JOINT_NAMES).encode(
        draw(st.integers(0, 2 ** 40)) * 1000, vals[:2], vals[2:4], vals[4:])


def _cpg_command(draw):
    """A CPG's own command bytes (the fast path's layout)."""
    ints = struct.unpack('<6Q', draw(st.binary(min_size=48, max_size=48)))
    ints = [i >> 14 for i in ints]          # stamps whose seconds fit int32
    effort, = _doubles(draw(st.binary(min_size=8, max_size=8)))
    return cdr.HipEffortCommandEncoder(draw(st.sampled_from(['left_hip', 'right_hip']))).encode(
        ints[0], ints[1], effort, *ints[2:])


def _damage(data: bytes, rnd) -> bytes:
    """``data`` with some of: bytes replaced, a uint32 (a length, perhaps) overwritten,
    the end cut, bytes appended."""
    b = bytearray(data)
    for _ in range(rnd.randrange(4)):
        b[rnd.randrange(len(b))] = rnd.randrange(256)
    if rnd.random() < 0.5 and len(b) >= 8:
        at = 4 + 4 * rnd.randrange((len(b) - 4) // 4)
        b[at:at + 4] = struct.pack('<I', rnd.choice(
            [0, 1, 2, 3, 8, 2 ** 31, 2 ** 32 - 1, rnd.randrange(2 ** 32)]))
    if rnd.random() < 0.5:
        b = b[:rnd.randrange(len(b) + 1)]
    return bytes(b) + rnd.randbytes(rnd.choice([0, 0, 1, 3, 12]))


#: damaged variants checked per generated message (hypothesis makes the message and the
#: seed of the damage, so a failure replays; a st.randoms() source cost 25 us a call)
VARIANTS = 8


@st.composite
def link_bytes(draw):
    """Bytes as a link delivers them: a valid message (ours, or any values in either byte
    order) as it is and with some damage, and noise."""
    kind = draw(st.integers(0, 3))
    if kind == 0:
        data = _walker_sample(draw)
    elif kind == 1:
        data = _cpg_command(draw)
    elif kind == 2:
        data = bytes(RefCdr(draw(st.sampled_from('<>'))).joint_state(
            draw(joint_state_views())).out)
    else:
        data = bytes(RefCdr(draw(st.sampled_from('<>'))).command(draw(command_views())).out)
    rnd = random.Random(draw(st.integers(0, 2 ** 32 - 1)))     # a drawn seed: replayable
    return [data, rnd.randbytes(rnd.randrange(160))] + [
        _damage(data, rnd) for _ in range(VARIANTS)]


DECODERS = {
    'joint_state': (cdr.decode_joint_state,
                    [cdr.JointStateDecoder(cdr.WALKER_JOINT_NAMES).decode],
                    RefCdr.joint_state),
    'command': (cdr.decode_hip_effort_command,
                [cdr.HipEffortCommandDecoder('left_hip').decode,
                 cdr.HipEffortCommandDecoder('right_hip').decode],
                RefCdr.command),
}


def _outcome(decode, data):
    try:
        return decode(data)
    except cdr.CdrError as e:
        assert str(e)                       # a clean error says what is wrong
        return None


@examples(500)
@given(link_bytes())
def test_cdr_decoders_take_only_what_the_bytes_say(inputs):
    for data in inputs:
        _check_cdr(data)


def _check_cdr(data):
    for general, fast_ones, ref in DECODERS.values():
        got = _outcome(general, data)
        for view in (memoryview(data),):         # the raw subscriptions' buffers
            again = _outcome(general, view)
            assert (got is None) == (again is None) and (got is None or _same(got, again))
        if got is not None:
            e = '<' if data[1] == 1 else '>'
            assert ref(RefCdr(e), got).says(data), (data.hex(), got)
        for fast in fast_ones:
            f = _outcome(fast, data)
            assert (f is None) == (got is None), data.hex()
            assert f is None or _same(f, got), data.hex()


@examples(300)
@given(joint_state_views(), command_views(), st.sampled_from('<>'))
def test_cdr_decoders_read_any_valid_message_exactly(js, cmd, e):
    assert _same(cdr.decode_joint_state(bytes(RefCdr(e).joint_state(js).out)), js)
    assert _same(cdr.decode_hip_effort_command(bytes(RefCdr(e).command(cmd).out)), cmd)
