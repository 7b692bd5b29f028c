"""What a `cpgwalk run` reports (no ROS): the ``--json`` object and the text summary,
from the outcome, the strides and diagnostics the watcher collected, the recorder's counts
and the children's CPU time.

The outcome (``supervisor.Outcome``) and the watcher are read by their attributes only:
``code``, ``walks``, ``reason``, ``wall_seconds``, ``cpu_mark``, ``cpu_mark_time``,
``cpu_end_time``, ``outages``, ``lifecycle``; ``strides``, ``diagnostics``, ``sim_report``,
and (when it has them) ``disturbances`` and ``recovery``.
"""

import json
import math
from typing import List, Optional

from cpgwalk_common import exit_codes
from walker_sim.cli.run import deploy
from walker_sim.cli.run.plan import Plan


def metrics_dict(m) -> dict:
    """A ``cpg_msgs/GaitMetrics`` message as the dict of one stride in the result."""
    return {'index': m.stride_index, 't_start': m.t_start, 't_end': m.t_end,
            'T': m.stride_period, 'S': m.stride_length, 'v': m.speed,
            'f': m.stride_frequency, 'W_r': m.work_right, 'W_l': m.work_left, 'W': m.work,
            'E_r': m.energy_right, 'E_l': m.energy_left, 'E_exp': m.energy_expenditure,
            'eta': m.efficiency, 'E_m': m.cost_per_distance,
            'latency_state_p50': m.latency_state_p50,
            'latency_state_p99': m.latency_state_p99,
            'latency_command_p50': m.latency_command_p50,
            'latency_command_p99': m.latency_command_p99,
            'round_trip_p50': m.round_trip_p50, 'round_trip_p99': m.round_trip_p99,
            'slack_min': m.slack_min, 'deadline_misses': m.deadline_misses,
            'converged': m.converged}


def disturbance_dict(m) -> dict:
    """A ``cpg_msgs/Disturbance`` (one that walker_sim applied) as a dict of the result's
    ``disturbances``."""
    return {'kind': m.kind, 'stride': int(m.stride), 'period': int(m.period),
            'time': float(m.time), 'magnitude': float(m.magnitude),
            'duration': float(m.duration), 'floor_right': float(m.floor_right),
            'floor_left': float(m.floor_left)}


#: the monitor's ``monitor/recovery`` key-values and their types (``time``: monitors
#: before it have none)
_RECOVERY_KEYS = (('kind', str), ('magnitude', float), ('stride', int), ('time', float),
                  ('outcome', str), ('strides', int), ('extra_energy', float),
                  ('extra_cost', float))


def recovery_dict(kv: dict) -> dict:
    """The key-values of a ``monitor/recovery`` status (strings) as a dict of the
    result's ``recovery``: each key with its type, None where it is missing or not a
    number."""
    out = {}
    for key, kind in _RECOVERY_KEYS:
        try:
            out[key] = kind(kv[key])
        except (KeyError, ValueError):
            out[key] = None
    return out


#: what the latency figures of a run are, in each mode (``--json``: ``latency_meaning``)
LATENCY_MEANING = {
    'lockstep': 'wall-clock queueing: the walker runs ahead of wall time and the messages '
                'wait in the readers\' queues; not the model\'s delay, which lockstep keeps '
                'exact in sim time (tau_c samples)',
    'realtime': 'transport latency on the wall clock, against the deadline: a round trip '
                'longer than tau_c (negative slack) is a deadline miss',
}


def stride_line(d: dict, mode: str = 'lockstep') -> str:
    """The line printed for each stride (under 100 columns; the units are in
    :func:`start_lines`). In realtime it ends with the stride's round trip p99 and its
    deadline misses; in lockstep the transport figures are queueing (LATENCY_MEANING),
    so only held commands are shown, when there were any."""
    def fin(x):
        return x if math.isfinite(x) else float('nan')

    def ms(x):
        return 'n/a' if not math.isfinite(x) else '%.2f' % (1e3 * x)
    line = ('stride %3d t=%8.3f s T=%.5f S=%.5f v=%.5f eta=%6.2f E_m=%.5f'
            % (d['index'], d['t_end'], d['T'], d['S'], d['v'], fin(d['eta']), d['E_m']))
    if mode == 'realtime':
        line += ' trip %s misses %d' % (ms(d['round_trip_p99']), d['deadline_misses'])
    elif d['deadline_misses']:
        line += ' held %d NOT the model' % d['deadline_misses']
    return line


def start_lines(plan: Plan, warmup: Optional[float]) -> List[str]:
    """What the run says once the graph is connected: where the strides begin, what the
    stride lines hold, and with --foxglove the address to open."""
    warm = '%g s of sim time, open loop' % warmup if warmup else 'open loop'
    lines = ['walking: the strides come one stride after the warm start (%s),' % warm,
             '  a line each: end time t, T [s], S [m], v [m/s], eta [%], E_m [J/(kg m)]']
    if plan.mode == 'realtime':
        lines.append('  then trip [ms], the round trip sample->CPG->walker (p99 of the '
                     'stride), and its misses')
        lines.append('  (a miss: a command held over a period, so that stride is NOT the '
                     'model)')
    else:
        lines.append('  (lockstep computes the delayed model exactly; "held N": commands '
                     'held, NOT the model)')
    if plan.foxglove is not None:
        from walker_sim.node_options import FoxgloveOptions
        lines += ['live view: open ws://%s:%d in Foxglove (the app, or app.foxglove.dev in a'
                  % (FoxgloveOptions().host, plan.foxglove),
                  '  browser: Open connection, Foxglove WebSocket); layout: '
                  'config/foxglove_layout.json']
    return lines


def summarize(strides: List[dict], last_n: int = 5) -> dict:
    def finite(xs):
        return [x for x in xs if x is not None and math.isfinite(x)]
    out = {}
    tail = strides[-last_n:]
    for key in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m'):
        vals = finite([s[key] for s in tail])
        out[key] = sum(vals) / len(vals) if vals else None
    lat = {}
    for way, key in (('state', 'latency_state'), ('command', 'latency_command'),
                     ('round_trip', 'round_trip')):
        p50 = finite([s['%s_p50' % key] for s in strides])
        p99 = finite([s['%s_p99' % key] for s in strides])
        lat['%s_p50' % way] = 1e3 * sorted(p50)[len(p50) // 2] if p50 else None
        lat['%s_p99' % way] = 1e3 * max(p99) if p99 else None
    out['latency_ms'] = lat
    slack = finite([s['slack_min'] for s in strides])
    out['slack_min_ms'] = 1e3 * min(slack) if slack else None
    out['deadline_misses'] = int(sum(s['deadline_misses'] for s in strides))
    return out


def read_recorder_report(path: str) -> dict:
    """The recorder's result file (written on shutdown); {} if there is none."""
    try:
        with open(path) as fh:
            rep = json.load(fh)
    except (OSError, ValueError):
        return {}
    return rep if isinstance(rep, dict) else {}


def recording_report(report: dict, record: str, sim_report: dict, lifecycle=(),
                     strides: Optional[int] = None) -> dict:
    """The recorder's per-topic counts (its result file) against what the graph is known
    to have published: the samples and commands (walker_sim's final report), the
    lifecycle transition events (two per transition ``cpgwalk run`` made: the node passes
    through the transition's own state), the strides the run saw on ``/gait/metrics``.
    ``dropped`` is None when the counts are unknown."""
    counts = report.get('message_counts') or {}
    expected = {}
    if 'periods' in sim_report:
        samples = int(sim_report['periods']) + 1
        for topic in ('/joint_states', '/walker/state', '/clock'):
            expected[topic] = samples
        if 'lookahead' in sim_report:     # N pre-commands, then one per sample
            for leg in ('left', 'right'):
                expected['/cpg_%s/command' % leg] = samples + int(sim_report['lookahead'])
    for step in lifecycle or ():
        if step.get('ok'):
            topic = '/%s/transition_event' % step['node']
            expected[topic] = expected.get(topic, 0) + 2
    if strides:
        expected['/gait/metrics'] = int(strides)
    dropped = (sum(max(0, n - counts.get(t, 0)) for t, n in expected.items())
               if expected and 'message_counts' in report else None)
    return {'bag': record, 'message_counts': counts, 'expected': expected,
            'dropped': dropped}


def cpu_report(outcome, children) -> dict:
    """``cpu_seconds`` per node, and ``cpu_share`` from the first stride to the end."""
    out = {'cpu_seconds': {c.name: c.cpu for c in children}}
    t0, t1 = outcome.cpu_mark_time, outcome.cpu_end_time
    if t0 is not None and t1 is not None and t1 > t0:
        out['cpu_share'] = {c.name: (c.cpu - outcome.cpu_mark.get(c.name, 0.0)) / (t1 - t0)
                            for c in children}
    return out


def priority_report(plan: Plan, outcome, watcher) -> dict:
    """``rt_priority``: the SCHED_FIFO priority each loop node ran at (0: normal
    scheduling, None: not known, the node had ended), ``rt_priority_asked``, and for a node
    that got less than asked the host's reason from its own report
    (``rt_priority_refused``)."""
    asked = plan.rt_priority
    got = dict(getattr(outcome, 'rt_priority', {}) or {})
    refused = {}
    for _, node, kv in getattr(watcher, 'events', []):
        if kv.get('event') == 'realtime_refused' and kv.get('rt_priority', '').startswith(
                'refused'):
            refused[node] = kv['rt_priority'].split(': ', 1)[-1]
    out = {'rt_priority': got, 'rt_priority_asked': asked}
    if refused:
        out['rt_priority_refused'] = refused
    return out


def priority_line(result: dict) -> Optional[str]:
    """The summary's line on the loop's scheduling (realtime mode)."""
    got = result.get('rt_priority') or {}
    if not got:
        return None
    asked = result.get('rt_priority_asked', 0)
    refused = result.get('rt_priority_refused', {})
    parts = []
    for node, prio in got.items():
        text = '%s %s' % (node, 'unknown' if prio is None else
                          ('SCHED_FIFO %d' % prio if prio else 'normal scheduling'))
        if node in refused:
            text += ' (refused: %s)' % refused[node]
        parts.append(text)
    return 'scheduling (asked: %s): %s' % (
        'SCHED_FIFO %d' % asked if asked else 'normal', ', '.join(parts))


def feedback_delay(sim_report: dict, tau_c: Optional[float]) -> dict:
    """ros2_control: the effective feedback delay walker_sim measured (sample stamp to
    the period its command acted in, per hip and closed-loop period) as p50, p99, max and
    min [ms], against tau_c [ms]; None where walker_sim did not say (it ended before)."""
    def ms(key):
        try:
            x = float(sim_report[key])
        except (KeyError, ValueError):
            return None
        return x if math.isfinite(x) else None
    out = {q: ms('feedback_delay_%s_ms' % q) for q in ('p50', 'p99', 'max', 'min')}
    out['tau_c'] = None if tau_c is None else 1e3 * tau_c
    out['periods'] = int(sim_report.get('feedback_delay_periods', 0) or 0)
    return out


def build_result(plan: Plan, outcome, watcher, children=(),
                 recorder: Optional[dict] = None) -> dict:
    """The ``--json`` object of a run.

    :param watcher: what the watcher collected (``strides``, ``diagnostics``,
        ``sim_report``; ``disturbances`` and ``recovery``, empty when it has none).
    :param children: the processes (``processes.Child``: ``name``, ``cpu``).
    :param recorder: the recorder's result file (with --record).
    """
    strides = watcher.strides
    result = {'walks': outcome.walks and outcome.code in (exit_codes.OK, exit_codes.NOT_VALID),
              'reason': outcome.reason, 'domain': plan.domain, 'mode': plan.mode,
              'params': plan.params_file, 'wall_seconds': outcome.wall_seconds,
              'strides': strides, 'diagnostics': watcher.diagnostics[-50:],
              'disturbances': list(getattr(watcher, 'disturbances', ())),
              'recovery': list(getattr(watcher, 'recovery', ()))}
    result.update(summarize(strides))
    result['latency_meaning'] = LATENCY_MEANING.get(plan.mode, '')
    sim_report = watcher.sim_report
    if 'deadline_misses' in sim_report:       # the walker's own count, warm start included
        result['deadline_misses'] = int(sim_report['deadline_misses'])
    result['walker_sim'] = sim_report
    result['valid'] = sim_report.get('valid', 'true') != 'false'
    result['invalid_reason'] = sim_report.get('invalid_reason', '')
    if plan.record:
        result['recording'] = recording_report(recorder or {}, plan.record, sim_report,
                                               outcome.lifecycle, len(strides))
    result.update(cpu_report(outcome, list(children)))
    result.update(priority_report(plan, outcome, watcher))
    if plan.command_interface == 'ros2_control':
        result['command_interface'] = 'ros2_control'
        result['feedback_delay_ms'] = feedback_delay(sim_report, plan.tau_c)
    if plan.respawn:
        result['outages'] = outcome.outages
    if plan.lifecycle:
        result['lifecycle'] = outcome.lifecycle
    return result


def summary_lines(result: dict, outcome, record: Optional[str] = None) -> List[str]:
    """The text printed at the end of a run (without --json)."""
    lines = []
    if 'recording' in result:
        rec = result['recording']
        lines.append('recorded %d messages on %d topics into %s; dropped: %s'
                     % (sum(rec['message_counts'].values()), len(rec['message_counts']),
                        record, rec['dropped'] if rec['dropped'] is not None else 'unknown'))
    strides = result['strides']
    if strides:
        lines += _stride_summary(strides, result.get('mode', 'lockstep'))
    if result.get('mode') == 'realtime' and priority_line(result):
        lines.append(priority_line(result))
    for o in result.get('outages', []):
        lines.append(deploy.Outage(o['node'], o['died_s'], o['returncode'], o['respawned_s'],
                                   o['back_s'], o['resync_period']).line())
    fd = result.get('feedback_delay_ms')
    if fd is not None:
        def num(x):
            return 'n/a' if x is None else '%.3f' % x
        lines.append('ros2_control: effective feedback delay p50/p99/max %s/%s/%s ms '
                     '(tau_c %s ms, %d hip-periods)' % (num(fd['p50']), num(fd['p99']),
                                                       num(fd['max']), num(fd['tau_c']),
                                                       fd['periods']))
    if not outcome.walks:
        lines.append('the walker stopped: %s' % outcome.reason)
    if not result.get('valid', True):
        lines.append('NOT VALID: %s' % result['invalid_reason'])
    if result.get('walks') and strides:
        lines.append('walked %d stride%s, to t = %.3f s of sim time, in %.1f s wall'
                     % (len(strides), 's' if len(strides) > 1 else '', strides[-1]['t_end'],
                        outcome.wall_seconds))
    else:
        lines.append('%d strides in %.1f s wall' % (len(strides), outcome.wall_seconds))
    return lines


def _stride_summary(strides: List[dict], mode: str = 'lockstep') -> List[str]:
    """The gait over the last strides and the latencies (deadline misses: of the strides,
    as they came). In lockstep the latencies are queueing (LATENCY_MEANING) and said so;
    the slack, tau_c less the round trip, means nothing there and is left out."""
    s = summarize(strides)
    lat = s['latency_ms']

    def num(x, fmt='%.2f'):
        return 'n/a' if x is None else fmt % x
    lines = ['summary over the last %d strides: T = %s s, S = %s m, v = %s m/s,'
             % (min(5, len(strides)), num(s['T'], '%.5f'), num(s['S'], '%.5f'),
                num(s['v'], '%.5f')),
             '  eta = %s %%, E_m = %s J/(kg m)' % (num(s['eta'], '%.3f'),
                                                   num(s['E_m'], '%.5f'))]
    transport = ('sample->CPG p50/p99 %s/%s ms, CPG->walker p50/p99 %s/%s ms'
                 % (num(lat['state_p50']), num(lat['state_p99']), num(lat['command_p50']),
                    num(lat['command_p99'])))
    if mode == 'realtime':
        return lines + ['latency %s' % transport,
                        'smallest slack (tau_c - round trip) %s ms, deadline misses %d'
                        % (num(s['slack_min_ms']), s['deadline_misses'])]
    return lines + ['wall-clock queueing, not a delay (lockstep keeps tau_c exact in sim '
                    'time):', '  %s' % transport,
                    'commands held (deadline misses) %d' % s['deadline_misses']]
