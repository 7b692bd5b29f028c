"""The Gait Sensitivity Norm (loop.gsn, loop.gait_sensitivity): its lifted system is the
gait's linearisation (the multipliers), and the norm is what a walk on rough ground of a
small sigma measures (std(step time) / std(floor-height difference))."""

import numpy as np
import pytest

from walker_sim.core.disturbance import Disturbance
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import disturbed, gsn, stride_map
from walker_sim.loop.gait_sensitivity import passive_gsn

PARAMS = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)
_CACHE = {}


def gait_and_gsn():
    if not _CACHE:
        from walker_sim.loop import passive_gait
        g = passive_gait.find_passive_gait(PARAMS, max_strides=150).gait
        _CACHE['g'] = (g, passive_gsn(PARAMS, g.z))
    return _CACHE['g']


def test_the_lifted_system_has_the_gait_s_multipliers_and_its_strides():
    g, res = gait_and_gsn()
    mu = np.sort(np.abs(np.linalg.eigvals(res.system.A)))[::-1]
    gm = np.sort(np.abs(g.multipliers))[::-1]
    assert mu[0] == pytest.approx(gm[0], abs=1e-5) and mu[1] == pytest.approx(gm[1], abs=1e-4)
    assert np.all(mu[3:] < 1e-12)       # the leftovers of the step across the boundary
    nom = res.system.nominal
    assert nom[0] + nom[1] == pytest.approx(g.T, rel=1e-9)      # two steps, one stride
    assert nom[2] == pytest.approx(g.S, rel=1e-6) and nom[4] == pytest.approx(g.v, rel=1e-6)
    assert set(res.norms) == set(gsn.INDICATORS) and min(res.norms.values()) > 0.0


def _linear_ratio_spread(system, n_strides, reps=300, seed=0):
    """The sampling spread of std(step time deviation) / sigma over n_strides strides of
    the lifted system driven by white noise (what the walk's estimate scatters by)."""
    rng = np.random.default_rng(seed)
    r = [np.std(gsn.linear_response(system, rng.standard_normal(2 * n_strides))[:, :2])
         for _ in range(reps)]
    return float(np.std(r))


def _rough_walk(n, seed, sigma=3e-5):
    """(step-time deviations from the gait, the lifted system's response to the same
    floor, the floor differences) of n strides on rough ground from the gait."""
    g, res = gait_and_gsn()
    dw = disturbed.walk(PARAMS, stride_map.full_state(g.z), n,
                        Disturbance(rough=sigma, seed=seed), period_hint=g.T)
    assert dw.walks
    times = np.array([s.time for s in dw.steps])
    e = np.array(dw.differences)[:2 * n]
    # step j ends at footfall j + 1; the lifted outputs are per footfall (right, left)
    lin = gsn.linear_response(res.system, e)[:, :2].ravel()[1:1 + len(times)]
    nominal = np.tile(res.system.nominal[:2], n)[1:1 + len(times)]
    return times - nominal, lin, e


def test_rough_ground_of_small_sigma_follows_the_lifted_system():
    """sigma = 3e-5 m is linear: the walk's step times follow the lifted system's
    response to the same floor to 2 % of their spread (the second-order terms: measured
    about sigma / 1e-3 m of it)."""
    dev, lin, _ = _rough_walk(60, 3)
    assert np.sqrt(np.mean((dev - lin) ** 2)) < 0.02 * np.std(lin)



def test_a_period_2_gait_is_walked_and_its_gsn_refused_in_one_line(capsys):
    """Slope 1e-2 at K_h = 0: the passive gait is period 2 (docs/science/results.md). The
    gait is the result (exit 0, as documented); `gsn` has null norms and the reason, and
    stderr says it once."""
    import json
    from walker_sim.cli.main import main
    code = main(['passive', '--slope', '1e-2', '--gsn', '--json'])
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert code == 0 and d['walks'] and d['period'] == 2
    assert {k: d['gsn'][k] for k in gsn.INDICATORS} == dict.fromkeys(gsn.INDICATORS)
    assert 'period 2' in d['gsn']['reason'] and 'period-1 gaits only' in d['gsn']['reason']
    assert err.splitlines() == ['cpgwalk: --gsn: none: %s' % d['gsn']['reason']]


def test_without_a_periodic_gait_the_gsn_says_why():
    from types import SimpleNamespace as NS
    from walker_sim.cli.commands.passive import _gsn
    assert _gsn(NS(gait=None, aperiodic=True), PARAMS)['reason'] == (
        'no periodic gait: the walk is aperiodic')
    assert _gsn(NS(gait=None, aperiodic=False), PARAMS) == dict(
        dict.fromkeys(gsn.INDICATORS), reason='no gait')

@pytest.mark.slow
def test_the_gsn_is_what_rough_ground_of_small_sigma_measures():
    """300 strides (600 steps) of sigma = 3e-5 m give the ratio std(step time) / sigma
    to a spread s that the lifted system itself tells (the slow mode, multiplier 0.954,
    correlates the steps over ~20 strides: s is about 4 % here, measured 16.10 against
    16.54 s/m); the walk's ratio is
    within 4 s of the GSN (a chance of 6e-5 of failing for a right norm)."""
    _, res = gait_and_gsn()
    n = 300
    dev, lin, e = _rough_walk(n, 11)
    assert np.sqrt(np.mean((dev - lin) ** 2)) < 0.02 * np.std(lin)
    ratio = np.std(dev) / np.std(e)
    spread = _linear_ratio_spread(res.system, n)
    assert 0.01 < spread / res.norms['step_time'] < 0.1
    assert abs(ratio - res.norms['step_time']) < 4.0 * spread, (ratio, res.norms, spread)


def test_an_unstable_system_has_no_norm():
    _, res = gait_and_gsn()
    sys = gsn.LiftedSystem(1.01 * np.eye(2), np.ones((2, 2)), np.ones((6, 2)),
                           np.zeros((6, 2)), np.ones(6), res.system.base)
    assert gsn.gait_sensitivity(sys) is None


@pytest.mark.slow
def test_the_sampled_loop_on_rough_ground_follows_the_coupled_lifted_system():
    """The closed loop's GSN is the continuous coupling's (its stride map with the floor
    levels); the sampled coupling on rough ground of sigma = 3e-5 m, less the same run
    without it, follows that lifted system's response to the same floor to 3 % rms
    (measured 1.3 %: the sampled coupling's O(h) difference and the transient it is still
    on 20 s after the warm start). Also the disturbed coupled map with e = 0 is the
    undisturbed one to the bit."""
    from cpg_controller.core.cpg_params import CpgParams
    from walker_sim.loop import closed_loop as cl
    from walker_sim.loop import coupled_fixed_point as fp
    from walker_sim.loop.disturbed_coupled import DisturbedCoupledStrideMap
    from walker_sim.loop.gait_sensitivity import coupled_gsn
    cpg = CpgParams(g_p=19.0, u0=1.0)
    cfg = cl.LoopConfig(walker=WalkerParams(hip_stiffness=10.0, slope=0.0), cpg_right=cpg,
                        cpg_left=cpg)
    fixed = fp.closed_loop_fixed_point(cfg)
    # (against the plain map from the same samples: the fixed point's own stride is taken
    # on the exact history of its orbit, which a map loading z alone does not have)
    a = DisturbedCoupledStrideMap(cfg).disturbed_stride(fixed.z)
    assert a.z_end.tobytes() == fp.CoupledStrideMap(cfg).stride(fixed.z).z_end.tobytes()
    res = coupled_gsn(cfg, fixed.z)
    mu = np.sort(np.abs(np.linalg.eigvals(res.system.A)))[::-1]
    assert mu[0] == pytest.approx(fixed.abs_multipliers[0], abs=1e-5)
    sigma = 3e-5
    plain = cl.run(cfg, 60.0, steps=True)
    rough = cl.run(cfg, 60.0, disturbance=Disturbance(rough=sigma, seed=4))
    assert plain.walks and rough.walks
    t0 = rough.strides[0].t_start
    d = np.array([y.time - x.time for x, y in zip(
        [s for s in plain.steps if s.t_start + s.time > t0],
        [s for s in rough.steps if s.t_start + s.time > t0])])
    e = np.array(rough.floor_differences)
    lin = gsn.linear_response(res.system, e[:2 * (len(e) // 2)])[:, :2].ravel()
    # the first step after stride 0's crossing that the run reports ends at footfall 1
    m = min(len(d), len(lin) - 1)
    assert m > 200
    assert np.sqrt(np.mean((d[:m] - lin[1:m + 1]) ** 2)) < 0.03 * np.std(lin[1:m + 1])
