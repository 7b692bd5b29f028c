"""The walker's loop over transport without ROS (``core.sim_driver``): pacing, closing the
loop, the deadline misses and the outcome, on a steady clock and a transport played here.

The walker is the real ``WalkerStepper`` (from the stored passive gait); the commands
arrive at steady-clock times the test chooses, and waiting moves the clock on to the next
arrival or to the end of the wait. The safety layer is a stand-in that applies what it is
given (the node's ``SafetyGuard`` needs a node).
"""

import dataclasses
import subprocess
import sys

import pytest

from cpgwalk_common import exit_codes
from walker_sim.core.command_buffer import CommandBuffer
from walker_sim.core.gait_watchdog import GaitWatchdog, Outcome
from walker_sim.core.sim_driver import Host, Schedule, SimDriver
from walker_sim.core.walker_params import PAPER_RUN
from walker_sim.core.walker_stepper import WalkerStepper
from walker_sim.loop.config import LoopConfig
from walker_sim.loop.warm_start import stored_walker_state
from walker_sim.node_options import SimNodeOptions

H = 1e-3                # control period [s]
SIGN = -1.0             # tau_j = -M_j, as the CPG's HIP_MOMENT_SIGN
WARM_SLOPE = 2.6e-3     # [rad]


class Clock:
    """A steady clock that moves only when the transport waits."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Guard:
    """The safety layer's calls, recorded; it applies the commands as they are."""

    def __init__(self, fall_at=None):
        self.applied = []           # (right, left) command_buffer.Applied per period
        self.armed = False
        self.waiting = []           # the legs of each lockstep wait reported
        self.fall_at, self.walker = fall_at, None

    def arm(self):
        self.armed = True

    def apply(self, right, left):
        self.applied.append((right, left))
        return right.effort, left.effort

    def safe_state(self):
        return 0.0, 0.0

    def fall(self, model, signs):
        if self.fall_at is not None and self.walker.k > self.fall_at:
            return 'the hip sank below 0.8 leg lengths'
        return None

    def lockstep_waiting(self, missing, waited):
        self.waiting.append(tuple(missing))

    def lockstep_done(self):
        pass


class Transport:
    """The host: commands that arrive at given steady times, and what the driver reports."""

    def __init__(self, clock, commands):
        self.clock, self.commands = clock, commands
        self.walker = None
        self.arrivals = []          # (time, leg, step, effort)
        self.active, self.stop_at = True, None
        self.samples = []           # (period, steady time) of each sample published
        self.waits, self.polls = [], 0
        self.stale, self.misses, self.crossings = [], [], []

    def send(self, at, leg, step, effort):
        self.arrivals.append((at, leg, step, effort))
        self.arrivals.sort(key=lambda a: a[0])

    def _deliver(self, until, want=None):
        """Put what arrives by ``until`` in the buffer; True once period ``want`` is in."""
        while self.arrivals and self.arrivals[0][0] <= until:
            at, leg, step, effort = self.arrivals.pop(0)
            self.clock.t = max(self.clock.t, at)
            # as the node does: feedback one period back, the walker's next period
            self.commands.put(leg, step, effort, step - 1, 0, 0, 0, self.walker.k)
            if want is not None and self.commands.have(want):
                return True
        return False

    def wait(self, want, timeout):
        self.waits.append((self.walker.k, want))
        end = self.clock.t + timeout
        if not self._deliver(end, want):
            self.clock.t = end

    def poll(self):
        self.polls += 1
        self._deliver(self.clock.t)

    def host(self):
        return Host(wait=self.wait, poll=self.poll, active=lambda: self.active,
                    stop_requested=lambda: self.walker.k == self.stop_at,
                    publish_sample=lambda: self.samples.append((self.walker.k, self.clock.t)),
                    publish_crossing=lambda t, d, y: self.crossings.append((t, d)),
                    stale_command=lambda k, msg: self.stale.append((k, msg)),
                    deadline_miss=lambda k, msg, n: self.misses.append((k, n, msg)))


@pytest.fixture(scope='module')
def y0():
    y, _ = stored_walker_state(LoopConfig(walker=PAPER_RUN, warmup=0.0, control_period=H))
    return y


def schedule(n_end, n_warm=0, realtime=False, stale_timeout=1.0, max_miss_fraction=0.5,
             use_cpg=True):
    return Schedule(control_period=H, n_warm=n_warm if use_cpg else -1, n_end=n_end,
                    realtime=realtime, pace=H, use_cpg=use_cpg, stale_timeout=stale_timeout,
                    max_miss_fraction=max_miss_fraction, warmup_slope=WARM_SLOPE)


def driver(y0, sched, guard=None, params=PAPER_RUN):
    clock = Clock()
    commands = CommandBuffer()
    start = (dataclasses.replace(params, slope=WARM_SLOPE) if sched.n_warm > 0 else params)
    walker = WalkerStepper(start, H, y0.copy(), rtol=1e-8)
    net = Transport(clock, commands)
    net.walker = walker
    guard = Guard() if guard is None else guard
    guard.walker = walker
    d = SimDriver(sched, walker, GaitWatchdog(walker.model.fall_height), commands, guard,
                  net.host(), params, SIGN, clock=clock)
    return d, net, guard


def effort(leg, k):
    return (0.01 if leg == 'right' else -0.02) * (1 + k % 3)


def send_all(net, periods, at=0.0, skip=()):
    for k in periods:
        for leg in ('right', 'left'):
            if (leg, k) not in skip:
                net.send(at(k) if callable(at) else at, leg, k, effort(leg, k))


def reference(y0, taus, params=PAPER_RUN):
    """The walker stepped offline with these hip torques (tau_r, tau_l) per period."""
    w = WalkerStepper(params, H, y0.copy(), rtol=1e-8)
    for tau_r, tau_l in taus:
        w.step(tau_r, tau_l)
    return w


# -- lockstep -------------------------------------------------------------------------------


def test_lockstep_never_steps_past_a_command_it_lacks(y0):
    d, net, guard = driver(y0, schedule(n_end=6))
    send_all(net, range(6), skip={('right', 3)})
    net.send(0.3, 'right', 3, effort('right', 3))      # 0.3 s late on the steady clock
    net.poll()                  # the pipeline is full at the start, but for that one
    end = d.run()
    assert end.exit_code == exit_codes.OK and end.valid and end.verdict is None
    assert d.commands.misses == 0 and net.stale == []
    # it waited at period 3, and only there, until the command came
    assert {k for k, _ in net.waits} == {3} and all(want >= 3 for _, want in net.waits)
    assert net.clock.t >= 0.3 and d.wait_seconds >= 0.3
    # the closed loop's guard hears of the wait (the last time, once it came, of no leg)
    assert ('right',) in guard.waiting and set(guard.waiting) <= {('right',), ()}
    # every period applied its own command, fresh: the offline walker to the bit
    assert [(r.step, r.fresh, l.step, l.fresh) for r, l in guard.applied] == \
        [(k, True, k, True) for k in range(6)]
    ref = reference(y0, [(SIGN * effort('right', k), SIGN * effort('left', k))
                         for k in range(6)])
    assert (d.walker.y == ref.y).all() and d.walker.k == 6
    assert [k for k, _ in net.samples] == list(range(7))


def test_lockstep_gives_up_after_stale_timeout_and_holds_the_previous_command(y0):
    d, net, guard = driver(y0, schedule(n_end=4, stale_timeout=0.2))
    send_all(net, range(4), skip={('right', 2)})
    net.poll()
    end = d.run()
    assert end.exit_code == exit_codes.OK and d.walker.k == 4
    right, left = guard.applied[2]
    assert (right.fresh, right.step, right.effort) == (False, 1, effort('right', 1))
    assert left.fresh and d.commands.misses == 1
    assert net.clock.t > 0.2
    [(k, msg)] = net.stale
    assert k == 2 and msg.startswith('stale command: no command for period 2 (t = 0.002 s) '
                                     'from cpg_right within 0.2 s')
    # the closed loop's guard hears of the wait (the last time, once it came, of no leg)
    assert ('right',) in guard.waiting and set(guard.waiting) <= {('right',), ()}


def test_a_command_that_comes_in_the_wait_past_stale_timeout_is_not_reported_stale(y0):
    # the wait that crosses stale_timeout (0.2 s here) brings the command: it is applied
    # fresh, and nothing is reported stale (a suite's walker reported "no command ... from
    # cpg_ within 0.5 s", naming no leg, for a command it then applied)
    d, net, guard = driver(y0, schedule(n_end=4, stale_timeout=0.2))
    send_all(net, range(4), skip={('right', 2)})
    net.send(0.22, 'right', 2, effort('right', 2))
    net.poll()
    end = d.run()
    assert end.exit_code == exit_codes.OK and end.valid and d.walker.k == 4
    assert net.clock.t > 0.2 and net.stale == [] and d.commands.misses == 0
    right, _ = guard.applied[2]
    assert (right.fresh, right.step) == (True, 2)


# -- realtime -------------------------------------------------------------------------------


def test_realtime_holds_a_late_command_counts_the_miss_and_paces_the_samples(y0):
    d, net, guard = driver(y0, schedule(n_end=5, realtime=True))
    # each command a tenth of a period before its period starts; period 2's half a
    # period after it started
    send_all(net, range(5), at=lambda k: (k - 0.1) * H if k != 2 else 2.5 * H)
    net.poll()
    end = d.run()
    assert [(r.fresh, l.fresh) for r, l in guard.applied] == \
        [(True, True), (True, True), (False, False), (True, True), (True, True)]
    right, left = guard.applied[2]
    assert (right.step, right.effort, left.step, left.effort) == \
        (1, effort('right', 1), 1, effort('left', 1))    # period 1's, held
    assert d.commands.misses == 2 and d.commands.late == 2   # both legs; came too late
    [(k, misses, msg)] = net.misses
    assert (k, misses) == (2, 2) and msg.startswith('deadline miss at period 2')
    # the samples go out at their wall-clock times, without waiting for commands
    assert [k for k, _ in net.samples] == list(range(6))
    assert [t for _, t in net.samples] == pytest.approx([k * H for k in range(6)])
    # 2 of 10 leg-periods missed: valid under 0.5, not under 0.1
    assert end.valid and end.exit_code == exit_codes.OK
    d.schedule = dataclasses.replace(d.schedule, max_miss_fraction=0.1)
    valid, why = d.validity()
    assert not valid and why.startswith('2 of 10 closed-loop leg-periods (20 %) held a late '
                                        'command, more than max_miss_fraction = 0.1')


def test_realtime_reports_misses_at_most_once_a_second(y0):
    d, net, _ = driver(y0, schedule(n_end=4, realtime=True))
    end = d.run()                       # no command ever comes
    assert d.commands.misses == 8 and len(net.misses) == 1
    assert not end.valid and end.exit_code == exit_codes.NOT_VALID


# -- closing the loop, the lifecycle, the end -----------------------------------------------


def test_the_loop_closes_after_the_warm_start_on_the_runs_walker(y0):
    run = dataclasses.replace(PAPER_RUN, slope=0.0)
    d, net, guard = driver(y0, schedule(n_end=5, n_warm=2), params=run)
    send_all(net, range(5), skip={('left', 0)})
    net.send(0.5, 'left', 0, 1.0)               # waited for in the warm start too
    net.poll()
    assert d.walker.params.slope == WARM_SLOPE
    end = d.run()
    assert d.closed and guard.armed and d.walker.params == run
    assert d.watchdog.armed
    assert len(guard.applied) == 3              # the guard sees the closed loop's only
    # the warm start's moments are taken, not applied; then the run's walker
    w = WalkerStepper(dataclasses.replace(run, slope=WARM_SLOPE), H, y0.copy(), rtol=1e-8)
    w.step(0.0, 0.0)
    w.step(0.0, 0.0)
    w.set_params(run)
    for k in range(2, 5):
        w.step(SIGN * effort('right', k), SIGN * effort('left', k))
    assert (d.walker.y == w.y).all()
    assert end.valid and d.commands.misses == 0


def test_a_parameter_change_lands_at_the_next_period_on_the_warm_slope_while_open(y0):
    run = dataclasses.replace(PAPER_RUN, slope=0.0)
    d, net, _ = driver(y0, schedule(n_end=4, n_warm=2), params=run)
    send_all(net, range(4))
    net.poll()
    d.change_params(dataclasses.replace(run, hip_stiffness=12.0))
    assert d.walker.params.hip_stiffness == PAPER_RUN.hip_stiffness
    d.advance(*d.acquire(0))
    assert d.walker.params.hip_stiffness == 12.0 and d.walker.params.slope == WARM_SLOPE
    d.advance(*d.acquire(1))
    d.advance(*d.acquire(2))                    # closed: the run's, with the change
    assert d.walker.params == dataclasses.replace(run, hip_stiffness=12.0)


def test_inactive_it_drops_the_commands_waits_for_none_and_misses_none(y0):
    d, net, guard = driver(y0, schedule(n_end=3))
    send_all(net, range(3))
    net.active = False
    net.poll()                                  # what has arrived is in
    assert d.acquire(0) == (0.0, 0.0) and net.waits == [] and net.polls == 2
    assert not d.commands.queued('right', 0) and d.commands.misses == 0
    assert guard.applied == []


def test_passive_walking_waits_for_no_command(y0):
    d, net, guard = driver(y0, schedule(n_end=3, use_cpg=False))
    end = d.run()
    assert end.exit_code == exit_codes.OK and net.waits == [] and d.watchdog.armed
    assert (d.walker.y == reference(y0, [(0.0, 0.0)] * 3).y).all()


def test_a_lifecycle_shutdown_ends_the_run_at_its_period(y0):
    d, net, _ = driver(y0, schedule(n_end=None))
    send_all(net, range(10))
    net.stop_at = 3
    end = d.run()
    assert end.stopped_at == 3 and end.verdict is None and end.periods == 3
    assert end.exit_code == exit_codes.OK


def test_when_the_walker_falls_the_run_ends_with_the_fall(y0):
    d, net, guard = driver(y0, schedule(n_end=10), guard=Guard(fall_at=3))
    send_all(net, range(10))
    end = d.run()
    assert end.verdict.outcome is Outcome.FALL and end.verdict.kind == 'fall'
    assert end.verdict.reason == ('fall (safety supervisor): the hip sank below 0.8 leg '
                                  'lengths')
    assert end.exit_code == exit_codes.NO_GAIT and end.periods == 4
    assert end.verdict.t == pytest.approx(4 * H)
    assert [k for k, _ in net.samples] == [0, 1, 2, 3]      # none after the fall


def test_a_walker_thrown_down_by_its_hips_stalls_and_the_run_says_so(y0):
    # the hips forced apart: the walker comes to rest in a split (chattering contact)
    d, net, _ = driver(y0, schedule(n_end=3000))
    for k in range(3000):
        d.commands.put('right', k, -5.0, k - 1, 0, 0, 0, 0)
        d.commands.put('left', k, 5.0, k - 1, 0, 0, 0, 0)
    end = d.run()
    assert end.verdict is not None and end.verdict.kind == 'stall'
    assert end.verdict.outcome is Outcome.CHATTERING and end.periods < 3000
    assert end.exit_code == exit_codes.NO_GAIT and net.waits == []


# -- the schedule -----------------------------------------------------------------------------


def test_the_schedule_from_the_node_options():
    o = SimNodeOptions(warmup=2.0, duration=3.0, mode='realtime', speed_factor=0.5)
    s = Schedule.from_options(o)
    assert (s.n_warm, s.n_end, s.realtime, s.pace, s.use_cpg) == (2000, 5000, True, 2e-3,
                                                                  True)
    s = Schedule.from_options(dataclasses.replace(o, control='none', duration=0.0))
    assert (s.n_warm, s.n_end, s.use_cpg) == (-1, None, False)
    with pytest.raises(ValueError, match='warmup = 0.0015 s is not a whole number of control '
                                         'periods'):
        Schedule.from_options(dataclasses.replace(o, warmup=1.5e-3))


def test_the_driver_needs_no_ros():
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import walker_sim.core.sim_driver\n"
            "assert not any(m.startswith(('rclpy', 'cpg_msgs')) for m in sys.modules\n"
            "               if sys.modules[m] is not None)\n")
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
