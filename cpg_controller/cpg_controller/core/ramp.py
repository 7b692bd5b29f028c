"""Ramped live changes of the parameters that step the hip torque (pure: no ROS import).

A live change of ``u0``, ``g_p`` or ``k_ee`` changes the CPG's output at once: the torque
steps. With a ramp time T_r the CPG node instead goes there linearly over n = round(T_r /
h) samples: the sample j of the ramp (j = 0 .. n-1, counted from the sample the change
applies from) is stepped with

    p_j = p_from + (p_to - p_from) (j + 1) / n        for p in u0, g_p, k_ee

and the last one, j = n - 1, with exactly p_to; every other field changes at once (n = 0
or 1: a step, as without a ramp). A change during a ramp starts a new ramp from the values
in use at that sample. g_d and g_i follow g_p along the ramp when they follow it (NaN).

:class:`LiveParams` is the one implementation: the CPG node asks it for the parameters of
each sample, and :func:`schedule` replays a list of changes offline into the per-period
changes ``loop.sampled.run_sampled(changes=...)`` applies, so the offline loop computes
the same numbers as the graph.

:func:`stage` is the rule for a change requested for a later sample (the node parameter
``apply_from_sample``, which `cpgwalk param set cpg_left,cpg_right` uses to change both legs
at one period): a change waits for its sample; a second request before that sample joins
it (a name given again takes its new value) and the whole change moves to the second
request's sample, so ``apply_from_sample`` alone moves a waiting change. Refused: a sample
already stepped; ``apply_from_sample`` alone when no change waits; a change for the next
sample while one waits (it would take the waiting one off its sample).
"""

import dataclasses
from typing import List, Optional, Sequence, Tuple

from cpg_controller.core.cpg_params import CpgParams

#: the parameters whose change steps the torque, ramped
RAMPED = ('u0', 'g_p', 'k_ee')


def ramp_samples(ramp_time: float, control_period: float) -> int:
    """n: the number of samples a ramp of ``ramp_time`` [s] takes at period h [s]."""
    if not ramp_time >= 0.0:
        raise ValueError('ramp_time = %r must be >= 0 s' % (ramp_time,))
    return int(round(ramp_time / control_period))


class LiveParams:
    """The CPG parameters per sample, with ramped changes (see the module docstring).

    :param params: the parameters in use before any change.
    :param n_ramp: samples per ramp (0 or 1: step changes).
    """

    def __init__(self, params: CpgParams, n_ramp: int = 0):
        self.current = params           # the parameters of the last sample asked for
        self.n_ramp = int(n_ramp)
        self._ramp: Optional[Tuple[int, CpgParams, CpgParams, int]] = None  # k0, from, to, n
        self.target = params

    @property
    def ramping(self) -> bool:
        return self._ramp is not None

    @property
    def ramp_length(self) -> int:
        """The samples of the ramp under way (1 for a step not yet applied), 0 if none."""
        return self._ramp[3] if self._ramp is not None else 0

    def change(self, k0: int, target: CpgParams) -> None:
        """From sample ``k0`` on, go to ``target`` (ramped when a ramped field changes)."""
        self.target = target
        moved = any(getattr(target, f) != getattr(self.current, f) for f in RAMPED)
        if self.n_ramp > 1 and moved:
            self._ramp = (int(k0), self.current, target, self.n_ramp)
        else:
            self._ramp = (int(k0), self.current, target, 1)

    def at(self, k: int) -> CpgParams:
        """The parameters to step sample k with (k must not go back during a ramp)."""
        if self._ramp is None:
            return self.current
        k0, p0, p1, n = self._ramp
        if k < k0:
            return self.current
        j = k - k0
        if j >= n - 1:
            self._ramp = None
            self.current = p1
            return p1
        a = (j + 1) / n
        values = {f: getattr(p0, f) + (getattr(p1, f) - getattr(p0, f)) * a for f in RAMPED}
        self.current = dataclasses.replace(p1, **values)
        return self.current


def schedule(initial: CpgParams, changes: Sequence[Tuple[int, CpgParams]], n_ramp: int,
             end: Optional[int] = None) -> List[Tuple[int, CpgParams]]:
    """Replay ``changes`` [(k0, target), ...] (sorted by k0) for one leg: the samples at
    which the parameters in use change and their new values, [(k, params), ...], as
    :class:`LiveParams` gives them in the node. ``end``: the last sample to look at
    (default: until the last ramp is done)."""
    live = LiveParams(initial, n_ramp)
    out = []
    todo = list(changes)
    k = todo[0][0] if todo else 0
    last = live.current
    while todo or live.ramping:
        if end is not None and k > end:
            break
        while todo and todo[0][0] <= k:
            live.change(*todo.pop(0))
        p = live.at(k)
        if p is not last:
            out.append((k, p))
            last = p
        k += 1
    return out


def sampled_changes(h: float, right: Sequence[Tuple[int, CpgParams]],
                    left: Sequence[Tuple[int, CpgParams]]) -> list:
    """Both legs' schedules as ``run_sampled(changes=...)`` takes them: [(t, cpg_right,
    cpg_left, None), ...] at t = k h, one entry per sample at which either leg changes."""
    by_k = {}
    for leg, sched in ((0, right), (1, left)):
        for k, p in sched:
            by_k.setdefault(k, [None, None])[leg] = p
    return [(k * h, r, lf, None) for k, (r, lf) in sorted(by_k.items())]


@dataclasses.dataclass(frozen=True)
class Staged:
    """A live change waiting for its sample: the sample it applies from, the CPG and
    reflex parameters it sets, and the names given with their values, in order."""
    sample: int
    params: object
    rparams: object
    changes: Tuple[Tuple[str, object], ...]

    @property
    def text(self) -> str:
        return ', '.join('%s = %r' % nv for nv in self.changes)


def stage(waiting: Optional[Staged], at: int, next_sample: int,
          changes: Sequence[Tuple[str, object]], params, rparams,
          last_applied: Optional[int] = None) -> Tuple[Optional[Staged], str]:
    """(the change to wait for, '') or (None, the reason it is refused): a request with
    ``changes`` [(name, value), ...] for sample ``at`` (-1: the next one), when
    ``next_sample`` is the next sample to step and ``waiting`` the change not yet applied
    (None: none). ``params``/``rparams``: the parameters with the request's values set.
    ``last_applied``: the sample the last staged change applied from (for the reason)."""
    if 0 <= at < next_sample:
        return None, ('apply_from_sample = %d is past: sample %d is next; allowed: %d or '
                      'later, or -1 (at once)' % (at, next_sample, next_sample))
    if waiting is not None and at < 0:
        if changes:         # it would take the waiting change with it, off its sample
            return None, ('a change waits for sample %d (%s): give this one with '
                          'apply_from_sample too, or set it after that sample'
                          % (waiting.sample, waiting.text))
        return waiting, ''  # nothing of its own (ramp_time alone): the change still waits
    if at >= 0 and not changes and waiting is None:
        return None, ('apply_from_sample = %d with no change of its own moves a waiting '
                      'change, and none waits%s'
                      % (at, '' if last_applied is None else
                         ' (the last one applied from sample %d)' % last_applied))
    merged = dict(waiting.changes) if waiting is not None else {}
    merged.update(changes)
    return Staged(max(at, next_sample), params, rparams, tuple(merged.items())), ''
