"""`cpgwalk robustness`, studies (b) and (c): robustness along the speed control of Sect.
3.3 (K_h 5, g_p 20, u0 from 0.12 to 8.19: does robustness rise with the stride length, at
what energy) and against the delay tau_c for Fig. 9's three rules of g_d (is velocity
feedback what makes long delays walkable).

The gaits are chains of :func:`walker_sim.paper.closed_loop_points.gait_point` that keep
their chain states (the speed control's from Sect. 3.3's seed, product ``speed_seed``;
the delay chains from the paper's default gait, product ``cl_base``); the metrics of each
gait are those of study (a) (:func:`walker_sim.paper.robustness.metric_items`).

Products: ``rb_speed_gaits``, ``rb_speed``; ``rb_delay_gaits``, ``rb_delay``. Figures
``robust_speed`` (against S, with E_m), ``robust_delay`` (against tau_c). Claims
``robustness_rises_with_stride``, ``stride_costs_energy`` (Sect. 4.2) and
``velocity_feedback_walks_long_delays`` (Sects. 3.2.3, 4.2).
"""

from typing import Dict, List

import numpy as np

from walker_sim.paper import closed_loop_points as clp
from walker_sim.paper import robustness as rb
from walker_sim.paper import robustness_points as rp
from walker_sim.paper.closed_loop_base import seed
from walker_sim.paper.entries import Claim, Figure, Product
from walker_sim.paper.speed_control import SPEED_GP, SPEED_KH
from walker_sim.sweep.items import Chain

#: (chain points down from u0 = 1, up from it, the u0 whose gaits get the metrics)
SPEED_GRID = {
    True: ([0.5, 0.25, 0.12], [2.2, 4.5, 8.19], [0.12, 1.0, 8.19]),
    False: ([0.7, 0.5, 0.35, 0.25, 0.18, 0.12], [1.5, 2.2, 3.2, 4.5, 6.0, 7.2, 8.19],
            [0.12, 0.25, 1.0, 2.2, 4.5, 8.19]),
}
#: per rule of g_d: (chain of tau_c [s], the tau_c whose gaits get the metrics). The
#: chains go one delay past the last metric point, to show where the gait ends (g_d = 0:
#: between 25 and 50 ms, as in Fig. 9; g_d = 0.08 g_p: Newton stalls at 0.15 s)
DELAY_GRID = {
    True: {'zero': ([0.0, 0.025, 0.05], [0.0, 0.025]),
           'default': ([0.05, 0.1, 0.15], [0.05, 0.1]),
           'delay': ([0.05, 0.1, 0.15, 0.2, 0.25], [0.15, 0.25])},
    False: {'zero': ([0.0, 0.01, 0.025, 0.04, 0.05], [0.0, 0.025, 0.04]),
            'default': ([0.05, 0.075, 0.1, 0.125, 0.15], [0.05, 0.075, 0.1]),
            'delay': ([0.05, 0.1, 0.15, 0.2, 0.25], [0.1, 0.2, 0.25])},
}
#: the metrics of robustness against large perturbations (Sect. 4.2's claim)
LARGE = ('step_down', 'step_up', 'push_forward', 'push_backward')


def _close(a, b):
    return abs(a - b) < 1e-9


# -- study (b): speed control by u0 ------------------------------------------------------

def _speed_gait_items(ctx, inputs):
    st = inputs['speed_seed']['state']
    if st is None:
        return []
    down, up, _ = SPEED_GRID[bool(ctx.quick)]
    return [Chain(clp.gait_point, [{'hip_stiffness': SPEED_KH, 'g_p': SPEED_GP, 'u0': u}
                                   for u in us], seed=st, label='robustness u0 %s' % name,
                  stop_after=1) for name, us in (('down', down), ('up', up))]


def _speed_gait_finish(ctx, inputs, results):
    keep = SPEED_GRID[bool(ctx.quick)][2]
    gaits, fails = {}, []
    sd = inputs['speed_seed']
    if sd['state'] is not None:
        gaits[1.0] = rp.cpg_gait(sd['value'], sd['state'])
    for res in results:
        for r in res:
            u = r.params['u0']
            if not r.ok:
                fails.append({'u0': u, 'reason': r.reason})
            elif any(_close(u, k) for k in keep):
                gaits[u] = rp.cpg_gait(r.value, r.state)
    return {'gaits': {u: gaits[u] for u in sorted(gaits) if any(_close(u, k) for k in keep)},
            'failures': fails}


def _speed_tagged(inputs):
    return [(('u0', u), g) for u, g in sorted(inputs['rb_speed_gaits']['gaits'].items())]


def _speed_items(ctx, inputs):
    return rb.metric_items(ctx, _speed_tagged(inputs))


def _speed_finish(ctx, inputs, results):
    return {'rows': rb.metric_finish(ctx, _speed_tagged(inputs), results),
            'failures': inputs['rb_speed_gaits']['failures']}


# -- study (c): the delay, Fig. 9's three rules of g_d ------------------------------------

def _delay_chain(rule, taus):
    pts = [{'hip_stiffness': 10.0, 'g_p': 19.0, 'tau_c': t, 'gd_rule': rule} for t in taus]
    if rule == 'zero':   # as Fig. 9: to tau_c = 0 on the default rule, g_d scaled to 0
        pts = [{'hip_stiffness': 10.0, 'g_p': 19.0, 'tau_c': 0.0, 'gd_rule': 'default',
                'gd_scale': x} for x in (1.0, 0.0)] + pts
    return pts


def _delay_gait_items(ctx, inputs):
    if seed(inputs) is None:
        return []
    return [Chain(clp.gait_point, _delay_chain(rule, taus), seed=seed(inputs),
                  label='robustness tau_c %s' % rule, stop_after=1)
            for rule, (taus, _) in DELAY_GRID[bool(ctx.quick)].items()]


def _delay_gait_finish(ctx, inputs, results):
    grid = DELAY_GRID[bool(ctx.quick)]
    gaits, longest, fails = {}, {}, []
    for (rule, (_, keep)), res in zip(grid.items(), results):
        longest[rule] = None
        for r in res:
            if r.params.get('gd_rule') != rule:
                if not r.ok:
                    fails.append({'rule': rule, 'tau_c': 0.0, 'reason': r.reason})
                continue
            t = r.params['tau_c']
            if not r.ok:
                fails.append({'rule': rule, 'tau_c': t, 'reason': r.reason})
                continue
            longest[rule] = t
            if any(_close(t, k) for k in keep):
                gaits[(rule, t)] = rp.cpg_gait(r.value, r.state)
    return {'gaits': gaits, 'longest': longest, 'failures': fails}


def _delay_tagged(inputs):
    return [(key, g) for key, g in sorted(inputs['rb_delay_gaits']['gaits'].items())]


def _delay_items(ctx, inputs):
    return rb.metric_items(ctx, _delay_tagged(inputs))


def _delay_finish(ctx, inputs, results):
    d = inputs['rb_delay_gaits']
    return {'rows': rb.metric_finish(ctx, _delay_tagged(inputs), results),
            'longest': d['longest'], 'failures': d['failures']}


PRODUCTS = (
    Product('rb_speed_gaits', _speed_gait_items, _speed_gait_finish, needs=('speed_seed',),
            doc='the gaits of study (b): u0 at K_h = 5, g_p = 20, chain states kept'),
    Product('rb_speed', _speed_items, _speed_finish, needs=('rb_speed_gaits',),
            doc='every robustness metric of every gait of study (b)'),
    Product('rb_delay_gaits', _delay_gait_items, _delay_gait_finish, needs=('cl_base',),
            doc='the gaits of study (c): tau_c for Fig. 9\'s three rules of g_d'),
    Product('rb_delay', _delay_items, _delay_finish, needs=('rb_delay_gaits',),
            doc='every robustness metric of every gait of study (c)'),
)


# -- figures -----------------------------------------------------------------------------

EM_PANEL = (('E_m_J_per_kg_m', r'$E_m$ [J/(kg m)]', 1.0),)
DELAY_STYLE = {'zero': ('k', ':', 'o', '$g_d$ = 0', 'k'),
               'default': ('0.55', '-', 's', '$g_d$ = 0.08 $g_p$', '0.55'),
               'delay': ('k', '--', '^', r'$g_d$ = 0.08 $g_p$ $\tau_c$ / 50 ms', 'k')}
DELAY_COLUMNS = ('case',) + rb.CSV_COLUMNS


def _speed_rows(ctx):
    rows = ctx.data['rb_speed']['rows']
    return [rb.csv_row('cpg', row) for _, row in sorted(rows.items())]


def _speed_plot(ctx, path):
    rb.plot_panels(_speed_rows(ctx), 'S_m', 'stride length S [m] ($u_0$ from %g to %g)'
                   % (SPEED_GRID[False][2][0], SPEED_GRID[False][2][-1]),
                   {'cpg': ('k', '-', 's', 'CPG walking, $K_h$ = %g N m/rad, $g_p$ = %g'
                            % (SPEED_KH, SPEED_GP), 'k')},
                   'Robustness and energy along the speed control by $u_0$ (Sect. 3.3)\n'
                   + rb.settings_note(ctx), path, panels=rb.PANELS + EM_PANEL)


def _delay_rows(ctx):
    rows = ctx.data['rb_delay']['rows']
    return [dict(rb.csv_row('cpg', row), case=tag[0]) for tag, row in sorted(rows.items())]


def _delay_plot(ctx, path):
    rb.plot_panels(_delay_rows(ctx), 'tau_c_s', r'delay $\tau_c$ [s]', DELAY_STYLE,
                   'Robustness against the delay (Fig. 9\'s rules of $g_d$), $K_h$ = 10 '
                   'N m/rad, $g_p$ = 19\n' + rb.settings_note(ctx), path, group_key='case',
                   panels=rb.PANELS + EM_PANEL)


FIGURES = (
    Figure('robust_speed', 'Robustness and E_m against the stride length S (speed '
           'control by u0)', needs=('rb_speed',), rows=_speed_rows, plot=_speed_plot,
           csv_columns=rb.CSV_COLUMNS),
    Figure('robust_delay', 'Robustness against tau_c, with and without velocity feedback',
           needs=('rb_delay',), rows=_delay_rows, plot=_delay_plot,
           csv_columns=DELAY_COLUMNS),
)


# -- claims ------------------------------------------------------------------------------

def rank_correlation(x: List[float], y: List[float]) -> float:
    """Spearman's rank correlation (no ties expected; nan with fewer than 2 points)."""
    if len(x) < 2:
        return float('nan')
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    if np.std(rx) == 0 or np.std(ry) == 0:
        return float('nan')
    return float(np.corrcoef(rx, ry)[0, 1])


def _by_stride(ctx, metric):
    rows = [r for r in ctx.data['rb_speed']['rows'].values()
            if r.get(metric) is not None and r['gait'].get('S') is not None]
    rows.sort(key=lambda r: r['gait']['S'])
    return [r['gait']['S'] for r in rows], [r[metric] for r in rows]


def _rises_with_stride(ctx):
    """True when most of the large-perturbation limits rank-correlate positively with S."""
    up, parts = 0, []
    for m in LARGE:
        s, v = _by_stride(ctx, m)
        rho = rank_correlation(s, v)
        if np.isfinite(rho):
            up += rho > 0
            parts.append('%s rho %+.2f (%.4g at S %.3f m, %.4g at S %.3f m)' % (
                m, rho, v[0], s[0], v[-1], s[-1]))
    if not parts:
        return None, 'fewer than two gaits with the limits'
    return up * 2 > len(parts), ('the verdict uses the four limits (step down/up, push '
                                 'forward/backward): %d of %d rise with S; %s'
                                 % (up, len(parts), '; '.join(parts)))


def _costs_energy(ctx):
    rows = ctx.data['rb_speed']['rows'].values()
    s = sorted((r['gait']['S'], r['gait']['E_m']) for r in rows)
    if len(s) < 2:
        return None, 'fewer than two gaits'
    rho = rank_correlation([a for a, _ in s], [b for _, b in s])
    return bool(rho > 0), 'E_m rank correlation with S %+.2f; E_m %.4g at S %.3f m, %.4g ' \
        'at S %.3f m' % (rho, s[0][1], s[0][0], s[-1][1], s[-1][0])


def _long_delays(ctx):
    """True when g_d = 0 has no stable gait at a delay where velocity feedback walks,
    and the feedback gait at its longest computed delay survives a step down and pushes."""
    d = ctx.data['rb_delay']
    lz = d['longest'].get('zero')
    fb = [(t, r) for (rule, t), r in d['rows'].items() if rule != 'zero']
    if not fb:
        return None, 'no gait with velocity feedback'
    t, row = max(fb, key=lambda p: p[0])
    survives = all((row[m] or 0.0) > 0 for m in ('step_down', 'push_forward',
                                                 'push_backward'))
    longer = lz is None or t > lz
    return bool(longer and survives), (
        'the verdict uses the existence of a stable gait along each chain and the limits '
        'of the feedback gait at the longest delay: g_d = 0 stable up to tau_c = %s s '
        '(its chain %s); with feedback at tau_c = %g s step down %.3g mm, push forward/'
        'backward %s / %s N, steps to fall %s' % (
            'none' if lz is None else '%g' % lz, _zero_end(d), t,
            1e3 * (row['step_down'] or 0.0), _g(row['push_forward']),
            _g(row['push_backward']), _g(row['steps_to_fall'])))


def _g(x):
    return 'n/a' if x is None else '%.4g' % x


def _zero_end(d):
    bad = [f for f in d['failures'] if f['rule'] == 'zero']
    return ('ends at %g s: %s' % (bad[0]['tau_c'], bad[0]['reason'])) if bad else \
        'stable at every delay computed'


CLAIMS = (
    Claim('robustness_rises_with_stride', 'Sect. 4.2', 'robustness against large '
          'perturbations grows with the swing leg\'s velocity, i.e. with larger strides',
          True, '', ('rb_speed',), _rises_with_stride,
          rb.command('robustness_rises_with_stride')),
    Claim('stride_costs_energy', 'Sect. 4.2', 'larger strides cost more energy: a trade-off '
          'between robustness and efficiency', True, '', ('rb_speed',), _costs_energy,
          rb.command('stride_costs_energy')),
    Claim('velocity_feedback_walks_long_delays', 'Sects. 3.2.3, 4.2', 'velocity feedback '
          '(g_d) is what makes walking with long delays possible', True, '',
          ('rb_delay',), _long_delays, rb.command('velocity_feedback_walks_long_delays')),
)
