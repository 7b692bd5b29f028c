"""The continuous coupling under disturbances (pure): ``loop.continuous.run_continuous``
with a floor step, a push or rough ground (``core.disturbance``), applied exactly.

The driver stops the integrator at every section crossing (the Poincare section's record
event) and at both ends of the push, as the passive walk does (``loop.disturbed``): a
floor level assigned at a crossing applies from that instant (the level-dependent
switching signs set afresh, ``resync_signs``), the push force from t_on to t_off. Strides
are counted from the first upward crossing after the loop closes, as in the sampled loop.
The contact functions are logged (``EV_SWITCH_LOG``, the same integration), so the steps
(heel strike to heel strike) are exact. No trace (``--plot``) here. A delay history
that overflows (thousands of integrator steps within tau_c: a chattering contact, as
``coupled_stride_map`` says) is the watchdog's stall, as the integrator's Zeno guard; so is an
event log that overflows within one chunk (a swing foot scuffing a raised floor:
thousands of contact switches, ``coupled_kernels.run_chunks``). A long walk drains the
log at every section crossing (and run_chunks returns early when it is nearly full).
"""

from typing import Callable, Optional

import numpy as np

from walker_sim.core import radau_status as rs
from walker_sim.core import walker_model as wm
from walker_sim.core.disturbance import Disturbance, Schedule, resync_signs
from walker_sim.core.radau import Radau
from walker_sim.core.steps import HeelStrikeDetector
from walker_sim.core.walker_model import WalkerModel
from walker_sim.loop import coupled_model as cm
from walker_sim.loop.config import LoopConfig, LoopResult
from walker_sim.loop.coupled_model import CoupledModel
from walker_sim.loop.loop_run import LoopRun
from walker_sim.loop.warm_start import initial_walker_state


class _Run:
    """The integrator, its parameter vector and the disturbance of one run."""

    def __init__(self, cfg: LoopConfig, dist: Disturbance, y0, history_capacity: int,
                 smap=None, period_hint=None):
        """From the warm start at y0, or (``smap``, a DisturbedCoupledStrideMap already
        loaded with a state on the section) from there, closed."""
        self.cfg = cfg
        if smap is None:
            self.model = CoupledModel(cfg.start_walker)
            hist = (tuple(cfg.history), tuple(cfg.history))
            self.closed = cfg.warmup <= 0.0
            head = self.model.param_vector(cfg.cpg_right, cfg.cpg_left, self.closed,
                                           cfg.hip_moment_sign, hist)
            self.cap = int(history_capacity)
            self.p = np.ascontiguousarray(np.concatenate([head,
                                                          np.zeros(self.cap * cm.SEG_LEN)]))
            self.integ = Radau(self.model, rtol=cfg.rtol, step_log=512)
            self.integ.ev_kind = np.ascontiguousarray(
                WalkerModel(cfg.walker, log_contacts=True).event_kind, dtype=np.int64)
            self.integ.reset(0.0, CoupledModel.state(y0), self.p)
        else:
            self.model, self.p, self.integ, self.cap = smap.model, smap.p, smap.integ, smap.cap
            self.closed = True
        self.integ.set_max_records(1)
        self.sched = Schedule(dist, period_hint)
        self.hs = HeelStrikeDetector(cfg.walker.leg_length, cfg.walker.omega_ground)
        self.cols = np.array(cm.HIST_COLUMNS, dtype=np.int64)
        self.io = np.zeros(3, dtype=np.int64)

    def advance(self, t_stop: float) -> int:
        """run_chunks to t_stop, the next push edge or the next section crossing."""
        integ = self.integ
        t_stop = min(t_stop, self.sched.next_push_change(integ.t))
        self.p[wm.P_PUSH] = self.sched.push_at(integ.t)
        self.io[:] = 0
        tv, y, p, s, atol, ev_kind, ev_dir = integ.kernel_args(self.p)
        ck = cm.kernels()
        status = ck.run_chunks(self.model.rhs, self.model.events, self.model.mode_key, tv, y,
                               p, s, atol, ev_kind, ev_dir, t_stop, *integ.log_args(),
                               np.zeros(0), np.zeros((0, cm.N_STATE)), integ.step_log,
                               self.io, self.cols, self.cap)
        if status == ck.HISTORY_FULL:
            # thousands of steps within tau_c: a chattering contact, as the stride map
            # (coupled_stride_map) says; the watchdog's stall, not an error
            return rs.ST_EVENTS
        return int(status)

    def events(self, run: LoopRun) -> None:
        """The logged events: crossings to the run, the schedule and the heel-strike
        detector (a level changed at a crossing applies from there), contact switches to
        the detector."""
        integ = self.integ
        for te, ie, de, ye in integ.recorded_events(int(self.io[0])):
            if ie != wm.G_SECTION:
                self.hs.contact(te, ie, de, ye, self.p)
                continue
            run.crossing(te, de, ye)
            self.hs.crossing(de)
            if self.sched.on_crossing(te, de, self.p, armed=run.closed):
                resync_signs(self.model.events, integ.t, integ.y, self.p, integ.s)


def run_continuous_disturbed(cfg: LoopConfig, duration: float, disturbance: Disturbance,
                             y0=None, on_stride: Callable = None,
                             until_converged: Optional[float] = None,
                             history_capacity: int = 8192) -> LoopResult:
    """The continuous coupling for ``duration`` seconds after the warm start, under
    ``disturbance``; the result has its ``steps`` and ``floor_differences``."""
    if y0 is None:
        y0, _ = initial_walker_state(cfg)
    r = _Run(cfg, disturbance, y0, history_capacity)
    integ, p = r.integ, r.p
    run = LoopRun(cfg, on_stride, False, cm.Q0, until_converged)
    if r.closed:
        run.close(0.0)
    t_end = cfg.warmup + duration
    while integ.t < t_end - 1e-12:
        if not run.closed and integ.t >= cfg.warmup - 1e-12:
            run.close(cfg.warmup)
            p[cm.P_CLOSED] = 1.0
            p[:wm.N_PARAM] = WalkerModel(cfg.walker).param_vector()
            r.sched.write(p, 0.0)
        if not _advance(r, run, t_end if run.closed else cfg.warmup):
            break
    return _result(r, run, since_closed=True)


def run_from_fixed_point(fp, duration: float, disturbance: Disturbance,
                         on_stride: Callable = None) -> LoopResult:
    """The continuous coupling for ``duration`` seconds from the fixed point ``fp``
    (``coupled_fixed_point``: its map's spacing, rtol and interpolation), closed from the
    start, under ``disturbance``: stride 0 starts at the fixed point's section crossing
    (t = 0), T_{-1} for a push at stride 0 is the gait's period."""
    from walker_sim.loop.disturbed_coupled import DisturbedCoupledStrideMap
    cfg = fp.config
    smap = DisturbedCoupledStrideMap(cfg, fp.layout.spacing, fp.rtol,
                                     interpolation=fp.interpolation)
    smap.load(fp.z)
    r = _Run(cfg, disturbance, None, 0, smap, fp.stride.T)
    integ = r.integ
    run = LoopRun(cfg, on_stride, False, cm.Q0, None)
    run.close(0.0)
    y0 = integ.y.copy()
    run.crossing(0.0, +1, y0)
    r.hs.crossing(+1)
    if r.sched.on_crossing(0.0, +1, r.p):
        resync_signs(r.model.events, 0.0, y0, r.p, integ.s)
    while integ.t < duration - 1e-12:
        if not _advance(r, run, duration):
            break
    return _result(r, run, since_closed=False)


def _advance(r, run, t_stop: float) -> bool:
    """Integrate to t_stop (or the next record), hand the events on; False once the run
    has ended (fell, stalled or an integrator error)."""
    integ = r.integ
    status = r.advance(t_stop)
    r.events(run)
    if status == rs.ST_RECORDS:
        status = rs.ST_DONE
    return run.status(status, integ.t, integ.y, integ.s)


def _result(r, run, since_closed: bool) -> LoopResult:
    """The run's result with its steps (from the loop's closing, or all) and the floor
    differences it walked on."""
    result = run.result(r.integ.t, r.integ.stats())
    result.steps = r.hs.steps(since=result.t_closed) if since_closed else r.hs.steps()
    result.floor_differences = list(r.sched.differences)
    return result
