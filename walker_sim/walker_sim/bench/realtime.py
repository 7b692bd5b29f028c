"""`cpgwalk bench realtime`: the graph's realtime timing beside the host's own wake-up latency.

One command, two measurements at the same time and the same SCHED_FIFO priority:

* the host: ``cyclictest -m -S -p P -i 1000`` (Debian package rt-tests; a thread on each
  CPU, since the graph runs on all of them) when it is installed,
  else ``bench.wakeup_probe`` (a thread of our own measuring its clock_nanosleep
  overshoot at 1 kHz, an upper bound of the host's figure);
* the graph: ``cpgwalk run --mode realtime --rt-priority P --lock-memory`` for
  ``--duration`` closed-loop seconds at h = 1 ms, walker_sim keeping its per-period timing
  (``timing_file``, ``core.loop_timing``): its loop's wake-up lateness, the round trip
  (sample published -> its command received by the walker), sample -> command (published
  by the CPG: transport to the CPG and its computation) and command -> walker (transport
  back, and the walker's executor taking it in), both legs pooled, and its deadline misses.

Printed side by side: p50, p99, p99.9, max and the iRobot ros2-performance counts (late:
above 20 % of the period; too late: above one period), then the goals (README: "Realtime"):
no deadline miss, round trip p99 <= 1 ms, round trip max within 2 ms of the host's max.
The closed-loop periods count (the warm start is left out), and the host's measurement
runs from the first stride to the end of the run, so both cover the same interval (a
start-up stall, such as the nodes locking their memory, is in neither); the load average
before and after is printed with them, since the machine may be shared.
"""

import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile

import numpy as np

from walker_sim.bench.graph_run import graph_run
from walker_sim.bench.table import Column, emit
from walker_sim.bench.table import lines as table_lines
from walker_sim.core import loop_timing

GOAL_P99 = 1e-3             # [s] round trip p99
GOAL_MAX_OVER_HOST = 2e-3   # [s] round trip max at most the host's max plus this
HIST_US = 20000             # cyclictest histogram range [us]


def _loadavg():
    try:
        with open('/proc/loadavg') as fh:
            return [float(x) for x in fh.read().split()[:3]]
    except (OSError, ValueError):
        return []


class Host:
    """The host's wake-up latency measurement, running beside the graph."""

    def __init__(self, priority: int, duration: float, workdir: str, tool: str = 'auto'):
        self.priority = priority
        self.cyclictest = shutil.which('cyclictest') if tool in ('auto', 'cyclictest') else None
        if tool == 'cyclictest' and not self.cyclictest:
            raise RuntimeError('cyclictest is not installed (Debian package rt-tests)')
        self.hist = os.path.join(workdir, 'cyclictest.hist')
        self.npz = os.path.join(workdir, 'probe.npz')
        self.log = open(os.path.join(workdir, 'host.log'), 'wb')
        if self.cyclictest:
            cmd = [self.cyclictest, '-m', '-S', '-p', str(priority), '-i', '1000', '-q',
                   '-h', str(HIST_US), '--histfile=%s' % self.hist,
                   '-D', '%ds' % int(math.ceil(duration))]
            self.name = 'cyclictest -m -S -p %d -i 1000 (a thread on each CPU)' % priority
        else:
            cmd = [sys.executable, '-m', 'walker_sim.bench.wakeup_probe', '--priority',
                   str(priority), '--duration', repr(float(duration)), '--out', self.npz]
            self.name = 'wakeup_probe (own thread, SCHED_FIFO %d, 1 kHz)' % priority
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)

    def stop(self) -> dict:
        """End the measurement (SIGINT: both write their results) and summarise it."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self.log.close()
        if self.cyclictest:
            return read_cyclictest(self.hist)
        with np.load(self.npz) as z:
            return loop_timing.summary(z['wake'], 1e-3)


def read_cyclictest(path: str) -> dict:
    """The summary of a cyclictest histogram file (-h; 1 us bins; one column per thread,
    pooled: -S runs a thread on each CPU)."""
    counts = np.zeros(HIST_US, dtype=np.int64)
    overflow, maximum = 0, math.nan
    with open(path) as fh:
        for line in fh:
            if line.startswith('# Max Latencies:'):
                maximum = 1e-6 * max(int(x) for x in line.split(':')[1].split())
            elif line.startswith('# Histogram Overflows:'):
                overflow = sum(int(x) for x in line.split(':')[1].split())
            elif line[:1].isdigit():
                us, *n = line.split()
                if int(us) < HIST_US:
                    counts[int(us)] = sum(int(x) for x in n)
    return loop_timing.histogram_summary(counts, 1e-6, overflow, maximum, 1e-3)


def _graph(priority, duration, warmup, timing_file, on_started=None):
    """`cpgwalk run` in realtime with the given priority (0: normal), walker_sim keeping its
    per-period timing in ``timing_file``; (exit code, its --json result). Its output stays
    beside the timing file (``.json``, ``.log``)."""
    extra = ['--set', 'walker_sim.timing_file=%s' % timing_file]
    if priority > 0:
        extra += ['--rt-priority', str(priority), '--lock-memory']
    else:           # the baseline: normal scheduling (realtime mode's default is SCHED_FIFO)
        extra += ['--rt-priority', '0']
    return graph_run('realtime', duration, warmup, extra, on_started=on_started,
                     log_base=os.path.splitext(timing_file)[0], accept=None, timeout=None)


def graph_figures(path: str) -> dict:
    """The graph's timing statistics from walker_sim's timing file (closed-loop periods)."""
    with np.load(path) as z:
        h = float(z['control_period'])
        k0 = max(int(z['closed_from']), 0)
        fresh = z['fresh'][k0:]

        def both(name):
            return np.concatenate([z['%s_right' % name][k0:], z['%s_left' % name][k0:]])
        rt, state, command = both('round_trip'), both('state'), both('command')
        out = {
            'period': h,
            'periods': int(fresh.shape[0]),
            'deadline_misses': int(np.count_nonzero(fresh == 0)),
            'wake': loop_timing.summary(z['wake'][k0:], h),
            'round_trip': loop_timing.summary(rt, h),
            'sample_to_command': loop_timing.summary(rt - command, h),
            'command_to_walker': loop_timing.summary(command, h),
            'sample_to_cpg': loop_timing.summary(state, h),
            'dropped': int(z['dropped']),
        }
    return out


def run(duration=600.0, priority=80, warmup=2.0, tool='auto', baseline=False, keep=None):
    """Both measurements; the result dict (see :func:`table`)."""
    work = keep or tempfile.mkdtemp(prefix='cpgwalk-bench-rt-')
    os.makedirs(work, exist_ok=True)
    res = {'duration': duration, 'priority': priority, 'warmup': warmup, 'cpus': os.cpu_count(),
           'load_before': _loadavg(), 'workdir': work}
    host = []

    def start_host():       # from the first stride: the closed loop's interval
        host.append(Host(priority, duration + 60.0, work, tool))
    timing_file = os.path.join(work, 'timing.npz')
    try:
        code, g = _graph(priority, duration, warmup, timing_file, on_started=start_host)
    finally:
        hs = host[0].stop() if host else None
    res['host_tool'] = host[0].name if host else None
    res['host'] = hs
    res['graph_exit'] = code
    res['graph'] = graph_figures(timing_file)
    res['graph']['walks'] = g.get('walks')
    res['graph']['reason'] = g.get('reason')
    res['graph']['walker_deadline_misses'] = g.get('deadline_misses')
    if baseline:
        base_file = os.path.join(work, 'timing_normal.npz')
        _graph(0, duration, warmup, base_file)
        res['baseline'] = graph_figures(base_file)
    res['load_after'] = _loadavg()
    res['goals'] = goals(res)
    return res


def goals(res) -> dict:
    g, host = res['graph'], res['host'] or {}
    rt = g['round_trip']
    hmax = host.get('max', math.nan)
    return {'no_deadline_miss': g['deadline_misses'] == 0,
            'round_trip_p99_le_1ms': bool(rt['p99'] <= GOAL_P99),
            'round_trip_max_within_2ms_of_host_max': bool(rt['max'] <= hmax
                                                          + GOAL_MAX_OVER_HOST)}


COLUMNS = (Column('[ms]', -30), Column('p50', 9), Column('p99', 9), Column('p99.9', 9),
           Column('max', 9), Column('late', 10), Column('too late', 10), Column('n', 9))


def _stat_row(name, s):
    """A statistics row of the table, or the name and '(not measured)'."""
    if s is None:
        return [name, '(not measured)']

    def ms(x):
        return '%.3f' % (1e3 * x) if x == x else 'n/a'
    return [name, ms(s['p50']), ms(s['p99']), ms(s['p99.9']), ms(s['max']),
            '%d' % s['late'], '%d' % s['too_late'], '%d' % s['n']]


def table(res) -> str:
    """The text of the result ``res`` of :func:`run`: the statistics side by side, the
    deadline misses and the goals."""
    h = res['graph']['period']
    rows = [('host wake-up: %s' % ('cyclictest' if res['host_tool'] and
                                   res['host_tool'].startswith('cyclictest') else 'probe'),
             res['host'])]
    g = res['graph']
    rows += [('walker loop wake-up', g['wake']), ('round trip', g['round_trip']),
             ('sample -> command', g['sample_to_command']),
             ('command -> walker', g['command_to_walker'])]
    if 'baseline' in res:
        rows += [('round trip, normal priority', res['baseline']['round_trip'])]
    lines = ['realtime benchmark: h = %g ms, %g s closed loop, SCHED_FIFO %d, memory locked, '
             '%d CPUs; load average %s before, %s after'
             % (1e3 * h, res['duration'], res['priority'], res['cpus'],
                '/'.join('%.2f' % x for x in res['load_before']),
                '/'.join('%.2f' % x for x in res['load_after'])),
             'host: %s' % res['host_tool']]
    lines += table_lines(COLUMNS, [_stat_row(name, s) for name, s in rows], indent='')
    lines.append('late: above 20 %% of the period (%.3g ms); too late: above one period '
                 '(%.3g ms); the graph\'s latencies pool both legs' % (0.2e3 * h, 1e3 * h))
    lines.append('deadline misses: %d of %d closed-loop leg-periods%s' % (
        g['deadline_misses'], 2 * g['periods'],
        '' if 'baseline' not in res else '; at normal priority: %d'
        % res['baseline']['deadline_misses']))
    gl = res['goals']
    rt = g['round_trip']
    hmax = (res['host'] or {}).get('max', math.nan)
    lines.append('goals: no deadline miss: %s; round trip p99 %.3f ms <= 1 ms: %s; round '
                 'trip max %.3f ms <= host max %.3f ms + 2 ms: %s' % (
                     'yes' if gl['no_deadline_miss'] else 'NO', 1e3 * rt['p99'],
                     'yes' if gl['round_trip_p99_le_1ms'] else 'NO', 1e3 * rt['max'],
                     1e3 * hmax, 'yes' if gl['round_trip_max_within_2ms_of_host_max']
                     else 'NO'))
    return '\n'.join(lines)


def main(args) -> int:
    from cpgwalk_common import exit_codes
    if args.duration is None:
        args.duration = 600.0
    if not (args.duration > 0 and args.warmup >= 0):
        print('cpgwalk: error: --duration %g / --warmup %g: allowed: a positive duration and '
              'a warm start >= 0 [s]' % (args.duration, args.warmup), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    res = run(args.duration, args.rt_priority, args.warmup, args.host_tool, args.baseline,
              args.keep)
    emit(res, args, lambda r: print(table(r)))
    return 0
