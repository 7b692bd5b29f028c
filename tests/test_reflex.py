"""The nonlinear reflex beside each CPG (Sect. 4.2's proposal, ``core.reflex``): its shape,
its parameters, zero on the gait, the same numbers in the node's stepper and the compiled
offline loop, and what it does to a push."""

import dataclasses
import math

import numpy as np
import pytest

from cpg_controller.core import cpg_core, reflex as rx
from cpg_controller.core.cpg_core import CpgStepper
from cpg_controller.core.cpg_params import PAPER_RUN
from cpgwalk_common.schema import replace
from walker_sim.core.disturbance import Disturbance
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import reflex_reference as rr


def _flat_reference(theta=0.0, omega=0.0, rows=16):
    return rx.ReflexReference((0.0, 0.0, 1.0, 1.0), (theta, omega) * rows)


def _paper():
    return rx.paper_reference('right'), rx.paper_reference('left')


def test_sign_convention_is_the_cpgs():
    assert rx.HIP_MOMENT_SIGN == cpg_core.HIP_MOMENT_SIGN


@pytest.mark.parametrize('power', [1.0, 2.0, 3.0, 4.5])
def test_shape_is_odd_zero_at_zero_and_grows_as_the_power(power):
    a = 0.05
    assert rx.shape(0.0, a, power) == 0.0
    assert rx.shape(a, a, power) == pytest.approx(a)
    for e in (1e-3, 0.02, 0.2):
        assert rx.shape(-e, a, power) == -rx.shape(e, a, power)
        assert rx.shape(2 * e, a, power) / rx.shape(e, a, power) == pytest.approx(2 ** power)


def test_moment_pulls_the_leg_back_and_saturates():
    ref = _flat_reference()
    p = rx.ReflexParams(reflex=True, reflex_k_p=1.0, reflex_k_d=0.2, reflex_max=0.3)
    r = rx.Reflex(p, ref)
    x = (0.3, 0.1, -0.2, 0.0, 0.0)
    assert r.moment(x, 0.0, 0.0) == 0.0                  # on the reference: exactly zero
    for th, om in ((0.05, 0.0), (0.0, 0.5), (0.02, 0.3)):
        tau = cpg_core.HIP_MOMENT_SIGN * r.moment(x, th, om)   # the generalized force
        assert tau < 0.0                                 # leg ahead: pulled back
        assert cpg_core.HIP_MOMENT_SIGN * r.moment(x, -th, -om) == pytest.approx(-tau)
    assert abs(r.moment(x, 1.0, 5.0)) == pytest.approx(0.3)      # saturated at reflex_max
    # cubic: ten times the error, a thousand times the moment (below saturation)
    assert r.moment(x, 0.02, 0.0) / r.moment(x, 0.002, 0.0) == pytest.approx(1e3)


def test_table_is_periodic_linear_in_the_phase():
    rows = 8
    tab = tuple(v for i in range(rows) for v in (float(i), -float(i)))
    assert rx.table_at(tab, 0, -math.pi) == 0.0
    step = 2 * math.pi / rows
    assert rx.table_at(tab, 0, -math.pi + 2.5 * step) == pytest.approx(2.5)
    assert rx.table_at(tab, 1, -math.pi + 2.5 * step) == pytest.approx(-2.5)
    # between the last row and the first again
    assert rx.table_at(tab, 0, math.pi - 0.5 * step) == pytest.approx(3.5)
    assert rx.table_at(tab, 0, math.pi) == pytest.approx(0.0)


@pytest.mark.parametrize('field,value', [('reflex_k_p', float('nan')),
                                         ('reflex_k_p', 1e9), ('reflex_k_d', -1.0),
                                         ('reflex_power', 0.5), ('reflex_max', math.inf),
                                         ('reflex_angle_scale', 0.0)])
def test_bad_parameters_are_refused_with_a_reason(field, value):
    with pytest.raises(ValueError) as e:
        replace(rx.ReflexParams(), **{field: value})
    assert field in str(e.value) and 'allowed' in str(e.value)


def test_bad_reference_is_refused():
    with pytest.raises(ValueError):
        rx.ReflexReference((0.0, 0.0, 0.0, 1.0), (0.0,) * 16)     # s_u = 0
    with pytest.raises(ValueError):
        rx.ReflexReference((0.0, 0.0, 1.0, 1.0), (0.0,) * 7)
    with pytest.raises(ValueError):
        rx.ReflexReference((0.0, 0.0, 1.0, 1.0), (float('nan'),) * 16)


def _drive(stepper, n=3000):
    out = []
    for k in range(n):
        t = k * 1e-3
        out.append(stepper.step(0.2 * math.sin(5.0 * t), math.cos(5.0 * t), k)[1])
    return out


def test_stepper_with_the_reflex_off_is_the_cpg_to_the_bit():
    ref = _paper()[0]
    alone = _drive(CpgStepper(PAPER_RUN, 1e-3))
    off = _drive(CpgStepper(PAPER_RUN, 1e-3, reflex=rx.Reflex(rx.ReflexParams(), ref)))
    assert off == alone
    on = CpgStepper(PAPER_RUN, 1e-3, reflex=rx.Reflex(rx.RECOMMENDED, ref))
    twin = CpgStepper(PAPER_RUN, 1e-3)
    for k in range(3000):
        t = k * 1e-3
        s = (0.2 * math.sin(5.0 * t), math.cos(5.0 * t))
        m_on = on.step(*s, k)[1]
        m_cpg = twin.step(*s, k)[1]
        assert on.x == twin.x                   # the reflex does not enter the CPG's state
        assert m_on == m_cpg + on.reflex_last
    assert max(abs(v) for v in (on.reflex_last,)) > 0.0


def test_live_switch_off_gives_the_cpg_alone():
    ref = _paper()[0]
    s = CpgStepper(PAPER_RUN, 1e-3, reflex=rx.Reflex(rx.RECOMMENDED, ref))
    s.set_reflex(s.reflex.with_params(rx.ReflexParams(reflex=False)))
    assert s.step(0.3, 1.0, 0)[1] == CpgStepper(PAPER_RUN, 1e-3).step(0.3, 1.0, 0)[1]
    assert s.reflex_last == 0.0


def test_compiled_loop_equals_the_steppers_with_the_reflex_on():
    # the node graph's computation (CpgStepper per period) and the compiled loop give the
    # same numbers with the reflex on, bit for bit; a big gain so that it acts; the right
    # leg's in the phase mode, the left leg's in the orbit mode
    p = replace(rx.RECOMMENDED, reflex_k_p=2.0, reflex_k_d=0.05, reflex_mode='phase')
    right, left = _paper()
    cfg = dataclasses.replace(cl.LoopConfig(), warmup=0.5,
                              reflex_right=rx.Reflex(p, right),
                              reflex_left=rx.Reflex(replace(p, reflex_mode='orbit'), left))
    a = cl.run_sampled(cfg, 1.5, trace=True)
    b = cl.run_sampled(cfg, 1.5, trace=True, reference=True)
    assert len(a.strides) >= 2
    assert [s.as_dict() for s in a.strides] == [s.as_dict() for s in b.strides]
    for key in ('theta_r', 'omega_l', 'M_r', 'M_l'):
        assert np.array_equal(a.trace[key], b.trace[key]), key
    plain = cl.run_sampled(dataclasses.replace(cfg, reflex_right=None, reflex_left=None),
                           1.5, trace=True)
    assert not np.array_equal(a.trace['M_r'], plain.trace['M_r'])     # it did act


@pytest.fixture(scope='module')
def paper_runs():
    """The CPG-only paper run and the same with the recommended reflex (30 s, traced)."""
    cfg = cl.LoopConfig()
    on = rr.with_reflex(cfg, rx.RECOMMENDED, _paper())
    return cfg, on, cl.run_sampled(cfg, 30.0, trace=True), cl.run_sampled(on, 30.0,
                                                                            trace=True)


def test_reflex_is_practically_zero_on_the_gait(paper_runs):
    cfg, on, alone, _ = paper_runs
    res = rr.residual(on, alone, _paper())
    # 30 s into the transient the gait is still 1e-3 rad from the reference (the leaky
    # integrator's slow mode); the cubic makes that 1e-6 N m, against CPG moments of 0.06
    assert res['e_theta'] < 3e-3
    assert res['M_reflex'] < 1e-5
    assert max(abs(alone.trace['M_r'])) > 0.05


def test_reflex_leaves_the_gait_and_its_efficiency(paper_runs):
    _, _, alone, with_reflex = paper_runs
    a, b = alone.last, with_reflex.last
    assert with_reflex.walks
    assert b.T == pytest.approx(a.T, rel=1e-5)
    assert b.eta == pytest.approx(a.eta, rel=1e-5)
    # S and v are still converging at 30 s (multiplier 0.97); the reflex helps the
    # transient along a little, so they agree to 1e-3 here (to 1e-7 at 300 s, slow test)
    assert b.S == pytest.approx(a.S, rel=2e-3)
    assert b.v == pytest.approx(a.v, rel=2e-3)


@pytest.mark.slow
def test_converged_gait_is_the_cpgs_with_the_reflex_on():
    cfg = cl.LoopConfig()
    on = rr.with_reflex(cfg, rx.RECOMMENDED, _paper())
    a = cl.run_sampled(cfg, 300.0).last
    b = cl.run_sampled(on, 300.0).last
    for key in ('T', 'S', 'v', 'eta'):
        assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-6), key
    assert b.E_m <= a.E_m * (1.0 + 1e-6)


def _slowest_multiplier(cfg, step, duration=140.0):
    """The modulus of the slowest Floquet multiplier of ``cfg``'s gait, from the decay of
    the stride lengths' deviation after a floor step of ``step`` at stride 60 (against
    the undisturbed run, strides 70 on: the faster modes are gone), and that deviation."""
    base = cl.run_sampled(cfg, duration, disturbance=Disturbance())
    hit = cl.run_sampled(cfg, duration, disturbance=Disturbance(step=step, step_at_stride=60))
    n = min(len(base.strides), len(hit.strides))
    dev = np.array([abs(a.S - b.S) for a, b in zip(hit.strides[:n], base.strides[:n])])
    k = np.arange(70, n - 1)
    return float(np.exp(np.polyfit(k, np.log(dev[k]), 1)[0])), dev


@pytest.mark.slow
def test_the_slowest_multiplier_is_the_cpgs_with_the_reflex_on():
    """Sect. 4.2 wants the limit cycle kept: with the reflex its linearisation is the
    CPG's, so a small disturbance decays at the CPG's rate. The shape's zero slope at the
    gait (p = 3) says so; measured here on the sampled loop (the coupling the reflex runs
    in), near the linear regime (twice the step, about twice the deviation)."""
    cfg = cl.LoopConfig()
    on = rr.with_reflex(cfg, rx.RECOMMENDED, _paper())
    mu_alone, dev_alone = _slowest_multiplier(cfg, -1e-4)
    mu_on, dev_on = _slowest_multiplier(on, -1e-4)
    _, dev_twice = _slowest_multiplier(on, -2e-4)
    k = np.arange(62, 120)
    # near the linear regime: twice the step, 1.91 to 1.95 times the deviation (the
    # floor step's own nonlinearity)
    np.testing.assert_allclose(dev_twice[k] / dev_on[k], 2.0, rtol=0.06)
    # the paper's gait's slowest multiplier (0.9711 in the continuous coupling; the
    # sampled loop's zero-order hold moves it a little)
    assert 0.96 < mu_alone < 0.98
    assert mu_on == pytest.approx(mu_alone, abs=1e-5)
    np.testing.assert_allclose(dev_on[k], dev_alone[k], rtol=1e-4)


@pytest.mark.parametrize('args,named', [
    (('--reflex', '--reflex-gain', 'nan'), '--reflex-gain'),
    (('--reflex', '--reflex-gain', '1e9'), '--reflex-gain'),
    (('--reflex', '--reflex-power', '0.5'), '--reflex-power'),
    (('--reflex', '--reflex-max', 'strong'), '--reflex-max'),
    (('--reflex-gain', '1.0'), '--reflex-gain needs --reflex'),
    (('--reflex', '--fixed-point'), '--reflex needs the sampled coupling'),
    (('--reflex', '--coupling', 'continuous'), '--reflex needs the sampled coupling'),
    (('--reflex', '--reflex-reference', '/nonexistent/ref.json'), '--reflex-reference'),
])
def test_closed_loop_reflex_options_refuse_bad_input(capsys, args, named):
    from helpers.commands import cli
    code, out, err = cli(capsys, 'closed-loop', '--duration', '1', *args)
    assert code == 2, (out, err)
    assert named in err and 'Traceback' not in err
    assert len(err.strip().splitlines()) == 1


def test_reference_file_round_trip(tmp_path):
    from walker_sim.cli import reflex_options
    path = str(tmp_path / 'ref.json')
    refs = _paper()
    reflex_options.write_reference(path, refs, {'config': 'test'})
    back = reflex_options.read_reference(path)
    assert back == refs


def test_cpg_node_reflex_is_live_refuses_bad_gains_and_publishes_its_moment(ros):
    """In-process (the ``ros`` fixture): the CPG node's reflex parameters are live, a NaN
    or absurd gain is refused with a reason and changes nothing, and with the reflex on
    each command is CpgStepper's with the same reflex, the reflex's part on ~/reflex."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.parameter import Parameter
    from cpg_msgs.msg import HipEffortCommand
    from sensor_msgs.msg import JointState
    from cpg_controller.nodes.cpg_node import CpgNode
    from cpgwalk_common.ros.qos import latched_qos, sample_qos
    from cpgwalk_common.stamps import set_stamp
    assert rclpy
    node = ros.add(CpgNode(context=ros.ctx, cli_args=['--ros-args', '-r', '__node:=cpg_left'],
                           parameter_overrides=[Parameter('leg', value='left')]))
    assert node.get_parameter('reflex').value is False and node.pub_reflex is None
    before = node.stepper.reflex.params
    for name, value, why in (('reflex_k_p', math.nan, 'nan'), ('reflex_k_p', 1e9, 'range'),
                             ('reflex_power', 0.5, 'range'), ('reflex_mode', 'hard', '')):
        r = node.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and why in r.reason, (name, r.reason)
        assert node.stepper.reflex.params is before
    r = node.set_parameters([Parameter('reflex', value=True),
                             Parameter('reflex_k_p', value=2.0)])[0]
    assert r.successful and node.stepper.reflex.on
    assert node.stepper.reflex.params.reflex_k_p == 2.0
    got, parts = {}, {}
    ros.probe.create_subscription(HipEffortCommand, '/cpg_left/command',
                                  lambda m: got.__setitem__(m.step, m.effort),
                                  latched_qos(1000))
    ros.probe.create_subscription(HipEffortCommand, '/cpg_left/reflex',
                                  lambda m: parts.__setitem__(m.step, m.effort), 100)
    pub = ros.probe.create_publisher(JointState, '/joint_states', sample_qos(1000))
    ros.spin_until(lambda: len(got) == 50 and pub.get_subscription_count() > 0)
    ref = CpgStepper(PAPER_RUN, 1e-3, reflex=rx.Reflex(
        replace(rx.RECOMMENDED, reflex_k_p=2.0), rx.paper_reference('left')))
    samples = [(0.1 * math.sin(0.3 * k), 0.8 * math.cos(0.3 * k)) for k in range(20)]
    for k, (th, om) in enumerate(samples):
        m = JointState(name=['left_hip', 'right_hip'], position=[th, -th],
                       velocity=[om, -om])
        set_stamp(m.header.stamp, k * 1_000_000)
        pub.publish(m)
    ros.spin_until(lambda: len(got) == 70 and len(parts) >= 19)
    for k, (th, om) in enumerate(samples):
        step, effort = ref.step(th, om, k)
        assert got[step] == effort
        if step in parts:
            assert parts[step] == ref.reflex_last
    assert any(v != 0.0 for v in parts.values())


def test_a_step_down_the_cpg_alone_does_not_survive_is_survived_with_the_reflex():
    # docs/science/reflex.md "Steps down": -6 mm at stride 60, 20 strides after it
    at, after = 60, 20
    duration = (at + after + 2) * 0.5015
    dist = Disturbance(step=-0.006, step_at_stride=at)
    cfg = cl.LoopConfig()
    alone = cl.run_sampled(cfg, duration, disturbance=dist)
    on = cl.run_sampled(rr.with_reflex(cfg, rx.RECOMMENDED, _paper()), duration,
                        disturbance=dist)
    assert not alone.walks and len(alone.strides) < at + 1 + after
    assert on.walks and len(on.strides) >= at + 1 + after, on.reason
