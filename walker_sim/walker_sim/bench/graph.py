"""`cpgwalk bench`, node-graph part: lockstep throughput, realtime latency, CPU per node.

Runs ``cpgwalk run`` (four processes, real transport, a free domain) twice on the paper's
default case: lockstep (sim seconds per wall second of the walker's loop, from its own
report) and realtime at h = 1 ms (round-trip and one-way latency percentiles, deadline
misses). CPU share = a node's CPU seconds from the first stride to the walker's end, over
that wall time (1.0 = one core busy). The offline
sampled closed loop over the same simulated interval, compiled and period by period in
Python, is run in the same command as the reference ratio.
"""

from walker_sim.bench import closed_loop
from walker_sim.bench.graph_run import cpu_share_text, graph_run


def run(quick=False):
    lock_dur, rt_dur, warm = (3.0, 5.0, 1.0) if quick else (10.0, 60.0, 2.0)
    out = {}
    _, g = graph_run('lockstep', lock_dur, warm)
    rep = g['walker_sim']
    loop_wall = float(rep['loop_wall_seconds'])
    sim = lock_dur + warm
    out['lockstep'] = {'sim_seconds': sim, 'loop_wall_seconds': loop_wall,
                       'x_realtime': sim / loop_wall,
                       'steps_per_second': int(rep['periods']) / loop_wall,
                       'cpu_share': g.get('cpu_share', {}),
                       'deadline_misses': g['deadline_misses']}
    off = closed_loop.offline(lock_dur, warm)
    out['offline'] = {'compiled_x_realtime': off['compiled_x_realtime'],
                      'per_period_python_x_realtime': off['python_x_realtime']}
    lk = out['lockstep']
    lk['ratio_to_offline_compiled'] = (sim / loop_wall) / off['compiled_x_realtime']
    lk['ratio_to_offline_python'] = (sim / loop_wall) / off['python_x_realtime']
    out['_lockstep_run'] = g
    _, r = graph_run('realtime', rt_dur, 1.0)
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
    print('    CPU share of one core: %s' % cpu_share_text(lk['cpu_share']))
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
    print('    CPU share of one core: %s' % cpu_share_text(rt['cpu_share']))
    print('    (p50: median over strides of the per-stride median; p99: the worst stride\'s '
          '99th percentile)')
