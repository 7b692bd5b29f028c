"""The continuous coupling: the paper's model, walker and both CPGs as one DDE (pure).

Walker and CPGs are one stiff system (:class:`CoupledModel`); the delayed leg state is read
from the integrator's own step polynomials. The compiled driver
``coupled_kernels.run_chunks`` integrates in chunks of at most tau_c, so the delayed
window of a chunk always lies in steps already taken, and keeps the step polynomials of
the last tau_c in the parameter vector, where the right-hand side reads them; Python sees
the run every ``batch_seconds``.
"""

import math
from typing import Callable, Optional

import numpy as np

from cpg_controller.core.cpg_core import moment, param_tuple
from walker_sim.core import walker_model as wm
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.loop import coupled_model as cm
from walker_sim.loop.config import LoopConfig, LoopResult
from walker_sim.loop.coupled_model import CoupledModel
from walker_sim.loop.loop_run import LoopRun
from walker_sim.loop.warm_start import initial_walker_state

def run_continuous(cfg: LoopConfig, duration: float, y0=None, on_stride: Callable = None,
                   trace: bool = False, until_converged: Optional[float] = None,
                   batch_seconds: float = 2.0, history_capacity: int = 8192
                   ) -> LoopResult:
    """The continuous coupling (paper's model) for ``duration`` seconds after warm-up."""
    h = cfg.control_period
    if y0 is None:
        y0, _ = initial_walker_state(cfg)
    closed = cfg.warmup <= 0.0
    model = CoupledModel(cfg.start_walker)
    hist = (tuple(cfg.history), tuple(cfg.history))
    head = model.param_vector(cfg.cpg_right, cfg.cpg_left, closed, cfg.hip_moment_sign, hist)
    cap = int(history_capacity)
    p = np.ascontiguousarray(np.concatenate([head, np.zeros(cap * cm.SEG_LEN)]))
    integ = Radau(model, rtol=cfg.rtol, step_log=512)
    integ.reset(0.0, CoupledModel.state(y0), p)
    integ.set_max_records(0)
    run = LoopRun(cfg, on_stride, trace, cm.Q0, until_converged)
    if closed:
        run.close(0.0)
    prm = (param_tuple(cfg.cpg_right), param_tuple(cfg.cpg_left))
    cols = np.array(cm.HIST_COLUMNS, dtype=np.int64)
    io = np.zeros(3, dtype=np.int64)
    t_end = cfg.warmup + duration
    n_trace = 0
    while integ.t < t_end - 1e-12:
        if not run.closed and integ.t >= cfg.warmup - 1e-12:
            run.close(cfg.warmup)
            p[cm.P_CLOSED] = 1.0
            p[:wm.N_PARAM] = WalkerModel(cfg.walker).param_vector()
        t_stop = min(integ.t + batch_seconds, t_end)
        if not run.closed:
            t_stop = min(t_stop, cfg.warmup)
        if run.trace is not None:
            ts = np.arange(n_trace, int(math.floor(t_stop / h + 1e-9)) + 1) * h
        else:
            ts = np.zeros(0)
        ys = np.full((len(ts), cm.N_STATE), np.nan)
        io[:] = 0
        tv, y, p, s, atol, ev_kind, ev_dir = integ.kernel_args(p)
        ck = cm.kernels()           # compiled on first use, not at import
        status = ck.run_chunks(
            model.rhs, model.events, model.mode_key, tv, y, p, s, atol, ev_kind, ev_dir,
            t_stop, *integ.log_args(), ts, ys, integ.step_log, io, cols, cap)
        if status == ck.HISTORY_FULL:
            raise RuntimeError('the delay history needs more than %d integrator steps per '
                               'tau_c; raise history_capacity' % cap)
        for row, tt in zip(ys[:io[1]], ts[:io[1]]):
            run.record(tt, row[wm.TH_R], row[wm.TH_L], row[wm.OM_R], row[wm.OM_L],
                       _moment(row, cm.CPG_R, prm[0]), _moment(row, cm.CPG_L, prm[1]))
        n_trace += int(io[1])
        for te, _, de, ye in integ.recorded_events(int(io[0]), wm.G_SECTION):
            run.crossing(te, de, ye)
        if not run.status(int(status), integ.t, integ.y, integ.s):
            break
    return run.result(integ.t, integ.stats())


def _moment(y, c, prm) -> float:
    """The CPG moment M (Eq. C.8) of the coupled state's CPG block at index c."""
    return moment(y[c], y[c + 2], prm[5], prm[6])
