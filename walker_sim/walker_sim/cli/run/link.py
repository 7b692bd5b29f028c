"""The emulated link of `cpgwalk run --split-hosts` (no ROS): the three namespaces, the
veth pairs, the relay process, the cut, and this process's own move into the plant's
namespace and back (:mod:`.split_hosts` says what and why)."""

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from typing import List, Optional

from walker_sim.cli.run import split_hosts as sh

CLONE_NEWNET = 0x40000000
#: the relay's SCHED_FIFO priority, in both modes: the emulated wire must not stall when
#: the machine is busy (a real link does not wait for a CPU; at 60, above the loop nodes,
#: it still fell 54 ms behind once a second on a machine at a load of 15, other realtime
#: jobs among it); it is light (it only copies frames), so it takes little from the rest
RELAY_PRIORITY = 95


def _setns(fd: int) -> None:
    """This thread into the network namespace of ``fd`` (Python 3.11 has no os.setns)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, CLONE_NEWNET) != 0:
        e = ctypes.get_errno()
        raise OSError(e, 'setns: %s' % os.strerror(e))


class Link:
    """The two hosts and the link of one run: :meth:`open` builds them, :meth:`close`
    removes everything (idempotent; also after a failure half-way)."""

    def __init__(self, spec: sh.LinkSpec, log_dir: str, mode: str, priority: int = 0,
                 pid: Optional[int] = None):
        self.spec, self.log_dir, self.mode = spec, log_dir, mode
        self.ns = sh.names(os.getpid() if pid is None else pid)
        self.priority = RELAY_PRIORITY
        self.relay: Optional[subprocess.Popen] = None
        self.stats_file = os.path.join(log_dir, 'link_relay.json')
        self._home: Optional[int] = None        # our own namespace while we are away
        self.made: List[str] = []
        self.cut_down: Optional[float] = None   # monotonic time the link went down
        self.cut_up: Optional[float] = None
        self.cut_sim: Optional[float] = None    # closed-loop sim time it went down

    # -- building and removing ----------------------------------------------------------
    def open(self) -> None:
        sh.remove_stale()
        p, c, lk = self.ns['plant'], self.ns['control'], self.ns['link']
        for name in (p, c, lk):
            sh._ip('netns', 'add', name)
            self.made.append(name)
            sh._ip('-n', name, 'link', 'set', 'lo', 'up')
        for host, end, addr in ((p, 'lp', sh.PLANT_ADDR), (c, 'lc', sh.CONTROL_ADDR)):
            sh._ip('link', 'add', end, 'netns', lk, 'type', 'veth', 'peer', 'name', 'eth0',
                   'netns', host)
            sh._ip('-n', host, 'addr', 'add', '%s/24' % addr, 'dev', 'eth0')
            sh._ip('-n', host, 'link', 'set', 'eth0', 'up')
            sh._ip('-n', host, 'route', 'add', '224.0.0.0/4', 'dev', 'eth0')   # discovery
            sh._ip('-n', lk, 'link', 'set', end, 'promisc', 'on', 'up')
            r = subprocess.run(['ip', 'netns', 'exec', host, sys.executable, '-m',
                                'walker_sim.cli.run.link_relay', '--tx-checksum-off', 'eth0'],
                               capture_output=True, text=True, env=self._env())
            if r.returncode != 0:
                raise RuntimeError('turning off the checksum offload of %s eth0 failed: %s'
                                   % (host, r.stderr.strip()[-300:]))
        self._start_relay()

    def _start_relay(self) -> None:
        s = self.spec
        cmd = ['ip', 'netns', 'exec', self.ns['link'], sys.executable, '-m',
               'walker_sim.cli.run.link_relay', '--a', 'lp', '--b', 'lc',
               '--delay-ms', repr(s.delay_ms), '--jitter-ms', repr(s.jitter_ms),
               '--loss-percent', repr(s.loss_percent), '--priority', str(self.priority),
               '--stats', self.stats_file]
        for f in (self.stats_file, self.stats_file + '.ready'):
            if os.path.exists(f):
                os.unlink(f)
        log = open(os.path.join(self.log_dir, 'link_relay.log'), 'wb')
        try:
            self.relay = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, start_new_session=True,
                                          env=self._env())
        finally:
            log.close()
        t0 = time.monotonic()
        while not os.path.exists(self.stats_file + '.ready'):
            if self.relay.poll() is not None or time.monotonic() - t0 > 20.0:
                raise RuntimeError('the link relay did not start (see %s)' % os.path.join(
                    self.log_dir, 'link_relay.log'))
            time.sleep(0.05)

    @staticmethod
    def _env() -> dict:
        return dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))

    def close(self) -> dict:
        """Stop the relay (its counts), come home, remove the namespaces; the counts."""
        stats = {}
        self.leave()
        if self.relay is not None and self.relay.poll() is None:
            os.killpg(self.relay.pid, signal.SIGTERM)
            try:
                self.relay.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                os.killpg(self.relay.pid, signal.SIGKILL)
                self.relay.wait()
        try:
            with open(self.stats_file) as fh:
                stats = json.load(fh)
        except (OSError, ValueError):
            pass
        for name in reversed(self.made):
            sh._ip('netns', 'del', name, check=False)
        self.made = []
        return stats

    # -- this process in the plant's namespace -------------------------------------------
    def enter(self) -> None:
        """Move this thread (and the threads it starts from now: rclpy's) to the plant.
        With a cut in realtime mode it also takes SCHED_FIFO 1, the lowest realtime
        priority: the cut is timed by the /clock this thread receives, and at normal
        priority on a busy machine that clock lagged the walker's by 0.3 s (the link went
        down 0.36 s after the closed-loop second asked for). It only waits for messages;
        the loop nodes (50) and the relay (95) stay above it."""
        if self.spec.cut_at is not None and self.mode == 'realtime':
            try:
                self._sched = os.sched_getscheduler(0), os.sched_getparam(0)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            except OSError:
                self._sched = None
        self._home = os.open('/proc/thread-self/ns/net', os.O_RDONLY)
        fd = os.open('/run/netns/%s' % self.ns['plant'], os.O_RDONLY)
        try:
            _setns(fd)
        finally:
            os.close(fd)

    def leave(self) -> None:
        if getattr(self, '_sched', None):
            try:
                os.sched_setscheduler(0, *self._sched)
            except OSError:
                pass
            self._sched = None
        if self._home is None:
            return
        try:
            _setns(self._home)
        finally:
            os.close(self._home)
            self._home = None

    # -- the cut ---------------------------------------------------------------------------
    def _set(self, state: str) -> None:
        for end in ('lp', 'lc'):
            sh._ip('-n', self.ns['link'], 'link', 'set', end, state)

    def poll(self, sim_closed: Optional[float], say) -> None:
        """Take the link down at the cut's closed-loop second, up again after its wall
        seconds (called from the supervisor's loop)."""
        s = self.spec
        if s.cut_at is None or self.cut_up is not None:
            return
        now = time.monotonic()
        if self.cut_down is None and sim_closed is not None and sim_closed >= s.cut_at:
            self._set('down')
            self.cut_down, self.cut_sim = now, sim_closed
            say('link cut: down at closed-loop %.3f s for %g s' % (sim_closed, s.cut_for))
        elif self.cut_down is not None and now - self.cut_down >= s.cut_for:
            self._set('up')
            self.cut_up = now
            say('link cut: up again after %.3f s' % (now - self.cut_down))
