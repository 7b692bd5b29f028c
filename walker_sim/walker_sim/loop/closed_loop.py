"""The walker driven by two CPGs, offline (pure): both couplings and the warm start.

Couplings:

* ``sampled``: what the node graph computes. Period index k, t_k = k h. At every t_k the
  walker's leg sample (theta_j, omega_j) goes to leg j's :class:`CpgStepper`, which
  returns the command for period k + N (N = tau_c / h); the walker is integrated over
  [t_k, t_{k+1}) with the command for period k held (zero-order hold).
* ``continuous``: the paper's model. Walker and CPGs are one stiff system
  (:class:`CoupledModel`); the delayed leg state is read from the integrator's own step
  polynomials. It is integrated in chunks of at most tau_c, so the delayed window of a
  chunk always lies in steps already taken.

Warm start (both couplings, the default): CPG transients on level ground last tens of
seconds and a cold start with zero CPG state may fall. So the run starts from the passive
gait with the same K_h on the slope ``warmup_slope`` (2.6e-3 rad, where the passive walker
walks for every K_h of Fig. 5), and for ``warmup`` seconds the CPGs are driven by the
walking legs in open loop (their moments are computed but not applied). At t = warmup the
loop closes and the slope switches to the requested one. Strides are counted from the
first section crossing after closing. ``warmup = 0`` closes the loop at once (cold start).
"""

import collections
import dataclasses
import math
from typing import Callable, List, Optional

import numpy as np

from cpg_controller.core.cpg_core import HIP_MOMENT_SIGN, CpgStepper
from cpg_controller.core.cpg_params import CpgParams
from walker_sim.loop import coupled_model as cm
from walker_sim.core import walker_model as wm
from walker_sim.loop.coupled_model import CoupledModel
from walker_sim.core.gait_metrics import Crossing, StrideMetrics, StrideTracker, converged
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams
from walker_sim.core.walker_stepper import WalkerStepper

COUPLINGS = ('sampled', 'continuous')


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """Everything that defines a closed-loop run."""

    walker: WalkerParams = WalkerParams(slope=0.0, hip_stiffness=10.0)
    cpg_right: CpgParams = CpgParams(g_p=19.0)
    cpg_left: CpgParams = CpgParams(g_p=19.0)
    coupling: str = 'sampled'
    control_period: float = 1e-3        # h [s] (sampled coupling; trace spacing otherwise)
    warmup: float = 20.0                # open-loop warm start [s]; 0 = cold start
    warmup_slope: float = 2.6e-3        # slope of the passive gait during the warm start
    hip_moment_sign: float = HIP_MOMENT_SIGN   # generalized force on theta_j per unit M_j
    history: tuple = (0.0, 0.0)         # (theta, omega) of both legs before t = 0
    rtol: float = 1e-8                  # integrator tolerance
    max_stride_time: float = 10.0       # no stride for this long: stalled [s]

    def __post_init__(self):
        if self.coupling not in COUPLINGS:
            raise ValueError('coupling = %r; allowed: %s' % (self.coupling,
                                                             ', '.join(COUPLINGS)))
        if not (self.warmup >= 0.0 and math.isfinite(self.warmup)):
            raise ValueError('warmup = %r must be >= 0 s' % (self.warmup,))
        if self.hip_moment_sign not in (-1.0, 1.0):
            raise ValueError('hip_moment_sign must be -1 or +1')
        if self.cpg_right.tau_c != self.cpg_left.tau_c:
            raise ValueError('both CPGs must have the same tau_c')
        # the warm-up must end on a control period (the graph switches there)
        n = self.warmup / self.control_period
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):
            raise ValueError('warmup = %g s is not a whole number of control periods' %
                             self.warmup)

    @property
    def warmup_walker(self) -> WalkerParams:
        return dataclasses.replace(self.walker, slope=self.warmup_slope)


@dataclasses.dataclass
class LoopResult:
    config: LoopConfig
    strides: List[StrideMetrics]
    walks: bool
    kind: str                   # 'walking', 'fall' or 'stall'
    reason: str
    t_end: float                # [s]
    t_closed: float             # when the loop closed [s]
    converged: bool
    trace: Optional[dict] = None   # arrays t, theta_r/l, omega_r/l, M_r/l at period spacing
    stats: Optional[dict] = None

    @property
    def last(self) -> Optional[StrideMetrics]:
        return self.strides[-1] if self.strides else None


def initial_walker_state(cfg: LoopConfig):
    """The passive gait for the warm start (K_h of the run, slope warmup_slope) on the
    section, or the stored state nearest to it when the search fails."""
    from walker_sim.loop.passive_gait import default_initial_state, find_passive_gait
    from walker_sim.loop import stride_map as gait
    res = find_passive_gait(cfg.warmup_walker, max_strides=60, conv_tol=1e-6)
    if res.gait is not None:
        return gait.full_state(res.gait.z), 'passive gait at K_h = %g, slope = %g' % (
            cfg.walker.hip_stiffness, cfg.warmup_slope)
    y0, _, desc = default_initial_state(cfg.warmup_walker)
    return y0, desc


class _Run:
    """Shared bookkeeping: strides, fall/stall detection, trace."""

    def __init__(self, cfg: LoopConfig, duration: float, on_stride, trace: bool, q0: int,
                 until_converged: Optional[float] = None):
        self.cfg = cfg
        self.until_converged = until_converged
        self.done = False
        self.tracker = StrideTracker(cfg.walker.total_mass)
        self.on_stride = on_stride
        self.q0 = q0
        self.closed = False
        self.t_closed = cfg.warmup
        self.kind, self.reason = 'walking', ''
        self.last_up = None
        self.trace = {k: [] for k in ('t', 'theta_r', 'theta_l', 'omega_r', 'omega_l',
                                      'M_r', 'M_l')} if trace else None

    def crossing(self, t, d, y):
        q = self.q0
        c = Crossing(t, int(d), y[wm.X_H], y[q + 1], y[q + 2], y[q + 3], y[q + 4])
        if d > 0:
            self.last_up = t
        if not self.closed:
            return
        st = self.tracker.add(c)
        if st is not None:
            if self.on_stride is not None:
                self.on_stride(st)
            if st.S <= 0.0:
                self.kind, self.reason = 'stall', ('stall: the stride went backwards '
                                                   '(S = %.4f m)' % st.S)
            elif (self.until_converged is not None
                  and converged(self.tracker.strides, self.until_converged)):
                self.done = True

    def status(self, res, t, y):
        if res.status == 1:
            self.kind, self.reason = 'fall', ('fall: the hip dropped below %.2f m at '
                                              't = %.3f s' % (y[wm.Y_H], t))
        elif res.status == -4:
            self.kind, self.reason = 'stall', ('stall: chattering contact at t = %.3f s '
                                               '(the walker came to rest)' % t)
        elif res.status < 0:
            self.kind, self.reason = 'stall', ('integration stopped at t = %.3f s: %s'
                                               % (t, res.message))
        elif self.closed:
            ref = self.t_closed if self.last_up is None else max(self.last_up, self.t_closed)
            if t - ref > self.cfg.max_stride_time:
                self.kind, self.reason = 'stall', (
                    'stall: no stride completed within %.1f s (t = %.3f s, hip speed %.3f '
                    'm/s)' % (self.cfg.max_stride_time, t, y[wm.VX_H]))
        return self.kind == 'walking' and not self.done

    def record(self, t, y, m_r, m_l):
        tr = self.trace
        tr['t'].append(t)
        tr['theta_r'].append(y[wm.TH_R])
        tr['theta_l'].append(y[wm.TH_L])
        tr['omega_r'].append(y[wm.OM_R])
        tr['omega_l'].append(y[wm.OM_L])
        tr['M_r'].append(m_r)
        tr['M_l'].append(m_l)

    def result(self, t_end, stats):
        strides = self.tracker.strides
        tr = None if self.trace is None else {k: np.asarray(v) for k, v in self.trace.items()}
        tol = 1e-4 if self.until_converged is None else self.until_converged
        conv = self.done or converged(strides, tol)
        return LoopResult(self.cfg, strides, self.kind == 'walking', self.kind, self.reason,
                          t_end, self.t_closed, conv, tr, stats)


def run_sampled(cfg: LoopConfig, duration: float, y0=None, on_stride: Callable = None,
                trace: bool = False, reference: bool = False, batch: int = 2000,
                until_converged: Optional[float] = None, changes=()) -> LoopResult:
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
    """
    h = cfg.control_period
    if y0 is None:
        y0, _ = initial_walker_state(cfg)
    model = WalkerModel(cfg.warmup_walker if cfg.warmup > 0 else cfg.walker)
    p = model.param_vector()
    integ = Radau(model, rtol=cfg.rtol, bound=reference)
    integ.reset(0.0, y0, p)
    steppers = (CpgStepper(cfg.cpg_right, h, history=cfg.history),
                CpgStepper(cfg.cpg_left, h, history=cfg.history))
    run = _Run(cfg, duration, on_stride, trace, wm.W_GROUND, until_converged)
    n_warm = int(round(cfg.warmup / h))
    n_total = n_warm + int(round(duration / h))
    if reference:
        if changes:
            raise ValueError('changes are supported by the compiled loop only')
        _sampled_python(cfg, integ, p, steppers, run, n_warm, n_total)
    else:
        todo = sorted(((int(math.ceil(t / h - 1e-9)), r, lf, w) for t, r, lf, w in changes),
                      key=lambda c: c[0])
        _sampled_kernel(cfg, integ, p, steppers, run, n_warm, n_total, batch, todo)
    return run.result(integ.t, integ.stats())


def _sampled_python(cfg, integ, p, steppers, run, n_warm, n_total):
    """Period by period with WalkerStepper and CpgStepper: the node graph's computation."""
    h = cfg.control_period
    sign = cfg.hip_moment_sign
    walker = WalkerStepper(cfg.warmup_walker if n_warm > 0 else cfg.walker, h, integ.y,
                           rtol=cfg.rtol)
    walker.integ = integ      # the same integrator the node's WalkerStepper builds (bound)
    queues = [collections.deque(m for _, m in s.pre_commands) for s in steppers]
    for k in range(n_total):
        if k == n_warm:
            run.closed = True
            if n_warm > 0:
                walker.set_params(cfg.walker)
        th_r, om_r, th_l, om_l = walker.leg_sample()
        queues[0].append(steppers[0].step(th_r, om_r, k)[1])
        queues[1].append(steppers[1].step(th_l, om_l, k)[1])
        m_r = queues[0].popleft()
        m_l = queues[1].popleft()
        if run.trace is not None:
            run.record(k * h, walker.y, m_r, m_l)
        tau = (sign * m_r, sign * m_l) if run.closed else (0.0, 0.0)
        res = walker.step(*tau)
        for te, de, ye in res.crossings:
            run.crossing(te, de, ye)
        if not run.status(res, integ.t, integ.y):
            break


def _sampled_kernel(cfg, integ, p, steppers, run, n_warm, n_total, batch, changes=()):
    from walker_sim.loop import sampled_kernels as sk
    from cpg_controller.core.cpg_core import param_tuple
    from walker_sim.core.radau import AdvanceResult
    h = cfg.control_period
    n_delay = steppers[0].n_delay
    cx = np.array([st.x for st in steppers], dtype=float)
    cprev = np.array([st.prev for st in steppers], dtype=float)
    cfirst = np.array([1 if st.first else 0 for st in steppers], dtype=np.int64)
    cprm = np.array([param_tuple(st.params) for st in steppers], dtype=float)
    ring = np.zeros((2, n_delay + 1))
    for leg, st in enumerate(steppers):
        for j, m in st.pre_commands:
            ring[leg, j % (n_delay + 1)] = m
    k = integ.k
    model = integ.model
    integ.opt[k.O_MAXREC] = 0
    io = np.zeros(3, dtype=np.int64)
    tv = np.array([integ.t])
    out = np.zeros(2, dtype=np.int64)
    tr = np.zeros((0, 7))
    kk = 0
    walker = cfg.walker
    changes = list(changes)
    while kk < n_total:
        closed = kk >= n_warm
        while changes and changes[0][0] <= kk:
            _, c_r, c_l, c_w = changes.pop(0)
            for leg, c in ((0, c_r), (1, c_l)):
                if c is not None:
                    cprm[leg] = param_tuple(c)
            if c_w is not None:
                walker = c_w
                # as walker_sim does: at once, with the warm-start slope until it closes
                p = WalkerModel(walker if run.closed else dataclasses.replace(
                    walker, slope=cfg.warmup_slope)).param_vector()
        if closed and not run.closed:
            run.closed = True
            p = WalkerModel(walker).param_vector()
        k1 = min(kk + batch, n_total if closed else n_warm)
        if changes:
            k1 = min(k1, max(changes[0][0], kk + 1))
        if run.trace is not None:
            tr = np.full((k1 - kk, 7), np.nan)
        io[0] = 0
        sk.run_periods(model.rhs, model.events, model.mode_key, tv, integ.y, p, integ.s,
                       integ.atol, integ.ev_kind, integ.ev_dir, integ.opt, integ.mem,
                       integ.counters, integ._ev_t, integ._ev_i, integ._ev_d, integ._ev_y,
                       io, cx, cprev, cfirst, cprm, ring, n_delay, kk, k1, h, closed,
                       cfg.hip_moment_sign, tr, kk, out)
        integ.t = float(tv[0])
        n_done = int(out[0]) - kk
        kk = int(out[0])
        if run.trace is not None:
            for row in tr[:n_done]:
                run.record(row[0], {wm.TH_R: row[1], wm.TH_L: row[2], wm.OM_R: row[3],
                                    wm.OM_L: row[4]}, row[5], row[6])
        ne = int(io[0])
        for i in range(ne):
            if integ._ev_i[i] == wm.G_SECTION:
                run.crossing(integ._ev_t[i], integ._ev_d[i], integ._ev_y[i].copy())
        res = AdvanceResult(int(out[1]), integ.t, None, None, None, None, None)
        if not run.status(res, integ.t, integ.y):
            break


def run_continuous(cfg: LoopConfig, duration: float, y0=None, on_stride: Callable = None,
                   trace: bool = False, until_converged: Optional[float] = None,
                   batch_seconds: float = 2.0, history_capacity: int = 8192
                   ) -> LoopResult:
    """The continuous coupling (paper's model) for ``duration`` seconds after warm-up.

    The compiled driver ``coupled_kernels.run_chunks`` integrates in chunks of tau_c and
    keeps the integrator's step polynomials of the last tau_c in p, where the right-hand
    side reads the delayed leg state from; Python sees it every ``batch_seconds``.
    """
    from walker_sim.loop import coupled_kernels as ck
    from walker_sim.core.radau import AdvanceResult
    h = cfg.control_period
    if y0 is None:
        y0, _ = initial_walker_state(cfg)
    closed = cfg.warmup <= 0.0
    model = CoupledModel(cfg.walker if closed else cfg.warmup_walker)
    hist = (tuple(cfg.history), tuple(cfg.history))
    tau_c = cfg.cpg_right.tau_c
    head = model.param_vector(cfg.cpg_right, cfg.cpg_left, closed, cfg.hip_moment_sign, hist)
    cap = int(history_capacity)
    p = np.ascontiguousarray(np.concatenate([head, np.zeros(cap * cm.SEG_LEN)]))
    integ = Radau(model, rtol=cfg.rtol, step_log=512)
    integ.reset(0.0, CoupledModel.state(y0), p)
    integ.opt[integ.k.O_MAXREC] = 0
    run = _Run(cfg, duration, on_stride, trace, cm.Q0, until_converged)
    run.closed = closed
    cols = np.array(cm.HIST_COLUMNS, dtype=np.int64)
    io = np.zeros(3, dtype=np.int64)
    tv = np.array([0.0])
    t_close = cfg.warmup
    t_end = cfg.warmup + duration
    n_trace = 0
    n = cm.N_STATE
    while tv[0] < t_end - 1e-12:
        t = float(tv[0])
        if not run.closed and t >= t_close - 1e-12:
            run.closed = True
            p[cm.P_CLOSED] = 1.0
            p[:wm.N_PARAM] = WalkerModel(cfg.walker).param_vector()
        t_stop = min(t + batch_seconds, t_end)
        if not run.closed:
            t_stop = min(t_stop, t_close)
        if run.trace is not None:
            k1 = int(math.floor(t_stop / h + 1e-9))
            ts = np.arange(n_trace, k1 + 1) * h
        else:
            ts = np.zeros(0)
        ys = np.full((len(ts), n), np.nan)
        io[:] = 0
        status = ck.run_chunks(model.rhs, model.events, model.mode_key, tv, integ.y, p,
                               integ.s, integ.atol, integ.ev_kind, integ.ev_dir, t_stop,
                               integ.opt, integ.mem, integ.counters, integ._ev_t, integ._ev_i,
                               integ._ev_d, integ._ev_y, ts, ys, integ._hl, io, cols, cap)
        integ.t = float(tv[0])
        if status == 4:
            raise RuntimeError('the delay history needs more than %d integrator steps per '
                               'tau_c; raise history_capacity' % cap)
        for row, tt in zip(ys[:io[1]], ts[:io[1]]):
            run.record(tt, row, _moment_of(row, cm.CPG_R, cfg.cpg_right),
                       _moment_of(row, cm.CPG_L, cfg.cpg_left))
        n_trace += int(io[1])
        for i in range(int(io[0])):
            if integ._ev_i[i] == wm.G_SECTION:
                run.crossing(integ._ev_t[i], integ._ev_d[i], integ._ev_y[i].copy())
        res = AdvanceResult(int(status), integ.t, None, None, None, None, None)
        if not run.status(res, integ.t, integ.y):
            break
    return run.result(integ.t, integ.stats())


def _moment_of(y, c, prm: CpgParams) -> float:
    from cpg_controller.core.cpg_core import moment
    return moment(y[c], y[c + 2], prm.k_ee, prm.k_ef)


def run(cfg: LoopConfig, duration: float, **kw) -> LoopResult:
    """Run the configured coupling."""
    if cfg.coupling == 'sampled':
        return run_sampled(cfg, duration, **kw)
    return run_continuous(cfg, duration, **kw)
