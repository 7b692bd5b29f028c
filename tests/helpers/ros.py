"""A test's own rclpy Context: an executor and a probe node on one domain.

:class:`Ros` is what the ``ros`` fixture hands an in-process node test (test_nodes,
test_lifecycle, ...): the node under test is made in ``ros.ctx`` and added with
``ros.add``, the test drives callbacks with ``ros.spin_until``. :class:`Probe` is the same
on the domain of a running graph (a `cpgwalk run` started by :class:`helpers.graph.Run`),
with clients for parameters and a subscription to /gait/metrics; :class:`SafetyProbe`
adds the safety events of /diagnostics and the applied moments of /walker/state.

rclpy is imported when one of these is made, not when this module is: the tests without
ROS import helpers too.
"""

import struct
import time


class Ros:
    """A Context initialised on ``domain``, a single-threaded executor and a node named
    ``name`` (``probe``) in it. :meth:`close` destroys every node added and shuts the
    Context down."""

    def __init__(self, domain, name='probe'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self._rclpy = rclpy
        self.domain = domain
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.probe = rclpy.create_node(name, context=self.ctx)
        self.ex.add_node(self.probe)
        self.nodes = [self.probe]

    def add(self, node):
        """Spin ``node`` with the probe; destroyed at :meth:`close`."""
        self.ex.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, cond, timeout=10.0):
        """Spin until ``cond()`` is true; fails the test after ``timeout`` seconds."""
        t0 = time.monotonic()
        while not cond():
            assert time.monotonic() - t0 < timeout, 'timed out'
            self.ex.spin_once(timeout_sec=0.02)

    def close(self):
        self.ex.shutdown()
        for n in self.nodes:
            n.destroy_node()
        self.nodes = []
        self._rclpy.shutdown(context=self.ctx)


class Probe(Ros):
    """A test-side node (``test_probe``) on a running graph's domain: the stride metrics
    it has received (``metrics``), and parameter clients as `ros2 param` uses them."""

    def __init__(self, domain):
        from cpgwalk_common.ros.qos import latched_qos
        from cpg_msgs.msg import GaitMetrics
        super().__init__(domain, name='test_probe')
        self.node = self.probe
        self.metrics = []
        self.node.create_subscription(GaitMetrics, '/gait/metrics', self.metrics.append,
                                      latched_qos())

    def spin(self, seconds):
        """Spin for ``seconds`` (what arrives meanwhile is taken)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.ex.spin_once(timeout_sec=0.05)

    def wait_strides(self, n, timeout, run=None):
        """Until ``n`` strides' metrics have arrived. With the graph's ``run``
        (helpers.graph.Run): a run that ends first fails at once, with its exit code and
        the end of its stderr (which says why), and a timeout says the run was still on."""
        t0 = time.monotonic()
        while len(self.metrics) < n:
            if run is not None and run.proc.poll() is not None:
                self.spin(2.0)          # (what was on its way when it ended)
                if len(self.metrics) >= n:
                    return
                err = run.proc.stderr.read()       # (at its end: the process is gone)
                raise AssertionError('the run ended (exit %d) after %d of %d strides: %s'
                                     % (run.proc.returncode, len(self.metrics), n,
                                        err[-2000:]))
            assert time.monotonic() - t0 < timeout, 'only %d strides in %g s%s' % (
                len(self.metrics), timeout, '' if run is None else ' (the run still on)')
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
        """The values of parameters ``names`` of ``node``, as Python values."""
        from rclpy.parameter import parameter_value_to_python
        from rclpy.parameter_client import AsyncParameterClient
        cli = AsyncParameterClient(self.node, node)
        assert cli.wait_for_services(timeout_sec=10.0), node
        fut = cli.get_parameters(list(names))
        self.ex.spin_until_future_complete(fut, timeout_sec=10.0)
        return [parameter_value_to_python(v) for v in fut.result().values]


def state_fields(data: bytes):
    """(step, omega_right, omega_left, moment_right, moment_left, loop_closed) of a
    cpg_msgs/WalkerState's CDR bytes (little endian): the header's stamp and frame_id,
    then the fields in the order of WalkerState.msg, each aligned to its size from the
    end of the 4-byte encapsulation header. tests/test_helpers.py checks it against
    rclpy's serialisation."""
    if data[1] != 1:
        raise ValueError('not little-endian CDR')
    n = struct.unpack_from('<I', data, 12)[0]          # frame_id's length (with its NUL)
    p = 4 + (12 + n + 7) // 8 * 8                       # step, aligned to 8
    step, = struct.unpack_from('<Q', data, p)
    w_r, w_l = struct.unpack_from('<2d', data, p + 56)  # after step, 6 of 12 float64
    m_r, m_l = struct.unpack_from('<2d', data, p + 152)  # after 2 bools and 5 float64
    return step, w_r, w_l, m_r, m_l, bool(data[p + 184])


class SafetyProbe(Probe):
    """The probe, plus the safety events of /diagnostics (``events``: dicts of their
    key-values and ``message``) and the applied moments of /walker/state (``states``:
    (period, moment right, moment left, loop closed); ``omegas``: period -> the legs'
    angular velocities)."""

    def __init__(self, domain):
        super().__init__(domain)
        from cpg_msgs.msg import WalkerState
        from diagnostic_msgs.msg import DiagnosticArray
        from cpgwalk_common.ros.qos import sample_qos
        self.events = []
        self.states = []
        self.omegas = {}        # period -> (omega right, omega left) [rad/s]
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        # raw: the bytes, decoded by offsets (state_fields): at 1 kHz rclpy's own
        # deserialisation made this probe lag the walker by tens of seconds on a loaded
        # host, and its waits then outlived the run
        self.node.create_subscription(WalkerState, '/walker/state', self._on_state,
                                      sample_qos(10000), raw=True)

    def _on_diag(self, arr):
        for st in arr.status:
            if st.name == 'walker_sim/safety':
                kv = {v.key: v.value for v in st.values}
                kv['message'] = st.message
                self.events.append(kv)

    def _on_state(self, data):
        step, w_r, w_l, m_r, m_l, closed = state_fields(data)
        self.states.append((step, m_r, m_l, closed))
        self.omegas[step] = (w_r, w_l)

    def trigger(self, service):
        """Call a std_srvs/Trigger service; its response."""
        from std_srvs.srv import Trigger
        cli = self.node.create_client(Trigger, service)
        # (generous bounds: on a loaded 2-core host the walker's executor may answer late;
        # the wait ends as soon as the answer is there)
        assert cli.wait_for_service(timeout_sec=30.0), service
        fut = cli.call_async(Trigger.Request())
        self.ex.spin_until_future_complete(fut, timeout_sec=30.0)
        assert fut.done(), 'no answer from %s within 30 s' % service
        return fut.result()

    def wait_state(self, k, timeout=60):
        """Until the probe has taken the walker's state of period k (it may lag)."""
        self.wait_for(lambda: self.states and self.states[-1][0] >= k, timeout,
                      'no state of period %d' % k)

    def event(self, kind, leg=None, since=0):
        """The first event of ``kind`` (for ``leg``) from index ``since`` of the events."""
        return next((e for e in self.events[since:] if e['event'] == kind
                     and (leg is None or e['leg'] == leg)), None)

    def wait_for(self, pred, timeout, what):
        """Spin until ``pred()``; fails with ``what`` and the last events after
        ``timeout`` seconds."""
        t0 = time.monotonic()
        while not pred():
            assert time.monotonic() - t0 < timeout, '%s; safety events: %s' % (
                what, self.events[-10:])
            self.ex.spin_once(timeout_sec=0.05)
