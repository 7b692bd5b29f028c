"""The loop's two messages as CDR bytes (cpgwalk_common.codec.cdr) against rclpy's own
serialisation, both ways: the same values to the bit, for many shapes of message."""

import math
import random

import pytest

rclpy = pytest.importorskip('rclpy')
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from cpgwalk_common.codec import cdr  # noqa: E402


def _bits(x):
    return tuple(float(v).hex() for v in x)


def _random_joint_state(rng):
    from sensor_msgs.msg import JointState
    n = rng.randint(0, 4)
    m = JointState()
    m.header.stamp.sec = rng.randint(0, 2 ** 31 - 1)
    m.header.stamp.nanosec = rng.randint(0, 999_999_999)
    m.header.frame_id = 'f' * rng.randint(0, 6)
    m.name = ['j' * rng.randint(1, 7) + str(i) for i in range(n)]
    special = [0.0, -0.0, math.inf, -math.inf, 5e-324, 1e308]
    def values():
        k = rng.choice([0, n])        # JointState allows empty arrays
        return [rng.choice(special) if rng.random() < 0.2 else rng.uniform(-10, 10)
                for _ in range(k)]
    m.position, m.velocity, m.effort = values(), values(), values()
    return m


def test_joint_state_decodes_what_rclpy_serialises():
    rng = random.Random(1)
    for _ in range(400):
        m = _random_joint_state(rng)
        v = cdr.decode_joint_state(serialize_message(m))
        assert (v.header.stamp.sec, v.header.stamp.nanosec, v.header.frame_id) == (
            m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id)
        assert list(v.name) == list(m.name)
        for a, b in ((v.position, m.position), (v.velocity, m.velocity),
                     (v.effort, m.effort)):
            assert _bits(a) == _bits(b)


def test_joint_state_encoder_gives_what_rclpy_reads():
    from sensor_msgs.msg import JointState
    rng = random.Random(2)
    for names in (['left_hip', 'right_hip'], ['a'], ['abcde', 'x', 'yz']):
        enc = cdr.JointStateEncoder(names)
        for _ in range(100):
            t = rng.randint(0, 10 ** 12)
            p, v, e = ([rng.uniform(-5, 5) for _ in names] for _ in range(3))
            m = deserialize_message(enc.encode(t, p, v, e), JointState)
            assert list(m.name) == names and m.header.frame_id == ''
            assert m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec == t
            assert (_bits(m.position), _bits(m.velocity), _bits(m.effort)) == (
                _bits(p), _bits(v), _bits(e))
        with pytest.raises(ValueError, match='names'):
            enc.encode(0, [0.0] * (len(names) + 1), [0.0], [0.0])


def test_hip_effort_command_both_ways():
    from cpg_msgs.msg import HipEffortCommand
    rng = random.Random(3)
    for name in ('left_hip', 'right_hip', 'l'):
        enc = cdr.HipEffortCommandEncoder(name)
        for _ in range(200):
            vals = [rng.randint(0, 10 ** 15) for _ in range(2)]
            t, fb, rc, pb = (rng.randint(0, 2 * 10 ** 18) for _ in range(4))
            effort = rng.choice([rng.uniform(-5, 5), math.nan, math.inf, -0.0])
            b = enc.encode(t, vals[0], effort, fb, vals[1], rc, pb)
            m = deserialize_message(b, HipEffortCommand)
            assert m.joint_name == name and m.step == vals[0] and m.feedback_step == vals[1]
            assert _bits([m.effort]) == _bits([effort])
            for st, ns in ((m.header.stamp, t), (m.feedback_stamp, fb),
                           (m.sample_received, rc), (m.published, pb)):
                assert st.sec * 10 ** 9 + st.nanosec == ns
            v = cdr.decode_hip_effort_command(serialize_message(m))
            assert v.joint_name == name and (v.step, v.feedback_step) == tuple(vals)
            assert _bits([v.effort]) == _bits([effort])
            for a, b2 in ((v.header.stamp, m.header.stamp), (v.feedback_stamp, m.feedback_stamp),
                          (v.sample_received, m.sample_received), (v.published, m.published)):
                assert (a.sec, a.nanosec) == (b2.sec, b2.nanosec)


def test_bytes_that_are_not_the_message_are_refused():
    from sensor_msgs.msg import JointState
    good = serialize_message(JointState(name=['left_hip'], position=[1.0], velocity=[2.0],
                                        effort=[3.0]))
    for bad in (b'', b'\x07\x01\x00\x00' + good[4:], good[:30], good[:20]):
        with pytest.raises(cdr.CdrError):
            cdr.decode_joint_state(bad)
    with pytest.raises(cdr.CdrError):
        cdr.decode_hip_effort_command(good[:40])


def test_the_fast_decoders_equal_the_general_ones_and_fall_back_for_other_layouts():
    from cpg_msgs.msg import HipEffortCommand
    from sensor_msgs.msg import JointState
    rng = random.Random(4)
    dec = cdr.JointStateDecoder(['left_hip', 'right_hip'])
    enc = cdr.JointStateEncoder(['left_hip', 'right_hip'])
    for _ in range(200):
        vals = [[rng.uniform(-3, 3), rng.uniform(-3, 3)] for _ in range(3)]
        t = rng.randint(0, 10 ** 12)
        for b in (enc.encode(t, *vals),      # ours (zero padding) and rclpy's (any padding)
                  serialize_message(deserialize_message(enc.encode(t, *vals), JointState))):
            assert dec.decode(b) == cdr.decode_joint_state(b)
    for _ in range(200):                # other names, lengths, frame ids: the general way
        m = _random_joint_state(rng)
        b = serialize_message(m)
        assert dec.decode(b) == cdr.decode_joint_state(b)
    cdec = cdr.HipEffortCommandDecoder('left_hip')
    for name in ('left_hip', 'right_hip', 'left_hipX'):
        enc_c = cdr.HipEffortCommandEncoder(name)
        for _ in range(100):
            b = enc_c.encode(rng.randint(0, 10 ** 15), rng.randint(0, 10 ** 6),
                             rng.uniform(-5, 5), rng.randint(0, 10 ** 15),
                             rng.randint(0, 10 ** 6), rng.randint(0, 10 ** 18),
                             rng.randint(0, 10 ** 18))
            for bb in (b, serialize_message(deserialize_message(b, HipEffortCommand))):
                assert cdec.decode(bb) == cdr.decode_hip_effort_command(bb)
                assert cdec.decode(bb).joint_name == name


def test_the_walkers_own_bytes_take_the_fast_path(monkeypatch):
    from sensor_msgs.msg import JointState
    calls = []
    general = cdr.decode_joint_state
    monkeypatch.setattr(cdr, 'decode_joint_state', lambda b: calls.append(1) or general(b))
    enc = cdr.JointStateEncoder(['left_hip', 'right_hip'])
    dec = cdr.JointStateDecoder(['left_hip', 'right_hip'])
    b = enc.encode(123, [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    dec.decode(b)
    dec.decode(serialize_message(deserialize_message(b, JointState)))
    assert not calls
    dec.decode(serialize_message(JointState(name=['left_hip'], position=[1.0])))
    assert calls == [1]
