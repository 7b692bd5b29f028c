"""Fig. 4 (Sect. 3.1): the passive walker's route to chaos, the largest theta_r per stride
against the slope with the pitchfork PF, the period doublings PD1..PD4 and alpha_chaos;
the claims on them.

Product ``bifurcations``: one chain (:func:`cascade_points`) that locates the pitchfork
and then each period doubling on the Floquet multipliers, every point starting from the
gait the previous one handed on (:mod:`walker_sim.paper.bifurcation_points`), and
alpha_chaos from the doubling slopes (Eqs. 4, 5). The figure also draws the stable gaits
of Fig. 3's slope sweep (:mod:`walker_sim.paper.slope`).

Claims: ``pitchfork_slope``, ``pd1_slope`` .. ``pd4_slope``, ``alpha_chaos``,
``feigenbaum_delta_estimate``.
"""

from typing import List

from walker_sim.paper import bifurcation_points as bp
from walker_sim.paper import numbers as N
from walker_sim.paper.axes import no_offset, slope_axis
from walker_sim.paper.entries import Claim, Figure, Product, claim_command, stated_claim
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Chain


# -- the product -------------------------------------------------------------------------

def cascade_points(quick: bool) -> List[dict]:
    """The points of the bifurcation chain: PF, then PD1..PD4 (--quick: PD1, PD2)."""
    kw = dict(tol=1e-7, rtol=1e-9, newton_tol=1e-9) if quick else \
        dict(tol=1e-8, rtol=1e-9, newton_tol=1e-9)
    last = 2 if quick else 4
    pts = [dict(which='PF', **kw)]
    for n in range(1, last + 1):
        pts.append(dict(which='PD', n=n, switch=n < last, **kw))
    return pts


def _cascade_items(ctx, inputs):
    return [Chain(bp.cascade_point, cascade_points(ctx.quick), label='PF, PD1..PDn')]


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
    out['feigenbaum'] = bp.feigenbaum(pds)
    return out


PRODUCTS = (
    Product('bifurcations', _cascade_items, _cascade_finish,
            doc='the pitchfork and period doublings located on the multipliers'),
)


# -- Fig. 4 ------------------------------------------------------------------------------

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


def _sweep_points(ax, ctx, zoom):
    """The stable gaits of the slope sweep, each stride's largest theta_r."""
    first = True
    for p in ctx.data['slope_sweep']['points']:
        if zoom and not (zoom[0] <= p['slope'] <= zoom[1]):
            continue
        th = [s['theta_r_max'] for s in p['strides']]
        ax.plot([p['slope'] * 1e3] * len(th), th, '.', ms=2.5 if p['kind'] == 'aperiodic'
                else 3.5, color='k', ls='none', zorder=3,
                label='stable gait of the slope sweep: each stride' if first else None)
        first = False


def _branches(ax, ctx, zoom):
    """The branches followed to locate PF and PD1..: stable filled, unstable open."""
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


def _fig4_panel(ax, ctx, zoom=None, main=False):
    _sweep_points(ax, ctx, zoom)
    _branches(ax, ctx, zoom)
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
    ax.axvline(N.ALPHA_CHAOS.value * 1e3, color='0.5', ls='--', lw=1,
               label=r'paper: $\alpha_{chaos}$ = %s rad' % N.ALPHA_CHAOS.printed)
    if main:
        ax.axvline(N.MAX_SLOPE.value * 1e3, color='0.5', ls=':', lw=1.2,
                   label='paper: largest slope %s rad' % N.MAX_SLOPE.printed)
        ours = ((ctx.data.get('slope_limits') or {}).get('max') or {}).get('slope')
        if ours is not None:
            ax.axvline(ours * 1e3, color='C3', ls=':', lw=1.2,
                       label='ours: largest slope %.5f rad' % ours)


def _fig4_plot(ctx, path):
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 12.5), constrained_layout=True)
    ax = axes[0]
    pts = ctx.data['slope_sweep']['points']
    lo = min([p['slope'] for p in pts if p['slope'] >= 5e-3] or [5e-3])
    main = (max(4.9e-3, lo - 1e-4), 1.17e-2)
    _fig4_panel(ax, ctx, zoom=main, main=True)
    ax.set_xlim(main[0] * 1e3, main[1] * 1e3)
    ax.set_ylabel(r'largest $\theta_r$ per stride [rad]')
    ax.set_title('Fig. 4: route to chaos of the passive walker (K_h = 0)')
    slope_axis(ax)
    ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7.5)
    no_offset(ax)
    ax = axes[1]
    bl = bifurcation_list(ctx)
    pd = [s for n, s, _, _ in bl if n.startswith('PD')]
    fb = ctx.data['bifurcations']['feigenbaum']
    if pd:
        right = max(fb.get('geometric') or pd[-1], N.ALPHA_CHAOS.value)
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
    slope_axis(ax)
    ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7.5)
    no_offset(ax)
    fig.savefig(path, dpi=110)
    plt.close(fig)


FIGURES = (
    Figure('4', 'Route to chaos: largest theta_r per stride against the slope',
           needs=('slope_sweep', 'slope_limits', 'bifurcations'), rows=_fig4_rows,
           plot=_fig4_plot,
           csv_columns=('source', 'slope_rad', 'period', 'stable', 'stride',
                        'theta_r_max_rad', 'mu_real_min', 'mu_real_max'),
           doc='the stable gaits of the slope sweep and the branches followed to locate PF '
               'and PD1..PD4 (stable filled, unstable open), alpha_chaos by the geometric '
               'series'),
)


# -- the claims --------------------------------------------------------------------------

def _method(v):
    return 'bisection' if v['method'] == 'bisect' else 'Illinois-bracketed'


def _cascade_failure(ctx, which):
    fails = [f['reason'] for f in ctx.data['bifurcations']['failures'] if f['which'] == which]
    return 'not located: %s' % (fails[0] if fails else 'not reached in this run '
                                '(--quick locates PD1 and PD2 only)')


def _pitchfork(ctx):
    pf = ctx.data['bifurcations'].get('pitchfork')
    if pf is None:
        return None, _cascade_failure(ctx, 'PF')
    return pf['slope'], ('the symmetric gait (fixed point of the half-stride map) gets a '
                         'real stride-map multiplier +1, %s to %.0e rad (bracket %.9g .. '
                         '%.9g, mu %.5f .. %.5f)' % (_method(pf), pf['tol'], pf['bracket'][0],
                                                      pf['bracket'][1], *pf['mu_at_bracket']))


def _pd(n):
    def get(ctx):
        ds = [d for d in ctx.data['bifurcations']['doublings'] if d['n'] == n]
        if not ds:
            return None, _cascade_failure(ctx, 'PD%d' % n)
        d = ds[0]
        return d['slope'], ('the stable %d-stride gait gets a real multiplier -1, %s to '
                            '%.0e rad (bracket %.9g .. %.9g, mu %.5f .. %.5f)'
                            % (d['period_before'], _method(d), d['tol'], d['bracket'][0],
                               d['bracket'][1], *d['mu_at_bracket']))
    return get


def _alpha_chaos(ctx):
    fb = ctx.data['bifurcations']['feigenbaum']
    if fb.get('geometric') is None:
        return None, 'needs at least two period doublings (%d located)' % fb['n']
    n = fb['n']
    return fb['geometric'], (
        'PD%d + (PD%d - PD%d)/(delta - 1) with delta = %s (the geometric series Eq. 4 '
        'implies); Eq. 5 as printed, (PD%d - PD%d)/(delta - 1), gives %.3e rad, the length '
        'of the remaining cascade, not a slope: the paper\'s %s must be the former '
        '(its PD slopes are not stated, so this is by magnitude, not by recomputation)'
        % (n, n, n - 1, N.FEIGENBAUM_DELTA.printed, n, n - 1, fb['eq5_literal'],
           N.ALPHA_CHAOS.printed))


def _pf_ratio(ctx):
    b = ctx.data['bifurcations']
    ds = b['doublings']
    if b.get('pitchfork') is None or len(ds) < 2:
        return 'n/a'
    return '%.3f' % ((ds[0]['slope'] - b['pitchfork']['slope'])
                     / (ds[1]['slope'] - ds[0]['slope']))


def _delta(ctx):
    fb = ctx.data['bifurcations']['feigenbaum']
    r = fb.get('delta_estimates') or []
    if not r:
        return None, 'needs three period doublings'
    return r[-1], ('(PD_{n-1} - PD_{n-2}) / (PD_n - PD_{n-1}) for the last n; all: %s; '
                   '(PD1 - PF) / (PD2 - PD1) = %s' % (
                       ', '.join('%.3f' % x for x in r), _pf_ratio(ctx)))


_B = ('bifurcations',)
CLAIMS = (
    Claim('pitchfork_slope', 'Sect. 3.1, Fig. 4',
          'the route to chaos starts with a pitchfork (limping gait); slope not stated',
          None, 'rad', _B, _pitchfork, claim_command('pitchfork_slope')),
) + tuple(
    Claim('pd%d_slope' % n, 'Sect. 3.1, Fig. 4', 'period doubling PD%d; slope not stated' % n,
          None, 'rad', _B, _pd(n), claim_command('pd%d_slope' % n)) for n in (1, 2, 3, 4)
) + (
    stated_claim('alpha_chaos', N.ALPHA_CHAOS,
                 'onset of chaos estimated with Eq. 5 for n = 4: %s rad'
                 % N.ALPHA_CHAOS.printed, _B, _alpha_chaos),
    stated_claim('feigenbaum_delta_estimate', N.FEIGENBAUM_DELTA,
                 'the PD intervals shrink by Feigenbaum\'s delta = %s (Eq. 4, used for Eq. 5)'
                 % N.FEIGENBAUM_DELTA.printed, _B, _delta, compare=False),
)
