"""The walker side of the loop over transport, without ROS: pacing and closing the loop.

The walker_sim node owns sim time: each control period k it publishes the sample of
t_k = k h, takes each hip's command stamped t_k and integrates [t_k, t_k + h) with it held
(README: "Timing: the feedback delay is the pipeline"). What that takes apart from
messages is here, in :class:`SimDriver`:

* which command applies over [t_k, t_k + h): the one stamped t_k from the
  ``core.command_buffer.CommandBuffer``, or, when it is not there in time, the previous
  one held and counted as a deadline miss;
* the pacing: ``lockstep`` never steps past a command it lacks (it waits; after
  ``stale_timeout`` seconds of steady-clock waiting it reports the command stale and holds
  the previous one); ``realtime`` follows the wall clock (h / ``speed_factor`` per period):
  what has arrived when the period starts counts, and the next sample goes out at its
  wall-clock time;
* the warm start and the closing of the loop: open loop on ``warmup_slope`` (the CPGs'
  moments taken but not applied) until period ``n_warm``, then the run's walker, the
  watchdogs armed and the moments applied; parameter changes land at a period boundary;
* the end: ``n_end`` periods done, the walker fell or stalled (the
  ``core.gait_watchdog.GaitWatchdog``'s verdict, or the safety layer's fall check), or a
  lifecycle shutdown; whether the run is valid (few enough deadline misses).

Everything outside comes in through injected pieces: the steady clock (``clock()``, in
seconds), the :class:`Host` (waiting for commands, the lifecycle flags, publishing) and the
safety layer (``guard``: the node's ``nodes.safety_guard.SafetyGuard``, which keeps the
hips' watchdogs and limits). So the driver runs, and is tested, without ROS.
"""

import dataclasses
import time
from typing import Callable, Optional, Tuple

from cpgwalk_common import exit_codes
from walker_sim.core import walker_model as wm
from walker_sim.core.gait_watchdog import Outcome, Verdict
from walker_sim.core.loop_timing import NoTiming

#: lockstep: one wait for commands lasts at most this long before the stale check [s]
LOCKSTEP_POLL = 0.05
#: realtime: at most one deadline-miss report per this many steady seconds [s]
MISS_REPORT_PERIOD = 1.0


@dataclasses.dataclass(frozen=True)
class Schedule:
    """When the loop closes and ends, and how it is paced: the node's options, checked."""

    control_period: float       # h [s]
    n_warm: int                 # the period the loop closes at (-1: passive, never)
    n_end: Optional[int]        # the period the run ends at (None: until it is stopped)
    realtime: bool              # paced by the wall clock (False: lockstep)
    pace: float                 # realtime: wall seconds per period, h / speed_factor [s]
    use_cpg: bool               # driven by the CPGs (False: passive, zero moments)
    stale_timeout: float        # lockstep: steady seconds without a command: stale [s]
    max_miss_fraction: float    # the largest share of late leg-periods of a valid run
    warmup_slope: float         # the warm start's slope [rad]

    @classmethod
    def from_options(cls, o) -> 'Schedule':
        """From ``node_options.SimNodeOptions``; ValueError if ``warmup`` is not a whole
        number of control periods."""
        h = o.control_period
        n = o.warmup / h
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):
            raise ValueError('warmup = %g s is not a whole number of control periods'
                             % o.warmup)
        use_cpg = o.control == 'cpg'
        return cls(control_period=h,
                   n_warm=int(round(n)) if use_cpg else -1,
                   n_end=(int(round((o.warmup + o.duration) / h)) if o.duration > 0
                          else None),
                   realtime=o.mode == 'realtime', pace=h / o.speed_factor,
                   use_cpg=use_cpg, stale_timeout=o.stale_timeout,
                   max_miss_fraction=o.max_miss_fraction, warmup_slope=o.warmup_slope)


@dataclasses.dataclass(frozen=True)
class Host:
    """What the driver asks of the process it runs in (the node, or a test).

    :param wait: ``wait(want, timeout)``: take in the commands that arrive for up to
        ``timeout`` steady seconds, returning early once both of period ``want`` are in
        the buffer (``want`` None: never early).
    :param poll: take in what has arrived, without waiting.
    :param active: lifecycle: whether the commands are applied (inactive: safe state).
    :param stop_requested: lifecycle: whether the run is to end at this period.
    :param publish_sample: publish the sample of the walker's current period.
    :param publish_crossing: ``(t, direction, state)``: a Poincare-section crossing.
    :param stale_command: ``(k, message)``: lockstep gave up waiting for period k.
    :param deadline_miss: ``(k, message, misses)``: realtime held a late command.
    :param publish_disturbance: ``(note)``: a disturbance took effect
        (``core.period_disturber.Note``).
    """

    wait: Callable[[Optional[int], float], None]
    poll: Callable[[], None]
    active: Callable[[], bool]
    stop_requested: Callable[[], bool]
    publish_sample: Callable[[], None]
    publish_crossing: Callable[[float, int, object], None]
    stale_command: Callable[[int, str], None]
    deadline_miss: Callable[[int, str, int], None]
    publish_disturbance: Callable[[object], None] = lambda note: None


@dataclasses.dataclass(frozen=True)
class RunEnd:
    """How a run of the loop ended."""

    verdict: Optional[Verdict]      # the walker fell or stalled; None: it did not
    stopped_at: Optional[int]       # the period a lifecycle shutdown ended it at, or None
    periods: int                    # periods integrated
    loop_wall: float                # steady seconds from the first sample to the end [s]
    valid: bool                     # few enough deadline misses to be the delayed model
    invalid_reason: str

    @property
    def exit_code(self) -> int:
        """NO_GAIT when the walker fell or stalled, else OK, or NOT_VALID."""
        if self.verdict is not None:
            return exit_codes.NO_GAIT
        return exit_codes.OK if self.valid else exit_codes.NOT_VALID


class SimDriver:
    """The walker's loop over transport (see the module docstring).

    :param schedule: when the loop closes and ends, and the pacing.
    :param walker: the ``core.walker_stepper.WalkerStepper``, started on the warm start's
        walker; the driver steps it.
    :param watchdog: the ``GaitWatchdog`` of the walk.
    :param commands: the ``CommandBuffer`` the host puts the arriving commands in.
    :param guard: the safety layer: ``arm()``, ``apply(right, left) -> (M_r, M_l)``,
        ``safe_state() -> (0, 0)``, ``fall(model, signs) -> reason or None``,
        ``lockstep_waiting(missing, waited)``, ``lockstep_done()``.
    :param host: the :class:`Host`.
    :param params: the run's ``WalkerParams`` (in use from the period the loop closes).
    :param hip_moment_sign: tau_j = sign M_j (README: the sign of M_j).
    :param clock: the steady clock [s] (default ``time.monotonic``).
    :param timing: the per-period timing record (``core.loop_timing``), or none.
    :param disturber: the run's disturbances (``core.period_disturber.PeriodDisturber``,
        as the offline sampled loop applies them), or none.
    """

    def __init__(self, schedule: Schedule, walker, watchdog, commands, guard, host: Host,
                 params, hip_moment_sign: float, clock: Callable[[], float] = time.monotonic,
                 timing=None, disturber=None):
        self.schedule = schedule
        self.walker, self.watchdog, self.commands = walker, watchdog, commands
        self.guard, self.host, self.clock = guard, host, clock
        self.params = params
        self.hip_moment_sign = hip_moment_sign
        self.timing = NoTiming() if timing is None else timing
        self.disturber = disturber
        self.h = schedule.control_period
        self.realtime = schedule.realtime
        self.closed = False         # the loop is closed (the moments are applied)
        self.pending = None         # WalkerParams to apply at the next period boundary
        self.wait_seconds = 0.0     # steady seconds spent waiting for commands
        self._close = (0, 0)        # (period, misses so far) when the loop closed
        self._miss_report = -1e9    # steady-clock time of the last miss report

    # -- parameters -----------------------------------------------------------------------
    def change_params(self, params) -> None:
        """New walker parameters of the run, applied from the next period boundary."""
        self.params = params
        self.pending = params

    def apply_pending(self) -> None:
        """The parameters changed since the last period, on the warm start's slope while
        the loop is open."""
        if self.pending is None:
            return
        p = self.pending
        if self.schedule.n_warm > 0 and not self.closed:
            p = dataclasses.replace(p, slope=self.schedule.warmup_slope)
        self.walker.set_params(p)
        self.pending = None

    # -- the loop -------------------------------------------------------------------------
    def run(self) -> RunEnd:
        """Publish the first sample, then period after period until the end."""
        wall0 = self.clock()
        n_end, pace = self.schedule.n_end, self.schedule.pace
        if not self.schedule.use_cpg:
            self.watchdog.arm(0.0)          # passive: strides count from the start
        self.host.publish_sample()
        while n_end is None or self.walker.k < n_end:
            k = self.walker.k
            if self.host.stop_requested():  # lifecycle shutdown: the run ends here
                return self._end(wall0, None, k)
            m_r, m_l = self.acquire(k)
            verdict = self.advance(m_r, m_l)
            if verdict is not None:
                return self._end(wall0, verdict, None)
            if self.realtime:       # publish the next sample at its wall-clock time
                self._wait_until(None, wall0 + (k + 1) * pace)
                self.timing.wake(k + 1, self.clock() - (wall0 + (k + 1) * pace))
            self.host.publish_sample()
        return self._end(wall0, None, None)

    def _end(self, wall0: float, verdict, stopped_at) -> RunEnd:
        loop_wall = self.clock() - wall0
        valid, why = self.validity()
        return RunEnd(verdict, stopped_at, self.walker.k, loop_wall, valid, why)

    def acquire(self, k: int) -> Tuple[float, float]:
        """The commands (M_r, M_l) [N m] for period k: both legs' as they arrived, or the
        held ones (deadline misses); zeros when passive. Closes the loop at its period."""
        if not self.schedule.use_cpg:
            return 0.0, 0.0
        if k == self.schedule.n_warm and not self.closed:
            self._close_loop(k)
        if not self.host.active():  # inactive (lifecycle): the safe state, nothing waited
            if self.realtime:       # for nor applied (not a deadline miss)
                self._wait_until(None, self.clock())
            else:
                self.host.poll()
            self.commands.drop(k)
            return self.guard.safe_state()
        if self.realtime:           # what arrived by now counts; later is a deadline miss
            self._wait_until(k, self.clock())
        elif not self.commands.have(k):
            self._wait_lockstep(k)
        right = self.commands.take('right', k)
        left = self.commands.take('left', k)
        if self.realtime and not (right.fresh and left.fresh):
            self._report_miss(k)
        self.timing.applied(k, right, left)
        if not self.closed:
            return right.effort, left.effort
        return self.guard.apply(right, left)        # watchdog, latches and limits

    def _close_loop(self, k: int) -> None:
        """The warm start is over: the run's walker, the watchdogs armed, the moments
        applied from this period on."""
        self.closed = True
        self.walker.set_params(self.params)
        self.watchdog.arm(self.walker.t)
        self.guard.arm()
        self._close = (k, self.commands.misses)     # what counts for validity

    def advance(self, m_r: float, m_l: float) -> Optional[Verdict]:
        """Integrate the period with the moments held; the watchdog's verdict or None."""
        self.apply_pending()
        sign = self.hip_moment_sign
        tau = (sign * m_r, sign * m_l) if self.closed else (0.0, 0.0)
        dist = self.disturber
        if dist is not None:        # what is due at this period boundary
            for note in dist.apply(self.walker.integ, self.walker.p, self.walker.k):
                self.host.publish_disturbance(note)
        res = self.walker.step(*tau)
        armed = self.closed or not self.schedule.use_cpg   # passive: strides from t = 0
        for t, d, y in res.crossings:
            self.host.publish_crossing(t, d, y)
            self.watchdog.crossing(t, d, y[wm.X_H])
            if dist is not None:
                dist.crossing(t, d, armed=armed)
        fell = self.guard.fall(self.walker.model, self.walker.integ.s)
        if fell is not None:
            return Verdict(Outcome.FALL, self.walker.integ.t, 'fall (safety supervisor): '
                           '%s' % fell)
        return self.watchdog.status(res.status, self.walker.integ.t, self.walker.y,
                                    self.walker.integ.s)

    # -- waiting --------------------------------------------------------------------------
    def _wait_until(self, want: Optional[int], deadline: float) -> None:
        """Take in commands until both of period ``want`` are in (None: never) or the
        steady clock passes ``deadline``."""
        if want is not None and self.commands.have(want):
            return
        t0 = self.clock()
        self.host.wait(want, max(0.0, deadline - t0))
        self.wait_seconds += self.clock() - t0

    def _wait_lockstep(self, k: int) -> None:
        """Wait for period k's commands, collecting the pipeline up to half its depth on
        the way (one wait per N/2 periods); give up after ``stale_timeout``."""
        t_wait = self.clock()
        while not self.commands.have(k):
            self._wait_until(k + max(0, self.commands.lookahead // 2 - 1),
                             self.clock() + LOCKSTEP_POLL)
            if self.commands.have(k):       # came in this wait: not stale, however late
                break
            if self.clock() - t_wait > self.schedule.stale_timeout:
                self.host.stale_command(k, (
                    'stale command: no command for period %d (t = %.3f s) from cpg_%s '
                    'within %g s; holding the previous one'
                    % (k, k * self.h, '/cpg_'.join(self.commands.missing(k)),
                       self.schedule.stale_timeout)))
                self.guard.lockstep_done()
                return
            if self.closed:
                self.guard.lockstep_waiting(self.commands.missing(k),
                                            self.clock() - t_wait)
        self.guard.lockstep_done()

    def _report_miss(self, k: int) -> None:
        """At most one report per second (steady clock), with the running count."""
        if self.clock() - self._miss_report <= MISS_REPORT_PERIOD:
            return
        self._miss_report = self.clock()
        misses = self.commands.misses
        self.host.deadline_miss(k, 'deadline miss at period %d (t = %.3f s): held the '
                                'previous command; %d misses so far' % (k, k * self.h, misses),
                                misses)

    # -- the verdict on the run -----------------------------------------------------------
    def validity(self) -> Tuple[bool, str]:
        """(valid, reason): whether the closed-loop periods got their commands in time
        often enough (``max_miss_fraction``) for the run to be the delayed model's."""
        periods = self.walker.k - self._close[0] if self.closed else 0
        # the buffer counts leg-periods (one per hip and period): judge them against as many
        leg_periods = periods * len(self.commands.legs)
        misses = self.commands.misses - self._close[1] if self.closed else 0
        limit = self.schedule.max_miss_fraction * leg_periods
        if misses <= limit:
            return True, ''
        fraction = self.schedule.max_miss_fraction
        return False, ('%d of %d closed-loop leg-periods (%.3g %%) held a late command, more '
                       'than max_miss_fraction = %g allows: the results are not the delayed '
                       'model\'s' % (misses, leg_periods, 100.0 * misses / max(leg_periods, 1),
                                      fraction))
