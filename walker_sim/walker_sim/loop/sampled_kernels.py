"""The sampled closed loop (walker + two CPG steppers) as one compiled loop, numba.

Computes exactly what :class:`cpg_controller.core.cpg_core.CpgStepper` and a walker that
integrates period by period compute (the node graph), without a Python round trip per
period: the CPG step is ``cpg_core.rk4_advance`` compiled from the same source, the walker
period is the same ``radau_kernels.integrate``. Driven by
``walker_sim.loop.sampled.run_sampled``; ``tests/test_closed_loop.py`` checks it
against the per-period Python path bit for bit.
"""

import numpy as np
from numba import njit, types

from cpg_controller.core import cpg_core, jitable, reflex
# offsets inside one CPG's parameter tuple and state (cpg_core.PARAM_NAMES, STATE_NAMES)
from cpg_controller.core.cpg_core import (P_BETA as BETA, P_G_D as G_D, P_G_I as G_I,  # noqa: F401
                                          P_G_P as G_P, P_K_EE as K_EE, P_K_EF as K_EF,
                                          P_TAU_A as TAU_A, P_TAU_I as TAU_I,
                                          P_TAU_R as TAU_R, P_U0 as U0, P_W as W, PHI, U_E,
                                          U_F, V_E, V_F)
from walker_sim.core.radau_kernels import EVENTS_T, F8A, KEY_T, RHS_T, integrate
from walker_sim.core.radau_status import ST_DONE
from walker_sim.core.walker_model import OM_R, P_TAU_L, P_TAU_R, TH_R

jitable.register_with_numba()     # the CPG's functions below, compiled unchanged
rk4_advance = cpg_core.rk4_advance
moment = cpg_core.moment
reflex_moment = reflex.reflex_moment


@njit(cache=True)
def cpg_emit(cx, cprev, cfirst, cprm, crow, cframe, ctab, leg, th, om, h):
    """One CpgStepper._emit for leg: advance to the next period with the input ending at
    (th, om) and return its command M [N m] (Eq. C.8), plus the reflex's moment
    (``core.reflex``) when crow[leg] has it on."""
    if cfirst[leg] != 0:
        cfirst[leg] = 0
    else:
        q = cprm[leg]
        r = rk4_advance(cx[leg, U_F], cx[leg, V_F], cx[leg, U_E], cx[leg, V_E], cx[leg, PHI],
                        cprev[leg, 0], cprev[leg, 1], th, om, h, q[TAU_R], q[TAU_A],
                        q[TAU_I], q[BETA], q[W], q[U0], q[G_P], q[G_D], q[G_I])
        for i in range(5):
            cx[leg, i] = r[i]
    cprev[leg, 0] = th           # the sample (theta, omega) the next advance starts from
    cprev[leg, 1] = om
    m = moment(cx[leg, U_F], cx[leg, U_E], cprm[leg, K_EE], cprm[leg, K_EF])
    if crow[leg, 0] != 0.0:
        m = m + reflex_moment(cx[leg, U_F], cx[leg, V_F], cx[leg, U_E], cx[leg, V_E], th, om,
                              crow[leg], cframe[leg], ctab[leg])
    return m


@njit(cache=True)
def _logged(ev_i, n0, n1, index):
    """True when entries n0 .. n1-1 of the event log hold switching function index."""
    for j in range(n0, min(n1, ev_i.shape[0])):
        if ev_i[j] == index:
            return True
    return False


I8A = types.int64[::1]
F8M = types.float64[:, ::1]


# An explicit signature: the model functions arrive as function pointers, so one compiled
# loop serves every process (a dispatcher argument would key the on-disk cache per object).
@njit(types.void(RHS_T, EVENTS_T, KEY_T, F8A, F8A, F8A, F8A, F8A, I8A, I8A, F8A, F8A, I8A,
                 F8A, I8A, I8A, F8M, I8A, F8M, F8M, I8A, F8M, F8M, F8M, F8M, F8M, types.int64,
                 types.int64, types.int64, types.float64, types.boolean, types.float64, F8M,
                 types.int64, I8A, types.int64), cache=True)
def run_periods(rhs, events, mode_key, tv, y, p, s, atol, ev_kind, ev_dir, opt, mem, cnt,
                ev_t, ev_i, ev_d, ev_y, io, cx, cprev, cfirst, cprm, crow, cframe, ctab, ring,
                n_delay, k0, k1, h, closed, sign, tr, tr_k0, out, stop_index):
    """Periods k0 .. k1-1: CPG samples, commands (ring[leg, j % (N+1)] holds period j's),
    walker integration over [k h, (k+1) h). Stops early on a non-zero integrator status,
    when the event log is nearly full, or (stop_index >= 0) after a period in which switching
    function stop_index was logged (a disturbance changes p at the next period);
    out = [next k, status]."""
    ts = np.zeros(0)
    ys = np.zeros((0, y.shape[0]))
    hl = np.zeros((0, 1))
    nr = n_delay + 1
    status = ST_DONE
    k = k0
    while k < k1:
        for leg in range(2):
            m = cpg_emit(cx, cprev, cfirst, cprm, crow, cframe, ctab, leg, y[TH_R + leg],
                         y[OM_R + leg], h)
            ring[leg, (k + n_delay) % nr] = m
        m_r = ring[0, k % nr]
        m_l = ring[1, k % nr]
        if tr.shape[0] > 0:
            r = k - tr_k0
            if 0 <= r < tr.shape[0]:
                tr[r, 0] = k * h
                tr[r, 1] = y[TH_R]
                tr[r, 2] = y[TH_R + 1]
                tr[r, 3] = y[OM_R]
                tr[r, 4] = y[OM_R + 1]
                tr[r, 5] = m_r
                tr[r, 6] = m_l
        if closed:
            p[P_TAU_R] = sign * m_r
            p[P_TAU_L] = sign * m_l
        n0 = io[0]
        status = integrate(rhs, events, mode_key, tv, y, p, s, atol, ev_kind, ev_dir,
                           (k + 1) * h, opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io)
        k += 1
        if status != ST_DONE or io[0] > ev_t.shape[0] - 64:
            break
        if stop_index >= 0 and _logged(ev_i, n0, io[0], stop_index):
            break
    out[0] = k
    out[1] = status
