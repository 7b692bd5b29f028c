"""The codec (cpgwalk_common.codec) on generated inputs, and its .msg grammar; no rclpy.

Properties, with hypothesis:

* any values of the loop's two messages (any doubles, NaN payloads and signed zeros
  included, any stamps and steps of the fields' ranges, any joint names and frame ids)
  encode and decode back exactly, through the fast decoders, the general ones and the bag
  tools' layouts;
* any bytes, random or a valid message mutated (bytes changed, cut, extended, a length
  prefix overwritten), given to any decoder are decoded or refused with ``CdrError``,
  never another exception, and quickly (a per-example deadline).

The suite runs ``CPGWALK_CODEC_EXAMPLES`` examples per property (default 60: a few
seconds in all); for a longer search set it higher, e.g.
``CPGWALK_CODEC_EXAMPLES=20000 scripts/test tests/test_codec.py``.
"""

import datetime
import math
import os
import struct

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from cpgwalk_common.codec import cdr, msgdef

EXAMPLES = int(os.environ.get('CPGWALK_CODEC_EXAMPLES', '60'))
PROPERTY = settings(max_examples=EXAMPLES, database=None,
                    deadline=datetime.timedelta(seconds=2),
                    suppress_health_check=[HealthCheck.too_slow])

NS = 1_000_000_000
#: stamps [ns] whose seconds fit builtin_interfaces/Time's int32
STAMPS = st.integers(-(2 ** 31) * NS, (2 ** 31 - 1) * NS + NS - 1)
UINT64 = st.integers(0, 2 ** 64 - 1)
DOUBLES = st.floats(allow_nan=True, allow_infinity=True) | st.builds(
    lambda bits: struct.unpack('<d', struct.pack('<Q', bits))[0], UINT64)   # any bits
NAMES = st.text(st.characters(exclude_categories=('Cs',), exclude_characters='\0'),
                max_size=12)


def bits(values):
    return [struct.pack('<d', v) for v in values]


def stamp_of(ns):
    return cdr.Stamp(*divmod(ns, NS))


def same_joint_state(a, b):
    return (a.header, a.name) == (b.header, b.name) and all(
        bits(x) == bits(y) for x, y in ((a.position, b.position), (a.velocity, b.velocity),
                                        (a.effort, b.effort)))


@st.composite
def joint_states(draw):
    names = draw(st.lists(NAMES, max_size=4))
    n = len(names)
    values = [draw(st.lists(DOUBLES, min_size=n, max_size=n)) for _ in range(3)]
    return names, draw(NAMES), draw(STAMPS), values


@st.composite
def commands(draw):
    return (draw(NAMES), draw(NAMES), draw(STAMPS), draw(UINT64), draw(DOUBLES),
            draw(STAMPS), draw(UINT64), draw(STAMPS), draw(STAMPS))


@PROPERTY
@given(joint_states())
def test_joint_states_round_trip_exactly(msg):
    names, frame, ns, (pos, vel, eff) = msg
    data = cdr.JointStateEncoder(names, frame).encode(ns, pos, vel, eff)
    fast = cdr.JointStateDecoder(names, frame).decode(data)
    general = cdr.decode_joint_state(data)
    for v in (fast, general):
        assert v.header == cdr.Header(stamp_of(ns), frame)
        assert list(v.name) == names
        assert (bits(v.position), bits(v.velocity), bits(v.effort)) == (
            bits(pos), bits(vel), bits(eff))
    # another decoder's names: the general way, the same message
    assert same_joint_state(cdr.JointStateDecoder(names + ['x']).decode(data), general)


@PROPERTY
@given(commands())
def test_hip_effort_commands_round_trip_exactly(msg):
    joint, frame, ns, step, effort, fb_ns, fb_step, rc_ns, pb_ns = msg
    data = cdr.HipEffortCommandEncoder(joint, frame).encode(ns, step, effort, fb_ns, fb_step,
                                                            rc_ns, pb_ns)
    want = (cdr.Header(stamp_of(ns), frame), joint, step, fb_step, stamp_of(fb_ns),
            stamp_of(rc_ns), stamp_of(pb_ns))
    for v in (cdr.HipEffortCommandDecoder(joint, frame).decode(data),
              cdr.HipEffortCommandDecoder(joint + 'x').decode(data),
              cdr.decode_hip_effort_command(data)):
        assert (v.header, v.joint_name, v.step, v.feedback_step, v.feedback_stamp,
                v.sample_received, v.published) == want
        assert bits([v.effort]) == bits([effort])


def _definition(type_name):
    try:
        return msgdef.definition(type_name)
    except FileNotFoundError as e:       # no ROS message packages on AMENT_PREFIX_PATH
        pytest.skip(str(e))


@PROPERTY
@given(joint_states(), commands())
def test_the_bag_layouts_read_the_same_values(js, cmd):
    from walker_sim.bag import columns
    names, frame, ns, (pos, vel, eff) = js
    data = cdr.JointStateEncoder(names, frame).encode(ns, pos, vel, eff)
    lay = cdr.layout_of('sensor_msgs/msg/JointState',
                        _definition('sensor_msgs/msg/JointState'), data)
    row = np.frombuffer(data, np.uint8).reshape(1, -1)
    assert columns.matches(lay, row).all()
    got = {k: v[0].item() for k, v in columns.columns(lay, row).items()}
    assert (got['header.stamp.sec'], got['header.stamp.nanosec']) == divmod(ns, NS)
    for key, vals in (('position', pos), ('velocity', vel), ('effort', eff)):
        assert bits(got['%s[%d]' % (key, i)] for i in range(len(vals))) == bits(vals)
    strings = lay.string_values()
    assert [strings['name[%d]' % i] for i in range(len(names))] == names
    assert strings['header.frame_id'] == frame
    joint, frame, ns, step, effort, fb_ns, fb_step, rc_ns, pb_ns = cmd
    data = cdr.HipEffortCommandEncoder(joint, frame).encode(ns, step, effort, fb_ns, fb_step,
                                                            rc_ns, pb_ns)
    lay = cdr.layout_of('cpg_msgs/msg/HipEffortCommand',
                        _definition('cpg_msgs/msg/HipEffortCommand'), data)
    got = {k: v[0].item() for k, v in
           columns.columns(lay, np.frombuffer(data, np.uint8).reshape(1, -1)).items()}
    assert (got['step'], got['feedback_step']) == (step, fb_step)
    assert bits([got['effort']]) == bits([effort])
    assert (got['published.sec'], got['published.nanosec']) == divmod(pb_ns, NS)
    assert lay.string_values()['joint_name'] == joint


# -- bytes that are not the message ---------------------------------------------------------


def _valid_messages():
    js = cdr.JointStateEncoder(['left_hip', 'right_hip']).encode(
        123 * NS + 456, [0.1, -0.2], [1.5, math.nan], [0.0, -0.0])
    cmd = cdr.HipEffortCommandEncoder('left_hip').encode(5 * NS, 10, 0.25, 4 * NS, 9, 6 * NS,
                                                         7 * NS)
    return [js, cmd, cdr.JointStateEncoder(['a'], 'frame').encode(1, [1.0], [2.0], [3.0])]


@st.composite
def damaged(draw):
    """A valid message with some of: bytes replaced, a uint32 (a length prefix, perhaps)
    overwritten, the end cut or extended; or bytes at random."""
    if draw(st.integers(0, 4)) == 0:
        return draw(st.binary(max_size=200))
    data = bytearray(draw(st.sampled_from(_valid_messages())))
    for _ in range(draw(st.integers(0, 4))):
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    if draw(st.booleans()):
        at = draw(st.integers(0, (len(data) - 4) // 4)) * 4
        data[at:at + 4] = struct.pack('<I', draw(st.sampled_from(
            [0, 1, 2, 3, 7, 255, 2 ** 16, 2 ** 31, 2 ** 32 - 1]) | st.integers(0, 2 ** 32 - 1)))
    cut = draw(st.integers(0, len(data)))
    return bytes(data[:cut] if draw(st.booleans()) else data) + draw(st.binary(max_size=40))


def _decoders():
    out = [cdr.decode_joint_state, cdr.decode_hip_effort_command,
           cdr.JointStateDecoder(['left_hip', 'right_hip']).decode,
           cdr.JointStateDecoder(['a'], 'frame').decode,
           cdr.HipEffortCommandDecoder('left_hip').decode]
    for typ in ('sensor_msgs/msg/JointState', 'cpg_msgs/msg/HipEffortCommand',
                'cpg_msgs/msg/WalkerState', 'visualization_msgs/msg/MarkerArray'):
        text = _definition(typ)
        out.append(lambda data, typ=typ, text=text: cdr.layout_of(typ, text, data))
    return out


@PROPERTY
@given(damaged())
def test_bad_bytes_are_decoded_or_refused_with_a_cdr_error(data):
    for decode in _decoders():
        try:
            decode(data)
        except cdr.CdrError:
            pass
        try:
            decode(memoryview(data))        # the raw subscriptions' buffers
        except cdr.CdrError:
            pass


# -- the .msg grammar ----------------------------------------------------------------------

MSG = '''# a comment line, with = and [] in it
Header header
uint8 OK=0                  # constants, however spaced: no field
uint8 WARN = 1
string NAME="left = right"
int32 LIMIT =5
float64 GAIN= 2.5
int32 count 5               # a default value: a field
string label "a b"
string<=8 short
float64[3] xyz
geometry_msgs/Point[] points
Point[<=2] near
builtin_interfaces/msg/Time\tstamp
'''


def test_the_grammar_and_the_wire_know_the_same_primitives():
    assert set(cdr.PRIMITIVES) | {'string', 'wstring'} == msgdef.PRIMITIVES


def test_a_constant_is_type_name_equals_value_and_no_field():
    got = msgdef.fields(MSG, 'pkg')
    assert [(f.type, f.name, f.array, f.size) for f in got] == [
        ('std_msgs/Header', 'header', None, 0), ('int32', 'count', None, 0),
        ('string', 'label', None, 0), ('string', 'short', None, 0),
        ('float64', 'xyz', 'fixed', 3), ('geometry_msgs/Point', 'points', 'seq', 0),
        ('pkg/Point', 'near', 'seq', 0), ('builtin_interfaces/Time', 'stamp', None, 0)]
    constants = [(t, n) for t, n, c in msgdef.statements(MSG) if c]
    assert constants == [('uint8', 'OK'), ('uint8', 'WARN'), ('string', 'NAME'),
                         ('int32', 'LIMIT'), ('float64', 'GAIN')]
    # the definitions' dependencies follow the same rule
    assert msgdef.field_types(MSG) == ['Header', 'geometry_msgs/Point', 'Point',
                                       'builtin_interfaces/msg/Time']


def test_an_equals_sign_after_the_type_makes_a_constant_as_rosidl_has_it():
    # rosidl_adapter.parser: a '=' anywhere after the type is a constant, even where it
    # would read as a default value (such a line does not build with rosidl)
    assert msgdef.fields('string s "a=b"\n', 'pkg') == []
    assert [n for _, n, c in msgdef.statements('string s "a=b"\n') if c] == ['s "a']


def test_a_definition_with_a_bad_array_bound_is_refused():
    with pytest.raises(msgdef.DefinitionError, match='bound'):
        msgdef.fields('float64[x] a\n', 'pkg')
    data = cdr.HipEffortCommandEncoder('l').encode(0, 0, 0.0, 0, 0, 0, 0)
    with pytest.raises(cdr.NotFixed, match='bound'):
        cdr.layout_of('pkg/msg/T', 'float64[x] a\n', data)


def test_a_definition_that_contains_itself_is_refused_not_recursed():
    text = 'pkg/T inner\n%s\nMSG: pkg/T\npkg/T inner\n' % msgdef.SEPARATOR
    with pytest.raises(cdr.NotFixed, match='deep'):
        cdr.layout_of('pkg/msg/T', text, b'\x00\x01\x00\x00' + bytes(8))
