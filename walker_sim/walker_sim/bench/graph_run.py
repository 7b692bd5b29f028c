"""One `cpgwalk run` for a benchmark: the node graph as a subprocess, its ``--json`` result.

Every benchmark that measures the graph starts it through :func:`graph_run`: the
workspace's ``scripts/cpgwalk run --json`` in a process group of its own, with the warm
start given and no validity threshold on deadline misses (a benchmark measures the misses,
it does not judge them). The run takes a free domain itself, unless the benchmark watches
it (``on_started``): then a free domain is picked here, given to the run, and the first
stride on its ``/gait/metrics`` calls ``on_started()``.
"""

import contextlib
import json
import os
import signal
import subprocess
import tempfile


def cpgwalk_script() -> str:
    """``scripts/cpgwalk`` of this workspace (``$CPGWALK_ROOT``, else from this file)."""
    root = os.environ.get('CPGWALK_ROOT') or os.path.dirname(os.path.dirname(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    return os.path.join(root, 'scripts', 'cpgwalk')


def graph_run(mode, duration, warmup, extra=(), *, record=None, on_started=None,
              log_base=None, accept=(0,), timeout=900.0):
    """`cpgwalk run --mode MODE --duration D --json` with walker_sim's warm start ``warmup``
    [s] and the arguments ``extra``; returns (exit code, its JSON object).

    :param record: a new bag folder for ``--record`` (the recorder as a fifth process).
    :param on_started: ``() -> None``, called at the run's first stride (the loop is
        closed and running), so that a measurement beside the graph covers its interval.
    :param log_base: keep the run's stdout and stderr in ``log_base + '.json'`` and
        ``'.log'`` (default: a temporary folder, removed).
    :param accept: the exit codes that are a measurement (None: any, if it printed its
        result); another raises RuntimeError with the end of the run's stderr.
    :param timeout: seconds (None: no limit); the run is stopped (SIGTERM) past it, or
        when the caller is interrupted.
    """
    cmd = [cpgwalk_script(), 'run', '--mode', mode, '--duration', repr(float(duration)),
           '--set', 'walker_sim.warmup=%r' % float(warmup),
           '--set', 'walker_sim.max_miss_fraction=1.0', '--json'] + list(extra)
    if record:
        cmd += ['--record', record]
    env = dict(os.environ)
    domain = None
    if on_started is None:
        env.pop('ROS_DOMAIN_ID', None)          # the run finds a free one itself
    else:
        from cpgwalk_common.ros.domain import free_domain
        domain = free_domain()
        env['ROS_DOMAIN_ID'] = str(domain)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    with contextlib.ExitStack() as stack:
        if log_base is None:
            log_base = os.path.join(stack.enter_context(
                tempfile.TemporaryDirectory(prefix='cpgwalk-bench-run-')), 'run')
        with open(log_base + '.json', 'w') as out, open(log_base + '.log', 'w') as err:
            proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env,
                                    start_new_session=True)
            try:
                if on_started is not None:
                    _wait_first_stride(proc, domain, on_started)
                proc.wait(timeout=timeout)
            finally:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGTERM)
                    proc.wait()
        with open(log_base + '.json') as fh:
            text = fh.read()
        with open(log_base + '.log') as fh:
            log = fh.read()
    code = proc.returncode
    if (accept is not None and code not in accept) or not text.strip():
        # (the orchestrator's own error lines first: a node's log tail can push them out)
        errors = [ln for ln in log.splitlines() if ln.startswith('cpgwalk: error:')]
        raise RuntimeError('%s failed (%d): %s' % (' '.join(cmd[1:]), code,
                                                  '\n'.join(errors + [log[-3000:]])))
    return code, json.loads(text)


def _wait_first_stride(proc, domain, on_started) -> None:
    """Until the run's first stride on ``domain`` (then ``on_started()``) or its end."""
    import rclpy
    from cpg_msgs.msg import GaitMetrics
    from rclpy.executors import SingleThreadedExecutor
    from cpgwalk_common.ros.qos import latched_qos
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('cpgwalk_bench', context=ctx)
    got = []
    node.create_subscription(GaitMetrics, '/gait/metrics', got.append, latched_qos())
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        while not got and proc.poll() is None:
            ex.spin_once(timeout_sec=0.1)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    if got:
        on_started()


def cpu_share_text(share: dict) -> str:
    """A run's ``cpu_share`` (node -> share of one core) as 'name 12 %, ...'."""
    return ', '.join('%s %.0f %%' % (k, 100 * v) for k, v in share.items())
