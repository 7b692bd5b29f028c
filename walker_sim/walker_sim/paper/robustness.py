"""`cpgwalk robustness`, study (a): the CPG walker against the passive walker at the same
speed across K_h (Sect. 4.2: the CPG "adds a reasonable amount of robustness ... compared
to uncontrolled passive dynamic walking").

For each K_h of the grid, the passive gait on Fig. 5's slope and the CPG gait on level
ground speed-matched to it (Fig. 7's default curve: g_d, g_i follow g_p), and for each
gait the metrics of :mod:`walker_sim.paper.robustness_points`: GSN of the step time,
largest step down/up and push forward/backward survived, mean steps to fall on rough ground
(Monte Carlo in batches of seeds, one sweep task per batch) and recovery after a small
floor step.

Products: ``rb_passive`` (the passive gaits), ``rb_cpg`` (the speed-matched CPG gaits, one
chain down in K_h from the paper's default gait), ``rb_kh`` (every metric of every gait).
Figure ``robust_kh``; claims ``<metric>_passive``, ``<metric>_cpg`` at K_h = 10 and the
paper's row ``more_robust_cpg``.
"""

import textwrap
from typing import Dict, List

from walker_sim.loop import first_passage as fpt
from walker_sim.loop.limits import KINDS
from walker_sim.paper import closed_loop_points as clp
from walker_sim.paper import robustness_points as rp
from walker_sim.paper.closed_loop_base import seed
from walker_sim.paper.entries import Claim, Figure, Product
from walker_sim.paper.numbers import DEFAULT_SLOPE
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Chain, Task

#: the Monte Carlo and limit settings: (quick, default)
SETTINGS = {
    True: {'kh': [10.0], 'walks': 8, 'batch': 4, 'cap': 60, 'strides_after': 10,
           'sigma': 2e-3, 'recovery_step': -1e-3, 'recovery_strides': 60},
    False: {'kh': [10.0, 6.0, 3.0], 'walks': 24, 'batch': 6, 'cap': 200,
            'strides_after': 20, 'sigma': 2e-3, 'recovery_step': -1e-3,
            'recovery_strides': 100},
}
#: the metric columns, their units and whether larger is more robust
COLUMNS = {'gsn': ('s/m', False), 'step_down': ('m', True), 'step_up': ('m', True),
           'push_forward': ('N', True), 'push_backward': ('N', True),
           'steps_to_fall': ('steps', True), 'recovery': ('strides', False)}
REF_KH = 10.0


def settings(ctx) -> dict:
    return SETTINGS[bool(ctx.quick)]


# -- products, shared by the three studies -----------------------------------------------

def metric_items(ctx, tagged: List[tuple]) -> List[Task]:
    """Every metric of every (tag, gait): one task each, the Monte Carlo in batches."""
    s = settings(ctx)
    items = []
    for tag, gait in tagged:
        tag = ' '.join(map(str, tag))
        for m in ('gsn',) + KINDS:
            items.append(Task(rp.metric_point, {'gait': gait, 'metric': m,
                                                'strides_after': s['strides_after']},
                              label='%s %s' % (tag, m)))
        for b in range(0, s['walks'], s['batch']):
            seeds = list(range(b, min(b + s['batch'], s['walks'])))
            items.append(Task(rp.metric_point, {'gait': gait, 'metric': 'passages',
                                                'sigma': s['sigma'], 'seeds': seeds,
                                                'cap': s['cap']},
                              label='%s rough seeds %d-%d' % (tag, seeds[0], seeds[-1])))
        items.append(Task(rp.metric_point, {'gait': gait, 'metric': 'recovery',
                                            'size': s['recovery_step'],
                                            'strides_after': s['recovery_strides']},
                          label='%s recovery' % tag))
    return items


def metric_finish(ctx, tagged: List[tuple], results) -> Dict:
    """{tag: {metric: value or None, ..., 'mfpt': dict, 'failures': {...}}} in the
    order of :func:`metric_items`."""
    s = settings(ctx)
    out = {}
    it = iter(results)
    for tag, gait in tagged:
        row = {'gait': {k: v for k, v in gait.items() if k not in ('z', 'cfg')},
               'failures': {}}
        r = next(it)
        row['gsn'] = r.value['gsn'] if r.ok else None
        if not r.ok:
            row['failures']['gsn'] = r.reason
        metric_row(s, row, it)
        out[tag] = row
    return out


def metric_row(s: dict, row: dict, it) -> dict:
    """``row`` (with its ``failures``) filled from the results ``it`` of one gait's
    limits, Monte Carlo batches and recovery, in :func:`metric_items`' order after its
    GSN: the limits, ``mfpt`` and ``steps_to_fall`` (settings ``s``), the recovery's
    strides and extra E_m."""
    for m in KINDS:
        r = next(it)
        row[m] = r.value['limit'] if r.ok else None
        if not r.ok:
            row['failures'][m] = r.reason
    passages = []
    for _ in range(0, s['walks'], s['batch']):
        r = next(it)
        if r.ok:
            passages += [fpt.Passage(**p) for p in r.value['passages']]
        else:
            row['failures']['passages'] = r.reason
    est = fpt.estimate(passages, s['cap']).as_dict() if passages else None
    row['mfpt'] = est
    row['steps_to_fall'] = None if est is None else (
        est['mean'] if est['mean'] is not None else est['lower'])
    r = next(it)
    row['recovery_detail'] = r.value if r.ok else None
    row['recovery'] = r.value['strides'] if r.ok else None
    row['extra_E_m'] = r.value['extra_E_m'] if r.ok else None
    if not r.ok:
        row['failures']['recovery'] = r.reason
    return row


def _passive_items(ctx, inputs):
    return [Task(rp.passive_gait_task, {'hip_stiffness': k, 'slope': DEFAULT_SLOPE},
                 label='passive gait K_h %g' % k) for k in settings(ctx)['kh']]


def _passive_finish(ctx, inputs, results):
    return {r.params['hip_stiffness']: (r.value if r.ok else None) for r in results}


def _cpg_items(ctx, inputs):
    pts = [{'curve': 'default', 'hip_stiffness': k, 'v_target': g['v']}
           for k, g in sorted(inputs['rb_passive'].items(), reverse=True) if g]
    if not pts or inputs['cl_base']['state'] is None:
        return []
    return [Chain(clp.speed_matched_point, pts, seed=seed(inputs),
                  label='speed-matched CPG gaits', stop_after=1)]


def _cpg_finish(ctx, inputs, results):
    out = {}
    for res in results:
        for r in res:
            out[r.params['hip_stiffness']] = rp.cpg_gait(r.value, r.state) if r.ok else None
    return out


def _kh_tagged(inputs):
    tagged = []
    for kind in ('passive', 'cpg'):
        for k, g in sorted(inputs['rb_' + kind].items()):
            if g is not None:
                tagged.append(((kind, k), g))
    return tagged


def _kh_items(ctx, inputs):
    return metric_items(ctx, _kh_tagged(inputs))


def _kh_finish(ctx, inputs, results):
    return {'rows': metric_finish(ctx, _kh_tagged(inputs), results)}


PRODUCTS = (
    Product('rb_passive', _passive_items, _passive_finish,
            doc='the passive gaits of study (a), Fig. 5\'s slope'),
    Product('rb_cpg', _cpg_items, _cpg_finish, needs=('cl_base', 'rb_passive'),
            doc='the CPG gaits speed-matched to them (Fig. 7\'s default curve)'),
    Product('rb_kh', _kh_items, _kh_finish, needs=('rb_passive', 'rb_cpg'),
            doc='every robustness metric of every gait of study (a)'),
)


# -- figure ------------------------------------------------------------------------------

CSV_COLUMNS = ('gait', 'K_h_Nm_per_rad', 'g_p', 'u0', 'tau_c_s', 'g_d', 'v_m_per_s',
               'S_m', 'E_m_J_per_kg_m', 'gsn_step_time_s_per_m', 'step_down_m', 'step_up_m',
               'push_forward_N', 'push_backward_N', 'mfpt_steps', 'mfpt_lower',
               'mfpt_upper', 'mfpt_falls', 'mfpt_walks', 'mfpt_cap', 'recovery_strides',
               'extra_E_m_J_per_kg_m')


def csv_row(kind: str, row: dict) -> dict:
    g, m = row['gait'], row['mfpt'] or {}
    return {'gait': kind, 'K_h_Nm_per_rad': g.get('hip_stiffness'), 'g_p': g.get('g_p'),
            'u0': g.get('u0'), 'tau_c_s': g.get('tau_c'), 'g_d': g.get('g_d'),
            'v_m_per_s': g.get('v'), 'S_m': g.get('S'), 'E_m_J_per_kg_m': g.get('E_m'),
            'gsn_step_time_s_per_m': row['gsn'], 'step_down_m': row['step_down'],
            'step_up_m': row['step_up'], 'push_forward_N': row['push_forward'],
            'push_backward_N': row['push_backward'], 'mfpt_steps': m.get('mean'),
            'mfpt_lower': m.get('lower'), 'mfpt_upper': m.get('upper'),
            'mfpt_falls': m.get('falls'), 'mfpt_walks': m.get('walks'),
            'mfpt_cap': m.get('cap'), 'recovery_strides': row['recovery'],
            'extra_E_m_J_per_kg_m': row['extra_E_m']}


def _kh_rows(ctx):
    rows = ctx.data['rb_kh']['rows']
    return [csv_row(tag[0], row) for tag, row in sorted(rows.items())]


#: the metric panels: (column, label, scale to the label's unit)
PANELS = (('gsn_step_time_s_per_m', 'GSN of the step time [s/m]', 1.0),
          ('step_down_m', 'largest step down [mm]', 1e3),
          ('step_up_m', 'largest step up [mm]', 1e3),
          ('push_forward_N', 'largest push forward [N]', 1.0),
          ('push_backward_N', 'largest push backward [N]', 1.0),
          ('mfpt_steps', 'mean steps to fall', 1.0),
          ('recovery_strides', 'recovery [strides]', 1.0))
#: per group: (colour, line style, marker, legend, marker face); the passive markers are
#: open and larger, so that a CPG point on the same value shows inside them
STYLE = {'passive': ('0.45', ':', 'o', 'passive walking', 'none'),
         'cpg': ('k', '-', 's', 'CPG walking, speed-matched', 'k')}


def settings_note(ctx) -> str:
    """What the metrics were measured with (the figure's second title line; plot_panels
    wraps it)."""
    s, d = settings(ctx), rp.PLACEMENT
    return ('Steps and pushes at stride %d (pushes of %g s at phase %g); survived: no fall '
            'or stall in %d strides after. Steps to fall: %d walks on rough ground of '
            '$\\sigma$ = %g mm, each to a fall or %d steps (bars: the 95 %% interval; '
            '$\\triangle$: no walk fell, the interval\'s lower end). Recovery: strides '
            'until T and S are within %g %% after a step of %g mm. GSN: lower is less '
            'sensitive; the rest: higher is more robust.'
            % (d.step_at_stride, d.push_duration, d.push_phase, s['strides_after'],
               s['walks'], 1e3 * s['sigma'], s['cap'], 100 * fpt.RECOVERY_TOL,
               1e3 * s['recovery_step']))


def _draw(ax, pts, style, col, label):
    """One group's line on one panel: pts (x, y, lower, upper) sorted by x; the steps to
    fall with their interval as bars, a triangle at the lower end where no walk fell."""
    color, ls, marker, name, face = style
    xs = [p[0] for p in pts]
    ys = [p[1] if p[1] is not None else p[2] for p in pts]
    ax.plot(xs, ys, color=color, ls=ls, marker=marker, ms=7 if face == 'none' else 4,
            mfc=face, label=name,
            markevery=[i for i, p in enumerate(pts) if p[1] is not None])
    if col != 'mfpt_steps':
        return
    for x, y, lo, hi in pts:
        if y is None:
            ax.plot([x], [lo], marker='^', color=color, mfc='none', ms=8)
        elif lo is not None:        # the open-marker group's bars wide and pale, behind
            wide = face == 'none'
            ax.errorbar([x], [y], yerr=[[y - lo], [(hi if hi is not None else y) - y]],
                        color=color, capsize=0 if wide else 3, elinewidth=5 if wide else 1,
                        alpha=0.35 if wide else 1.0, zorder=1 if wide else 3, fmt='none')


def _points(rows, xkey, col, scale, group, group_key):
    """(x, y, lower, upper) of one group's rows with a value (the steps to fall: also its
    interval, and the lower end alone where no walk fell), sorted by x."""
    out = []
    for r in rows:
        if r[group_key] != group or r[xkey] is None:
            continue
        if col == 'mfpt_steps' and r[col] is None and r.get('mfpt_lower') is not None:
            out.append((r[xkey], None, r['mfpt_lower'], None))
        elif r[col] is not None:
            lo, hi = (r.get('mfpt_lower'), r.get('mfpt_upper')) if col == 'mfpt_steps' \
                else (None, None)
            out.append((r[xkey], r[col] * scale, lo, hi))
    return sorted(out, key=lambda p: p[0])


def plot_panels(rows: List[dict], xkey: str, xlabel: str, groups: Dict[str, tuple],
                title: str, path: str, group_key: str = 'gait',
                panels: tuple = PANELS) -> None:
    """One panel per metric (``panels``: (column, label, scale)) against ``xkey``, one
    line per group (``groups``: as STYLE; paper style: black and grey lines, markers on
    the computed points). ``title`` may hold a second line (the settings)."""
    plt = pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(6.5, 1.75 * len(panels) + 1.0),
                             sharex=True, constrained_layout=True)
    for ax, (col, label, scale) in zip(axes, panels):
        for g, style in groups.items():
            pts = _points(rows, xkey, col, scale, g, group_key)
            if pts:
                _draw(ax, pts, style, col, label)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    head, _, rest = title.partition('\n')
    fig.suptitle(head, fontsize=9)
    if rest:
        axes[0].set_title(textwrap.fill(rest, 128), fontsize=6.5, loc='left')
    axes[-1].set_xlabel(xlabel)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _kh_plot(ctx, path):
    plot_panels(_kh_rows(ctx), 'K_h_Nm_per_rad', r'hip stiffness $K_h$ [N m/rad]', STYLE,
                'Robustness: passive walking against speed-matched CPG walking\n'
                + settings_note(ctx), path)


FIGURES = (
    Figure('robust_kh', 'Robustness against K_h: passive and speed-matched CPG gaits',
           needs=('rb_kh',), rows=_kh_rows, plot=_kh_plot, csv_columns=CSV_COLUMNS),
)


# -- claims ------------------------------------------------------------------------------

def command(key: str) -> str:
    return 'cpgwalk robustness --claim %s' % key


def _at_ref(ctx, kind):
    rows = ctx.data['rb_kh']['rows']
    return rows.get((kind, REF_KH))


def _metric_claim(metric: str, kind: str) -> Claim:
    unit = COLUMNS[metric][0]

    def ours(ctx):
        row = _at_ref(ctx, kind)
        if row is None:
            return None, 'no %s gait at K_h = %g' % (kind, REF_KH)
        note = _note(metric, row)
        return row[metric], note
    gait = 'passive gait (slope %g)' % DEFAULT_SLOPE if kind == 'passive' else \
        'CPG gait speed-matched to it'
    return Claim('%s_%s' % (metric, kind), 'Sect. 4.2 (ours)',
                 '%s of the %s at K_h = %g' % (metric.replace('_', ' '), gait, REF_KH), None,
                 unit, ('rb_kh',), ours, command('%s_%s' % (metric, kind)))


def _note(metric, row) -> str:
    if metric == 'steps_to_fall':
        m = row['mfpt']
        if m is None:
            return 'no walks: %s' % row['failures'].get('passages', '')
        return ('%d walks, %d fell, %d reached the cap of %d steps; 95 %% CI [%.4g, %s] '
                '(censored geometric MLE, chi-square)' % (
                    m['walks'], m['falls'], m['censored'], m['cap'], m['lower'],
                    'inf' if m['upper'] is None else '%.4g' % m['upper']))
    if metric == 'recovery':
        d = row['recovery_detail']
        if d is None:
            return row['failures'].get('recovery', '')
        return 'after a %g mm step at stride 2, T and S within 1 %%; extra E_m %.3g J/(kg m)' \
            % (1e3 * d['size'], d['extra_E_m'] or 0.0)
    return row['failures'].get(metric, '')


def _more_robust(ctx):
    """True when the CPG gait is more robust than the passive one on most metrics, over
    all K_h where both exist; the note counts them."""
    rows = ctx.data['rb_kh']['rows']
    better = total = 0
    for (kind, k), row in rows.items():
        other = rows.get(('passive', k))
        if kind != 'cpg' or other is None:
            continue
        for metric, (_, larger) in COLUMNS.items():
            a, b = row[metric], other[metric]
            if a is None or b is None or a == b:
                continue
            total += 1
            better += (a > b) == larger
    if not total:
        return None, 'no pair of gaits to compare'
    return better * 2 > total, 'the CPG gait is more robust on %d of %d (metric, K_h) pairs' \
        % (better, total)


CLAIMS = tuple(_metric_claim(m, kind) for m in COLUMNS for kind in ('passive', 'cpg')) + (
    Claim('more_robust_cpg', 'Sect. 4.2', 'the CPG adds a reasonable amount of robustness '
          'to the walking model, compared to uncontrolled passive dynamic walking', True, '',
          ('rb_kh',), _more_robust, command('more_robust_cpg')),
)
