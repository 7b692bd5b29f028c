"""The composed lockstep graph of two checkouts, A/B, runs interleaved in one command.

    scripts/cpgwalk python scripts/lockstep_ab.py OLD_CHECKOUT NEW_CHECKOUT [--runs N]
        [--duration S] [--layout composed|separate]

Each round runs ``cpgwalk run --mode lockstep --duration S`` (2 s warm start, the paper's
default case) of OLD, then of NEW, each checkout with its own ``scripts/cpgwalk`` (set up
first: ``scripts/setup`` in each), on a ROS domain of its own. Prints per run the multiple
of real time over walker_sim's loop, the CPU time per control period (below) and the
last stride's T and S; then the medians and the ratio NEW over OLD. Interleaving is what
makes the ratio worth reading on a shared host whose speed drifts between minutes. The CPU
time per period is walker_sim's process over its loop (``loop_cpu_seconds`` of its final
report; for ``composed`` the whole graph's), printed where the checkout reports it (nan
for older ones); the composed loop is CPU-bound, so on a quiet machine it equals the wall
time per period.

To compare with an earlier commit: ``git worktree add --detach /tmp/old COMMIT`` and
``/tmp/old/scripts/setup``.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys


def one_run(checkout, layout, duration, domain):
    cmd = [os.path.join(checkout, 'scripts', 'cpgwalk'), 'run', '--mode', 'lockstep',
           '--duration', repr(float(duration)), '--set', 'walker_sim.warmup=2.0', '--json']
    if layout == 'composed':
        cmd.insert(2, '--composed')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    if r.returncode != 0:
        raise RuntimeError('%s failed (%d): %s' % (' '.join(cmd), r.returncode,
                                                    r.stderr.strip()[-2000:]))
    g = json.loads(r.stdout)
    w = g['walker_sim']
    periods = int(w['periods'])
    cpu = (1e6 * float(w['loop_cpu_seconds']) / periods if 'loop_cpu_seconds' in w
           else float('nan'))
    return {'x_realtime': float(w['x_realtime']), 'cpu_us_per_step': cpu,
            'T': g['T'], 'S': g['S']}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('old')
    ap.add_argument('new')
    ap.add_argument('--runs', type=int, default=5, help='rounds (default 5)')
    ap.add_argument('--duration', type=float, default=10.0,
                    help='closed-loop seconds per run after the 2 s warm start (default 10)')
    ap.add_argument('--layout', choices=('composed', 'separate'), default='composed')
    ap.add_argument('--domain', type=int, default=181, help='ROS_DOMAIN_ID (default 181)')
    a = ap.parse_args(argv)
    if a.runs < 1 or not a.duration > 0:
        ap.error('--runs must be >= 1 and --duration > 0 s')
    for d in (a.old, a.new):
        if not os.access(os.path.join(d, 'scripts', 'cpgwalk'), os.X_OK):
            ap.error('%s has no scripts/cpgwalk: give two checkouts of this project' % d)
    res = {'old': [], 'new': []}
    for i in range(a.runs):
        for label, d in (('old', a.old), ('new', a.new)):
            r = one_run(d, a.layout, a.duration, a.domain)
            res[label].append(r)
            print('round %d %-3s  %5.2fx real time  CPU %6.1f us/period  T %.12f S %.12f'
                  % (i + 1, label, r['x_realtime'], r['cpu_us_per_step'], r['T'], r['S']),
                  flush=True)
    med = {k: {m: statistics.median(r[m] for r in v) for m in ('x_realtime',
                                                              'cpu_us_per_step')}
           for k, v in res.items()}
    for k in ('old', 'new'):
        print('%-3s median: %.2fx real time, CPU %.1f us/period' % (
            k, med[k]['x_realtime'], med[k]['cpu_us_per_step']))
    print('new / old: %.2fx the rate (medians)'
          % (med['new']['x_realtime'] / med['old']['x_realtime']))
    same = all(r['T'] == res['old'][0]['T'] and r['S'] == res['old'][0]['S']
               for r in res['old'] + res['new'])
    print('same T and S in every run (to the bit): %s' % ('yes' if same else 'NO'))
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
