"""The processes of a `cpgwalk run` (no ROS): started from the plan, watched, sampled for
CPU time, stopped.

Each child runs in a process group of its own (``start_new_session``), its output in
``<log_dir>/<name>.log``; stopping is SIGINT to every group, then SIGTERM, then SIGKILL.
"""

import dataclasses
import os
import signal
import subprocess
import time
from typing import List, Optional

from walker_sim.cli.run.plan import COMPOSED, Plan
from walker_sim.cli.workspace import executable


@dataclasses.dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: str
    cpu: float = 0.0      # CPU seconds used, last sampled while it ran
    cmd: Optional[List[str]] = None     # its command line (a respawn runs it again)


class Graph:
    """The processes of one run (the four nodes, and the recorder with --record)."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.children: List[Child] = []

    def start(self):
        os.makedirs(self.plan.log_dir, exist_ok=True)
        if self.plan.record and os.path.exists(self.plan.recorder_report):
            os.unlink(self.plan.recorder_report)    # a reused --log-dir: not the old counts
        for name, pkg, exe, extra in self.plan.nodes():
            path = executable(pkg, exe)
            if not os.access(path, os.X_OK):
                raise RuntimeError('%s is not installed at %s; run scripts/setup' % (name, path))
            cmd = [path, '--ros-args', '-r', '__node:=%s' % name]
            if self.plan.params_file:
                cmd += ['--params-file', self.plan.params_file]
            cmd += extra
            if name == COMPOSED:        # its --node blocks carry the per-node arguments
                cmd = [path] + extra
            cmd = self.plan.prefix.get(name, []) + cmd     # --split-hosts: its host
            log = os.path.join(self.plan.log_dir, name + '.log')
            # no preexec_fn: forking with DDS threads running may deadlock in the child;
            # the node sets its parent-death signal itself (node_main, CPGWALK_PARENT_PID)
            with open(log, 'wb') as fh:
                proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, env=self.plan.env,
                                        start_new_session=True)
            self.children.append(Child(name, proc, log, cmd=cmd))

    def sample_cpu(self) -> None:
        """Remember each running child's CPU seconds (user + system, from /proc)."""
        tick = os.sysconf('SC_CLK_TCK')
        for c in self.children:
            try:
                with open('/proc/%d/stat' % c.proc.pid) as fh:
                    fields = fh.read().rsplit(')', 1)[1].split()
                c.cpu = (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError):
                pass

    def dead(self) -> Optional[Child]:
        for c in self.children:
            if c.proc.poll() is not None:
                return c
        return None

    def stop_one(self, name, grace: float = 10.0) -> Optional[int]:
        """SIGINT one child and wait for it (SIGKILL after ``grace`` s); its exit code."""
        c = self.get(name)
        if c is None:
            return None
        if c.proc.poll() is None:
            try:
                os.killpg(c.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                c.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.wait()
        return c.proc.returncode

    def get(self, name) -> Optional[Child]:
        return next((c for c in self.children if c.name == name), None)

    def stop(self, grace: float = 5.0) -> None:
        """SIGINT to every process group, then SIGTERM, then SIGKILL; waits for all."""
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 2.0),
                          (signal.SIGKILL, 2.0)):
            alive = [c for c in self.children if c.proc.poll() is None]
            if not alive:
                break
            for c in alive:
                try:
                    os.killpg(c.proc.pid, sig)
                except ProcessLookupError:
                    pass
            t0 = time.monotonic()
            while time.monotonic() - t0 < wait and any(c.proc.poll() is None for c in alive):
                time.sleep(0.05)
        for c in self.children:      # also whatever the nodes started themselves
            try:
                os.killpg(c.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            c.proc.wait()

    def tail(self, name, n=15) -> str:
        c = self.get(name)
        if c is None:
            return ''
        try:
            with open(c.log_path, 'rb') as fh:
                lines = fh.read().decode(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join(lines[-n:])
