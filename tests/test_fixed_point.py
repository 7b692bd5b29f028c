"""Fixed points of the closed loop's stride map (continuous coupling, ``loop.coupled_*``):
the converged transient, the Floquet multipliers against finite perturbations, the map at
its fixed point, the history spacing, the continuation, refusals and the command."""

import dataclasses
import json
import math

import numpy as np
import pytest

from walker_sim.loop import closed_loop as cl
from walker_sim.loop import coupled_fixed_point as fp
from walker_sim.loop import coupled_newton as cn
from walker_sim.loop import coupled_stride_map as csm

PAPER = cl.LoopConfig()          # level ground, K_h = 10, g_p = 19, u0 = 1, tau_c = 50 ms


def rel(a, b):
    return abs(a / b - 1.0)


@pytest.fixture(scope='module')
def paper_fp():
    """The paper's default gait (Sect. 3.2.3) as a fixed point, from its warm start."""
    return fp.closed_loop_fixed_point(PAPER)


@pytest.fixture(scope='module')
def smap():
    return csm.CoupledStrideMap(PAPER)


@pytest.mark.slow
def test_fixed_point_is_the_converged_transient_in_fewer_seconds(paper_fp):
    r = paper_fp
    assert r.stable and r.residual < 1e-8, r.summary()
    assert abs(r.f - 1.9943) < 1e-3 and r.eta > 99.99
    tr = cl.run(dataclasses.replace(PAPER, coupling='continuous'), 600.0,
                until_converged=1e-6)
    assert tr.walks and tr.converged, tr.reason
    last = tr.last
    print('\nfixed point: T %.9f S %.9f eta %.6f, %.1f s simulated; transient: T %.9f '
          'S %.9f eta %.6f, %.1f s simulated' % (r.T, r.S, r.eta, r.seconds_simulated,
                                                 last.T, last.S, last.eta, tr.t_end))
    for key in ('T', 'S', 'eta'):
        assert rel(getattr(last, key), getattr(r, key)) < 1e-5, key
    # the slow mode the transient has to wait out is the largest multiplier
    s = np.diff([st.S for st in tr.strides])
    assert abs(np.median(s[61:161] / s[60:160]) - r.abs_multipliers[0]) < 2e-3
    assert r.seconds_simulated < 0.7 * tr.t_end


@pytest.mark.slow
def test_largest_multiplier_is_the_growth_of_a_perturbation(paper_fp, smap):
    z = paper_fp.z
    sc = smap.layout.scales(z)
    w, v = np.linalg.eig(paper_fp.jacobian)
    k = int(np.argmax(np.abs(w)))
    assert abs(w[k].imag) == 0.0
    mu = abs(w[k])
    # along its eigenvector the nonlinear map shrinks a small deviation by |mu| per stride
    d = np.real(v[:, k])
    d *= 1e-4 / np.max(np.abs(d) / sc)
    zk = z + d
    dev = [np.linalg.norm(d / sc)]
    for _ in range(4):
        zk, _ = smap(zk)
        dev.append(np.linalg.norm((zk - z) / sc))
    ratios = np.array(dev[1:]) / np.array(dev[:-1])
    print('\n|mu|max %.5f, deviation ratios %s' % (mu, np.round(ratios, 5)))
    assert np.all(np.abs(ratios - mu) < 3e-3), ratios
    # and a deviation in any direction goes as the Jacobian says (J^3 d after 3 strides)
    d = np.zeros_like(z)
    d[2], d[4], d[csm.Z_CPG_R] = 1e-4 * sc[2], -1e-4 * sc[4], 1e-4 * sc[csm.Z_CPG_R]
    z3, _ = smap(z + d, 3)
    pred = np.linalg.matrix_power(paper_fp.jacobian, 3) @ d
    err = np.linalg.norm((z3 - z - pred) / sc) / np.linalg.norm(pred / sc)
    assert err < 2e-2, err


@pytest.mark.slow
def test_the_map_returns_its_fixed_point(paper_fp, smap):
    z = paper_fp.z
    smap.keep_reference(z)      # the exact history the fixed point is solved on
    st = smap.stride(z)
    res = np.max(np.abs(st.z_end - z) / smap.layout.scales(z))
    assert res < 1e-8, res
    for key in ('T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
        assert rel(getattr(st.metrics, key), getattr(paper_fp, key)) < 1e-8, key
    z3, strides = smap(z, 3)
    assert np.max(np.abs(z3 - z) / smap.layout.scales(z)) < 1e-8
    assert max(abs(s.metrics.T - paper_fp.T) for s in strides) < 1e-9
    # the half-stride: the symmetric gait's left leg passes half way
    assert abs(paper_fp.T1 / paper_fp.T - 0.5) < 1e-3


@pytest.mark.slow
def test_both_jacobian_strategies_find_the_same_fixed_point(paper_fp, smap):
    """The figures' Krylov Newton started at the command's fixed point, with its scaled
    Jacobian carried, has nothing left to do, and its multipliers (eigenvalues of the full
    scaled Jacobian) are those of the forward path (of the unscaled one) on the same map.
    The command's own come from the map of its previous pass on the exact history, whose
    reference differs in the last digits: the same to the forward differences' noise (the
    map's 5e-10 over a step of 1e-5; measured 4e-6 for the largest three, 5e-5 for the
    complex pair after them)."""
    z = paper_fp.z
    sc = smap.layout.scales(z)
    assert paper_fp.method == 'forward' and np.array_equal(paper_fp.scales, sc)
    assert np.array_equal(paper_fp.A, (paper_fp.jacobian * sc[None, :]) / sc[:, None])
    smap.keep_reference(z)      # the exact history the fixed point is solved on
    f = cn.closed_loop_newton(smap, z)
    assert f.newton_iterations == 0 and f.jacobians == 1
    r = cn.closed_loop_newton(smap, z, 'krylov', A0=f.A)
    assert r.method == 'krylov' and r.newton_iterations == 0 and r.newton_strides == 1
    assert r.residual == f.residual < 1e-8 and r.jacobians == 1
    assert r.strides_simulated == len(z) + 1 and r.jacobian is None
    assert np.allclose(r.multipliers[:6], f.multipliers[:6], rtol=0, atol=1e-9)
    assert np.allclose(r.multipliers[:3], paper_fp.multipliers[:3], rtol=0, atol=2e-5)
    assert r.stable is True and r.mu_max == pytest.approx(paper_fp.abs_multipliers[0],
                                                          abs=2e-5)
    with pytest.raises(ValueError, match="allow only 'start'"):
        cn.closed_loop_newton(smap, z, 'krylov', scales='iterate')
    with pytest.raises(ValueError, match="allowed: 'forward', 'krylov'"):
        cn.closed_loop_newton(smap, z, 'broyden')


@pytest.mark.slow
def test_fixed_point_converges_as_the_history_spacing_halves(paper_fp):
    # the fixed points of the samples interpolated alone (exact_history=False): linear
    # history is second order in the spacing, cubic about fourth order, and the cubic
    # 2.5 ms one within 2e-7 of the default fixed point (on the orbit's exact history)
    lin = [fp.closed_loop_fixed_point(PAPER, start=paper_fp, spacing=h, exact_history=False,
                                      interpolation='linear') for h in (0.01, 0.005, 0.0025)]
    e = [rel(r.S, paper_fp.S) for r in lin]
    print('\nlinear history, S error at h = 10, 5, 2.5 ms: %s' % e)
    assert 3.2 < e[0] / e[1] < 4.8 and 3.2 < e[1] / e[2] < 4.8, e
    cub = [fp.closed_loop_fixed_point(PAPER, start=paper_fp, spacing=h, exact_history=False)
           for h in (0.01, 0.0025)]
    e_cub = [rel(cub[0].S, cub[1].S), rel(paper_fp.S, cub[1].S)]
    print('cubic history, S difference to h = 2.5 ms at h = 10, 5 ms: %s' % e_cub)
    assert e_cub[0] < 2e-6 and e_cub[1] < 2e-7 and e_cub[0] / e_cub[1] > 8.0, e_cub
    for r in lin + cub:
        assert abs(r.abs_multipliers[0] - paper_fp.abs_multipliers[0]) < 2e-3


@pytest.mark.slow
def test_continuation_in_u0_and_tau_c(paper_fp):
    seen = []
    pts = fp.continue_fixed_points(PAPER, 'u0', [1.5, 2.0], start=paper_fp,
                                   on_point=seen.append)
    assert [p.value for p in pts] == [1.5, 2.0] and seen == pts
    assert all(p.ok and p.result.stable for p in pts), [p.reason for p in pts]
    # speed control (Sect. 3.3): u0 lengthens the stride at about the same frequency
    v = [paper_fp.v] + [p.result.v for p in pts]
    assert v[0] < v[1] < v[2]
    assert all(abs(p.result.f / paper_fp.f - 1.0) < 0.02 for p in pts)
    assert all(p.result.seconds_start == 0.0 for p in pts)        # no warm start
    # a longer delay: one more sample per channel, the history resampled from the orbit
    (p,) = fp.continue_fixed_points(PAPER, 'tau_c', [0.055], start=paper_fp)
    assert p.ok, p.reason
    r = p.result
    assert r.layout.n_delay == 11 and r.config.cpg_left.tau_c == 0.055
    m = csm.CoupledStrideMap(r.config)
    m.keep_reference(r.z)
    assert np.max(np.abs(m.stride(r.z).z_end - r.z) / m.layout.scales(r.z)) < 1e-8


def test_bad_inputs_are_refused(smap):
    with pytest.raises(ValueError, match='not a whole number of history spacings'):
        csm.CoupledStrideMap(PAPER, spacing=0.003)
    with pytest.raises(ValueError, match='must be a positive number'):
        csm.CoupledStrideMap(PAPER, spacing=-1.0)
    with pytest.raises(ValueError, match="allowed: 'cubic', 'linear'"):
        csm.CoupledStrideMap(PAPER, interpolation='spline')
    with pytest.raises(ValueError, match='rtol'):
        csm.CoupledStrideMap(PAPER, rtol=1.0)
    with pytest.raises(TypeError, match='LoopConfig'):
        csm.CoupledStrideMap(PAPER.walker)
    with pytest.raises(ValueError, match=r'expected \(56,\) for N = 10'):
        smap.stride(np.zeros(16))
    with pytest.raises(ValueError, match='not finite'):
        smap.stride(np.full(56, math.nan))
    with pytest.raises(ValueError, match='start has shape'):
        fp.closed_loop_fixed_point(PAPER, start=np.zeros(3))
    with pytest.raises(ValueError, match="'beta' cannot be followed; allowed: hip_stiffness"):
        fp.continue_fixed_points(PAPER, 'beta', [2.0])
    with pytest.raises(ValueError, match='hip_stiffness'):
        fp.continue_fixed_points(PAPER, 'K_h', [10.0, -1.0])
    with pytest.raises(ValueError, match='u0'):
        fp.with_parameter(PAPER, 'u0', math.nan)
    with pytest.raises(ValueError, match='not a whole number of history spacings'):
        fp.continue_fixed_points(PAPER, 'tau_c', [0.0505], spacing=0.005)


def test_no_gait_is_an_error_with_the_reason():
    # the literal sign of M_j brakes the legs: the walker stalls, there is no gait
    cfg = dataclasses.replace(PAPER, hip_moment_sign=1.0)
    with pytest.raises(cn.FixedPointError, match='no gait to start from: stall') as e:
        fp.closed_loop_fixed_point(cfg)
    assert e.value.seconds_simulated > 20.0


@pytest.mark.slow
def test_fixed_point_command(cpgwalk):
    r = cpgwalk('closed-loop', '--fixed-point', '--json')
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ('walks', 'reason', 'converged', 'T', 'S', 'v', 'f', 'W', 'E_exp', 'eta',
                'E_m', 'strides', 'params', 'wall_seconds', 'multipliers', 'stable',
                'seconds_simulated'):
        assert key in d, key
    assert d['walks'] and d['stable'] and d['converged'] and d['reason'] == ''
    mu = d['multipliers']
    assert mu == sorted(mu, reverse=True) and 0.9 < mu[0] < 1.0
    assert abs(d['f'] - 1.9943) < 1e-3 and d['T'] == d['strides'][0]['T']
    assert d['params']['g_p'] == 19.0 and d['coupling'] == 'continuous'
    for args, text in ((('--history-spacing', '0.003'), 'not a whole number of history'),
                       (('--plot', 'x.png'), 'not available with --fixed-point')):
        bad = cpgwalk('closed-loop', '--fixed-point', *args)
        assert bad.returncode == 2 and text in bad.stderr, bad.stderr
        assert 'Traceback' not in bad.stderr
    bad = cpgwalk('closed-loop', '--history-spacing', '0.005')
    assert bad.returncode == 2 and '--history-spacing needs --fixed-point' in bad.stderr


@pytest.mark.slow
def test_sampled_coupling_approaches_the_fixed_point_at_first_order(paper_fp):
    # the node graph's computation (zero-order hold on a fixed clock) has no exact fixed
    # point; its converged strides come within O(h) of the continuous coupling's
    err = {}
    for h in (1e-3, 5e-4):
        res = cl.run(dataclasses.replace(PAPER, control_period=h), 250.0)
        tail = res.strides[-40:]
        err[h] = {k: rel(np.mean([getattr(s, k) for s in tail]), getattr(paper_fp, k))
                  for k in ('T', 'S')}
    print('\nsampled against the fixed point: %s' % err)
    assert 3e-5 < err[1e-3]['T'] < 7e-5
    for k in ('T', 'S'):
        assert 1.6 < err[1e-3][k] / err[5e-4][k] < 2.5, k


@pytest.mark.slow
def test_continuation_halves_the_step_and_reports_where_it_ends(paper_fp):
    # with g_p = 19 the gait ends in a fold near K_h = 31 (the largest multiplier goes to
    # 1: 0.9993 at K_h = 31, scripts/fixed_point_checks.py fold); Newton finds none at 40
    (p,) = fp.continue_fixed_points(PAPER, 'K_h', [40.0], start=paper_fp, max_halvings=1)
    assert not p.ok and p.halvings == 1
    assert 'after halving the step 1 times; the last fixed point: K_h = 25' in p.reason


@pytest.mark.slow
def test_fixed_point_command_without_a_gait(cpgwalk):
    r = cpgwalk('closed-loop', '--fixed-point', '--hip-stiffness', '40')
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'no gait: no fixed point: Newton' in r.stdout
