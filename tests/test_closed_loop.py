"""The walker driven by two CPGs (Sect. 3.2, 3.3): resonance tuning, speed control, the
sign of M_j, the two couplings and their convergence."""

import dataclasses
import json

import numpy as np
import pytest

from cpg_controller.core.cpg_params import CpgParams
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import coupled_model as cm
from walker_sim.core import walker_model as wm
from walker_sim.loop.coupled_model import CoupledModel
from walker_sim.core.gait_metrics import Crossing, StrideTracker, stride_metrics
from walker_sim.core.radau import Radau
from walker_sim.core.walker_params import WalkerParams


def config(kh, g_p=19.0, slope=0.0, **cpg):
    c = CpgParams(g_p=g_p, **cpg)
    return cl.LoopConfig(walker=WalkerParams(slope=slope, hip_stiffness=kh), cpg_right=c,
                         cpg_left=c)


@pytest.fixture(scope='module')
def kh10():
    cfg = config(10.0)
    y0, _ = cl.initial_walker_state(cfg)
    return cfg, y0


@pytest.fixture(scope='module')
def kh10_runs(kh10):
    """The paper's default case: level ground, K_h = 10, g_p = 19 (Sect. 3.2.3)."""
    cfg, y0 = kh10
    out = {}
    for name, kw in [('cont_tight', dict(coupling='continuous', rtol=1e-10)),
                     ('cont', dict(coupling='continuous')),
                     ('samp_1ms', dict(control_period=1e-3)),
                     ('samp_0.5ms', dict(control_period=5e-4)),
                     ('samp_0.25ms', dict(control_period=2.5e-4))]:
        out[name] = cl.run(dataclasses.replace(cfg, **kw), 10.0, y0=y0)
    return out


def _rel(a, b, key):
    return abs(getattr(a, key) / getattr(b, key) - 1.0)


@pytest.mark.slow
def test_resonance_tuning_on_level_ground(kh10_runs):
    # Sect. 3.2: the CPG walks the walker on level ground at its passive stride frequency
    # (K_h = 10: f_PDW = 1.999 1/s), the muscles doing almost only positive work
    r = kh10_runs['samp_1ms']
    assert r.walks, r.reason
    last = r.strides[-1]
    assert abs(last.f - 1.9988) < 0.02, last
    assert last.eta > 99.0
    assert 0.2 < last.S < 0.35
    for st in r.strides:
        assert st.W > 0.0 and st.E_exp >= st.W - 1e-15   # Eq. 1: eta <= 100 %
        assert st.W == st.W_r + st.W_l and st.E_exp == st.E_r + st.E_l
        assert st.E_m == pytest.approx(st.E_exp / (st.S * 1.08))


def test_the_literal_sign_of_m_makes_the_muscles_brake(kh10):
    # B.6 read literally (generalized force +M_j): negative work, and the walker stops
    cfg, y0 = kh10
    r = cl.run(dataclasses.replace(cfg, hip_moment_sign=1.0), 30.0, y0=y0)
    assert not r.walks and r.kind == 'stall', r.reason
    assert r.strides and all(st.W < 0.0 for st in r.strides[3:])
    assert r.strides[-1].S < 0.5 * r.strides[0].S


@pytest.mark.slow
def test_sampled_and_continuous_agree_and_converge_in_h(kh10_runs):
    ref = kh10_runs['cont_tight']
    n = len(ref.strides)
    assert n >= 18
    for name in ('cont', 'samp_1ms', 'samp_0.5ms', 'samp_0.25ms'):
        assert len(kh10_runs[name].strides) == n, name

    def worst(name, key):
        return max(_rel(a, b, key) for a, b in zip(kh10_runs[name].strides, ref.strides))

    # the continuous coupling converges with the tolerance (rtol 1e-8 against 1e-10)
    for key, tol in (('T', 1e-7), ('S', 1e-6), ('E_exp', 1e-5), ('eta', 1e-5)):
        assert worst('cont', key) < tol, key
    # the sampled coupling approaches it at first order in h (zero-order hold of M):
    # at h = 1 ms within 1e-4 in T and S, 5e-4 in E_exp; halving h halves the difference
    assert worst('samp_1ms', 'T') < 1e-4 and worst('samp_1ms', 'S') < 1e-4
    assert worst('samp_1ms', 'E_exp') < 5e-4 and worst('samp_1ms', 'eta') < 1e-4
    for key in ('T', 'S', 'E_exp'):
        e1, e2, e3 = (worst(nm, key) for nm in ('samp_1ms', 'samp_0.5ms', 'samp_0.25ms'))
        assert 1.6 < e1 / e2 < 2.5 and 1.6 < e2 / e3 < 2.5, (key, e1, e2, e3)


@pytest.mark.slow
def test_compiled_sampled_loop_is_the_per_period_computation(kh10):
    # the compiled loop and the per-period Python path with CpgStepper objects (what the
    # node graph runs) give the same numbers, bit for bit
    cfg, y0 = kh10
    cfg = dataclasses.replace(cfg, warmup=1.0)
    a = cl.run_sampled(cfg, 2.0, y0=y0, trace=True)
    b = cl.run_sampled(cfg, 2.0, y0=y0, trace=True, reference=True)
    assert len(a.strides) == len(b.strides) >= 3
    assert [s.as_dict() for s in a.strides] == [s.as_dict() for s in b.strides]
    for key in ('theta_r', 'omega_l', 'M_r', 'M_l'):
        assert np.array_equal(a.trace[key], b.trace[key]), key


@pytest.mark.slow
def test_both_legs_run_the_same_cpg(kh10):
    # the two CPGs start alike while the legs are in antiphase, so the gait starts a little
    # asymmetric; it settles into the symmetric gait: both hips do the same work and the
    # two half-strides are equal
    cfg, y0 = kh10
    r = cl.run(cfg, 100.0, y0=y0)
    assert r.walks, r.reason
    asym = [abs(s.W_l / s.W_r - 1.0) for s in r.strides]
    assert asym[0] > 0.05 and max(asym[-10:]) < 2e-3
    last = r.strides[-1]
    assert last.T1 == pytest.approx(last.T / 2, rel=1e-5)
    assert last.S1 == pytest.approx(last.S / 2, rel=1e-4)


def _mean(strides, key):
    return float(np.mean([getattr(s, key) for s in strides]))


@pytest.mark.slow
def test_speed_is_set_by_u0_at_the_resonance_frequency():
    # Sect. 3.3: K_h = 5, g_p = 20: u0 from 0.12 to 8.19 gives v from 0.28 to 0.75 m/s
    # and S from 0.20 to 0.54 m; the stride frequency stays near the passive walker's
    # (K_h = 5: f_PDW = 1.445 1/s). At u0 = 0.12 the gait converges (slowly: its slowest
    # multiplier is about 0.995 per stride); at u0 = 8.19, the top of the paper's range,
    # it alternates between a longer and a shorter stride with a slow beat (about 1 % in S)
    # here, so that case is judged on its mean over the last 60 strides
    slow = cl.run(config(5.0, g_p=20.0, u0=0.12), 1500.0, until_converged=1e-3)
    assert slow.walks and slow.converged, slow.reason
    st = slow.strides[-1]
    assert st.v == pytest.approx(0.28, abs=0.015) and st.S == pytest.approx(0.20, abs=0.01)
    assert abs(st.f / 1.4447 - 1.0) < 0.01 and st.eta > 99.9
    fast = cl.run(config(5.0, g_p=20.0, u0=8.19), 200.0)
    assert fast.walks, fast.reason
    tail = fast.strides[-60:]
    assert _mean(tail, 'v') == pytest.approx(0.75, abs=0.02)
    assert _mean(tail, 'S') == pytest.approx(0.54, abs=0.015)
    assert abs(_mean(tail, 'f') / 1.4447 - 1.0) < 0.05
    assert max(abs(s.S / _mean(tail, 'S') - 1.0) for s in tail) < 0.02


@pytest.mark.slow
def test_without_derivative_and_integral_feedback_eta_drops_at_high_frequency():
    # Fig. 8: at the highest stride frequency (K_h = 61.05, f_PDW = 4.84 1/s) the full
    # feedback keeps eta above 99 %; without g_d and g_i (and with the much larger g_p it
    # then needs to walk at all) the frequency is only slightly low but eta collapses
    full = cl.run(config(61.05, g_p=60.0), 60.0)
    bare = cl.run(config(61.05, g_p=1000.0, g_d=0.0, g_i=0.0), 60.0)
    assert full.walks and bare.walks, (full.reason, bare.reason)
    f, b = full.strides[-1], bare.strides[-1]
    assert f.eta > 99.0
    assert b.eta < 75.0
    assert abs(f.f / 4.84 - 1.0) < 0.01 and 0.95 < b.f / 4.84 < 1.0


def test_power_balance_of_the_coupled_model():
    # d(T + V)/dt = ground power + sum_j tau_j omega_j: the quadratures close the balance
    params = WalkerParams(slope=0.0, hip_stiffness=10.0)
    model = CoupledModel(params)
    c = CpgParams(g_p=19.0, tau_c=0.0)
    y0, _ = cl.initial_walker_state(config(10.0))
    y = CoupledModel.state(y0, [0.5, 0.2, 0.0, 0.1, 0.0], [0.0, 0.1, 0.4, 0.2, 0.0])
    p = model.param_vector(c, c, closed=True)
    integ = Radau(model, rtol=1e-10)
    integ.reset(0.0, y, p)
    e0 = model.walker.energy(CoupledModel.walker_state(y)).sum()
    res = integ.advance(1.5, p)
    assert res.status == 0
    y1 = integ.y
    e1 = model.walker.energy(CoupledModel.walker_state(y1)).sum()
    work = y1[cm.W_GROUND] + y1[cm.W_HIP_R] + y1[cm.W_HIP_L]
    assert abs(y1[cm.W_HIP_R]) > 1e-4          # the hips did work
    assert e1 - e0 == pytest.approx(work, abs=1e-8)
    assert y1[cm.E_ABS_R] >= abs(y1[cm.W_HIP_R])


def test_stride_metrics_from_crossings():
    tr = StrideTracker(total_mass=1.08)
    assert tr.add(Crossing(0.2, 1, 0.1, 0.0, 0.0, 0.0, 0.0)) is None   # starts stride 0
    assert tr.add(Crossing(0.45, -1, 0.23, 0.001, 0.0, 0.001, 0.0)) is None
    st = tr.add(Crossing(0.7, 1, 0.36, 0.002, 0.003, 0.0025, 0.0035))
    assert (st.index, st.T, st.T1) == (0, pytest.approx(0.5), pytest.approx(0.25))
    assert st.S == pytest.approx(0.26) and st.S1 == pytest.approx(0.13)
    assert st.W == pytest.approx(0.005) and st.E_exp == pytest.approx(0.006)
    assert st.eta == pytest.approx(100 * 5 / 6)
    assert st.E_m == pytest.approx(0.006 / (0.26 * 1.08))
    passive = stride_metrics(0, Crossing(0, 1, 0, 0, 0, 0, 0), Crossing(1, 1, 1, 0, 0, 0, 0),
                             1.08)
    assert np.isnan(passive.eta)      # no expenditure: efficiency undefined, not 0 or 100
    with pytest.raises(ValueError, match='must be positive'):
        stride_metrics(0, Crossing(1, 1, 0, 0, 0, 0, 0), Crossing(1, 1, 1, 0, 0, 0, 0), 1.0)


def test_bad_loop_configurations_are_refused():
    with pytest.raises(ValueError, match="coupling = 'fast'; allowed: sampled, continuous"):
        cl.LoopConfig(coupling='fast')
    with pytest.raises(ValueError, match='not a whole number of control periods'):
        cl.LoopConfig(warmup=1.0005)
    with pytest.raises(ValueError, match='not a whole number of control periods'):
        cl.run(dataclasses.replace(config(10.0), control_period=3e-3, warmup=0.6), 1.0,
               y0=wm.WalkerModel.state(y_h=1.0))


@pytest.mark.slow
def test_closed_loop_command(cpgwalk, tmp_path):
    png = tmp_path / 'loop.png'
    r = cpgwalk('closed-loop', '--hip-stiffness', '10', '--g-p', '19', '--u0', '1',
                '--duration', '5', '--warmup', '5', '--plot', str(png), '--json')
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ('walks', 'reason', 'converged', 'T', 'S', 'v', 'W', 'E_exp', 'eta', 'E_m',
                'strides'):
        assert key in d, key
    assert d['walks'] and len(d['strides']) >= 8
    assert d['T'] == d['strides'][-1]['T'] and 95.0 < d['eta'] <= 100.0
    assert png.stat().st_size > 10_000
    bad = cpgwalk('closed-loop', '--hip-stiffness', '10', '--tau-c', '0.0505')
    assert bad.returncode == 2 and 'not a whole number of control periods' in bad.stderr
    assert 'Traceback' not in bad.stderr
