"""The bulk reader's own MCAP record walk against the mcap library's, on the same bag.

Run with ``scripts/cpgwalk python scripts/bench_mcap.py BAG [--topic T ...]`` (a bag
directory or .mcap file; a 10-minute bag is made by ``cpgwalk bench --bag``'s
``build_long_bag``, or by ``--make-long SRC`` here). Reads the same topics two ways and
checks that both give the same tables:

* ``hand``: :class:`walker_sim.bag.bulk.BulkReader`, which locates the records of the data
  section itself (each chunk's message index taken as one numpy array, the messages of a
  wanted channel gathered straight out of the decompressed chunk);
* ``mcap``: ``mcap.reader.make_reader(...).iter_messages(topics)``, the library's own
  reading (every record of a needed chunk parsed into a Python object), the payloads of a
  topic stacked and decoded with the same fixed layout and numpy columns.

Prints seconds each (wall clock and this process's CPU) and the ratio mcap/hand: how
much slower `bag metrics` and `bag export` would be reading through the library.
"""

import argparse
import math
import sys
import time

import numpy as np

#: `bag metrics` reads these (walker_sim.bag.tools.recompute)
METRICS_TOPICS = ('/walker/state', '/gait/crossings', '/gait/metrics')


def hand(files, topics):
    from walker_sim.bag.bulk import BulkReader
    tabs = BulkReader(files).read(list(topics))
    return {t: (tab.log_time, tab.columns) for t, tab in tabs.items()}


def _fixed_columns(schema, datas):
    """{field: column} of the messages ``datas`` decoded at one layout, or None when they
    do not share one (then per message, as the bulk reader does)."""
    from cpgwalk_common.codec import cdr
    from walker_sim.bag import columns
    try:
        lay = cdr.layout_of(schema.name, schema.data.decode(), datas[0])
    except cdr.CdrError:
        return None
    if any(len(d) != lay.length for d in datas):
        return None
    rows = np.frombuffer(b''.join(datas), np.uint8).reshape(len(datas), lay.length)
    if not columns.matches(lay, rows).all():
        return None
    cols = columns.columns(lay, rows)
    consts = lay.string_values()
    return {k: np.full(len(datas), consts[k], dtype=object) if k in consts else cols[k]
            for k in lay.order}


def _each_columns(schema, channel, datas):
    from mcap_ros2.decoder import DecoderFactory
    from walker_sim.bag.reader import flatten
    dec = DecoderFactory().decoder_for(channel.message_encoding, schema)
    rows = [flatten(dec(d)) for d in datas]
    keys = list(dict.fromkeys(k for row in rows for k in row))
    return {k: [row.get(k) for row in rows] for k in keys}


def library(files, topics):
    from mcap.reader import make_reader
    got = {}
    for path in files:
        with open(path, 'rb') as fh:
            for schema, channel, msg in make_reader(fh, validate_crcs=True).iter_messages(
                    topics=list(topics), log_time_order=False):
                entry = got.setdefault(channel.topic, (schema, channel, [], []))
                entry[2].append(msg.log_time)
                entry[3].append(msg.data)
    out = {}
    for topic, (schema, channel, logs, datas) in got.items():
        cols = _fixed_columns(schema, datas)
        if cols is None:
            cols = _each_columns(schema, channel, datas)
        out[topic] = (np.array(logs, dtype=np.int64), cols)
    return out


def _same(a, b):
    a = a.tolist() if hasattr(a, 'tolist') else list(a)
    b = b.tolist() if hasattr(b, 'tolist') else list(b)
    return len(a) == len(b) and all(
        x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and
                   math.isnan(y)) for x, y in zip(a, b))


def timed(fn, *args):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args)
    return time.perf_counter() - w0, time.process_time() - c0, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('bag', help='a bag directory or .mcap file (made with --make-long)')
    ap.add_argument('--topic', action='append', help='topics to read (default: those of '
                    '`bag metrics`, then /walker/state alone, then /joint_states alone)')
    ap.add_argument('--make-long', metavar='SRC', help='first write BAG as the bag SRC '
                    'repeated to about 600 s (as `cpgwalk bench` does)')
    args = ap.parse_args(argv)
    import mcap.reader  # noqa: F401  (imports outside the timings)
    import mcap_ros2.decoder  # noqa: F401
    import walker_sim.bag.bulk  # noqa: F401
    from walker_sim.bag.reader import BagReader
    if args.make_long:
        from walker_sim.bench.recording import build_long_bag
        info = BagReader(args.make_long).info()
        build_long_bag(args.make_long, args.bag, max(1, round(600.0 / max(info['duration'],
                                                                          1e-9))))
    r = BagReader(args.bag)
    info = r.info()
    print('%s: %.0f s, %d messages, %.1f MB' % (args.bag, info['duration'],
                                                 info['message_count'],
                                                 info['file_bytes'] / 1e6))
    sets = [args.topic] if args.topic else [list(METRICS_TOPICS), ['/walker/state'],
                                            ['/joint_states']]
    print('%-50s %16s %16s %12s' % ('topics', 'hand [s] wall/cpu', 'mcap [s] wall/cpu',
                                    'mcap/hand'))
    for topics in sets:
        wh, ch, a = timed(hand, r.files, topics)
        wl, cl, b = timed(library, r.files, topics)
        same = a.keys() == b.keys() and all(
            _same(a[t][0], b[t][0]) and list(a[t][1]) == list(b[t][1]) and
            all(_same(a[t][1][k], b[t][1][k]) for k in a[t][1]) for t in a)
        print('%-50s %7.2f /%7.2f %7.2f /%7.2f %5.1f /%5.1f%s'
              % (', '.join(topics), wh, ch, wl, cl, wl / wh, cl / ch,
                 '' if same else '   DIFFERENT TABLES'))
        if not same:
            return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
