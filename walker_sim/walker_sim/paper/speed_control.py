"""Fig. 10 and Sect. 3.3: speed by the afferent strength and by the tonic input. v, S, 1/T,
E_m and eta against K_h for g_p = 2, 20, 60 and 100 (level ground, u0 = 1), and the gait
at K_h = 5, g_p = 20 as u0 goes from 0.12 to 8.19 (in fig10.csv); the claims on them.

Products (point functions: :mod:`walker_sim.paper.closed_loop_points`):

* ``gp_seeds``: g_p followed at K_h = 10 from the paper's 19 up to 100, from the paper's
  default gait (:mod:`walker_sim.paper.closed_loop_base`);
* ``gp_kh``: K_h up and down from 10 for g_p 20, 60 and 100 (--quick: 20 and 100), the
  ends of the stable ranges; ``gp2_kh``: g_p = 2, K_h up from the speed-matched default
  gait at K_h = 0 of Fig. 7 (g_p 2.085 there; :mod:`walker_sim.paper.speed_matched`);
* ``speed_seed``, ``speed_control`` (Sect. 3.3, products of their own, not part of Fig.
  10's: `cpgwalk figures --claim speed_v_max` computes these 3 + 13 points, --quick 3 + 6,
  not Fig. 10's sweep): the gait at K_h = 5, g_p = 20 (reached from K_h = 10, g_p = 19),
  then u0 from 1 down to 0.12 and up to 8.19.

Claims: ``speed_v_min``, ``speed_v_max``, ``speed_s_min``, ``speed_s_max``,
``fig10_kh_range_gp2`` .. ``fig10_kh_range_gp100``, ``fig10_range_grows_with_gp``.
"""

from typing import Dict, List

from walker_sim.paper import closed_loop_points as clp
from walker_sim.paper import numbers as N
from walker_sim.paper.closed_loop_base import seed, split
from walker_sim.paper.entries import Claim, Figure, Product, claim_command, stated_claim
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Chain

FIG10_GP = (2.0, 20.0, 60.0, 100.0)
GP_STYLE = {2.0: ('k', '-'), 20.0: ('k', '-.'), 60.0: ('0.55', '-'), 100.0: ('k', '--')}
#: Sect. 3.3's walker and afferent strength for the speed control by u0
SPEED_KH, SPEED_GP = 5.0, 20.0


# -- Fig. 10's products ------------------------------------------------------------------

def fig10_gp(quick: bool):
    """The afferent strengths of Fig. 10 computed (--quick: 20 and 100 only)."""
    return (20.0, 100.0) if quick else FIG10_GP


def kh10_grid(quick: bool) -> List[float]:
    """The hip stiffnesses of Fig. 10's chains [N m/rad]."""
    if quick:
        return [0.0, 5.0, 10.0, 20.0, 40.0, 70.0, 100.0]
    return [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0,
            50.0, N.KH_FIG6B.value, 70.0, 80.0, 100.0]


#: where each g_p's K_h chains start (g_p is followed there from the paper's 19). g_p = 2
#: is not: it has no stable gait at K_h = 10 (|mu|max 1.24 already at g_p = 8), and
#: followed down in g_p at K_h = 2.5 the gait is lost below g_p = 3.5 (Newton stalls
#: after four halvings of the step). It starts instead from the speed-matched default gait
#: at K_h = 0 of Fig. 7 (g_p 2.085 there, the paper's g_p,default = 2.0): product gp2_kh.
SEED_KH = {2.0: 0.0, 20.0: 10.0, 60.0: 10.0, 100.0: 10.0}


def _seed_items(ctx, inputs):
    up = [19.0, 20.0, 30.0, 45.0, 60.0, 80.0, 100.0]
    return [Chain(clp.gait_point, [{'hip_stiffness': 10.0, 'g_p': g} for g in up],
                  seed=seed(inputs), label='g_p up at K_h 10', stop_after=1)]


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


def _gpkh_items(ctx, inputs):
    seeds = inputs['gp_seeds']['seeds']
    items = []
    for g in fig10_gp(ctx.quick):
        if g not in seeds:
            continue
        up, down = split(sorted(set(kh10_grid(ctx.quick)) | {SEED_KH[g]}), SEED_KH[g])
        for name, ks in (('up', up[1:]), ('down', down[1:])):
            items.append(Chain(clp.gait_point, [{'hip_stiffness': k, 'g_p': g} for k in ks],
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
            for r in results[i]:
                if r.ok:
                    pts.append(r.value)
                else:
                    fails.append({'g_p': g, 'chain': name, 'hip_stiffness':
                                  r.params['hip_stiffness'], 'reason': r.reason})
                    if name not in ends:
                        ends[name] = r.params['hip_stiffness']
            i += 1
        curves[g] = sorted(pts, key=lambda p: p['hip_stiffness'])
        ranges[g] = ends
    return {'curves': curves, 'failures': fails, 'ends': ranges}


def _gp2_items(ctx, inputs):
    if 2.0 not in fig10_gp(ctx.quick):
        return []
    st = inputs['speed_matched']['states'].get(0.0)
    if st is None:
        return []
    return [Chain(clp.gait_point, [{'hip_stiffness': k, 'g_p': 2.0} for k in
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


def fig10_curves(ctx) -> Dict[float, List[dict]]:
    """{g_p: points sorted by K_h} of Fig. 10, g_p = 2 where gp2_kh was computed."""
    out = dict(ctx.data['gp_kh']['curves'])
    g2 = ctx.data.get('gp2_kh')
    if g2 and g2['curve']:
        out[2.0] = sorted(g2['curve'], key=lambda p: p['hip_stiffness'])
    return {g: out[g] for g in sorted(out)}


def kh_range(ctx, g):
    """(lowest, highest stable K_h of Fig. 10's curve for g_p = g), (None, None) when it
    has no stable gait."""
    pts = [p for p in fig10_curves(ctx).get(g, []) if p['stable']]
    ks = [p['hip_stiffness'] for p in pts]
    if not ks:
        return None, None
    return min(ks), max(ks)


# -- Sect. 3.3's products: speed control by u0 -------------------------------------------

def u0_grid(quick: bool):
    """The tonic inputs of the two chains from u0 = 1: down to Sect. 3.3's smallest and up
    to its largest."""
    low, high = N.SPEED_U0_MIN.value, N.SPEED_U0_MAX.value
    if quick:
        return [1.0, 0.5, 0.25, low], [1.0, 2.2, 4.5, high]
    return [1.0, 0.7, 0.5, 0.35, 0.25, 0.18, low], [1.0, 1.5, 2.2, 3.2, 4.5, 6.0, 7.2, high]


def _speed_seed_items(ctx, inputs):
    return [Chain(clp.gait_point, [{'hip_stiffness': k, 'g_p': g, 'u0': u} for k, g, u in
                                   ((10.0, 19.0, 1.0), (7.5, SPEED_GP, 1.0),
                                    (SPEED_KH, SPEED_GP, 1.0))],
                  seed=seed(inputs), label='speed-control seed', stop_after=1)]


def _speed_seed_finish(ctx, inputs, results):
    sc = results[0][-1]
    return {'state': sc.state if sc.ok else None, 'value': sc.value if sc.ok else None,
            'reason': '' if sc.ok else sc.reason}


def _speed_items(ctx, inputs):
    sseed = inputs['speed_seed']['state']
    if sseed is None:
        return []
    lo, hi = u0_grid(ctx.quick)
    return [Chain(clp.gait_point, [{'hip_stiffness': SPEED_KH, 'g_p': SPEED_GP, 'u0': u}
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


PRODUCTS = (
    Product('gp_seeds', _seed_items, _seed_finish, needs=('cl_base',),
            doc='the gait at K_h = 10 for g_p 20, 60, 100'),
    Product('gp_kh', _gpkh_items, _gpkh_finish, needs=('gp_seeds',),
            doc='the gait against K_h for g_p 20, 60, 100 (g_p 2: gp2_kh)'),
    Product('gp2_kh', _gp2_items, _gp2_finish, needs=('speed_matched',),
            doc='the gait against K_h for g_p = 2, from the speed-matched gait at K_h = 0'),
    Product('speed_seed', _speed_seed_items, _speed_seed_finish, needs=('cl_base',),
            doc='the gait at K_h = 5, g_p = 20, u0 = 1 (from K_h 10, g_p 19)'),
    Product('speed_control', _speed_items, _speed_finish, needs=('speed_seed',),
            doc='u0 from 1 down to %s and up to %s at K_h = 5, g_p = 20'
                % (N.SPEED_U0_MIN.printed, N.SPEED_U0_MAX.printed)),
)


# -- Fig. 10 -----------------------------------------------------------------------------

def _fig10_rows(ctx):
    rows = []
    for g, pts in fig10_curves(ctx).items():
        for p in pts:
            rows.append({'g_p': g, 'K_h_Nm_per_rad': p['hip_stiffness'], 'v_m_per_s': p['v'],
                         'S_m': p['S'], 'f_per_s': p['f'], 'E_m_J_per_kg_m': p['E_m'],
                         'eta_percent': p['eta'], 'mu_abs_max': p['mu_max'],
                         'stable': p['stable'], 'u0': p['u0']})
    for p in ctx.data['speed_control']['points']:
        rows.append({'g_p': SPEED_GP, 'K_h_Nm_per_rad': SPEED_KH, 'v_m_per_s': p['v'],
                     'S_m': p['S'],
                     'f_per_s': p['f'], 'E_m_J_per_kg_m': p['E_m'], 'eta_percent': p['eta'],
                     'mu_abs_max': p['mu_max'], 'stable': p['stable'], 'u0': p['u0']})
    return rows


def _fig10_plot(ctx, path):
    plt = pyplot()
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


FIGURES = (
    Figure('10', 'Speed by the afferent strength: v, S, 1/T, E_m, eta against K_h for g_p 2 '
           'to 100', needs=('gp_seeds', 'gp_kh', 'gp2_kh', 'speed_control'),
           rows=_fig10_rows, plot=_fig10_plot,
           csv_columns=('g_p', 'K_h_Nm_per_rad', 'u0', 'v_m_per_s', 'S_m', 'f_per_s',
                        'E_m_J_per_kg_m', 'eta_percent', 'mu_abs_max', 'stable')),
)


# -- the claims --------------------------------------------------------------------------

def _speed(key, u0):
    def get(ctx):
        sc = ctx.data['speed_control']
        u = u0.value
        p = [x for x in sc['points'] if abs(x['u0'] - u) < 1e-9]
        if not p:
            f = [x for x in sc['failures'] if abs(x['u0'] - u) < 1e-9]
            return None, ('no stable gait at u0 = %g: %s' % (u, f[0]['reason'] if f else
                          'not reached (%s)' % sc['seed_reason']))
        p = p[0]
        return p[key], ('fixed point at K_h = 5, g_p = 20, u0 = %g, continued in u0 from 1 '
                        '(v = %.4f m/s, S = %.4f m, f = %.4f 1/s, eta = %.3f %%, |mu|max = '
                        '%.4f)' % (u, p['v'], p['S'], p['f'], p['eta'], p['mu_max']))
    return get


def _kh_range(g):
    def get(ctx):
        if g not in fig10_gp(ctx.quick):
            return None, 'not computed with --quick (g_p 20 and 100 only): run `%s`' % (
                claim_command('fig10_kh_range_gp%d' % g))
        lo, hi = kh_range(ctx, g)
        if g == 2.0:        # from the speed-matched gait at K_h = 0, K_h up (gp2_kh)
            g2 = ctx.data['gp2_kh']
            if lo is None:
                return None, 'no stable gait for g_p = 2 from the speed-matched gait at ' \
                    'K_h = 0: %s' % (g2['reason'] or 'none stable')
            ends = {} if g2['end'] is None else {'up': g2['end']}
            fails = {'up': g2['failures'][0]['reason']} if g2['failures'] else {}
        else:
            if lo is None:
                f = [x for x in ctx.data['gp_seeds']['failures'] if x['g_p'] == g]
                return None, 'no stable gait at the seed K_h for g_p = %g%s' % (
                    g, (': ' + f[0]['reason']) if f else ' (not reached)')
            ends = ctx.data['gp_kh']['ends'].get(g, {})
            fails = {}
            for x in ctx.data['gp_kh']['failures']:     # the first failure of each chain
                if x['g_p'] == g:
                    fails.setdefault(x['chain'], x['reason'])
        grid = kh10_grid(ctx.quick)
        return [lo, hi], ('stable (|mu|max < 1) from K_h = %g to %g on the grid %g .. %g; '
                          'below: %s; above: %s' % (
                              lo, hi, grid[0], grid[-1],
                              'K_h %g %s' % (ends['down'], fails.get('down')) if 'down' in ends
                              else 'end of the grid',
                              'K_h %g %s' % (ends['up'], fails.get('up')) if 'up' in ends
                              else 'end of the grid'))
    return get


def _range_grows(ctx):
    r = [(g, kh_range(ctx, g)) for g in (2.0, 20.0, 60.0, 100.0)]
    r = [(g, hi - lo) for g, (lo, hi) in r if lo is not None]
    if len(r) < 2:
        return None, 'fewer than two ranges'
    ok = all(b[1] >= a[1] for a, b in zip(r, r[1:]))
    return ok, 'widths of the stable K_h ranges: %s' % ', '.join(
        'g_p %g: %g' % gw for gw in r)


def _speed_claim(key, number, quantity, u0):
    """A claim of Sect. 3.3: ``quantity`` ('v' or 'S') of the gait at the tonic input u0."""
    return stated_claim(key, number, 'g_p = 20, K_h = 5, u0 = %s: %s = %s %s' % (
        u0.printed, quantity, number.printed, number.unit), ('speed_control',),
        _speed(quantity, u0))


def _range_claim(g):
    return Claim('fig10_kh_range_gp%d' % g, 'Sect. 3.3, Fig. 10',
                 'range of K_h with stable gait for g_p = %d (plotted, not stated)' % g, None,
                 'N m/rad', ('gp_seeds', 'gp_kh') + (('gp2_kh',) if g == 2 else ()),
                 _kh_range(float(g)), claim_command('fig10_kh_range_gp%d' % g),
                 # a g_p --quick leaves out: the row says so, computing nothing
                 quick_needs=None if g in fig10_gp(True) else ())


CLAIMS = (
    _speed_claim('speed_v_min', N.SPEED_V_MIN, 'v', N.SPEED_U0_MIN),
    _speed_claim('speed_v_max', N.SPEED_V_MAX, 'v', N.SPEED_U0_MAX),
    _speed_claim('speed_s_min', N.SPEED_S_MIN, 'S', N.SPEED_U0_MIN),
    _speed_claim('speed_s_max', N.SPEED_S_MAX, 'S', N.SPEED_U0_MAX),
) + tuple(_range_claim(g) for g in (2, 20, 60, 100)) + (
    Claim('fig10_range_grows_with_gp', 'Sect. 3.3, Fig. 10',
          'the range of K_h with stable walking increases with g_p', True, '',
          ('gp_seeds', 'gp_kh', 'gp2_kh'), _range_grows,
          claim_command('fig10_range_grows_with_gp'), quick_needs=('gp_seeds', 'gp_kh')),
)
