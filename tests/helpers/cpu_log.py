"""Where the suite's CPU goes: with ``CPGWALK_TEST_CPU_LOG=DIR`` set, every test's wall
and CPU seconds (its own and its reaped child processes', so a graph run's nodes count)
are appended to ``DIR/<worker>.jsonl``; ``python tests/helpers/cpu_log.py DIR`` then
prints the total, how busy the cores were while the suite ran, and the costliest tests.
Fixture setup counts toward the first test that uses the fixture. (Processes a test
leaves to a later one, or never reaps, are not counted.)"""

import json
import os
import sys
import time

import pytest

ENV = 'CPGWALK_TEST_CPU_LOG'


class CpuLog:
    def __init__(self, folder: str):
        self.folder = folder
        os.makedirs(folder, exist_ok=True)
        name = os.environ.get('PYTEST_XDIST_WORKER', 'main')
        self.path = os.path.join(folder, '%s.jsonl' % name)

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(self, item, nextitem):
        t0, w0 = os.times(), time.time()
        yield
        t1 = os.times()
        own = (t1.user - t0.user) + (t1.system - t0.system)
        children = ((t1.children_user - t0.children_user)
                    + (t1.children_system - t0.children_system))
        with open(self.path, 'a') as f:
            f.write(json.dumps({'id': item.nodeid, 'cpu': own + children, 'own': own,
                                'start': w0, 'wall': time.time() - w0}) + '\n')


def register(config) -> None:
    """Record into $CPGWALK_TEST_CPU_LOG if it is set (tests/conftest.py calls this)."""
    folder = os.environ.get(ENV)
    if folder:
        config.pluginmanager.register(CpuLog(folder), 'cpgwalk-cpu-log')


def report(folder: str, top: int = 25) -> str:
    rows = []
    for name in sorted(os.listdir(folder)):
        if name.endswith('.jsonl'):
            with open(os.path.join(folder, name)) as f:
                rows += [dict(json.loads(line), worker=name[:-6]) for line in f]
    if not rows:
        return 'no tests recorded in %s' % folder
    start = min(r['start'] for r in rows)
    span = max(r['start'] + r['wall'] for r in rows) - start
    cpu = sum(r['cpu'] for r in rows)
    cores = os.cpu_count() or 1
    lines = ['%d tests, %.0f CPU s in %.0f s of wall time: %.2f cores busy of %d (%.0f %%)'
             % (len(rows), cpu, span, cpu / span, cores, 100.0 * cpu / (span * cores))]
    for w in sorted({r['worker'] for r in rows}):
        mine = [r for r in rows if r['worker'] == w]
        lines.append('  worker %-5s %4d tests, %6.0f CPU s, busy %5.0f s'
                     % (w, len(mine), sum(r['cpu'] for r in mine),
                        sum(r['wall'] for r in mine)))
    lines.append('the costliest (CPU s, wall s):')
    for r in sorted(rows, key=lambda r: -r['cpu'])[:top]:
        lines.append('  %6.1f %6.1f  %s' % (r['cpu'], r['wall'], r['id']))
    return '\n'.join(lines)


if __name__ == '__main__':
    if len(sys.argv) != 2 or not os.path.isdir(sys.argv[1]):
        got = ('%r is not a folder' % ' '.join(sys.argv[1:]) if sys.argv[1:]
               else 'no folder given')
        print('cpu_log: %s; allowed: one folder, the one CPGWALK_TEST_CPU_LOG named '
              '(python tests/helpers/cpu_log.py DIR)' % got, file=sys.stderr)
        sys.exit(2)
    print(report(sys.argv[1]))
