"""Fig. 6 (Sect. 3.2.1): one gait cycle of CPG-controlled walking (speed-matched, default
feedback) and of passive walking, theta_r, omega_r and M_r, at K_h = 0 and 61.05.

Product ``fig6_series``: one task per K_h
(:func:`~walker_sim.paper.closed_loop_points.fig6_point`), from the speed-matched gait of
Fig. 7's default curve there (:mod:`walker_sim.paper.speed_matched`); the passive gait on
the default slope at the same K_h.
"""

import numpy as np

from walker_sim.paper import closed_loop_points as clp
from walker_sim.paper import numbers as N
from walker_sim.paper.closed_loop_base import passive_v
from walker_sim.paper.entries import Figure, Product
from walker_sim.plots import pyplot
from walker_sim.sweep.items import Task


def _f6_items(ctx, inputs):
    sm = inputs['speed_matched']
    v = passive_v(inputs)
    return [Task(clp.fig6_point, {'state': sm['states'][k], 'hip_stiffness': k,
                                  'v_target': v[k]}, label='Fig. 6 K_h %g' % k)
            for k in (0.0, N.KH_FIG6B.value) if k in sm['states']]


def _f6_finish(ctx, inputs, results):
    return {'panels': [r.value for r in results if r.ok],
            'failures': [{'hip_stiffness': r.params['hip_stiffness'], 'reason': r.reason}
                         for r in results if not r.ok]}


PRODUCTS = (
    Product('fig6_series', _f6_items, _f6_finish, needs=('speed_matched', 'kh_sweep'),
            doc='one stride of CPG-driven and passive walking'),
)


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
    plt = pyplot()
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


FIGURES = (
    Figure('6', 'One gait cycle of CPG-controlled and passive walking at K_h = 0 and %s'
           % N.KH_FIG6B.printed, needs=('fig6_series',), rows=_fig6_rows, plot=_fig6_plot,
           csv_columns=('K_h_Nm_per_rad', 'kind', 't_s', 't_over_T', 'theta_r_rad',
                        'omega_r_rad_per_s', 'M_r_Nm')),
)
