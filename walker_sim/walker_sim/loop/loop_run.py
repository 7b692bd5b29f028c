"""Bookkeeping shared by both couplings' drivers: strides, the watchdog, the trace (pure).

A driver advances the walker in pieces and reports to one :class:`LoopRun`: every section
crossing (:meth:`crossing`), the integrator's status after each piece (:meth:`status`,
which says whether to go on) and, when traced, the leg states and moments per control
period (:meth:`record`). :meth:`result` makes the :class:`LoopResult`.
"""

from typing import Callable, Optional

import numpy as np

from walker_sim.core import walker_model as wm
from walker_sim.core.gait_metrics import Crossing, StrideTracker, converged
from walker_sim.core.gait_watchdog import GaitWatchdog
from walker_sim.core.walker_model import WalkerModel
from walker_sim.loop.config import LoopConfig, LoopResult

TRACE_KEYS = ('t', 'theta_r', 'theta_l', 'omega_r', 'omega_l', 'M_r', 'M_l')


class LoopRun:
    """One closed-loop run's strides and verdict.

    :param q0: index of the first energy quadrature in the driver's state vector (the
        walker's own layout or the coupled model's).
    :param until_converged: stop once the strides agree to this relative tolerance.
    """

    def __init__(self, cfg: LoopConfig, on_stride: Optional[Callable], trace: bool, q0: int,
                 until_converged: Optional[float] = None):
        self.cfg = cfg
        self.until_converged = until_converged
        self.done = False
        self.tracker = StrideTracker(cfg.walker.total_mass)
        self.on_stride = on_stride
        self.q0 = q0
        self.closed = False
        self.t_closed = cfg.warmup
        self.watchdog = GaitWatchdog(WalkerModel(cfg.walker).fall_height,
                                     cfg.max_stride_time)
        self.trace = {k: [] for k in TRACE_KEYS} if trace else None

    def close(self, t: float) -> None:
        """The loop closes at t: strides count and the watchdog judges from now on."""
        self.closed = True
        self.t_closed = t
        self.watchdog.arm(t)

    def crossing(self, t, d, y) -> None:
        """A section crossing at t in direction d with the driver's state y."""
        q = self.q0
        self.watchdog.crossing(t, d, y[wm.X_H])
        if not self.closed:
            return
        c = Crossing(t, int(d), y[wm.X_H], y[q + 1], y[q + 2], y[q + 3], y[q + 4])
        st = self.tracker.add(c)
        if st is None:
            return
        if self.on_stride is not None:
            self.on_stride(st)
        if (self.until_converged is not None
                and converged(self.tracker.strides, self.until_converged)):
            self.done = True

    def status(self, status: int, t: float, y, signs=None) -> bool:
        """The integrator's status after a piece ending at t; True: go on."""
        self.watchdog.status(status, t, y, signs)
        return self.watchdog.walking and not self.done

    def record(self, t, th_r, th_l, om_r, om_l, m_r, m_l) -> None:
        for key, v in zip(TRACE_KEYS, (t, th_r, th_l, om_r, om_l, m_r, m_l)):
            self.trace[key].append(v)

    def result(self, t_end, stats) -> LoopResult:
        strides = self.tracker.strides
        tr = None if self.trace is None else {k: np.asarray(v) for k, v in self.trace.items()}
        tol = 1e-4 if self.until_converged is None else self.until_converged
        conv = self.done or converged(strides, tol)
        v = self.watchdog.verdict
        kind = 'walking' if v is None else v.kind
        return LoopResult(self.cfg, strides, v is None, kind, '' if v is None else v.reason,
                          t_end, self.t_closed, conv, tr, stats,
                          'walking' if v is None else v.outcome.value)
