"""Physics invariants of the walker model: energy, power balance, static sinking, params."""

import math

import numpy as np
import pytest

from walker_sim.loop import stride_map
from walker_sim.loop.passive_gait import default_initial_state
from walker_sim.core import walker_model as wm
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams


def _total_energy(model, y, p):
    return float(np.sum(model.energy(y, p)))


def test_energy_conserved_without_contact_and_moments():
    # high in the air the feet never touch: hip in free fall, legs swing as pendulums
    model = WalkerModel(WalkerParams(slope=0.05, hip_stiffness=7.0), fall_height=-1e9)
    p = model.param_vector()
    y0 = model.state(y_h=50.0, theta_r=0.4, theta_l=-0.3, vx_h=0.5, vy_h=3.0, omega_r=2.0,
                     omega_l=-1.0)
    e0 = _total_energy(model, y0, p)
    errs = []
    for rtol in (1e-6, 1e-9):
        integ = Radau(model, rtol=rtol)
        integ.reset(0.0, y0, p)
        worst = 0.0
        for t in np.linspace(0.2, 2.0, 10):
            integ.advance(t, p)
            worst = max(worst, abs(_total_energy(model, integ.y, p) - e0))
            assert integ.y[wm.W_GROUND] == 0.0
        errs.append(worst / abs(e0))
    assert errs[1] < 1e-9
    assert errs[1] < errs[0]


@pytest.mark.parametrize('tau', [(0.0, 0.0), (0.02, -0.015)])
def test_power_balance_during_walking(tau):
    """d(T+V)/dt = ground power + sum tau_j omega_j, integrated: E(t) - E(0) = W_g + W_hip."""
    params = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)
    model = WalkerModel(params)
    p = model.param_vector(*tau)
    y0, _, _ = default_initial_state(params)
    errs = []
    for rtol in (1e-6, 1e-9):
        integ = Radau(model, rtol=rtol)
        integ.reset(0.0, y0, p)
        e0 = _total_energy(model, y0, p)
        worst = 0.0
        for t in np.linspace(0.25, 3.0, 12):
            res = integ.advance(t, p)
            assert res.status == 0, res.message
            y = integ.y
            balance = (_total_energy(model, y, p) - e0
                       - y[wm.W_GROUND] - y[wm.W_HIP_R] - y[wm.W_HIP_L])
            worst = max(worst, abs(balance))
        # the ground does take out energy (heel strikes) and |W| >= |net W| per hip
        assert integ.y[wm.W_GROUND] < -1e-3
        assert integ.y[wm.E_ABS_R] >= abs(integ.y[wm.W_HIP_R]) - 1e-12
        errs.append(worst)
    assert errs[1] < 1e-8, errs
    assert errs[1] < errs[0]


def test_standing_still_feet_sink_by_mg_over_ky():
    params = WalkerParams(slope=0.0)
    model = WalkerModel(params)
    p = model.param_vector()
    # legs vertical, feet just above the ground: drop, settle on both feet
    integ = Radau(model, rtol=1e-9)
    integ.reset(0.0, model.state(y_h=1.0 + 1e-6), p)
    integ.advance(2.0, p)          # settling rate K_y / B_y = 10 1/s: e^-20 left
    feet = model.feet(integ.y)
    each = params.total_mass * params.gravity / (2 * params.ground_stiffness)
    assert feet[1] == pytest.approx(-each, rel=1e-6)
    assert feet[3] == pytest.approx(-each, rel=1e-6)
    assert model.stance_flags(integ.s) == (True, True)
    # energy: what went into the ground is what the walker lost
    e = np.sum(model.energy(integ.y, p) - model.energy(model.state(y_h=1.0 + 1e-6), p))
    assert e == pytest.approx(integ.y[wm.W_GROUND], abs=1e-12)


def test_stride_metrics_converge_with_tolerance():
    params = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)
    y0, _, _ = default_initial_state(params)
    z0 = stride_map.reduce_state(y0)
    ref_z, ref = stride_map.StrideMap(params, rtol=1e-12)(z0, 3)
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        _, st = stride_map.StrideMap(params, rtol=rtol)(z0, 3)
        errs.append(max(abs(st[-1].T - ref[-1].T) / ref[-1].T,
                        abs(st[-1].S - ref[-1].S) / ref[-1].S))
    assert errs[0] > errs[2]
    assert errs[1] < 1e-5
    assert errs[2] < 1e-7, errs


@pytest.mark.parametrize('field,value,needle', [
    ('hip_mass', -1.0, 'hip_mass = -1.0 is out of range'),
    ('slope', math.nan, 'slope = nan is not finite'),
    ('hip_stiffness', 'ten', "hip_stiffness = 'ten' is not a number"),
    ('ground_stiffness', 0.0, 'ground_stiffness = 0.0 is out of range'),
])
def test_bad_parameters_are_rejected_with_the_field_named(field, value, needle):
    with pytest.raises(ValueError) as err:
        WalkerParams(**{field: value})
    assert needle in str(err.value)
    assert 'allowed' in str(err.value)


def test_int_parameter_is_taken_as_float():
    assert WalkerParams(hip_stiffness=10).hip_stiffness == 10.0
    assert isinstance(WalkerParams(hip_stiffness=10).hip_stiffness, float)
