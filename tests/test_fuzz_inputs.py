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
    example that a hang would exceed. The suite's search is the same at every run
    (derandomized: a CI run does not fail on an input no earlier run met); the longer
    search (CPGWALK_FUZZ_FACTOR above 1) draws new inputs each time."""
    return settings(max_examples=max(1, int(n * FACTOR)), database=None,
                    derandomize=FACTOR <= 1.0,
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


# -- the params-file reader ---------------------------------------------------------------

#: text a YAML writer keeps as it is (PyYAML writes NEL and the Unicode line separators
#: raw, and any YAML reader then reads them as line breaks: the writer's doing)
TEXT = st.characters(exclude_categories=('Cs', 'Cc', 'Zl', 'Zp'))
KEYS = st.sampled_from(['u0', 'g_p', 'tau_c', 'slope', 'leg', 'rt_priority', 'a.b', 'x_1',
                        'name with space', 'null', 'true', '1', '~', 'ünï']) | st.text(
    TEXT, min_size=1, max_size=8)
SCALARS = (st.booleans() | st.integers(-2 ** 63, 2 ** 63 - 1)
           | st.floats(allow_nan=False) | st.text(TEXT, max_size=12))
VALUES = SCALARS | st.lists(st.integers(-2 ** 63, 2 ** 63 - 1), max_size=4) | st.lists(
    st.floats(allow_nan=False), max_size=4) | st.lists(st.booleans(), max_size=3) | st.lists(
    st.text(TEXT, max_size=4), max_size=3)
PARAMS = st.recursive(st.dictionaries(KEYS, VALUES, min_size=1, max_size=4),
                      lambda inner: st.dictionaries(KEYS, inner | VALUES, min_size=1,
                                                    max_size=3), max_leaves=6)
NODES = st.sampled_from(['walker_sim', 'cpg_left', '/cpg_right', '/**', '/ns/monitor'])


@examples(100)
@given(st.dictionaries(NODES, PARAMS, min_size=1, max_size=3), st.booleans(),
       st.sampled_from(['\n', '\r\n']))
def test_a_params_file_reads_back_exactly_what_it_holds(tmp_path_factory, nodes, flow, eol):
    import yaml
    from cpgwalk_common.params_file import load_params_file
    doc = {n: {'ros__parameters': p} for n, p in nodes.items()}
    path = tmp_path_factory.mktemp('p') / 'p.yaml'
    path.write_bytes(yaml.safe_dump(doc, default_flow_style=flow, allow_unicode=True)
                     .replace('\n', eol).encode('utf-8'))
    assert load_params_file(str(path)) == doc


def _params_damage(data: bytes, rnd) -> bytes:
    b = bytearray(data)
    for _ in range(rnd.randrange(1, 5)):
        op = rnd.randrange(4)
        at = rnd.randrange(len(b) + 1)
        if op == 0 and b:
            b[min(at, len(b) - 1)] = rnd.randrange(256)
        elif op == 1:
            b[at:at] = rnd.choice([b'[', b'{', b'&a ', b'*a', b'!!python/object ', b':',
                                   b'- ', b'\t', b'"', b"'", b'\x00', b'\xff', b'%YAML 9\n',
                                   b'[' * 200, b'? ', b'|\n', b'\xef\xbb\xbf'])
        elif op == 2:
            del b[at:at + rnd.randrange(1, 8)]
        else:
            b[at:at] = bytes(b[rnd.randrange(len(b) + 1):][:rnd.randrange(1, 30)])
    return bytes(b)


def _config_files():
    from helpers.paths import ROOT
    folder = os.path.join(ROOT, 'config')
    return sorted(os.path.join(folder, f) for f in os.listdir(folder) if f.endswith('.yaml'))


@examples(150)
@given(st.sampled_from(_config_files()), st.integers(0, 2 ** 32 - 1))
def test_any_damage_to_a_params_file_gives_a_mapping_or_one_clean_line(tmp_path_factory,
                                                                        config, seed):
    """The workspace's own files (config/), damaged; a file's structure is not judged
    here (graph_config does that), only that reading it never crashes or hangs."""
    from cpgwalk_common.params_file import file_overrides, load_params_file, ParamFileError
    with open(config, 'rb') as fh:
        valid = fh.read()
    rnd = random.Random(seed)
    folder = tmp_path_factory.mktemp('d')
    for i in range(VARIANTS):
        path = folder / ('%d.yaml' % i)
        path.write_bytes(_params_damage(valid, rnd))
        try:
            data = load_params_file(str(path))
        except ParamFileError as e:
            assert str(path) in str(e) and '\n' not in str(e)
        else:
            assert isinstance(data, dict)
            for node in ('walker_sim', 'cpg_left'):      # what a node then takes from it
                assert isinstance(file_overrides(data, node), dict)


# -- the bag readers ----------------------------------------------------------------------

BAG_TOPICS = {'/joint_states': 'sensor_msgs/msg/JointState',
              '/cpg_left/command': 'cpg_msgs/msg/HipEffortCommand'}


def _bag_bytes(tmp_path_factory, compression: str):
    """A small bag of known messages (a few chunks), as the bytes of its .mcap and the
    messages (topic, log_time, publish_time, data) in file order."""
    from walker_sim.bag.writer import BagWriter, qos_dict
    folder = tmp_path_factory.mktemp('bag') / 'b'
    try:
        w = BagWriter(str(folder), compression=compression, chunk_size=700)
        for topic, typ in BAG_TOPICS.items():
            w.add_topic(topic, typ, [qos_dict()])
    except FileNotFoundError as e:        # no message definitions on AMENT_PREFIX_PATH
        pytest.skip(str(e))
    js = cdr.JointStateEncoder(cdr.WALKER_JOINT_NAMES)
    cmd = cdr.HipEffortCommandEncoder('left_hip')
    msgs = []
    for k in range(60):
        t = 10 ** 9 + k * 10 ** 6
        for topic, data in (('/joint_states', js.encode(t, [0.01 * k, -0.02 * k],
                                                          [k, -k], [0.5, 0.25])),
                            ('/cpg_left/command', cmd.encode(t + 50 * 10 ** 6, k + 50,
                                                             0.1 * k, t, k, t + 7, t + 9))):
            w.write(topic, data, t, t - 3)
            msgs.append((topic, t, t - 3, data))
    w.close()
    with open(w.path, 'rb') as fh:
        return fh.read(), msgs


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    return {c: _bag_bytes(tmp_path_factory, c) for c in ('none', 'zstd')}


def _file_damage(data: bytes, rnd) -> bytes:
    b = bytearray(data)
    for _ in range(rnd.randrange(1, 4)):
        op = rnd.randrange(5)
        at = rnd.randrange(len(b))
        if op <= 1:
            b[at] = rnd.randrange(256)
        elif op == 2:                   # a length or offset field, perhaps
            b[at:at + 8] = struct.pack('<Q', rnd.choice(
                [0, 1, 2 ** 31, 2 ** 63, 2 ** 64 - 1, rnd.randrange(2 ** 64),
                 rnd.randrange(len(b))]))
        elif op == 3:
            del b[at:at + rnd.randrange(1, 50)]
        else:
            b = b[:at]
    return bytes(b)


def _subsequence(got, want) -> bool:
    it = iter(want)
    return all(any(g == w for w in it) for g in got)


def _check_bag(path, msgs):
    """Read a damaged .mcap both ways: BagError, or only messages the bag holds, in
    order; a shortfall that is not said (damage) must not be silent."""
    from walker_sim.bag.bulk import BulkReader
    from walker_sim.bag.reader import BagReader
    from walker_sim.bag.writer import BagError
    try:
        reader = BagReader(path)
    except BagError as e:
        assert str(e)
        return
    got = list(reader.raw())
    assert _subsequence(got, msgs), 'a message the bag does not hold'
    if len(got) < len(msgs):
        assert reader.damage, 'messages lost without a word'
    bulk = BulkReader([path])
    try:
        tables = bulk.read(list(BAG_TOPICS))
    except BagError as e:
        assert str(e)
        return
    for topic, table in tables.items():
        want = [(t, p) for tp, t, p, _ in msgs if tp == topic]
        rows = list(zip(table.log_time.tolist(), table.publish_time.tolist()))
        assert _subsequence(rows, want), topic
        if len(rows) < len(want):
            assert bulk.damage, 'messages of %s lost without a word' % topic
        key, value = (('position[0]', lambda d: cdr.decode_joint_state(d).position[0])
                      if topic == '/joint_states' else
                      ('effort', lambda d: cdr.decode_hip_effort_command(d).effort))
        by_time = {(t, p): value(d) for tp, t, p, d in msgs if tp == topic}
        for row, (v,) in zip(rows, table.rows([key])):
            assert struct.pack('<d', v) == struct.pack('<d', by_time[row]), (topic, row)


@examples(40)
@given(st.sampled_from(['none', 'zstd']), st.integers(0, 2 ** 32 - 1))
def test_a_damaged_bag_yields_only_its_own_messages_or_says_why(bags, tmp_path_factory,
                                                                 compression, seed):
    data, msgs = bags[compression]
    rnd = random.Random(seed)
    folder = tmp_path_factory.mktemp('m')
    for i in range(VARIANTS):
        path = str(folder / ('%d.mcap' % i))
        with open(path, 'wb') as fh:
            fh.write(_file_damage(data, rnd))
        _check_bag(path, msgs)


def test_the_undamaged_bag_reads_whole(bags, tmp_path):
    """The check of the damaged ones can fail: the whole bag gives every message."""
    from walker_sim.bag.bulk import BulkReader
    from walker_sim.bag.reader import BagReader
    data, msgs = bags['zstd']
    path = str(tmp_path / 'whole.mcap')
    with open(path, 'wb') as fh:
        fh.write(data)
    assert list(BagReader(path).raw()) == msgs
    tables = BulkReader([path]).read(list(BAG_TOPICS))
    assert {t: len(x) for t, x in tables.items()} == {t: 60 for t in BAG_TOPICS}
    _check_bag(path, msgs)


def _top_level_records(data: bytes):
    """(offset, opcode, length) of the top-level records of an .mcap file's bytes."""
    pos, out = len(b'\x89MCAP0\r\n'), []
    while pos + 9 <= len(data):
        op, ln = data[pos], struct.unpack_from('<Q', data, pos + 1)[0]
        out.append((pos, op, ln))
        if op == 0x02:                                     # the footer
            break
        pos += 9 + ln
    return out


@pytest.mark.parametrize('compression', ['none', 'zstd'])
@pytest.mark.parametrize('opcode', [0x1d, 0x7f, 0x85])
def test_a_chunk_whose_opcode_byte_is_hit_is_said_lost(bags, tmp_path, compression, opcode):
    """A found case (a random search met it): one byte changes a chunk's opcode into one
    that no writer writes, and mcap's reader skips the record as the specification says
    for unknown records: its messages were lost without a word. A reserved opcode
    (below 0x80) is damage by itself; a user opcode (0x80 and up) is legal, and then the
    summary's message counts tell."""
    from walker_sim.bag.bulk import BulkReader
    from walker_sim.bag.reader import BagReader
    data, msgs = bags[compression]
    chunks = [pos for pos, op, _ in _top_level_records(data) if op == 0x06]
    assert len(chunks) > 3
    damaged = bytearray(data)
    damaged[chunks[2]] = opcode
    path = str(tmp_path / 'hit.mcap')
    with open(path, 'wb') as fh:
        fh.write(bytes(damaged))
    reader = BagReader(path)
    got = list(reader.raw())
    assert 0 < len(got) < len(msgs) and _subsequence(got, msgs)
    assert any('summary counts %d messages, %d of them were not found'
               % (len(msgs), len(msgs) - len(got)) in d for d in reader.damage), reader.damage
    assert any('unknown opcode' in d for d in reader.damage) == (opcode < 0x80)
    _check_bag(path, msgs)
    if opcode < 0x80:
        bulk = BulkReader([path])
        bulk.read(list(BAG_TOPICS))
        assert bulk.damage, 'the bulk reader lost a chunk without a word'
