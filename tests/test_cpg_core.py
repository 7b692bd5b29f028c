"""The CPG core of Appendix C: parameters, the feedback rules, the endogenous frequency."""

import json
import math

import numpy as np
import pytest

from cpg_controller.core import cpg_core
from cpg_controller.core.cpg_params import CpgParams


def test_feedback_gains_follow_g_p_by_the_papers_rules():
    p = CpgParams(g_p=19.0)
    assert p.g_d_effective == pytest.approx(0.08 * 19.0)
    assert p.g_i_effective == pytest.approx(2 * math.pi * 0.62 * 19.0)
    q = CpgParams(g_p=19.0, tau_c=0.1, g_d_follows_delay=True)
    assert q.g_d_effective == pytest.approx(0.08 * 19.0 * 2.0)
    r = CpgParams(g_p=19.0, g_d=0.0, g_i=0.0)
    assert r.g_d_effective == 0.0 and r.g_i_effective == 0.0
    assert p.k_ef == pytest.approx(0.004)


def test_bad_cpg_parameters_are_refused():
    with pytest.raises(ValueError, match='g_p = -1.0 is out of range'):
        CpgParams(g_p=-1.0)
    with pytest.raises(ValueError, match='u0 = inf is not finite'):
        CpgParams(u0=math.inf)


def test_endogenous_frequency_is_062_and_independent_of_u0():
    fs = [cpg_core.endogenous_frequency(CpgParams(u0=u0), measure=20.0)
          for u0 in (0.12, 1.0, 8.19)]
    assert all(abs(f - 0.62) < 0.01 for f in fs), fs
    assert max(fs) - min(fs) < 1e-6


def test_extensor_fires_for_a_forward_leg_and_gives_a_positive_moment():
    # held feedback of a leg forward (theta > 0): the extensor wins, M = k_eE y_E > 0
    p = CpgParams(g_p=2.0)
    prm = cpg_core.param_tuple(p)
    x = (0.0,) * 5
    for _ in range(3000):
        x = cpg_core.advance_prm(x, 0.2, 0.0, 0.2, 0.0, 1e-3, prm)
    y_f, y_e = cpg_core.outputs(x)
    assert y_e > 0.0 and y_f == 0.0
    assert cpg_core.hip_moment(x, p) == pytest.approx(p.k_ee * y_e)


def test_cpg_step_converges_at_second_order():
    # a driven CPG over 0.5 s: halving dt cuts the error about 4 times
    prm = cpg_core.param_tuple(CpgParams(g_p=5.0))

    def run(n):
        x, dt = (0.3, 0.1, -0.2, 0.0, 0.0), 0.5 / n
        for i in range(n):
            t0, t1 = i * dt, (i + 1) * dt
            x = cpg_core.advance_prm(x, 0.1 * math.sin(4 * t0), 0.4 * math.cos(4 * t0),
                                     0.1 * math.sin(4 * t1), 0.4 * math.cos(4 * t1), dt, prm)
        return np.array(x)

    ref = run(4096)
    e1 = np.max(np.abs(run(32) - ref))
    e2 = np.max(np.abs(run(64) - ref))
    # the input is joined linearly between samples (second order) and y = max(0, u) has
    # kinks, so the joined input, not RK4, bounds the order: about second order
    assert e1 / e2 > 3.0, (e1, e2)
    assert e2 < 2e-4


def _feed(stepper, samples):
    return [stepper.step(th, om, k) for k, (th, om) in enumerate(samples)]


def test_delay_line_is_exactly_n_samples():
    p = CpgParams(g_p=19.0, tau_c=0.05)
    h = 1e-3
    rng = np.random.default_rng(1)
    a = [tuple(v) for v in rng.normal(0.0, 0.2, size=(200, 2))]
    b = list(a)
    b[120] = (a[120][0] + 0.05, a[120][1])      # change one sample
    sa, sb = cpg_core.CpgStepper(p, h), cpg_core.CpgStepper(p, h)
    assert sa.n_delay == 50 and len(sa.pre_commands) == 50
    assert [j for j, _ in sa.pre_commands] == list(range(50))
    ca, cb = _feed(sa, a), _feed(sb, b)
    assert [j for j, _ in ca] == list(range(50, 250))
    # the command for period j depends on the samples up to j - N only: identical through
    # period 169, different from period 170 = 120 + N on
    diff = [j for (j, ma), (_, mb) in zip(ca, cb) if ma != mb]
    assert diff and diff[0] == 120 + 50
    # the same samples on the other leg's stepper: the same commands, bit for bit
    sc = cpg_core.CpgStepper(p, h)
    assert _feed(sc, a) == ca


def test_zero_delay_and_refused_delays():
    p = CpgParams(g_p=19.0, tau_c=0.0)
    s = cpg_core.CpgStepper(p, 1e-3)
    assert s.n_delay == 0 and s.pre_commands == []
    assert s.step(0.1, 0.0, 0)[0] == 0       # the sample of period k gives command k
    with pytest.raises(ValueError, match='not a whole number of control periods'):
        cpg_core.CpgStepper(CpgParams(tau_c=0.0505), 1e-3)
    with pytest.raises(ValueError, match='control_period'):
        cpg_core.delay_samples(0.05, 0.0)


def test_bad_samples_and_live_changes_leave_the_stepper_as_it_was():
    p = CpgParams(g_p=19.0)
    s = cpg_core.CpgStepper(p, 1e-3)
    s.step(0.1, 0.2, 0)
    x, prev, nxt = s.x, s.prev, s.next_sample
    with pytest.raises(ValueError, match='not finite'):
        s.step(math.nan, 0.0, 1)
    with pytest.raises(ValueError, match='expected period 1'):
        s.step(0.1, 0.0, 5)
    with pytest.raises(ValueError, match='tau_c cannot change'):
        s.set_params(CpgParams(g_p=19.0, tau_c=0.1))
    assert (s.x, s.prev, s.next_sample, s.params) == (x, prev, nxt, p)
    # a live change keeps the state and the delay line and acts from the next step on:
    # the same sample then gives the new gains' feedback
    twin = cpg_core.CpgStepper(p, 1e-3)
    twin.step(0.1, 0.2, 0)
    new = CpgParams(g_p=30.0)
    s.set_params(new)
    assert s.x == twin.x and s.prev == twin.prev
    s.step(0.05, 0.0, 1)
    twin.step(0.05, 0.0, 1)
    assert s.x != twin.x
    x1 = s.x
    assert s.feedback() == pytest.approx(30.0 * 0.05 + new.g_i_effective * x1[cpg_core.PHI])


def test_cpg_frequency_command(cpgwalk):
    r = cpgwalk('cpg-frequency', '--json')
    assert r.returncode == 0, r.stderr
    assert abs(json.loads(r.stdout)['f_cpg'] - 0.62) < 0.01


def test_a_sample_that_drives_the_cpg_non_finite_is_refused_and_the_state_kept():
    """A finite but absurd leg sample (1e308 rad) overflows the CPG's rates: the step
    raises and the stepper keeps its previous state, so the next good sample goes on."""
    st = cpg_core.CpgStepper(CpgParams(tau_c=0.0), 1e-3)
    st.step(0.1, 0.0, 0)
    st.step(0.1, 0.0, 1)
    x, nxt = st.x, st.next_sample
    with pytest.raises(FloatingPointError, match='non-finite'):
        st.step(1e308, 1e308, 2)
    assert st.x == x and st.next_sample == nxt
    assert all(math.isfinite(v) for v in st.x)
