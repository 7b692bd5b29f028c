"""Figs. 7 and 8 (Sect. 3.2.1, 3.2.2): resonance tuning at the passive walker's speed. For
every K_h of Fig. 5's grid, the g_p at which the CPG-driven walker (level ground) walks at
the passive walker's speed there: S, 1/T and g_p (Fig. 7), E_m, W_m and eta (Fig. 8), for
three feedback settings; the claims on them, and the CPG's own frequency (Sect. 3.2.1).

Products (point functions: :mod:`walker_sim.paper.closed_loop_points`):

* ``speed_starts``: the speed-matched gait of each curve at K_h = 10 (one task per curve:
  the homotopy from the default gait to the curve's feedback is done once, not once per
  chain); curves ``default`` (g_d, g_i follow g_p), ``no_di`` (g_d = g_i = 0) and
  ``no_delay`` (g_d = g_i = tau_c = 0).
* ``speed_matched``: each curve as two chains (up and down in K_h) from its start; also
  the chain states the Fig. 6 and Fig. 10 products start from.
* ``speed_edges``: the smallest K_h with a stable speed-matched gait, per curve whose
  stable range ends above K_h = 0 (bisection; not under --quick, whose rows say so).

Claims: ``f_cpg``, ``f_tracks_pdw``, ``eta_min_speed_matched``, ``eta_kh61``,
``kh_min_no_di``, ``eta_min_no_di``, ``eta_top_no_di``, ``eta_top_no_delay``,
``eta_bottom_no_delay``, ``kh_min_no_delay``.
"""

import math

import numpy as np

from cpg_controller.core.cpg_core import endogenous_frequency
from walker_sim.core.walker_params import WalkerParams
from walker_sim.paper import closed_loop_points as clp
from walker_sim.paper import numbers as N
from walker_sim.paper.closed_loop_base import passive_v, seed, split
from walker_sim.paper.entries import Claim, Figure, Product, claim_command, stated_claim
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Chain, Task

CURVE_STYLE = {'default': ('k', '-', 'default feedback (g_d, g_i follow g_p)'),
               'no_di': ('k', '--', 'g_d = g_i = 0'),
               'no_delay': ('k', '-.', r'g_d = g_i = $\tau_c$ = 0')}
_WALKER = WalkerParams()
#: work of gravity per kg and m on the slope of Fig. 5 [J/(kg m)]
W_G = _WALKER.gravity * math.sin(_WALKER.slope)


# -- products ----------------------------------------------------------------------------

def _sm_start_items(ctx, inputs):
    v = passive_v(inputs)
    return [Task(clp.speed_matched_start, {'state': seed(inputs), 'curve': curve,
                                           'hip_stiffness': 10.0, 'v_target': v[10.0]},
                 label='speed-matched %s K_h 10' % curve) for curve in clp.CURVES]


def _sm_start_finish(ctx, inputs, results):
    return {r.params['curve']: {'summary': r.value['summary'] if r.ok else None,
                                'state': r.value['state'] if r.ok else None,
                                'reason': r.reason} for r in results}


def _sm_items(ctx, inputs):
    v = passive_v(inputs)
    grid = sorted(v)
    up, down = split(grid, 10.0)
    items = []
    for curve in clp.CURVES:
        start = inputs['speed_starts'][curve]
        if start['state'] is None:
            continue
        for name, ks in (('up', up[1:]), ('down', down[1:])):
            items.append(Chain(clp.speed_matched_point,
                               [{'curve': curve, 'hip_stiffness': k, 'v_target': v[k]}
                                for k in ks], seed=start['state'],
                               label='speed-matched %s %s' % (curve, name), stop_after=1))
    return items


def _sm_finish(ctx, inputs, results):
    out = {'curves': {c: [] for c in clp.CURVES}, 'failures': [], 'down_end': {},
           'states': {}, 'edge_start': {}}
    i = 0
    for curve in clp.CURVES:
        start = inputs['speed_starts'][curve]
        if start['state'] is None:
            out['failures'].append({'curve': curve, 'chain': 'start', 'hip_stiffness': 10.0,
                                    'reason': start['reason']})
            continue
        out['curves'][curve].append(start['summary'])
        first = {'params': {'hip_stiffness': 10.0}, 'state': start['state']}
        stable = {10.0: start['state']} if start['summary'].get('stable') else {}
        for name in ('up', 'down'):
            res = results[i]
            i += 1
            last_ok = first
            for r in res:
                if r.ok:
                    out['curves'][curve].append(r.value)
                    last_ok = {'params': r.params, 'state': r.state}
                    if r.value.get('stable'):
                        stable[r.params['hip_stiffness']] = r.state
                    if r.params['hip_stiffness'] in (0.0, N.KH_FIG6B.value) and \
                            curve == 'default':
                        out['states'][r.params['hip_stiffness']] = r.state
                else:
                    out['failures'].append({'curve': curve, 'chain': name,
                                            'hip_stiffness': r.params['hip_stiffness'],
                                            'reason': r.reason})
                    if name == 'down' and curve not in out['down_end']:
                        out['down_end'][curve] = {'ok': last_ok['params']['hip_stiffness'],
                                                  'bad': r.params['hip_stiffness'],
                                                  'state': last_ok['state'],
                                                  'reason': r.reason}
        # where the stable range ends below: the lowest stable K_h and the grid K_h below
        # it (unstable or without a fixed point), for the bisection of speed_edges
        below = sorted(k for k in passive_v(inputs) if stable and k < min(stable))
        if below:
            k0 = min(stable)
            out['edge_start'][curve] = {'ok': k0, 'bad': below[-1], 'state': stable[k0]}
    for curve in clp.CURVES:
        pts = {p['hip_stiffness']: p for p in out['curves'][curve]}
        out['curves'][curve] = [pts[k] for k in sorted(pts)]
    return out


def _edge_items(ctx, inputs):
    if ctx.quick:
        # located only at full resolution: near the edge |mu|max is close to 1, so each
        # bisection point is a slow speed match; under --quick the two bisections took
        # more than half of the closed-loop set's time
        return []
    sm = inputs['speed_matched']
    v = passive_v(inputs)
    items = []
    for curve, e in sorted(sm['edge_start'].items()):
        items.append(Task(clp.speed_edge, {'state': e['state'], 'curve': curve,
                                           'ok_value': e['ok'], 'bad_value': e['bad'],
                                           'v_of_kh': v, 'tol': 0.05 if ctx.quick else 0.01},
                          label='K_h edge %s' % curve))
    return items


def _edge_finish(ctx, inputs, results):
    out = {}
    for r in results:
        curve = r.params['curve']
        out[curve] = r.value if r.ok else {'edge': None, 'bad_reason': r.reason}
    return out


PRODUCTS = (
    Product('speed_starts', _sm_start_items, _sm_start_finish, needs=('kh_sweep', 'cl_base'),
            doc='the speed-matched gait of each Fig. 7 curve at K_h = 10, where its up and '
                'down chains start'),
    Product('speed_matched', _sm_items, _sm_finish, needs=('kh_sweep', 'speed_starts'),
            doc='speed-matched closed-loop gaits against K_h'),
    Product('speed_edges', _edge_items, _edge_finish, needs=('speed_matched', 'kh_sweep'),
            doc='smallest K_h with a stable speed-matched gait'),
)


# -- Figs. 7 and 8 -----------------------------------------------------------------------

def _sm_rows(ctx):
    rows = []
    pas = {p['hip_stiffness']: p for p in ctx.data['kh_sweep']['points']}
    for curve, pts in ctx.data['speed_matched']['curves'].items():
        for p in pts:
            q = pas.get(p['hip_stiffness'], {})
            rows.append({'curve': curve, 'K_h_Nm_per_rad': p['hip_stiffness'],
                         'g_p': p['g_p'], 'g_p_relative': p['g_p_relative'],
                         'g_d': p['g_d'], 'g_i': p['g_i'], 'tau_c_s': p['tau_c'],
                         'v_m_per_s': p['v'], 'v_passive_m_per_s': p['v_target'],
                         'S_m': p['S'], 'S_passive_m': q.get('S'), 'T_s': p['T'],
                         'f_per_s': p['f'], 'f_pdw_per_s': q.get('f'),
                         'E_m_J_per_kg_m': p['E_m'], 'W_m_J_per_kg_m': p['W_m'],
                         'W_g_J_per_kg_m': W_G, 'eta_percent': p['eta'],
                         'mu_abs_max': p.get('mu_max'), 'stable': p.get('stable')})
    return rows


SM_COLUMNS = ('curve', 'K_h_Nm_per_rad', 'g_p', 'g_p_relative', 'g_d', 'g_i', 'tau_c_s',
              'v_m_per_s', 'v_passive_m_per_s', 'S_m', 'S_passive_m', 'T_s', 'f_per_s',
              'f_pdw_per_s', 'E_m_J_per_kg_m', 'W_m_J_per_kg_m', 'W_g_J_per_kg_m',
              'eta_percent', 'mu_abs_max', 'stable')


def _curve_xy(pts, key):
    pts = [p for p in pts if p.get('stable')]
    return [p['hip_stiffness'] for p in pts], [p[key] for p in pts]


def _passive_xy(ctx, key):
    pts = sorted(ctx.data['kh_sweep']['points'], key=lambda p: p['hip_stiffness'])
    return [p['hip_stiffness'] for p in pts], [p[key] for p in pts]


def _fig7_plot(ctx, path):
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 9.5), sharex=True, constrained_layout=True)
    curves = ctx.data['speed_matched']['curves']
    for ax, key, ylabel in ((axes[0], 'S', 'stride length S [m]'),
                            (axes[1], 'f', 'stride frequency 1/T [1/s]')):
        x, y = _passive_xy(ctx, key)
        ax.plot(x, y, ':', color='0.45', lw=2, label='passive dynamic walking (Fig. 5)')
        for curve, pts in curves.items():
            c, ls, lab = CURVE_STYLE[curve]
            x, y = _curve_xy(pts, key)
            ax.plot(x, y, ls, color=c, marker='.', ms=5, label='CPG: ' + lab)
        ax.set_ylabel(ylabel)
    edges = ctx.data.get('speed_edges') or {}
    for curve, e in edges.items():
        if e.get('edge') is not None:
            c, ls, lab = CURVE_STYLE[curve]
            for ax in axes:
                ax.axvline(e['edge'], color='C2', ls=ls, lw=0.9)
            axes[2].plot([], [], color='C2', ls=ls, lw=0.9,
                         label='lowest K_h with a stable gait, %s: %.3g' % (lab, e['edge']))
    for number, curve in ((N.KH_MIN_NO_DI, 'no_di'), (N.KH_MIN_NO_DELAY, 'no_delay')):
        axes[2].plot([number.value], [0.04], marker='^', color='C2', ls='none', ms=7,
                     mfc='white' if curve == 'no_di' else 'C2',
                     label='paper: lowest K_h, %s: %g' % (CURVE_STYLE[curve][2],
                                                         number.value),
                     transform=axes[2].get_xaxis_transform())
    axes[1].axhline(N.F_CPG.value, color='C3', lw=0.8, ls='--',
                    label=r'$f_{CPG}$ = %s 1/s' % N.F_CPG.printed)
    for curve, pts in curves.items():
        c, ls, lab = CURVE_STYLE[curve]
        x, y = _curve_xy(pts, 'g_p_relative')
        axes[2].plot(x, y, ls, color=c, marker='.', ms=5, label='CPG: ' + lab)
    axes[2].set_yscale('log')
    axes[2].set_ylabel(r'$g_p$ / $g_{p,default}$ = $g_p$ / %.1f' % clp.G_P_DEFAULT)
    axes[2].legend(loc='upper left', fontsize=8)
    axes[2].set_xlabel(r'hip stiffness $K_h$ [N m/rad]')
    axes[0].legend(loc='upper right', fontsize=8)
    axes[1].legend(loc='upper left', fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title('Fig. 7: CPG walking at the passive walker\'s speed (level ground; '
                      'stable gaits only)', fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig8_plot(ctx, path):
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 10), sharex=True, constrained_layout=True)
    curves = ctx.data['speed_matched']['curves']
    f_cpg_x = _f_cpg_kh(ctx)
    for ax, which in ((axes[0], ('default',)), (axes[1], ('no_di', 'no_delay'))):
        ax.axhline(W_G, color='0.45', ls=':', lw=2,
                   label=r'$W_g$ of passive walking (g sin $\alpha$)')
        for curve in which:
            c, ls, lab = CURVE_STYLE[curve]
            x, y = _curve_xy(curves[curve], 'E_m')
            ax.plot(x, y, ls, color='k', marker='.', ms=5, label=r'$E_m$, ' + lab)
            x, y = _curve_xy(curves[curve], 'W_m')
            ax.plot(x, y, ls, color='0.6', marker='.', ms=5, label=r'$W_m$, ' + lab)
        ax.set_ylabel('energy per kg and m [J/(kg m)]')
        ax.legend(loc='upper right', fontsize=7.5)
    for curve, pts in curves.items():
        c, ls, lab = CURVE_STYLE[curve]
        x, y = _curve_xy(pts, 'eta')
        axes[2].plot(x, y, ls, color=c, marker='.', ms=5, label=lab)
    _paper_etas(axes[2])
    if f_cpg_x is not None:
        for ax in axes:
            ax.axvline(f_cpg_x, color='C3', lw=0.8)
        axes[2].text(f_cpg_x, 0.02, r' $f_{PDW} = f_{CPG}$', color='C3', fontsize=8,
                     transform=axes[2].get_xaxis_transform())
    axes[2].set_ylabel(r'muscle efficiency $\eta$ [%]')
    axes[2].set_xlabel(r'hip stiffness $K_h$ [N m/rad]')
    axes[2].legend(loc='lower right', fontsize=7, ncol=2)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title('Fig. 8: energy and efficiency of the gaits of Fig. 7', fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _paper_etas(ax):
    """The paper's efficiencies of Fig. 8 (Sect. 3.2.1, 3.2.2) as stars."""
    top = N.KH_FIG6B
    for number, kh, before, after, color in (
            (N.ETA_MIN_SPEED_MATCHED, 0.0, 'paper: ', ' % at K_h = 0', 'C0'),
            (N.ETA_KH61, top.value, 'paper: ', ' % at K_h = ' + top.printed, 'C0'),
            (N.ETA_MIN_NO_DI, N.KH_MIN_NO_DI.value, 'paper, no D, I: ', ' %', 'C1'),
            (N.ETA_TOP_NO_DI, top.value, 'paper, no D, I: ', ' %', 'C1'),
            (N.ETA_TOP_NO_DELAY, top.value, 'paper, no D, I, delay: ', ' %', 'C2'),
            (N.ETA_BOTTOM_NO_DELAY, N.KH_MIN_NO_DELAY.value, 'paper, no D, I, delay: ', ' %',
             'C2')):
        ax.plot([kh], [number.value], marker='*', ms=9, ls='none',
                label=before + number.printed + after, color=color)


def _f_cpg_kh(ctx):
    """The K_h at which the passive stride frequency equals f_CPG (the paper's vertical
    line), interpolated on Fig. 5's sweep."""
    x, f = _passive_xy(ctx, 'f')
    fc = endogenous_frequency()
    if len(x) < 2 or not (min(f) <= fc <= max(f)):
        return None
    return float(np.interp(fc, f, x))


FIGURES = (
    Figure('7', 'Resonance tuning at the passive speed: S, 1/T, g_p relative',
           needs=('kh_sweep', 'speed_matched', 'speed_edges'), rows=_sm_rows,
           plot=_fig7_plot, csv_columns=SM_COLUMNS),
    Figure('8', 'Energy and efficiency of the speed-matched gaits: E_m, W_m, W_g, eta',
           needs=('kh_sweep', 'speed_matched', 'speed_edges'), rows=_sm_rows,
           plot=_fig8_plot, csv_columns=SM_COLUMNS),
)


# -- the claims --------------------------------------------------------------------------

def _f_cpg(ctx):
    return endogenous_frequency(), 'uncoupled CPG (g_p = g_d = g_i = 0), Appendix C defaults'


def _curve(ctx, curve, stable=True):
    pts = ctx.data['speed_matched']['curves'].get(curve, [])
    return [p for p in pts if p.get('stable')] if stable else pts


def _sm_failure(ctx, curve):
    f = [x for x in ctx.data['speed_matched']['failures'] if x['curve'] == curve]
    return ('; failures: ' + '; '.join('K_h %g: %s' % (x['hip_stiffness'], x['reason'])
                                       for x in f[:2])) if f else ''


def _edge_point(ctx, curve):
    """The lowest stable speed-matched gait the K_h edge's bisection found, or None."""
    e = (ctx.data.get('speed_edges') or {}).get(curve) or {}
    return e.get('ok_point')


def _eta_min(curve):
    def get(ctx):
        pts = _curve(ctx, curve)
        if not pts:
            return None, 'no stable speed-matched gait' + _sm_failure(ctx, curve)
        edge = _edge_point(ctx, curve)
        if edge is not None and edge['hip_stiffness'] < pts[0]['hip_stiffness']:
            pts = [edge] + pts              # the edge bisection's last stable gait too
        p = min(pts, key=lambda p: p['eta'])
        return p['eta'], ('smallest eta over the %d stable speed-matched gaits (K_h %g to %g), '
                          'at K_h = %g (g_p = %.4g, f = %.4g 1/s)%s'
                          % (len(pts), pts[0]['hip_stiffness'], pts[-1]['hip_stiffness'],
                             p['hip_stiffness'], p['g_p'], p['f'], _sm_failure(ctx, curve)))
    return get


def _eta_at(curve, where):
    def get(ctx):
        pts = _curve(ctx, curve)
        if not pts:
            return None, 'no stable speed-matched gait' + _sm_failure(ctx, curve)
        p = pts[-1] if where == 'top' else pts[0]
        edge = _edge_point(ctx, curve) if where == 'bottom' else None
        if edge is not None and edge['hip_stiffness'] < p['hip_stiffness']:
            p = edge
        want = N.KH_FIG6B.value if where == 'top' else None
        note = ('eta of the stable speed-matched gait at the %s K_h of the curve%s, K_h = %g '
                '(g_p = %.4g, f = %.4g 1/s, |mu|max = %.4f)'
                % ('highest' if where == 'top' else 'lowest',
                   ' (the edge bisection\'s last stable point)' if p is edge else '',
                   p['hip_stiffness'], p['g_p'], p['f'], p['mu_max']))
        if want is not None and abs(p['hip_stiffness'] - want) > 1e-9:
            note += ('; NOT at K_h = %s: no stable speed-matched gait there'
                     % N.KH_FIG6B.printed) + \
                _sm_failure(ctx, curve)
        return p['eta'], note
    return get


def _kh_min(curve, key):
    def get(ctx):
        pts = _curve(ctx, curve)
        if not pts:
            return None, 'no stable speed-matched gait' + _sm_failure(ctx, curve)
        e = (ctx.data.get('speed_edges') or {}).get(curve)
        if e is None:
            if pts[0]['hip_stiffness'] == 0.0:
                return 0.0, ('a stable speed-matched gait exists down to K_h = 0, the end '
                             'of the range (|mu|max %.4f there)' % pts[0]['mu_max'])
            if ctx.quick:
                return None, ('not located with --quick (the bisection of the K_h edge): '
                              'run `%s`' % claim_command(key))
            return None, 'no edge located'
        if e.get('edge') is None:
            return None, 'edge not located: %s' % e.get('bad_reason')
        return e['edge'], ('bisection (to %g N m/rad) between the lowest K_h with a stable '
                           'speed-matched gait, %g, and %g, where %s%s'
                           % (e['tol'], e['bracket'][0], e['bracket'][1], e['bad_reason'],
                              _sm_failure(ctx, curve)))
    return get


def _eta61(ctx):
    top = N.KH_FIG6B
    pts = [p for p in _curve(ctx, 'default') if abs(p['hip_stiffness'] - top.value) < 1e-9]
    if not pts:
        return None, ('no stable speed-matched gait at K_h = %s' % top.printed
                      + _sm_failure(ctx, 'default'))
    p = pts[0]
    return p['eta'], ('speed-matched default-feedback gait at K_h = %s (g_p = %.4g, v = '
                      '%.4f m/s = passive)' % (top.printed, p['g_p'], p['v']))


def _f_tracks_pdw(ctx):
    pts = _curve(ctx, 'default')
    pas = {p['hip_stiffness']: p['f'] for p in ctx.data['kh_sweep']['points']}
    d = [(abs(p['f'] / pas[p['hip_stiffness']] - 1), p['hip_stiffness']) for p in pts
         if p['hip_stiffness'] in pas]
    if not d:
        return None, 'no stable speed-matched gait'
    worst = max(d)
    return worst[0], ('largest |1/T / f_PDW - 1| over %d speed-matched default gaits, at '
                      'K_h = %g' % (len(d), worst[1]))


#: The claim on the CPG alone (first in the claims table).
F_CPG_CLAIM = stated_claim('f_cpg', N.F_CPG,
                           'endogenous frequency of the CPG: %s 1/s' % N.F_CPG.printed, (),
                           _f_cpg, command='cpgwalk cpg-frequency')
_SM = ('kh_sweep', 'speed_matched')
_SME = _SM + ('speed_edges',)
CLAIMS = (
    Claim('f_tracks_pdw', 'Sect. 3.2.1, Fig. 7',
          'the entrained stride frequency 1/T equals f_PDW very well (ours: the largest '
          'relative deviation, default feedback)', None, '', _SM, _f_tracks_pdw,
          claim_command('f_tracks_pdw')),
    stated_claim('eta_min_speed_matched', N.ETA_MIN_SPEED_MATCHED,
                 'speed-matched CPG walking: minimal eta %s %% at K_h = 0'
                 % N.ETA_MIN_SPEED_MATCHED.printed, _SME, _eta_min('default')),
    stated_claim('eta_kh61', N.ETA_KH61, 'eta = %s %% at K_h = %s N m/rad'
                 % (N.ETA_KH61.printed, N.KH_FIG6B.printed), _SM, _eta61),
    stated_claim('kh_min_no_di', N.KH_MIN_NO_DI,
                 'without g_d, g_i: minimal K_h for stable gait %s N m/rad'
                 % N.KH_MIN_NO_DI.printed, _SME, _kh_min('no_di', 'kh_min_no_di')),
    stated_claim('eta_min_no_di', N.ETA_MIN_NO_DI,
                 'without g_d, g_i: eta down to %s %% at the lowest stride length'
                 % N.ETA_MIN_NO_DI.printed, _SME, _eta_min('no_di')),
    stated_claim('eta_top_no_di', N.ETA_TOP_NO_DI,
                 'without g_d, g_i: eta %s %% at the highest stride frequency'
                 % N.ETA_TOP_NO_DI.printed, _SM, _eta_at('no_di', 'top')),
    stated_claim('eta_top_no_delay', N.ETA_TOP_NO_DELAY,
                 'without g_d, g_i, tau_c: minimal eta %s %% at the highest stride frequency'
                 % N.ETA_TOP_NO_DELAY.printed, _SM, _eta_at('no_delay', 'top')),
    stated_claim('eta_bottom_no_delay', N.ETA_BOTTOM_NO_DELAY,
                 'without g_d, g_i, tau_c: eta %s %% at the lowest stride frequency'
                 % N.ETA_BOTTOM_NO_DELAY.printed, _SME, _eta_at('no_delay', 'bottom')),
    stated_claim('kh_min_no_delay', N.KH_MIN_NO_DELAY,
                 'without g_d, g_i, tau_c: minimal K_h %s N m/rad' % N.KH_MIN_NO_DELAY.printed,
                 _SME, _kh_min('no_delay', 'kh_min_no_delay')),
)
