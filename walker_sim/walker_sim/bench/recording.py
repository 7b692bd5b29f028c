"""`cpgwalk bench`, bag part: recording overhead, bag size, and reading a 10-minute bag.

The lockstep graph runs twice on the paper's default case, without and with
``--record`` (the recorder as a fifth process), in the same command: the ratio of their
real-time factors is the recording overhead. Bytes per simulated second come from the
recorded file. For ``bag info`` and ``bag metrics`` on a 10-minute run, a 10-minute bag is
built from the recorded one by repeating its messages with shifted log times (the same
topics, rates and sizes; the metrics of the repeats are not physical, only the work of
reading them is measured), then both are timed.

:func:`reading` times the reading tools on a given bag twice, the older path (a scan of
every record for ``bag info``; every message decoded into an object for ``bag metrics``
and ``bag export``) and the current one (the MCAP summary; bulk decoding), checks that
both give the same result, and prints the ratios: ``cpgwalk bench --bag DIR``.
"""

import os
import shutil
import tempfile
import time

from walker_sim.bench.graph_run import graph_run


def build_long_bag(src, dst, reps):
    """The bag ``src`` repeated ``reps`` times, log times shifted; returns (reps, bytes)."""
    from walker_sim.bag.reader import BagReader
    from walker_sim.bag.writer import BagWriter
    r = BagReader(src)
    msgs = list(r.raw())
    meta = {t['topic_metadata']['name']: t['topic_metadata'] for t in
            r.metadata['topics_with_message_count']}
    t0 = min(m[1] for m in msgs)
    span = max(m[1] for m in msgs) - t0 + 1_000_000
    w = BagWriter(dst)
    for name, tm in meta.items():
        w.add_topic(name, tm['type'], tm['offered_qos_profiles'])
    for i in range(reps):
        off = i * span
        for topic, log_ns, pub_ns, data in msgs:
            w.write(topic, data, log_ns + off, pub_ns + off)
    w.close()
    return reps, os.path.getsize(w.path)


def run(quick=False, plain=None):
    """The recording part; ``plain``: a lockstep run of the same length already made (the
    graph part's), else one is made here."""
    from walker_sim.bag.reader import BagReader
    dur, warm = (3.0, 1.0) if quick else (10.0, 2.0)
    sim = dur + warm
    tmp = tempfile.mkdtemp(prefix='cpgwalk-bench-bag-')
    try:
        if plain is None:
            _, plain = graph_run('lockstep', dur, warm)
        bag = os.path.join(tmp, 'run')
        _, rec = graph_run('lockstep', dur, warm, record=bag)
        x_plain = float(plain['walker_sim']['x_realtime'])
        x_rec = float(rec['walker_sim']['x_realtime'])
        size = sum(os.path.getsize(f) for f in BagReader(bag).files)
        out = {'sim_seconds': sim, 'x_realtime_plain': x_plain, 'x_realtime_recording': x_rec,
               'overhead_ratio': x_plain / x_rec, 'bag_bytes': size,
               'bytes_per_sim_second': size / sim,
               'dropped': rec['recording']['dropped']}
        long_s = 20.0 if quick else 600.0
        reps, long_size = build_long_bag(bag, os.path.join(tmp, 'long'),
                                         max(1, int(round(long_s / sim))))
        read = reading(os.path.join(tmp, 'long'), export=False)
        out.update({'long_bag_sim_seconds': reps * sim, 'long_bag_messages':
                    read['messages'], 'long_bag_bytes': long_size,
                    'bag_info_seconds': read['info']['new'],
                    'bag_metrics_seconds': read['metrics']['new'], 'reading': read})
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def reading(bag, export=True, topic='/walker/state') -> dict:
    """Old and new path of bag info, bag metrics and (``export``) bag export of ``topic``
    as CSV on ``bag``: seconds each, ratio old/new, and whether the results are equal."""
    import contextlib
    import io
    import json
    from walker_sim.bag import tools
    from walker_sim.bag.reader import BagReader
    res = {'bag': bag}
    t_new, new = _timed(lambda: BagReader(bag).info())
    t_old, old = _timed(lambda: BagReader(bag).info(scan=True))
    same = [{k: v for k, v in t.items() if k != 'bytes'} for t in new['topics']] == \
        [{k: v for k, v in t.items() if k != 'bytes'} for t in old['topics']] and \
        all(new[k] == old[k] for k in ('message_count', 'start_ns', 'end_ns'))
    res['messages'] = old['message_count']
    res['sim_seconds'] = old['duration']
    res['bytes'] = old['file_bytes']
    res['info'] = {'old': t_old, 'new': t_new, 'same': same, 'source': new['source']}
    t_new, new = _timed(lambda: tools.recompute(bag))
    t_old, old = _timed(lambda: tools.recompute(bag, per_message=True))
    res['metrics'] = {'old': t_old, 'new': t_new, 'strides': new['strides_recomputed'],
                      'same': json.dumps(new, default=str) == json.dumps(old, default=str)}
    if export:
        tmp = tempfile.mkdtemp(prefix='cpgwalk-bench-export-')
        try:
            a, b = os.path.join(tmp, 'new.csv'), os.path.join(tmp, 'old.csv')
            with contextlib.redirect_stderr(io.StringIO()):
                t_new, _ = _timed(lambda: tools.export(bag, topic, a))
                t_old, _ = _timed(lambda: tools.export(bag, topic, b, per_message=True))
                pq = os.path.join(tmp, 'new.parquet')
                t_pq, _ = _timed(lambda: tools.export(bag, topic, pq, fmt='parquet'))
            with open(a, 'rb') as fa, open(b, 'rb') as fb:
                same = fa.read() == fb.read()
            res['export'] = {'old': t_old, 'new': t_new, 'parquet': t_pq, 'same': same,
                             'topic': topic}
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    for key in ('info', 'metrics', 'export'):
        if key in res:
            res[key]['ratio'] = res[key]['old'] / max(res[key]['new'], 1e-9)
    return res


def print_reading(res):
    print('Reading %s (%.0f s of sim time, %d messages, %.1f MB): older path vs now, '
          'same command' % (res['bag'], res['sim_seconds'], res['messages'],
                            res['bytes'] / 1e6))
    i, m = res['info'], res['metrics']
    print('  bag info     scan %7.2f s   summary %7.3f s   %6.0fx   same counts: %s'
          % (i['old'], i['new'], i['ratio'], i['same']))
    print('  bag metrics  per-message %7.2f s   bulk %6.2f s   %6.1fx   identical: %s '
          '(%d strides)' % (m['old'], m['new'], m['ratio'], m['same'], m['strides']))
    if 'export' in res:
        e = res['export']
        print('  bag export %s csv  per-message %7.2f s   bulk %6.2f s   %6.1fx   '
              'identical file: %s; parquet %.2f s'
              % (e['topic'], e['old'], e['new'], e['ratio'], e['same'], e['parquet']))


def main_reading(bag, as_json=False) -> int:
    """`cpgwalk bench --bag DIR`: only the reading part, on the given bag."""
    import json
    res = reading(bag)
    if as_json:
        print(json.dumps(res))
    else:
        print_reading(res)
    return 0


def print_table(res):
    print('Recording (lockstep, paper default, %g s simulated): %.2fx real time without, '
          '%.2fx with the recorder: overhead ratio %.2f; %.0f kB per simulated second '
          '(zstd chunks); dropped %s'
          % (res['sim_seconds'], res['x_realtime_plain'], res['x_realtime_recording'],
             res['overhead_ratio'], res['bytes_per_sim_second'] / 1e3, res['dropped']))
    r = res['reading']
    print('  a %.0f s bag (%d messages, %.1f MB, the recorded one repeated): bag info '
          '%.3f s (scan: %.1f s, %.0fx), bag metrics %.2f s (per message: %.1f s, %.1fx; '
          'identical: %s)'
          % (res['long_bag_sim_seconds'], res['long_bag_messages'],
             res['long_bag_bytes'] / 1e6, r['info']['new'], r['info']['old'],
             r['info']['ratio'], r['metrics']['new'], r['metrics']['old'],
             r['metrics']['ratio'], r['metrics']['same']))
