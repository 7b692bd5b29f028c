"""Fig. 3 (Sect. 3.1): S, T and v of the stable passive gaits against the slope (K_h = 0),
with the smallest and largest slope; the claims on them.

Products:

* ``slope_sweep`` (Figs. 3, 4): the stable gait (attractor,
  :func:`~walker_sim.paper.slope_points.attractor`) on a grid of slopes, by continuation
  chains (:func:`slope_grids`): one down from the default slope towards the smallest,
  the others up through the route to chaos.
* ``slope_limits`` (Figs. 3, 4): the smallest slope with a stable gait (bisection on the
  existence of a stable symmetric gait, from the down chain's last gait) and the largest
  on which the walker walks (bisection on the outcome of a long walk, from the up chains'
  last walking state).

Claims: ``pdw_min_slope``, ``pdw_max_slope``, ``t_invariant_with_slope``.
"""

from typing import Dict, List

import numpy as np

from walker_sim.paper import numbers as N
from walker_sim.paper import slope_points as sp
from walker_sim.paper.axes import no_offset, slope_axis
from walker_sim.paper.entries import Claim, Figure, Product, claim_command, stated_claim
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Chain, Task


# -- products --------------------------------------------------------------------------

def _grid(a, b, step):
    n = int(round((b - a) / step))
    return [float('%.7g' % (a + i * step)) for i in range(n + 1)]


def slope_grids(quick: bool) -> Dict[str, List[float]]:
    """The chains of the slope sweep: each runs from its first slope on (the first point
    continues the stored gait there); 'down' towards the smallest slope."""
    if quick:
        return {'down': [N.DEFAULT_SLOPE, 1.4e-3, 9e-4, 7e-4, 6.5e-4, 6e-4],
                'mid': [4e-3, 6e-3],
                'up': [8e-3, 9e-3, 9.8e-3, 1.02e-2, 1.06e-2, 1.1e-2, 1.13e-2, 1.16e-2]}
    return {'down': [N.DEFAULT_SLOPE, 2.2e-3, 1.8e-3, 1.4e-3, 1.1e-3, 9e-4, 8e-4, 7.2e-4,
                     6.8e-4, 6.6e-4, 6.5e-4, 6.3e-4, 6e-4],
            'mid': _grid(3e-3, 7.2e-3, 3e-4),
            'up1': _grid(7.4e-3, 9.5e-3, 1.5e-4),
            'up2': _grid(9.6e-3, 1.06e-2, 5e-5),
            'up3': _grid(1.065e-2, 1.16e-2, 5e-5)}


def _slope_items(ctx, inputs):
    grids = slope_grids(ctx.quick)
    settle, record = (30, 32) if ctx.quick else (40, 48)
    return [Chain(sp.attractor, [{'slope': a, 'settle': settle, 'record': record}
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


def _limit_items(ctx, inputs):
    chains = inputs['slope_sweep']['chains']
    items = []
    down = chains['down']
    ok = [i for i, e in enumerate(down) if e['ok']]
    if ok:
        i = ok[-1]
        bad = down[i + 1]['slope'] if i + 1 < len(down) else down[i]['slope'] - 1e-4
        items.append(Task(sp.min_slope_point, {'state': down[i]['state'],
                                               'slope_ok': down[i]['slope'],
                                               'slope_bad': bad,
                                               'tol': 1e-6 if ctx.quick else 2e-8},
                          label='min slope'))
    ups = sorted((e for name, es in chains.items() if name != 'down' for e in es),
                 key=lambda e: e['slope'])
    walked = [i for i, e in enumerate(ups) if e['ok']]
    if walked:
        i = walked[-1]
        bad = next((e['slope'] for e in ups[i + 1:] if not e['ok']), ups[i]['slope'] + 5e-4)
        items.append(Task(sp.max_slope_point, {'state': ups[i]['state'],
                                               'slope_ok': ups[i]['slope'],
                                               'slope_bad': bad,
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


PRODUCTS = (
    Product('slope_sweep', _slope_items, _slope_finish,
            doc='the stable gait (attractor) on a grid of slopes, K_h = 0, by continuation '
                'chains'),
    Product('slope_limits', _limit_items, _limit_finish, needs=('slope_sweep',),
            doc='the smallest and largest slope with a stable gait'),
)


# -- Fig. 3 ------------------------------------------------------------------------------

def _gait_shape(p) -> str:
    """'symmetric', 'limping', 'period k' or 'aperiodic': a slope sweep's gait."""
    if p['kind'] != 'periodic':
        return 'aperiodic'
    s = p['strides'][0]
    return 'symmetric' if (p['period'] == 1 and abs(2 * s['S1'] - s['S']) < 1e-6) else (
        'limping' if p['period'] == 1 else 'period %d' % p['period'])


def _fig3_rows(ctx):
    rows = []
    for p in ctx.data['slope_sweep']['points']:
        for i, s in enumerate(p['strides']):
            rows.append({'slope_rad': p['slope'], 'kind': p['kind'], 'period': p['period'],
                         'symmetric_or_limping': _gait_shape(p),
                         'stride': i, 'T_s': s['T'], 'S_m': s['S'], 'v_m_per_s': s['v'],
                         'S1_m': s['S1'], 'theta_r_max_rad': s['theta_r_max']})
    return rows


def _limit_lines(ax, ctx, legend=False):
    lim = ctx.data.get('slope_limits') or {}
    for key, paper in (('min', N.MIN_SLOPE.value), ('max', N.MAX_SLOPE.value)):
        ax.axvline(paper * 1e3, color='0.5', ls='--', lw=1,
                   label='paper: %s slope %.4g rad' % (key, paper) if legend else None)
        ours = (lim.get(key) or {}).get('slope')
        if ours is not None:
            ax.axvline(ours * 1e3, color='C3', ls=':', lw=1.5,
                       label='ours: %s slope %.4g rad' % (key, ours) if legend else None)


def _fig3_plot(ctx, path):
    plt = pyplot()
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
        no_offset(ax)
        slope_axis(ax, label=(key == 'v'))
    axes[0].legend(loc='lower right', fontsize=8)
    axes[0].set_title('Fig. 3: passive dynamic walking against the slope (K_h = 0)')
    fig.savefig(path, dpi=110)
    plt.close(fig)


FIGURES = (
    Figure('3', 'Passive walking against the slope: S, T, v',
           needs=('slope_sweep', 'slope_limits'), rows=_fig3_rows, plot=_fig3_plot,
           csv_columns=('slope_rad', 'kind', 'period', 'symmetric_or_limping', 'stride',
                        'T_s', 'S_m', 'v_m_per_s', 'S1_m', 'theta_r_max_rad'),
           doc='every stable gait found on the slope grid: each stride of its period (or, '
               'when aperiodic, the last strides of a long walk), the paper\'s and our '
               'slope limits'),
)


# -- the claims --------------------------------------------------------------------------

def _limit_failure(ctx, which):
    fails = [f['reason'] for f in ctx.data['slope_limits']['failures'] if f['which'] == which]
    return 'not located: %s' % (fails[0] if fails else 'no bracket in the slope sweep')


def _min_slope(ctx):
    m = ctx.data['slope_limits'].get('min')
    if m is None:
        return None, _limit_failure(ctx, 'min')
    note = ('the symmetric gait ends in a fold: its largest multiplier reaches +1 '
            '(%.3f at %.6g rad) and Newton finds no gait below; bisection on "a stable '
            'fixed point exists" to %.0e rad' % (m['mu_at_limit'], m['bracket'][1],
                                                 m['tol']))
    if m.get('fold_extrapolation'):
        note += '; (1 - mu)^2 extrapolated linearly to 0 gives %.6g rad' % m['fold_extrapolation']
    return m['slope'], note


def _max_slope(ctx):
    m = ctx.data['slope_limits'].get('max')
    if m is None:
        return None, _limit_failure(ctx, 'max')
    return m['slope'], ('largest slope on which the walker, continued from the chaotic '
                        'attractor below it, walks %d strides without falling (bisection '
                        'to %.0e rad; a longer walk can only lower it: the attractor '
                        'ends in a crisis, beyond which the walk is a chaotic transient)'
                        % (m['strides'], m['tol']))


def _t_range(ctx):
    pts = ctx.data['slope_sweep']['points']
    if not pts:
        return None, 'no gait found'
    T = np.array([p['T'] for p in pts])
    rng = float((T.max() - T.min()) / T.mean())
    lo = min(pts, key=lambda p: p['slope'])['slope']
    hi = max(pts, key=lambda p: p['slope'])['slope']
    return rng, ('(max T - min T) / mean T over the %d stable gaits of the slope sweep, '
                 '%.4g to %.4g rad (T %.4f to %.4f s; S varies by %.0f %%)'
                 % (len(pts), lo, hi, T.min(), T.max(),
                    100 * (max(p['S'] for p in pts) / min(p['S'] for p in pts) - 1)))


_LIMITS = ('slope_sweep', 'slope_limits')
CLAIMS = (
    stated_claim('pdw_min_slope', N.MIN_SLOPE,
                 'no stable passive gait below %s rad' % N.MIN_SLOPE.printed, _LIMITS,
                 _min_slope),
    stated_claim('pdw_max_slope', N.MAX_SLOPE,
                 'beyond %s rad stable walking is not possible' % N.MAX_SLOPE.printed,
                 _LIMITS, _max_slope),
    Claim('t_invariant_with_slope', 'Sect. 3.1, Fig. 3',
          'the stride period T is almost invariant with the slope (ours: the relative range '
          'of T over the stable gaits)', None, '', ('slope_sweep',), _t_range,
          claim_command('t_invariant_with_slope')),
)
