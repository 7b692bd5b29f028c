"""The paper's figures: a registry of figures and of the computations ("products") they
share, run on the sweep engine (`cpgwalk figures`).

Adding a figure (Figs. 6 to 10 next)::

    register_product(Product('closed_loop_kh', items=my_items, finish=my_finish,
                             needs=('kh_sweep',)))
    register_figure(Figure('7', 'Resonance tuning for the passive speed',
                           needs=('closed_loop_kh',), rows=my_rows, plot=my_plot,
                           csv_columns=(...)))

and claims for it in :mod:`walker_sim.analysis.claims`.

* A :class:`Product` is a named computation: ``items(ctx, inputs)`` returns the sweep
  items (:class:`~walker_sim.analysis.sweep.Task`, :class:`~walker_sim.analysis.sweep.Chain`)
  to run, ``finish(ctx, inputs, results)`` turns their results into the product's data
  (a dict); ``inputs`` holds the data of the products named in ``needs``. Products are
  computed at most once per run, level by level of their dependencies; the items of all
  products of one level go to the cluster together, so independent products run in
  parallel. Point results are cached by the sweep, so a product another figure (or an
  earlier run) computed costs nothing.
* A :class:`Figure` names its products, turns their data into CSV rows
  (``rows(ctx) -> list of dicts``, written with ``csv_columns``) and draws the PNG
  (``plot(ctx, path)``). The paper's stated values are marked in the plot.
* ``--quick`` (``ctx.quick``) asks every product for its coarse grid.

The figures here: 3 (S, T, v of the stable passive gaits against the slope), 4 (the route
to chaos: the largest theta_r per stride against the slope, with PF, PD1..PD4 and
alpha_chaos) and 5 (S, f_PDW with f_pend, v against K_h at slope 2.6e-3).
"""

import csv
import dataclasses
import os
import time
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from walker_sim.analysis import route_to_chaos as rc
from walker_sim.analysis.sweep import Chain, Sweep, Task

#: The paper's stated values (Sect. 3.1) marked in the figures.
PAPER = {'min_slope': 6.44e-4, 'max_slope': 0.0114, 'alpha_chaos': 0.0103,
         'slope_fig5': 2.6e-3, 'f_pdw_kh10': 2.0}


@dataclasses.dataclass
class Product:
    name: str
    items: Callable            # (ctx, inputs) -> list of sweep items
    finish: Callable           # (ctx, inputs, results) -> dict
    needs: Sequence[str] = ()
    doc: str = ''


@dataclasses.dataclass
class Figure:
    key: str                   # '3'
    title: str
    needs: Sequence[str]       # products
    rows: Callable             # ctx -> list of dicts (the CSV)
    plot: Callable             # (ctx, path) -> None
    csv_columns: Sequence[str]
    doc: str = ''


PRODUCTS: Dict[str, Product] = {}
FIGURES: Dict[str, Figure] = {}


def register_product(p: Product) -> Product:
    PRODUCTS[p.name] = p
    return p


def register_figure(f: Figure) -> Figure:
    FIGURES[f.key] = f
    return f


class Context:
    """One `cpgwalk figures` run: the sweep, the settings, the products computed."""

    def __init__(self, sweep: Sweep, out_dir: str, quick: bool = False, log=None):
        self.sweep = sweep
        self.out_dir = out_dir
        self.quick = quick
        self.data: Dict[str, dict] = {}
        self.seconds: Dict[str, float] = {}
        self.log = log or (lambda msg: None)

    def compute(self, names: Sequence[str]) -> None:
        """Compute the named products and what they need, level by level."""
        want = []

        def add(name):
            if name in want or name in self.data:
                return
            if name not in PRODUCTS:
                raise KeyError('no product %r (known: %s)' % (name, ', '.join(PRODUCTS)))
            for dep in PRODUCTS[name].needs:
                add(dep)
            want.append(name)
        for n in names:
            add(n)
        while want:
            level = [n for n in want if all(d in self.data for d in PRODUCTS[n].needs)]
            t0 = time.perf_counter()
            plans = []
            items = []
            for name in level:
                prod = PRODUCTS[name]
                inputs = {d: self.data[d] for d in prod.needs}
                its = list(prod.items(self, inputs))
                plans.append((name, inputs, len(items), len(its)))
                items += its
            self.log('computing %s (%d sweep items)' % (', '.join(level), len(items)))
            results = self.sweep.run(items, label=' + '.join(level)) if items else []
            for name, inputs, i0, n in plans:
                self.data[name] = PRODUCTS[name].finish(self, inputs, results[i0:i0 + n])
            dt = time.perf_counter() - t0
            for name in level:
                self.seconds[name] = dt
            self.log('  done in %.1f s (%s)' % (dt, ', '.join('%s %d' % kv for kv in
                                                        self.sweep.stats.items())))
            want = [n for n in want if n not in level]


# -- products: the slope sweep (Figs. 3, 4) ------------------------------------------------

def _grid(a, b, step):
    n = int(round((b - a) / step))
    return [float('%.7g' % (a + i * step)) for i in range(n + 1)]


def slope_grids(quick: bool) -> Dict[str, List[float]]:
    """The chains of the slope sweep: each runs from its first slope on (the first point
    continues the stored gait there); 'down' towards the smallest slope."""
    if quick:
        return {'down': [2.6e-3, 1.4e-3, 9e-4, 7e-4, 6.5e-4, 6e-4],
                'mid': [4e-3, 6e-3],
                'up': [8e-3, 9e-3, 9.8e-3, 1.02e-2, 1.06e-2, 1.1e-2, 1.13e-2, 1.16e-2]}
    return {'down': [2.6e-3, 2.2e-3, 1.8e-3, 1.4e-3, 1.1e-3, 9e-4, 8e-4, 7.2e-4, 6.8e-4,
                     6.6e-4, 6.5e-4, 6.3e-4, 6e-4],
            'mid': _grid(3e-3, 7.2e-3, 3e-4),
            'up1': _grid(7.4e-3, 9.5e-3, 1.5e-4),
            'up2': _grid(9.6e-3, 1.06e-2, 5e-5),
            'up3': _grid(1.065e-2, 1.16e-2, 5e-5)}


def _slope_items(ctx, inputs):
    grids = slope_grids(ctx.quick)
    settle, record = (30, 32) if ctx.quick else (40, 48)
    return [Chain(rc.attractor, [{'slope': a, 'settle': settle, 'record': record}
                                 for a in slopes],
                  label='slope chain %s' % name, stop_after=0 if name == 'down' else 2)
            for name, slopes in grids.items()]


def _slope_finish(ctx, inputs, results):
    grids = slope_grids(ctx.quick)
    points, failures, chains = [], [], {}
    for (name, slopes), res in zip(grids.items(), results):
        chains[name] = []
        for r in res:
            entry = {'slope': r.params['slope'], 'ok': r.ok, 'reason': r.reason,
                     'state': r.state if r.ok else None}
            chains[name].append(entry)
            if r.ok:
                points.append(dict(r.value, chain=name))
            else:
                failures.append({'slope': r.params['slope'], 'chain': name,
                                 'reason': r.reason})
    points.sort(key=lambda p: p['slope'])
    return {'points': points, 'failures': failures, 'chains': chains}


register_product(Product('slope_sweep', _slope_items, _slope_finish,
                         doc='the stable gait (attractor) on a grid of slopes, K_h = 0, by '
                             'continuation chains'))


def _limit_items(ctx, inputs):
    chains = inputs['slope_sweep']['chains']
    items = []
    down = chains['down']
    ok = [i for i, e in enumerate(down) if e['ok']]
    if ok:
        i = ok[-1]
        bad = down[i + 1]['slope'] if i + 1 < len(down) else down[i]['slope'] - 1e-4
        items.append(Task(rc.min_slope_point, {'state': down[i]['state'],
                                            'slope_ok': down[i]['slope'], 'slope_bad': bad,
                                            'tol': 1e-6 if ctx.quick else 2e-8},
                          label='min slope'))
    ups = sorted((e for name, es in chains.items() if name != 'down' for e in es),
                 key=lambda e: e['slope'])
    walked = [i for i, e in enumerate(ups) if e['ok']]
    if walked:
        i = walked[-1]
        bad = next((e['slope'] for e in ups[i + 1:] if not e['ok']), ups[i]['slope'] + 5e-4)
        items.append(Task(rc.max_slope_point, {'state': ups[i]['state'],
                                            'slope_ok': ups[i]['slope'], 'slope_bad': bad,
                                            'tol': 2e-5 if ctx.quick else 1e-6,
                                            'strides': 100 if ctx.quick else 200},
                          label='max slope'))
    return items


def _limit_finish(ctx, inputs, results):
    out = {'min': None, 'max': None, 'failures': []}
    for r in results:
        kind = 'min' if r.label == 'min slope' else 'max'
        if r.ok:
            out[kind] = r.value
        else:
            out['failures'].append({'which': kind, 'reason': r.reason})
    return out


register_product(Product('slope_limits', _limit_items, _limit_finish, needs=('slope_sweep',),
                         doc='the smallest and largest slope with a stable gait'))


# -- products: the bifurcation chain (Fig. 4) ---------------------------------------------

def cascade_points(quick: bool) -> List[dict]:
    kw = dict(tol=1e-7, rtol=1e-9, newton_tol=1e-9) if quick else \
        dict(tol=1e-8, rtol=1e-9, newton_tol=1e-9)
    last = 2 if quick else 4
    pts = [dict(which='PF', **kw)]
    for n in range(1, last + 1):
        pts.append(dict(which='PD', n=n, switch=n < last, **kw))
    return pts


def _cascade_items(ctx, inputs):
    return [Chain(rc.cascade_point, cascade_points(ctx.quick), label='PF, PD1..PDn')]


def _cascade_finish(ctx, inputs, results):
    res = results[0]
    out = {'pitchfork': None, 'doublings': [], 'failures': []}
    for r in res:
        name = 'PF' if r.params['which'] == 'PF' else 'PD%d' % r.params['n']
        if not r.ok:
            out['failures'].append({'which': name, 'reason': r.reason})
            continue
        if name == 'PF':
            out['pitchfork'] = r.value
        else:
            out['doublings'].append(r.value)
    pds = [d['slope'] for d in out['doublings']]
    out['feigenbaum'] = rc.feigenbaum(pds)
    return out


register_product(Product('bifurcations', _cascade_items, _cascade_finish,
                         doc='the pitchfork and period doublings located on the multipliers'))


# -- products: the K_h sweep (Fig. 5) ------------------------------------------------------

def kh_grid(quick: bool) -> List[float]:
    if quick:
        return [0.0, 5.0, 10.0, 20.0, 61.05]
    return [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0, 25.0, 30.0, 35.0,
            40.0, 45.0, 50.0, 55.0, 61.05]


def _kh_items(ctx, inputs):
    return [Task(rc.passive_gait_point, {'slope': PAPER['slope_fig5'], 'hip_stiffness': k},
                 label='K_h %g' % k) for k in kh_grid(ctx.quick)]


def _kh_finish(ctx, inputs, results):
    pts, fails = [], []
    for r in results:
        if r.ok:
            pts.append(r.value)
        else:
            fails.append({'hip_stiffness': r.params['hip_stiffness'], 'reason': r.reason})
    return {'points': pts, 'failures': fails}


register_product(Product('kh_sweep', _kh_items, _kh_finish,
                         doc='the stable passive gait against K_h at slope 2.6e-3'))


# -- figure 3 ------------------------------------------------------------------------------

def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _no_offset(ax):
    ax.ticklabel_format(axis='y', useOffset=False, style='plain')


def _fig3_rows(ctx):
    rows = []
    for p in ctx.data['slope_sweep']['points']:
        for i, s in enumerate(p['strides']):
            rows.append({'slope_rad': p['slope'], 'kind': p['kind'], 'period': p['period'],
                         'symmetric_or_limping': _gait_shape(p),
                         'stride': i, 'T_s': s['T'], 'S_m': s['S'], 'v_m_per_s': s['v'],
                         'S1_m': s['S1'], 'theta_r_max_rad': s['theta_r_max']})
    return rows


def _gait_shape(p):
    if p['kind'] != 'periodic':
        return 'aperiodic'
    s = p['strides'][0]
    return 'symmetric' if (p['period'] == 1 and abs(2 * s['S1'] - s['S']) < 1e-6) else (
        'limping' if p['period'] == 1 else 'period %d' % p['period'])


def _slope_axis(ax, label=True):
    if label:
        ax.set_xlabel(r'slope $\alpha$ [$10^{-3}$ rad]')
    ax.grid(True, alpha=0.3)


def _limit_lines(ax, ctx, legend=False):
    lim = ctx.data.get('slope_limits') or {}
    for key, paper in (('min', PAPER['min_slope']), ('max', PAPER['max_slope'])):
        ax.axvline(paper * 1e3, color='0.5', ls='--', lw=1,
                   label='paper: %s slope %.4g rad' % (key, paper) if legend else None)
        ours = (lim.get(key) or {}).get('slope')
        if ours is not None:
            ax.axvline(ours * 1e3, color='C3', ls=':', lw=1.5,
                       label='ours: %s slope %.4g rad' % (key, ours) if legend else None)


def _fig3_plot(ctx, path):
    plt = _plt()
    pts = ctx.data['slope_sweep']['points']
    fig, axes = plt.subplots(3, 1, figsize=(8, 9.5), sharex=True, constrained_layout=True)
    groups = {'symmetric': ('C0', 'o', 'symmetric gait (period 1)'),
              'limping': ('C1', 'o', 'limping gait (period 1, half-strides differ)'),
              'aperiodic': ('0.3', '.', 'aperiodic (chaotic): last strides')}
    for ax, key, ylabel in zip(axes, ('S', 'T', 'v'),
                               ('stride length S [m]', 'stride period T [s]',
                                'gait velocity v [m/s]')):
        seen = set()
        for p in pts:
            shape = _gait_shape(p)
            color, marker, lab = groups.get(shape, ('C2', 's', 'period-k gait (k = 2, 4, ...): '
                                                                 'each stride'))
            xs = [p['slope'] * 1e3] * len(p['strides'])
            ys = [s[key] for s in p['strides']]
            ax.plot(xs, ys, marker, ms=3 if marker == '.' else 4, color=color, ls='none',
                    label=lab if lab not in seen else None)
            seen.add(lab)
        _limit_lines(ax, ctx, legend=(key == 'S'))
        ax.set_ylabel(ylabel)
        _no_offset(ax)
        _slope_axis(ax, label=(key == 'v'))
    axes[0].legend(loc='lower right', fontsize=8)
    axes[0].set_title('Fig. 3: passive dynamic walking against the slope (K_h = 0)')
    fig.savefig(path, dpi=110)
    plt.close(fig)


register_figure(Figure(
    '3', 'Passive walking against the slope: S, T, v', needs=('slope_sweep', 'slope_limits'),
    rows=_fig3_rows, plot=_fig3_plot,
    csv_columns=('slope_rad', 'kind', 'period', 'symmetric_or_limping', 'stride', 'T_s',
                 'S_m', 'v_m_per_s', 'S1_m', 'theta_r_max_rad'),
    doc='every stable gait found on the slope grid: each stride of its period (or, when '
        'aperiodic, the last strides of a long walk), the paper\'s and our slope limits'))


# -- figure 4 ------------------------------------------------------------------------------

def _branch_rows(ctx):
    """The located branches' solutions: (source, slope, period, stable, theta max per
    stride, multipliers)."""
    b = ctx.data['bifurcations']
    rows = []
    if b['pitchfork']:
        for r in b['pitchfork']['symmetric_branch']:
            rows.append(('symmetric branch (H)', r))
        rows.append(('limping seed', b['pitchfork']['limping_seed']))
    for d in b['doublings']:
        for r in d['branch']:
            rows.append(('period-%d branch' % d['period_before'], r))
        if d.get('switch') and d['switch'].get('ok'):
            rows.append(('period-%d seed' % (2 * d['period_before']), d['switch']['gait']))
    return rows


def _fig4_rows(ctx):
    rows = []
    for p in ctx.data['slope_sweep']['points']:
        for i, s in enumerate(p['strides']):
            rows.append({'source': 'attractor (slope sweep)', 'slope_rad': p['slope'],
                         'period': p['period'], 'stable': p['stable'], 'stride': i,
                         'theta_r_max_rad': s['theta_r_max'],
                         'mu_real_min': p.get('mu_real_min'),
                         'mu_real_max': p.get('mu_real_max')})
    for source, r in _branch_rows(ctx):
        for i, s in enumerate(r['strides']):
            rows.append({'source': source, 'slope_rad': r.get('slope'), 'period': r['period'],
                         'stable': r['stable'], 'stride': i,
                         'theta_r_max_rad': s['theta_r_max'],
                         'mu_real_min': r['mu_real_min'], 'mu_real_max': r['mu_real_max']})
    for name, slope, lo, hi in bifurcation_list(ctx):
        rows.append({'source': 'bifurcation %s' % name, 'slope_rad': slope, 'period': None,
                     'stable': None, 'stride': None, 'theta_r_max_rad': None,
                     'mu_real_min': lo, 'mu_real_max': hi})
    return rows


def bifurcation_list(ctx):
    """[(name, slope, bracket low, bracket high)] of PF, PD1.. (bracket in the mu
    columns of the CSV)."""
    b = ctx.data['bifurcations']
    out = []
    if b['pitchfork']:
        out.append(('PF', b['pitchfork']['slope']) + tuple(b['pitchfork']['bracket']))
    for d in b['doublings']:
        out.append(('PD%d' % d['n'], d['slope']) + tuple(d['bracket']))
    return out


_PERIOD_COLOR = {1: 'C0', 2: 'C1', 4: 'C2', 8: 'C3', 16: 'C4'}


def _fig4_panel(ax, ctx, zoom=None, main=False):
    pts = ctx.data['slope_sweep']['points']
    first = True
    for p in pts:
        if zoom and not (zoom[0] <= p['slope'] <= zoom[1]):
            continue
        th = [s['theta_r_max'] for s in p['strides']]
        ax.plot([p['slope'] * 1e3] * len(th), th, '.', ms=2.5 if p['kind'] == 'aperiodic'
                else 3.5, color='k', ls='none', zorder=3,
                label='stable gait of the slope sweep: each stride' if first else None)
        first = False
    labels = set()
    for source, r in _branch_rows(ctx):
        if r.get('slope') is None or (zoom and not (zoom[0] <= r['slope'] <= zoom[1])):
            continue
        th = [s['theta_r_max'] for s in r['strides']]
        k = r['period']
        color = _PERIOD_COLOR.get(k, 'C5')
        kind = 'symmetric' if r.get('symmetric') else 'period-%d' % k
        lab = '%s gait, %s' % (kind, 'stable' if r['stable'] else 'unstable')
        ax.plot([r['slope'] * 1e3] * len(th), th, 's' if r.get('symmetric') else 'o',
                ms=4.5, ls='none', zorder=2,
                mfc=color if r['stable'] else 'none', mec=color, mew=0.9,
                label=lab if lab not in labels else None)
        labels.add(lab)
    for name, slope, lo, hi in bifurcation_list(ctx):
        if zoom and not (zoom[0] <= slope <= zoom[1]):
            continue
        if main and name in ('PD3', 'PD4'):       # too close to PD2: see the zoom
            continue
        ax.axvline(slope * 1e3, color='0.35', lw=0.8, ls='-', zorder=1)
        ax.text(slope * 1e3, 0.98, name + ' ', rotation=90, va='top', ha='right',
                fontsize=8, color='0.2', transform=ax.get_xaxis_transform())
    fb = ctx.data['bifurcations']['feigenbaum']
    if fb.get('geometric'):
        ax.axvline(fb['geometric'] * 1e3, color='C4', ls='-.', lw=1.2,
                   label=r'ours: $\alpha_{chaos}$ = %.5f rad = PD$_{%d}$ + '
                         r'(PD$_{%d}$ - PD$_{%d}$)/($\delta$ - 1)'
                         % (fb['geometric'], fb['n'], fb['n'], fb['n'] - 1))
    ax.axvline(PAPER['alpha_chaos'] * 1e3, color='0.5', ls='--', lw=1,
               label=r'paper: $\alpha_{chaos}$ = 0.0103 rad')
    if main:
        ax.axvline(PAPER['max_slope'] * 1e3, color='0.5', ls=':', lw=1.2,
                   label='paper: largest slope 0.0114 rad')
        ours = ((ctx.data.get('slope_limits') or {}).get('max') or {}).get('slope')
        if ours is not None:
            ax.axvline(ours * 1e3, color='C3', ls=':', lw=1.2,
                       label='ours: largest slope %.5f rad' % ours)


def _fig4_plot(ctx, path):
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(9, 12.5), constrained_layout=True)
    ax = axes[0]
    pts = ctx.data['slope_sweep']['points']
    lo = min([p['slope'] for p in pts if p['slope'] >= 5e-3] or [5e-3])
    main = (max(4.9e-3, lo - 1e-4), 1.17e-2)
    _fig4_panel(ax, ctx, zoom=main, main=True)
    ax.set_xlim(main[0] * 1e3, main[1] * 1e3)
    ax.set_ylabel(r'largest $\theta_r$ per stride [rad]')
    ax.set_title('Fig. 4: route to chaos of the passive walker (K_h = 0)')
    _slope_axis(ax)
    ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7.5)
    _no_offset(ax)
    ax = axes[1]
    bl = bifurcation_list(ctx)
    pd = [s for n, s, _, _ in bl if n.startswith('PD')]
    fb = ctx.data['bifurcations']['feigenbaum']
    if pd:
        right = max(fb.get('geometric') or pd[-1], PAPER['alpha_chaos'])
        zoom = (pd[0] - 2e-4, right + 1.5e-4)
    else:
        zoom = (9.4e-3, 1.05e-2)
    _fig4_panel(ax, ctx, zoom=zoom)
    ax.set_xlim(zoom[0] * 1e3, zoom[1] * 1e3)
    ax.set_ylabel(r'largest $\theta_r$ per stride [rad]')
    txt = 'zoom: PD1 to PD%d and the onset of chaos' % len(pd)
    if fb.get('eq5_literal') is not None:
        txt += '\nEq. 5 as printed, (PD$_{%d}$ - PD$_{%d}$)/($\\delta$-1) = %.2e rad (not a ' \
               'slope)' % (fb['n'], fb['n'] - 1, fb['eq5_literal'])
    ax.set_title(txt, fontsize=9)
    _slope_axis(ax)
    ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7.5)
    _no_offset(ax)
    fig.savefig(path, dpi=110)
    plt.close(fig)


register_figure(Figure(
    '4', 'Route to chaos: largest theta_r per stride against the slope',
    needs=('slope_sweep', 'slope_limits', 'bifurcations'), rows=_fig4_rows, plot=_fig4_plot,
    csv_columns=('source', 'slope_rad', 'period', 'stable', 'stride', 'theta_r_max_rad',
                 'mu_real_min', 'mu_real_max'),
    doc='the stable gaits of the slope sweep and the branches followed to locate PF and '
        'PD1..PD4 (stable filled, unstable open), alpha_chaos by the geometric series'))


# -- figure 5 ------------------------------------------------------------------------------

def _fig5_rows(ctx):
    rows = []
    for p in sorted(ctx.data['kh_sweep']['points'], key=lambda p: p['hip_stiffness']):
        rows.append({'K_h_Nm_per_rad': p['hip_stiffness'], 'slope_rad': p['slope'],
                     'period': p.get('period'), 'T_s': p['T'], 'f_pdw_per_s': p['f'],
                     'f_pend_per_s': p['f_pend'], 'S_m': p['S'], 'v_m_per_s': p['v'],
                     'mu_abs_max': (p['multipliers'] or [None])[0]})
    return rows


def _fig5_plot(ctx, path):
    plt = _plt()
    rows = _fig5_rows(ctx)
    k = [r['K_h_Nm_per_rad'] for r in rows]
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 9), sharex=True, constrained_layout=True)
    axes[0].plot(k, [r['S_m'] for r in rows], 'o-', ms=4, color='C0', label='S')
    axes[0].set_ylabel('stride length S [m]')
    axes[1].plot(k, [r['f_pdw_per_s'] for r in rows], 'o-', ms=4, color='C0',
                 label=r'$f_{PDW}$ = 1/T (passive walker)')
    kk = np.linspace(0.0, max(k) if k else 61.05, 200)
    from walker_sim.core.walker_params import WalkerParams
    axes[1].plot(kk, [WalkerParams(hip_stiffness=float(x)).pendulum_frequency() for x in kk],
                 '--', color='C1', label=r'$f_{pend}$ (free swing-leg pendulum)')
    axes[1].plot([10.0], [PAPER['f_pdw_kh10']], '*', ms=12, color='C3', ls='none',
                 label=r'paper: $f_{PDW}$ = 2.0 1/s at K_h = 10 (Sect. 3.2.3)')
    axes[1].set_ylabel('stride frequency [1/s]')
    axes[1].legend(loc='upper left', fontsize=8)
    axes[2].plot(k, [r['v_m_per_s'] for r in rows], 'o-', ms=4, color='C0')
    axes[2].set_ylabel('gait velocity v [m/s]')
    axes[2].set_xlabel(r'hip stiffness $K_h$ [N m/rad]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _no_offset(ax)
    axes[0].set_title(r'Fig. 5: passive walking against the hip stiffness '
                      r'(slope $\alpha$ = 2.6$\times 10^{-3}$ rad)')
    fig.savefig(path, dpi=110)
    plt.close(fig)


register_figure(Figure(
    '5', 'Passive walking against the hip stiffness: S, f_PDW (f_pend dashed), v',
    needs=('kh_sweep',), rows=_fig5_rows, plot=_fig5_plot,
    csv_columns=('K_h_Nm_per_rad', 'slope_rad', 'period', 'T_s', 'f_pdw_per_s',
                 'f_pend_per_s', 'S_m', 'v_m_per_s', 'mu_abs_max'),
    doc='the stable passive gait at slope 2.6e-3 for each K_h; f_pend from Sect. 3.1'))


# -- writing -------------------------------------------------------------------------------

def write_csv(path: str, columns: Sequence[str], rows: List[dict]) -> None:
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction='ignore')
        w.writeheader()
        for r in rows:
            w.writerow({c: ('' if r.get(c) is None else r.get(c)) for c in columns})


def parse_only(text: Optional[str]) -> List[str]:
    """'3,4' -> ['3', '4'] (all registered figures for None); unknown keys raise."""
    if not text:
        return list(FIGURES)
    keys = [k.strip() for k in text.split(',') if k.strip()]
    bad = [k for k in keys if k not in FIGURES]
    if bad:
        raise ValueError('no figure %s; registered: %s' % (', '.join(bad), ', '.join(FIGURES)))
    return keys


def make_figures(ctx: Context, keys: Sequence[str]) -> List[str]:
    """Compute what the figures need, write fig<key>.csv and fig<key>.png; returns the
    files written."""
    ctx.compute(sorted({p for k in keys for p in FIGURES[k].needs}))
    files = []
    for k in keys:
        fig = FIGURES[k]
        csv_path = os.path.join(ctx.out_dir, 'fig%s.csv' % k)
        write_csv(csv_path, fig.csv_columns, fig.rows(ctx))
        png = os.path.join(ctx.out_dir, 'fig%s.png' % k)
        fig.plot(ctx, png)
        files += [png, csv_path]
    return files


# Figs. 6 to 10 (the closed loop's fixed points) register themselves here
from walker_sim.analysis import figures_cl  # noqa: E402,F401
