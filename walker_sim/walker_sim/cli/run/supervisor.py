"""The supervisor of a `cpgwalk run`: bring-up, follow, finish.

:meth:`Supervisor.run` starts the :class:`~.processes.Graph` of a plan, waits until every
node is visible to the watcher, drives the lifecycle transitions with ``--lifecycle``,
follows the run until walker_sim ends, a node dies or a signal comes, collects the last
strides, stops every process and returns an :class:`Outcome`. The watcher (an rclpy node,
``.watcher.Watcher``) and the executor that spins it are passed in, so this module imports
no ROS itself.
"""

import dataclasses
import signal
import sys
import time
from typing import Dict, List, Optional, Tuple

from cpgwalk_common import exit_codes
from walker_sim.cli.run import deploy, lifecycle_manager, report
from walker_sim.cli.run.plan import COMPOSED, NODE_NAMES, Plan
from walker_sim.cli.run.processes import Child, Graph


@dataclasses.dataclass
class Outcome:
    """How one run ended."""

    code: int = exit_codes.OK
    walks: bool = True          # False: the walker fell or stalled (code NO_GAIT)
    reason: str = ''
    wall_seconds: float = 0.0
    cpu_mark: Dict[str, float] = dataclasses.field(default_factory=dict)  # at stride 1
    cpu_mark_time: Optional[float] = None   # monotonic time of that mark
    cpu_end_time: Optional[float] = None    # the last CPU sample while walker_sim ran
    failed: Optional[str] = None            # the node that died, if one did
    outages: List[dict] = dataclasses.field(default_factory=list)   # --respawn
    lifecycle: List[dict] = dataclasses.field(default_factory=list)  # --lifecycle: steps
    rt_priority: Dict[str, Optional[int]] = dataclasses.field(default_factory=dict)


class NodeDied(Exception):
    """A child exited (``why``: what the message adds to its exit code)."""

    def __init__(self, child, why: str = ''):
        super().__init__(child.name)
        self.child = child
        self.why = why


class Interrupted(Exception):
    """SIGINT or SIGTERM came: stop the graph."""


class Supervisor:
    """Starts the graph of a plan, follows it with the watcher, stops it: :meth:`run`."""

    OUTCOME_WAIT = 2.0      # s to wait for walker_sim's outcome after it exited
    METRICS_WAIT = 1.5      # s without a new stride before the last ones count as in

    def __init__(self, plan: Plan, watcher, executor, graph: Graph, say, link=None):
        self.plan, self.watcher, self.executor, self.graph = plan, watcher, executor, graph
        self.link = link            # --split-hosts: the link (its cut is driven from here)
        self.say = say
        self.signals: List[int] = []
        self.outcome = Outcome()
        self.respawner = None
        self.manager = None         # --lifecycle: the transitions (lifecycle_manager)

    def on_signal(self, signum, frame) -> None:
        self.signals.append(signum)

    def run(self) -> Outcome:
        """Start, connect, follow until the end, stop every process; the Outcome."""
        # our own handlers (also when started with SIGINT ignored, as a background job of
        # a non-interactive shell is): stop the graph cleanly on Ctrl-C and on SIGTERM
        old_term = signal.signal(signal.SIGTERM, self.on_signal)
        old_int = signal.signal(signal.SIGINT, self.on_signal)
        out = self.outcome
        t_wall = time.monotonic()
        if self.plan.respawn:
            self.respawner = deploy.Respawner(self.graph, self.watcher, self.say, t_wall)
        try:
            self.check_domain_is_ours()
            self.graph.start()
            self.wait_connected()
            if self.plan.managed:
                self.bring_up()
            for line in report.start_lines(self.plan, self.plan.warmup):
                self.say(line)
            out.walks, out.reason = self.follow()
            if not out.walks:
                out.code = exit_codes.NO_GAIT
            self.finish()
        except NodeDied as e:
            self.node_died(e)
        except Interrupted:
            out.code, out.reason = exit_codes.INTERRUPTED, 'interrupted'
            self.say('interrupted: stopping the graph')
        except lifecycle_manager.TransitionFailed as e:
            self.transition_failed(e)
        except RuntimeError as e:
            out.code, out.reason = exit_codes.NOT_CONNECTED, str(e)
            print('cpgwalk: error: %s' % e, file=sys.stderr)
        finally:
            if self.manager is not None:
                self.bring_down()
            self.graph.stop()
            signal.signal(signal.SIGTERM, old_term)
            signal.signal(signal.SIGINT, old_int)
        out.wall_seconds = time.monotonic() - t_wall
        if self.respawner is not None:
            self.respawner.poll()
            out.outages = [o.as_dict() for o in self.respawner.outages]
        return out

    # -- --lifecycle (run.lifecycle_manager) ---------------------------------------------
    def _spin_checked(self, timeout: float) -> None:
        self.spin(timeout)
        dead = self.graph.dead()
        if dead is not None:
            raise NodeDied(dead)

    def bring_up(self) -> None:
        """Configure and activate the managed nodes (lifecycle_manager.UP); with a
        recorder, once it listens to their transition events. The transitions are on the
        console with --lifecycle (with --record alone they are the run's own business)."""
        if self.plan.record:
            self.wait_recorder_listens(['/%s/transition_event' % n
                                        for n in lifecycle_manager.MANAGED])
        self.manager = lifecycle_manager.LifecycleManager(
            self.watcher, self._spin_checked, self.plan.connect_timeout)
        try:
            self.manager.up(self.say if self.plan.lifecycle else None)
        finally:
            self.outcome.lifecycle = [s.as_dict() for s in self.manager.steps]

    MATCH_SETTLE = 0.5      # s after the recorder's subscriptions are seen in the graph

    def wait_recorder_listens(self, topics: List[str]) -> None:
        """Until the recorder subscribes to every one of ``topics`` (it finds topics as
        they appear), then MATCH_SETTLE more: the graph shows a subscription when its
        announcement has reached this process; the publishers' processes match it from
        the same announcement, at about the same time."""
        t0 = time.monotonic()
        while True:
            missing = [t for t in topics if not any(
                i.node_name == 'recorder'
                for i in self.watcher.get_subscriptions_info_by_topic(t))]
            if not missing:
                break
            if time.monotonic() - t0 > self.plan.connect_timeout:
                raise RuntimeError('the recorder did not subscribe to %s within %g s'
                                   % (', '.join(missing), self.plan.connect_timeout))
            self._spin_checked(0.05)
        t1 = time.monotonic()
        while time.monotonic() - t1 < self.MATCH_SETTLE:
            self._spin_checked(0.05)

    def _alive(self, name: str) -> bool:
        c = self.graph.get(name) or self.graph.get(COMPOSED)
        return c is not None and c.proc.poll() is None

    def bring_down(self) -> None:
        """Deactivate what is still active (lifecycle_manager.DOWN), once; a failure is
        an error line, and the exit code when the run had none."""
        m, self.manager = self.manager, None
        if m is None:
            return
        m.spin = lambda t: self.executor.spin_once(timeout_sec=t)     # signals or not
        failures = m.down(self._alive, min(5.0, self.plan.connect_timeout),
                          self.say if self.plan.lifecycle else None)
        self.outcome.lifecycle = [s.as_dict() for s in m.steps]
        for f in failures:
            print('cpgwalk: error: %s' % f, file=sys.stderr)
        if failures and self.outcome.code == exit_codes.OK:
            self.outcome.code = exit_codes.TRANSITION_FAILED
            self.outcome.reason = failures[0]

    def transition_failed(self, e) -> None:
        """A transition of the start-up failed: the reason, with the node's own error
        line when its log has one."""
        out = self.outcome
        out.code, out.failed = exit_codes.TRANSITION_FAILED, e.node
        lines = [ln for ln in self.graph.tail(e.node, 50).splitlines()
                 if 'failed' in ln or 'error' in ln.lower()]
        out.reason = str(e) + ('; %s says: %s' % (e.node, lines[-1].strip()) if lines else '')
        print('cpgwalk: error: %s' % out.reason, file=sys.stderr)

    def node_died(self, e: NodeDied) -> None:
        """A node exited: it refused its parameters (BAD_ARGUMENTS: a bad value, e.g. from
        --set, that only the node could judge) or died (NODE_DIED, with its log's tail)."""
        c, out = e.child, self.outcome
        out.failed = c.name
        if c.proc.returncode == exit_codes.BAD_ARGUMENTS:
            lines = [ln for ln in self.graph.tail(c.name, 50).splitlines() if ': error: ' in ln]
            out.code = exit_codes.BAD_ARGUMENTS
            out.reason = 'node %s refused its parameters: %s' % (
                c.name, lines[-1].split(': error: ', 1)[1] if lines else 'see %s' % c.log_path)
            print('cpgwalk: error: %s' % out.reason, file=sys.stderr)
            return
        out.code = exit_codes.NODE_DIED
        out.reason = 'node %s exited with code %s%s' % (c.name, c.proc.returncode, e.why)
        print('cpgwalk: error: %s; last lines of its log (%s):\n%s'
              % (out.reason, c.log_path, self.graph.tail(c.name)), file=sys.stderr)

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)
        if self.signals:
            raise Interrupted()

    def check_domain_is_ours(self) -> None:
        """Nodes of ours already on this domain would mix with the new ones."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.5:
            self.spin(0.05)
        clash = [n for n in NODE_NAMES + ('recorder',) if n in self.watcher.node_names()]
        if clash:
            raise RuntimeError('domain %d already has nodes named %s; stop them or use '
                               'another ROS_DOMAIN_ID' % (self.plan.domain, ', '.join(clash)))

    def wait_connected(self) -> None:
        """Until every node is visible in the graph; prints them with their PIDs."""
        t0 = time.monotonic()
        while True:
            self.spin(0.1)
            names = self.watcher.node_names()
            if all(n in names for n in self.plan.expected):
                self.say('graph connected: %s' % ', '.join(
                    '%s (pid %d)' % (c.name, c.proc.pid) for c in self.graph.children))
                return
            dead = self.graph.dead()
            if dead is not None and dead.name in ('walker_sim', COMPOSED):
                return      # the walk ended before the names came: follow() judges it
            if dead is not None:
                raise NodeDied(dead)
            if time.monotonic() - t0 > self.plan.connect_timeout:
                missing = [n for n in self.plan.expected if n not in names]
                raise RuntimeError('the graph did not connect within %g s: missing %s'
                                   % (self.plan.connect_timeout, ', '.join(missing)))

    def follow(self) -> Tuple[bool, str]:
        """Until walker_sim ends (walks, reason), a node dies or a signal comes."""
        out = self.outcome
        while True:
            self.executor.spin_once(timeout_sec=0.05)
            self.graph.sample_cpu()
            now = time.monotonic()
            if out.cpu_mark_time is None and self.watcher.strides:
                # CPU shares are measured from the first stride on
                out.cpu_mark = {c.name: c.cpu for c in self.graph.children}
                out.cpu_mark_time = now
                self.sample_priorities()
            if self.signals:
                raise Interrupted()
            if self.respawner is not None:
                self.respawner.poll()
            if self.link is not None and self.watcher.sim_time is not None:
                self.link.poll(self.watcher.sim_time - (self.plan.warmup or 0.0), self.say)
            dead = self.graph.dead()
            if dead is None:
                continue
            if dead.name not in ('walker_sim', COMPOSED):
                if self.respawner is not None and self.respawner.revive(dead):
                    continue
                raise NodeDied(dead)
            out.cpu_end_time = now       # the CPU shares count until walker_sim ended
            if not out.rt_priority:      # it ended before the first stride
                self.sample_priorities()
            return self.walker_ended(dead)

    def sample_priorities(self) -> None:
        """What SCHED_FIFO priority each loop node's loop thread runs at (read from the
        kernel once they all spin: at the first stride)."""
        for name in deploy.LOOP_NODES:
            c = self.graph.get(name) or self.graph.get(COMPOSED)
            self.outcome.rt_priority[name] = (None if c is None or c.proc.poll() is not None
                                              else deploy.sched_priority(c.proc.pid))

    def walker_ended(self, child: Child) -> Tuple[bool, str]:
        """walker_sim exited: finished (exit 0), or fell or stalled (NO_GAIT, or the old
        code 3, with the outcome it published); anything else is a node that died."""
        rc = child.proc.returncode
        if rc == exit_codes.OK:
            return True, ''
        if rc == exit_codes.NOT_VALID:      # it walked, but too many deadline misses
            self.outcome.code = exit_codes.NOT_VALID
            return True, ''
        if rc in (exit_codes.NO_GAIT, exit_codes.NODE_DIED):
            t0 = time.monotonic()      # its last diagnostics may still be on their way
            while self.watcher.walker_outcome is None and \
                    time.monotonic() - t0 < self.OUTCOME_WAIT:
                self.spin(0.05)
            ended = self.watcher.walker_outcome
            if ended is not None:
                return False, ended.reason
            raise NodeDied(child, ' without reporting why the walk ended')
        raise NodeDied(child)

    def finish(self) -> None:
        """Collect the last strides' metrics, then stop the recorder (it closes the bag)."""
        t0 = time.monotonic()
        n = len(self.watcher.strides)
        while time.monotonic() - t0 < self.METRICS_WAIT:
            self.spin(0.05)
            if len(self.watcher.strides) != n:
                n, t0 = len(self.watcher.strides), time.monotonic()
        if self.plan.record:
            if self.manager is not None:    # the deactivations go into the bag too
                self.bring_down()
                t1 = time.monotonic()
                while time.monotonic() - t1 < self.MATCH_SETTLE:
                    self.spin(0.05)
            rc = self.graph.stop_one('recorder')
            if rc != exit_codes.OK:
                raise NodeDied(self.graph.get('recorder'))
