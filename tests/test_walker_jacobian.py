"""The walker's analytic Jacobian (walker_kernels.walker_jacobian) and Radau's opt-in
``analytic_jac``, which uses a model's Jacobian instead of forward differences."""

import numpy as np
import pytest
from numba import njit

from walker_sim.core import walker_kernels as wk
from walker_sim.core import walker_model as wm
from walker_sim.core.radau import Radau
from walker_sim.core.radau_kernels import EVENTS_SIG, JAC_SIG, KEY_SIG, RHS_SIG
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop.passive_gait import default_initial_state

from helpers import passive_walk

PARAMS = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)

# the contact modes as frozen signs of the switching functions (foot height, omega -
# omega_G, foot vertical speed per leg; stance: the first two negative, the damper: the
# third too), named by what acts on each leg
MODES = {
    'swing': (1, 1, 1, 1, 1, 1),
    'right stance': (-1, -1, 1, 1, 1, 1),
    'right stance+damper': (-1, -1, -1, 1, 1, 1),
    'left stance+damper': (1, 1, 1, -1, -1, -1),
    'both stance': (-1, -1, 1, -1, -1, 1),
    'both stance+damper': (-1, -1, -1, -1, -1, -1),
    # foot below the ground but omega above omega_G: no stance, so no force either
    'below ground, no stance': (-1, 1, -1, -1, 1, -1),
}


def _signs(mode):
    s = np.ones(wm.N_EVENTS)
    s[:6] = MODES[mode]
    return s


def _random_state(rng):
    # near the ground (the contact forces of order m g up to 1e5 N), angles over +-0.6 rad,
    # and non-zero quadratures (which nothing depends on)
    y = np.zeros(wm.N_STATE)
    y[:wm.N_DYN] = [rng.normal(), 0.995 + 0.01 * rng.random(), 0.3 * rng.normal(),
                    0.3 * rng.normal(), rng.normal(), 0.2 * rng.normal(), rng.normal(),
                    rng.normal()]
    y[wm.N_DYN:] = rng.normal(size=wm.N_STATE - wm.N_DYN)
    return y


def _rhs(y, p, s):
    out = np.zeros(wm.N_STATE)
    wk.walker_rhs(0.0, np.ascontiguousarray(y), p, s, out)
    return out


def _central_jacobian(y, p, s):
    """Central differences with one Richardson step (error O(d^4)): about 1e-12 of each
    row's scale at d = 1e-3, far below any wrong term of the Jacobian."""
    n = len(y)
    jac = np.zeros((n, n))
    for j in range(n):
        d = 1e-3 * max(1.0, abs(y[j]))
        cols = []
        for dd in (d, 0.5 * d):
            yp, ym = y.copy(), y.copy()
            yp[j] += dd
            ym[j] -= dd
            cols.append((_rhs(yp, p, s) - _rhs(ym, p, s)) / (2.0 * dd))
        jac[:, j] = (4.0 * cols[1] - cols[0]) / 3.0
    return jac


def _analytic(y, p, s):
    jac = np.full((len(y), len(y)), np.nan)       # every entry must be written
    wk.walker_jacobian(0.0, np.ascontiguousarray(y), p, s, jac)
    return jac


def _rel_dev(jac, ref):
    # entrywise deviation in units of the row's largest entry (rows differ by 1e5 in
    # scale: the contact force against the swing dynamics)
    scale = np.abs(ref).max(axis=1, keepdims=True)
    scale[scale == 0.0] = 1.0
    return float(np.max(np.abs(jac - ref) / scale))


@pytest.mark.parametrize('mode', sorted(MODES))
def test_jacobian_matches_central_differences_in_every_contact_mode(mode):
    model = WalkerModel(PARAMS)
    rng = np.random.default_rng(sorted(MODES).index(mode))
    s = _signs(mode)
    for _ in range(5):
        # hip inputs non-zero, so the quadrature rows of the hip work are exercised too
        p = model.param_vector(tau_r=rng.normal(), tau_l=rng.normal())
        y = _random_state(rng)
        jac = _analytic(y, p, s)
        ref = _central_jacobian(y, p, s)
        assert np.all(np.isfinite(jac))
        assert _rel_dev(jac, ref) < 1e-9, (mode, _rel_dev(jac, ref))
        # structurally zero: the column of x_h and those of the quadratures, exactly
        assert np.all(jac[:, wm.X_H] == 0.0) and np.all(jac[:, wm.N_DYN:] == 0.0)


def test_the_comparison_tells_the_contact_modes_apart():
    # the check above can fail: each mode's Jacobian is far (> 1e-3 of a row's scale)
    # from the differences of any other mode with a different force at the same state
    # (the contact terms are 1e5 times the swing's, the damper B_y / K_y = 1e-2 s)
    model = WalkerModel(PARAMS)
    rng = np.random.default_rng(7)
    p = model.param_vector(tau_r=0.3, tau_l=-0.2)
    y = _random_state(rng)
    modes = [m for m in sorted(MODES) if m != 'below ground, no stance']
    refs = {m: _central_jacobian(y, p, _signs(m)) for m in modes}
    for a in modes:
        for b in modes:
            dev = _rel_dev(_analytic(y, p, _signs(a)), refs[b])
            if a == b:
                assert dev < 1e-9, (a, dev)
            else:
                assert dev > 1e-3, (a, b, dev)


def test_analytic_jacobian_integrates_the_same_gait():
    """The defaults with and without analytic_jac at a tight tolerance: the same steps and
    Jacobians (the forward differences are that good), the same gait to far below rtol,
    and exactly n_dyn = 8 fewer evaluations per Jacobian."""
    rtol = 1e-9
    T0, S0, W0, dE0, st0 = passive_walk(rtol)
    T, S, W_g, dE, st = passive_walk(rtol, analytic_jac=True)
    assert abs(T - T0) <= 1e-3 * rtol * T0 and abs(S - S0) <= 1e-3 * rtol * S0, (T - T0,
                                                                                  S - S0)
    assert W_g == pytest.approx(W0, rel=1e-3 * rtol)
    assert abs(dE - W_g) <= 2.0 * abs(dE0 - W0) + 1e-12
    for key in ('steps', 'rejected', 'jacobians', 'newton_failures', 'events'):
        assert st[key] == st0[key], (key, st, st0)
    assert st0['rhs_evals'] - st['rhs_evals'] == wm.N_DYN * st['jacobians'], (st, st0)


def test_analytic_jacobian_keeps_the_passive_gait_and_the_energy_balance():
    """The passive benchmark's 'after' setting (bench.passive.AFTER_OPTS: analytic_jac
    among them) against the same with forward differences: T, S and the ground dissipation
    W_g as close to the rtol 1e-11 reference (within rtol), the power balance
    E(t) - E(0) = W_g (passive walker) as good as with the defaults at rtol 1e-6, and at
    least 20 % fewer right-hand side evaluations."""
    from walker_sim.bench.passive import AFTER_OPTS
    assert AFTER_OPTS.get('analytic_jac') is True
    T_ref, S_ref, Wg_ref, _, _ = passive_walk(1e-11)
    *_, W_def, dE_def, _ = passive_walk(1e-6)
    fd = dict(AFTER_OPTS, analytic_jac=False)
    for rtol in (2e-5, 1e-5, 5e-6):
        T0, S0, W0, dE0, st0 = passive_walk(rtol, **fd)
        T, S, W_g, dE, st = passive_walk(rtol, **AFTER_OPTS)
        err0 = max(abs(T0 - T_ref) / T_ref, abs(S0 - S_ref) / S_ref)
        err = max(abs(T - T_ref) / T_ref, abs(S - S_ref) / S_ref)
        assert abs(err - err0) <= 0.1 * rtol, (rtol, err, err0)
        assert abs(W_g - W0) <= 0.1 * rtol * abs(Wg_ref), (rtol, W_g, W0)
        assert abs(dE - W_g) <= 1.5 * abs(dE_def - W_def), (rtol, dE - W_g)
        assert st['rhs_evals'] < 0.8 * st0['rhs_evals'], (rtol, st, st0)


def test_bench_jacobian_comparison_pairs_the_same_steps():
    # python -m walker_sim.bench.passive --quick (the README's comparison): at
    # each after tolerance the two rows solve the same steps, the analytic one with
    # n_dyn = 8 fewer evaluations per Jacobian
    from walker_sim.bench.passive import AFTER, jacobian_comparison
    rows = jacobian_comparison(quick=True)['rows']
    assert len(rows) == 2 * len(AFTER)
    for fd, aj in zip(rows[0::2], rows[1::2]):
        assert not fd['opts']['analytic_jac'] and aj['opts']['analytic_jac']
        assert fd['opts']['rtol'] == aj['opts']['rtol']
        for key in ('steps', 'rejected', 'newton_failures', 'jacobians', 'strides'):
            assert aj[key] == fd[key], (key, aj, fd)
        assert fd['rhs_evals'] - aj['rhs_evals'] == wm.N_DYN * aj['jacobians']
        assert aj['err'] == pytest.approx(fd['err'], rel=1e-3, abs=1e-9)


def test_every_entry_point_uses_the_jacobian_and_gives_the_same_steps():
    # advance and advance_period (walker_sim's per-period path), each free and bound
    # (walker_integrate_jac: the functions bound at compile time), with analytic_jac: the
    # same integrator, so the same result to the bit, and all of them without the forward
    # differences' n_dyn evaluations per Jacobian
    model = WalkerModel(PARAMS)
    p = model.param_vector()
    y0, _, _ = default_initial_state(PARAMS)
    out = {}
    for aj in (False, True):
        for bound in (False, True):
            for per_period in (False, True):
                integ = Radau(model, rtol=1e-7, analytic_jac=aj, bound=bound)
                integ.reset(0.0, y0, p)
                for k in range(1, 101):     # in short calls, as the walker node does
                    if per_period:
                        assert integ.advance_period(0.01 * k, p)[0] == 0
                    else:
                        assert integ.advance(0.01 * k, p).status == 0
                out[aj, bound, per_period] = (integ.y.copy(), integ.stats())
    y_ref, st_ref = out[True, False, False]
    assert st_ref['events'] > 2                      # through impacts
    for key, (y, st) in out.items():
        if key[0]:
            assert np.array_equal(y, y_ref) and st == st_ref, key
        else:
            assert st['rhs_evals'] - st_ref['rhs_evals'] == wm.N_DYN * st['jacobians'], key


# --- a small model with and without its Jacobian ------------------------------------------
@njit(RHS_SIG, cache=True)
def pend_rhs(t, y, p, s, out):
    # a damped pendulum, plus the quadrature of its angle squared; p = [w^2, c]
    out[0] = y[1]
    out[1] = -p[0] * np.sin(y[0]) - p[1] * y[1]
    out[2] = y[0] * y[0]


@njit(JAC_SIG, cache=True)
def pend_jac(t, y, p, s, jac):
    for i in range(3):
        for j in range(3):
            jac[i, j] = 0.0
    jac[0, 1] = 1.0
    jac[1, 0] = -p[0] * np.cos(y[0])
    jac[1, 1] = -p[1]
    jac[2, 0] = 2.0 * y[0]


@njit(EVENTS_SIG, cache=True)
def pend_events(t, y, p, g):
    g[0] = y[0]


@njit(KEY_SIG, cache=True)
def pend_key(s):
    return 0


class Pendulum:
    rhs, events, mode_key = pend_rhs, pend_events, pend_key
    n_state, n_dyn, n_err = 3, 2, 3
    event_kind = np.array([1])
    event_dir = np.array([0])
    atol = np.ones(3)


class PendulumWithJacobian(Pendulum):
    jacobian = pend_jac


def test_analytic_jac_on_another_model_gives_the_same_solution():
    p = np.array([100.0, 0.5])
    out = []
    for model, aj in ((Pendulum, False), (PendulumWithJacobian, True)):
        integ = Radau(model, rtol=1e-8, hmax=1.0, analytic_jac=aj)
        integ.reset(0.0, [1.0, 0.0, 0.0], p)
        res = integ.advance(5.0, p)
        assert res.status == 0 and len(res.event_t) > 10
        out.append((integ.y.copy(), res.event_t.copy(), integ.stats()))
    (y0, ev0, st0), (y1, ev1, st1) = out
    assert np.allclose(y1, y0, rtol=1e-7, atol=1e-9) and np.allclose(ev1, ev0, atol=1e-9)
    assert st1['jacobians'] > 0 and st1['rhs_evals'] < st0['rhs_evals']


def test_analytic_jac_is_refused_for_a_model_without_a_jacobian():
    with pytest.raises(ValueError, match='analytic_jac needs a model with a compiled '
                                         r'jacobian.*\(Pendulum\) has none.*analytic_jac=False'):
        Radau(Pendulum, analytic_jac=True)
    Radau(Pendulum)                                  # the default: forward differences
    Radau(PendulumWithJacobian, analytic_jac=True)
