"""`cpgwalk bench --lockstep`: the lockstep graph's throughput, before and after, beside the
offline loop, in one command.

Runs ``cpgwalk run`` in lockstep on the paper's default case (the same warm start and
closed-loop interval each time, a free domain each) in these layouts:

* ``separate, 1 kHz readers (before)``: four processes with the topics as they were: the
  monitor reads the 1 kHz ``/walker/state`` (``monitor.latency_source=walker_state``) and
  walker_sim fills and publishes ``/walker/state`` and ``/clock`` also without a reader
  (``walker_sim.publish_unread=true``), and the loop's messages go through rclpy's
  message objects (``fast_codec=false`` on walker_sim and both CPGs): the baseline;
* ``separate, message objects``: the defaults but ``fast_codec=false`` (what the
  workspace's CDR codec, ``cpgwalk_common.codec.cdr``, saves alone);
* ``separate``: four processes, the defaults (latencies with the crossings, unread topics
  skipped, the loop's messages packed and unpacked as CDR bytes);
* ``composed, message objects`` and ``composed``: the same two, all four nodes in one
  process on one executor (``cpgwalk run --composed``);

and the offline sampled closed loop over the same simulated interval (compiled, and
period by period in Python: the graph's arithmetic without transport). Steps per second
and sim seconds per wall second are walker_sim's own figures for its loop (from the first
period to the last, start-up excluded); CPU microseconds per step add up the CPU time of
every process of the graph (what the loop costs, whatever share of the cores it got); the
ratios are to the baseline of the same command. Every run's strides are compared with the
first one's: the numbers must be the same to the bit whatever the layout (column
``same``). With ``--realtime-check`` a short realtime run before and after (the misses and
the round-trip p99) is added, since the changes must not make realtime worse.

Runs on a shared machine see different load; the layouts are run in turn (not at once),
and ``--repeat`` runs the whole round more than once and keeps each layout's best.
"""

import sys

from walker_sim.bench import closed_loop
from walker_sim.bench.graph_run import cpu_share_text, graph_run
from walker_sim.bench.table import Column, emit
from walker_sim.bench.table import print_table as print_rows

BEFORE = ['--set', 'monitor.latency_source=walker_state',
          '--set', 'walker_sim.min_state_subscribers=1',
          '--set', 'walker_sim.publish_unread=true',
          '--set', 'walker_sim.fast_codec=false', '--set', 'cpg_left.fast_codec=false',
          '--set', 'cpg_right.fast_codec=false']
#: the rclpy message objects instead of the workspace's CDR codec, nothing else changed
MESSAGE_OBJECTS = ['--set', 'walker_sim.fast_codec=false', '--set',
                   'cpg_left.fast_codec=false', '--set', 'cpg_right.fast_codec=false']
LAYOUTS = (  # (label, extra `cpgwalk run` arguments)
    ('separate, 1 kHz readers (before)', BEFORE),
    ('separate, message objects', MESSAGE_OBJECTS),
    ('separate', []),
    ('composed, message objects', ['--composed'] + MESSAGE_OBJECTS),
    ('composed', ['--composed']),
)
STRIDE_KEYS = ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m')
COLUMNS = (Column('layout', -34), Column('steps/s', 9), Column('x realtime', 10),
           Column('vs before', 9), Column('vs offline', 11), Column('CPU us/st', 9),
           Column('walker us', 9), Column('misses', 7), Column('same', 6),
           Column('CPU share of one core', 0, '  '))


def _run(extra, mode, duration, warmup):
    """One `cpgwalk run` of a layout; its JSON object."""
    # 5: it walked but missed more deadlines than max_miss_fraction (counted per leg, so
    # a realtime run on a starved machine can pass 100 %): a measurement all the same
    return graph_run(mode, duration, warmup, extra, accept=(0, 5))[1]


def strides_of(g):
    return [tuple(s[k] for k in STRIDE_KEYS) for s in g['strides']]


def lockstep_row(label, g):
    rep = g['walker_sim']
    wall = float(rep['loop_wall_seconds'])
    periods = int(rep['periods'])
    share = g.get('cpu_share', {})
    return {'layout': label, 'periods': periods, 'loop_wall_seconds': wall,
            'cpu_us_per_step': (1e6 * sum(share.values()) * wall / periods
                                if share else float('nan')),
            'steps_per_second': periods / wall,
            # walker_sim's process over its loop (composed: the whole graph's)
            'walker_process_cpu_us_per_step': (1e6 * float(rep['loop_cpu_seconds']) / periods
                                               if 'loop_cpu_seconds' in rep else float('nan')),
            'x_realtime': float(rep['x_realtime']),
            'wait_seconds': float(rep.get('wait_seconds', 'nan')),
            'deadline_misses': g['deadline_misses'], 'cpu_share': g.get('cpu_share', {}),
            'strides': len(g['strides'])}


def run(quick=False, repeat=1, realtime_check=False, duration=None):
    """The rows; ``duration``: closed-loop sim seconds of each run (default 10, quick 3)."""
    d, warmup = (3.0, 1.0) if quick else (10.0, 2.0)
    duration = d if duration is None else float(duration)
    best = {}
    ref = None
    same = {}
    for _ in range(max(1, repeat)):
        for label, extra in LAYOUTS:
            g = _run(extra, 'lockstep', duration, warmup)
            row = lockstep_row(label, g)
            s = strides_of(g)
            ref = s if ref is None else ref
            same[label] = same.get(label, True) and s == ref and len(s) > 0
            if label not in best or row['steps_per_second'] > best[label]['steps_per_second']:
                best[label] = row
    rows = [best[label] for label, _ in LAYOUTS]
    base = rows[0]['steps_per_second']
    for r in rows:
        r['ratio_to_before'] = r['steps_per_second'] / base
        r['same_strides'] = same[r['layout']]
    out = {'sim_seconds': duration + warmup, 'rows': rows,
           'offline': closed_loop.offline(duration, warmup)}
    for r in rows:
        r['ratio_to_offline_compiled'] = r['x_realtime'] / out['offline']['compiled_x_realtime']
    if realtime_check:
        rt_dur = 3.0 if quick else 15.0
        out['realtime'] = []
        # the baseline against the defaults (the 'separate' row), not the next row
        for label, extra in (LAYOUTS[0], ('separate', dict(LAYOUTS)['separate'])):
            g = _run(extra, 'realtime', rt_dur, 1.0)
            out['realtime'].append({'layout': label, 'sim_seconds': rt_dur + 1.0,
                                    'deadline_misses': g['deadline_misses'],
                                    'round_trip_p99_ms': g['latency_ms']['round_trip_p99'],
                                    'round_trip_p50_ms': g['latency_ms']['round_trip_p50'],
                                    'cpu_share': g.get('cpu_share', {})})
    return out


def print_table(res):
    print('Lockstep node graph, paper default (K_h = 10, g_p = 19, h = 1 ms, tau_c = 50 ms), '
          '%g s simulated per run (warm start included); Fast DDS on localhost'
          % res['sim_seconds'])
    rows = [[r['layout'], '%.0f' % r['steps_per_second'], '%.2f' % r['x_realtime'],
             '%.2fx' % r['ratio_to_before'], '%.3f' % r['ratio_to_offline_compiled'],
             '%.0f' % r['cpu_us_per_step'], '%.0f' % r['walker_process_cpu_us_per_step'],
             '%d' % r['deadline_misses'], 'yes' if r['same_strides'] else 'NO',
             cpu_share_text(r['cpu_share'])] for r in res['rows']]
    off = res['offline']
    rows += [['offline sampled loop, compiled', '%.0f' % off['compiled_steps_per_second'],
              '%.2f' % off['compiled_x_realtime']],
             ['offline, per period in Python', '%.0f' % off['python_steps_per_second'],
              '%.2f' % off['python_x_realtime']]]
    print_rows(COLUMNS, rows)
    print('  (same: the strides equal the first run\'s to the bit; vs offline: x realtime over '
          'the compiled offline loop\'s; CPU us/st: CPU time of all the graph\'s processes per '
          'control period, from the first stride to the processes\' end, so it counts the '
          'final flush too and is low for short runs; walker us: CPU time of walker_sim\'s '
          'process over its loop per period, for composed the whole graph\'s)')
    for r in res.get('realtime', []):
        print('  realtime %g s, %s: deadline misses %d, round trip p50/p99 %s/%s ms' % (
            r['sim_seconds'], r['layout'], r['deadline_misses'],
            *('n/a' if x is None else '%.2f' % x
              for x in (r['round_trip_p50_ms'], r['round_trip_p99_ms']))))


def main(args):
    duration = getattr(args, 'duration', None)
    if duration is not None and not duration > 0:
        print('cpgwalk bench --lockstep: --duration must be > 0 s (closed-loop seconds of '
              'each run), got %r' % duration, file=sys.stderr)
        return 2
    res = run(quick=getattr(args, 'quick', False), repeat=getattr(args, 'repeat', 1),
              realtime_check=getattr(args, 'realtime_check', False), duration=duration)
    emit(res, args, print_table)
    return 0
