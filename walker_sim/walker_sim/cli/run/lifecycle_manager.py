"""`cpgwalk run --lifecycle`: the orchestrator as the graph's lifecycle manager.

The managed nodes (walker_sim, cpg_left, cpg_right) then start with ``autostart:=false``
and wait, unconfigured; `cpgwalk run` drives them through the standard services
(``/NODE/change_state``, ``/NODE/get_state``, ``lifecycle_msgs``), checking after each
transition that the node is in the state the transition leads to.

The order is the one a hardware integrator uses for a driver and its controllers:

1. configure walker_sim first: the driver (here the model, its warm start and its topics)
   must be up before anything can be commanded; it is also the slow one (the compile and
   the passive gait), so a driver that cannot come up ends the run before any controller
   is touched;
2. configure, then activate the CPGs: active, they step with every sample and are ready
   to command (the history commands go out once walker_sim listens);
3. activate walker_sim last: its loop starts, and the actuators take commands, only once
   every command source is active, so no period runs with a controller that is not there
   yet (in lockstep it would wait for it; in realtime that hip would start in the safe
   state).

At the end (walker_sim done, Ctrl-C, a failure) it deactivates in the reverse sense of
the power: walker_sim first (torque off directly, not through the command watchdog),
then the CPGs; a node that has already exited is skipped.

A transition that fails (the service answers ``success: false``, the node is not in the
expected state afterwards, or no answer within the timeout) raises
:class:`TransitionFailed`; `cpgwalk run` then stops the graph and exits with
``exit_codes.TRANSITION_FAILED`` and the node, the transition and the reason.
"""

import dataclasses
import time
from typing import Callable, Dict, List, Tuple

UP: Tuple[Tuple[str, str], ...] = (
    ('walker_sim', 'configure'), ('cpg_left', 'configure'), ('cpg_right', 'configure'),
    ('cpg_left', 'activate'), ('cpg_right', 'activate'), ('walker_sim', 'activate'))
DOWN: Tuple[Tuple[str, str], ...] = (
    ('walker_sim', 'deactivate'), ('cpg_left', 'deactivate'), ('cpg_right', 'deactivate'))
MANAGED = ('walker_sim', 'cpg_left', 'cpg_right')
#: the state each transition leads to
GOAL = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive'}


class TransitionFailed(Exception):
    """A lifecycle transition of a node did not succeed."""

    def __init__(self, node: str, transition: str, why: str):
        super().__init__('lifecycle transition %s of %s failed: %s' % (transition, node, why))
        self.node, self.transition, self.why = node, transition, why


@dataclasses.dataclass
class Step:
    """One transition as it went: wall seconds since the manager started."""

    node: str
    transition: str
    ok: bool
    state: str            # the node's state afterwards ('' if unknown)
    started_s: float
    seconds: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


class LifecycleManager:
    """Drives the managed nodes of one run through a node of the orchestrator.

    :param node: an rclpy node (the orchestrator's watcher) to make the clients with.
    :param spin: ``spin(seconds)`` processes callbacks for at most that long (the
        supervisor's: it may raise to abort, on a signal or a dead node).
    :param timeout: seconds each transition (and each state query) may take.
    """

    def __init__(self, node, spin: Callable[[float], None], timeout: float):
        self.node, self.spin, self.timeout = node, spin, timeout
        self.t0 = time.monotonic()
        self.steps: List[Step] = []
        self._clients: Dict[Tuple[str, str], object] = {}

    def _client(self, name: str, kind: str):
        from lifecycle_msgs.srv import ChangeState, GetState
        key = (name, kind)
        if key not in self._clients:
            srv = ChangeState if kind == 'change_state' else GetState
            self._clients[key] = self.node.create_client(srv, '/%s/%s' % (name, kind))
        return self._clients[key]

    def _call(self, name: str, kind: str, request, timeout: float, what: str):
        cli = self._client(name, kind)
        t0 = time.monotonic()
        while not cli.service_is_ready():
            if time.monotonic() - t0 > timeout:
                raise TransitionFailed(name, what, 'its service /%s/%s did not appear '
                                       'within %g s' % (name, kind, timeout))
            self.spin(0.05)
        fut = cli.call_async(request)
        while not fut.done():
            if time.monotonic() - t0 > timeout:
                cli.remove_pending_request(fut)
                raise TransitionFailed(name, what, 'no answer from /%s/%s within %g s'
                                       % (name, kind, timeout))
            self.spin(0.05)
        return fut.result()

    def get_state(self, name: str, timeout: float = None) -> str:
        """The node's lifecycle state label ('unconfigured', 'inactive', 'active', ...)."""
        from lifecycle_msgs.srv import GetState
        r = self._call(name, 'get_state', GetState.Request(),
                       self.timeout if timeout is None else timeout, 'get_state')
        return r.current_state.label

    def transition(self, name: str, transition: str, timeout: float = None) -> Step:
        """Run one transition of ``name`` and check the state it leads to."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState
        timeout = self.timeout if timeout is None else timeout
        tid = getattr(Transition, 'TRANSITION_%s' % transition.upper())
        t0 = time.monotonic()
        step = Step(name, transition, False, '', t0 - self.t0, 0.0)
        self.steps.append(step)
        r = self._call(name, 'change_state',
                       ChangeState.Request(transition=Transition(id=tid)), timeout, transition)
        step.state = self.get_state(name, timeout)
        step.seconds = time.monotonic() - t0
        if not r.success:
            raise TransitionFailed(name, transition, 'the node refused it (now %s)'
                                   % step.state)
        if step.state != GOAL[transition]:
            raise TransitionFailed(name, transition, 'the node is %s afterwards, not %s'
                                   % (step.state, GOAL[transition]))
        step.ok = True
        return step

    def up(self, say=None) -> None:
        """Configure and activate every managed node in the order UP."""
        for name, transition in UP:
            step = self.transition(name, transition)
            if say:
                say('lifecycle: %s %s -> %s (%.2f s)' % (name, transition, step.state,
                                                         step.seconds))

    def down(self, alive: Callable[[str], bool], timeout: float, say=None) -> List[str]:
        """Deactivate, in the order DOWN, every node that is alive and active; the
        failures as text (the run is ending: nothing is raised)."""
        failures = []
        for name, transition in DOWN:
            if not alive(name):
                continue
            try:
                if self.get_state(name, timeout) != 'active':
                    continue
                step = self.transition(name, transition, timeout)
                if say:
                    say('lifecycle: %s %s -> %s' % (name, transition, step.state))
            except TransitionFailed as e:
                failures.append(str(e))
        return failures
