"""Passive dynamic walking reproduces the paper's Sect. 3.1 (Figs. 3 and 5)."""

import numpy as np
import pytest

from walker_sim.loop import stride_map
from walker_sim.loop.passive_gait import (continued_initial_state, default_initial_state,
                                          find_passive_gait)
from walker_sim.core.walker_params import WalkerParams


@pytest.fixture(scope='module')
def gaits():
    """Passive gaits on a small grid, computed once for the module."""
    out = {}
    for kh, slope in [(0.0, 1e-3), (0.0, 2.6e-3), (0.0, 5e-3), (2.5, 2.6e-3), (10.0, 2.6e-3),
                      (35.0, 2.6e-3)]:
        res = find_passive_gait(WalkerParams(slope=slope, hip_stiffness=kh))
        assert res.walks, (kh, slope, res.reason)
        out[(kh, slope)] = res
    return out


def test_default_gait_walks_100_strides():
    params = WalkerParams(slope=2.6e-3, hip_stiffness=0.0)
    y0, on_section, _ = default_initial_state(params)
    wr = stride_map.StrideSimulator(params, rtol=1e-8).walk(y0, 100, on_section=on_section)
    assert wr.walks, wr.reason
    assert len(wr.strides) == 100
    T = np.array([s.T for s in wr.strides])
    S = np.array([s.S for s in wr.strides])
    # a settled, symmetric gait: every stride the same, both half-strides equal
    assert np.ptp(T[-50:]) < 1e-6 and np.ptp(S[-50:]) < 1e-6
    last = wr.strides[-1]
    assert last.T1 == pytest.approx(last.T / 2, rel=1e-5)


def test_gait_is_stable_and_periodic(gaits):
    g = gaits[(0.0, 2.6e-3)].gait
    assert g.period == 1 and g.stable
    assert g.residual < 1e-9
    # on the section the legs are side by side, plumb to gravity: theta = slope
    assert g.z[1] == pytest.approx(2.6e-3, abs=5e-4)


def test_period_nearly_constant_over_slopes_while_speed_rises(gaits):
    gs = [gaits[(0.0, a)].gait for a in (1e-3, 2.6e-3, 5e-3)]
    T = [g.T for g in gs]
    v = [g.v for g in gs]
    assert max(T) / min(T) < 1.03           # Fig. 3: T almost invariant
    assert v[0] < v[1] < v[2]               # ... while v = S / T grows with the slope
    assert gs[0].S < gs[1].S < gs[2].S


def test_stride_frequency_rises_with_hip_stiffness_below_pendulum(gaits):
    ks = [0.0, 2.5, 10.0, 35.0]
    f = [1.0 / gaits[(k, 2.6e-3)].gait.T for k in ks]
    S = [gaits[(k, 2.6e-3)].gait.S for k in ks]
    fpend = [WalkerParams(hip_stiffness=k).pendulum_frequency() for k in ks]
    assert all(a < b for a, b in zip(f, f[1:]))          # Fig. 5: f_PDW rises with K_h
    assert all(a > b for a, b in zip(S, S[1:]))          # ... and S falls
    assert all(fi < fp for fi, fp in zip(f, fpend))      # ... below the free pendulum


def test_hip_stiffness_10_gives_two_strides_per_second(gaits):
    f = 1.0 / gaits[(10.0, 2.6e-3)].gait.T
    assert f == pytest.approx(2.0, abs=0.02)             # Sect. 3.2.3


def test_multipliers_slow_with_hip_springs(gaits):
    mu0 = np.max(np.abs(gaits[(0.0, 2.6e-3)].gait.multipliers))
    mu10 = np.max(np.abs(gaits[(10.0, 2.6e-3)].gait.multipliers))
    assert mu0 < 0.5 < mu10 < 1.0


def test_no_stable_gait_below_the_smallest_slope():
    # paper: no stable passive gait for slopes below 6.44e-4 rad
    res = find_passive_gait(WalkerParams(slope=4e-4, hip_stiffness=0.0), max_strides=60)
    assert not res.walks
    assert res.reason
    assert 'fall' in res.reason or 'stall' in res.reason or 'unstable' in res.reason


def test_multiplier_is_the_simulated_decay_rate():
    # the slow-coordinate Floquet multiplier equals the rate at which a perturbation of
    # the gait decays in simulation (the full six-coordinate differences did not: the
    # stiff contact makes the map rough in y_h, see loop/stride_map.py)
    params = WalkerParams(slope=6e-3, hip_stiffness=0.0)
    y0, _, _, err = continued_initial_state(params)
    assert err is None
    g = stride_map.find_passive_fixed_point(stride_map.StrideMap(params), stride_map.reduce_state(y0))
    mu = float(np.max(np.abs(g.multipliers)))
    z = g.z.copy()
    z[1] += 1e-4
    wr = stride_map.StrideSimulator(params, rtol=1e-10).walk(stride_map.full_state(z), 14,
                                                             on_section=True)
    d = [float(np.max(np.abs(s.z_end - g.z))) for s in wr.strides]
    assert d[-1] / d[-2] == pytest.approx(mu, abs=5e-3)
    assert 0.55 < mu < 0.62


@pytest.mark.slow
def test_steep_slope_is_reached_by_continuation_not_a_cold_start():
    # from the stored gait of slope 5e-3 a cold start on 1.05e-2 ends in 'chattering'
    # (the walker is thrown up, lands and comes to rest); followed over in slope steps it
    # walks there (chaotically, Fig. 4)
    params = WalkerParams(slope=1.05e-2, hip_stiffness=0.0)
    y_cold, on_section, _ = default_initial_state(params)
    cold = stride_map.StrideSimulator(params).walk(y_cold, 10, on_section=on_section)
    assert not cold.walks and 'chattering' in cold.reason
    y0, _, desc, err = continued_initial_state(params)
    assert err is None and 'continuation' in desc
    wr = stride_map.StrideSimulator(params).walk(y0, 20, on_section=True)
    assert wr.walks, wr.reason
