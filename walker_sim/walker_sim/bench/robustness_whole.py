"""`cpgwalk bench robustness --whole`: the whole `cpgwalk robustness` (every study, a fresh
cache) on 1 worker and on 2, in one command, with the ratios of 2 workers against 1.

Each run is a subprocess ``python -m walker_sim.cli robustness --out TMP --workers N
--json`` (``--quick`` with ``--quick``) in a temporary folder removed afterwards, so that
nothing is cached between the two runs. Measured per run: the wall time of the
subprocess (``time.perf_counter``) and its CPU time, user + system of the command and of
every process it waited for (the Dask nannies and their workers: ``resource.getrusage``
of the children, the difference across the run), and from the command's JSON its points
(computed, failed) and the wall time per level of products. The ratios: wall of 2
workers over 1 (below 1: the second worker helps), and CPU of 2 workers over 1 (above 1:
what the second worker's start-up, kernel loading and idle polling cost).

The wall time depends on the host's load; the CPU time much less (it is what a quiet
2-core machine needs, spread over its cores, and bounds the wall time there from below
by CPU / 2).
"""

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Sequence

from walker_sim.bench.table import Column, print_table

#: the worker counts run, in this order
WORKERS = (1, 2)


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def whole_run(workers: int, quick: bool, extra: Sequence[str] = ()) -> dict:
    """One `cpgwalk robustness` on ``workers`` workers in a fresh folder; ``extra``:
    more options for it (the tests' ``--only``, ``--cached-only``)."""
    out = tempfile.mkdtemp(prefix='cpgwalk-bench-robust-')
    try:
        cmd = [sys.executable, '-m', 'walker_sim.cli', 'robustness', '--out', out,
               '--workers', str(workers), '--json'] + (['--quick'] if quick else []) \
            + list(extra)
        cpu0, t0 = _children_cpu(), time.perf_counter()
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
        meta = {}
        if p.returncode == 0:
            try:
                meta = json.loads(p.stdout).get('meta', {})
            except ValueError:
                meta = {}
        return {'workers': workers, 'wall_s': wall, 'cpu_s': cpu, 'exit_code': p.returncode,
                'points': meta.get('points'), 'product_seconds': meta.get('product_seconds'),
                'warm_seconds': meta.get('warm_seconds')}
    finally:
        shutil.rmtree(out, ignore_errors=True)


def run(quick: bool = False, extra: Sequence[str] = ()) -> dict:
    runs = [whole_run(n, quick, extra) for n in WORKERS]
    one, two = runs
    return {'quick': bool(quick), 'cores': os.cpu_count(), 'runs': runs,
            'wall_2_over_1': two['wall_s'] / one['wall_s'] if one['wall_s'] else None,
            'cpu_2_over_1': two['cpu_s'] / one['cpu_s'] if one['cpu_s'] else None}


def _points(r) -> str:
    p = r['points'] or {}
    return '%s (%s failed)' % (p.get('computed', '?'), p.get('failed', '?')) if p else '-'


def show(res: dict) -> None:
    print('The whole cpgwalk robustness%s, a fresh cache each run (%s cores); CPU: user + '
          'system of the command and its workers' % (' --quick' if res['quick'] else '',
                                                    res['cores']))
    print_table((Column('workers', 8), Column('wall s', 9), Column('CPU s', 9),
                 Column('CPU/wall', 9), Column('exit', 5), Column('points computed', -20,
                                                                  '  ')),
                [[str(r['workers']), '%.1f' % r['wall_s'], '%.1f' % r['cpu_s'],
                  '%.2f' % (r['cpu_s'] / r['wall_s'] if r['wall_s'] else 0.0),
                  str(r['exit_code']), _points(r)] for r in res['runs']])
    fmt = lambda x: '-' if x is None else '%.2f' % x      # noqa: E731
    print('  2 workers against 1: wall %s, CPU %s' % (fmt(res['wall_2_over_1']),
                                                     fmt(res['cpu_2_over_1'])))


def main(args) -> int:
    res = run(quick=getattr(args, 'quick', False))
    if getattr(args, 'json', False):
        print(json.dumps(res))
    else:
        show(res)
    return 0
