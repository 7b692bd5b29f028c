"""`cpgwalk bench --figures`: the figures part of the benchmark, as ratios in one command.

1. A closed-loop fixed point against the transient it replaces, at the paper's default
   (K_h = 10, g_p = 19, continuous coupling): the transient from the warm start until its
   strides are within 1e-5 of their limit (``--until-converged 1e-5``), the fixed point
   from the same warm start (``loop.coupled_fixed_point.closed_loop_fixed_point``), and a
   fixed point continued from a neighbouring one (K_h 10 -> 10.5, as the figures' chains
   do, ``loop.coupled_newton`` with Krylov steps): wall and simulated seconds, and the
   ratios.
2. The whole figure set (``cpgwalk figures``, all figures, a fresh cache) on 1 worker and
   on 2 workers: wall times and the speed-up. ``--quick`` uses the coarse grids; without
   it the default resolution, which is what the README
   reports (about twice the figures' own wall time: it runs them twice).
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

from walker_sim.bench.table import Column
from walker_sim.bench.table import print_table as print_rows


def fixed_point_vs_transient() -> dict:
    import dataclasses
    from walker_sim.paper import closed_loop_points as cls
    from walker_sim.loop import closed_loop as cl
    from walker_sim.loop import coupled_fixed_point as fp
    from walker_sim.loop import coupled_jacobian as cs
    cfg = dataclasses.replace(cl.LoopConfig(), coupling='continuous')
    fp.closed_loop_fixed_point(cfg, max_duration=2.0, until_converged=0.5)   # compile
    t0 = time.perf_counter()
    tr = cl.run(cfg, 1500.0, until_converged=1e-5)
    t_tr = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = fp.closed_loop_fixed_point(cfg)
    t_fp = time.perf_counter() - t0
    smap = fp.CoupledStrideMap(cfg)
    sc = smap.layout.scales(r.z)
    state = {'z': r.z, 'A': (r.jacobian * sc[None, :]) / sc[:, None],
             'spacing': smap.layout.spacing, 'cfg': cfg}
    t0 = time.perf_counter()
    out, _ = cls.gait_point(state, hip_stiffness=10.5, g_p=19.0)
    t_cont = time.perf_counter() - t0
    last = tr.last
    return {'transient_wall_s': t_tr, 'transient_sim_s': tr.t_end,
            'transient_converged': tr.converged,
            'fixed_point_wall_s': t_fp, 'fixed_point_sim_s': r.seconds_simulated,
            'continued_wall_s': t_cont, 'continued_strides': out['strides_simulated'],
            'continued_newton_strides': out['newton_strides'],
            'continued_sim_s': out['strides_simulated'] * out['T'],
            'ratio_transient_over_fixed_point': t_tr / t_fp,
            'ratio_transient_over_continued': t_tr / t_cont,
            'rel_diff_T': abs(last.T / r.T - 1), 'rel_diff_S': abs(last.S / r.S - 1),
            'krylov': cs.KRYLOV}


def figure_set(workers: int, quick: bool) -> dict:
    out = tempfile.mkdtemp(prefix='cpgwalk-bench-figs-')
    try:
        cmd = [sys.executable, '-m', 'walker_sim.cli', 'figures', '--out', out,
               '--workers', str(workers), '--json'] + (['--quick'] if quick else [])
        t0 = time.perf_counter()
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        wall = time.perf_counter() - t0
        meta = {}
        if p.returncode == 0:
            meta = json.loads(p.stdout).get('meta', {})
        return {'workers': workers, 'wall_s': wall, 'exit_code': p.returncode,
                'points': meta.get('points'), 'product_seconds': meta.get('product_seconds')}
    finally:
        shutil.rmtree(out, ignore_errors=True)


def run(quick: bool = False) -> dict:
    fpt = fixed_point_vs_transient()
    one = figure_set(1, quick)
    two = figure_set(2, quick)
    return {'fixed_point': fpt, 'figures_1_worker': one, 'figures_2_workers': two,
            'speedup_2_over_1': one['wall_s'] / two['wall_s'], 'quick': quick,
            'cores': os.cpu_count()}


def print_table(r: dict) -> None:
    f = r['fixed_point']
    print('Closed-loop fixed point vs the transient it replaces (K_h = 10, g_p = 19, '
          'continuous coupling)')
    print_rows((Column('', -44), Column('wall [s]', 10), Column('simulated [s]', 12)), [
        ['transient until within 1e-5 (%s)' % (
            'converged' if f['transient_converged'] else 'NOT converged'),
         '%.1f' % f['transient_wall_s'], '%.1f' % f['transient_sim_s']],
        ['fixed point from the warm start', '%.1f' % f['fixed_point_wall_s'],
         '%.1f' % f['fixed_point_sim_s']],
        ['fixed point continued from K_h 10 to 10.5', '%.1f' % f['continued_wall_s'],
         '%.1f' % f['continued_sim_s']]])
    print('  (the continued point: %d strides, %d of them Newton, the rest its full '
          'Jacobian for the multipliers)' % (f['continued_strides'],
                                             f['continued_newton_strides']))
    print('  transient / fixed point: %.1fx; transient / continued point: %.1fx; '
          'T, S agree to %.1e, %.1e' % (f['ratio_transient_over_fixed_point'],
                                        f['ratio_transient_over_continued'],
                                        f['rel_diff_T'], f['rel_diff_S']))
    print('\nThe figure set (cpgwalk figures%s, fresh cache)' % (' --quick' if r['quick']
                                                               else ''))
    for k in ('figures_1_worker', 'figures_2_workers'):
        x = r[k]
        print('  %d worker%s: %.1f s (exit %d, points %s)' % (
            x['workers'], 's' if x['workers'] > 1 else '', x['wall_s'], x['exit_code'],
            x['points']))
    print('  speed-up of 2 workers over 1: %.2fx (%s cores)' % (r['speedup_2_over_1'],
                                                               r['cores']))


def main(args) -> int:
    r = run(getattr(args, 'quick', False))
    if getattr(args, 'json', False):
        print(json.dumps(r))
    else:
        print_table(r)
    return 0
