"""Compiled right-hand side of the walker with both CPGs (continuous coupling), numba.

Layouts in ``coupled_layout``. The CPG equations are ``cpg_core.rates`` itself, compiled
here, so the sampled and the continuous coupling share one source of Eqs. C.1 to C.5.
"""

from numba import njit, types

from cpg_controller.core import cpg_core, jitable
# offsets inside one CPG's parameter tuple and state (cpg_core.PARAM_NAMES, STATE_NAMES)
from cpg_controller.core.cpg_core import (P_BETA as BETA, P_G_D as G_D, P_G_I as G_I,  # noqa: F401
                                          P_G_P as G_P, P_K_EE as K_EE, P_K_EF as K_EF,
                                          P_TAU_A as TAU_A, P_TAU_I as TAU_I,
                                          P_TAU_R as TAU_R, P_U0 as U0, P_W as W, PHI, U_E,
                                          U_F, V_E, V_F)
from walker_sim.loop.coupled_layout import (CPG_L, CPG_R, P_CLOSED, P_CPG_L, P_CPG_R, P_HIST,
                                            P_NSEG, P_SEG, P_SIGN, P_TAU_C, Q0, SEG_LEN)
from walker_sim.core.radau_kernels import (EVENTS_T, F8A, KEY_T, M_H, O_HMIN, RHS_SIG, RHS_T,
                                           integrate)
from walker_sim.core.radau_status import ST_DONE, ST_EVENTS, ST_LOGFULL
from walker_sim.core.walker_kernels import walker_rhs_core
from walker_sim.core.walker_layout import OM_L, OM_R, TH_L, TH_R

jitable.register_with_numba()     # the CPG's functions below, compiled unchanged
rates = cpg_core.rates
moment = cpg_core.moment

#: run_chunks' status when p has no room for more history (beyond the integrator's ST_*)
HISTORY_FULL = 4


@njit(cache=True)
def delayed(t, y, p):
    """(theta_r, theta_l, omega_r, omega_l) at t - tau_c, from the history segments
    in p (binary search), the defined history before them, or y itself when tau_c = 0."""
    tau_c = p[P_TAU_C]
    if tau_c <= 0.0:
        return y[TH_R], y[TH_L], y[OM_R], y[OM_L]
    td = t - tau_c
    nseg = int(p[P_NSEG])
    if nseg == 0 or td < p[P_SEG]:
        return p[P_HIST], p[P_HIST + 2], p[P_HIST + 1], p[P_HIST + 3]
    lo = 0
    hi = nseg - 1
    while lo < hi:           # last segment with t0 <= td
        mid = (lo + hi + 1) // 2
        if p[P_SEG + SEG_LEN * mid] <= td:
            lo = mid
        else:
            hi = mid - 1
    b = P_SEG + SEG_LEN * lo
    h = p[b + 1]
    th = (td - p[b]) / h if h > 0.0 else 1.0
    if th > 1.0:
        th = 1.0
    return (_poly(p, b, 0, th), _poly(p, b, 1, th), _poly(p, b, 2, th), _poly(p, b, 3, th))


@njit(cache=True, inline='always')
def _poly(p, b, i, th):
    """Component i of the collocation polynomial of the segment at p[b:]."""
    return p[b + 2 + i] + th * (p[b + 6 + i] + th * (p[b + 10 + i] + th * p[b + 14 + i]))


@njit(RHS_SIG, cache=True)
def coupled_rhs(t, y, p, s, out):
    """Walker (Appendices A, B) + two CPGs (Appendix C) with the delayed leg feedback."""
    d = delayed(t, y, p)
    tau_r = 0.0
    tau_l = 0.0
    for leg in range(2):
        c = CPG_R if leg == 0 else CPG_L
        b = P_CPG_R if leg == 0 else P_CPG_L
        r = rates(y[c + U_F], y[c + V_F], y[c + U_E], y[c + V_E], y[c + PHI], d[leg],
                  d[2 + leg], p[b + TAU_R], p[b + TAU_A], p[b + TAU_I], p[b + BETA],
                  p[b + W], p[b + U0], p[b + G_P], p[b + G_D], p[b + G_I])
        for i in range(5):
            out[c + i] = r[i]
        tau = p[P_CLOSED] * p[P_SIGN] * moment(y[c + U_F], y[c + U_E], p[b + K_EE],
                                               p[b + K_EF])
        if leg == 0:
            tau_r = tau
        else:
            tau_l = tau
    walker_rhs_core(y, p, s, tau_r, tau_l, out, Q0)


I8A = types.int64[::1]
F8M = types.float64[:, ::1]


@njit(cache=True)
def append_segments(p, hl, nrows, cols, cap):
    """Append step-log rows as history segments to p; False when p has no room."""
    nseg = int(p[P_NSEG])
    n = (hl.shape[1] - 2) // 4
    if nseg + nrows > cap:
        return False
    for r in range(nrows):
        b = P_SEG + SEG_LEN * (nseg + r)
        p[b] = hl[r, 0]
        p[b + 1] = hl[r, 1]
        for i in range(4):
            c = cols[i]
            p[b + 2 + i] = hl[r, 2 + c]
            for k in range(3):
                p[b + 6 + 4 * k + i] = hl[r, 2 + (k + 1) * n + c]
    p[P_NSEG] = nseg + nrows
    return True


@njit(cache=True)
def trim_segments(p, t_keep):
    """Drop the segments that end before t_keep, except the last of them."""
    nseg = int(p[P_NSEG])
    first = 0
    while first < nseg - 1 and p[P_SEG + SEG_LEN * first] + p[P_SEG + SEG_LEN * first + 1] \
            < t_keep:
        first += 1
    if first > 0:
        first -= 1
    if first == 0:
        return
    m = (nseg - first) * SEG_LEN
    src = P_SEG + SEG_LEN * first
    for i in range(m):
        p[P_SEG + i] = p[src + i]
    p[P_NSEG] = nseg - first


# The model functions arrive as function pointers (one compiled driver for every process
# and an on-disk cache that stays valid), like radau_kernels.integrate.
@njit(types.int64(RHS_T, EVENTS_T, KEY_T, F8A, F8A, F8A, F8A, F8A, I8A, I8A, types.float64,
                  F8A, F8A, I8A, F8A, I8A, I8A, F8M, F8A, F8M, F8M, I8A, I8A, types.int64),
      cache=True)
def run_chunks(rhs, events, mode_key, tv, y, p, s, atol, ev_kind, ev_dir, t_stop, opt, mem,
               cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io, cols, cap):
    """Integrate the coupled model to t_stop in chunks of at most tau_c, appending every
    accepted step to the history segments in p (capacity ``cap`` segments) and dropping
    those older than t - tau_c. Returns the integrator status (ST_DONE at t_stop),
    HISTORY_FULL when p's history is full, ST_EVENTS when the event log overflows within
    one chunk (chattering; io[0] is then the log's capacity), or stops early (status 0,
    tv[0] < t_stop) when the event log is nearly full, for the caller to drain it."""
    tau_c = p[P_TAU_C]
    chunk = tau_c if tau_c > 0.0 else 0.05
    status = ST_DONE
    while tv[0] < t_stop:
        t = tv[0]
        t_next = min(t + chunk, t_stop)
        if tau_c > 0.0:
            trim_segments(p, t - tau_c)
        while True:
            io[2] = 0
            if mem[M_H] < opt[O_HMIN]:
                # the chunk ends are sums t + chunk: one can fall a few ulps short of
                # t_stop (ten 0.2 s chunks end at 1.9999999999999998), and the integrator
                # takes the rest as one step and carries 4 times its size over as the next
                # call's first step; below hmin that call would stop at once (ST_HMIN):
                # it starts from h_init instead, as a fresh integrator does
                mem[M_H] = 0.0
            status = integrate(rhs, events, mode_key, tv, y, p, s, atol, ev_kind, ev_dir,
                               t_next, opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io)
            if io[0] > ev_t.shape[0]:
                # the event log overflowed inside one chunk (at most tau_c, or 50 ms): a
                # chattering contact (a walker come to rest). The integrator's Zeno guard
                # misses it here: each call starts its ring of switch times afresh, and a
                # call stops every hl.shape[0] steps (ST_LOGFULL) before 200 switches
                # gather. A stall, like the guard's; the log keeps its first entries
                io[0] = ev_t.shape[0]
                return ST_EVENTS
            if tau_c > 0.0 and io[2] > 0:
                if not append_segments(p, hl, io[2], cols, cap):
                    return HISTORY_FULL
            if status != ST_LOGFULL:
                break
        if status != ST_DONE:
            return status
        if io[0] > ev_t.shape[0] - 64:
            return ST_DONE
    return status
