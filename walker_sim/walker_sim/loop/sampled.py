"""The sampled coupling: what the node graph computes, offline (pure).

Period index k, t_k = k h. At every t_k the walker's leg sample (theta_j, omega_j) goes to
leg j's :class:`CpgStepper`, which returns the command for period k + N (N = tau_c / h);
the walker is integrated over [t_k, t_{k+1}) with the command for period k held
(zero-order hold). Two drivers compute the same numbers: :func:`run_sampled` with
``reference=True`` goes period by period in Python with the classes the nodes run
(:class:`WalkerStepper`, :class:`CpgStepper`); the default runs the same arithmetic in one
compiled loop (``sampled_kernels.run_periods``), bit for bit equal
(``tests/test_closed_loop.py``).
"""

import collections
import dataclasses
import math
from typing import Callable, Optional

import numpy as np

from cpg_controller.core import reflex
from cpg_controller.core.cpg_core import CpgStepper, param_tuple
from walker_sim.core import radau_status as rs
from walker_sim.core import walker_model as wm
from walker_sim.core.disturbance import Disturbance
from walker_sim.core.period_disturber import PeriodDisturber
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_stepper import WalkerStepper
from walker_sim.loop.config import LoopConfig, LoopResult
from walker_sim.loop.loop_run import LoopRun
from walker_sim.loop.warm_start import initial_walker_state


def run_sampled(cfg: LoopConfig, duration: float, y0=None, on_stride: Callable = None,
                trace: bool = False, reference: bool = False, batch: int = 2000,
                until_converged: Optional[float] = None, changes=(),
                disturbance: Optional[Disturbance] = None, steps: bool = False) -> LoopResult:
    """The sampled coupling for ``duration`` seconds after the warm start.

    :param until_converged: stop as soon as the strides agree to this relative tolerance
        (see :func:`gait_metrics.converged`); ``duration`` is then the longest run.
    :param changes: live parameter changes, as the node graph makes them: a list of
        (t, cpg_right, cpg_left, walker) applied from the first period at or after t
        (None keeps that part; a walker change during the warm start applies at once with
        the warm-start slope, as walker_sim does).
    :param reference: run period by period in Python, with :class:`CpgStepper` objects and
        one ``Radau.advance`` per period: literally the node graph's computation. The
        default runs the same arithmetic in one compiled loop (``sampled_kernels``).
    :param disturbance: floor steps, a push or rough ground (``core.disturbance``),
        counted in strides from the first after the loop closes. A floor level assigned at
        a section crossing and a push starting or ending at t apply from the first control
        period at or after that time (the period boundaries are where walker_sim can change
        its parameters); the push lasts round(duration / h) periods.
    :param steps: also report the steps (heel strike to heel strike, ``core.steps``) in
        ``LoopResult.steps`` (always with a disturbance). Neither changes the strides of
        an undisturbed run: the contact switches are logged, not moved.
    """
    h = cfg.control_period
    y0, n_warm, n_total, steppers = _setup(cfg, duration, y0)
    run = LoopRun(cfg, on_stride, trace, wm.W_GROUND, until_converged)
    dist = None
    if disturbance is not None or steps:
        dist = _Disturber(cfg, disturbance or Disturbance())
    if reference:
        if changes:
            raise ValueError('changes are supported by the compiled loop only')
        walker = WalkerStepper(cfg.start_walker, h, y0, rtol=cfg.rtol)
        if dist is not None:        # as walker_sim: no contact log, so no steps
            dist = PeriodDisturber(h, dist.sched.dist)
        _periods_python(cfg, walker, steppers, run, n_warm, n_total, dist)
        integ = walker.integ
    else:
        integ = _integrator(cfg, y0, dist is not None)
        todo = sorted(((int(math.ceil(t / h - 1e-9)), r, lf, w) for t, r, lf, w in changes),
                      key=lambda c: c[0])
        _periods_compiled(cfg, integ, steppers, run, n_warm, n_total, batch, todo, dist)
    result = run.result(integ.t, integ.stats())
    if dist is not None:
        if dist.hs is not None:
            result.steps = dist.hs.steps(since=result.t_closed)
        result.floor_differences = list(dist.sched.differences)
    return result


def _setup(cfg, duration, y0):
    """The start of a sampled run: its walker state (``y0``, else the warm start's), the
    periods of the warm start and in all, and the two legs' CPG steppers."""
    h = cfg.control_period
    if y0 is None:
        y0, _ = initial_walker_state(cfg)
    n_warm = int(round(cfg.warmup / h))
    n_total = n_warm + int(round(duration / h))
    steppers = (CpgStepper(cfg.cpg_right, h, history=cfg.history, reflex=cfg.reflex_right),
                CpgStepper(cfg.cpg_left, h, history=cfg.history, reflex=cfg.reflex_left))
    return y0, n_warm, n_total, steppers


def _integrator(cfg, y0, log_contacts):
    integ = Radau(WalkerModel(cfg.start_walker, log_contacts=log_contacts), rtol=cfg.rtol)
    integ.reset(0.0, y0, WalkerModel(cfg.start_walker).param_vector())
    return integ


def start_compiled(cfg: LoopConfig, duration: float, disturbance: Disturbance = None,
                   y0=None, batch: int = 2000) -> 'CompiledLoop':
    """The compiled loop of :func:`run_sampled` (``disturbance``: as there, None or
    ``Disturbance()`` both log the steps) ready to :meth:`CompiledLoop.advance`: what
    ``run_sampled(cfg, duration, disturbance=disturbance or Disturbance(), y0=y0)``
    computes, in pieces."""
    y0, n_warm, n_total, steppers = _setup(cfg, duration, y0)
    run = LoopRun(cfg, None, False, wm.W_GROUND)
    dist = _Disturber(cfg, disturbance or Disturbance())
    return CompiledLoop(cfg, _integrator(cfg, y0, True), steppers, run, n_warm, n_total,
                        batch, (), dist)


class _Disturber(PeriodDisturber):
    """The disturbance along the sampled loop (``core.period_disturber``, which walker_sim
    runs too), fed from the compiled loop's event log."""

    def __init__(self, cfg, dist):
        super().__init__(cfg.control_period, dist, cfg.walker, heel_strikes=True)

    def events(self, run, integ, count, p) -> None:
        """The logged events of a batch: crossings to the run, the schedule and the
        heel-strike detector, contact switches to the detector."""
        for te, ie, de, ye in integ.recorded_events(count):
            if ie == wm.G_SECTION:
                run.crossing(te, de, ye)
                self.crossing(te, de, armed=run.closed)
            else:
                self.contact(te, ie, de, ye, p)


def _periods_python(cfg, walker, steppers, run, n_warm, n_total, dist=None):
    """Period by period with WalkerStepper and CpgStepper: the node graph's computation
    (with ``dist``, a ``PeriodDisturber``, as ``core.sim_driver`` applies it)."""
    h = cfg.control_period
    sign = cfg.hip_moment_sign
    queues = [collections.deque(m for _, m in s.pre_commands) for s in steppers]
    for k in range(n_total):
        if k == n_warm:
            run.close(k * h)
            if n_warm > 0:
                walker.set_params(cfg.walker)
        th_r, om_r, th_l, om_l = walker.leg_sample()
        queues[0].append(steppers[0].step(th_r, om_r, k)[1])
        queues[1].append(steppers[1].step(th_l, om_l, k)[1])
        m_r = queues[0].popleft()
        m_l = queues[1].popleft()
        if run.trace is not None:
            run.record(k * h, th_r, th_l, om_r, om_l, m_r, m_l)
        tau = (sign * m_r, sign * m_l) if run.closed else (0.0, 0.0)
        if dist is not None:
            dist.apply(walker.integ, walker.p, k)
        res = walker.step(*tau)
        for te, de, ye in res.crossings:
            run.crossing(te, de, ye)
            if dist is not None:
                dist.crossing(te, de, armed=run.closed)
        if not run.status(res.status, walker.integ.t, walker.y, walker.integ.s):
            break


class _CompiledCpgs:
    """Both CpgSteppers' state as the arrays ``sampled_kernels.run_periods`` updates:
    states, previous samples, first flags, parameter tuples, the reflexes (rows, frames,
    tables; a leg without one has a row that is off) and the ring of commands
    (ring[leg, j % (N + 1)] holds period j's, the pre-commands of the history first)."""

    def __init__(self, steppers):
        self.n_delay = steppers[0].n_delay
        self.x = np.array([st.x for st in steppers], dtype=float)
        self.prev = np.array([st.prev for st in steppers], dtype=float)
        self.first = np.array([1 if st.first else 0 for st in steppers], dtype=np.int64)
        self.prm = np.array([param_tuple(st.params) for st in steppers], dtype=float)
        self.row, self.frame, self.tab = reflex_arrays([st.reflex for st in steppers])
        self.ring = np.zeros((2, self.n_delay + 1))
        for leg, st in enumerate(steppers):
            for j, m in st.pre_commands:
                self.ring[leg, j % (self.n_delay + 1)] = m

    def args(self) -> tuple:
        return (self.x, self.prev, self.first, self.prm, self.row, self.frame, self.tab,
                self.ring, self.n_delay)


def reflex_arrays(reflexes):
    """(rows, frames, tables) of both legs' reflexes (``core.reflex.Reflex`` or None) as
    the compiled loop reads them; a leg without a reflex, or with one that is off, has
    on = 0 (the CPG's command alone). Both tables must have the same number of rows."""
    on = [r for r in reflexes if r is not None and r.on]
    sizes = {len(r.reference.table) for r in on}
    if len(sizes) > 1:
        raise ValueError('both legs\' reflex tables must have the same number of rows')
    width = sizes.pop() if sizes else 8
    row = np.zeros((2, reflex.N_ROW))
    frame = np.ones((2, reflex.N_FRAME))
    tab = np.zeros((2, width))
    for leg, r in enumerate(reflexes):
        if r is not None and r.on:
            row[leg] = r.row
            frame[leg] = r.reference.frame
            tab[leg] = r.reference.table
    return row, frame, tab


def _apply_changes(cfg, run, cpgs, changes, kk, walker):
    """Apply the scheduled changes due at period kk; returns (walker params, new p or
    None)."""
    p = None
    while changes and changes[0][0] <= kk:
        _, c_r, c_l, c_w = changes.pop(0)
        for leg, c in ((0, c_r), (1, c_l)):
            if c is not None:
                cpgs.prm[leg] = param_tuple(c)
        if c_w is not None:
            walker = c_w
            # as walker_sim does: at once, with the warm-start slope until it closes
            p = WalkerModel(walker if run.closed else dataclasses.replace(
                walker, slope=cfg.warmup_slope)).param_vector()
    return walker, p


def _periods_compiled(cfg, integ, steppers, run, n_warm, n_total, batch, changes=(),
                      dist=None):
    """The same periods in ``sampled_kernels.run_periods``, ``batch`` periods per call;
    back in Python only for crossings, scheduled changes, closing, the trace and (with a
    disturbance, ``dist``) after each period holding a section crossing."""
    CompiledLoop(cfg, integ, steppers, run, n_warm, n_total, batch, changes, dist).advance()


class CompiledLoop:
    """The compiled sampled loop as an object that can stop and go on: :meth:`advance`
    runs batches until the end, a stop of the watchdog or ``until()``; :meth:`copy` is an
    independent loop in the same state (every array the kernel updates copied), so a run
    can be taken to a period once and continued from there many times, each continuation
    computing what one uninterrupted run computes (the batches only decide when Python
    looks, not what the kernel computes; ``tests/test_sampled_resume.py``)."""

    def __init__(self, cfg, integ, steppers, run, n_warm, n_total, batch, changes=(),
                 dist=None):
        self.cfg, self.integ, self.run, self.dist = cfg, integ, run, dist
        self.n_warm, self.n_total, self.batch = n_warm, n_total, batch
        self.cpgs = _CompiledCpgs(steppers)
        self.p = integ.model.param_vector()
        integ.set_max_records(0)
        self.kk = 0
        self.walker = cfg.walker
        self.changes = sorted(changes, key=lambda c: c[0]) if changes else []
        self.stopped = False

    def copy(self) -> 'CompiledLoop':
        """An independent loop in this state (the model and the configuration shared)."""
        import copy
        new = copy.copy(self)
        new.integ = _copy_arrays(self.integ)
        new.cpgs = _copy_arrays(self.cpgs)
        new.p = self.p.copy()
        new.changes = list(self.changes)
        new.run = copy.deepcopy(self.run, {id(self.cfg): self.cfg})
        new.dist = copy.deepcopy(self.dist, {id(self.cfg): self.cfg})
        return new

    def result(self) -> LoopResult:
        """The run's result so far, as :func:`run_sampled` reports it."""
        result = self.run.result(self.integ.t, self.integ.stats())
        if self.dist is not None:
            if self.dist.hs is not None:
                result.steps = self.dist.hs.steps(since=result.t_closed)
            result.floor_differences = list(self.dist.sched.differences)
        return result

    def advance(self, until: Callable = None) -> None:
        """Batches until the last period, a stop of the watchdog (then :attr:`stopped`),
        or ``until(self)`` is true after a batch."""
        from walker_sim.loop import sampled_kernels as sk
        cfg, integ, run, dist, cpgs = self.cfg, self.integ, self.run, self.dist, self.cpgs
        h = cfg.control_period
        model = integ.model
        io = np.zeros(3, dtype=np.int64)
        out = np.zeros(2, dtype=np.int64)
        tr = np.zeros((0, 7))
        kk, n_total, n_warm, changes = self.kk, self.n_total, self.n_warm, self.changes
        while kk < n_total and not self.stopped:
            closed = kk >= n_warm
            self.walker, p_new = _apply_changes(cfg, run, cpgs, changes, kk, self.walker)
            if p_new is not None:
                self.p = p_new
            if closed and not run.closed:
                run.close(kk * h)
                self.p = WalkerModel(self.walker).param_vector()
            k1 = min(kk + self.batch, n_total if closed else n_warm)
            if changes:
                k1 = min(k1, max(changes[0][0], kk + 1))
            if dist is not None:
                dist.apply(integ, self.p, kk)
                k1 = min(k1, max(dist.period(kk), kk + 1))
            if run.trace is not None:
                tr = np.full((k1 - kk, 7), np.nan)
            io[0] = 0
            tv, y, p, s, atol, ev_kind, ev_dir = integ.kernel_args(self.p)
            sk.run_periods(model.rhs, model.events, model.mode_key, tv, y, p, s, atol,
                           ev_kind, ev_dir, *integ.log_args(), io, *cpgs.args(), kk, k1, h,
                           closed, cfg.hip_moment_sign, tr, kk, out,
                           -1 if dist is None else wm.G_SECTION)
            self.p = p
            n_done = int(out[0]) - kk
            kk = self.kk = int(out[0])
            if run.trace is not None:
                for row in tr[:n_done]:
                    run.record(*row)
            self._events(int(out[1]), io)
            if until is not None and not self.stopped and until(self):
                break

    def _events(self, status, io) -> None:
        """A batch's logged events to the run (and the disturbance), then its status."""
        integ, run, dist = self.integ, self.run, self.dist
        if io[0] > integ.event_capacity:
            # the log overflowed within one period: a chattering contact (a walker come to
            # rest, seen with the reflex; the integrator's Zeno guard restarts every
            # period). A stall, as the continuous coupling calls it; the log keeps its
            # first entries
            io[0] = integ.event_capacity
            status = rs.ST_EVENTS
        if dist is not None:
            dist.events(run, integ, int(io[0]), self.p)
        else:
            for te, _, de, ye in integ.recorded_events(int(io[0]), wm.G_SECTION):
                run.crossing(te, de, ye)
        if not run.status(status, integ.t, integ.y, integ.s):
            self.stopped = True


def _copy_arrays(obj):
    """A shallow copy of ``obj`` with each of its numpy arrays copied."""
    import copy
    new = copy.copy(obj)
    for name, v in vars(obj).items():
        if isinstance(v, np.ndarray):
            setattr(new, name, v.copy())
    return new
