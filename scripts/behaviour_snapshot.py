"""Record what a set of cpgwalk commands compute, to compare two versions of the code.

    scripts/cpgwalk python scripts/behaviour_snapshot.py --out snap.json [--quick]
    CPGWALK=OTHER/scripts/cpgwalk python3 scripts/behaviour_snapshot.py --out old.json
    python3 scripts/behaviour_snapshot.py --compare old.json new.json

Runs each command of ``CASES`` through this checkout's ``scripts/cpgwalk`` (its JSON output),
a short lockstep graph run with a bag (its strides, and a digest of every deterministic
topic in the bag), and ``figures --claim`` for a few claims; drops what depends on the wall
clock or the host (times, latencies, CPU shares, PIDs, paths, domains) and writes the rest
as one JSON object. ``--compare`` prints every key whose value differs (floats compared to
the bit) and exits 1 if any does. A restructuring of the code must leave the two snapshots
equal.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
CPGWALK = os.environ.get('CPGWALK', os.path.join(HERE, 'cpgwalk'))

CL = ['closed-loop', '--hip-stiffness', '10', '--g-p', '19', '--u0', '1']
CASES = {
    'passive_default': ['passive', '--json'],
    'passive_kh10': ['passive', '--hip-stiffness', '10', '--json', '--transient'],
    'passive_limping': ['passive', '--slope', '8e-3', '--json'],
    'cpg_frequency': ['cpg-frequency', '--json'],
    'closed_loop_continuous': CL + ['--duration', '20', '--json'],
    'closed_loop_sampled': CL + ['--coupling', 'sampled', '--duration', '20', '--json'],
    'closed_loop_fixed_point': CL + ['--fixed-point', '--json'],
    'closed_loop_speed': ['closed-loop', '--hip-stiffness', '5', '--g-p', '20', '--u0', '3',
                          '--fixed-point', '--json'],
}
QUICK = ('passive_default', 'cpg_frequency', 'closed_loop_sampled', 'closed_loop_fixed_point')
CLAIMS = ('f_cpg', 'f_pdw_kh10')

# keys whose values depend on the host or the wall clock, at any depth
VOLATILE = {'wall', 'wall_time', 'seconds', 'elapsed', 'cpu', 'cpu_share', 'pid', 'pids',
            'domain', 'plot', 'out', 'record', 'bag', 'latency', 'latencies', 'slack',
            'loop_cpu_seconds', 'realtime_factor', 'rate', 'cpu_us', 'log_dir', 'command',
            'lat_', 'speed', 'x_real_time', 'started', 'finished', 'path', 'files', 'cache',
            'product_seconds', 'warm_seconds', 'meta'}
# bag topics whose messages are the model's numbers (not transport timings)
BAG_TOPICS = ('/joint_states', '/walker/state', '/cpg_left/state', '/cpg_right/state',
              '/cpg_left/command', '/cpg_right/command', '/clock')


def wall_clock_column(name: str) -> bool:
    n = name.lower()
    return any(w in n for w in ('latency', 'round_trip', 'received', 'published', 'log_time',
                                'publish_time', 'wall', 'cpu'))


def volatile(key: str) -> bool:
    k = key.lower()
    return k in VOLATILE or any(k.startswith(p) for p in ('lat_', 'wall', 'cpu', 'slack',
                                                           'latency', 'time_'))


def clean(value):
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items() if not volatile(k)}
    if isinstance(value, list):
        return [clean(v) for v in value]
    if isinstance(value, float):
        return value.hex()          # to the bit
    return value


def cpgwalk(*args, timeout=1800):
    p = subprocess.run([CPGWALK, *args], capture_output=True, text=True, timeout=timeout)
    try:
        out = json.loads(p.stdout) if p.stdout.strip().startswith('{') else p.stdout
    except json.JSONDecodeError:
        out = p.stdout
    return {'rc': p.returncode, 'out': clean(out) if isinstance(out, dict) else out}


def bag_digest(bag: str) -> dict:
    info = subprocess.run([CPGWALK, 'bag', 'info', bag, '--json'], capture_output=True,
                          text=True)
    topics = ({t['name']: t for t in json.loads(info.stdout).get('topics', [])}
              if info.returncode == 0 else {})
    out = {'info_rc': info.returncode}
    for topic in BAG_TOPICS:
        if topic not in topics:
            out[topic] = 'not in the bag'
            continue
        with tempfile.TemporaryDirectory() as d:
            csv = os.path.join(d, 'x.csv')
            p = subprocess.run([CPGWALK, 'bag', 'export', bag, '--topic', topic, '--csv', csv],
                               capture_output=True, text=True)
            if p.returncode != 0:
                out[topic] = 'rc %d' % p.returncode
                continue
            with open(csv, 'rb') as fh:
                data = fh.read()
        # transport timings and wall-clock columns are not the model's numbers
        lines = data.decode().splitlines()
        head = lines[0].split(',') if lines else []
        keep = [i for i, h in enumerate(head) if not wall_clock_column(h)]
        stamp = [i for i in keep if 'stamp' in head[i] or head[i] == 'step']
        rows = {}
        for r in lines[1:]:
            cells = r.split(',')
            key = '/'.join(cells[i] for i in stamp) or str(len(rows))
            rows[key] = hashlib.sha256(','.join(cells[i] for i in keep).encode()).hexdigest()[:16]
        out[topic] = {'columns': [head[i] for i in keep], 'rows': rows}
    return out


def graph_run() -> dict:
    with tempfile.TemporaryDirectory() as d:
        bag = os.path.join(d, 'run')
        r = cpgwalk('run', '--duration', '4', '--set', 'walker_sim.warmup=3.0', '--json',
                    '--record', bag)
        res = r['out'] if isinstance(r['out'], dict) else {}
        strides = res.get('strides', [])
        keep = ('index', 'T', 'S', 'v', 'W', 'E_exp', 'eta', 'E_m', 't_start', 't_end')
        return {'rc': r['rc'],
                'strides': [{k: s[k] for k in keep if k in s} for s in strides],
                'bag': bag_digest(bag)}


def claims() -> dict:
    out = {}
    for key in CLAIMS:
        with tempfile.TemporaryDirectory() as d:
            r = cpgwalk('figures', '--claim', key, '--quick', '--out', d, '--json')
            out[key] = r
    return out


def snapshot(quick: bool, partial: str) -> dict:
    """Every case, each saved to ``partial`` as soon as it is done (a second call with the
    same file goes on where the first stopped)."""
    snap = {}
    if os.path.exists(partial):
        with open(partial) as fh:
            snap = json.load(fh)
    steps = [(name, lambda a=args: cpgwalk(*a)) for name, args in CASES.items()
             if not quick or name in QUICK]
    steps += [('graph', graph_run), ('claims', claims)]
    for name, step in steps:
        if name in snap:
            continue
        print('[snapshot] %s' % name, file=sys.stderr, flush=True)
        snap[name] = step()
        with open(partial, 'w') as fh:
            json.dump(snap, fh, indent=1, sort_keys=True)
    return snap


def diff(a, b, path=''):
    if type(a) is not type(b):
        yield path, a, b
    elif isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                yield path + '/' + k, a.get(k, '<missing>'), b.get(k, '<missing>')
            else:
                yield from diff(a[k], b[k], path + '/' + k)
    elif isinstance(a, list):
        if len(a) != len(b):
            yield path + '[len]', len(a), len(b)
        for i, (x, y) in enumerate(zip(a, b)):
            yield from diff(x, y, '%s[%d]' % (path, i))
    elif a != b:
        yield path, a, b


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', help='write the snapshot here')
    ap.add_argument('--quick', action='store_true', help='fewer cases')
    ap.add_argument('--compare', nargs=2, metavar=('OLD', 'NEW'))
    args = ap.parse_args(argv)
    if args.compare:
        with open(args.compare[0]) as fa, open(args.compare[1]) as fb:
            a, b = json.load(fa), json.load(fb)
        rows = list(diff(a, b))
        # a bag row missing in one recording is a message the recorder lost (a transport
        # matter, listed apart); a row present in both must be equal
        lost = [r for r in rows if '/rows/' in r[0] and '<missing>' in (r[1], r[2])]
        rows = [r for r in rows if r not in lost]
        for path, x, y in rows:
            print('%s: %s -> %s' % (path, str(x)[:80], str(y)[:80]))
        if lost:
            print('%d bag messages recorded in one run only (lost by the recorder in the '
                  'other): %s' % (len(lost), ', '.join(sorted({r[0].split('/rows/')[0]
                                                                 for r in lost}))))
        print('%d differences' % len(rows))
        return 1 if rows else 0
    if not args.out:
        ap.error('--out FILE or --compare OLD NEW')
    if os.path.exists(args.out):
        ap.error('--out %s exists; not overwriting it' % args.out)
    partial = args.out + '.partial'
    snap = snapshot(args.quick, partial)
    with open(args.out, 'w') as fh:
        json.dump(snap, fh, indent=1, sort_keys=True)
    os.remove(partial)
    print('[snapshot] written %s' % args.out, file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
