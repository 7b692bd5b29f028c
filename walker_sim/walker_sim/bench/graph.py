"""`cpgwalk bench`, node-graph part: lockstep throughput, realtime latency, CPU per node.

Runs ``cpgwalk run`` (four processes, real transport, a free domain) twice on the paper's
default case: lockstep (sim seconds per wall second of the walker's loop, from its own
report) and realtime at h = 1 ms (round-trip and one-way latency percentiles, deadline
misses). CPU share = a node's CPU seconds from the first stride to the walker's end, over
that wall time (1.0 = one core busy). The offline
sampled closed loop over the same simulated interval, compiled and period by period in
Python, is run in the same command as the reference ratio.
"""

import dataclasses
import json
import os
import subprocess
import time

from walker_sim.analysis import bench_loop
from walker_sim.loop import closed_loop as cl


def _cpgwalk():
    return os.path.join(os.environ.get('CPGWALK_ROOT', ''), 'scripts', 'cpgwalk')


def graph_run(mode, duration, warmup, timeout=900, record=None):
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    extra = ['--record', record] if record else []
    # a benchmark measures the misses, it does not judge them: no validity threshold
    r = subprocess.run([_cpgwalk(), 'run', '--mode', mode, '--duration', str(duration),
                        '--set', 'walker_sim.warmup=%r' % float(warmup),
                        '--set', 'walker_sim.max_miss_fraction=1.0', '--json'] + extra,
                       capture_output=True, text=True, timeout=timeout, env=env)
    if r.returncode != 0:
        raise RuntimeError('cpgwalk run failed (%d): %s' % (r.returncode, r.stderr[-2000:]))
    return json.loads(r.stdout)


def run(quick=False):
    lock_dur, rt_dur, warm = (3.0, 5.0, 1.0) if quick else (10.0, 60.0, 2.0)
    out = {}
    g = graph_run('lockstep', lock_dur, warm)
    rep = g['walker_sim']
    loop_wall = float(rep['loop_wall_seconds'])
    sim = lock_dur + warm
    out['lockstep'] = {'sim_seconds': sim, 'loop_wall_seconds': loop_wall,
                       'x_realtime': sim / loop_wall,
                       'steps_per_second': int(rep['periods']) / loop_wall,
                       'cpu_share': g.get('cpu_share', {}),
                       'deadline_misses': g['deadline_misses']}
    cfg = bench_loop.base_config()
    cfg = dataclasses.replace(cfg, warmup=warm)
    y0, _ = cl.initial_walker_state(cfg)
    cl.run_sampled(cfg, 0.5, y0=y0, reference=True)        # compile outside the timing
    t0 = time.perf_counter()
    cl.run_sampled(cfg, lock_dur, y0=y0)
    w_kernel = time.perf_counter() - t0
    t0 = time.perf_counter()
    cl.run_sampled(cfg, lock_dur, y0=y0, reference=True)
    w_python = time.perf_counter() - t0
    out['offline'] = {'compiled_x_realtime': sim / w_kernel,
                      'per_period_python_x_realtime': sim / w_python}
    out['lockstep']['ratio_to_offline_compiled'] = (sim / loop_wall) / (sim / w_kernel)
    out['lockstep']['ratio_to_offline_python'] = (sim / loop_wall) / (sim / w_python)
    out['_lockstep_run'] = g
    r = graph_run('realtime', rt_dur, 1.0)
    out['realtime'] = {'sim_seconds': rt_dur + 1.0, 'latency_ms': r['latency_ms'],
                       'slack_min_ms': r['slack_min_ms'],
                       'deadline_misses': r['deadline_misses'],
                       'cpu_share': r.get('cpu_share', {})}
    return out


def print_table(res):
    lk, off, rt = res['lockstep'], res['offline'], res['realtime']
    print('Node graph, paper default (K_h = 10, g_p = 19, h = 1 ms, tau_c = 50 ms), four '
          'processes over Fast DDS on localhost')
    print('  lockstep: %.0f steps/s = %.2fx real time over %g s simulated (goal: 3x); '
          'deadline misses %d' % (lk['steps_per_second'], lk['x_realtime'], lk['sim_seconds'],
                                  lk['deadline_misses']))
    print('    CPU share of one core: %s' % ', '.join(
        '%s %.0f %%' % (k, 100 * v) for k, v in lk['cpu_share'].items()))
    print('    offline sampled loop over the same interval: compiled %.1fx, per period in '
          'Python (the graph\'s arithmetic) %.1fx real time; graph / offline = %.3f / %.2f'
          % (off['compiled_x_realtime'], off['per_period_python_x_realtime'],
             lk['ratio_to_offline_compiled'], lk['ratio_to_offline_python']))
    lat = rt['latency_ms']

    def ms(x):
        return 'n/a' if x is None else '%.2f' % x
    print('  realtime, %g s at 1 kHz: round trip p50 %s ms, p99 %s ms (goal: <= 2); '
          'sample->CPG p50/p99 %s/%s ms; CPG->walker p50/p99 %s/%s ms; smallest slack %s '
          'ms; deadline misses %d (goal: 0)'
          % (rt['sim_seconds'], ms(lat['round_trip_p50']), ms(lat['round_trip_p99']),
             ms(lat['state_p50']), ms(lat['state_p99']), ms(lat['command_p50']),
             ms(lat['command_p99']), ms(rt['slack_min_ms']), rt['deadline_misses']))
    print('    CPU share of one core: %s' % ', '.join(
        '%s %.0f %%' % (k, 100 * v) for k, v in rt['cpu_share'].items()))
    print('    (p50: median over strides of the per-stride median; p99: the worst stride\'s '
          '99th percentile)')
