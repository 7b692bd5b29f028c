"""The node graph as child processes of a test: `cpgwalk run` (:class:`Run`), the PIDs of
its nodes, and the processes of this workspace still running.

Every process is started in a process group of its own and ended by its PID (never by
name: other people's graphs run on this host too), on the domain the test leased
(:mod:`helpers.domains`). :func:`graph_slot` keeps realtime runs apart from other graphs.
"""

import contextlib
import fcntl
import os
import signal
import subprocess
import time

from .domains import LOCK_DIR, env_for
from .paths import CPGWALK, ROOT


class Run:
    """`cpgwalk run ARGS` on ``domain`` as a child process (own process group), with the
    output lines read so far."""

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
        """(exit code, stdout, stderr) once it has ended; killed after ``timeout`` s."""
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
    """{node: pid} from the 'graph connected: ...' line `cpgwalk run` prints (on stdout:
    a run without --json); the lines before it are read and dropped."""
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


def pid_of(domain, node):
    """The PID of the one process running ``node`` on ``domain`` (its command line names
    the node, its environment the domain)."""
    out = subprocess.run(['pgrep', '-f', '__node:=%s' % node], capture_output=True,
                         text=True).stdout.split()
    pids = []
    for p in out:
        try:
            with open('/proc/%s/environ' % p, 'rb') as fh:
                env = fh.read().split(b'\0')
        except OSError:
            continue            # gone meanwhile (or pgrep itself)
        if ('ROS_DOMAIN_ID=%d' % domain).encode() in env:
            pids.append(int(p))
    assert len(pids) == 1, out
    return pids[0]


#: The environment variable that marks the processes a test process started (and what
#: they started in turn): its value is the PID of that pytest process (an xdist worker).
OWNER = 'CPGWALK_TEST_OWNER'


def mark_owner():
    """Mark this process's future children as its own (conftest does this at start-up),
    so :func:`node_processes` tells them from those of another xdist worker or session."""
    os.environ[OWNER] = str(os.getpid())


def node_processes(root=ROOT):
    """PIDs of processes running one of this workspace's installed executables that this
    test process (or a child of it) started."""
    mark = os.path.join(root, 'install') + os.sep
    owner = ('%s=%s' % (OWNER, os.environ.get(OWNER, os.getpid()))).encode()
    out = []
    for pid in os.listdir('/proc'):
        if not pid.isdigit():
            continue
        try:
            with open('/proc/%s/cmdline' % pid, 'rb') as fh:
                cmd = fh.read().split(b'\0')
            if not any(part.decode(errors='replace').startswith(mark) for part in cmd):
                continue
            with open('/proc/%s/environ' % pid, 'rb') as fh:
                env = fh.read().split(b'\0')
        except OSError:
            continue        # gone, or not ours to read
        if owner in env:
            out.append(int(pid))
    return out


def wait_no_new_nodes(before, timeout=10.0):
    """Fail if processes of this workspace other than ``before`` still run ``timeout``
    seconds from now (they are given that long to exit)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        left = set(node_processes()) - before
        if not left:
            return
        time.sleep(0.2)
    raise AssertionError('node processes left behind: %s' % sorted(left))


@contextlib.contextmanager
def graph_slot(exclusive, timeout=1200.0):
    """Hold this host's graph slot for the block: shared among lockstep graph tests, all of
    it for a realtime one (``exclusive``), so a realtime run's deadlines never compete
    with another graph of these tests, in this session or another. Waits at most
    ``timeout`` s, then goes on without it (a stuck holder must not stop the suite)."""
    os.makedirs(LOCK_DIR, exist_ok=True)
    fd = os.open(os.path.join(LOCK_DIR, 'graph.lock'), os.O_RDWR | os.O_CREAT, 0o666)
    try:
        how = (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            try:
                fcntl.flock(fd, how)
                break
            except BlockingIOError:
                time.sleep(0.2)
        yield
    finally:
        os.close(fd)


def assert_lockstep_held_nothing_closed_loop(g, warmup):
    """A lockstep run's result ``g`` (`cpgwalk run --json`) held no command in its closed
    loop: the strides' own counts are zero, and every command held (walker_sim's total,
    which includes the open-loop warm start) was reported stale before ``warmup`` [s].

    In the warm start the moments are not applied, so a held command there changes
    nothing; on a loaded host the first samples of a run can reach a CPG late (its
    transport still connecting) by more than stale_timeout."""
    assert g['walks'] and g.get('valid', True), g.get('invalid_reason')
    assert sum(s['deadline_misses'] for s in g['strides']) == 0, g['strides']
    held = [d for d in g['diagnostics'] if 'stale command' in d]
    assert held or g['deadline_misses'] == 0, g
    for d in held:
        assert float(d.split('(t = ')[1].split(' s)')[0]) < warmup, (d, g['diagnostics'])
