"""Figs. 6 to 10 of the paper and the products behind them: the CPG-driven walker's gaits
as closed-loop fixed points (:mod:`walker_sim.analysis.closed_loop_sweeps`), registered
into :mod:`walker_sim.analysis.figures`.

Products:

* ``speed_matched`` (Figs. 6 to 8): for every K_h of Fig. 5's grid, the g_p at which the
  closed loop walks at the passive walker's speed there, three curves (default feedback,
  g_d = g_i = 0, g_d = g_i = tau_c = 0), each two chains (up and down) from its point at
  K_h = 10 (``speed_starts``, one task per curve: the homotopy to the curve's feedback is
  done once, not once per chain).
* ``speed_edges``: the smallest K_h with a stable speed-matched gait, per curve whose
  down chain ends before K_h = 0 (bisection).
* ``fig6_series``: one stride of the speed-matched default gait at K_h = 0 and 61.05,
  and the passive gait's.
* ``tau_sweep`` (Fig. 9) and ``max_delay``: tau_c from 0 up at K_h = 10, g_p = 19 for
  g_d = 0, g_d = 0.08 g_p and g_d = 0.08 g_p tau_c / 50 ms; the largest stable tau_c of
  the last by regula falsi on |mu|max = 1.
* ``gp_seeds``, ``gp_kh`` (Fig. 10): g_p followed at K_h = 10 from 19 to 20, 60 and 100,
  then K_h up and down from there for each; the ends of the stable ranges. ``gp2_kh``:
  g_p = 2 from the speed-matched default gait at K_h = 0 (g_p 2.085), K_h up from 0.
* ``speed_seed``, ``speed_control`` (Sect. 3.3, in ``fig10.csv``): the gait at K_h = 5,
  g_p = 20 (reached from K_h = 10, g_p = 19), then u0 from 1 down to 0.12 and up to 8.19.
"""

import math
from typing import Dict, List

import numpy as np

from walker_sim.analysis import closed_loop_sweeps as cls
from walker_sim.analysis import figures as F
from walker_sim.analysis.sweep import Chain, Task

PAPER_CL = {'eta_min_speed_matched': 96.9, 'eta_kh61': 99.4, 'kh_min_no_di': 0.05,
            'eta_min_no_di': 66.8, 'eta_top_no_di': 58.3, 'eta_top_no_delay': 99.97,
            'eta_bottom_no_delay': 62.5, 'kh_min_no_delay': 0.15, 'max_delay': 0.244,
            'good_eta_delay': 0.15, 'speed_v': (0.28, 0.75), 'speed_s': (0.20, 0.54),
            'speed_u0': (0.12, 8.19), 'f_cpg': 0.62}
CURVE_STYLE = {'default': ('k', '-', 'default feedback (g_d, g_i follow g_p)'),
               'no_di': ('k', '--', 'g_d = g_i = 0'),
               'no_delay': ('k', '-.', r'g_d = g_i = $\tau_c$ = 0')}
W_G = 9.81 * math.sin(2.6e-3)        # work of gravity per kg and m on the Fig. 5 slope


def _split(grid: List[float], start: float):
    up = [k for k in grid if k >= start]
    down = [start] + sorted([k for k in grid if k < start], reverse=True)
    return up, down


# -- the seed of every chain ----------------------------------------------------------------

def _base_items(ctx, inputs):
    return [Task(cls.base_point, {}, label='the paper\'s default gait')]


def _base_finish(ctx, inputs, results):
    r = results[0]
    return {'state': r.value['state'] if r.ok else None,
            'summary': r.value['summary'] if r.ok else None, 'reason': r.reason}


F.register_product(F.Product('cl_base', _base_items, _base_finish,
                             doc='the paper\'s default closed-loop gait from its warm start'))


def _seed(inputs):
    return inputs['cl_base']['state']


# -- speed matched (Figs. 6 to 8) --------------------------------------------------------

def _passive_v(inputs) -> Dict[float, float]:
    return {p['hip_stiffness']: p['v'] for p in inputs['kh_sweep']['points']}


def _sm_start_items(ctx, inputs):
    v = _passive_v(inputs)
    return [Task(cls.speed_matched_start, {'state': _seed(inputs), 'curve': curve,
                                           'hip_stiffness': 10.0, 'v_target': v[10.0]},
                 label='speed-matched %s K_h 10' % curve) for curve in cls.CURVES]


def _sm_start_finish(ctx, inputs, results):
    return {r.params['curve']: {'summary': r.value['summary'] if r.ok else None,
                                'state': r.value['state'] if r.ok else None,
                                'reason': r.reason} for r in results}


F.register_product(F.Product('speed_starts', _sm_start_items, _sm_start_finish,
                             needs=('kh_sweep', 'cl_base'),
                             doc='the speed-matched gait of each Fig. 7 curve at K_h = 10, '
                                 'where its up and down chains start'))


def _sm_items(ctx, inputs):
    v = _passive_v(inputs)
    grid = sorted(v)
    up, down = _split(grid, 10.0)
    items = []
    for curve in cls.CURVES:
        start = inputs['speed_starts'][curve]
        if start['state'] is None:
            continue
        for name, ks in (('up', up[1:]), ('down', down[1:])):
            items.append(Chain(cls.speed_matched_point,
                               [{'curve': curve, 'hip_stiffness': k, 'v_target': v[k]}
                                for k in ks], seed=start['state'],
                               label='speed-matched %s %s' % (curve, name), stop_after=1))
    return items


def _sm_finish(ctx, inputs, results):
    out = {'curves': {c: [] for c in cls.CURVES}, 'failures': [], 'down_end': {},
           'states': {}, 'edge_start': {}}
    i = 0
    for curve in cls.CURVES:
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
                    if r.params['hip_stiffness'] in (0.0, 61.05) and curve == 'default':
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
        below = sorted(k for k in _passive_v(inputs) if stable and k < min(stable))
        if below:
            k0 = min(stable)
            out['edge_start'][curve] = {'ok': k0, 'bad': below[-1], 'state': stable[k0]}
    for curve in cls.CURVES:
        pts = {p['hip_stiffness']: p for p in out['curves'][curve]}
        out['curves'][curve] = [pts[k] for k in sorted(pts)]
    return out


F.register_product(F.Product('speed_matched', _sm_items, _sm_finish,
                             needs=('kh_sweep', 'speed_starts'),
                             doc='speed-matched closed-loop gaits against K_h'))


def _edge_items(ctx, inputs):
    sm = inputs['speed_matched']
    v = _passive_v(inputs)
    items = []
    for curve, e in sorted(sm['edge_start'].items()):
        items.append(Task(cls.speed_edge, {'state': e['state'], 'curve': curve,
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


F.register_product(F.Product('speed_edges', _edge_items, _edge_finish,
                             needs=('speed_matched', 'kh_sweep'),
                             doc='smallest K_h with a stable speed-matched gait'))


def _f6_items(ctx, inputs):
    sm = inputs['speed_matched']
    v = _passive_v(inputs)
    return [Task(cls.fig6_point, {'state': sm['states'][k], 'hip_stiffness': k,
                                  'v_target': v[k]}, label='Fig. 6 K_h %g' % k)
            for k in (0.0, 61.05) if k in sm['states']]


def _f6_finish(ctx, inputs, results):
    return {'panels': [r.value for r in results if r.ok],
            'failures': [{'hip_stiffness': r.params['hip_stiffness'], 'reason': r.reason}
                         for r in results if not r.ok]}


F.register_product(F.Product('fig6_series', _f6_items, _f6_finish,
                             needs=('speed_matched', 'kh_sweep'),
                             doc='one stride of CPG-driven and passive walking'))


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
    plt = F._plt()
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
    for key, curve in (('kh_min_no_di', 'no_di'), ('kh_min_no_delay', 'no_delay')):
        axes[2].plot([PAPER_CL[key]], [0.04], marker='^', color='C2', ls='none', ms=7,
                     mfc='white' if curve == 'no_di' else 'C2',
                     label='paper: lowest K_h, %s: %g' % (CURVE_STYLE[curve][2],
                                                         PAPER_CL[key]),
                     transform=axes[2].get_xaxis_transform())
    axes[1].axhline(PAPER_CL['f_cpg'], color='C3', lw=0.8, ls='--',
                    label=r'$f_{CPG}$ = 0.62 1/s')
    for curve, pts in curves.items():
        c, ls, lab = CURVE_STYLE[curve]
        x, y = _curve_xy(pts, 'g_p_relative')
        axes[2].plot(x, y, ls, color=c, marker='.', ms=5, label='CPG: ' + lab)
    axes[2].set_yscale('log')
    axes[2].set_ylabel(r'$g_p$ / $g_{p,default}$ = $g_p$ / 2.0')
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
    plt = F._plt()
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
    for key, kh, lab in (('eta_min_speed_matched', 0.0, 'paper: 96.9 % at K_h = 0'),
                         ('eta_kh61', 61.05, 'paper: 99.4 % at K_h = 61.05'),
                         ('eta_min_no_di', 0.05, 'paper, no D, I: 66.8 %'),
                         ('eta_top_no_di', 61.05, 'paper, no D, I: 58.3 %'),
                         ('eta_top_no_delay', 61.05, 'paper, no D, I, delay: 99.97 %'),
                         ('eta_bottom_no_delay', 0.15, 'paper, no D, I, delay: 62.5 %')):
        axes[2].plot([kh], [PAPER_CL[key]], marker='*', ms=9, ls='none',
                     label=lab, color={'eta_min_speed_matched': 'C0', 'eta_kh61': 'C0',
                                       'eta_min_no_di': 'C1', 'eta_top_no_di': 'C1'
                                       }.get(key, 'C2'))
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


def _f_cpg_kh(ctx):
    """The K_h at which the passive stride frequency equals f_CPG (the paper's vertical
    line), interpolated on Fig. 5's sweep."""
    from cpg_controller.core.cpg_core import endogenous_frequency
    x, f = _passive_xy(ctx, 'f')
    fc = endogenous_frequency()
    if len(x) < 2 or not (min(f) <= fc <= max(f)):
        return None
    return float(np.interp(fc, f, x))


def _fig6_rows(ctx):
    rows = []
    for p in ctx.data['fig6_series']['panels']:
        for kind in ('cpg', 'passive'):
            s = p[kind]
            for t, th, om, M in zip(s['t'], s['theta_r'], s['omega_r'], s['M_r']):
                rows.append({'K_h_Nm_per_rad': p['hip_stiffness'], 'kind': kind, 't_s': t,
                             't_over_T': t / s['T'], 'theta_r_rad': th,
                             'omega_r_rad_per_s': om, 'M_r_Nm': M})
    return rows


def _fig6_plot(ctx, path):
    plt = F._plt()
    panels = ctx.data['fig6_series']['panels']
    fig, axes = plt.subplots(3, max(1, len(panels)), figsize=(11, 8.5), squeeze=False,
                             sharex=True, constrained_layout=True)
    for j, p in enumerate(panels):
        for i, (key, lab) in enumerate((('theta_r', r'$\theta_r$ [rad]'),
                                        ('omega_r', r'$\omega_r$ [rad/s]'),
                                        ('M_r', r'$M_r$ [N m]'))):
            ax = axes[i, j]
            for kind, color, name in (('passive', '0.6', 'passive dynamic walking'),
                                      ('cpg', 'k', 'CPG-controlled walking')):
                s = p[kind]
                ax.plot(np.asarray(s['t']) / s['T'], s[key], color=color, lw=1.4,
                        label='%s (T = %.3f s)' % (name, s['T']))
            ax.set_ylabel(lab)
            ax.grid(True, alpha=0.3)
        axes[0, j].set_title('%s $K_h$ = %g N m/rad' % ('ab'[j] + ')', p['hip_stiffness']),
                             fontsize=10)
        axes[0, j].legend(loc='upper right', fontsize=7.5)
        axes[2, j].set_xlabel('time in the gait cycle t / T (from theta_r = theta_l)')
    fig.suptitle('Fig. 6: one gait cycle, CPG-controlled (speed-matched, default feedback) '
                 'and passive', fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


F.register_figure(F.Figure(
    '6', 'One gait cycle of CPG-controlled and passive walking at K_h = 0 and 61.05',
    needs=('fig6_series',), rows=_fig6_rows, plot=_fig6_plot,
    csv_columns=('K_h_Nm_per_rad', 'kind', 't_s', 't_over_T', 'theta_r_rad',
                 'omega_r_rad_per_s', 'M_r_Nm')))


F.register_figure(F.Figure(
    '7', 'Resonance tuning at the passive speed: S, 1/T, g_p relative',
    needs=('kh_sweep', 'speed_matched', 'speed_edges'), rows=_sm_rows, plot=_fig7_plot,
    csv_columns=SM_COLUMNS))
F.register_figure(F.Figure(
    '8', 'Energy and efficiency of the speed-matched gaits: E_m, W_m, W_g, eta',
    needs=('kh_sweep', 'speed_matched', 'speed_edges'), rows=_sm_rows, plot=_fig8_plot,
    csv_columns=SM_COLUMNS))


# -- Fig. 9: the delay -----------------------------------------------------------------

GD_RULES = {'zero': ('k', ':', 'g_d = 0'), 'default': ('k', '-', 'g_d = 0.08 g_p'),
            'delay': ('k', '--', r'g_d = 0.08 g_p $\tau_c$ / 50 ms')}


def tau_grid(quick: bool) -> List[float]:
    if quick:
        return [0.0, 0.025, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
    return [0.0, 0.01, 0.025, 0.04, 0.05, 0.06, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225,
            0.25, 0.275, 0.3]


def _tau_chains(quick: bool):
    """[(g_d rule, chain name, points)] of the tau_c sweep: for g_d = 0.08 g_p and g_d
    following tau_c, up and down from the paper's 50 ms; for g_d = 0 one chain up from
    tau_c = 0, where g_d following tau_c is 0 too: the default gait is taken to tau_c = 0,
    g_d scaled to 0 there, then tau_c goes up. (Scaling g_d to 0 at 50 ms fails: |mu|max
    rises from 0.971 to 0.989 at 0.3 g_d, and the g_d = 0 gait ends between tau_c 25 and
    50 ms, |mu|max 0.985 at 25 ms.)"""
    grid = tau_grid(quick)
    up, down = _split(grid, 0.05)
    out = []
    for rule in ('default', 'delay'):
        for name, ts in (('up', up), ('down', down)):
            out.append((rule, name, [{'hip_stiffness': 10.0, 'g_p': 19.0, 'tau_c': t,
                                      'gd_rule': rule} for t in ts]))
    pre = [{'hip_stiffness': 10.0, 'g_p': 19.0, 'tau_c': 0.0, 'gd_rule': 'default',
            'gd_scale': x} for x in (1.0, 0.0)]
    out.append(('zero', 'up', pre + [{'hip_stiffness': 10.0, 'g_p': 19.0, 'tau_c': t,
                                      'gd_rule': 'zero'} for t in grid]))
    return out


def _tau_items(ctx, inputs):
    return [Chain(cls.gait_point, pts, seed=_seed(inputs), label='tau_c %s %s' % (rule, name),
                  stop_after=1) for rule, name, pts in _tau_chains(ctx.quick)]


def _chain_points(results, names):
    """{name: sorted ok values}, failures, and per chain (last ok result, first bad)."""
    pts, fails, ends = {}, [], {}
    for (name, chain), res in zip(names, results):
        last = None
        for r in res:
            if r.ok:
                pts.setdefault(name, []).append(r.value)
                last = r
            else:
                fails.append({'curve': name, 'chain': chain, 'params': r.params,
                              'reason': r.reason})
                if (name, chain) not in ends and last is not None:
                    ends[(name, chain)] = (last, r)
    return pts, fails, ends


def _tau_finish(ctx, inputs, results):
    names = [(rule, c) for rule, c, _ in _tau_chains(ctx.quick)]
    pts, fails, ends = _chain_points(results, names)
    for k in pts:        # (the way to g_d = 0 runs under the default rule: not shown)
        pts[k] = sorted({p['tau_c']: p for p in pts[k] if p['gd_rule'] == k}.values(),
                        key=lambda p: p['tau_c'])
    up_end = None
    e = ends.get(('delay', 'up'))
    if e:
        up_end = {'ok': e[0].params['tau_c'], 'state': e[0].state,
                  'bad': e[1].params['tau_c'], 'reason': e[1].reason,
                  'bad_mu': (e[1].value or {}).get('mu_max')}
    return {'curves': pts, 'failures': fails, 'delay_up_end': up_end}


F.register_product(F.Product('tau_sweep', _tau_items, _tau_finish, needs=('cl_base',),
                             doc='the gait against tau_c at K_h = 10, g_p = 19'))


def _unstable_bracket(points, key):
    """(last stable, first unstable) along key among ok points, or None."""
    pts = sorted(points, key=lambda p: p[key])
    for a, b in zip(pts, pts[1:]):
        if a.get('stable') and not b.get('stable'):
            return a, b
    return None


def _maxdelay_items(ctx, inputs):
    e = inputs['tau_sweep'].get('delay_up_end')
    if not e:
        return []
    fixed = {'hip_stiffness': 10.0, 'g_p': 19.0, 'gd_rule': 'delay'}
    return [Task(cls.stability_edge, {'state': e['state'], 'name': 'tau_c',
                                      'ok_value': e['ok'], 'bad_value': e['bad'],
                                      'bad_mu': e['bad_mu'], 'tol': 0.02 if ctx.quick else 5e-4,
                                      'fixed': fixed}, label='max delay')]


def _maxdelay_finish(ctx, inputs, results):
    for r in results:
        return r.value if r.ok else {'edge': None, 'bad_reason': r.reason}
    return {'edge': None, 'bad_reason': 'the tau_c sweep has no end of the stable range'}


F.register_product(F.Product('max_delay', _maxdelay_items, _maxdelay_finish,
                             needs=('tau_sweep',),
                             doc='largest tau_c with a stable gait, g_d following tau_c'))


def _fig9_rows(ctx):
    rows = []
    for rule, pts in ctx.data['tau_sweep']['curves'].items():
        for p in pts:
            rows.append({'gd_rule': rule, 'tau_c_s': p['tau_c'], 'g_d': p['g_d'],
                         'v_m_per_s': p['v'], 'S_m': p['S'], 'T_s': p['T'],
                         'E_m_J_per_kg_m': p['E_m'], 'W_m_J_per_kg_m': p['W_m'],
                         'eta_percent': p['eta'], 'mu_abs_max': p['mu_max'],
                         'stable': p['stable']})
    return rows


def _fig9_plot(ctx, path):
    plt = F._plt()
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 9.5), sharex=True, constrained_layout=True)
    curves = ctx.data['tau_sweep']['curves']
    v_pas = [p['v'] for p in ctx.data['kh_sweep']['points'] if p['hip_stiffness'] == 10.0]
    if v_pas:
        axes[0].axhline(v_pas[0], color='0.45', ls=':', lw=1,
                        label='passive walker at K_h = 10 (Fig. 5): %.3f m/s' % v_pas[0])
    for rule, pts in curves.items():
        c, ls, lab = GD_RULES[rule]
        st = [p for p in pts if p['stable']]
        x = [p['tau_c'] for p in st]
        axes[0].plot(x, [p['v'] for p in st], ls, color='k', marker='.', label=lab)
        axes[1].plot(x, [p['E_m'] for p in st], ls, color='k', marker='.',
                     label=r'$E_m$, ' + lab)
        axes[1].plot(x, [p['W_m'] for p in st], ls, color='0.6', marker='.',
                     label=r'$W_m$, ' + lab)
        axes[2].plot(x, [p['eta'] for p in st], ls, color='k', marker='.', label=lab)
    md = ctx.data.get('max_delay') or {}
    for ax in axes:
        ax.axvline(PAPER_CL['max_delay'], color='0.5', ls='--', lw=1)
        if md.get('edge') is not None:
            ax.axvline(md['edge'], color='C3', ls=':', lw=1.4)
        ax.grid(True, alpha=0.3)
    axes[2].plot([], [], color='0.5', ls='--', label='paper: largest delay 0.244 s')
    if md.get('edge') is not None:
        axes[2].plot([], [], color='C3', ls=':', label='ours: largest delay %.3f s'
                     % md['edge'])
    axes[0].set_ylabel('gait velocity v [m/s]')
    axes[1].set_ylabel('energy per kg and m [J/(kg m)]')
    axes[2].set_ylabel(r'muscle efficiency $\eta$ [%]')
    axes[2].set_xlabel(r'time delay $\tau_c$ [s]')
    axes[0].legend(fontsize=8, loc='lower center')
    axes[1].legend(fontsize=7.5, loc='upper right', ncol=2)
    axes[2].legend(fontsize=8, loc='lower left')
    axes[0].set_title(r'Fig. 9: compensation of the delay by velocity feedback '
                      r'($K_h$ = 10 N m/rad, $g_p$ = 19; stable gaits)', fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


F.register_figure(F.Figure(
    '9', 'The delay: v, E_m and W_m, eta against tau_c for three g_d rules',
    needs=('tau_sweep', 'max_delay', 'kh_sweep'), rows=_fig9_rows, plot=_fig9_plot,
    csv_columns=('gd_rule', 'tau_c_s', 'g_d', 'v_m_per_s', 'S_m', 'T_s', 'E_m_J_per_kg_m',
                 'W_m_J_per_kg_m', 'eta_percent', 'mu_abs_max', 'stable')))


# -- Fig. 10 and Sect. 3.3 ------------------------------------------------------------------

FIG10_GP = (2.0, 20.0, 60.0, 100.0)


def fig10_gp(quick: bool):
    """The afferent strengths of Fig. 10 computed (--quick: 20 and 100 only)."""
    return (20.0, 100.0) if quick else FIG10_GP
GP_STYLE = {2.0: ('k', '-'), 20.0: ('k', '-.'), 60.0: ('0.55', '-'), 100.0: ('k', '--')}


def kh10_grid(quick: bool) -> List[float]:
    if quick:
        return [0.0, 5.0, 10.0, 20.0, 40.0, 70.0, 100.0]
    return [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0,
            50.0, 61.05, 70.0, 80.0, 100.0]


#: where each g_p's K_h chains start (g_p is followed there from the paper's 19). g_p = 2
#: is not: it has no stable gait at K_h = 10 (|mu|max 1.24 already at g_p = 8), and
#: followed down in g_p at K_h = 2.5 the gait is lost below g_p = 3.5 (Newton stalls
#: after four halvings of the step). It starts instead from the speed-matched default gait
#: at K_h = 0 of Fig. 7 (g_p 2.085 there, the paper's g_p,default = 2.0): product gp2_kh.
SEED_KH = {2.0: 0.0, 20.0: 10.0, 60.0: 10.0, 100.0: 10.0}


def _seed_items(ctx, inputs):
    up = [19.0, 20.0, 30.0, 45.0, 60.0, 80.0, 100.0]
    return [Chain(cls.gait_point, [{'hip_stiffness': 10.0, 'g_p': g} for g in up],
                  seed=_seed(inputs), label='g_p up at K_h 10', stop_after=1)]


def _seed_finish(ctx, inputs, results):
    seeds, values, fails = {}, {}, []
    for res in results:
        for r in res:
            if r.ok:
                seeds[r.params['g_p']] = r.state
                values[r.params['g_p']] = r.value
            else:
                fails.append({'g_p': r.params['g_p'], 'reason': r.reason})
    return {'seeds': {g: seeds[g] for g in FIG10_GP if g in seeds},
            'values': {g: values[g] for g in FIG10_GP if g in values}, 'failures': fails}


F.register_product(F.Product('gp_seeds', _seed_items, _seed_finish, needs=('cl_base',),
                             doc='the gait at K_h = 10 for g_p 20, 60, 100'))


def u0_grid(quick: bool):
    if quick:
        return [1.0, 0.5, 0.25, 0.12], [1.0, 2.2, 4.5, 8.19]
    return [1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.12], [1.0, 1.5, 2.2, 3.2, 4.5, 6.0, 7.2, 8.19]


def _gpkh_items(ctx, inputs):
    seeds = inputs['gp_seeds']['seeds']
    items = []
    for g in fig10_gp(ctx.quick):
        if g not in seeds:
            continue
        up, down = _split(sorted(set(kh10_grid(ctx.quick)) | {SEED_KH[g]}), SEED_KH[g])
        for name, ks in (('up', up[1:]), ('down', down[1:])):
            items.append(Chain(cls.gait_point, [{'hip_stiffness': k, 'g_p': g} for k in ks],
                               seed=seeds[g], label='g_p %g K_h %s' % (g, name),
                               stop_after=1))
    return items


def _gpkh_finish(ctx, inputs, results):
    seeds = inputs['gp_seeds']['seeds']
    i = 0
    curves, fails, ranges = {}, [], {}
    for g in fig10_gp(ctx.quick):
        if g not in seeds:
            continue
        pts = [inputs['gp_seeds']['values'][g]]       # SEED_KH, where the chains start
        ends = {}
        for name in ('up', 'down'):
            last = None
            for r in results[i]:
                if r.ok:
                    pts.append(r.value)
                    last = r
                else:
                    fails.append({'g_p': g, 'chain': name, 'hip_stiffness':
                                  r.params['hip_stiffness'], 'reason': r.reason})
                    if name not in ends:
                        ends[name] = r.params['hip_stiffness']
            i += 1
        curves[g] = sorted(pts, key=lambda p: p['hip_stiffness'])
        ranges[g] = ends
    return {'curves': curves, 'failures': fails, 'ends': ranges}


F.register_product(F.Product('gp_kh', _gpkh_items, _gpkh_finish, needs=('gp_seeds',),
                             doc='the gait against K_h for g_p 20, 60, 100 (g_p 2: gp2_kh)'))


def _gp2_items(ctx, inputs):
    if 2.0 not in fig10_gp(ctx.quick):
        return []
    st = inputs['speed_matched']['states'].get(0.0)
    if st is None:
        return []
    return [Chain(cls.gait_point, [{'hip_stiffness': k, 'g_p': 2.0} for k in
                                   kh10_grid(ctx.quick)], seed=st,
                  label='g_p 2 K_h up (from the speed-matched gait at K_h 0)', stop_after=1)]


def _gp2_finish(ctx, inputs, results):
    if not results:
        why = ('not computed with --quick' if 2.0 not in fig10_gp(ctx.quick) else
               'no speed-matched default gait at K_h = 0 to start from')
        return {'curve': [], 'failures': [], 'end': None, 'reason': why}
    pts, fails, end = [], [], None
    for r in results[0]:
        if r.ok:
            pts.append(r.value)
        else:
            fails.append({'g_p': 2.0, 'chain': 'up', 'hip_stiffness':
                          r.params['hip_stiffness'], 'reason': r.reason})
            if end is None:
                end = r.params['hip_stiffness']
    return {'curve': pts, 'failures': fails, 'end': end,
            'reason': fails[0]['reason'] if fails and not pts else ''}


F.register_product(F.Product('gp2_kh', _gp2_items, _gp2_finish, needs=('speed_matched',),
                             doc='the gait against K_h for g_p = 2, from the speed-matched '
                                 'gait at K_h = 0'))


def fig10_curves(ctx) -> Dict[float, List[dict]]:
    """{g_p: points sorted by K_h} of Fig. 10, g_p = 2 where gp2_kh was computed."""
    out = dict(ctx.data['gp_kh']['curves'])
    g2 = ctx.data.get('gp2_kh')
    if g2 and g2['curve']:
        out[2.0] = sorted(g2['curve'], key=lambda p: p['hip_stiffness'])
    return {g: out[g] for g in sorted(out)}


# -- Sect. 3.3: speed control by u0 ------------------------------------------------------
# Products of their own (not part of Fig. 10's): `cpgwalk figures --claim speed_v_max`
# computes these 3 + 13 points (--quick 3 + 6), not Fig. 10's sweep.

SPEED_KH, SPEED_GP = 5.0, 20.0


def _speed_seed_items(ctx, inputs):
    return [Chain(cls.gait_point, [{'hip_stiffness': k, 'g_p': g, 'u0': u} for k, g, u in
                                   ((10.0, 19.0, 1.0), (7.5, SPEED_GP, 1.0),
                                    (SPEED_KH, SPEED_GP, 1.0))],
                  seed=_seed(inputs), label='speed-control seed', stop_after=1)]


def _speed_seed_finish(ctx, inputs, results):
    sc = results[0][-1]
    return {'state': sc.state if sc.ok else None, 'value': sc.value if sc.ok else None,
            'reason': '' if sc.ok else sc.reason}


F.register_product(F.Product('speed_seed', _speed_seed_items, _speed_seed_finish,
                             needs=('cl_base',),
                             doc='the gait at K_h = 5, g_p = 20, u0 = 1 (from K_h 10, g_p 19)'))


def _speed_items(ctx, inputs):
    sseed = inputs['speed_seed']['state']
    if sseed is None:
        return []
    lo, hi = u0_grid(ctx.quick)
    return [Chain(cls.gait_point, [{'hip_stiffness': SPEED_KH, 'g_p': SPEED_GP, 'u0': u}
                                   for u in us], seed=sseed, label='u0 %s' % name,
                  stop_after=1) for name, us in (('down', lo[1:]), ('up', hi[1:]))]


def _speed_finish(ctx, inputs, results):
    speed, fails = [], []
    seed = inputs['speed_seed']
    if seed['value'] is not None:
        speed.append(seed['value'])                     # u0 = 1, where both chains start
    for res in results:
        for r in res:
            if r.ok:
                speed.append(r.value)
            else:
                fails.append({'u0': r.params['u0'], 'reason': r.reason})
    return {'points': sorted(speed, key=lambda p: p['u0']), 'failures': fails,
            'seed_reason': seed['reason']}


F.register_product(F.Product('speed_control', _speed_items, _speed_finish,
                             needs=('speed_seed',),
                             doc='u0 from 1 down to 0.12 and up to 8.19 at K_h = 5, g_p = 20'))


def kh_range(ctx, g):
    """(lowest, highest stable K_h on the grid, note) for g_p = g."""
    pts = [p for p in fig10_curves(ctx).get(g, []) if p['stable']]
    ks = [p['hip_stiffness'] for p in pts]
    if not ks:
        return None, None
    return min(ks), max(ks)


def _fig10_rows(ctx):
    rows = []
    for g, pts in fig10_curves(ctx).items():
        for p in pts:
            rows.append({'g_p': g, 'K_h_Nm_per_rad': p['hip_stiffness'], 'v_m_per_s': p['v'],
                         'S_m': p['S'], 'f_per_s': p['f'], 'E_m_J_per_kg_m': p['E_m'],
                         'eta_percent': p['eta'], 'mu_abs_max': p['mu_max'],
                         'stable': p['stable'], 'u0': p['u0']})
    for p in ctx.data['speed_control']['points']:
        rows.append({'g_p': 20.0, 'K_h_Nm_per_rad': 5.0, 'v_m_per_s': p['v'], 'S_m': p['S'],
                     'f_per_s': p['f'], 'E_m_J_per_kg_m': p['E_m'], 'eta_percent': p['eta'],
                     'mu_abs_max': p['mu_max'], 'stable': p['stable'], 'u0': p['u0']})
    return rows


def _fig10_plot(ctx, path):
    plt = F._plt()
    fig, axes = plt.subplots(5, 1, figsize=(7.5, 13), sharex=True, constrained_layout=True)
    for g, pts in fig10_curves(ctx).items():
        st = [p for p in pts if p['stable']]
        c, ls = GP_STYLE[g]
        x = [p['hip_stiffness'] for p in st]
        for ax, key in zip(axes, ('v', 'S', 'f', 'E_m', 'eta')):
            ax.plot(x, [p[key] for p in st], ls, color=c, marker='.', ms=5,
                    label=r'$g_p$ = %g' % g)
    for ax, lab in zip(axes, ('gait velocity v [m/s]', 'stride length S [m]',
                              'stride frequency 1/T [1/s]', r'$E_m$ [J/(kg m)]',
                              r'efficiency $\eta$ [%]')):
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc='lower right', ncol=4)
    axes[-1].set_xlabel(r'hip stiffness $K_h$ [N m/rad]')
    axes[0].set_title('Fig. 10: gait against K_h for four afferent strengths (level '
                      'ground, u0 = 1; stable gaits only)', fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


F.register_figure(F.Figure(
    '10', 'Speed by the afferent strength: v, S, 1/T, E_m, eta against K_h for g_p 2 to 100',
    needs=('gp_seeds', 'gp_kh', 'gp2_kh', 'speed_control'), rows=_fig10_rows, plot=_fig10_plot,
    csv_columns=('g_p', 'K_h_Nm_per_rad', 'u0', 'v_m_per_s', 'S_m', 'f_per_s',
                 'E_m_J_per_kg_m', 'eta_percent', 'mu_abs_max', 'stable')))
