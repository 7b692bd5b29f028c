"""tests/helpers/cpu_log.py: the per-test CPU record (its children included) and its
report."""

import json
import os
import subprocess
import sys
import textwrap

from helpers import cpu_log

HERE = os.path.dirname(os.path.abspath(__file__))


def test_a_tests_child_process_counts_toward_its_cpu(tmp_path):
    (tmp_path / 'conftest.py').write_text(textwrap.dedent('''
        from helpers import cpu_log

        def pytest_configure(config):
            cpu_log.register(config)
        '''))
    (tmp_path / 'test_x.py').write_text(textwrap.dedent('''
        import subprocess, sys

        def test_child():        # a child that burns 0.4 s of CPU
            subprocess.run([sys.executable, '-c',
                            'import time\\nt = time.process_time()\\n'
                            'while time.process_time() - t < 0.4: pass'], check=True)

        def test_idle():
            pass
        '''))
    log = tmp_path / 'log'
    env = dict(os.environ, CPGWALK_TEST_CPU_LOG=str(log),
               PYTHONPATH=HERE + os.pathsep + os.environ.get('PYTHONPATH', ''))
    env.pop('PYTEST_XDIST_WORKER', None)
    r = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                        '-p', 'no:xdist', str(tmp_path)], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {json.loads(ln)['id'].split('::')[-1]: json.loads(ln)
            for ln in (log / 'main.jsonl').read_text().splitlines()}
    assert set(rows) == {'test_child', 'test_idle'}
    assert rows['test_child']['cpu'] - rows['test_child']['own'] >= 0.35
    assert rows['test_idle']['cpu'] < 0.2
    text = cpu_log.report(str(log))
    assert text.startswith('2 tests, ') and 'cores busy' in text
    first = text.splitlines().index('the costliest (CPU s, wall s):') + 1
    assert text.splitlines()[first].endswith('test_x.py::test_child')


def test_without_the_variable_nothing_is_registered(monkeypatch):
    monkeypatch.delenv(cpu_log.ENV, raising=False)

    class Manager:
        registered = []

        def register(self, plugin, name):
            self.registered.append(name)

    class Config:
        pluginmanager = Manager()
    cpu_log.register(Config())
    assert Config.pluginmanager.registered == []
