"""Closed-loop results of Sect. 3.2 and 3.3, recomputed: prints the README's table.

Run with ``scripts/cpgwalk python scripts/paper_results.py`` (a few minutes; add
``--quick`` for shorter runs). Every row is a simulation from the warm start (20 s open
loop on the passive slope, then level ground); "last" is the last stride of a converged
run, "mean" the mean of the last 60 strides of a run that does not settle to one stride.
"""

import dataclasses
import sys

import numpy as np

from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import closed_loop as cl
from walker_sim.paper import numbers as N

CASES = [
    # label, K_h, cpg kwargs, extra config, longest duration, convergence tolerance
    ('Sect. 3.2.3 default', 10.0, dict(g_p=19.0), {}, 300.0, 1e-4),
    ('same, continuous coupling', 10.0, dict(g_p=19.0), dict(coupling='continuous'), 300.0,
     1e-4),
    ('same, literal sign of M (+M on theta)', 10.0, dict(g_p=19.0),
     dict(hip_moment_sign=1.0), 60.0, 1e-4),
    ('Sect. 3.3 speed control, slowest', 5.0, dict(g_p=20.0, u0=N.SPEED_U0_MIN.value), {},
     1500.0, 1e-3),
    ('Sect. 3.3, u0 = 1', 5.0, dict(g_p=20.0, u0=1.0), {}, 1500.0, 1e-3),
    ('Sect. 3.3 speed control, fastest', 5.0, dict(g_p=20.0, u0=N.SPEED_U0_MAX.value), {},
     200.0, None),
    ('Fig. 8 highest frequency', N.KH_FIG6B.value, dict(g_p=60.0), {}, 200.0, 1e-4),
    ('same without g_d, g_i', N.KH_FIG6B.value, dict(g_p=1000.0, g_d=0.0, g_i=0.0), {}, 200.0,
     1e-4),
]


def main():
    quick = '--quick' in sys.argv
    print('| case | K_h | g_p | u0 | g_d, g_i | outcome | T [s] | f [1/s] | S [m] | v [m/s] '
          '| eta [%] | E_m [J/(kg m)] |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    for label, kh, ckw, extra, dur, tol in CASES:
        c = CpgParams(**ckw)
        cfg = dataclasses.replace(cl.LoopConfig(walker=WalkerParams(slope=0.0,
                                                                    hip_stiffness=kh),
                                                cpg_right=c, cpg_left=c), **extra)
        r = cl.run(cfg, min(dur, 60.0) if quick else dur, until_converged=tol)
        gains = 'follow g_p' if np.isnan(c.g_d) else '%g, %g' % (c.g_d, c.g_i)
        if not r.strides:
            print('| %s | %g | %g | %g | %s | %s | | | | | | |'
                  % (label, kh, c.g_p, c.u0, gains, r.reason))
            continue
        if r.walks and tol is None:
            tail = r.strides[-60:]
            vals = {k: float(np.mean([getattr(s, k) for s in tail]))
                    for k in ('T', 'f', 'S', 'v', 'eta', 'E_m')}
            spread = max(abs(s.S / vals['S'] - 1.0) for s in tail)
            outcome = 'walks; mean of last 60 (S varies +-%.1f %%)' % (100 * spread)
        else:
            last = r.strides[-1]
            vals = {k: getattr(last, k) for k in ('T', 'f', 'S', 'v', 'eta', 'E_m')}
            if r.walks:
                outcome = ('converged after %.0f s' % (r.t_end - r.t_closed) if r.converged
                           else 'walks, not converged in %.0f s' % (r.t_end - r.t_closed))
            else:
                outcome = '%s (last stride shown)' % r.reason.split(':')[0]
        print('| %s | %g | %g | %g | %s | %s | %.4f | %.4f | %.4f | %.4f | %.3f | %.5f |'
              % (label, kh, c.g_p, c.u0, gains, outcome, vals['T'], vals['f'], vals['S'],
                 vals['v'], vals['eta'], vals['E_m']), flush=True)


if __name__ == '__main__':
    main()
