"""Fig. 9 (Sect. 3.2.3): the delay tau_c compensated by velocity feedback: v, E_m and W_m,
eta against tau_c at K_h = 10, g_p = 19 for three rules of g_d; the claims on it.

Products (point functions: :mod:`walker_sim.paper.closed_loop_points`):

* ``tau_sweep``: tau_c from 0 up for g_d = 0, and up and down from the paper's 50 ms for
  g_d = 0.08 g_p and g_d = 0.08 g_p tau_c / 50 ms (``_tau_chains``), from the paper's
  default gait (:mod:`walker_sim.paper.closed_loop_base`);
* ``max_delay``: the largest stable tau_c of the last rule, by regula falsi on |mu|max = 1
  between the last stable point of its up chain and the first that is not.

Claims: ``max_delay``, ``good_eta_delay``.
"""

from typing import List

from walker_sim.paper import closed_loop_points as clp
from walker_sim.paper import numbers as N
from walker_sim.paper.closed_loop_base import seed, split
from walker_sim.paper.entries import Figure, Product, stated_claim
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Chain, Task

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
    up, down = split(grid, 0.05)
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
    return [Chain(clp.gait_point, pts, seed=seed(inputs), label='tau_c %s %s' % (rule, name),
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


def _maxdelay_items(ctx, inputs):
    e = inputs['tau_sweep'].get('delay_up_end')
    if not e:
        return []
    fixed = {'hip_stiffness': 10.0, 'g_p': 19.0, 'gd_rule': 'delay'}
    return [Task(clp.stability_edge, {'state': e['state'], 'name': 'tau_c',
                                      'ok_value': e['ok'], 'bad_value': e['bad'],
                                      'bad_mu': e['bad_mu'], 'tol': 0.02 if ctx.quick else 5e-4,
                                      'fixed': fixed}, label='max delay')]


def _maxdelay_finish(ctx, inputs, results):
    for r in results:
        return r.value if r.ok else {'edge': None, 'bad_reason': r.reason}
    return {'edge': None, 'bad_reason': 'the tau_c sweep has no end of the stable range'}


PRODUCTS = (
    Product('tau_sweep', _tau_items, _tau_finish, needs=('cl_base',),
            doc='the gait against tau_c at K_h = 10, g_p = 19'),
    Product('max_delay', _maxdelay_items, _maxdelay_finish, needs=('tau_sweep',),
            doc='largest tau_c with a stable gait, g_d following tau_c'),
)


# -- Fig. 9 ------------------------------------------------------------------------------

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
    plt = pyplot()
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
        ax.axvline(N.MAX_DELAY.value, color='0.5', ls='--', lw=1)
        if md.get('edge') is not None:
            ax.axvline(md['edge'], color='C3', ls=':', lw=1.4)
        ax.grid(True, alpha=0.3)
    axes[2].plot([], [], color='0.5', ls='--',
                 label='paper: largest delay %s s' % N.MAX_DELAY.printed)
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


FIGURES = (
    Figure('9', 'The delay: v, E_m and W_m, eta against tau_c for three g_d rules',
           needs=('tau_sweep', 'max_delay', 'kh_sweep'), rows=_fig9_rows, plot=_fig9_plot,
           csv_columns=('gd_rule', 'tau_c_s', 'g_d', 'v_m_per_s', 'S_m', 'T_s',
                        'E_m_J_per_kg_m', 'W_m_J_per_kg_m', 'eta_percent', 'mu_abs_max',
                        'stable')),
)


# -- the claims --------------------------------------------------------------------------

def _max_delay(ctx):
    m = ctx.data.get('max_delay') or {}
    if m.get('edge') is None:
        return None, 'not located: %s' % m.get('bad_reason', 'no end of the stable range')
    mu = m['mu_at_bracket']
    return m['edge'], ('largest tau_c with a stable gait (K_h = 10, g_p = 19, g_d = 0.08 g_p '
                       'tau_c / 50 ms), located on the multipliers by %s to %g s (bracket '
                       '%.5g .. %.5g s, |mu|max %s .. %s; beyond: %s)'
                       % ('regula falsi on |mu|max = 1' if m['located_by'] == 'multiplier'
                          else 'bisection on "a stable fixed point exists"', m['tol'],
                          m['bracket'][0], m['bracket'][1],
                          '-' if mu[0] is None else '%.5f' % mu[0],
                          '-' if mu[1] is None else '%.5f' % mu[1], m['bad_reason']))


ETA_GOOD = 99.0


def _good_eta_delay(ctx):
    pts = [p for p in ctx.data['tau_sweep']['curves'].get('delay', []) if p['stable']
           and p['tau_c'] >= 0.05]
    if not pts:
        return None, 'no stable gait with g_d following tau_c'
    last = None
    for a, b in zip(pts, pts[1:]):
        if a['eta'] >= ETA_GOOD > b['eta']:
            last = a['tau_c'] + (a['eta'] - ETA_GOOD) / (a['eta'] - b['eta']) * (
                b['tau_c'] - a['tau_c'])
            break
    if last is None:
        return pts[-1]['tau_c'], ('eta >= %g %% at every stable tau_c of the grid up to %g s '
                                  '(the last stable one)' % (ETA_GOOD, pts[-1]['tau_c']))
    return last, ('largest tau_c (from 50 ms up, g_d following tau_c) with eta >= %g %% '
                  '("very good resonance tuning"; our threshold, the paper states none), '
                  'interpolated linearly on the grid' % ETA_GOOD)


CLAIMS = (
    stated_claim('max_delay', N.MAX_DELAY,
                 'largest delay for stable walking (g_d proportional to tau_c): %s s'
                 % N.MAX_DELAY.printed, ('tau_sweep', 'max_delay'), _max_delay),
    stated_claim('good_eta_delay', N.GOOD_ETA_DELAY,
                 'with g_d proportional to tau_c, very good resonance tuning (eta) for delays '
                 'up to %s s' % N.GOOD_ETA_DELAY.printed, ('tau_sweep',), _good_eta_delay),
)
