"""The closed loop's stride map (pure): the continuous coupling from one upward section
crossing to the next, on a state z that holds the walker, both CPGs and the delay lines.

The CPG-driven walker converges slowly (its largest multiplier is 0.971 at the paper's
default, 0.998 at Sect. 3.3's slowest gait), so a transient takes hundreds to thousands of
seconds to come within 1e-5 of its gait. Its gait is instead found as a fixed point of
this map, the stride map of the *continuous* coupling (the paper's model,
``coupled_model``): ``coupled_newton`` solves P(z) = z, ``coupled_jacobian`` gives the
map's forward-difference Jacobian and Floquet multipliers, ``coupled_fixed_point`` starts
Newton from a configuration and continues the fixed point along a parameter.

The section is the passive walker's: theta_r - theta_l crosses zero upwards (the walker
model's G_SECTION record event with direction +1). The map's state z (``SectionLayout``):

* the walker on the section, [y_h, theta, vx_h, vy_h, omega_r, omega_l] (x_h is dropped:
  the ground is uniform; theta_r = theta_l = theta there);
* both CPGs, [u_F, v_F, u_E, v_E, phi], right then left;
* the delay lines: the leg samples theta_r, theta_l, omega_r, omega_l at t* - j h,
  j = 1..N (N = tau_c / h, h the history spacing): the delayed feedback the CPGs still have
  to consume. Stored channel by channel (the N theta_r samples, newest first, then
  theta_l, omega_r, omega_l).

One stride from z: the history over [t* - tau_c, t*] is the N + 1 samples (those of z and
the legs at t* itself) joined piecewise (:func:`history_segments`; or onto a reference
history, modelling choice 3) and packed as segments of the coupled model's parameter
vector; the compiled chunk driver
``coupled_kernels.run_chunks`` integrates from t = 0 on the section (switch sign of the
section set to +1, as ``StrideSimulator.start`` does), appending the integrator's own step
polynomials as segments, and stops at each recorded event: the downward crossing splits
the stride, the upward one ends it. The new delay line is read from the segments
(``coupled_kernels.delayed``) at t*' - j h; the energy quadratures start at 0 and give
W and E_exp of the stride.

Modelling choice 1, the continuous coupling. The sampled loop (what the node graph
computes) holds each command over a period of a fixed clock t_k = k h, so it is not
autonomous: its stride map has the extra phase t* mod h, which advances by T/h (mod 1)
each stride, and its gait lies on a torus with no exact fixed point. Measured
(``scripts/fixed_point_checks.py sampled``): its converged strides jitter with that phase
(T by 3e-7, S by 7e-7 relative at h = 1 ms, for ever) around a mean 4.6e-5 (T), 1.5e-4 (S)
and 2.7e-6 (eta) away from the continuous coupling's fixed point, and half that at
h = 0.5 ms (first order, the zero-order hold's h/2 lag). The continuous coupling is
autonomous; its gait is a periodic orbit, the limit of the sampled loop as h -> 0.

Modelling choice 2, the history between the samples. Joined by straight lines (the
``linear`` option) the fixed point is second order in the spacing and noticeably off at
h = 1 ms (S by 8e-6: the slow mode amplifies the small per-stride error by 1/(1 - mu)).
The default ``cubic`` joins them by cubic Hermite pieces, the angles with the sampled rates
as their exact derivatives (theta' = omega): fourth order; at h = 5 ms (N = 10 for
tau_c = 50 ms) T, S and eta are within 2e-9, 6e-8 and 3e-9 of the limit
(``fixed_point_checks.py spacing``), and the map has 56 instead of 216 dimensions for
h = 1 ms. So the default spacing is tau_c / ceil(tau_c / 5 ms) (:func:`default_spacing`),
not the control period, which the continuous coupling does not have.

Modelling choice 3, a heel strike in the delay line. The impact kinks the leg rates and
jolts them within a millisecond, somewhere between two samples, and no interpolation of the
samples follows that. At the paper's gait the last heel strike is 0.126 s before the
section, so from tau_c of about 0.13 s on (Fig. 9 goes to 0.3 s) the fixed point of the
samples interpolated alone is off the gait: S by 3e-5 at tau_c = 0.15 s and h = 5 ms (by
-5e-6 at 2.5 ms: the error goes with where the impact falls between the samples), 1.4e-3
at 0.27 s. So the map can join the samples onto a reference, the exact history of the
stride from a state near the fixed point (:meth:`CoupledStrideMap.keep_reference`: that
history's own step polynomials, heel strike included, plus the interpolated differences
between a state's samples and the reference's). A state whose samples are the
reference's then starts from that history exactly, and what is left is the interpolation
error of the small difference between the two. ``coupled_fixed_point`` solves the fixed
point with the samples alone, then again on the exact history of the stride from it, and
so on until it returns to itself on its own exact history: the continuous coupling's gait,
whatever the spacing and the interpolation, which then only shape the map's Jacobian.

The map's integrator runs at rtol 1e-10 (``MAP_RTOL``): the map is then smooth to 5e-10 of
the block scales (1e-8 at rtol 1e-9), far below the perturbations of its forward-difference
Jacobian (``coupled_jacobian``). :func:`transient_start` runs the continuous coupling from
the warm start to a rough start for Newton.
"""

import dataclasses
import math
from typing import List, Optional

import numpy as np

from cpg_controller.core.cpg_core import delay_samples
from walker_sim.core import radau_status as rs
from walker_sim.core import walker_model as wm
from walker_sim.core.gait_metrics import (Crossing, StrideMetrics, converged,
                                          stride_metrics)
from walker_sim.core.gait_watchdog import GaitWatchdog
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.loop import coupled_model as cm
from walker_sim.loop.config import LoopConfig
from walker_sim.loop.coupled_model import CoupledModel
from walker_sim.loop.stride_map import GaitError
from walker_sim.loop.warm_start import initial_walker_state

WALKER_NAMES = ('y_h', 'theta', 'vx_h', 'vy_h', 'omega_r', 'omega_l')
CPG_NAMES = ('u_F', 'v_F', 'u_E', 'v_E', 'phi')
DELAY_NAMES = ('theta_r', 'theta_l', 'omega_r', 'omega_l')   # cm.HIST_COLUMNS order
Z_CPG_R = 6
Z_CPG_L = 11
Z_DELAY = 16
#: the longest default spacing of the delay-line samples [s]: tau_c / ceil(tau_c / 5 ms)
#: (cubic history: within 5e-8 of the 1 ms spacing in S, see the module docstring)
MAX_DEFAULT_SPACING = 5e-3
#: the integrator tolerance of the map (tight: the Jacobian differences must see the map
#: smooth far below the perturbation: the ``noise`` section of scripts/fixed_point_checks.py)
MAP_RTOL = 1e-10


@dataclasses.dataclass(frozen=True)
class SectionLayout:
    """Where everything is in the stride map's state z (see the module docstring)."""

    n_delay: int        # N samples per channel
    spacing: float      # h between them [s]

    @property
    def size(self) -> int:
        return Z_DELAY + 4 * self.n_delay

    def delay(self, z) -> np.ndarray:
        """The delay line of z as a (4, N) array: channel, sample j - 1 (t* - j h)."""
        return np.asarray(z[Z_DELAY:], float).reshape(4, self.n_delay)

    def names(self) -> List[str]:
        out = list(WALKER_NAMES)
        out += ['cpg_r.' + n for n in CPG_NAMES] + ['cpg_l.' + n for n in CPG_NAMES]
        for c in DELAY_NAMES:
            out += ['%s(t*-%dh)' % (c, j) for j in range(1, self.n_delay + 1)]
        return out

    def blocks(self) -> List[np.ndarray]:
        """Index groups of like quantities (one perturbation and residual scale each)."""
        n = self.n_delay
        idx = []
        idx += [np.array([i]) for i in range(6)]                  # walker: one each
        idx.append(np.array([Z_CPG_R + i for i in range(4)] + [Z_CPG_L + i for i in range(4)]))
        idx.append(np.array([Z_CPG_R + 4, Z_CPG_L + 4]))          # the integrals phi
        if n:
            idx.append(np.arange(Z_DELAY, Z_DELAY + 2 * n))       # delayed angles
            idx.append(np.arange(Z_DELAY + 2 * n, Z_DELAY + 4 * n))   # delayed rates
        return idx

    def scales(self, z) -> np.ndarray:
        """Per-component scale: max(|z_i|, 0.1) for the walker, the largest magnitude of
        the block (at least 0.1) for the CPG states and the delay lines, so a sample that
        happens to be near zero is perturbed like its neighbours."""
        z = np.asarray(z, float)
        sc = np.empty(self.size)
        for b in self.blocks():
            sc[b] = max(float(np.max(np.abs(z[b]))), 0.1)
        return sc


def delay_line_length(tau_c: float, spacing: float) -> int:
    """N = tau_c / h for the history spacing h, or ValueError saying what is allowed."""
    if not (spacing > 0.0 and math.isfinite(spacing)):
        raise ValueError('history spacing = %r must be a positive number of seconds'
                         % (spacing,))
    try:
        return delay_samples(tau_c, spacing)
    except ValueError as e:
        raise ValueError(str(e).replace('control period', 'history spacing')) from None


def default_spacing(tau_c: float) -> float:
    """tau_c / N with N = ceil(tau_c / MAX_DEFAULT_SPACING): at most 5 ms, and a whole
    number of samples for every tau_c (1 for tau_c = 0, where there is no delay line)."""
    if not (tau_c > 0.0):
        return MAX_DEFAULT_SPACING
    return tau_c / max(1, math.ceil(tau_c / MAX_DEFAULT_SPACING - 1e-9))


def history_segments(v, h: float, interpolation: str = 'cubic') -> np.ndarray:
    """History segments (rows of ``coupled_model.SEG_LEN``) joining the samples v (4, N+1;
    channels theta_r, theta_l, omega_r, omega_l; oldest first, the last at t = 0, spacing
    h) over [-N h, 0].

    ``linear``: straight lines between the samples (error h^2/8 |x''|). ``cubic``: cubic
    Hermite pieces, C^1; the angles take the sampled rates as their exact derivatives
    (theta' = omega), the rates take slopes from second-order differences of their samples
    (error O(h^4) for the angles, O(h^3) for the rates on a smooth history).
    """
    v = np.asarray(v, float)
    n = v.shape[1] - 1
    seg = np.zeros((n, cm.SEG_LEN))
    seg[:, 0] = -h * np.arange(n, 0, -1)
    seg[:, 1] = h
    seg[:, 2:6] = v[:, :-1].T
    delta = v[:, 1:] - v[:, :-1]
    if interpolation == 'linear' or n < 2:
        seg[:, 6:10] = delta.T
        return seg
    if interpolation != 'cubic':
        raise ValueError("interpolation = %r; allowed: 'cubic', 'linear'" % (interpolation,))
    slope = np.empty_like(v)
    slope[0:2] = v[2:4]                                     # d theta / dt = omega
    slope[2:4] = np.gradient(v[2:4], h, axis=1, edge_order=2)
    ma, mb = h * slope[:, :-1], h * slope[:, 1:]
    seg[:, 6:10] = ma.T
    seg[:, 10:14] = (3.0 * delta - 2.0 * ma - mb).T
    seg[:, 14:18] = (-2.0 * delta + ma + mb).T
    return seg


@dataclasses.dataclass
class CoupledStride:
    """One stride of the closed loop's map: its metrics and where it ended."""

    metrics: StrideMetrics
    z_end: np.ndarray
    ground_work: float       # work of the ground on the walker over the stride [J]


class CoupledStrideMap:
    """The stride map of the continuous coupling, z -> z' (see the module docstring).

    :param cfg: the closed loop (walker, both CPGs, hip moment sign); its coupling and
        warm-start fields are not used (the map is always the continuous coupling).
    :param spacing: the history spacing h [s] (default :func:`default_spacing`); tau_c
        must be a whole number of it. The continuous coupling has no control period, so
        ``cfg.control_period`` is not used.
    :param rtol: integrator tolerance.
    :param integrator_options: passed on to :class:`Radau` (hmax, ...).
    """

    def __init__(self, cfg: LoopConfig, spacing: Optional[float] = None,
                 rtol: float = MAP_RTOL, history_capacity: int = 8192,
                 interpolation: str = 'cubic', **integrator_options):
        if not isinstance(cfg, LoopConfig):
            raise TypeError('cfg must be a LoopConfig, got %r' % (type(cfg),))
        h = default_spacing(cfg.cpg_right.tau_c) if spacing is None else float(spacing)
        history_segments(np.zeros((4, 3)), 1.0, interpolation)    # checks the name
        self.interpolation = interpolation
        n = delay_line_length(cfg.cpg_right.tau_c, h)
        self.cfg = cfg
        self.layout = SectionLayout(n, h)
        self.tau_c = cfg.cpg_right.tau_c
        self.model = CoupledModel(cfg.walker)
        self.head = self.model.param_vector(cfg.cpg_right, cfg.cpg_left, True,
                                            cfg.hip_moment_sign)
        self.cap = int(history_capacity) + n
        self.p = np.zeros(cm.P_SEG + self.cap * cm.SEG_LEN)
        self.integ = Radau(self.model, rtol=rtol, step_log=512, **integrator_options)
        self.integ.set_max_records(1)
        self._io = np.zeros(3, dtype=np.int64)
        self._cols = np.array(cm.HIST_COLUMNS, dtype=np.int64)
        self._ts = np.zeros(0)                   # dense-output sample times (none)
        self._ys = np.zeros((0, cm.N_STATE))
        self.total_mass = cfg.walker.total_mass
        self.samples = np.zeros((4, 0))
        #: None, or (segments, samples): the exact history that :meth:`load` joins the
        #: samples of z onto (see :meth:`keep_reference`)
        self.reference = None
        self.seconds = 0.0           # simulated seconds, all calls together
        self.strides = 0             # strides simulated, all calls together

    # -- the state on the section <-> the integrator's state and history ---------------
    def load(self, z) -> None:
        """Start the integrator at t = 0 on the section in state z (history included)."""
        z = np.asarray(z, float)
        lay = self.layout
        if z.shape != (lay.size,):
            raise ValueError('z has shape %s, expected (%d,) for N = %d delay samples'
                             % (z.shape, lay.size, lay.n_delay))
        if not np.all(np.isfinite(z)):
            raise ValueError('z is not finite')
        zw = z[:6]
        walker = WalkerModel.state(0.0, zw[0], zw[1], zw[1], zw[2], zw[3], zw[4], zw[5])
        y = CoupledModel.state(walker, z[Z_CPG_R:Z_CPG_R + 5], z[Z_CPG_L:Z_CPG_L + 5])
        p = self.p
        p[:cm.P_SEG] = self.head
        n, h = lay.n_delay, lay.spacing
        seg = ()
        if n:
            v = self._samples(z)
            if self.reference is None:
                seg = history_segments(v, h, self.interpolation)
            else:       # the reference's exact pieces plus the joined differences
                ref, v_ref = self.reference
                seg = cm.sum_segments(ref, history_segments(v - v_ref, h, self.interpolation),
                                      -self.tau_c, 0.0)
            p[cm.P_SEG:cm.P_SEG + len(seg) * cm.SEG_LEN] = seg.ravel()
            # before the first segment (never read: t - tau_c >= -tau_c), the oldest sample
            p[cm.P_HIST:cm.P_HIST + 4] = v[0, 0], v[2, 0], v[1, 0], v[3, 0]
        p[cm.P_NSEG] = len(seg)
        self.integ.reset(0.0, y, p)
        self.integ.s[wm.G_SECTION] = 1.0      # on the section, just crossed upwards

    def _samples(self, z) -> np.ndarray:
        """The samples v_j at t = -j h, j = 0..N of z (v_0: the legs now), oldest first,
        as a (4, N+1) array in ``DELAY_NAMES`` order."""
        now = np.array([z[1], z[1], z[4], z[5]])        # theta_r = theta_l on the section
        return np.concatenate([self.layout.delay(z)[:, ::-1], now[:, None]], axis=1)

    def keep_reference(self, z) -> None:
        """Take the exact history that the stride from z ends with as the reference: from
        now on :meth:`load` joins the differences of a state's samples from the reference's
        onto the reference's own pieces, so a state whose samples are the reference's
        starts from that history exactly, heel strikes and all (modelling choice 3 of the
        module docstring). ``reference = None`` goes back to the samples alone.
        """
        st = self.stride(z)
        t1 = self.integ.t
        n = int(self.p[cm.P_NSEG])
        seg = self.p[cm.P_SEG:cm.P_SEG + n * cm.SEG_LEN].reshape(n, cm.SEG_LEN)
        seg = seg[(seg[:, 0] + seg[:, 1] > t1 - self.tau_c) & (seg[:, 0] < t1)].copy()
        seg[:, 0] -= t1
        self.reference = (seg, self._samples(st.z_end))

    def read(self, t: float, y) -> np.ndarray:
        """z of the integrator's state y on the section at time t (the delay line from the
        history segments in p)."""
        lay = self.layout
        z = np.empty(lay.size)
        z[:6] = (y[wm.Y_H], 0.5 * (y[wm.TH_R] + y[wm.TH_L]), y[wm.VX_H], y[wm.VY_H],
                 y[wm.OM_R], y[wm.OM_L])
        z[Z_CPG_R:Z_CPG_R + 5] = y[cm.CPG_R:cm.CPG_R + 5]
        z[Z_CPG_L:Z_CPG_L + 5] = y[cm.CPG_L:cm.CPG_L + 5]
        if lay.n_delay:
            z[Z_DELAY:] = self.sample_history(t, y, lay.spacing * np.arange(1, lay.n_delay + 1)
                                              ).ravel()
        return z

    def sample_history(self, t: float, y, lags) -> np.ndarray:
        """The leg states (4, len(lags)) at t - lag for lags in [0, tau_c], from p."""
        delayed = cm.kernels().delayed
        yy = np.ascontiguousarray(y, dtype=float)
        out = np.empty((4, len(lags)))
        for i, lag in enumerate(lags):
            out[:, i] = delayed(t - lag + self.tau_c, yy, self.p)
        return out

    # -- integrating ---------------------------------------------------------------------
    def _run(self, t_stop: float, max_records: int) -> int:
        """run_chunks to t_stop (or the max_records-th recorded event); the status. Dense
        output goes to ``self._ts``/``self._ys`` (the next sample: ``self._io[1]``)."""
        integ = self.integ
        integ.set_max_records(max_records)
        self._io[0] = 0
        self._io[2] = 0
        tv, y, p, s, atol, ev_kind, ev_dir = integ.kernel_args(self.p)
        ck = cm.kernels()
        model = self.model
        status = ck.run_chunks(model.rhs, model.events, model.mode_key, tv, y, p, s, atol,
                               ev_kind, ev_dir, float(t_stop), *integ.log_args(), self._ts,
                               self._ys, integ.step_log, self._io, self._cols, self.cap)
        if status == ck.HISTORY_FULL:
            # thousands of steps within tau_c: what a chattering contact does (a walker
            # that came to rest); a stall like the integrator's own Zeno guard
            raise GaitError('stall: more than %d integrator steps within tau_c at t = %.3f '
                            's (the contact chatters: the walker came to rest or rolls '
                            'back)' % (self.cap, integ.t))
        return int(status)

    def next_crossing(self, watchdog: GaitWatchdog, t_limit: float):
        """Integrate to the next upward section crossing: (t, y, half) with half the
        downward crossing (t, x_h) before it, or GaitError with the watchdog's reason."""
        integ = self.integ
        half = None
        while True:
            status = self._run(t_limit, 1)
            if status == rs.ST_RECORDS:
                ev = integ.recorded_events(int(self._io[0]), wm.G_SECTION)
                if not ev:
                    continue
                te, _, de, ye = ev[-1]
                if de < 0:
                    half = (te, ye[wm.X_H])
                    continue
                v = watchdog.crossing(te, +1, ye[wm.X_H])
                if v is not None:
                    raise GaitError(v.reason)
                return te, ye, half
            if status == rs.ST_DONE and integ.t < t_limit:
                continue                  # the driver's event log was nearly full
            v = watchdog.status(status, integ.t, integ.y, integ.s)
            if v is None:
                v = watchdog.status(status, t_limit, integ.y, integ.s)
            raise GaitError(v.reason if v is not None else
                            'integration stopped: %s' % rs.message(status))

    def _stride(self, index: int, t0: float, y0, watchdog) -> CoupledStride:
        """Integrate the stride starting at the crossing (t0, y0) already loaded."""
        t1, y1, half = self.next_crossing(watchdog, t0 + self.cfg.max_stride_time)
        q = cm.Q0
        c0 = Crossing(t0, 1, y0[wm.X_H], y0[q + 1], y0[q + 2], y0[q + 3], y0[q + 4])
        c1 = Crossing(t1, 1, y1[wm.X_H], y1[q + 1], y1[q + 2], y1[q + 3], y1[q + 4])
        ch = None if half is None else Crossing(half[0], -1, half[1], 0.0, 0.0, 0.0, 0.0)
        st = stride_metrics(index, c0, c1, self.total_mass, ch)
        return CoupledStride(st, self.read(t1, y1), y1[cm.W_GROUND] - y0[cm.W_GROUND])

    def stride(self, z, index: int = 0, sample_times=None) -> CoupledStride:
        """One stride of the map from z (x_h, time and the quadratures start at 0); with
        ``sample_times`` (ascending, within the stride) the leg states there are in
        :attr:`samples` afterwards, (4, n) in ``DELAY_NAMES`` order."""
        self.load(z)
        self._io[1] = 0
        if sample_times is not None:
            self._ts = np.ascontiguousarray(sample_times, dtype=float)
            self._ys = np.full((len(self._ts), cm.N_STATE), np.nan)
        watchdog = GaitWatchdog(self.model.walker.fall_height, self.cfg.max_stride_time)
        watchdog.arm(0.0, 0.0)
        try:
            st = self._stride(index, 0.0, self.integ.y.copy(), watchdog)
        finally:
            self.seconds += self.integ.t
            if sample_times is not None:
                self.samples = self._ys[:, list(cm.HIST_COLUMNS)].T.copy()
                self._ts = np.zeros(0)
                self._ys = np.zeros((0, cm.N_STATE))
        self.strides += 1
        return st

    def orbit_history(self, z, lags) -> np.ndarray:
        """The leg states (4, len(lags)) ``lag`` seconds before the section on the periodic
        orbit through the fixed point z: the stride from z at T - (lag mod T) (two strides:
        one for T, one sampling). For a new delay line when tau_c or h changes."""
        T = self.stride(z).metrics.T
        lags = np.asarray(lags, float)
        ts = np.minimum(T - np.mod(lags, T), T * (1.0 - 1e-9))   # within this stride
        order = np.argsort(ts)
        self.stride(z, sample_times=ts[order])
        out = np.empty((4, len(lags)))
        out[:, order] = self.samples
        return out

    def __call__(self, z, k: int = 1):
        """The map applied k times (each from the resampled state the previous one
        returned): (z_k, [CoupledStride, ...]). Raises GaitError when it falls or stalls."""
        out = []
        for i in range(k):
            st = self.stride(z, i)
            out.append(st)
            z = st.z_end
        return z, out


@dataclasses.dataclass
class TransientStart:
    """Where a continuous-coupling transient left the map: a starting point for Newton."""

    z: np.ndarray
    strides: List[StrideMetrics]
    converged: bool
    seconds: float            # simulated, warm start included [s]


def transient_start(smap: CoupledStrideMap, y0=None, until_converged: float = 1e-2,
                    max_duration: float = 30.0) -> TransientStart:
    """The continuous coupling from the warm start (as ``closed_loop.run_continuous``: the
    passive gait, ``cfg.warmup`` s open loop on the warm-start slope, then closed) until
    its strides are within ``until_converged`` of their limit (``gait_metrics.converged``)
    or ``max_duration`` closed-loop seconds have passed; z at the last upward crossing."""
    cfg = smap.cfg
    if y0 is None:
        y0, _ = initial_walker_state(cfg)
    history = (tuple(cfg.history), tuple(cfg.history))
    closed = cfg.warmup <= 0.0
    p = smap.p
    p[:cm.P_SEG] = CoupledModel(cfg.start_walker).param_vector(
        cfg.cpg_right, cfg.cpg_left, closed, cfg.hip_moment_sign, history)
    integ = smap.integ
    integ.reset(0.0, CoupledModel.state(y0), p)
    watchdog = GaitWatchdog(smap.model.walker.fall_height, cfg.max_stride_time)
    try:
        while not closed and integ.t < cfg.warmup:
            status = smap._run(cfg.warmup, 0)
            if status != rs.ST_DONE:
                v = watchdog.status(status, integ.t, integ.y, integ.s)
                raise GaitError('during the warm start: %s' % (
                    v.reason if v else rs.message(status)))
        p[:cm.P_SEG] = smap.head              # closed, on the run's own slope
        watchdog.arm(integ.t)
        t0, y0c, _ = smap.next_crossing(watchdog, integ.t + cfg.max_stride_time)
        strides = []
        while True:
            st = smap._stride(len(strides), t0, y0c, watchdog)
            strides.append(st.metrics)
            t0, y0c = integ.t, integ.y.copy()
            if converged(strides, until_converged) or t0 - cfg.warmup >= max_duration:
                break
    finally:
        smap.seconds += integ.t
    return TransientStart(st.z_end, strides, converged(strides, until_converged), integ.t)
