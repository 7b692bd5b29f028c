"""The paper's quantitative claims of Sect. 3, each with our number (`cpgwalk figures`).

One :class:`Claim` per statement: a stable key, what the paper says and its value (None
where it gives none), the unit, the products of :mod:`walker_sim.analysis.figures` our
number comes from and the function that reads it from them, and the command that
reproduces it alone. Rows whose computation does not exist yet (the closed-loop fixed
points of Figs. 6 to 10) carry ``pending``: ours is null with that reason, so the table is
complete. ``agrees`` compares with the paper to the digits it states (half a unit of its
last digit), the only tolerance the paper implies; the note says what else bounds ours.
"""

import dataclasses
import json
import math
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from walker_sim.json_util import json_default as _json_default

PENDING_CLOSED_LOOP = 'not computed yet: needs the closed-loop fixed points (Figs. 6-10)'


@dataclasses.dataclass
class Claim:
    key: str
    where: str                 # 'Sect. 3.1, Fig. 3'
    text: str                  # the paper's statement
    paper: Any                 # its number (or True/False), None if it states none
    unit: str = ''
    needs: Sequence[str] = ()  # products
    ours: Optional[Callable] = None   # ctx -> (value, note)
    command: str = ''
    pending: str = ''          # why ours is not computed at all yet
    digits: Optional[float] = None    # half a unit of the paper's last stated digit
    quick_needs: Optional[Sequence[str]] = None   # the products under --quick, if fewer

    def needs_for(self, quick: bool) -> Sequence[str]:
        return self.needs if not quick or self.quick_needs is None else self.quick_needs


CLAIMS: List[Claim] = []


def register_claim(c: Claim) -> Claim:
    if any(x.key == c.key for x in CLAIMS):
        raise ValueError('claim %r registered twice' % c.key)
    CLAIMS.append(c)
    return c


def _cmd(key):
    return 'cpgwalk figures --claim %s' % key


# -- Sect. 3.1: what our numbers are --------------------------------------------------------

def _f_cpg(ctx):
    from cpg_controller.core.cpg_core import endogenous_frequency
    return endogenous_frequency(), 'uncoupled CPG (g_p = g_d = g_i = 0), Appendix C defaults'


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


def _limit_failure(ctx, which):
    fails = [f['reason'] for f in ctx.data['slope_limits']['failures'] if f['which'] == which]
    return 'not located: %s' % (fails[0] if fails else 'no bracket in the slope sweep')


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


def _pitchfork(ctx):
    pf = ctx.data['bifurcations'].get('pitchfork')
    if pf is None:
        return None, _cascade_failure(ctx, 'PF')
    return pf['slope'], ('the symmetric gait (fixed point of the half-stride map) gets a '
                         'real stride-map multiplier +1, %s to %.0e rad (bracket %.9g .. '
                         '%.9g, mu %.5f .. %.5f)' % (_method(pf), pf['tol'], pf['bracket'][0],
                                                      pf['bracket'][1], *pf['mu_at_bracket']))


def _method(v):
    return 'bisection' if v['method'] == 'bisect' else 'Illinois-bracketed'


def _cascade_failure(ctx, which):
    fails = [f['reason'] for f in ctx.data['bifurcations']['failures'] if f['which'] == which]
    return 'not located: %s' % (fails[0] if fails else 'not reached in this run '
                                '(--quick locates PD1 and PD2 only)')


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
    return fb['geometric'], (
        'PD%d + (PD%d - PD%d)/(delta - 1) with delta = 4.6692 (the geometric series Eq. 4 '
        'implies); Eq. 5 as printed, (PD%d - PD%d)/(delta - 1), gives %.3e rad, the length '
        'of the remaining cascade, not a slope: the paper\'s 0.0103 must be the former '
        '(its PD slopes are not stated, so this is by magnitude, not by recomputation)'
        % (fb['n'], fb['n'], fb['n'] - 1, fb['n'], fb['n'] - 1, fb['eq5_literal']))


def _delta(ctx):
    fb = ctx.data['bifurcations']['feigenbaum']
    r = fb.get('delta_estimates') or []
    if not r:
        return None, 'needs three period doublings'
    return r[-1], ('(PD_{n-1} - PD_{n-2}) / (PD_n - PD_{n-1}) for the last n; all: %s; '
                   '(PD1 - PF) / (PD2 - PD1) = %s' % (
                       ', '.join('%.3f' % x for x in r), _pf_ratio(ctx)))


def _pf_ratio(ctx):
    b = ctx.data['bifurcations']
    ds = b['doublings']
    if b.get('pitchfork') is None or len(ds) < 2:
        return 'n/a'
    return '%.3f' % ((ds[0]['slope'] - b['pitchfork']['slope'])
                     / (ds[1]['slope'] - ds[0]['slope']))


def _kh_points(ctx):
    return sorted(ctx.data['kh_sweep']['points'], key=lambda p: p['hip_stiffness'])


def _f_kh10(ctx):
    pts = [p for p in _kh_points(ctx) if abs(p['hip_stiffness'] - 10.0) < 1e-9]
    if not pts:
        return None, 'K_h = 10 not in the sweep or no gait there'
    p = pts[0]
    return p['f'], 'passive gait at K_h = 10 N m/rad, slope 2.6e-3 rad (T = %.5f s)' % p['T']


def _f_below_pend(ctx):
    pts = _kh_points(ctx)
    if not pts:
        return None, 'no gaits'
    ratio = [p['f'] / p['f_pend'] for p in pts]
    i = int(np.argmax(ratio))
    return bool(max(ratio) < 1.0), ('f_PDW / f_pend is %.3f at most (K_h = %g), %.3f at least '
                                    '(K_h = %g), over %d values of K_h from %g to %g'
                                    % (max(ratio), pts[i]['hip_stiffness'], min(ratio),
                                       pts[int(np.argmin(ratio))]['hip_stiffness'],
                                       len(pts), pts[0]['hip_stiffness'],
                                       pts[-1]['hip_stiffness']))


def _monotone(key, rising):
    def get(ctx):
        pts = _kh_points(ctx)
        if len(pts) < 2:
            return None, 'fewer than two gaits'
        vals = [p[key] for p in pts]
        ok = all((b > a) if rising else (b < a) for a, b in zip(vals, vals[1:]))
        return ok, '%s from %.4g (K_h = %g) to %.4g (K_h = %g), %d values' % (
            key, vals[0], pts[0]['hip_stiffness'], vals[-1], pts[-1]['hip_stiffness'],
            len(vals))
    return get


# -- the table --------------------------------------------------------------------------

register_claim(Claim('f_cpg', 'Sect. 3.2.1', 'endogenous frequency of the CPG: 0.62 1/s',
                     0.62, '1/s', (), _f_cpg, 'cpgwalk cpg-frequency', digits=0.005))
register_claim(Claim('pdw_min_slope', 'Sect. 3.1, Fig. 3',
                     'no stable passive gait below 6.44e-4 rad', 6.44e-4, 'rad',
                     ('slope_sweep', 'slope_limits'), _min_slope, _cmd('pdw_min_slope'),
                     digits=5e-7))
register_claim(Claim('pdw_max_slope', 'Sect. 3.1, Fig. 3',
                     'beyond 0.0114 rad stable walking is not possible', 0.0114, 'rad',
                     ('slope_sweep', 'slope_limits'), _max_slope, _cmd('pdw_max_slope'),
                     digits=5e-5))
register_claim(Claim('t_invariant_with_slope', 'Sect. 3.1, Fig. 3',
                     'the stride period T is almost invariant with the slope (ours: the '
                     'relative range of T over the stable gaits)', None, '',
                     ('slope_sweep',), _t_range, _cmd('t_invariant_with_slope')))
register_claim(Claim('pitchfork_slope', 'Sect. 3.1, Fig. 4',
                     'the route to chaos starts with a pitchfork (limping gait); slope not '
                     'stated', None, 'rad', ('bifurcations',), _pitchfork,
                     _cmd('pitchfork_slope')))
for _n in (1, 2, 3, 4):
    register_claim(Claim('pd%d_slope' % _n, 'Sect. 3.1, Fig. 4',
                         'period doubling PD%d; slope not stated' % _n, None, 'rad',
                         ('bifurcations',), _pd(_n), _cmd('pd%d_slope' % _n)))
register_claim(Claim('alpha_chaos', 'Sect. 3.1, Eq. 5',
                     'onset of chaos estimated with Eq. 5 for n = 4: 0.0103 rad', 0.0103,
                     'rad', ('bifurcations',), _alpha_chaos, _cmd('alpha_chaos'),
                     digits=5e-5))
register_claim(Claim('feigenbaum_delta_estimate', 'Sect. 3.1, Eq. 4',
                     'the PD intervals shrink by Feigenbaum\'s delta = 4.6692 (Eq. 4, used '
                     'for Eq. 5)', 4.6692, '', ('bifurcations',), _delta,
                     _cmd('feigenbaum_delta_estimate')))
register_claim(Claim('f_pdw_kh10', 'Sect. 3.2.3, Fig. 5',
                     'f_PDW = 2.0 1/s at K_h = 10 N m/rad', 2.0, '1/s', ('kh_sweep',),
                     _f_kh10, _cmd('f_pdw_kh10'), digits=0.05))
register_claim(Claim('f_pdw_below_f_pend', 'Sect. 3.1, Fig. 5',
                     'f_pend is higher than f_PDW (for every K_h)', True, '',
                     ('kh_sweep',), _f_below_pend, _cmd('f_pdw_below_f_pend')))
register_claim(Claim('f_pdw_rises_with_kh', 'Sect. 3.1, Fig. 5',
                     'f_PDW increases with K_h', True, '', ('kh_sweep',),
                     _monotone('f', True), _cmd('f_pdw_rises_with_kh')))
register_claim(Claim('s_falls_with_kh', 'Sect. 3.1, Fig. 5',
                     'the stride length S decreases with K_h', True, '', ('kh_sweep',),
                     _monotone('S', False), _cmd('s_falls_with_kh')))
register_claim(Claim('v_rises_with_kh', 'Sect. 3.1, Fig. 5',
                     'the walker walks faster for a higher K_h', True, '', ('kh_sweep',),
                     _monotone('v', True), _cmd('v_rises_with_kh')))

# -- Sect. 3.2, 3.3: the closed loop's fixed points (Figs. 6 to 10) -----------------------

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
        want = 61.05 if where == 'top' else None
        note = ('eta of the stable speed-matched gait at the %s K_h of the curve%s, K_h = %g '
                '(g_p = %.4g, f = %.4g 1/s, |mu|max = %.4f)'
                % ('highest' if where == 'top' else 'lowest',
                   ' (the edge bisection\'s last stable point)' if p is edge else '',
                   p['hip_stiffness'], p['g_p'], p['f'], p['mu_max']))
        if want is not None and abs(p['hip_stiffness'] - want) > 1e-9:
            note += '; NOT at K_h = 61.05: no stable speed-matched gait there' + \
                _sm_failure(ctx, curve)
        return p['eta'], note
    return get


def _kh_min(curve):
    def get(ctx):
        pts = _curve(ctx, curve)
        if not pts:
            return None, 'no stable speed-matched gait' + _sm_failure(ctx, curve)
        e = (ctx.data.get('speed_edges') or {}).get(curve)
        if e is None:
            if pts[0]['hip_stiffness'] == 0.0:
                return 0.0, ('a stable speed-matched gait exists down to K_h = 0, the end '
                             'of the range (|mu|max %.4f there)' % pts[0]['mu_max'])
            return None, 'no edge located'
        if e.get('edge') is None:
            return None, 'edge not located: %s' % e.get('bad_reason')
        return e['edge'], ('bisection (to %g N m/rad) between the lowest K_h with a stable '
                           'speed-matched gait, %g, and %g, where %s%s'
                           % (e['tol'], e['bracket'][0], e['bracket'][1], e['bad_reason'],
                              _sm_failure(ctx, curve)))
    return get


def _eta61(ctx):
    pts = [p for p in _curve(ctx, 'default') if abs(p['hip_stiffness'] - 61.05) < 1e-9]
    if not pts:
        return None, 'no stable speed-matched gait at K_h = 61.05' + _sm_failure(ctx, 'default')
    p = pts[0]
    return p['eta'], ('speed-matched default-feedback gait at K_h = 61.05 (g_p = %.4g, v = '
                      '%.4f m/s = passive)' % (p['g_p'], p['v']))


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


def _speed(key, which):
    def get(ctx):
        sc = ctx.data['speed_control']
        u = 0.12 if which == 'min' else 8.19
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
        from walker_sim.analysis.figures_cl import fig10_gp, kh_range, kh10_grid
        if g not in fig10_gp(ctx.quick):
            return None, 'not computed with --quick (g_p 20 and 100 only): run `%s`' % (
                _cmd('fig10_kh_range_gp%d' % g))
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
    from walker_sim.analysis.figures_cl import kh_range
    r = [(g, kh_range(ctx, g)) for g in (2.0, 20.0, 60.0, 100.0)]
    r = [(g, hi - lo) for g, (lo, hi) in r if lo is not None]
    if len(r) < 2:
        return None, 'fewer than two ranges'
    ok = all(b[1] >= a[1] for a, b in zip(r, r[1:]))
    return ok, 'widths of the stable K_h ranges: %s' % ', '.join(
        'g_p %g: %g' % gw for gw in r)


_SM = ('kh_sweep', 'speed_matched')
register_claim(Claim('f_tracks_pdw', 'Sect. 3.2.1, Fig. 7',
                     'the entrained stride frequency 1/T equals f_PDW very well (ours: the '
                     'largest relative deviation, default feedback)', None, '', _SM,
                     _f_tracks_pdw, _cmd('f_tracks_pdw')))
register_claim(Claim('eta_min_speed_matched', 'Sect. 3.2.1, Fig. 8',
                     'speed-matched CPG walking: minimal eta 96.9 % at K_h = 0', 96.9, '%',
                     _SM + ('speed_edges',), _eta_min('default'),
                     _cmd('eta_min_speed_matched'), digits=0.05))
register_claim(Claim('eta_kh61', 'Sect. 3.2.1, Fig. 6b',
                     'eta = 99.4 % at K_h = 61.05 N m/rad', 99.4, '%', _SM, _eta61,
                     _cmd('eta_kh61'), digits=0.05))
register_claim(Claim('kh_min_no_di', 'Sect. 3.2.2, Fig. 7',
                     'without g_d, g_i: minimal K_h for stable gait 0.05 N m/rad', 0.05,
                     'N m/rad', _SM + ('speed_edges',), _kh_min('no_di'), _cmd('kh_min_no_di'),
                     digits=0.005))
register_claim(Claim('eta_min_no_di', 'Sect. 3.2.2, Fig. 8',
                     'without g_d, g_i: eta down to 66.8 % at the lowest stride length', 66.8,
                     '%', _SM + ('speed_edges',), _eta_min('no_di'), _cmd('eta_min_no_di'),
                     digits=0.05))
register_claim(Claim('eta_top_no_di', 'Sect. 3.2.2, Fig. 8',
                     'without g_d, g_i: eta 58.3 % at the highest stride frequency', 58.3, '%',
                     _SM, _eta_at('no_di', 'top'), _cmd('eta_top_no_di'), digits=0.05))
register_claim(Claim('eta_top_no_delay', 'Sect. 3.2.2, Fig. 8',
                     'without g_d, g_i, tau_c: minimal eta 99.97 % at the highest stride '
                     'frequency', 99.97, '%', _SM, _eta_at('no_delay', 'top'),
                     _cmd('eta_top_no_delay'), digits=0.005))
register_claim(Claim('eta_bottom_no_delay', 'Sect. 3.2.2, Fig. 8',
                     'without g_d, g_i, tau_c: eta 62.5 % at the lowest stride frequency',
                     62.5, '%', _SM + ('speed_edges',), _eta_at('no_delay', 'bottom'),
                     _cmd('eta_bottom_no_delay'), digits=0.05))
register_claim(Claim('kh_min_no_delay', 'Sect. 3.2.2, Fig. 7',
                     'without g_d, g_i, tau_c: minimal K_h 0.15 N m/rad', 0.15, 'N m/rad',
                     _SM + ('speed_edges',), _kh_min('no_delay'), _cmd('kh_min_no_delay'),
                     digits=0.005))
register_claim(Claim('max_delay', 'Sect. 3.2.3, Fig. 9',
                     'largest delay for stable walking (g_d proportional to tau_c): 0.244 s',
                     0.244, 's', ('tau_sweep', 'max_delay'), _max_delay, _cmd('max_delay'),
                     digits=5e-4))
register_claim(Claim('good_eta_delay', 'Sect. 3.2.3, Fig. 9',
                     'with g_d proportional to tau_c, very good resonance tuning (eta) for '
                     'delays up to 0.15 s', 0.15, 's', ('tau_sweep',), _good_eta_delay,
                     _cmd('good_eta_delay'), digits=0.005))
for _key, _which, _u, _paper, _unit in (('speed_v_min', 'min', 'v', 0.28, 'm/s'),
                                        ('speed_v_max', 'max', 'v', 0.75, 'm/s'),
                                        ('speed_s_min', 'min', 'S', 0.20, 'm'),
                                        ('speed_s_max', 'max', 'S', 0.54, 'm')):
    register_claim(Claim(_key, 'Sect. 3.3', 'g_p = 20, K_h = 5, u0 = %s: %s = %s %s' % (
        '0.12' if _which == 'min' else '8.19', _u, '%.2f' % _paper, _unit), _paper, _unit,
        ('speed_control',), _speed(_u, _which), _cmd(_key), digits=0.005))
from walker_sim.analysis.figures_cl import fig10_gp  # noqa: E402  (the g_p of --quick)

for _g in (2, 20, 60, 100):
    register_claim(Claim('fig10_kh_range_gp%d' % _g, 'Sect. 3.3, Fig. 10',
                         'range of K_h with stable gait for g_p = %d (plotted, not stated)'
                         % _g, None, 'N m/rad', ('gp_seeds', 'gp_kh') + (
                             ('gp2_kh',) if _g == 2 else ()), _kh_range(float(_g)),
                         _cmd('fig10_kh_range_gp%d' % _g),
                         # a g_p --quick leaves out: the row says so, computing nothing
                         quick_needs=None if _g in fig10_gp(True) else ()))
register_claim(Claim('fig10_range_grows_with_gp', 'Sect. 3.3, Fig. 10',
                     'the range of K_h with stable walking increases with g_p', True, '',
                     ('gp_seeds', 'gp_kh', 'gp2_kh'), _range_grows,
                     _cmd('fig10_range_grows_with_gp'), quick_needs=('gp_seeds', 'gp_kh')))


# -- evaluating -------------------------------------------------------------------------

def claims_needs(keys: Sequence[str], quick: bool = False) -> List[str]:
    by_key = {c.key: c for c in CLAIMS}
    bad = [k for k in keys if k not in by_key]
    if bad:
        raise ValueError('no claim %s; known: %s' % (', '.join(bad), ', '.join(by_key)))
    return sorted({p for k in keys for p in by_key[k].needs_for(quick)})


def _number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def evaluate(ctx, keys: Optional[Sequence[str]] = None) -> Dict[str, dict]:
    """The claims table: key -> row (paper, ours, difference, agrees, note, command)."""
    rows = {}
    for c in CLAIMS:
        if keys is not None and c.key not in keys:
            continue
        row = {'key': c.key, 'where': c.where, 'claim': c.text, 'unit': c.unit,
               'paper': c.paper, 'ours': None, 'difference': None,
               'relative_difference': None, 'agrees': None,
               'paper_digits': c.digits, 'note': '', 'command': c.command or _cmd(c.key)}
        if c.pending:
            row['note'] = c.pending
            row['command'] = ''
        elif not all(p in ctx.data for p in c.needs_for(ctx.quick)):
            missing = [p for p in c.needs_for(ctx.quick) if p not in ctx.data]
            row['note'] = ('not computed in this run (needs %s): run `%s`'
                           % (', '.join(missing), _cmd(c.key)))
        else:
            try:
                ours, note = c.ours(ctx)
            except Exception as e:  # noqa: BLE001  (a claim never breaks the table)
                ours, note = None, 'error: %s: %s' % (type(e).__name__, e)
            row['ours'] = ours
            row['note'] = note
            if _number(ours) and _number(c.paper):
                row['difference'] = ours - c.paper
                if c.paper:
                    row['relative_difference'] = (ours - c.paper) / abs(c.paper)
                if c.digits is not None:
                    row['agrees'] = bool(abs(ours - c.paper) <= c.digits * (1 + 1e-9))
            elif isinstance(ours, bool) and isinstance(c.paper, bool):
                row['agrees'] = ours == c.paper
        rows[c.key] = row
    return rows


def fmt_value(x):
    if x is None:
        return '-'
    if isinstance(x, bool):
        return 'true' if x else 'false'
    if isinstance(x, float):
        return '%.6g' % x
    return str(x)


def to_markdown(rows: Dict[str, dict]) -> str:
    out = ['| key | where | claim | paper | ours | difference | agrees to the paper\'s '
           'digits | note | command |', '|---|---|---|---|---|---|---|---|---|']
    for r in rows.values():
        diff, rel = r['difference'], r['relative_difference']
        d = '-' if diff is None else '%+.3g' % diff
        if diff is not None and rel is not None:
            d += ' (%+.2f %%)' % (100 * rel)
        unit = (' ' + r['unit']) if r['unit'] and r['unit'] != '%' else r['unit']
        paper = fmt_value(r['paper']) + (unit if r['paper'] is not None else '')
        ours = fmt_value(r['ours']) + (unit if _number(r['ours']) else '')
        out.append('| %s | %s | %s | %s | %s | %s | %s | %s | %s |' % (
            r['key'], r['where'], r['claim'], paper, ours, d, fmt_value(r['agrees']),
            r['note'].replace('|', '/'), ('`%s`' % r['command']) if r['command'] else '-'))
    return '\n'.join(out) + '\n'


def write(rows: Dict[str, dict], md_path: str, json_path: str, meta: dict) -> None:
    with open(md_path, 'w') as f:
        f.write('# Claims of Sect. 3: the paper against this model\n\n')
        f.write('Produced by `cpgwalk figures` (%s). `difference` = ours - paper; `agrees` '
                'compares to half a unit of the paper\'s last stated digit.\n\n'
                % ', '.join('%s %s' % kv for kv in meta.items() if kv[0] in
                            ('quick', 'workers', 'wall_seconds')))
        f.write(to_markdown(rows))
    with open(json_path, 'w') as f:
        json.dump({'meta': meta, 'claims': rows}, f, indent=1, default=_json_default)
        f.write('\n')


