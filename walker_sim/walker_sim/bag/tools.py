"""`cpgwalk bag info|export|plot|metrics`: inspect a recorded run without ROS.

Thin functions over :class:`walker_sim.bag.reader.BagReader`; the metrics are recomputed
with the same pure functions as the monitor (``core.gait_metrics``). A bad bag, or one
without the topic a command reads, raises :class:`BagError` (`cpgwalk` exit code 2); a
bag that holds no complete stride raises :class:`NoStride` or, for ``metrics``, returns
exit code 1 with the reason (no gait found).
"""

import csv
import json
import math
import sys
import time
from typing import List, Optional

import numpy as np

from cpgwalk_common.stamps import split_ns, stamp_ns, stamp_seconds
from walker_sim.bag.reader import BagReader, flatten
from walker_sim.bag.writer import BagError
from walker_sim.core.gait_metrics import Crossing, StrideTracker
from walker_sim.core.walker_params import WalkerParams
from walker_sim.json_util import json_safe as _json_safe

#: the walker's mass 2 m_f + m_h for E_m (Eq. 3) when not given: the WalkerParams default
DEFAULT_TOTAL_MASS = WalkerParams().total_mass



class NoStride(Exception):
    """The bag holds no complete stride to report (a result: no gait found)."""


def _topics_text(topics) -> str:
    return ', '.join(sorted(topics)) or 'none'


def _require_topic(reader, topic, path, what):
    """BagError unless metadata.yaml lists the topic (checked before reading the files;
    a bag without metadata.yaml is checked after the read)."""
    listed = reader.listed_topics()
    if listed is not None and topic not in listed:
        raise BagError('%s has no topic %s, which %s; its topics: %s'
                       % (path, topic, what, _topics_text(listed)))


METRIC_KEYS = (('S', 'stride_length'), ('T', 'stride_period'), ('v', 'speed'),
               ('W', 'work'), ('E_exp', 'energy_expenditure'), ('eta', 'efficiency'),
               ('E_m', 'cost_per_distance'))


def _stamp(m) -> float:
    return stamp_seconds(m.header.stamp)


def _feedback_delay(reader):
    """tau_c [s] as the CPG nodes ran it: (step - feedback_step) h of a recorded command
    (h from its stamp), or None when the bag has no command made from a sample."""
    for topic in ('/cpg_right/command', '/cpg_left/command'):
        for _, _, _, m in reader.messages([topic]):
            if m.step > 0 and (m.sample_received.sec or m.sample_received.nanosec):
                return (m.step - m.feedback_step) * stamp_ns(m.header.stamp) / m.step * 1e-9
    return None


def _warn(reader):
    if reader.warning:
        print('cpgwalk: warning: %s' % reader.warning, file=sys.stderr)


def info(path, as_json=False, scan=False) -> int:
    r = BagReader(path)
    d = r.info(scan=scan)
    _warn(r)
    if as_json:
        print(json.dumps(_json_safe(d), default=lambda o: None))
        return 0

    def when(ns):
        if ns is None:
            return '-'
        sec, nsec = split_ns(ns)
        return '%s.%09d (%d ns)' % (time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(sec)),
                                    nsec, ns)
    print('Files:             %s' % ', '.join(d['files']))
    print('Bag size:          %.1f KiB' % (d['file_bytes'] / 1024.0))
    print('Storage id:        mcap')
    print('Duration:          %.3f s' % d['duration'])
    print('Start:             %s' % when(d['start_ns']))
    print('End:               %s' % when(d['end_ns']))
    print('Messages:          %d%s' % (d['message_count'],
                                       '  (truncated file)' if d['truncated'] else ''))
    print('Read from:         %s' % ('the MCAP summary' if d['source'] == 'summary' else
                                     'a scan of every record'))
    print('Topic information:')
    w = max([len(t['name']) for t in d['topics']] + [5])
    for t in d['topics']:
        size = '-' if t['bytes'] is None else '%.1f KiB' % (t['bytes'] / 1024.0)
        print('  %-*s  %-36s  count %8d  rate %9.2f Hz  size %14s'
              % (w, t['name'], t['type'], t['count'], t['rate'], size))
    return 0


EXPORT_FORMATS = ('csv', 'parquet')


def export(path, topic, out=None, fmt='csv', per_message=False) -> int:
    """One topic's messages as a table: a column per field (flattened as
    ``header.stamp.sec``, ``position[0]``), after ``log_time_ns`` and ``publish_time_ns``;
    CSV (to ``out`` or stdout) or Parquet (to ``out``). Decoded in bulk where the topic
    has a fixed layout; ``per_message`` decodes each message into an object instead (the
    older path; the same table)."""
    if fmt not in EXPORT_FORMATS:
        raise BagError('--format %r; allowed: %s' % (fmt, ', '.join(EXPORT_FORMATS)))
    if fmt == 'parquet' and not out:
        raise BagError('--format parquet needs --out FILE (Parquet is not written to '
                       'stdout)')
    r = BagReader(path)
    _require_topic(r, topic, path, 'the export was asked for')
    if per_message:
        names, cols, n = _table_per_message(r, topic)
    else:
        from walker_sim.bag.bulk import BulkReader
        b = BulkReader(r.files)
        tab = b.read([topic]).get(topic)
        r.topics, r.damage = b.topics, b.damage
        if tab is None:
            names, cols, n = [], {}, 0
        else:
            names = ['log_time_ns', 'publish_time_ns'] + list(tab.columns)
            cols = dict(tab.columns, log_time_ns=tab.log_time, publish_time_ns=tab.publish_time)
            n = len(tab)
    _warn(r)
    if topic not in r.topics:
        raise BagError('%s has no topic %s, which the export was asked for; its topics: %s'
                       % (path, topic, _topics_text(r.topics)))
    if not n:
        raise BagError('%s has the topic %s but no message on it%s: nothing to export'
                       % (path, topic, ' that could be read' if r.truncated else ''))
    if fmt == 'parquet':
        _write_parquet(out, names, cols)
    else:
        _write_csv(out, names, cols)
    if out:
        print('%d messages of %s written to %s (%d columns)' % (n, topic, out, len(names)),
              file=sys.stderr)
    return 0


def _table_per_message(r, topic):
    rows: List[dict] = []
    for _, log_ns, pub_ns, m in r.messages([topic]):
        row = {'log_time_ns': log_ns, 'publish_time_ns': pub_ns}
        row.update(flatten(m))
        rows.append(row)
    names = []
    seen = set()
    for row in rows:
        for k in row:
            if k not in seen:
                seen.add(k)
                names.append(k)
    return names, {k: [row.get(k) for row in rows] for k in names}, len(rows)


def _python_values(col) -> list:
    return col.tolist() if hasattr(col, 'tolist') else list(col)


def _write_csv(out, names, cols):
    fh = open(out, 'w', newline='') if out else sys.stdout
    try:
        w = csv.writer(fh)
        w.writerow(names)
        w.writerows(zip(*[_python_values(cols[k]) for k in names]))
    finally:
        if out:
            fh.close()


def _write_parquet(out, names, cols):
    import pyarrow as pa
    import pyarrow.parquet as pq
    arrays = []
    for k in names:
        col = cols[k]
        if isinstance(col, np.ndarray) and col.dtype != object:
            arrays.append(pa.array(col))
            continue
        vals = _python_values(col)
        try:
            arrays.append(pa.array(vals))
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            # mixed types in one column (a per-message topic): as text
            arrays.append(pa.array([None if v is None else str(v) for v in vals]))
    pq.write_table(pa.Table.from_arrays(arrays, names=names), out)


#: the /walker/state fields the sampled estimate reads
STATE_FIELDS = ('header.stamp.sec', 'header.stamp.nanosec', 'theta_right', 'theta_left',
                'x_hip', 'hip_work_right', 'hip_work_left', 'energy_right', 'energy_left',
                'loop_closed')
CROSSING_FIELDS = ('time', 'direction', 'loop_closed', 'x_hip', 'work_right', 'work_left',
                   'energy_right', 'energy_left')


def recompute(path, total_mass=DEFAULT_TOTAL_MASS, per_message=False) -> dict:
    """Stride metrics from the bag: exact (from /gait/crossings, as the monitor) and
    sampled (crossings interpolated between /walker/state samples), and the recorded
    /gait/metrics, compared stride by stride.

    The topics are decoded in bulk (:mod:`walker_sim.bag.bulk`); ``per_message`` takes
    the older path that decodes every message into an object (the same numbers, ten
    times slower; kept for the benchmark and the test that compares the two)."""
    if per_message:
        return _recompute_per_message(path, total_mass)
    from walker_sim.bag.bulk import BulkReader
    r = BagReader(path)
    b = BulkReader(r.files)
    fields = {'/walker/state': STATE_FIELDS, '/gait/crossings': CROSSING_FIELDS,
              '/gait/metrics': [f for _, f in METRIC_KEYS] + ['stride_index', 't_end']}
    tabs = b.read(['/gait/crossings', '/gait/metrics', '/walker/state'], fields)
    r.topics, r.damage = b.topics, b.damage
    exact = StrideTracker(total_mass)
    restarts, done = 0, []
    cr = tabs.get('/gait/crossings')
    if cr is not None:
        for (t, direction, closed, x, wr, wl, er, el) in cr.rows(CROSSING_FIELDS):
            if not closed:
                continue
            last = exact.last_crossing_time
            if last is not None and t <= last:
                restarts += 1                  # sim time went back: a new run
                done += exact.strides
                exact = StrideTracker(total_mass)
            exact.add(Crossing(t, int(direction), x, wr, wl, er, el))
    recorded = []
    gm = tabs.get('/gait/metrics')
    if gm is not None:
        names = [f for _, f in METRIC_KEYS]
        for row in gm.rows(names + ['stride_index', 't_end']):
            recorded.append({k: v for (k, _), v in zip(METRIC_KEYS, row)}
                            | {'index': row[-2], 't_end': row[-1]})
    sampled = StrideTracker(total_mass)
    ws = tabs.get('/walker/state')
    if ws is not None and len(ws):
        _sampled_crossings(ws, sampled)
    return _compare(path, r, done + exact.strides, sampled.strides, recorded, restarts)


def _sampled_crossings(ws, sampled):
    """The crossings interpolated between /walker/state samples (as the per-message path
    does, sample by sample): found with numpy, interpolated in Python floats."""
    c = ws.columns
    sec = c['header.stamp.sec'].astype(np.int64)
    nsec = c['header.stamp.nanosec'].astype(np.int64)
    ns = sec * 1_000_000_000 + nsec
    d = c['theta_right'] - c['theta_left']
    closed = c['loop_closed'].astype(bool)
    n = len(ns)
    start = 0
    back = np.nonzero(ns[1:] <= ns[:-1])[0]
    if len(back):
        start = int(back[-1]) + 1              # the last run: sampled strides start over
    i = np.arange(start + 1, n)
    cross = closed[i] & ((d[i - 1] < 0.0) != (d[i] < 0.0))
    keys = ('x_hip', 'hip_work_right', 'hip_work_left', 'energy_right', 'energy_left')
    for k in i[cross].tolist():
        prev = [stamp_seconds_of(sec[k - 1], nsec[k - 1]), float(d[k - 1])] + \
            [float(c[key][k - 1]) for key in keys]
        cur = [stamp_seconds_of(sec[k], nsec[k]), float(d[k])] + \
            [float(c[key][k]) for key in keys]
        a = prev[1] / (prev[1] - cur[1])
        vals = [p + a * (q - p) for p, q in zip(prev, cur)]
        sampled.add(Crossing(vals[0], 1 if cur[1] >= 0.0 else -1, *vals[2:7]))


def stamp_seconds_of(sec, nsec) -> float:
    """builtin_interfaces/Time (sec, nanosec) as float seconds, as ``stamp_seconds``."""
    return int(sec) + 1e-9 * int(nsec)


def _recompute_per_message(path, total_mass) -> dict:
    r = BagReader(path)
    exact, sampled = StrideTracker(total_mass), StrideTracker(total_mass)
    recorded = []
    prev = None
    restarts, done = 0, []
    for topic, _, _, m in r.messages(['/gait/crossings', '/gait/metrics', '/walker/state']):
        if topic == '/gait/crossings':
            if m.loop_closed:
                last = exact.last_crossing_time
                if last is not None and m.time <= last:
                    # sim time went back (a new run in the same bag): start over
                    restarts += 1
                    done += exact.strides
                    exact = StrideTracker(total_mass)
                exact.add(Crossing(m.time, int(m.direction), m.x_hip, m.work_right,
                                   m.work_left, m.energy_right, m.energy_left))
        elif topic == '/gait/metrics':
            recorded.append({k: getattr(m, f) for k, f in METRIC_KEYS}
                            | {'index': m.stride_index, 't_end': m.t_end})
        else:
            cur = (_stamp(m), m.theta_right - m.theta_left, m.x_hip, m.hip_work_right,
                   m.hip_work_left, m.energy_right, m.energy_left, m.loop_closed)
            # the sample at the end of a period carries the loop state of that period
            if prev is not None and cur[0] <= prev[0]:
                sampled = StrideTracker(total_mass)      # a new run: start over
                prev = None
            if prev is not None and cur[7] and (prev[1] < 0.0) != (cur[1] < 0.0):
                a = prev[1] / (prev[1] - cur[1])
                vals = [p + a * (c - p) for p, c in zip(prev[:7], cur[:7])]
                sampled.add(Crossing(vals[0], 1 if cur[1] >= 0.0 else -1, *vals[2:7]))
            prev = cur
    return _compare(path, r, done + exact.strides, sampled.strides, recorded, restarts)


def _compare(path, r, exact_strides, sampled_strides, recorded, restarts) -> dict:
    _warn(r)
    ex = [dict(s.as_dict()) for s in exact_strides]
    sa = [dict(s.as_dict()) for s in sampled_strides]

    def worst(a, b):
        # strides paired by their end time (a recorder that attached late has the latched
        # crossings of only the last strides, and samples only from when it attached)
        by_end = {round(y['t_end'], 6): y for y in b}
        vals = []
        for x in a:
            y = by_end.get(round(x['t_end'], 6))
            if y is None:
                continue
            vals += [abs(x[k] - y[k]) / max(abs(y[k]), 1e-300) for k, _ in METRIC_KEYS
                     if math.isfinite(x[k]) and math.isfinite(y[k])]
        return max(vals) if vals else None
    return {'bag': path, 'strides_recorded': len(recorded), 'strides_recomputed': len(ex),
            'max_rel_diff_recorded_vs_recomputed': worst(ex, recorded),
            'strides_sampled': len(sa),
            'max_rel_diff_sampled_vs_exact': worst(sa, ex),
            'recomputed': ex, 'recorded': recorded, 'truncated': r.truncated,
            'restarts': restarts, 'reason': _no_stride_reason(r, path, len(ex))}


def _no_stride_reason(reader, path, n_strides) -> str:
    """Why the bag gives no stride ('' when it gives some)."""
    if n_strides:
        return ''
    ti = reader.topics.get('/gait/crossings')
    if ti is None:
        return ('%s has no /gait/crossings, the exact crossings a stride is computed from '
                '(its topics: %s)' % (path, _topics_text(reader.topics)))
    return ('no complete stride in %s: its %d message(s) on /gait/crossings hold fewer than '
            'two upward crossings after the loop closed' % (path, ti.count))


def metrics(path, as_json=False, total_mass=DEFAULT_TOTAL_MASS, per_message=False) -> int:
    """Print the recomputed strides; exit code 1 (no gait found) when there is none."""
    d = recompute(path, total_mass, per_message)
    code = 1 if d['reason'] else 0
    if as_json:
        print(json.dumps(_json_safe(d), default=lambda o: None))
        return code
    print('%d strides recomputed from /gait/crossings, %d recorded on /gait/metrics'
          % (d['strides_recomputed'], d['strides_recorded']))
    if d['reason']:
        print('no gait: %s' % d['reason'])
        return code
    for st in d['recomputed']:
        print('stride %3d  t=%8.3f s  T=%.5f s  S=%.5f m  v=%.5f m/s  eta=%7.3f %%  '
              'E_m=%.5f J/(kg m)' % (st['index'], st['t_end'], st['T'], st['S'], st['v'],
                                     st['eta'], st['E_m']))
    diff = d['max_rel_diff_recorded_vs_recomputed']
    print('largest relative difference, recomputed vs recorded: %s'
          % ('n/a' if diff is None else '%.3g' % diff))
    sd = d['max_rel_diff_sampled_vs_exact']
    print('from the 1/h samples of /walker/state instead of the exact crossings: %d '
          'strides, largest relative difference %s (the sampling error)'
          % (d['strides_sampled'], 'n/a' if sd is None else '%.3g' % sd))
    return code


#: parameters named in the plot's title: (node, parameter, label, unit, scale)
TITLE_PARAMS = (('walker_sim', 'hip_stiffness', 'K_h', 'N m/rad', 1.0),
                ('walker_sim', 'slope', 'slope', 'rad', 1.0),
                ('cpg', 'g_p', 'g_p', '', 1.0), ('cpg', 'u0', 'u0', '', 1.0),
                ('walker_sim', 'control_period', 'h', 'ms', 1e3),
                ('walker_sim', 'mode', 'mode', '', None))


def _parameter_value(v):
    """A rcl_interfaces/ParameterValue as Python (None for arrays and unset)."""
    return {1: lambda: bool(v.bool_value), 2: lambda: int(v.integer_value),
            3: lambda: float(v.double_value), 4: lambda: str(v.string_value)}.get(
                int(v.type), lambda: None)()


class _Params:
    """Parameter values as /parameter_events carried them (declared or changed), in
    order, per (node, name): what a recorder that listened saw, perhaps not all."""

    def __init__(self):
        self.values = {}

    def add(self, m):
        node = m.node.lstrip('/')
        for p in list(m.new_parameters) + list(m.changed_parameters):
            val = _parameter_value(p.value)
            seq = self.values.setdefault((node, p.name), [])
            if val is not None and (not seq or seq[-1] != val):
                seq.append(val)

    def text(self, node, name, unit, scale) -> Optional[str]:
        nodes = ('cpg_right', 'cpg_left') if node == 'cpg' else (node,)
        seqs = [self.values[(n, name)] for n in nodes if self.values.get((n, name))]
        if not seqs:
            return None
        fmt = (lambda x: '%g' % (x * scale)) if scale else str
        parts = [' -> '.join(fmt(x) for x in seq) for seq in seqs]
        if len(set(parts)) == 1:
            out = parts[0]
        else:
            out = ' (right), '.join(parts) + ' (left)'
        return out + (' ' + unit if unit else '')


def _leg_columns(m):
    """(right, left) indices into a JointState's arrays, by joint name."""
    names = list(m.name)
    try:
        return names.index('right_hip'), names.index('left_hip')
    except ValueError:
        raise BagError('/joint_states names %s; expected right_hip and left_hip' % names)


def _read_for_plot(r, path):
    """One pass: /joint_states samples, the strides from /gait/crossings (the last run
    when sim time restarts in the bag), /gait/metrics latencies, parameters."""
    js, tracker, latency, params = [], StrideTracker(DEFAULT_TOTAL_MASS), {}, _Params()
    runs = 1
    cols = None
    topics = ['/joint_states', '/gait/crossings', '/gait/metrics', '/parameter_events']
    for topic, _, _, m in r.messages(topics):
        if topic == '/joint_states':
            t = _stamp(m)
            if js and t <= js[-1][0]:
                js = []             # sim time went back: a new run; keep the last one
            cols = cols or _leg_columns(m)
            js.append((t, m.position[cols[0]], m.position[cols[1]], m.velocity[cols[0]],
                       m.velocity[cols[1]], m.effort[cols[0]], m.effort[cols[1]]))
        elif topic == '/gait/crossings':
            if not m.loop_closed:
                continue
            last = tracker.last_crossing_time
            if last is not None and m.time <= last:
                tracker = StrideTracker(DEFAULT_TOTAL_MASS)
                runs += 1
            tracker.add(Crossing(m.time, int(m.direction), m.x_hip, m.work_right,
                                 m.work_left, m.energy_right, m.energy_left))
        elif topic == '/gait/metrics':
            latency[round(m.t_end, 6)] = {
                'state_p50': m.latency_state_p50, 'state_p99': m.latency_state_p99,
                'command_p50': m.latency_command_p50, 'command_p99': m.latency_command_p99,
                'round_trip_p99': m.round_trip_p99}
        else:
            params.add(m)
    if not js:
        if '/joint_states' in r.topics:
            raise BagError('%s has no readable message on /joint_states: nothing to plot'
                           % path)
        raise BagError('%s has no topic /joint_states, which the plot draws; its topics: %s'
                       % (path, _topics_text(r.topics)))
    return np.asarray(js), tracker.strides, latency, params, runs


def _choose_stride(strides, t, want, path, reason):
    """The stride to draw: index ``want``, or the last one the samples cover."""
    h = float(np.median(np.diff(t))) if len(t) > 1 else 0.0

    def covered(s):
        return t[0] <= s.t_start + h and t[-1] >= s.t_end - h
    if not strides:
        raise NoStride(reason)
    if want is None:
        ok = [s for s in strides if covered(s)]
        if not ok:
            raise NoStride('no stride in %s has /joint_states samples: the strides span '
                           't = %.3f to %.3f s, the samples t = %.3f to %.3f s'
                           % (path, strides[0].t_start, strides[-1].t_end, t[0], t[-1]))
        return ok[-1]
    by_index = {s.index: s for s in strides}
    s = by_index.get(want)
    if s is None:
        raise BagError('--stride %d: %s has strides %d to %d' % (
            want, path, strides[0].index, strides[-1].index))
    if not covered(s):
        raise BagError('--stride %d (t = %.3f to %.3f s) has no /joint_states samples in %s '
                       '(they cover t = %.3f to %.3f s)' % (want, s.t_start, s.t_end, path,
                                                             t[0], t[-1]))
    return s


def plot(path, out, stride=None) -> int:
    """Fig. 6 of one stride (default: the last complete one), the strides and latencies."""
    from walker_sim.plots import plot_stride_and_metrics
    r = BagReader(path)
    _require_topic(r, '/joint_states', path, 'the plot draws')
    js, strides, latency, params, runs = _read_for_plot(r, path)
    _warn(r)
    warning, truncated = r.warning, r.truncated
    t = js[:, 0]
    chosen = _choose_stride(strides, t, stride, path, _no_stride_reason(r, path, 0))
    keep = (t >= chosen.t_start) & (t <= chosen.t_end)
    cycle = {'t': t[keep] - chosen.t_start}
    for i, key in enumerate(('theta_r', 'theta_l', 'omega_r', 'omega_l', 'M_r', 'M_l')):
        cycle[key] = js[keep, i + 1]
    lat = [(s.t_end, latency[round(s.t_end, 6)]) for s in strides
           if round(s.t_end, 6) in latency]
    tau_c = _feedback_delay(r) if lat else None
    known = [(label, params.text(node, name, unit, scale))
             for node, name, label, unit, scale in TITLE_PARAMS]
    text = ', '.join('%s %s' % (label, v) for label, v in known if v is not None)
    missing = [label for label, v in known if v is None]
    title = ('bag %s: stride %d of %d to %d (t = %.3f to %.3f s)%s%s\n'
             'parameters on /parameter_events: %s%s%s'
             % (path, chosen.index, strides[0].index, strides[-1].index, chosen.t_start,
                chosen.t_end, '; the last of %d runs in the bag' % runs if runs > 1 else '',
                '; TRUNCATED: %s' % warning if truncated else '',
                text or 'none recorded', '; not recorded: %s' % ', '.join(missing)
                if missing else '', '; tau_c %g ms (from the commands)' % (1e3 * tau_c)
                if tau_c else ''))
    mode = (params.values.get(('walker_sim', 'mode')) or [None])[-1]
    note = ('lockstep: the walker runs ahead and drains commands in batches, so these '
            'include queueing; realtime mode measures transport' if mode == 'lockstep'
            else '')
    plot_stride_and_metrics(out, cycle, strides, title,
                            cycle_label='stride %d' % chosen.index, hold='pre',
                            latencies=lat, tau_c=tau_c, latency_note=note,
                            against='time', mark=chosen.t_end)
    print('plot of stride %d written to %s' % (chosen.index, out))
    return 0
