"""Shared pytest settings."""

import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CPGWALK = os.path.join(ROOT, 'scripts', 'cpgwalk')


def pytest_configure(config):
    # rclpy's interface parser imports lark 0.12, which uses a module deprecated in 3.11
    config.addinivalue_line('filterwarnings',
                            'ignore:module .sre_.* is deprecated:DeprecationWarning')
    config.addinivalue_line('markers', 'graph: multi-process ROS graph tests (slow)')
    config.addinivalue_line('markers', 'slow: takes more than about 30 s (deselect with '
                                       '-m "not slow")')


@pytest.fixture
def cpgwalk():
    """Run scripts/cpgwalk with arguments; returns the CompletedProcess (text)."""
    def run(*args, timeout=600, cwd=None):
        return subprocess.run([CPGWALK, *args], capture_output=True, text=True,
                              timeout=timeout, cwd=cwd or '/')
    return run


def node_processes(root):
    """PIDs of processes running one of this workspace's installed executables."""
    import os
    mark = os.path.join(root, 'install') + os.sep
    out = []
    for pid in os.listdir('/proc'):
        if not pid.isdigit():
            continue
        try:
            with open('/proc/%s/cmdline' % pid, 'rb') as fh:
                cmd = fh.read().split(b'\0')
        except OSError:
            continue
        if any(part.decode(errors='replace').startswith(mark) for part in cmd):
            out.append(int(pid))
    return out


@pytest.fixture
def no_leftover_nodes():
    """Fails the test if a node process of this workspace outlives it."""
    import os
    import time
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    before = set(node_processes(root))
    yield
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10.0:
        left = set(node_processes(root)) - before
        if not left:
            return
        time.sleep(0.2)
    raise AssertionError('node processes left behind: %s' % sorted(left))
