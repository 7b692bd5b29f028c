"""`cpgwalk robustness`'s reflex study (issue 22; ``paper.robustness_reflex``): its
registration, claims and figure, and (slow) the study at --quick: the figure, finite
claims, and the reflex leaving the unperturbed gait's eta as the CPG alone has it."""

import json
import math
import os
import types

import pytest

from walker_sim.paper import robustness_reflex as rrx
from walker_sim.paper import robustness_reflex_points as rxp

#: the study's point cache kept between test runs (a point's key holds its code version)
CACHE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), '.cache',
                     'test-robustness-reflex')


def test_the_study_is_registered_with_its_claims_and_figure():
    from walker_sim.paper import figures
    from walker_sim.paper import robustness_registry as reg
    assert figures.parse_only('robust_reflex', reg.FIGURES) == ['robust_reflex']
    assert {'rb_reflex', 'rb_reflex_passive'} <= set(reg.PRODUCTS)
    keys = {c.key: c for c in reg.CLAIMS}
    for m in ('step_down', 'step_up', 'push_forward', 'push_backward', 'steps_to_fall',
              'recovery', 'extra_E_m', 'eta'):
        for key in (m + '_reflex', m + '_reflex_off', 'reflex_gain_' + m):
            assert key in keys and keys[key].paper is None, key
    for key, c in keys.items():
        if 'reflex' in key:
            assert c.command == 'cpgwalk robustness --claim ' + key
            assert 'rb_reflex' in c.needs
    assert 'reflex_vs_passive_step_down' in keys and 'reflex_keeps_eta' in keys


def test_the_gain_scale_scales_the_recommended_gains_only():
    r = rxp.rx.RECOMMENDED
    assert not rxp.reflex_params(0.0).reflex
    assert rxp.config(0.0).reflex_right is None
    p = rxp.reflex_params(2.0)
    assert (p.reflex_k_p, p.reflex_k_d) == (2 * r.reflex_k_p, 2 * r.reflex_k_d)
    assert (p.reflex_power, p.reflex_max, p.reflex_mode) == (
        r.reflex_power, r.reflex_max, r.reflex_mode)
    assert rxp.reflex_params(1.0) == r
    for quick in (True, False):
        assert rrx.SCALES[quick][0] == 0.0 and 1.0 in rrx.SCALES[quick]
    assert rxp.SAMPLED_PLACEMENT.step_at_stride == rxp.SAMPLED_PLACEMENT.push_at_stride == 60
    with pytest.raises(ValueError, match='allowed'):
        rxp.reflex_metric_point(1.0, 'nope')


def _ctx(rows):
    return types.SimpleNamespace(quick=True, data={'rb_reflex': {'rows': rows}})


def _row(scale, value, eta=99.9985):
    return {'gait': {'E_m': 0.025, 'eta': eta}, 'scale': scale, 'k_p': 0.25 * scale,
            'k_d': 0.025 * scale, 'gsn': None, 'failures': {}, 'E_m': 0.025, 'eta': eta,
            'step_down': value, 'step_up': value, 'push_forward': 1e3 * value,
            'push_backward': 1e3 * value, 'mfpt': None, 'steps_to_fall': 30.0,
            'recovery_detail': None, 'recovery': 16, 'extra_E_m': 3e-3}


def test_the_claims_read_the_rows_and_the_ratios_are_against_the_cpg_alone():
    from walker_sim.paper import robustness_registry as reg
    rows = {('reflex', 0.0): _row(0.0, 0.005), ('reflex', 1.0): _row(1.0, 0.0075),
            ('passive', 10.0): dict(_row(0.0, 0.0025), gsn=16.0)}
    keys = {c.key: c for c in reg.CLAIMS}
    ctx = _ctx(rows)
    assert keys['step_down_reflex'].ours(ctx)[0] == 0.0075
    assert keys['step_down_reflex_off'].ours(ctx)[0] == 0.005
    assert keys['reflex_gain_step_down'].ours(ctx)[0] == pytest.approx(1.5)
    assert keys['reflex_vs_passive_step_down'].ours(ctx)[0] == pytest.approx(3.0)
    assert keys['reflex_keeps_eta'].ours(ctx)[0] is True
    rows[('reflex', 1.0)] = _row(1.0, 0.0075, eta=99.0)
    assert keys['reflex_keeps_eta'].ours(ctx)[0] is False


def test_the_figure_draws_every_metric_against_the_gain_with_reference_lines(tmp_path,
                                                                           monkeypatch):
    from walker_sim.plots import pyplot
    rows = {('reflex', 0.0): _row(0.0, 0.005), ('reflex', 1.0): _row(1.0, 0.0075),
            ('reflex', 4.0): _row(4.0, 0.007),
            ('passive', 10.0): dict(_row(0.0, 0.0025), gsn=16.0, eta=None)}
    saved = {}
    plt = pyplot()
    monkeypatch.setattr(plt.Figure, 'savefig', lambda fig, path, **kw: saved.update(fig=fig))
    monkeypatch.setattr(plt, 'close', lambda fig: None)
    rrx._plot(_ctx(rows), str(tmp_path / 'f.png'))
    axes = saved['fig'].axes
    assert [a.get_ylabel() for a in axes] == [label for _, label, _ in rrx.PANELS]
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == [
        s[3] for s in rrx.STYLE.values()]
    down = axes[0].get_lines()
    assert list(down[0].get_xdata()) == [0.0, 1.0, 4.0]
    assert list(down[0].get_ydata()) == pytest.approx([5.0, 7.5, 7.0])
    assert list(down[1].get_ydata()) == pytest.approx([5.0, 5.0])      # the CPG alone
    assert list(down[2].get_ydata()) == pytest.approx([2.5, 2.5])      # passive
    assert 'stride 60' in axes[0].get_title(loc='left')
    csv = rrx._rows(_ctx(rows))
    assert [r['gait'] for r in csv] == ['cpg', 'reflex', 'reflex', 'passive']


@pytest.mark.slow
def test_the_quick_study_writes_its_figure_finite_claims_and_keeps_eta(tmp_path):
    """About 90 s of CPU the first time; the points stay in CACHE for the next run."""
    from walker_sim.cli.main import main
    out = tmp_path / 'rb'
    code = main(['robustness', '--quick', '--only', 'robust_reflex', '--scheduler',
                 'inline', '--out', str(out), '--cache', CACHE])
    assert code == 0
    assert (out / 'figrobust_reflex.png').stat().st_size > 10000
    claims = json.loads((out / 'claims.json').read_text())
    claims = claims.get('claims', claims)
    ours = {k: c['ours'] for k, c in claims.items() if 'reflex' in k}
    assert len(ours) == len([c for c in rrx.CLAIMS])
    for key, v in ours.items():
        assert v is not None and (isinstance(v, bool) or math.isfinite(v)), (key, v)
    assert ours['reflex_keeps_eta'] is True
    assert ours['eta_reflex'] == pytest.approx(ours['eta_reflex_off'], rel=rrx.ETA_RTOL)
    assert ours['reflex_gain_eta'] == pytest.approx(1.0, rel=rrx.ETA_RTOL)
