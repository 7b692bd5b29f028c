"""The figure machinery: bifurcations located on the multipliers, the Dask sweep with its
cache and failures, `cpgwalk figures` and its claims (Sect. 3.1, Figs. 3 to 5; Sect. 3.2,
3.3, Figs. 6 to 10 on the closed loop's fixed points)."""

import json
import os

import numpy as np
import pytest

from walker_sim.paper import bifurcation_points as bp
from walker_sim.paper import claims as claims_mod
from walker_sim.paper import slope_points as sp
from walker_sim.paper.registry import CLAIMS
from walker_sim.sweep.engine import Sweep
from walker_sim.sweep.items import Chain, Task

#: The claim keys claims.json documents (README, "Figures and claims").
DOCUMENTED_KEYS = (
    'f_cpg', 'pdw_min_slope', 'pdw_max_slope', 'pitchfork_slope', 'pd1_slope', 'pd2_slope',
    'pd3_slope', 'pd4_slope', 'alpha_chaos', 'f_pdw_kh10', 't_invariant_with_slope',
    'f_pdw_below_f_pend', 'eta_min_speed_matched', 'eta_kh61', 'kh_min_no_di',
    'eta_min_no_di', 'eta_top_no_di', 'eta_top_no_delay', 'eta_bottom_no_delay',
    'kh_min_no_delay', 'max_delay', 'speed_v_min', 'speed_v_max', 'speed_s_min',
    'speed_s_max', 'fig10_kh_range_gp2', 'fig10_kh_range_gp20', 'fig10_kh_range_gp60',
    'fig10_kh_range_gp100', 'good_eta_delay', 'f_tracks_pdw', 'fig10_range_grows_with_gp')
#: The claims of Figs. 6 to 10 (computed by `cpgwalk figures --only 6,7,8,9,10`).
CLOSED_LOOP_KEYS = DOCUMENTED_KEYS[12:]
COARSE = dict(rtol=1e-9, newton_tol=1e-9, method='bisect')


@pytest.fixture(scope='module')
def pitchfork():
    """The pitchfork from a coarse grid (steps of 5e-4 rad), narrowed to 2e-5 rad."""
    return bp.locate_pitchfork(None, slope_start=7e-3, step=5e-4, tol=2e-5, **COARSE)


@pytest.mark.slow
def test_pitchfork_is_a_multiplier_through_plus_one(pitchfork):
    value, state = pitchfork
    lo, hi = value['bracket']
    assert hi - lo <= 2e-5
    mu_lo, mu_hi = value['mu_at_bracket']
    # the symmetric gait's largest real stride-map multiplier crosses +1 in the bracket
    assert mu_lo < 1.0 < mu_hi
    assert lo <= value['slope'] <= hi
    assert 7.0e-3 < value['slope'] < 7.5e-3
    # past it the walker limps: a stable period-1 gait whose half-strides differ
    seed = value['limping_seed']
    assert seed['stable'] and seed['period'] == 1
    assert abs(2 * seed['strides'][0]['S1'] - seed['S']) > 1e-4
    assert state['k'] == 1 and state['slope'] > value['slope']


@pytest.mark.slow
def test_first_period_doubling_is_a_multiplier_through_minus_one(pitchfork):
    _, state = pitchfork
    value, nxt = bp.locate_period_doubling(state, 1, tol=2e-5, first_step=5e-4,
                                           switch=False, **COARSE)
    lo, hi = value['bracket']
    assert hi - lo <= 2e-5
    mu_lo, mu_hi = value['mu_at_bracket']
    assert mu_lo > -1.0 > mu_hi          # the limping gait's multiplier leaves through -1
    assert 9.3e-3 < value['slope'] < 9.9e-3
    assert nxt is None and value['switch'] is None


def test_feigenbaum_both_readings_of_eq5():
    fb = bp.feigenbaum([0.0095929, 0.0101243, 0.0102330, 0.0102561])
    gap = 0.0102561 - 0.0102330
    assert fb['eq5_literal'] == pytest.approx(gap / (bp.FEIGENBAUM_DELTA - 1))
    assert fb['geometric'] == pytest.approx(0.0102561 + gap / (bp.FEIGENBAUM_DELTA - 1))
    assert fb['delta_estimates'][-1] == pytest.approx((0.0102330 - 0.0101243) / gap)


def test_locate_crossing_keeps_a_bracket():
    for method in ('bisect', 'illinois'):
        root, lo, hi, n = bp.locate_crossing(lambda x: x ** 3 - 0.001, 0.0, -0.001, 1.0,
                                             0.999, 1e-9, method)
        assert lo <= 0.1 <= hi and hi - lo <= 1e-9 and root == pytest.approx(0.1, abs=1e-9)


def _sweep_items():
    # three slopes of a continuation, a point that stalls (4e-4 rad: below the smallest
    # slope) and a point whose parameters are refused (an exception, not an outcome)
    chain = Chain(sp.attractor, [{'slope': a, 'settle': 6, 'record': 4, 'periods': (1,)}
                                 for a in (2.6e-3, 2.4e-3, 2.2e-3)], label='chain')
    return [chain,
            Task(sp.passive_gait_point, {'slope': 4e-4, 'hip_stiffness': 0.0,
                                         'max_strides': 40}),
            Task(sp.passive_gait_point, {'slope': 0.5, 'hip_stiffness': 0.0})]


@pytest.mark.slow
def test_sweep_on_a_local_cluster_caches_and_records_failures(tmp_path):
    import socket
    import warnings
    taken = socket.socket()          # dask's default HTTP port in use (another sweep's)
    try:
        try:
            taken.bind(('', 8787))
            taken.listen()
        except OSError:
            pass                     # in use already: the same case
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter('always')
            with Sweep(str(tmp_path), workers=2, progress=False) as sweep:
                chain, stall, bad = sweep.run(_sweep_items())
                first = dict(sweep.stats)
                assert sweep.client is not None and len(sweep.warm_seconds) == 2
    finally:
        taken.close()
    assert not [w for w in said if 'already in use' in str(w.message)], said
    assert first == {'computed': 5, 'cached': 0, 'failed': 2, 'skipped': 0}
    assert [r.ok for r in chain] == [True, True, True]
    assert [r.value['kind'] for r in chain] == ['periodic'] * 3
    assert chain[0].value['S'] > chain[1].value['S'] > chain[2].value['S']
    assert not stall.ok and ('stall' in stall.reason or 'fall' in stall.reason)
    assert not bad.ok and bad.reason.startswith('error: ') and 'ValueError' in bad.reason \
        and 'slope' in bad.reason
    # the rerun loads everything deterministic from the cache and starts no cluster; the
    # exception is tried again
    with Sweep(str(tmp_path), workers=2, progress=False) as sweep:
        chain2, stall2, bad2 = sweep.run(_sweep_items())
        assert sweep.stats == {'computed': 1, 'cached': 4, 'failed': 2, 'skipped': 0}
    assert all(r.cached for r in chain2) and stall2.cached and not bad2.cached
    assert [r.value['S'] for r in chain2] == [r.value['S'] for r in chain]
    assert stall2.reason == stall.reason
    # a fully deterministic sweep reruns with nothing computed at all
    with Sweep(str(tmp_path), workers=2, progress=False) as sweep:
        sweep.run(_sweep_items()[:2])
        assert sweep.stats['computed'] == 0 and sweep.client is None


def test_the_code_version_covers_what_a_point_uses_transitively():
    """A figure point's cache key hashes the sources it depends on: the model's folders,
    the sweep package (how a point is run), its module and the walker_sim modules that
    uses, as modules (coupled_newton) or by the names of their functions and classes (the
    sweep's PointFailure, the passive orbits), so a change in any of them computes the
    point again instead of serving a stale result."""
    from walker_sim.paper import closed_loop_points as cls
    from walker_sim.sweep import cache
    names = {os.path.basename(f) for f in cache.source_files(cls.speed_matched_point)}
    assert {'closed_loop_points.py', 'coupled_newton.py', 'items.py', 'engine.py'} <= names
    assert {'radau.py', 'walker_kernels.py', 'coupled_model.py', 'cpg_core.py'} <= names
    names = {os.path.basename(f) for f in cache.source_files(bp.cascade_point)}
    assert {'bifurcation_points.py', 'passive_orbits.py', 'items.py', 'worker.py',
            'stride_map.py'} <= names
    assert 'closed_loop_points.py' not in names      # what the passive points do not use
    a = cache.code_version(bp.cascade_point)
    assert a == cache.code_version(bp.cascade_point)
    assert a != cache.code_version(cls.speed_matched_point)


def test_the_code_version_changes_with_a_module_used_by_name(tmp_path, monkeypatch):
    """A point whose module imports a function from a walker_sim module by name: editing
    that module's file changes the code version (so the cached point is not served)."""
    import importlib.util
    import sys
    from walker_sim.sweep import cache

    def load(name, path):
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        monkeypatch.setitem(sys.modules, name, mod)
        spec.loader.exec_module(mod)
        return mod
    dep = tmp_path / 'dep.py'
    dep.write_text('def helper(x):\n    return 2 * x\n')
    load('walker_sim.test_cache_dep', dep)
    point = tmp_path / 'point.py'
    point.write_text('from walker_sim.test_cache_dep import helper\n\n\n'
                     'def point(x):\n    return helper(x)\n')
    func = load('test_cache_point', point).point
    assert str(dep) in cache.source_files(func)
    before = cache.code_version(func)
    dep.write_text('def helper(x):\n    return 3 * x\n')
    assert cache.code_version(func) != before


def test_a_failed_chain_point_hands_its_state_on(tmp_path):
    pts = [{'slope': 2.6e-3, 'settle': 4, 'record': 2, 'periods': (1,)},
           {'slope': 0.5},                       # refused: an exception
           {'slope': 2.4e-3, 'settle': 4, 'record': 2, 'periods': (1,)}]
    with Sweep(str(tmp_path), scheduler='inline', progress=False) as sweep:
        (res,) = sweep.run([Chain(sp.attractor, pts)])
    assert [r.ok for r in res] == [True, False, True]
    assert res[1].reason.startswith('error: ') and 'ValueError: ' in res[1].reason
    np.testing.assert_array_equal(res[1].state, res[0].state)


@pytest.fixture(scope='module')
def quick_fig3(tmp_path_factory, request):
    from helpers import CPGWALK
    import subprocess
    out = tmp_path_factory.mktemp('figs')
    # (niced: its 2 workers take what CPU the realtime graph tests leave, under xdist)
    r = subprocess.run(['nice', '-n', '10', CPGWALK, 'figures', '--only', '3', '--quick',
                        '--out', str(out), '--workers', '2', '--json'],
                       capture_output=True, text=True, timeout=600, cwd='/')
    return out, r


@pytest.mark.slow
def test_cpgwalk_figures_only_3_quick_writes_its_files(quick_fig3):
    out, r = quick_fig3
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout)
    for name in ('fig3.png', 'fig3.csv', 'claims.json', 'claims.md'):
        assert os.path.join(str(out), name) in d['files']
        assert (out / name).stat().st_size > 0
    assert (out / 'fig3.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    header = (out / 'fig3.csv').read_text().splitlines()[0]
    assert header.startswith('slope_rad,kind,period')
    assert 'points |' in r.stderr                 # the progress bar went to stderr
    table = json.loads((out / 'claims.json').read_text())
    rows = table['claims']
    assert set(DOCUMENTED_KEYS) <= set(rows)
    for key in DOCUMENTED_KEYS:
        row = rows[key]
        for col in ('paper', 'ours', 'difference', 'note', 'command'):
            assert col in row, (key, col)
        if row['ours'] is None:
            assert row['note'], key                # null always says why
    assert rows['eta_kh61']['ours'] is None          # Figs. 6 to 10 were not run
    assert 'cpgwalk figures --claim eta_kh61' in rows['eta_kh61']['note']
    assert rows['pitchfork_slope']['ours'] is None     # Fig. 4 was not run
    assert 'cpgwalk figures --claim pitchfork_slope' in rows['pitchfork_slope']['note']
    assert table['meta']['workers'] == 2 and table['meta']['wall_seconds'] > 0


@pytest.mark.slow
def test_claims_of_fig3_match_the_paper(quick_fig3):
    out, r = quick_fig3
    rows = json.loads((out / 'claims.json').read_text())['claims']
    assert rows['f_cpg']['ours'] == pytest.approx(0.62, abs=0.005)
    # the fold of the symmetric gait (quick: bisection to 1e-6 rad)
    assert rows['pdw_min_slope']['ours'] == pytest.approx(6.44e-4, abs=2e-6)
    # the end of the chaotic attractor (quick: 100 strides, bisection to 2e-5 rad)
    assert rows['pdw_max_slope']['ours'] == pytest.approx(0.0114, abs=1e-4)
    # T almost invariant: within a few percent over all stable slopes
    assert 0.0 < rows['t_invariant_with_slope']['ours'] < 0.05


@pytest.mark.slow
def test_claim_f_pdw_kh10_alone(cpgwalk, tmp_path):
    r = cpgwalk('figures', '--claim', 'f_pdw_kh10', '--quick', '--out', str(tmp_path),
                '--workers', '2', '--json')
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout)
    row = d['claims']['f_pdw_kh10']
    assert list(d['claims']) == ['f_pdw_kh10']
    assert row['ours'] == pytest.approx(2.0, abs=0.01)     # Sect. 3.2.3 (and README)
    assert row['agrees'] is True
    assert not (tmp_path / 'claims.json').exists()        # --claim alone prints only


@pytest.mark.slow
def test_speed_control_claims_alone_match_the_paper(cpgwalk, tmp_path, quick_cl):
    """Sect. 3.3 on the closed loop's fixed points, alone: the speed-control chain (K_h = 5,
    g_p = 20, u0 from 1 to 0.12 and 8.19), not Fig. 10's sweep (about 10 points). On the
    closed-loop figure set's cache: its chain has the same points, so this run asks the
    cache for the chain's points only and computes none."""
    keys = ('speed_v_min', 'speed_v_max', 'speed_s_min', 'speed_s_max')
    args = ['figures', '--quick', '--out', str(tmp_path), '--workers', '1', '--json',
            '--cache', str(quick_cl[0] / 'cache')]
    for k in keys:
        args += ['--claim', k]
    r = cpgwalk(*args)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout)
    rows = d['claims']
    assert list(rows) == list(keys)
    pts = d['meta']['points']
    assert pts['computed'] + pts['cached'] <= 16, d['meta']   # the chain, not Fig. 10's
    for k, paper in zip(keys, (0.28, 0.75, 0.20, 0.54)):
        assert rows[k]['ours'] == pytest.approx(paper, abs=0.01), rows[k]   # its 2 digits
        assert rows[k]['agrees'] is True, rows[k]
        assert 'u0 = %s' % ('0.12' if k.endswith('min') else '8.19') in rows[k]['note']
    # u0 sets the speed: faster and longer strides from 0.12 to 8.19
    assert rows['speed_v_max']['ours'] > 2 * rows['speed_v_min']['ours']
    assert rows['speed_s_max']['ours'] > 2 * rows['speed_s_min']['ours']


def test_speed_edge_bisects_to_its_tolerance_and_keeps_the_last_stable_gait(monkeypatch):
    """speed_edge (the K_h edges at full resolution; --quick leaves them out) on a stand-in
    for the speed match: stable above K_h = 1.3, unstable down to 0.5, no gait below. The
    edge is bracketed to the tolerance, the state handed on is the last stable one's, and
    the reason is the bad side's."""
    from walker_sim.paper import closed_loop_points as clp
    from walker_sim.sweep.items import PointFailure
    calls = []

    def match(state, curve, kh, v_target):
        calls.append((state, kh, v_target))
        if kh < 0.5:
            raise PointFailure('Newton stalled')
        mu = 1.0 + 0.1 * (1.3 - kh)
        return {'hip_stiffness': kh, 'stable': mu < 1.0, 'mu_max': mu}, 'state at %g' % kh
    monkeypatch.setattr(clp, 'speed_matched_point', match)
    v = {0.0: 0.2, 5.0: 0.3}
    e = clp.speed_edge('start', 'no_delay', 5.0, 0.0, v, tol=0.01)
    lo, hi = e['bracket']
    assert hi < 1.3 <= lo and lo - hi <= 0.01 and e['edge'] == 0.5 * (lo + hi)
    assert e['ok_point']['hip_stiffness'] == lo and e['ok_point']['stable']
    assert e['mu_at_ok'] == e['ok_point']['mu_max'] < 1.0
    assert e['bad_reason'].startswith('unstable')
    # each midpoint starts from the last stable state and targets the interpolated speed
    for state, kh, vt in calls:
        assert vt == pytest.approx(0.2 + 0.02 * kh)
        assert state == 'start' or float(state.split()[-1]) > kh
    # a coarse tolerance stops as soon as the bracket is within it: 2.5 stable, 1.25 not
    e = clp.speed_edge('start', 'no_delay', 5.0, 0.0, v, tol=2.0)
    assert e['bracket'] == [2.5, 1.25] and e['ok_point']['hip_stiffness'] == 2.5


def test_fig10_gp2_curve_comes_from_its_own_chain():
    """g_p = 2 (product gp2_kh: K_h up from the speed-matched gait at K_h = 0) joins Fig.
    10's curves and its claim reads its range and where the chain ended."""
    import types
    from walker_sim.paper import speed_control as fcl
    from walker_sim.sweep.items import PointResult

    def pt(k, stable=True):
        return {'hip_stiffness': k, 'stable': stable}
    chain = [PointResult({'hip_stiffness': 0.0, 'g_p': 2.0}, True, pt(0.0)),
             PointResult({'hip_stiffness': 0.5, 'g_p': 2.0}, True, pt(0.5)),
             PointResult({'hip_stiffness': 1.0, 'g_p': 2.0}, False, reason='Newton stalled'),
             PointResult({'hip_stiffness': 1.5, 'g_p': 2.0}, False, reason='skipped')]
    ctx = types.SimpleNamespace(quick=False, data={})
    g2 = fcl._gp2_finish(ctx, {}, [chain])
    assert [p['hip_stiffness'] for p in g2['curve']] == [0.0, 0.5] and g2['end'] == 1.0
    ctx.data = {'gp2_kh': g2, 'gp_seeds': {'failures': []},
                'gp_kh': {'curves': {20.0: [pt(5.0), pt(10.0), pt(20.0, False)]},
                          'ends': {20.0: {}}, 'failures': []}}
    curves = fcl.fig10_curves(ctx)
    assert list(curves) == [2.0, 20.0]
    assert fcl.kh_range(ctx, 2.0) == (0.0, 0.5) and fcl.kh_range(ctx, 20.0) == (5.0, 10.0)
    by_key = {c.key: c for c in CLAIMS}
    value, note = by_key['fig10_kh_range_gp2'].ours(ctx)
    assert value == [0.0, 0.5] and 'K_h 1 Newton stalled' in note, note
    grows, note = by_key['fig10_range_grows_with_gp'].ours(ctx)
    assert grows is True and 'g_p 2: 0.5, g_p 20: 5' in note
    # --quick computes no g_p = 2: the product has nothing to do and says why
    qctx = types.SimpleNamespace(quick=True, data={})
    assert fcl._gp2_items(qctx, {'speed_matched': {'states': {0.0: {}}}}) == []
    assert fcl._gp2_finish(qctx, {}, [])['reason'] == 'not computed with --quick'
    # ... and `--claim fig10_kh_range_gp2 --quick` does not compute Figs. 7, 8 to say so
    assert 'gp2_kh' in claims_mod.claims_needs(['fig10_kh_range_gp2'])
    assert 'gp2_kh' not in claims_mod.claims_needs(['fig10_kh_range_gp2',
                                                    'fig10_range_grows_with_gp'], quick=True)
    assert claims_mod.claims_needs(['fig10_kh_range_gp2', 'fig10_kh_range_gp60'],
                                   quick=True) == []
    assert 'gp_kh' in claims_mod.claims_needs(['fig10_kh_range_gp20'], quick=True)


def test_figures_refuses_unknown_figure_and_claim(cpgwalk):
    r = cpgwalk('figures', '--only', '3,11')
    assert r.returncode == 2 and 'no figure 11' in r.stderr
    r = cpgwalk('figures', '--claim', 'nope')
    assert r.returncode == 2 and 'no claim nope' in r.stderr
    r = cpgwalk('figures', '--scheduler', 'mars')
    assert r.returncode == 2 and '--scheduler' in r.stderr


# -- Figs. 6 to 10: the closed loop's fixed points -----------------------------------------

@pytest.fixture(scope='module')
def paper_gait():
    """The paper's default closed-loop gait (K_h = 10, g_p = 19) from its warm start, with
    the full forward-difference Jacobian."""
    from walker_sim.loop import closed_loop as cl
    from walker_sim.loop import coupled_fixed_point as fp
    cfg = cl.LoopConfig()
    r = fp.closed_loop_fixed_point(cfg)
    smap = fp.CoupledStrideMap(cfg)
    return cfg, r, smap


@pytest.mark.slow
def test_arnoldi_multipliers_are_the_full_jacobians(paper_gait):
    from walker_sim.loop import coupled_jacobian as cs
    cfg, r, smap = paper_gait
    sc = smap.layout.scales(r.z)
    base = smap.stride(r.z)
    n0 = smap.strides
    mu, Q, AQ = cs.arnoldi(smap, r.z, base, sc)
    assert smap.strides - n0 == cs.KRYLOV             # one stride per direction
    full = r.abs_multipliers
    # the dominant multipliers (0.971, 0.940, 0.909 here) to 1e-5 (the map's noise)
    assert np.allclose(np.abs(mu[:3]), full[:3], atol=2e-5), (np.abs(mu[:5]), full[:5])
    assert np.allclose(Q.T @ Q, np.eye(Q.shape[1]), atol=1e-10)


@pytest.mark.slow
def test_continued_fixed_point_is_the_converged_transient(paper_gait):
    """A point reached by the figures' continuation (K_h 10 -> 12, carried Jacobian) is
    the gait a long transient at K_h = 12 converges to."""
    import dataclasses
    from walker_sim.paper import closed_loop_points as cls
    from walker_sim.loop import closed_loop as cl
    cfg, r, smap = paper_gait
    sc = smap.layout.scales(r.z)
    state = {'z': r.z, 'A': (r.jacobian * sc[None, :]) / sc[:, None],
             'spacing': smap.layout.spacing, 'cfg': cfg}
    out, st = cls.gait_point(state, hip_stiffness=12.0, g_p=19.0)
    # (stable means mu_max < 1: the transient converging to the point below is the check)
    assert out['stable']
    assert out['newton_strides'] < len(r.z)           # Newton: fewer strides than one Jacobian
    tr = cl.run(dataclasses.replace(cls.loop_config(12.0, 19.0), coupling='continuous'),
                900.0, until_converged=1e-6)
    assert tr.walks and tr.converged, tr.reason
    for key in ('T', 'S', 'eta'):
        assert abs(getattr(tr.last, key) / out[key] - 1.0) < 1e-5, key


@pytest.mark.slow
def test_speed_match_hits_the_target_speed(paper_gait):
    from walker_sim.paper import closed_loop_points as cls
    cfg, r, smap = paper_gait
    sc = smap.layout.scales(r.z)
    state = {'z': r.z, 'A': (r.jacobian * sc[None, :]) / sc[:, None],
             'spacing': smap.layout.spacing, 'cfg': cfg, 'kh': 10.0, 'g_p': 19.0,
             'v_target': r.v, 'hist': []}
    out, st = cls.speed_matched_point(state, 'default', 12.0, 0.545, rtol_v=1e-6)
    assert abs(out['v'] / 0.545 - 1.0) < 1e-6
    assert out['g_p'] > 19.0                          # faster needs more afferent gain
    # its largest multiplier (0.975 here, so: stable) is what the map itself does to a
    # deviation along that mode (not the Jacobian it came from): 1e-5 shrinks by |mu|max
    # per stride, either sign (measured within 5e-4 of it for 6 strides)
    from walker_sim.loop import coupled_fixed_point as fp
    m = fp.CoupledStrideMap(st['cfg'])
    z = np.asarray(st['z'], float)
    sc = m.layout.scales(z)
    w, V = np.linalg.eig(st['A'])
    i = int(np.argmax(np.abs(w)))
    assert abs(w[i]) == pytest.approx(out['mu_max'], rel=1e-12) and abs(w[i].imag) < 1e-9
    v = np.real(V[:, i]) * sc
    v /= np.max(np.abs(v / sc))
    for sign in (1.0, -1.0):
        zk, d = z + sign * 1e-5 * v, [1e-5]
        for _ in range(3):
            zk = m.stride(zk).z_end
            d.append(np.max(np.abs(zk - z) / sc))
        rates = np.array(d[1:]) / np.array(d[:-1])
        assert np.allclose(rates, out['mu_max'], atol=2e-3), (sign, rates, out['mu_max'])
    assert out['stable'] and rates[-1] < 1.0


class _LinearMap:
    """A stand-in for CoupledStrideMap: z' = c + M (z - c), M with a slow mode (0.995)."""

    class _Layout:
        @staticmethod
        def scales(z):
            return np.ones(len(z))

    class _Stride:
        def __init__(self, z_end):
            self.z_end = z_end

    def __init__(self, M, c):
        self.M, self.c = M, c
        self.layout = self._Layout()
        self.strides = 0

    def stride(self, z):
        self.strides += 1
        return self._Stride(self.c + self.M @ (z - self.c))


def test_newton_steps_are_exact_where_the_carried_jacobian_is_off_on_the_slow_mode():
    """Near a multiplier at 1 a carried Jacobian's error is amplified by 1/(1 - mu): with
    A0 off by 0.015 on the slow mode (0.995 taken for 0.98), the preconditioned GMRES
    steps still solve against the true map, so Newton converges in a few steps, while the
    step from A0 alone gains less than a factor 2 per iteration."""
    from walker_sim.loop import coupled_newton as cs
    rng = np.random.default_rng(3)
    n = 30
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    lam = np.concatenate([[0.995, 0.9, 0.7], 1e-3 * rng.standard_normal(n - 3)])
    M = Q @ np.diag(lam) @ Q.T
    c = rng.standard_normal(n)
    A0 = Q @ np.diag(np.concatenate([[0.98], lam[1:]])) @ Q.T
    z0 = c + 0.05 * Q[:, 0] + 0.01 * Q[:, 1]
    smap = _LinearMap(M, c)
    sol = cs.closed_loop_newton(smap, z0, 'krylov', A0=A0, tol=1e-10, multipliers=True)
    assert sol.newton_iterations <= 3 and np.max(np.abs(sol.z - c)) < 1e-9
    assert abs(abs(sol.multipliers[0]) - 0.995) < 1e-6       # the full Jacobian's
    # the plain step with A0 shrinks the slow error only by 0.015 / 0.02 per iteration
    z = z0.copy()
    r0 = np.max(np.abs(M @ (z - c) + c - z))
    for _ in range(3):
        f = c + M @ (z - c)
        z = z + np.linalg.solve(A0 - np.eye(n), -(f - z))
    assert np.max(np.abs(c + M @ (z - c) - z)) > 0.05 * r0


@pytest.mark.slow
def test_low_kh_multipliers_are_the_perturbation_growth():
    """At the speed-matched K_h = 0 gait (g_p 2.085) the multipliers of the figures'
    solver (full forward-difference Jacobian, |mu|max 0.69) are what a small perturbation
    does over strides, where Arnoldi's Ritz values were not (a spurious |mu| > 1, see
    coupled_jacobian.floquet): a perturbation of 1e-6 along either sign of the slow eigenvector
    decays by |mu|max per stride."""
    from walker_sim.loop import coupled_newton as cs
    from walker_sim.paper import closed_loop_points as cls
    from walker_sim.loop import coupled_fixed_point as fp
    cfg = cls.loop_config(0.0, 2.085)
    r = fp.closed_loop_fixed_point(cfg, max_duration=200.0)
    smap = fp.CoupledStrideMap(cfg)
    sol = cs.closed_loop_newton(smap, r.z, 'krylov')
    mu = sol.multipliers
    assert sol.stable and sol.mu_max < 0.9, np.abs(mu[:4])
    w, V = np.linalg.eig(sol.A)
    i = int(np.argmax(np.abs(w)))
    assert abs(w[i].imag) < 1e-9                  # a real slow mode here (0.69)
    v = np.real(V[:, i]) * sol.scales
    v /= np.max(np.abs(v / sol.scales))
    follows = []
    for sign in (1.0, -1.0):
        z = sol.z + sign * 1e-6 * v
        d = []
        for _ in range(8):
            z = smap.stride(z).z_end
            d.append(np.max(np.abs(z - sol.z) / sol.scales))
        assert d[-1] < 0.2 * d[0], (sign, d)
        rates = [b / a for a, b in zip(d[:5], d[1:5])]     # above the map's noise
        follows.append(np.allclose(rates, abs(w[i]), rtol=0.02))
    assert all(follows)


#: the closed-loop --quick figure set takes about 12 minutes of one core here (about 70
#: fixed points, the K_h edges' bisections most of it): one run shared by the tests below,
#: all marked slow (`scripts/test -m "not slow"` leaves them out). They used to be opt-in
#: (CPGWALK_FIGURE_TESTS=closed-loop); that variable is no longer needed.
@pytest.fixture(scope='module')
def quick_cl(tmp_path_factory):
    """`cpgwalk figures --only 6,7,8,9,10 --quick` once for the tests below: once per test
    session, also when xdist hands the tests to more than one worker (the workers share
    the session's base folder; the first computes under a lock, the others read)."""
    from helpers import CPGWALK
    import fcntl
    import subprocess
    import types
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get('PYTEST_XDIST_WORKER'):
        shared = shared.parent            # the folder every worker's base folder is in
    out = shared / 'figs_cl_shared'
    with open(shared / 'figs_cl.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = out / 'result.json'
        if not done.exists():
            out.mkdir(exist_ok=True)
            # (niced: its 2 workers take what CPU the realtime graph tests leave)
            r = subprocess.run(['nice', '-n', '10', CPGWALK, 'figures', '--only',
                                '6,7,8,9,10', '--quick', '--out', str(out), '--workers', '2',
                                '--json'], capture_output=True, text=True, timeout=3000,
                               cwd='/')
            done.write_text(json.dumps({'returncode': r.returncode, 'stdout': r.stdout,
                                        'stderr': r.stderr}))
    saved = json.loads(done.read_text())
    return out, types.SimpleNamespace(**saved)


def _csv(path):
    import csv
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_figures_6_to_10_quick_write_files_and_finite_claims(quick_cl):
    out, r = quick_cl
    assert r.returncode == 0, r.stderr[-3000:]
    d = json.loads(r.stdout)
    for n in (6, 7, 8, 9, 10):
        for ext in ('png', 'csv'):
            f = out / ('fig%d.%s' % (n, ext))
            assert str(f) in d['files'] and f.stat().st_size > 0
        assert (out / ('fig%d.png' % n)).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    rows = json.loads((out / 'claims.json').read_text())['claims']
    not_quick = {'fig10_kh_range_gp2', 'fig10_kh_range_gp60', 'kh_min_no_di',
                 'kh_min_no_delay'}
    for key in not_quick:                                   # not in --quick
        assert rows[key]['ours'] is None and '--quick' in rows[key]['note'], rows[key]
        assert rows[key]['command'] in rows[key]['note'], rows[key]
    for key in set(CLOSED_LOOP_KEYS) - not_quick:
        v = rows[key]['ours']
        assert v is not None, (key, rows[key]['note'])
        vals = v if isinstance(v, list) else [v]
        assert all(isinstance(x, bool) or np.isfinite(x) for x in vals), key


@pytest.mark.slow
def test_closed_loop_claims_match_the_paper_where_the_model_should(quick_cl):
    """The rows the README says agree, from the --quick closed-loop set: the efficiency at
    the top of the speed-matched curves and the speed control, to the paper's digits."""
    out, r = quick_cl
    rows = json.loads((out / 'claims.json').read_text())['claims']
    for key in ('eta_kh61', 'eta_top_no_delay', 'speed_v_min', 'speed_v_max', 'speed_s_min',
                'speed_s_max'):
        assert rows[key]['agrees'] is True, rows[key]
    assert rows['eta_kh61']['ours'] == pytest.approx(99.4, abs=0.05)
    assert rows['eta_top_no_delay']['ours'] == pytest.approx(99.97, abs=0.005)
    # the speed-matched minimum at K_h = 0: 96.9 % in the paper, 97.0 % here (README)
    assert rows['eta_min_speed_matched']['ours'] == pytest.approx(96.9, abs=0.3)
    # without D, I and delay eta stays at the top as high as with them; without D and I
    # alone it falls (58.3 % in the paper): the feedback's role, as Sect. 3.2.2 says
    assert rows['eta_top_no_di']['ours'] < 70.0 < rows['eta_top_no_delay']['ours']


@pytest.mark.slow
def test_speed_matched_gaits_walk_at_the_passive_speed(quick_cl):
    out, r = quick_cl
    rows = _csv(out / 'fig7.csv')
    assert {x['curve'] for x in rows} == {'default', 'no_di', 'no_delay'}
    for x in rows:
        v, vp = float(x['v_m_per_s']), float(x['v_passive_m_per_s'])
        assert abs(v / vp - 1.0) < 1.1e-5, x          # the root finder's tolerance
    # the default feedback tunes to the passive stride frequency (Fig. 7, middle; the speed
    # is matched, not the frequency: measured 0.4 % at most for K_h >= 5, 2.7 % at K_h = 0)
    for x in rows:
        if x['curve'] == 'default' and x['stable'] == 'True':
            assert abs(float(x['f_per_s']) / float(x['f_pdw_per_s']) - 1.0) < 0.03, x


#: |mu|max of the paper's default gait (K_h = 10, g_p = 19, tau_c = 50 ms) as
#: loop.coupled_fixed_point computes it, with a Jacobian of its own (test_fixed_point's
#: paper_fp, 0.9711167 here, on the orbit's exact history; `cpgwalk closed-loop
#: --fixed-point --json`, its multipliers)
PAPER_MU_MAX = 0.971117


@pytest.mark.slow
def test_stable_points_have_the_multipliers_of_an_independent_computation(quick_cl):
    out, r = quick_cl
    # (a row's stable is its mu_abs_max < 1 by definition: that is not checked here)
    n = sum(x['stable'] == 'True' for name in ('fig7.csv', 'fig9.csv', 'fig10.csv')
            for x in _csv(out / name))
    assert n > 10
    # Fig. 9 at tau_c = 50 ms is the paper's gait, reached by the figures' solver from both
    # sides of the sweep (g_d = 0.08 g_p, and g_d following tau_c: the same g_d there)
    at50 = [x for x in _csv(out / 'fig9.csv') if float(x['tau_c_s']) == 0.05]
    assert {x['gd_rule'] for x in at50} == {'default', 'delay'}, at50
    for x in at50:
        assert float(x['mu_abs_max']) == pytest.approx(PAPER_MU_MAX, abs=2e-5), x
        assert x['stable'] == 'True'
    rows = json.loads((out / 'claims.json').read_text())['claims']
    md = rows['max_delay']
    # the largest delay lies between a stable and an unstable (or missing) fixed point
    assert 0.05 < md['ours'] < 0.3
    # Fig. 6: one stride each, the CPG's and the passive walker's
    f6 = _csv(out / 'fig6.csv')
    assert {(x['K_h_Nm_per_rad'], x['kind']) for x in f6} == {
        ('0.0', 'cpg'), ('0.0', 'passive'), ('61.05', 'cpg'), ('61.05', 'passive')}
    assert all(float(x['M_r_Nm']) == 0.0 for x in f6 if x['kind'] == 'passive')
