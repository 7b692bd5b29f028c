"""Steps to fall (the censored MFPT estimator), recovery, and `cpgwalk robustness`'s
refusal of bad arguments (fast: no walks)."""

import types

import numpy as np
import pytest

from walker_sim.loop import first_passage as fpt


def _geometric(p, n, cap, rng):
    """n walks whose steps to fall are geometric with mean 1/p, censored at cap."""
    out = []
    for k in rng.geometric(p, size=n):          # steps taken, the failed one included
        out.append(fpt.passage(int(k) - 1, True, cap))
    return out


@pytest.mark.parametrize('cap', [10_000, 30, 8])
def test_mfpt_recovers_a_known_geometric_mean_under_censoring(cap):
    rng = np.random.default_rng(1)
    p, n = 0.05, 4000
    est = fpt.estimate(_geometric(p, n, cap, rng), cap)
    assert est.walks == n and est.falls + est.censored == n
    if cap < 1 / p:
        assert est.censored > 0.3 * n          # heavy censoring
    # the MLE's standard error is about mean / sqrt(falls)
    se = (1 / p) / np.sqrt(est.falls)
    assert abs(est.mean - 1 / p) < 4 * se
    assert est.lower < est.mean < est.upper
    # the naive mean of the walks' steps is biased low under censoring: ours is not
    naive = np.mean([q.steps for q in _geometric(p, n, cap, np.random.default_rng(1))])
    if cap < 1 / p:
        assert naive < 0.8 / p


def test_mfpt_interval_covers_at_about_its_confidence():
    rng = np.random.default_rng(7)
    p, hits, trials = 0.1, 0, 200
    for _ in range(trials):
        est = fpt.estimate(_geometric(p, 40, 15, rng), 15)
        hits += est.lower <= 1 / p <= est.upper
    assert 0.88 * trials <= hits <= trials


def test_mfpt_without_a_fall_has_a_lower_bound_only():
    est = fpt.estimate([fpt.passage(50, False, 50)] * 10, 50)
    assert est.mean is None and est.upper is None and est.falls == 0
    assert est.exposure == 500 and 100 < est.lower < 500
    with pytest.raises(ValueError):
        fpt.estimate([], 50)


def test_passage_counts_the_failed_step_and_censors_at_the_cap():
    assert fpt.passage(7, True, 100) == fpt.Passage(8, True, '')
    assert fpt.passage(120, False, 100).steps == 100
    assert not fpt.passage(100, True, 100).fell          # fell after the cap: censored


def _strides(Ts, S=0.3, E=1.0):
    return [types.SimpleNamespace(T=t, S=S, E_exp=E * t / 0.5) for t in Ts]


def test_recovery_strides_and_extra_energy():
    T = 0.5
    dev = [0.1 * 0.6 ** k for k in range(12)] + [0.0] * 20      # relative T offset
    st = _strides([T * (1 + d) for d in [0, 0] + dev])
    rec = fpt.recovery(st, 2, T, 0.3, 1.0, mass=5.0)
    # 0.1 * 0.6^k <= 0.01 from k = 5 on: back at stride 2 + 5
    assert rec.recovered and rec.strides == 5
    extra = sum(1.0 * d for d in dev[:6])
    assert rec.extra_E_exp == pytest.approx(extra)
    assert rec.extra_E_m == pytest.approx(extra / (5.0 * 0.3))
    passive = fpt.recovery(st, 2, T, 0.3, energy=False)
    assert passive.strides == 5 and passive.extra_E_m == 0.0
    assert fpt.recovery(_strides([T] * 10), 2, T, 0.3).strides == 0
    assert not fpt.recovery(_strides([T] * 5 + [0.6]), 2, T, 0.3).recovered


@pytest.mark.parametrize('argv, word', [
    (['--claim', 'nope'], '--claim'), (['--only', '3'], '--only'),
    (['--only', 'robust_speed,robust_tau'], '--only'),
    (['--only', 'robust_delay', '--workers', '0'], '--workers'),
    (['--workers', '0'], '--workers')])
def test_robustness_refuses_bad_arguments(argv, word, tmp_path, capsys):
    from walker_sim.cli.main import main
    with pytest.raises(SystemExit) as e:
        main(['robustness', '--out', str(tmp_path / 'o')] + argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0] and 'Traceback' not in err[0]


def test_the_claim_keys_name_metric_and_gait():
    from walker_sim.paper import robustness_registry as reg
    keys = {c.key for c in reg.CLAIMS}
    for m in ('gsn', 'step_down', 'step_up', 'push_forward', 'push_backward',
              'steps_to_fall', 'recovery'):
        assert {m + '_passive', m + '_cpg'} <= keys
    assert next(c for c in reg.CLAIMS if c.key == 'more_robust_cpg').paper is True


def test_the_studies_b_and_c_are_registered():
    from walker_sim.paper import figures
    from walker_sim.paper import robustness_registry as reg
    assert figures.parse_only('robust_speed,robust_delay', reg.FIGURES) == [
        'robust_speed', 'robust_delay']
    assert list(reg.FIGURES) == ['robust_kh', 'robust_speed', 'robust_delay']
    rows = {c.key: c for c in reg.CLAIMS}
    for key, need in (('robustness_rises_with_stride', 'rb_speed'),
                      ('stride_costs_energy', 'rb_speed'),
                      ('velocity_feedback_walks_long_delays', 'rb_delay')):
        assert rows[key].paper is True and need in rows[key].needs
        assert rows[key].command == 'cpgwalk robustness --claim ' + key
    for need in ('rb_speed_gaits', 'rb_speed', 'rb_delay_gaits', 'rb_delay', 'speed_seed'):
        assert need in reg.PRODUCTS


def test_the_quick_grids_hold_the_metric_points():
    from walker_sim.paper import robustness_tradeoff as rt
    for quick in (True, False):
        down, up, keep = rt.SPEED_GRID[quick]
        assert set(keep) <= set(down) | set(up) | {1.0}
        assert min(keep) == 0.12 and max(keep) == 8.19
        for rule, (chain, keep) in rt.DELAY_GRID[quick].items():
            assert set(keep) <= set(chain) and 2 <= len(keep) <= 3
    assert len(rt.SPEED_GRID[True][2]) == 3 and len(rt.SPEED_GRID[False][2]) == 6


def test_rank_correlation():
    from walker_sim.paper.robustness_tradeoff import rank_correlation
    assert rank_correlation([1, 2, 3], [0.1, 5, 9]) == pytest.approx(1.0)
    assert rank_correlation([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    assert rank_correlation([1.0], [2.0]) != rank_correlation([1.0], [2.0])   # nan
