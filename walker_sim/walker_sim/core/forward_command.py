"""The plant's side of the ros2_control contract (pure: no ROS): hip efforts without stamps.

With ``command_interface:=ros2_control`` walker_sim takes each hip's effort as an effort
controller of ros2_control does (effort_controllers/JointGroupEffortController, a
forward_command_controller): a std_msgs/Float64MultiArray of one value, the joint effort
tau [N m] (tau = sign M, the convention of /joint_states' position), the newest one
applied at the start of each period and held for as long as no other comes.

* A non-finite value is dropped (the previous command stays), as the forward controller
  drops NaN and infinite values; counted (``non_finite``).
* A message of the wrong length is refused and the hip gets zero effort, as the controller
  manager deactivates a controller whose update fails and the controller writes zero;
  counted (``wrong_length``). Unlike a real controller manager, which leaves the
  controller inactive until someone activates it again, the next well-formed command is
  applied again (the simulation goes on).

Which period a command acts in, :class:`ForwardCommandBuffer` decides as the driver asks
(``core.sim_driver``; the same interface as ``core.command_buffer.CommandBuffer``):

* realtime: the first period that starts after it arrived; a period starts when its
  sample is published (ros2_control reads the state, then updates the controllers), so a
  command that comes after the sample of period k, even before the walker integrates k,
  acts from k + 1. A period whose start saw no new command holds the previous one and
  counts as a deadline miss;
* lockstep: the n-th message of a hip (n = 0, 1, ...) is the command of period n. The
  CPG node sends one for period 0 and then one in reply to each sample, so the walker
  waits, each period, for the reply to the previous sample, and computes the delayed model
  exactly (a real forward controller does not wait; this is the simulation's lockstep).

The effective feedback delay. The CPG also publishes each released command as a record on
``/cpg_<leg>/command`` (cpg_msgs/HipEffortCommand, just after the array; the n-th record
goes with the n-th array): the sample it came from and when it was received and sent. The
buffer joins them by that count (and checks that the efforts agree) and measures, for each
hip and closed-loop period k, the delay d_k = k - s_k [periods] from the sample s_k of
the command that acts in period k (a held command ages by one period per period). In
lockstep d_k = N, exactly; in realtime d_k = N when every reply made it within its
period. :meth:`delay_stats` gives its distribution. The records also give the transport
latencies of each reply (sample of period p - 1 published -> its reply, the command of
period p, received), the figures the stamped pipeline reports; their budget is one period
here, not tau_c.
"""

import math
from collections import Counter
from typing import Dict, NamedTuple, Optional, Sequence

from walker_sim.core.command_buffer import LEGS, CommandBuffer

#: what a refused message counts as
FORWARD_REFUSALS = ('non_finite', 'wrong_length')


class Record(NamedTuple):
    """One command's record (from /cpg_<leg>/command)."""

    effort: float             # M [N m]
    feedback_step: int        # the sample it came from (-1: none)
    sample_received_ns: int   # when the CPG received the sample that released it (0: none)
    published_ns: int         # when the CPG released it
    step: int = -1            # the period it was released for (its trigger: step - 1)


class ForwardCommandBuffer(CommandBuffer):
    """The hip commands of a ros2_control plant (see the module docstring).

    :param hip_moment_sign: tau = sign M (``cpg_core.HIP_MOMENT_SIGN``, +-1).
    :param lockstep: the n-th message is period n's; else the next period's.
    :param measure_from: the first period whose delay is measured (the loop closes there;
        None: none).
    """

    def __init__(self, legs: Sequence[str] = LEGS, ring: int = 10000,
                 hip_moment_sign: float = -1.0, lockstep: bool = False,
                 measure_from: Optional[int] = None):
        super().__init__(legs, ring)
        if abs(hip_moment_sign) != 1.0:
            raise ValueError('hip_moment_sign = %r; allowed: +1 or -1' % (hip_moment_sign,))
        self.sign = float(hip_moment_sign)
        self.lockstep = bool(lockstep)
        self.count = {leg: 0 for leg in self.legs}          # arrays received
        self.n_records = {leg: 0 for leg in self.legs}      # records received
        self.refused = {leg: {r: 0 for r in FORWARD_REFUSALS} for leg in self.legs}
        self.mismatched = 0       # a record whose effort is not its array's
        self._records: Dict[str, Dict[int, Record]] = {leg: {} for leg in self.legs}
        self._waiting: Dict[str, Dict[int, int]] = {leg: {} for leg in self.legs}
        self._fb: Dict[str, Dict[int, int]] = {leg: {} for leg in self.legs}
        self._acting = {leg: -1 for leg in self.legs}      # sample of the applied command
        self._acting_step = {leg: -1 for leg in self.legs}  # the period it was put for
        self._unresolved = {leg: [] for leg in self.legs}  # periods waiting for its record
        self.measure_from = measure_from
        self._last_sample = -1      # the newest sample published
        self.delays: Counter = Counter()                    # d [periods] -> leg-periods
        self.unknown = 0          # closed-loop leg-periods without a known sample

    # -- in ---------------------------------------------------------------------------------
    def record(self, leg: str, rec: Record) -> None:
        """The CPG's record of its next released command."""
        n = self.n_records[leg]
        self.n_records[leg] = n + 1
        step = self._waiting[leg].pop(n, None)
        if step is None:
            _bounded_put(self._records[leg], n, rec)
            return
        # its array came first (the CPG sends the array, then the record): the sample
        # behind it, and its latencies while it waits to be applied
        if self._resolve(leg, step, rec.feedback_step):
            return                  # (already applied)
        _bounded_put(self._fb[leg], step, rec.feedback_step)
        pending = self._pending[leg].get(step)
        trigger = _trigger(rec)
        if pending is not None and trigger >= 0:
            self._pending[leg][step] = pending._replace(
                feedback_step=trigger, sample_received_ns=rec.sample_received_ns,
                published_ns=rec.published_ns)

    def array(self, leg: str, values, received_ns: int, next_period: int) -> Optional[str]:
        """A Float64MultiArray for ``leg`` arrived at ``received_ns``, the walker's first
        period not yet applied being ``next_period``; None when taken, else the refusal
        (counted; wrong_length puts zero effort in its place)."""
        n = self.count[leg]
        self.count[leg] = n + 1
        # realtime: a period starts with its sample (ros2_control reads the state, then
        # updates the controllers): what comes after the sample of next_period went out
        # acts from the period after it
        step = n if self.lockstep else max(next_period, self._last_sample + 1)
        rec = self._records[leg].pop(n, None)
        why = None
        if len(values) != 1:
            why, tau = 'wrong_length', 0.0
        else:
            tau = float(values[0])
            if not math.isfinite(tau):
                self.refused[leg]['non_finite'] += 1
                return 'non_finite'
        m = self.sign * tau          # back to M (exact: sign is +-1)
        if rec is not None and why is None and rec.effort != m:
            self.mismatched += 1
            rec = None
        if why is not None:
            self.refused[leg][why] += 1
            rec = None                # the zero in its place came from no sample
        if rec is None:
            if why is None:
                _bounded_put(self._waiting[leg], n, step)
            self.put(leg, step, m, -1, 0, received_ns, received_ns, next_period)
        else:
            _bounded_put(self._fb[leg], step, rec.feedback_step)
            # the latencies are the reply's: from the sample that released it (the
            # buffer's round trip is then sent -> received against a budget of one period)
            trigger = _trigger(rec)
            self.put(leg, step, m, trigger, rec.sample_received_ns if trigger >= 0 else 0,
                     rec.published_ns, received_ns, next_period)
        self.lookahead = 1          # released one period ahead: never wait further
        return why

    def sample_published(self, k: int, wall_ns: int) -> None:
        super().sample_published(k, wall_ns)
        self._last_sample = k

    def skip(self, leg: str) -> None:
        """An array for ``leg`` refused before it got here (by the safety layer): it
        still counts, so that the next one is the next period's (lockstep) and the
        records stay joined."""
        n = self.count[leg]
        self.count[leg] = n + 1
        self._records[leg].pop(n, None)

    # -- out --------------------------------------------------------------------------------
    def take(self, leg: str, k: int):
        a = super().take(leg, k)
        if a.fresh:     # the sample behind the new command: known, none (-1), or None:
            # its record has not come yet (the periods wait for it in _unresolved)
            self.unknown += len(self._unresolved[leg])
            self._unresolved[leg] = []
            self._acting[leg] = self._fb[leg].pop(k, None)
            self._acting_step[leg] = k
        if self.measure_from is not None and k >= self.measure_from:
            s = self._acting[leg]
            if s is None:
                if len(self._unresolved[leg]) < KEEP:
                    self._unresolved[leg].append(k)
                else:
                    self.unknown += 1
            elif s >= 0:
                self.delays[k - s] += 1
            else:
                self.unknown += 1
        return a

    def _resolve(self, leg: str, step: int, fb: int) -> bool:
        """A late record for the command applied now (put for ``step``): count the
        periods it has acted in so far; False when it is not the one applied."""
        if self._acting_step[leg] != step or self._acting[leg] is not None:
            return False
        self._acting[leg] = fb
        for k in self._unresolved[leg]:
            if fb >= 0:
                self.delays[k - fb] += 1
            else:
                self.unknown += 1
        self._unresolved[leg] = []
        return True

    def drop(self, k: int) -> None:
        super().drop(k)
        for leg in self.legs:
            self._fb[leg].pop(k, None)

    def delay_stats(self, control_period: float) -> Dict[str, float]:
        """The effective feedback delay over the measured leg-periods: min, p50, p99 and
        max [ms], and how many leg-periods it is of (``n``; ``unknown``: those whose
        command's sample is not known); NaN when none."""
        n = sum(self.delays.values())
        out = {'n': n, 'unknown': self.unknown + sum(len(u) for u in
                                                    self._unresolved.values())}
        for key, q in (('min', 0.0), ('p50', 0.5), ('p99', 0.99), ('max', 1.0)):
            out[key] = (1e3 * control_period * quantile(self.delays, q) if n
                        else math.nan)
        return out


#: how many unmatched records, arrays or sample steps are kept per hip (a plant whose CPG
#: sends no records must not grow without bound)
KEEP = 4096


def _trigger(rec: Record) -> int:
    """The sample whose arrival released the command of ``rec`` (-1: none)."""
    return rec.step - 1 if rec.sample_received_ns > 0 and rec.step > 0 else -1


def _bounded_put(d: dict, key, value) -> None:
    d[key] = value
    if len(d) > KEEP:
        del d[next(iter(d))]        # the oldest


def quantile(counts: Counter, q: float) -> int:
    """The smallest value v with at least a share q of the counts at or below v."""
    total = sum(counts.values())
    need, seen = q * total, 0
    for v in sorted(counts):
        seen += counts[v]
        if seen >= need - 1e-9:
            return v
    return max(counts)
