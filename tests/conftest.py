"""Shared pytest settings, fixtures and helpers (the graph helpers are used by test_graph,
test_bag and test_orchestrate).

Every test that starts ROS runs on a domain of its own with discovery limited to
localhost, starts its processes in their own process groups and ends them by PID.
"""

import os
import signal
import subprocess
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CPGWALK = os.path.join(ROOT, 'scripts', 'cpgwalk')


def pytest_configure(config):
    # rclpy's interface parser imports lark 0.12, which uses a module deprecated in 3.11
    config.addinivalue_line('filterwarnings',
                            'ignore:module .sre_.* is deprecated:DeprecationWarning')
    config.addinivalue_line('markers', 'graph: multi-process ROS graph tests (slow)')
    config.addinivalue_line('markers', 'slow: offline tests of more than about 20 s '
                            '(-m "not slow" skips them)')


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



_DOMAIN = [110 + (os.getpid() % 50) * 2]

def fresh_domain() -> int:
    """A domain per test (102..232, outside what `cpgwalk run` picks for itself)."""
    _DOMAIN[0] += 1
    return 102 + (_DOMAIN[0] % 130)


def env_for(domain):
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


class Run:
    """`cpgwalk run` as a child process (own process group), with its output lines."""

    def __init__(self, domain, *args):
        self.domain = domain
        self.proc = subprocess.Popen([CPGWALK, 'run', *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env_for(domain),
                                     start_new_session=True)
        self.lines = []         # the output lines read before wait()

    def read_until(self, prefix, timeout=120.0):
        """Read output lines until one starts with ``prefix`` (wait() returns them too):
        so a test injects its fault once the walk has started, not while a loaded
        machine is still starting the nodes."""
        t0 = time.monotonic()
        while True:
            line = self.proc.stdout.readline()
            assert line and time.monotonic() - t0 < timeout, (
                'no line %r within %g s:\n%s' % (prefix, timeout, ''.join(self.lines)))
            self.lines.append(line)
            if line.startswith(prefix):
                return line

    def wait(self, timeout):
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise
        return self.proc.returncode, ''.join(self.lines) + out, err

    def kill(self):
        """Stop the run: SIGTERM (it stops its nodes), then SIGKILL to its group (its nodes
        then get SIGTERM from the kernel: they die with their parent)."""
        try:
            os.killpg(self.proc.pid, signal.SIGTERM)
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()


def node_pids(run, timeout=120.0):
    """{node: pid} from the 'graph connected: ...' line `cpgwalk run` prints."""
    t0 = time.monotonic()
    while True:
        line = run.proc.stdout.readline()
        assert line and time.monotonic() - t0 < timeout, 'the graph did not come up'
        if line.startswith('graph connected:'):
            pids = {}
            for part in line.split(':', 1)[1].split(','):
                name, pid = part.strip().split(' (pid ')
                pids[name] = int(pid.rstrip(')'))
            return pids


class Probe:
    """A test-side rclpy node on the run's domain: metrics and parameter clients."""

    def __init__(self, domain):
        import rclpy
        from cpgwalk_common.ros.qos import latched_qos
        from cpg_msgs.msg import GaitMetrics
        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('test_probe', context=self.ctx)
        from rclpy.executors import SingleThreadedExecutor
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.metrics = []
        self.node.create_subscription(GaitMetrics, '/gait/metrics', self.metrics.append,
                                      latched_qos())

    def spin(self, seconds):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.ex.spin_once(timeout_sec=0.05)

    def wait_strides(self, n, timeout):
        t0 = time.monotonic()
        while len(self.metrics) < n:
            assert time.monotonic() - t0 < timeout, 'only %d strides' % len(self.metrics)
            self.ex.spin_once(timeout_sec=0.05)

    def set(self, node, **values):
        """Set parameters through the services `ros2 param set` uses; the results."""
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        cli = AsyncParameterClient(self.node, node)
        assert cli.wait_for_services(timeout_sec=10.0), node
        fut = cli.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.ex.spin_until_future_complete(fut, timeout_sec=10.0)
        assert fut.done(), 'no answer from %s' % node
        return fut.result().results

    def get(self, node, *names):
        from rclpy.parameter_client import AsyncParameterClient
        cli = AsyncParameterClient(self.node, node)
        assert cli.wait_for_services(timeout_sec=10.0), node
        fut = cli.get_parameters(list(names))
        self.ex.spin_until_future_complete(fut, timeout_sec=10.0)
        from rclpy.parameter import parameter_value_to_python
        return [parameter_value_to_python(v) for v in fut.result().values]

    def close(self):
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def cli(capsys, *args):
    """`cpgwalk ARGS` in-process: (exit code, stdout, stderr)."""
    from walker_sim.cli.main import main
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def passive_walk(rtol, duration=6.0, **opts):
    """Passive walking at K_h = 10 on 2.6e-3 rad from the default start, ``duration``
    seconds with these Radau options: the last stride's (T, S), the ground dissipation
    W_g, the change of mechanical energy, and the integrator's counters."""
    import numpy as np
    from walker_sim.core import walker_model as wm
    from walker_sim.core.radau import Radau
    from walker_sim.core.walker_model import WalkerModel
    from walker_sim.core.walker_params import WalkerParams
    from walker_sim.loop.passive_gait import default_initial_state
    params = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)
    model = WalkerModel(params)
    p = model.param_vector()
    y0, _, _ = default_initial_state(params)
    integ = Radau(model, rtol=rtol, log_capacity=10000, **opts)
    integ.reset(0.0, y0, p)
    integ.s[wm.G_SECTION] = 1.0
    res = integ.advance(duration, p)
    assert res.status == 0, res.message
    up = [(t, y) for t, i, d, y in zip(res.event_t, res.event_index, res.event_dir,
                                       res.event_y) if i == wm.G_SECTION and d > 0]
    (t0, ya), (t1, yb) = up[-2], up[-1]
    e = float(np.sum(model.energy(integ.y, p)) - np.sum(model.energy(y0, p)))
    return t1 - t0, yb[wm.X_H] - ya[wm.X_H], integ.y[wm.W_GROUND], e, integ.stats()
