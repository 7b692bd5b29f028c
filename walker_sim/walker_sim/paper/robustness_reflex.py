"""`cpgwalk robustness`, the reflex study (issue 22, Sect. 4.2's proposal): what the
nonlinear reflex (``core.reflex``, docs/science/reflex.md) buys against the CPG alone and
passive walking, and its trade-off over the reflex's gain.

At the paper's default configuration (K_h 10): the passive gait on Fig. 5's slope (the
metrics of study (a), :func:`walker_sim.paper.robustness.metric_items`, the same points
and cache), and the CPG gait of the sampled loop (the reflex exists only there) with the
recommended reflex's gains k_p, k_d times each scale of ``SCALES`` (0: the CPG alone),
each with the metrics of :mod:`walker_sim.paper.robustness_reflex_points` (disturbances at
stride 60, from a checkpoint), the Monte Carlo and limit settings those of study (a)
(``robustness.settings``).

Products ``rb_reflex_passive`` (the passive gait), ``rb_reflex`` (every metric of every
gait). Figure ``robust_reflex`` (each metric against the gain scale; the CPG alone and
passive walking as reference lines; the extra E_m during recovery, E_m and eta on the
gait). Claims: ``<metric>_reflex`` (the recommended setting R), ``<metric>_reflex_off``
(the CPG alone, the same loop), ``reflex_gain_<metric>`` (R / the CPG alone),
``reflex_vs_passive_<metric>`` (R / passive), ``reflex_keeps_eta``.
"""

from typing import List

from walker_sim.loop import first_passage as fpt
from walker_sim.loop.limits import KINDS
from walker_sim.loop.config import LoopConfig
from walker_sim.paper import robustness as rb
from walker_sim.paper import robustness_points as rp
from walker_sim.paper import robustness_reflex_points as rxp
from walker_sim.paper.entries import Claim, Figure, Product
from walker_sim.paper.numbers import DEFAULT_SLOPE
from walker_sim.sweep.items import Task

#: the gain scales of the trade-off, (quick, default); 1 is R, 0 the CPG alone
SCALES = {True: (0.0, 1.0, 4.0), False: (0.0, 0.5, 1.0, 2.0, 4.0)}
#: the metrics of the claims: (unit, larger is more robust or None: not a robustness)
METRICS = {'step_down': ('m', True), 'step_up': ('m', True), 'push_forward': ('N', True),
           'push_backward': ('N', True), 'steps_to_fall': ('steps', True),
           'recovery': ('strides', False), 'extra_E_m': ('J/(kg m)', None),
           'E_m': ('J/(kg m)', None), 'eta': ('%', None)}
#: relative tolerance of "the reflex leaves eta (and E_m) on the gait unchanged"
ETA_RTOL = 1e-5
KH = 10.0


def scales(ctx) -> tuple:
    return SCALES[bool(ctx.quick)]


# -- products ------------------------------------------------------------------------------

def _passive_items(ctx, inputs):
    return [Task(rp.passive_gait_task, {'hip_stiffness': KH, 'slope': DEFAULT_SLOPE},
                 label='passive gait K_h %g' % KH)]


def _passive_finish(ctx, inputs, results):
    r = results[0]
    return {'gait': r.value if r.ok else None, 'reason': '' if r.ok else r.reason}


def _passive_tagged(inputs):
    g = inputs['rb_reflex_passive']['gait']
    return [] if g is None else [(('passive', KH), g)]


def _sampled_items(ctx) -> List[Task]:
    s = rb.settings(ctx)
    items = []
    for k in scales(ctx):
        tag = 'reflex x%g' % k

        def task(label, **kw):
            return Task(rxp.reflex_metric_point, dict(kw, scale=float(k)),
                        label='%s %s' % (tag, label))
        items.append(task('gait', metric='gait'))
        items += [task(m, metric=m, strides_after=s['strides_after']) for m in KINDS]
        for b in range(0, s['walks'], s['batch']):
            seeds = list(range(b, min(b + s['batch'], s['walks'])))
            items.append(task('rough seeds %d-%d' % (seeds[0], seeds[-1]),
                              metric='passages', sigma=s['sigma'], seeds=seeds,
                              cap=s['cap']))
        items.append(task('recovery', metric='recovery', size=s['recovery_step'],
                          strides_after=s['recovery_strides']))
    return items


def _items(ctx, inputs):
    return rb.metric_items(ctx, _passive_tagged(inputs)) + _sampled_items(ctx)


def _sampled_row(ctx, scale, it) -> dict:
    """One gait's row from its results (in the order of :func:`_sampled_items`)."""
    s = rb.settings(ctx)
    cfg = LoopConfig()
    p = rxp.reflex_params(scale)
    r = next(it)
    gait = dict(r.value) if r.ok else {}
    gait.update(hip_stiffness=cfg.walker.hip_stiffness, g_p=cfg.cpg_right.g_p,
                u0=cfg.cpg_right.u0, tau_c=cfg.cpg_right.tau_c,
                g_d=cfg.cpg_right.g_d_effective)
    row = {'gait': gait, 'scale': scale, 'k_p': p.reflex_k_p if p.reflex else 0.0,
           'k_d': p.reflex_k_d if p.reflex else 0.0, 'gsn': None,
           'failures': {} if r.ok else {'gait': r.reason},
           'E_m': gait.get('E_m'), 'eta': gait.get('eta')}
    return rb.metric_row(s, row, it)


def _finish(ctx, inputs, results):
    tagged = _passive_tagged(inputs)
    n_passive = len(rb.metric_items(ctx, tagged))
    rows = rb.metric_finish(ctx, tagged, results[:n_passive])
    it = iter(results[n_passive:])
    for k in scales(ctx):
        rows[('reflex', k)] = _sampled_row(ctx, k, it)
    return {'rows': rows, 'passive_reason': inputs['rb_reflex_passive']['reason']}


PRODUCTS = (
    Product('rb_reflex_passive', _passive_items, _passive_finish,
            doc='the passive gait of the reflex study (K_h 10, Fig. 5\'s slope)'),
    Product('rb_reflex', _items, _finish, needs=('rb_reflex_passive',),
            doc='every robustness metric of passive walking, the CPG alone and the CPG '
                'with the reflex at each gain scale (sampled loop)'),
)


# -- figure --------------------------------------------------------------------------------

CSV_COLUMNS = ('gait', 'gain_scale', 'k_p_Nm_per_rad', 'k_d_Nms_per_rad', 'eta_percent',
               'eta_rel_to_cpg', 'E_m_rel_to_cpg') + rb.CSV_COLUMNS[1:]
PANELS = tuple(p for p in rb.PANELS if p[0] != 'gsn_step_time_s_per_m') + (
    ('extra_E_m_J_per_kg_m', 'extra $E_m$ in recovery\n[J/(kg m)]', 1.0),
    ('E_m_rel_to_cpg', '$E_m$ on the gait\nrel. to CPG alone [1e-6]', 1e6),
    ('eta_rel_to_cpg', '$\\eta$ on the gait\nrel. to CPG alone [1e-6]', 1e6))
STYLE = {'reflex': ('k', '-', 's', 'CPG + reflex (gains of R times the scale)', 'k'),
         'cpg': ('0.3', '--', '', 'CPG alone (scale 0)', '0.3'),
         'passive': ('0.45', ':', '', 'passive walking (slope %g)' % DEFAULT_SLOPE, 'none')}


def _relative(a, b):
    return None if a is None or not b else (a - b) / b


def _row(kind, row, scale, alone):
    """A CSV row; ``alone`` the CPG alone's row (eta and E_m relative to it)."""
    out = rb.csv_row(kind, row)
    out.update(gain_scale=scale, k_p_Nm_per_rad=row.get('k_p'),
               k_d_Nms_per_rad=row.get('k_d'), eta_percent=row.get('eta'),
               eta_rel_to_cpg=None, E_m_rel_to_cpg=None)
    if kind != 'passive' and alone is not None:
        out.update(eta_rel_to_cpg=_relative(row.get('eta'), alone.get('eta')),
                   E_m_rel_to_cpg=_relative(row.get('E_m'), alone.get('E_m')))
    return out


def _rows(ctx) -> List[dict]:
    """The CSV: one row per gait (the passive one with no scale)."""
    rows = ctx.data['rb_reflex']['rows']
    alone = rows.get(('reflex', 0.0))
    out = [_row('reflex' if k else 'cpg', r, k, alone)
           for (kind, k), r in sorted(rows.items()) if kind == 'reflex']
    p = rows.get(('passive', KH))
    if p is not None:
        out.append(_row('passive', p, None, None))
    return out


def _plot_rows(ctx) -> List[dict]:
    """The figure's rows: the reflex line over every scale (scale 0 the CPG alone), and
    the CPG alone and passive walking as flat reference lines over the scales' range
    (their steps to fall without the interval, which the reflex line's point at scale 0
    has for the CPG alone and the CSV for passive walking)."""
    rows = _rows(ctx)
    ks = scales(ctx)
    line = [dict(r, gait='reflex') for r in rows if r['gain_scale'] is not None]
    refs = [dict(r, gain_scale=x, mfpt_lower=None, mfpt_upper=None)
            for r in rows if r['gait'] in ('cpg', 'passive') for x in (ks[0], ks[-1])]
    return line + refs


def settings_note(ctx) -> str:
    s, d = rb.settings(ctx), rxp.SAMPLED_PLACEMENT
    return ('$K_h$ = 10 N m/rad, sampled loop (CPG, reflex), steps and pushes at stride %d '
            'after the warm start (passive: at stride 2 of its gait), pushes of %g s at '
            'phase %g; survived: no fall or stall in %d strides after. Steps to fall: %d '
            'walks on rough ground of $\\sigma$ = %g mm from stride %d, each to a fall or %d '
            'steps (bars: 95 %% interval). Recovery: strides until T and S are within %g %% '
            'after a step of %g mm, and its extra $E_m$ (the reflex\'s moment included). '
            'The reflex\'s gain scale multiplies $k_p$, $k_d$ of R.'
            % (d.step_at_stride, d.push_duration, d.push_phase, s['strides_after'],
               s['walks'], 1e3 * s['sigma'], rxp.AT - 1, s['cap'],
               100 * fpt.RECOVERY_TOL, 1e3 * s['recovery_step']))


def _plot(ctx, path):
    rb.plot_panels(_plot_rows(ctx), 'gain_scale', 'reflex gain scale (1: R, $k_p$ %g N m/rad, '
                   '$k_d$ %g N m s/rad)' % (rxp.rx.RECOMMENDED.reflex_k_p,
                                            rxp.rx.RECOMMENDED.reflex_k_d), STYLE,
                   'Robustness with the nonlinear reflex (Sect. 4.2\'s proposal) against its '
                   'gain\n' + settings_note(ctx), path, panels=PANELS)


FIGURES = (
    Figure('robust_reflex', 'Robustness and efficiency against the reflex\'s gain, with the '
           'CPG alone and passive walking', needs=('rb_reflex',), rows=_rows, plot=_plot,
           csv_columns=CSV_COLUMNS),
)


# -- claims --------------------------------------------------------------------------------

PROPOSAL = ('Sect. 4.2 proposes (untested) that reflexes with non-linear gains could improve '
            'the robustness and the speed of recovery, leaving the limit cycle and its '
            'energy efficiency intact: ')


def _get(ctx, kind, scale, metric):
    row = ctx.data['rb_reflex']['rows'].get((kind, scale))
    if row is None:
        return None, 'no %s gait' % kind
    note = row['failures'].get(metric, '') or row['failures'].get('gait', '')
    if metric == 'steps_to_fall' and row['mfpt'] is not None:
        m = row['mfpt']
        note = '%d walks, %d fell; 95 %% CI [%.4g, %s]' % (
            m['walks'], m['falls'], m['lower'],
            'inf' if m['upper'] is None else '%.4g' % m['upper'])
    return row.get(metric), note


def _value_claim(metric, scale, suffix, who):
    key = '%s_%s' % (metric, suffix)

    def ours(ctx):
        return _get(ctx, 'reflex', scale, metric)
    return Claim(key, 'Sect. 4.2 (ours)', PROPOSAL + '%s of %s (K_h 10, sampled loop, '
                 'disturbed at stride %d)' % (metric.replace('_', ' '), who, rxp.AT),
                 None, METRICS[metric][0], ('rb_reflex',), ours, rb.command(key))


def _ratio_claim(metric, against):
    key = ('reflex_gain_%s' if against == 'cpg' else 'reflex_vs_passive_%s') % metric

    def ours(ctx):
        a, na = _get(ctx, 'reflex', 1.0, metric)
        b, nb = _get(ctx, 'reflex', 0.0, metric) if against == 'cpg' else \
            _get(ctx, 'passive', KH, metric)
        if a is None or b is None or b == 0:
            return None, 'no ratio: R %s, %s %s %s' % (a, against, b, na or nb)
        return a / b, 'R %.6g, %s %.6g' % (a, 'the CPG alone' if against == 'cpg'
                                           else 'passive', b)
    who = 'the CPG alone' if against == 'cpg' else 'passive walking'
    return Claim(key, 'Sect. 4.2 (ours)', PROPOSAL + '%s with the reflex R over %s'
                 % (metric.replace('_', ' '), who), None, '', ('rb_reflex',), ours,
                 rb.command(key))


def _keeps_eta(ctx):
    """True when eta and E_m on the unperturbed gait with R equal the CPG alone's to
    ETA_RTOL (relative)."""
    e1, _ = _get(ctx, 'reflex', 1.0, 'eta')
    e0, _ = _get(ctx, 'reflex', 0.0, 'eta')
    m1, _ = _get(ctx, 'reflex', 1.0, 'E_m')
    m0, _ = _get(ctx, 'reflex', 0.0, 'E_m')
    if None in (e1, e0, m1, m0):
        return None, 'no gait'
    de, dm = (e1 - e0) / e0, (m1 - m0) / m0
    return bool(abs(de) <= ETA_RTOL and dm <= ETA_RTOL), (
        'stride %d: eta %.9g %% with R, %.9g %% alone (relative %+.2g); E_m %+.2g relative'
        % (rxp.AT - 2, e1, e0, de, dm))


CLAIMS = tuple(
    _value_claim(m, 1.0, 'reflex', 'the CPG with the reflex R') for m in METRICS) + tuple(
    _value_claim(m, 0.0, 'reflex_off', 'the CPG alone') for m in METRICS) + tuple(
    _ratio_claim(m, 'cpg') for m in METRICS) + tuple(
    _ratio_claim(m, 'passive') for m, (_, larger) in METRICS.items()
    if larger is not None) + (
    Claim('reflex_keeps_eta', 'Sect. 4.2 (ours)', PROPOSAL + 'eta and E_m on the '
          'unperturbed gait with the reflex R equal the CPG alone\'s (relative %g)'
          % ETA_RTOL, None, '', ('rb_reflex',), _keeps_eta, rb.command('reflex_keeps_eta')),
)
