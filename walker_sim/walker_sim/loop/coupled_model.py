"""The walker with both CPGs integrated together: the paper's continuous coupling.

The state joins the walker's dynamic states, the two CPGs (Appendix C) and the energy
quadratures; the integrator (``radau.Radau``) treats it as one stiff system. The feedback
delay is exact: the right-hand side reads theta_j(t - tau_c), omega_j(t - tau_c) from the
collocation polynomials of the integrator's own past steps (its step log), packed into the
parameter vector by the driver (``walker_sim.loop.continuous``). Before the first
logged step the leg is at the defined history (theta, omega) per leg, the same history
:class:`cpg_controller.core.cpg_core.CpgStepper` uses.

State (23): x_h, y_h, theta_r, theta_l, vx_h, vy_h, omega_r, omega_l (as the walker),
CPG right [u_F, v_F, u_E, v_E, phi], CPG left [same], then the quadratures W_ground,
W_hip_r, W_hip_l, E_abs_r, E_abs_l of the walker (see ``walker_model``), with the hip
input tau_j = closed * sign * M_j.
"""

import numpy as np

from cpg_controller.core import cpg_core
from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core import walker_model as wm
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop.coupled_layout import (  # noqa: F401  (the model's public layout)
    CPG_L, CPG_R, E_ABS_L, E_ABS_R, HIST_COLUMNS, N_DYN, N_STATE, P_CLOSED, P_CPG_L, P_CPG_R,
    P_HIST, P_NSEG, P_SEG, P_SIGN, P_TAU_C, Q0, SEG_LEN, W_GROUND, W_HIP_L, W_HIP_R)


def kernels():
    """The compiled module ``coupled_kernels`` (imported on first use)."""
    from walker_sim.loop import coupled_kernels
    return coupled_kernels


class CoupledModel:
    """Walker + two CPGs as one integrator model (see the module docstring)."""

    n_state = N_STATE
    n_dyn = N_DYN
    n_err = N_STATE
    event_kind = WalkerModel.event_kind
    event_dir = WalkerModel.event_dir
    atol = np.concatenate([WalkerModel.atol[:wm.N_DYN], np.ones(10),
                           WalkerModel.atol[wm.N_DYN:]])

    def __init__(self, params: WalkerParams, fall_height: float = None):
        k = kernels()
        self.walker = WalkerModel(params, fall_height)
        self.params = params
        self.rhs = k.coupled_rhs
        self.events = self.walker.events
        self.mode_key = self.walker.mode_key

    def param_vector(self, cpg_right: CpgParams, cpg_left: CpgParams, closed: bool,
                     sign: float = cpg_core.HIP_MOMENT_SIGN, history=((0.0, 0.0), (0.0, 0.0)),
                     segments=None) -> np.ndarray:
        """p for the given CPG parameters, loop state and packed history segments."""
        if cpg_right.tau_c != cpg_left.tau_c:
            raise ValueError('both CPGs must have the same tau_c')
        seg = np.zeros((0, SEG_LEN)) if segments is None else np.asarray(segments, float)
        head = np.concatenate([
            self.walker.param_vector(),
            [1.0 if closed else 0.0, float(sign), cpg_right.tau_c],
            cpg_core.param_tuple(cpg_right), cpg_core.param_tuple(cpg_left),
            [history[0][0], history[0][1], history[1][0], history[1][1], len(seg)]])
        assert len(head) == P_SEG
        return np.ascontiguousarray(np.concatenate([head, seg.ravel()]))

    def set_walker_params(self, p, params: WalkerParams) -> None:
        """Write new walker parameters (slope, K_h) into p in place."""
        self.walker = WalkerModel(params, self.walker.fall_height)
        self.params = params
        p[:wm.N_PARAM] = self.walker.param_vector()

    @staticmethod
    def state(walker_state, cpg_right=None, cpg_left=None) -> np.ndarray:
        """Coupled state from a walker state (13) and two CPG states (5 each, default 0)."""
        y = np.zeros(N_STATE)
        y[:wm.N_DYN] = walker_state[:wm.N_DYN]
        y[CPG_R:CPG_R + 5] = 0.0 if cpg_right is None else cpg_right
        y[CPG_L:CPG_L + 5] = 0.0 if cpg_left is None else cpg_left
        y[Q0:] = walker_state[wm.N_DYN:wm.N_STATE]
        return y

    @staticmethod
    def walker_state(y) -> np.ndarray:
        """The walker's 13-vector (dynamic states and quadratures) of a coupled state."""
        return np.concatenate([y[:wm.N_DYN], y[Q0:]])

    @staticmethod
    def segments(step_log) -> np.ndarray:
        """History segments (rows of SEG_LEN) from integrator step-log rows."""
        n = N_STATE
        cols = np.array(HIST_COLUMNS)
        out = np.empty((len(step_log), SEG_LEN))
        out[:, 0:2] = step_log[:, 0:2]
        out[:, 2:6] = step_log[:, 2 + cols]
        for k in range(3):
            out[:, 6 + 4 * k:10 + 4 * k] = step_log[:, 2 + (k + 1) * n + cols]
        return out


def sum_segments(a, b, lo: float, hi: float) -> np.ndarray:
    """The sum of two histories given as segments (rows of SEG_LEN, each sorted and
    contiguous) over [lo, hi], as segments on the union of their break points."""
    br = np.concatenate([a[:, 0], a[:, 0] + a[:, 1], b[:, 0], b[:, 0] + b[:, 1], [lo, hi]])
    br = np.unique(br[(br >= lo) & (br <= hi)])
    t0, t1 = br[:-1], br[1:]
    mid = 0.5 * (t0 + t1)
    out = np.empty((len(t0), SEG_LEN))
    out[:, 0] = t0
    out[:, 1] = t1 - t0
    out[:, 2:] = 0.0
    for s in (a, b):
        k = np.clip(np.searchsorted(s[:, 0], mid, 'right') - 1, 0, len(s) - 1)
        out[:, 2:] += _reexpanded(s[k], t0, t1)
    return out


def _reexpanded(seg, t0, t1) -> np.ndarray:
    """The cubics of segments seg (one row per piece) as cubics over [t0, t1] (columns
    2: of a segment): u(th) with th = (t - t0) / (t1 - t0)."""
    al = ((t0 - seg[:, 0]) / seg[:, 1])[:, None]      # where the piece starts, in seg's th
    be = ((t1 - t0) / seg[:, 1])[:, None]             # its length, in seg's th
    c0, c1, c2, c3 = seg[:, 2:6], seg[:, 6:10], seg[:, 10:14], seg[:, 14:18]
    return np.hstack([c0 + al * (c1 + al * (c2 + al * c3)),
                      be * (c1 + al * (2.0 * c2 + 3.0 * al * c3)),
                      be ** 2 * (c2 + 3.0 * al * c3),
                      be ** 3 * c3])
