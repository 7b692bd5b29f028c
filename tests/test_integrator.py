"""The Radau IIA integrator on problems with known solutions: order, stiffness, switches."""

import numpy as np
import pytest
from numba import njit

from walker_sim.loop.passive_gait import default_initial_state
from walker_sim.core.radau import Radau
from walker_sim.core.radau_kernels import EVENTS_SIG, KEY_SIG, RHS_SIG
from walker_sim.core.walker_model import P_TAU_R, WalkerModel
from walker_sim.core.walker_params import WalkerParams

from helpers import passive_walk


# --- test models -------------------------------------------------------------------------
@njit(RHS_SIG, cache=True)
def osc_rhs(t, y, p, s, out):
    # harmonic oscillator y'' = -w^2 y, plus a quadrature of y^2; p[0] = w
    out[0] = y[1]
    out[1] = -p[0] * p[0] * y[0]
    out[2] = y[0] * y[0]


@njit(EVENTS_SIG, cache=True)
def osc_events(t, y, p, g):
    g[0] = y[0]          # a recorded event: zero crossings of the position


@njit(KEY_SIG, cache=True)
def no_modes(s):
    return 0


class Oscillator:
    rhs, events, mode_key = osc_rhs, osc_events, no_modes
    n_state, n_dyn, n_err = 3, 2, 2
    event_kind = np.array([1])
    event_dir = np.array([0])
    atol = np.ones(3)


@njit(RHS_SIG, cache=True)
def pr_rhs(t, y, p, s, out):
    # Prothero-Robinson: y' = lam (y - sin t) + cos t, solution sin t for y(0) = 0
    out[0] = p[0] * (y[0] - np.sin(t)) + np.cos(t)


@njit(EVENTS_SIG, cache=True)
def pr_events(t, y, p, g):
    g[0] = 1.0


class ProtheroRobinson:
    rhs, events, mode_key = pr_rhs, pr_events, no_modes
    n_state, n_dyn, n_err = 1, 1, 1
    event_kind = np.array([0])
    event_dir = np.array([0])
    atol = np.ones(1)


@njit(RHS_SIG, cache=True)
def sw_rhs(t, y, p, s, out):
    # y' = +1 while s[0] < 0 (y below 1), y' = -2 above: a discontinuous right-hand side
    out[0] = 1.0 if s[0] < 0.0 else -2.0
    out[1] = 1.0


@njit(EVENTS_SIG, cache=True)
def sw_events(t, y, p, g):
    g[0] = y[0] - 1.0


@njit(KEY_SIG, cache=True)
def sw_key(s):
    return 1 if s[0] > 0 else 0


class Switched:
    rhs, events, mode_key = sw_rhs, sw_events, sw_key
    n_state, n_dyn, n_err = 2, 2, 2
    event_kind = np.array([0])
    event_dir = np.array([0])
    atol = np.ones(2)


@njit(RHS_SIG, cache=True)
def ramp_rhs(t, y, p, s, out):
    # y' = p[0], a constant rate: from near the largest double, y overflows to inf
    out[0] = p[0]


class Ramp:
    rhs, events, mode_key = ramp_rhs, pr_events, no_modes
    n_state, n_dyn, n_err = 1, 1, 1
    event_kind = np.array([0])
    event_dir = np.array([0])
    atol = np.ones(1)


# --- tests -------------------------------------------------------------------------------
def _osc_error(h):
    integ = Radau(Oscillator, rtol=1e-3, fixed_step=h, hmax=1.0)
    p = np.array([2.0])
    integ.reset(0.0, [1.0, 0.0, 0.0], p)
    res = integ.advance(3.0, p)
    assert res.status == 0
    t = 3.0
    exact = np.array([np.cos(2 * t), -2 * np.sin(2 * t), t / 2 + np.sin(4 * t) / 8])
    return np.max(np.abs(integ.y - exact))


def test_fifth_order_at_step_ends():
    hs = [0.1, 0.05, 0.025]
    errs = [_osc_error(h) for h in hs]
    orders = [np.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    # Radau IIA with 3 stages has classical order 5 (quadrature included)
    assert min(orders) > 4.6, (errs, orders)
    assert errs[-1] < 1e-7


def test_adaptive_error_follows_tolerance():
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        integ = Radau(Oscillator, rtol=rtol, hmax=1.0)
        p = np.array([2.0])
        integ.reset(0.0, [1.0, 0.0, 0.0], p)
        integ.advance(10.0, p)
        errs.append(abs(integ.y[0] - np.cos(20.0)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-7


def test_records_zero_crossings_at_exact_times():
    integ = Radau(Oscillator, rtol=1e-8, hmax=1.0)
    p = np.array([2.0])
    integ.reset(0.0, [1.0, 0.0, 0.0], p)
    res = integ.advance(5.0, p)
    expected = (np.pi / 2 + np.pi * np.arange(10)) / 2.0
    expected = expected[expected < 5.0]
    assert len(res.event_t) == len(expected)
    assert np.max(np.abs(res.event_t - expected)) < 1e-9
    assert list(res.event_dir[:3]) == [-1, 1, -1]
    # the logged state is the exact step end: position zero to integrator accuracy
    assert np.max(np.abs(res.event_y[:, 0])) < 1e-9


def test_stiff_prothero_robinson_large_steps():
    # lam = -1e7: an explicit method would need h < 2e-7; Radau takes h = 0.05 stably
    integ = Radau(ProtheroRobinson, rtol=1e-3, fixed_step=0.05, hmax=1.0)
    p = np.array([-1e7])
    integ.reset(0.0, [0.0], p)
    integ.advance(2.0, p)
    assert abs(integ.y[0] - np.sin(2.0)) < 1e-9
    # and an off-solution start decays at once: the stability function R(h lam) = O(1/(h
    # lam)) of an L-stable method shrinks the offset of 1 below 1e-4 in one step
    integ.reset(0.0, [1.0], p)
    integ.advance(0.05, p)
    assert abs(integ.y[0] - np.sin(0.05)) < 1e-4
    integ.advance(0.2, p)
    assert abs(integ.y[0] - np.sin(0.2)) < 1e-9


def test_switch_is_located_and_dynamics_change_there():
    # y rises at slope 1 from 0 to 1 (t = 1), then the right-hand side becomes -2 until
    # y < 1 again, which flips back at once: the solution slides along y = 1 by chattering,
    # which the Zeno guard must catch; with one switch only (start above), exact.
    integ = Radau(Switched, rtol=1e-8, hmax=0.3)
    p = np.zeros(1)
    integ.reset(0.0, [1.5, 0.0], p)
    res = integ.advance(0.2, p)
    assert res.status == 0
    assert integ.y[0] == pytest.approx(1.5 - 0.4, abs=1e-12)
    res = integ.advance(0.3, p)     # reaches y = 1 at t = 0.25 and starts chattering
    assert res.status == -4
    assert res.message.startswith('chattering')
    assert abs(res.t - 0.25) < 1e-6
    assert integ.stats()['events'] >= 200


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match='rtol'):
        Radau(Oscillator, rtol=0.0)
    integ = Radau(Oscillator)
    with pytest.raises(ValueError, match='not finite'):
        integ.reset(0.0, [np.nan, 0.0, 0.0], np.array([1.0]))
    with pytest.raises(ValueError, match='shape'):
        integ.reset(0.0, [0.0, 0.0], np.array([1.0]))


@pytest.mark.parametrize('bound', [False, True])
def test_nan_hip_input_stops_with_nan_status(bound):
    # A NaN hip input (as a diverging CPG would send it) makes the right-hand side NaN at a
    # finite state. No step size can help, so the call must report a non-finite right-hand
    # side (ST_NAN = -3) before any step, not shrink the step down to hmin (ST_HMIN = -1).
    params = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)
    model = WalkerModel(params)
    p = model.param_vector()
    y0, _, _ = default_initial_state(params)
    integ = Radau(model, rtol=1e-8, bound=bound)
    integ.reset(0.0, y0, p)
    assert integ.advance(0.2, p).status == 0
    y_good, steps = integ.y.copy(), integ.stats()['steps']
    p_nan = p.copy()
    p_nan[P_TAU_R] = np.nan
    res = integ.advance(0.4, p_nan)
    assert res.status == -3, res.message
    assert not res.ok
    assert 'right-hand side' in res.message and 'non-finite' in res.message
    # stopped where it was, state untouched, no step tried
    assert res.t == 0.2 and np.array_equal(integ.y, y_good)
    assert integ.stats()['steps'] == steps
    # and it goes on from there once the input is finite again
    assert integ.advance(0.4, p).status == 0 and integ.t == 0.4


@pytest.mark.parametrize('fixed_step', [0.0, 0.25])
def test_step_that_overflows_stops_with_nan_status(fixed_step):
    # y' = 1e307 from y = 1.7e308 passes the largest double at t = 0.977 s. Every stage
    # value is finite (the rate is constant), Newton converges, and the error estimate,
    # scaled by |y1| = inf, is 0 (fixed steps skip it anyway): the step that overflows is
    # accepted. The call must stop there with ST_NAN at the last finite state, not go on
    # to t_end in inf and report success.
    integ = Radau(Ramp, rtol=1e-6, hmax=1.0 if fixed_step > 0.0 else 0.02,
                  fixed_step=fixed_step)
    p = np.array([1e307])
    integ.reset(0.0, [1.7e308], p)
    res = integ.advance(10.0, p)
    assert res.status == -3, res.message
    assert 'non-finite' in res.message
    assert np.all(np.isfinite(integ.y))
    t_overflow = (np.finfo(float).max - 1.7e308) / 1e307
    if fixed_step > 0.0:
        assert res.t == 0.75      # the step to 1.0 overflowed
    else:
        assert t_overflow - 0.02 <= res.t < t_overflow
    assert integ.y[0] == pytest.approx(1.7e308 + res.t * 1e307, rel=1e-12)


# --- the extrapolated Newton start (Radau(extrapolate=True)) ----------------------------

def test_extrapolated_newton_start_keeps_the_accuracy():
    # the same collocation equations solved from another guess: the error still follows
    # the tolerance (the quadrature y[2] included). (A linear model with its exact
    # Jacobian converges in the two iterations Newton always does, from any guess: the
    # savings are shown on the walker below.)
    p = np.array([2.0])
    t = 10.0
    exact = np.array([np.cos(2 * t), -2 * np.sin(2 * t), t / 2 + np.sin(4 * t) / 8])
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        out = {}
        for ex in (False, True):
            integ = Radau(Oscillator, rtol=rtol, hmax=1.0, extrapolate=ex)
            integ.reset(0.0, [1.0, 0.0, 0.0], p)
            assert integ.advance(t, p).status == 0
            out[ex] = (np.max(np.abs(integ.y - exact)), integ.stats()['rhs_evals'])
        errs.append(out[True][0])
        assert out[True][0] < 10.0 * max(out[False][0], rtol), (rtol, out)
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-7, errs


_passive = passive_walk       # helpers.offline: the same run for both test files


def test_extrapolated_start_keeps_the_passive_gait_and_the_energy_balance():
    """The passive benchmark's 'after' setting with the extrapolated Newton start against
    the same without it: T, S and the ground dissipation W_g as close to the rtol 1e-11
    reference, to within the tolerance; the power balance E(t) - E(0) = W_g (passive
    walker) as good as with the defaults at rtol 1e-6; at least 15 % fewer right-hand
    side evaluations."""
    T_ref, S_ref, Wg_ref, _, _ = _passive(1e-11)
    *_, W_def, dE_def, _ = _passive(1e-6)
    base = dict(atol_scale=5e-3, h_event_adapt=True, theta_jac=3e-3, second_order=True)
    for rtol in (2e-5, 1e-5, 5e-6):
        T0, S0, W0, dE0, st0 = _passive(rtol, **base)
        T, S, W_g, dE, st = _passive(rtol, extrapolate=True, **base)
        err0 = max(abs(T0 - T_ref) / T_ref, abs(S0 - S_ref) / S_ref)
        err = max(abs(T - T_ref) / T_ref, abs(S - S_ref) / S_ref)
        assert err <= max(3.0 * err0, rtol), (rtol, err, err0)
        assert W_g == pytest.approx(Wg_ref, rel=max(1e-4, 3.0 * abs(W0 / Wg_ref - 1.0)))
        assert abs(dE - W_g) <= 1.5 * abs(dE_def - W_def), (rtol, dE - W_g)
        assert st['rhs_evals'] < 0.85 * st0['rhs_evals'], (rtol, st, st0)


# --- the second-order form of the Newton systems (Radau(second_order=True)) --------------

class SecondOrderOscillator(Oscillator):
    n_second = 1         # y[0] is a position, y[1] its rate


def test_second_order_form_solves_the_same_steps():
    # the Newton systems solved through the m x m matrix of the positions: the same
    # solution, to the tolerance, at the same cost in evaluations, on the oscillator and
    # on the walker (contact and swing)
    p = np.array([2.0])
    exact0 = np.cos(20.0)
    for rtol in (1e-5, 1e-9):
        out = []
        for model, so in ((Oscillator, False), (SecondOrderOscillator, True)):
            integ = Radau(model, rtol=rtol, hmax=1.0, second_order=so)
            integ.reset(0.0, [1.0, 0.0, 0.0], p)
            assert integ.advance(10.0, p).status == 0
            out.append((integ.y.copy(), integ.stats()['rhs_evals']))
        assert abs(out[1][0][0] - exact0) <= 2.0 * abs(out[0][0][0] - exact0) + 1e-12
        assert out[1][1] <= 1.05 * out[0][1]
    base = dict(atol_scale=5e-3, h_event_adapt=True)
    T_ref, S_ref, W_ref, *_ = _passive(1e-11)
    for rtol in (1e-6, 2e-5):
        T0, S0, W0, dE0, st0 = _passive(rtol, **base)
        T, S, W_g, dE, st = _passive(rtol, second_order=True, **base)
        err0 = max(abs(T0 - T_ref) / T_ref, abs(S0 - S_ref) / S_ref)
        err = max(abs(T - T_ref) / T_ref, abs(S - S_ref) / S_ref)
        assert err <= 1.5 * err0 + 0.1 * rtol, (rtol, err, err0)
        assert W_g == pytest.approx(W0, rel=10 * rtol)
        assert abs(st['rhs_evals'] - st0['rhs_evals']) <= 0.05 * st0['rhs_evals']


def test_second_order_form_is_refused_for_a_model_without_it():
    with pytest.raises(ValueError, match='n_second'):
        Radau(Oscillator, second_order=True)
    with pytest.raises(ValueError, match='n_second'):
        Radau(ProtheroRobinson, second_order=True)
