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
    assert list(reg.FIGURES) == ['robust_kh', 'robust_speed', 'robust_delay', 'robust_reflex']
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


def test_the_robustness_figure_shows_every_metric_its_interval_and_its_settings(
        tmp_path, monkeypatch):
    """The panels of the three figures: the seven metrics with units, the steps to fall
    with its interval (its lower end where no walk fell), coincident passive and CPG
    values both visible (open passive markers), and the settings in the title."""
    import types
    from walker_sim.paper import robustness as rb
    from walker_sim.plots import pyplot
    base = {c: None for c in rb.CSV_COLUMNS}
    rows = [dict(base, gait='passive', K_h_Nm_per_rad=10.0, gsn_step_time_s_per_m=16.5,
                 push_backward_N=4.625, mfpt_steps=29.0, mfpt_lower=14.0, mfpt_upper=73.0,
                 recovery_strides=17),
            dict(base, gait='cpg', K_h_Nm_per_rad=10.0, gsn_step_time_s_per_m=16.4,
                 push_backward_N=4.625, mfpt_lower=60.0, recovery_strides=13)]
    assert rb._points(rows, 'K_h_Nm_per_rad', 'mfpt_steps', 1.0, 'cpg', 'gait') == [
        (10.0, None, 60.0, None)]
    assert rb._points(rows, 'K_h_Nm_per_rad', 'mfpt_steps', 1.0, 'passive', 'gait') == [
        (10.0, 29.0, 14.0, 73.0)]
    assert [c for c, _, _ in rb.PANELS] == [
        'gsn_step_time_s_per_m', 'step_down_m', 'step_up_m', 'push_forward_N',
        'push_backward_N', 'mfpt_steps', 'recovery_strides']
    assert all('[' in label for c, label, _ in rb.PANELS if c != 'mfpt_steps')
    assert rb.STYLE['passive'][4] == 'none' and rb.STYLE['cpg'][4] != 'none'
    note = rb.settings_note(types.SimpleNamespace(quick=True))
    for words in ('stride 2', '0.1 s at phase 0.5', '10 strides after', '8 walks',
                  '= 2 mm', '60 steps', '95 % interval', 'within 1 %', '-1 mm'):
        assert words in note, words
    saved = {}
    plt = pyplot()
    monkeypatch.setattr(plt.Figure, 'savefig', lambda fig, path, **kw: saved.update(
        fig=fig, path=path))
    monkeypatch.setattr(plt, 'close', lambda fig: None)
    rb.plot_panels(rows, 'K_h_Nm_per_rad', 'K_h', rb.STYLE, 'title\n' + note,
                   str(tmp_path / 'f.png'))
    axes = saved['fig'].axes
    assert [a.get_ylabel() for a in axes] == [label for _, label, _ in rb.PANELS]
    assert saved['fig']._suptitle.get_text() == 'title'
    assert 'Steps and pushes' in axes[0].get_title(loc='left')
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == [
        'passive walking', 'CPG walking, speed-matched']
    push = axes[4].get_lines()
    assert [ln.get_markerfacecolor() for ln in push] == ['none', 'k']
    # the CPG steps to fall: a triangle at the lower end, no square
    tri = [ln for ln in axes[5].get_lines() if ln.get_marker() == '^']
    assert len(tri) == 1 and list(tri[0].get_ydata()) == [60.0]
