"""Fig. 5 (Sect. 3.1): S, f_PDW (with f_pend) and v of the stable passive gait against the
hip stiffness K_h on the default slope; the claims on them.

Product ``kh_sweep``: one task per K_h of :func:`kh_grid`
(:func:`~walker_sim.paper.slope_points.passive_gait_point`, `cpgwalk passive`'s search).
Its gaits also set the speed the closed loop is matched to in Figs. 6 to 8
(:mod:`walker_sim.paper.speed_matched`).

Claims: ``f_pdw_kh10``, ``f_pdw_below_f_pend``, ``f_pdw_rises_with_kh``,
``s_falls_with_kh``, ``v_rises_with_kh``.
"""

from typing import List

import numpy as np

from walker_sim.core.walker_params import WalkerParams
from walker_sim.paper import numbers as N
from walker_sim.paper import slope_points as sp
from walker_sim.paper.axes import no_offset
from walker_sim.paper.entries import Claim, Figure, Product, claim_command, stated_claim
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Task


# -- the product -------------------------------------------------------------------------

def kh_grid(quick: bool) -> List[float]:
    """The hip stiffnesses of Fig. 5 [N m/rad], 0 to the paper's highest (Fig. 6b's)."""
    top = N.KH_FIG6B.value
    if quick:
        return [0.0, 5.0, 10.0, 20.0, top]
    return [0.0, 0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0, 25.0, 30.0, 35.0,
            40.0, 45.0, 50.0, 55.0, top]


def _kh_items(ctx, inputs):
    return [Task(sp.passive_gait_point, {'slope': N.DEFAULT_SLOPE, 'hip_stiffness': k},
                 label='K_h %g' % k) for k in kh_grid(ctx.quick)]


def _kh_finish(ctx, inputs, results):
    pts, fails = [], []
    for r in results:
        if r.ok:
            pts.append(r.value)
        else:
            fails.append({'hip_stiffness': r.params['hip_stiffness'], 'reason': r.reason})
    return {'points': pts, 'failures': fails}


PRODUCTS = (
    Product('kh_sweep', _kh_items, _kh_finish,
            doc='the stable passive gait against K_h at slope %s' % N.sci(N.DEFAULT_SLOPE)),
)


# -- Fig. 5 ------------------------------------------------------------------------------

def _fig5_rows(ctx):
    rows = []
    for p in sorted(ctx.data['kh_sweep']['points'], key=lambda p: p['hip_stiffness']):
        rows.append({'K_h_Nm_per_rad': p['hip_stiffness'], 'slope_rad': p['slope'],
                     'period': p.get('period'), 'T_s': p['T'], 'f_pdw_per_s': p['f'],
                     'f_pend_per_s': p['f_pend'], 'S_m': p['S'], 'v_m_per_s': p['v'],
                     'mu_abs_max': (p['multipliers'] or [None])[0]})
    return rows


def _fig5_plot(ctx, path):
    plt = pyplot()
    rows = _fig5_rows(ctx)
    k = [r['K_h_Nm_per_rad'] for r in rows]
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 9), sharex=True, constrained_layout=True)
    axes[0].plot(k, [r['S_m'] for r in rows], 'o-', ms=4, color='C0', label='S')
    axes[0].set_ylabel('stride length S [m]')
    axes[1].plot(k, [r['f_pdw_per_s'] for r in rows], 'o-', ms=4, color='C0',
                 label=r'$f_{PDW}$ = 1/T (passive walker)')
    kk = np.linspace(0.0, max(k) if k else N.KH_FIG6B.value, 200)
    axes[1].plot(kk, [WalkerParams(hip_stiffness=float(x)).pendulum_frequency() for x in kk],
                 '--', color='C1', label=r'$f_{pend}$ (free swing-leg pendulum)')
    axes[1].plot([10.0], [N.F_PDW_KH10.value], '*', ms=12, color='C3', ls='none',
                 label=r'paper: $f_{PDW}$ = %s 1/s at K_h = 10 (Sect. 3.2.3)'
                       % N.F_PDW_KH10.printed)
    axes[1].set_ylabel('stride frequency [1/s]')
    axes[1].legend(loc='upper left', fontsize=8)
    axes[2].plot(k, [r['v_m_per_s'] for r in rows], 'o-', ms=4, color='C0')
    axes[2].set_ylabel('gait velocity v [m/s]')
    axes[2].set_xlabel(r'hip stiffness $K_h$ [N m/rad]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        no_offset(ax)
    mantissa, _, exponent = N.sci(N.DEFAULT_SLOPE).partition('e')
    axes[0].set_title(r'Fig. 5: passive walking against the hip stiffness '
                      r'(slope $\alpha$ = %s$\times 10^{%s}$ rad)' % (mantissa, exponent))
    fig.savefig(path, dpi=110)
    plt.close(fig)


FIGURES = (
    Figure('5', 'Passive walking against the hip stiffness: S, f_PDW (f_pend dashed), v',
           needs=('kh_sweep',), rows=_fig5_rows, plot=_fig5_plot,
           csv_columns=('K_h_Nm_per_rad', 'slope_rad', 'period', 'T_s', 'f_pdw_per_s',
                        'f_pend_per_s', 'S_m', 'v_m_per_s', 'mu_abs_max'),
           doc='the stable passive gait at slope %s for each K_h; f_pend from Sect. 3.1'
               % N.sci(N.DEFAULT_SLOPE)),
)


# -- the claims --------------------------------------------------------------------------

def _kh_points(ctx):
    return sorted(ctx.data['kh_sweep']['points'], key=lambda p: p['hip_stiffness'])


def _f_kh10(ctx):
    pts = [p for p in _kh_points(ctx) if abs(p['hip_stiffness'] - 10.0) < 1e-9]
    if not pts:
        return None, 'K_h = 10 not in the sweep or no gait there'
    p = pts[0]
    return p['f'], 'passive gait at K_h = 10 N m/rad, slope %s rad (T = %.5f s)' % (
        N.sci(N.DEFAULT_SLOPE), p['T'])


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


_KH = ('kh_sweep',)
CLAIMS = (
    stated_claim('f_pdw_kh10', N.F_PDW_KH10,
                 'f_PDW = %s 1/s at K_h = 10 N m/rad' % N.F_PDW_KH10.printed, _KH, _f_kh10),
    Claim('f_pdw_below_f_pend', 'Sect. 3.1, Fig. 5',
          'f_pend is higher than f_PDW (for every K_h)', True, '', _KH, _f_below_pend,
          claim_command('f_pdw_below_f_pend')),
    Claim('f_pdw_rises_with_kh', 'Sect. 3.1, Fig. 5', 'f_PDW increases with K_h', True, '',
          _KH, _monotone('f', True), claim_command('f_pdw_rises_with_kh')),
    Claim('s_falls_with_kh', 'Sect. 3.1, Fig. 5', 'the stride length S decreases with K_h',
          True, '', _KH, _monotone('S', False), claim_command('s_falls_with_kh')),
    Claim('v_rises_with_kh', 'Sect. 3.1, Fig. 5', 'the walker walks faster for a higher K_h',
          True, '', _KH, _monotone('v', True), claim_command('v_rises_with_kh')),
)
