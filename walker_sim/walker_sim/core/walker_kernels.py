"""Compiled equations of the passive dynamic walker (paper Appendices A and B), numba.

Imported lazily (compilation is cached on disk; see ``walker_model.py`` for the Python
side and the meaning of every index below). No ROS import, no integrator knowledge: these
are the three model functions the Radau integrator takes (right-hand side, switching
functions, mode key), the analytic Jacobian of the right-hand side (Radau's opt-in
``analytic_jac``) and the energy of a state.

Coordinates (Eq. B.1): q = [x_h, y_h, theta_r, theta_l]; x along the ground, positive
downhill (walking direction), y perpendicular to it; theta_j is leg j's angle to the ground
perpendicular, positive with the foot ahead of the hip (Eq. B.2:
x_fj = x_h + l sin theta_j, y_fj = y_h - l cos theta_j).

Disturbances (``core.disturbance``) enter through three entries of p: foot j's contact is
measured from its own floor level h_j (p[P_FLOOR_R + j]): the penetration in Eq. A.1 and
the switching function of Eq. A.2 are y_fj - h_j instead of y_fj; the fall threshold is
p[P_FALL] above the lower of the two levels; and a horizontal force F_x (p[P_PUSH]) acts
on the hip, added last to the x row of B.6. With h_j = F_x = 0 the arithmetic is the
undisturbed model's to the bit (x - 0.0 and x + 0.0 are exact, the order of the other
operations is kept).
"""

import numpy as np
from numba import njit

from walker_sim.core import radau_kernels
from walker_sim.core.radau_kernels import EVENTS_SIG, JAC_SIG, KEY_SIG, RHS_SIG, integrate

from walker_sim.core.walker_layout import (
    OM_R, P_ALPHA, P_BX, P_BY, P_FALL, P_FLOOR_L, P_FLOOR_R, P_G, P_KH, P_KY, P_L, P_MF, P_MH,
    P_OMG, P_PUSH, P_TAU_L, P_TAU_R, TH_L, TH_R, VX_H, VY_H, W_GROUND, X_H, Y_H, OM_L,
    G_SECTION, G_FALL)


@njit(cache=True, inline='always')
def stance(s, leg):
    """Stance rule of Appendix A for leg 0 (right) / 1 (left): y_f < 0 and omega < omega_G."""
    return s[3 * leg] < 0.0 and s[3 * leg + 1] < 0.0


@njit(cache=True, inline='always')
def damper_active(s, leg):
    """The one-sided damper B_y of Eq. A.1 acts while a stance foot moves down."""
    return stance(s, leg) and s[3 * leg + 2] < 0.0


@njit(cache=True, inline='always')
def foot_force(y, p, s, leg, c, sn):
    """Ground reaction on one foot, Eqs. A.1-A.2: (F_x, F_y) [N] and its power F . v_f [W],
    with c, sn = cos, sin of the leg's angle (computed once per evaluation by the caller).

    Zero unless the leg is in stance (Appendix A); B_y only acts while the foot moves down.
    """
    if not stance(s, leg):
        return 0.0, 0.0, 0.0
    l = p[P_L]
    om = y[OM_R + leg]
    vxf = y[VX_H] + l * c * om
    vyf = y[VY_H] + l * sn * om
    fx = -p[P_BX] * vxf
    fy = -p[P_KY] * (y[Y_H] - l * c - p[P_FLOOR_R + leg])
    if s[3 * leg + 2] < 0.0:
        fy -= p[P_BY] * vyf
    return fx, fy, fx * vxf + fy * vyf


@njit(cache=True, inline='always')
def leg_rhs(y, p, leg, fx, fy, tau, c, sn):
    """Right-hand side R_j of leg j's Lagrange equation (B.6): generalized force of the
    foot contact (B.5) and the hip input tau, minus dV/dtheta_j (hip spring and gravity);
    c, sn = cos, sin of the leg's angle."""
    l = p[P_L]
    th = y[TH_R + leg]
    return (l * c * fx + l * sn * fy + tau
            - p[P_KH] * th - p[P_MF] * p[P_G] * l * np.sin(th - p[P_ALPHA]))


@njit(cache=True, inline='always')
def hip_accelerations(mt, mf, l, c_r, s_r, c_l, s_l, r1, r2, rr, rl):
    """The hip rows of B.6 with the leg rows eliminated: the mass matrix [[mt, 0, a_r,
    a_l], [0, mt, b_r, b_l], [a_j, b_j, c, 0], ...] with a_j = mf l cos, b_j = mf l sin,
    c = mf l^2 reduced to its 2 x 2 Schur complement [[m11, m12], [m12, m22]] (det) and
    solved for the hip accelerations (ax, ay); r1, r2 the hip rows' right-hand sides, rr,
    rl the legs'. Returns (m11, m22, m12, b1, b2, det, ax, ay), b1 and b2 the reduced
    right-hand sides."""
    m11 = mt - mf * (c_r * c_r + c_l * c_l)
    m22 = mt - mf * (s_r * s_r + s_l * s_l)
    m12 = -mf * (c_r * s_r + c_l * s_l)
    b1 = r1 - (c_r * rr + c_l * rl) / l
    b2 = r2 - (s_r * rr + s_l * rl) / l
    det = m11 * m22 - m12 * m12
    return (m11, m22, m12, b1, b2, det, (m22 * b1 - m12 * b2) / det,
            (m11 * b2 - m12 * b1) / det)


@njit(cache=True, inline='always')
def walker_rhs_core(y, p, s, tau_r, tau_l, out, q0):
    """Lagrange's equations B.6 solved for the accelerations (out[0:8]) and the energy
    quadratures (out[q0:q0 + 5]) for the hip inputs tau_r, tau_l [N m] (generalized forces
    on theta_j). Shared by the walker alone and the walker with CPGs (continuous coupling),
    whose quadratures sit further back in the state."""
    mf = p[P_MF]
    l = p[P_L]
    g = p[P_G]
    mt = p[P_MH] + 2.0 * mf
    # each angle's cosine and sine once (the pieces used to take their own: 2 to 3 times
    # the trigonometric calls, most of an evaluation's cost; the same values, so the
    # same results to the bit)
    c_r = np.cos(y[TH_R])
    s_r = np.sin(y[TH_R])
    c_l = np.cos(y[TH_L])
    s_l = np.sin(y[TH_L])
    fxr, fyr, pwr_r = foot_force(y, p, s, 0, c_r, s_r)
    fxl, fyl, pwr_l = foot_force(y, p, s, 1, c_l, s_l)
    om_r = y[OM_R]
    om_l = y[OM_L]
    # hip rows: generalized forces - dV/dq + velocity terms moved to the right-hand side
    # the push F_x on the hip is added last (+ 0.0 when there is none: the same bits)
    r1 = (fxr + fxl + mt * g * np.sin(p[P_ALPHA])
          + mf * l * (s_r * om_r * om_r + s_l * om_l * om_l)) + p[P_PUSH]
    r2 = (fyr + fyl - mt * g * np.cos(p[P_ALPHA])
          - mf * l * (c_r * om_r * om_r + c_l * om_l * om_l))
    rr = leg_rhs(y, p, 0, fxr, fyr, tau_r, c_r, s_r)
    rl = leg_rhs(y, p, 1, fxl, fyl, tau_l, c_l, s_l)
    m11, m22, m12, b1, b2, det, ax, ay = hip_accelerations(mt, mf, l, c_r, s_r, c_l, s_l,
                                                           r1, r2, rr, rl)
    out[X_H] = y[VX_H]
    out[Y_H] = y[VY_H]
    out[TH_R] = om_r
    out[TH_L] = om_l
    out[VX_H] = ax
    out[VY_H] = ay
    out[OM_R] = (rr / (mf * l) - c_r * ax - s_r * ay) / l
    out[OM_L] = (rl / (mf * l) - c_l * ax - s_l * ay) / l
    pr = tau_r * om_r
    pl = tau_l * om_l
    out[q0] = pwr_r + pwr_l
    out[q0 + 1] = pr
    out[q0 + 2] = pl
    out[q0 + 3] = abs(pr)
    out[q0 + 4] = abs(pl)


@njit(cache=True, inline='always')
def foot_force_tangent(st, dmp, l, bx, ky, by, c, sn, om, vxf, vyf, fx, fy, dyh, dvx, dvy,
                       dth, dom):
    """One foot's force and power (Eqs. A.1-A.2) differentiated along the state direction
    (dy_h, dvx_h, dvy_h, dtheta, domega) of its leg: (dF_x, dF_y, dP); zero in swing, B_y
    only with the damper active (dmp)."""
    if not st:
        return 0.0, 0.0, 0.0
    dvxf = dvx + l * (c * dom - sn * om * dth)
    dvyf = dvy + l * (sn * dom + c * om * dth)
    dfx = -bx * dvxf
    dfy = -ky * (dyh + l * sn * dth)
    if dmp:
        dfy -= by * dvyf
    return dfx, dfy, dfx * vxf + fx * dvxf + dfy * vyf + fy * dvyf


@njit(cache=True, inline='always')
def walker_jac_core(y, p, s, tau_r, tau_l, jac, q0):
    """The Jacobian d out / d y of :func:`walker_rhs_core` for the frozen signs s, into jac
    (n x n, every entry written; the columns of x_h and of the quadratures are zero: the
    right-hand side depends on neither). Within a mode the right-hand side is smooth (the
    stance and damper flags come from s, not from y), so this is its exact derivative.

    Forward mode by hand: the intermediate values of walker_rhs_core once, then for each
    state k one pass of their derivatives along y[k] (d*: the derivative of * by y[k])."""
    n = jac.shape[0]
    for i in range(n):
        for j in range(n):
            jac[i, j] = 0.0
    mf = p[P_MF]
    l = p[P_L]
    g = p[P_G]
    kh = p[P_KH]
    mt = p[P_MH] + 2.0 * mf
    bx = p[P_BX]
    ky = p[P_KY]
    by = p[P_BY]
    c_r = np.cos(y[TH_R])
    s_r = np.sin(y[TH_R])
    c_l = np.cos(y[TH_L])
    s_l = np.sin(y[TH_L])
    # d/dtheta of the gravity term mf g l sin(theta - alpha) of each leg equation
    gr_r = mf * g * l * np.cos(y[TH_R] - p[P_ALPHA])
    gr_l = mf * g * l * np.cos(y[TH_L] - p[P_ALPHA])
    om_r = y[OM_R]
    om_l = y[OM_L]
    st_r = stance(s, 0)
    st_l = stance(s, 1)
    dmp_r = st_r and s[2] < 0.0
    dmp_l = st_l and s[5] < 0.0
    vxf_r = y[VX_H] + l * c_r * om_r
    vyf_r = y[VY_H] + l * s_r * om_r
    vxf_l = y[VX_H] + l * c_l * om_l
    vyf_l = y[VY_H] + l * s_l * om_l
    fxr, fyr, _ = foot_force(y, p, s, 0, c_r, s_r)
    fxl, fyl, _ = foot_force(y, p, s, 1, c_l, s_l)
    rr = leg_rhs(y, p, 0, fxr, fyr, tau_r, c_r, s_r)
    rl = leg_rhs(y, p, 1, fxl, fyl, tau_l, c_l, s_l)
    r1 = (fxr + fxl + mt * g * np.sin(p[P_ALPHA])
          + mf * l * (s_r * om_r * om_r + s_l * om_l * om_l)) + p[P_PUSH]
    r2 = (fyr + fyl - mt * g * np.cos(p[P_ALPHA])
          - mf * l * (c_r * om_r * om_r + c_l * om_l * om_l))
    m11, m22, m12, b1, b2, det, ax, ay = hip_accelerations(mt, mf, l, c_r, s_r, c_l, s_l,
                                                           r1, r2, rr, rl)
    # the leg equation's own terms in theta: d(l c fx + l s fy)/dtheta at fixed forces,
    # the hip spring and gravity
    lt_r = l * (c_r * fyr - s_r * fxr) - kh - gr_r
    lt_l = l * (c_l * fyl - s_l * fxl) - kh - gr_l
    for k in range(1, 8):            # column 0 (x_h): nothing depends on it
        dyh = 1.0 if k == Y_H else 0.0
        dthr = 1.0 if k == TH_R else 0.0
        dthl = 1.0 if k == TH_L else 0.0
        dvx = 1.0 if k == VX_H else 0.0
        dvy = 1.0 if k == VY_H else 0.0
        domr = 1.0 if k == OM_R else 0.0
        doml = 1.0 if k == OM_L else 0.0
        # the foot forces (Eqs. A.1-A.2) and their power
        dfxr, dfyr, dpwr = foot_force_tangent(st_r, dmp_r, l, bx, ky, by, c_r, s_r, om_r,
                                              vxf_r, vyf_r, fxr, fyr, dyh, dvx, dvy, dthr,
                                              domr)
        dfxl, dfyl, dpwl = foot_force_tangent(st_l, dmp_l, l, bx, ky, by, c_l, s_l, om_l,
                                              vxf_l, vyf_l, fxl, fyl, dyh, dvx, dvy, dthl,
                                              doml)
        drr = l * (c_r * dfxr + s_r * dfyr) + lt_r * dthr
        drl = l * (c_l * dfxl + s_l * dfyl) + lt_l * dthl
        dr1 = dfxr + dfxl + mf * l * (c_r * om_r * om_r * dthr + 2.0 * s_r * om_r * domr
                                      + c_l * om_l * om_l * dthl + 2.0 * s_l * om_l * doml)
        dr2 = dfyr + dfyl - mf * l * (-s_r * om_r * om_r * dthr + 2.0 * c_r * om_r * domr
                                      - s_l * om_l * om_l * dthl + 2.0 * c_l * om_l * doml)
        dm11 = 2.0 * mf * (c_r * s_r * dthr + c_l * s_l * dthl)
        dm22 = -dm11
        dm12 = -mf * ((c_r * c_r - s_r * s_r) * dthr + (c_l * c_l - s_l * s_l) * dthl)
        db1 = dr1 - (c_r * drr - s_r * rr * dthr + c_l * drl - s_l * rl * dthl) / l
        db2 = dr2 - (s_r * drr + c_r * rr * dthr + s_l * drl + c_l * rl * dthl) / l
        ddet = dm11 * m22 + m11 * dm22 - 2.0 * m12 * dm12
        dax = (dm22 * b1 + m22 * db1 - dm12 * b2 - m12 * db2 - ax * ddet) / det
        day = (dm11 * b2 + m11 * db2 - dm12 * b1 - m12 * db1 - ay * ddet) / det
        jac[VX_H, k] = dax
        jac[VY_H, k] = day
        jac[OM_R, k] = (drr / (mf * l) - c_r * dax - s_r * day
                        + (s_r * ax - c_r * ay) * dthr) / l
        jac[OM_L, k] = (drl / (mf * l) - c_l * dax - s_l * day
                        + (s_l * ax - c_l * ay) * dthl) / l
        jac[q0, k] = dpwr + dpwl
    jac[X_H, VX_H] = 1.0
    jac[Y_H, VY_H] = 1.0
    jac[TH_R, OM_R] = 1.0
    jac[TH_L, OM_L] = 1.0
    # the hip work tau_j omega_j and its absolute value (the derivative of |x| taken as
    # sign(x), 0 at 0)
    jac[q0 + 1, OM_R] = tau_r
    jac[q0 + 2, OM_L] = tau_l
    jac[q0 + 3, OM_R] = np.sign(tau_r * om_r) * tau_r
    jac[q0 + 4, OM_L] = np.sign(tau_l * om_l) * tau_l


@njit(RHS_SIG, cache=True)
def walker_rhs(t, y, p, s, out):
    """The walker with the hip inputs held in p (P_TAU_R, P_TAU_L)."""
    walker_rhs_core(y, p, s, p[P_TAU_R], p[P_TAU_L], out, W_GROUND)


@njit(JAC_SIG, cache=True)
def walker_jacobian(t, y, p, s, jac):
    """The Jacobian of :func:`walker_rhs` (Radau's ``analytic_jac``)."""
    walker_jac_core(y, p, s, p[P_TAU_R], p[P_TAU_L], jac, W_GROUND)


@njit(EVENTS_SIG, cache=True)
def walker_events(t, y, p, g):
    """Switching functions: foot height above its floor level, omega - omega_G and foot
    vertical speed per leg (the three conditions of Eq. A.1 and A.2), the Poincare section
    theta_r - theta_l, and the hip height above the fall threshold (p[P_FALL] above the
    lower floor level)."""
    l = p[P_L]
    for leg in range(2):
        th = y[TH_R + leg]
        om = y[OM_R + leg]
        g[3 * leg] = y[Y_H] - l * np.cos(th) - p[P_FLOOR_R + leg]
        g[3 * leg + 1] = om - p[P_OMG]
        g[3 * leg + 2] = y[VY_H] + l * np.sin(th) * om
    g[G_SECTION] = y[TH_R] - y[TH_L]
    g[G_FALL] = y[Y_H] - p[P_FALL] - min(p[P_FLOOR_R], p[P_FLOOR_L])


@njit(KEY_SIG, cache=True)
def walker_mode_key(s):
    """The discrete mode: stance and damper flags of both legs as a 4-bit integer."""
    key = 0
    for leg in range(2):
        if stance(s, leg):
            key |= 1 << (2 * leg)
            if s[3 * leg + 2] < 0.0:
                key |= 2 << (2 * leg)
    return key


@njit(cache=True)
def walker_energy(y, p, out):
    """out = [kinetic T (Eq. B.3), gravity potential, hip-spring potential] [J]."""
    mh = p[P_MH]
    mf = p[P_MF]
    l = p[P_L]
    g = p[P_G]
    alpha = p[P_ALPHA]
    ke = 0.5 * mh * (y[VX_H] ** 2 + y[VY_H] ** 2)
    vg = mh * g * (-np.sin(alpha) * y[X_H] + np.cos(alpha) * y[Y_H])
    vs = 0.0
    for leg in range(2):
        th = y[TH_R + leg]
        om = y[OM_R + leg]
        vxf = y[VX_H] + l * np.cos(th) * om
        vyf = y[VY_H] + l * np.sin(th) * om
        ke += 0.5 * mf * (vxf * vxf + vyf * vyf)
        xf = y[X_H] + l * np.sin(th)
        yf = y[Y_H] - l * np.cos(th)
        vg += mf * g * (-np.sin(alpha) * xf + np.cos(alpha) * yf)
        vs += 0.5 * p[P_KH] * th * th
    out[0] = ke
    out[1] = vg
    out[2] = vs


@njit
def walker_integrate(tv, y, p, s, atol, ev_kind, ev_dir, t_end, opt, mem, cnt, ev_t, ev_i,
                     ev_d, ev_y, ts, ys, hl, io):
    """``radau_kernels.integrate`` with the walker's functions bound at compile time.

    The same compiled integrator; only the Python call is cheaper: about 25 us against
    about 50 us for the cached integrator at its compiled entry with the three model
    functions as arguments (``Radau._free``), which matters only over a long run of 1 ms
    control periods. Not cached (numba cannot cache a function holding function
    pointers): it compiles on the first call in each process, about 5 s of a core.
    """
    return integrate(walker_rhs, walker_events, walker_mode_key, tv, y, p, s, atol, ev_kind,
                     ev_dir, t_end, opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io)


def _walker_integrate_jac(tv, y, p, s, atol, ev_kind, ev_dir, t_end, opt, mem, cnt, ev_t,
                          ev_i, ev_d, ev_y, ts, ys, hl, io):
    """``radau_kernels.integrate_jac`` with the walker's functions and its analytic Jacobian
    bound at compile time (``Radau(analytic_jac=True, bound=True)``); see
    :func:`walker_integrate`."""
    return integrate_jac(walker_rhs, walker_jacobian, walker_events, walker_mode_key, tv, y,
                         p, s, atol, ev_kind, ev_dir, t_end, opt, mem, cnt, ev_t, ev_i, ev_d,
                         ev_y, ts, ys, hl, io)


def __getattr__(name):
    """``walker_integrate_jac`` (:func:`_walker_integrate_jac` compiled) is made on first
    use, with ``radau_kernels.integrate_jac`` (compiled on its first use too)."""
    if name != 'walker_integrate_jac':
        raise AttributeError('module %r has no attribute %r' % (__name__, name))
    g = globals()
    if 'integrate_jac' not in g:
        g['integrate_jac'] = radau_kernels.integrate_jac
    g[name] = njit(_walker_integrate_jac)
    return g[name]
