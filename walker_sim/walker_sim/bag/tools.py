"""`cpgwalk bag info|export|plot|metrics`: inspect a recorded run without ROS.

Thin functions over :class:`walker_sim.bag.reader.BagReader`; the metrics are recomputed
with the same pure functions as the monitor (``core.gait_metrics``).
"""

import csv
import json
import math
import sys
import time
from typing import List

import numpy as np

from cpg_controller.ros.stamps import split_ns, stamp_ns, stamp_seconds
from walker_sim.bag.reader import BagReader, flatten
from walker_sim.bag.writer import BagError
from walker_sim.core.gait_metrics import Crossing, StrideTracker
from walker_sim.core.walker_params import WalkerParams
from walker_sim.json_util import json_safe as _json_safe

#: the walker's mass 2 m_f + m_h for E_m (Eq. 3) when not given: the WalkerParams default
DEFAULT_TOTAL_MASS = WalkerParams().total_mass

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


def info(path, as_json=False) -> int:
    r = BagReader(path)
    d = r.info()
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
    print('Topic information:')
    w = max([len(t['name']) for t in d['topics']] + [5])
    for t in d['topics']:
        print('  %-*s  %-36s  count %8d  rate %9.2f Hz  size %10.1f KiB'
              % (w, t['name'], t['type'], t['count'], t['rate'], t['bytes'] / 1024.0))
    return 0


def export(path, topic, out=None) -> int:
    r = BagReader(path)
    rows: List[dict] = []
    for t, log_ns, pub_ns, m in r.messages([topic]):
        row = {'log_time_ns': log_ns, 'publish_time_ns': pub_ns}
        row.update(flatten(m))
        rows.append(row)
    _warn(r)
    if not rows:
        known = ', '.join(sorted(r.topics)) or 'none'
        raise BagError('no messages on %s in %s; topics: %s' % (topic, path, known))
    fields = []
    for row in rows:
        for k in row:
            if k not in fields:
                fields.append(k)
    fh = open(out, 'w', newline='') if out else sys.stdout
    try:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction='ignore')
        w.writeheader()
        w.writerows(rows)
    finally:
        if out:
            fh.close()
    if out:
        print('%d messages of %s written to %s (%d columns)' % (len(rows), topic, out,
                                                                 len(fields)),
              file=sys.stderr)
    return 0


def recompute(path, total_mass=DEFAULT_TOTAL_MASS) -> dict:
    """Stride metrics from the bag: exact (from /gait/crossings, as the monitor) and
    sampled (crossings interpolated between /walker/state samples), and the recorded
    /gait/metrics, compared stride by stride."""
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
    _warn(r)
    ex = [dict(s.as_dict()) for s in done + exact.strides]
    sa = [dict(s.as_dict()) for s in sampled.strides]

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
            'recomputed': ex, 'recorded': recorded, 'truncated': bool(r.warning),
            'restarts': restarts}


def metrics(path, as_json=False, total_mass=DEFAULT_TOTAL_MASS) -> int:
    d = recompute(path, total_mass)
    if as_json:
        print(json.dumps(_json_safe(d), default=lambda o: None))
        return 0
    print('%d strides recomputed from /gait/crossings, %d recorded on /gait/metrics'
          % (d['strides_recomputed'], d['strides_recorded']))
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
    return 0


def plot(path, out) -> int:
    from walker_sim.analysis.plots import _pyplot
    r = BagReader(path)
    t, th, om, ef, gm = [], [], [], [], []
    for topic, _, _, m in r.messages(['/joint_states', '/gait/metrics']):
        if topic == '/joint_states':
            t.append(_stamp(m))
            th.append(list(m.position))
            om.append(list(m.velocity))
            ef.append(list(m.effort))
        else:
            gm.append(m)
    _warn(r)
    if not t:
        raise BagError('%s has no /joint_states messages to plot' % path)
    t, th, om, ef = map(np.asarray, (t, th, om, ef))
    plt = _pyplot()
    fig, ax = plt.subplots(3, 2, figsize=(14, 10), constrained_layout=True)
    for a, y, lab in ((ax[0, 0], th, 'leg angle theta [rad]'),
                      (ax[1, 0], om, 'angular velocity omega [rad/s]'),
                      (ax[2, 0], ef, 'hip moment M (Eq. C.8) [N m]')):
        a.plot(t, y[:, 1], lw=0.8, label='right', color='C3')
        a.plot(t, y[:, 0], lw=0.8, label='left', color='C0')
        a.set_ylabel(lab)
        a.set_xlabel('sim time [s]')
        a.legend(loc='upper right')
    idx = [m.stride_index for m in gm]
    a = ax[0, 1]
    a.plot(idx, [m.stride_length for m in gm], 'o-', ms=3, label='S [m]')
    a.plot(idx, [m.stride_period for m in gm], '^-', ms=3, label='T [s]')
    a.plot(idx, [m.speed for m in gm], 's-', ms=3, label='v [m/s]')
    a.set_xlabel('stride')
    a.legend(loc='best')
    a = ax[1, 1]
    a.plot(idx, [m.efficiency for m in gm], 'o-', ms=3, color='C3', label='eta [%]')
    a.set_ylabel('eta [%]')
    a2 = a.twinx()
    a2.plot(idx, [m.cost_per_distance for m in gm], 's-', ms=3, color='C2',
            label='E_m [J/(kg m)]')
    a2.set_ylabel('E_m [J/(kg m)]')
    a.set_xlabel('stride')
    a = ax[2, 1]
    for key, lab in (('latency_state_p50', 'sample->CPG p50'),
                     ('latency_state_p99', 'sample->CPG p99'),
                     ('latency_command_p50', 'CPG->walker p50'),
                     ('latency_command_p99', 'CPG->walker p99'),
                     ('round_trip_p99', 'round trip p99')):
        a.plot(idx, [1e3 * getattr(m, key) for m in gm], '.-', label=lab)
    tau_c = _feedback_delay(r) if gm else None
    if tau_c:
        a.axhline(1e3 * tau_c, color='0.5', ls='--', lw=0.8, label='tau_c')
    a.set_yscale('log')
    a.set_ylabel('latency [ms]')
    a.set_xlabel('stride')
    a.legend(loc='best', fontsize=8)
    fig.suptitle('%s%s' % (path, '  (truncated)' if r.warning else ''))
    fig.savefig(out, dpi=90)
    plt.close(fig)
    print('plot written to %s' % out)
    return 0
