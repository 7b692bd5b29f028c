"""Compiled kernels of the Radau IIA integrator (numba). Imported lazily by ``radau.py``.

The integrator knows nothing about the walker. A model supplies three compiled functions
(numba ``FunctionType`` arguments, so one compiled integrator serves every model and the
on-disk cache stays valid):

* ``rhs(t, y, p, s, out)``: dy/dt for state ``y``, parameters ``p`` and the frozen sign
  vector ``s`` of the switching functions (the discrete mode);
* ``events(t, y, p, g)``: values of the switching functions;
* ``mode_key(s)``: an integer that changes exactly when the right-hand side changes.

and may supply a fourth, ``jacobian(t, y, p, s, jac)``: d rhs / d y into the n x n array
jac (every entry), for the signs s. :func:`integrate` takes forward differences of rhs;
:func:`integrate_jac` (``Radau(analytic_jac=True)``) calls the model's Jacobian instead,
the same integrator otherwise.

Why Radau IIA (3 stages, order 5): the ground contact makes the system extremely stiff
(B_x = 1e6 N s/m acting on a 0.04 kg foot gives eigenvalues near -2.5e7 1/s), so the method
must be L-stable; Radau IIA is L-stable and stiffly accurate, of order 5 at the step ends,
and its collocation polynomial gives a dense output of order 3 between them, used to locate
switches and later to read delayed values. Every switch is located on that polynomial and
the step is then redone to end exactly at the switch, so no step ever integrates across a
discontinuity of the right-hand side; the next step starts in the new mode.

The Newton iteration on the 3n stage equations is decoupled with the eigenvalues of the
inverse Butcher matrix (one real, one complex pair), so each iteration solves one real and
one complex n x n system. All coefficients are derived below from the collocation nodes,
not typed in.
"""

from collections import namedtuple

import numpy as np
from numba import njit, types

from walker_sim.core.radau_status import (ST_DONE, ST_EVENTS, ST_HMIN, ST_LOGFULL,  # noqa: F401
                                          ST_MAXSTEPS, ST_NAN, ST_RECORDS, ST_TERMINAL)

# ---------------------------------------------------------------------------------------
# Method coefficients, derived from the Radau IIA collocation nodes.
_S6 = np.sqrt(6.0)
C = np.array([(4.0 - _S6) / 10.0, (4.0 + _S6) / 10.0, 1.0])


def _butcher():
    # A_ij = integral_0^{c_i} l_j(tau) dtau with l_j the Lagrange basis on the nodes C.
    vander = np.vander(C, 3, increasing=True)          # vander[i, k] = c_i^k
    coef = np.linalg.inv(vander)                          # l_j(tau) = sum_k coef[k, j] tau^k
    a = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            a[i, j] = sum(coef[k, j] * C[i] ** (k + 1) / (k + 1) for k in range(3))
    return a


A = _butcher()
_AINV = np.linalg.inv(A)
_lam, _vec = np.linalg.eig(_AINV)
_ireal = int(np.argmin(np.abs(_lam.imag)))
_icplx = [i for i in range(3) if i != _ireal and _lam[i].imag > 0][0]
LAM_R = float(_lam[_ireal].real)                          # real eigenvalue of A^-1
LAM_C = complex(_lam[_icplx])                             # eigenvalue with Im > 0
_V = np.empty((3, 3), dtype=np.complex128)
_V[:, 0] = _vec[:, _ireal] / _vec[np.argmax(np.abs(_vec[:, _ireal])), _ireal]
_V[:, 1] = _vec[:, _icplx]
_V[:, 2] = np.conj(_vec[:, _icplx])
_VINV = np.linalg.inv(_V)
V0 = np.ascontiguousarray(_V[:, 0].real)                  # Z_i = V0[i] W0 + 2 Re(V1[i] W1)
V1 = np.ascontiguousarray(_V[:, 1])
VI0 = np.ascontiguousarray(_VINV[0].real)                 # W0 = sum_j VI0[j] Z_j
VI1 = np.ascontiguousarray(_VINV[1])                      # W1 = sum_j VI1[j] Z_j
assert np.allclose(_V[:, 0].imag, 0.0) and np.allclose(_VINV[0].imag, 0.0)
assert np.allclose(_V @ np.diag([_lam[_ireal], _lam[_icplx], np.conj(_lam[_icplx])])
                   @ _VINV, _AINV)

# Embedded order-3 solution y_hat = y0 + gamma0 h f(y0) + sum b_hat_i h F_i with
# gamma0 = 1/LAM_R (so the real LU filters the estimate); b_hat from the order conditions.
GAMMA0 = 1.0 / LAM_R
_bhat = np.linalg.solve(np.vander(C, 3, increasing=True).T,
                        np.array([1.0 - GAMMA0, 0.5, 1.0 / 3.0]))
# y_hat - y1 = gamma0 h f0 + sum_j E[j] Z_j   (h F = A^-1 Z)
E = (_bhat - A[2]) @ _AINV

# Dense output: u(t0 + th h) = y0 + sum_k Q[k] th^(k+1), with Q = PD @ Z.
PD = np.linalg.inv(np.vander(C, 4, increasing=True)[:, 1:])

UROUND = np.finfo(float).eps
THETA_JAC = 1e-3   # recompute the Jacobian after a step whose Newton contracted slower

# Status codes returned by integrate(): ST_* from radau_status (imported above: defined
# once, plain ints that numba reads as compile-time constants).
GO_ON = 100          # not a status: what the step helpers return while the loop goes on

# Kinds of switching function (integrate's ev_kind).
EV_SWITCH = 0        # a mode change: located, the step ends there
EV_RECORD = 1        # located and logged when crossing in its ev_dir
EV_TERMINAL = 2      # located and logged, and the call stops there
EV_SWITCH_LOG = 3    # a mode change like EV_SWITCH, also logged (never stops the call)

TOL_T = 1e-12        # time tolerance of a located switch [s]

# Layout of the float option vector.
O_RTOL, O_HMAX, O_HMIN, O_HINIT, O_HEVENT, O_NERR, O_MAXSTEPS, O_MAXEVENTS, O_MAXIT, \
    O_NDYN, O_MAXREC, O_ZENO_N, O_ZENO_DT, O_FIXED, O_THETA_JAC, O_HEV_ADAPT, \
    O_EXTRAP, O_SECOND = range(18)
N_OPT = 18
# O_THETA_JAC: recompute the Jacobian after a step whose Newton contracted slower than
# this (THETA_JAC by default). O_HEV_ADAPT > 0: the first step after a mode switch starts
# from the first step accepted after the previous switch of the same function (kept in
# mem[N_MEM + i]), instead of h_event each time: the contact transient after an impact
# is then entered at about the step size it needs, without the rejections and Newton
# failures of coming down from h_event. O_EXTRAP > 0: Newton starts from the previous
# accepted step's collocation polynomial extrapolated to the new stages (as Hairer's
# RADAU5 does), not from zero stage increments, whenever that step was in the same mode
# (not after a switch, a recorded crossing or a Newton failure, nor at the start of a
# call). Newton still does at least two iterations: RADAU5's acceptance after the first
# one (by the contraction estimate of the previous step) was measured and not kept (it
# let the errors of T, S reach 1e-5 at rtol 2e-5, for 5 % more speed). O_SECOND > 0: the
# model's dynamic states are m positions and then their m rates (dx_i/dt = v_i exactly,
# O_NDYN = 2 m), and the Newton systems are solved through an m x m matrix instead of
# the 2m x 2m one (:func:`block_solve`), as RADAU5 does for second-order systems.
# Layout of the float memory vector carried from call to call.
M_H, M_ETA, M_JOK, M_LAST_REJ = range(4)
N_MEM = 4            # then, with O_HEV_ADAPT, one first-step size per switching function
# Counters.
C_STEPS, C_REJ, C_FEV, C_JEV, C_LU, C_EVENTS, C_NFAIL, C_UNLOC, C_DENSE_FALLBACK = range(9)
N_CNT = 9

F8A = types.float64[::1]
RHS_SIG = types.void(types.float64, F8A, F8A, F8A, F8A)
EVENTS_SIG = types.void(types.float64, F8A, F8A, F8A)
KEY_SIG = types.int64(F8A)
JAC_SIG = types.void(types.float64, F8A, F8A, F8A, types.float64[:, ::1])
RHS_T = types.FunctionType(RHS_SIG)
EVENTS_T = types.FunctionType(EVENTS_SIG)
KEY_T = types.FunctionType(KEY_SIG)
JAC_T = types.FunctionType(JAC_SIG)

# The work arrays of one integrate() call, made by new_work. Step solve: the Jacobian jac,
# the LU factors ar, pr (real) and ac, pc (complex) of the Newton matrices, the stage
# increments z, the step's polynomial q, the stage derivatives fst, f0 = f(t, y), the trial
# end state y1, the error scales and scratch ftmp, ytmp, err, w0, w1, r0, r1. Switches: the
# switching functions at the step's start g0 and end g1, the crossings order, scratch
# gtmp, the trial signs s_trial, the crossing times th_cross, and the times of the last
# switches zeno_ring (Zeno guard). The first 21 are what the per-step pieces use.
Work = namedtuple('Work', ['jac', 'ar', 'pr', 'ac', 'pc', 'z', 'q', 'fst', 'f0', 'y1',
                           'scale', 'ftmp', 'ytmp', 'err', 'w0', 'w1', 'r0', 'r1', 'g0', 'g1',
                           'order', 'gtmp', 's_trial', 'th_cross', 'zeno_ring'])


# ---------------------------------------------------------------------------------------
# Small dense linear algebra (n is about 10 to 30: hand-written LU beats LAPACK calls).
@njit(cache=True)
def lu_factor(a, piv):
    """In-place LU with partial pivoting; returns False if singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        best = abs(a[k, k])
        for i in range(k + 1, n):
            v = abs(a[i, k])
            if v > best:
                best = v
                p = i
        piv[k] = p
        if best == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inv
            m = a[i, k]
            if m != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= m * a[k, j]
    return True


@njit(cache=True)
def lu_solve(a, piv, b):
    """Solve in place with a factor from lu_factor."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= a[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= a[i, j] * b[j]
        b[i] = acc / a[i, i]


@njit(cache=True)
def block_solve(a, piv, jac, lam_h, b):
    """Solve (lam_h I - J) x = b in place, with J = [[J_dd, 0], [J_qd, 0]]: the states past
    ndyn = piv.shape[0] are quadratures that feed nothing back, so only the J_dd block is
    factored (in a) and the quadrature rows follow by substitution.

    a.shape[0] = ndyn / 2 (the second-order form, O_SECOND): the first m = ndyn / 2 states
    are positions whose rates are the next m (J_dd = [[0, I], [J21, J22]] exactly), and a
    holds the factors of the m x m matrix lam_h^2 I - lam_h J22 - J21 (see
    :func:`build_lu`): with x = (u, v), b = (b1, b2), v = lam_h u - b1 and
    (lam_h^2 I - lam_h J22 - J21) u = b2 + (lam_h I - J22) b1, as RADAU5 does for
    second-order systems."""
    nd = piv.shape[0]
    n = b.shape[0]
    m = a.shape[0]
    if m == nd:
        lu_solve(a, piv, b[:nd])
    else:
        for i in range(m):
            acc = b[m + i] + lam_h * b[i]
            for j in range(m):
                acc -= jac[m + i, m + j] * b[j]
            b[m + i] = acc
        lu_solve(a, piv, b[m:nd])
        for i in range(m):
            u = b[m + i]
            b[m + i] = lam_h * u - b[i]
            b[i] = u
    for i in range(nd, n):
        acc = b[i]
        for j in range(nd):
            acc += jac[i, j] * b[j]
        b[i] = acc / lam_h


@njit(cache=True)
def dense_eval(y0, q, th, out):
    """u(t0 + th h) from the coefficients q (3 x n) of the collocation polynomial."""
    n = y0.shape[0]
    for i in range(n):
        out[i] = y0[i] + th * (q[0, i] + th * (q[1, i] + th * q[2, i]))


@njit(cache=True)
def emit_samples(t0, h, y0, q, ts, ys, io, ytmp):
    """Dense-output states for the sample times in (t0, t0 + h]; io[1] is the next one."""
    n = y0.shape[0]
    while io[1] < ts.shape[0] and ts[io[1]] <= t0 + h:
        dense_eval(y0, q, (ts[io[1]] - t0) / h, ytmp)
        for i in range(n):
            ys[io[1], i] = ytmp[i]
        io[1] += 1


@njit(cache=True)
def log_step(hl, io, t0, h, y0, q):
    """Append the step [t0, t0 + h] (start state and polynomial) to the step log."""
    if hl.shape[0] == 0:
        return
    n = y0.shape[0]
    r = io[2]
    hl[r, 0] = t0
    hl[r, 1] = h
    for i in range(n):
        hl[r, 2 + i] = y0[i]
        for k in range(3):
            hl[r, 2 + (k + 1) * n + i] = q[k, i]
    io[2] = r + 1


@njit(cache=True)
def poly_coeffs(z, q):
    n = z.shape[1]
    for k in range(3):
        for i in range(n):
            q[k, i] = PD[k, 0] * z[0, i] + PD[k, 1] * z[1, i] + PD[k, 2] * z[2, i]


@njit(cache=True)
def fd_jacobian(rhs, t, y, p, s, f0, jac, ndyn, ytmp, ftmp):
    """Forward-difference Jacobian; columns past ndyn (quadratures) are zero."""
    n = y.shape[0]
    for j in range(n):
        ytmp[j] = y[j]
    sq = np.sqrt(UROUND)
    for j in range(n):
        if j >= ndyn:
            for i in range(n):
                jac[i, j] = 0.0
            continue
        d = sq * max(1e-5, abs(y[j]))
        ytmp[j] = y[j] + d
        d = ytmp[j] - y[j]
        rhs(t, ytmp, p, s, ftmp)
        for i in range(n):
            jac[i, j] = (ftmp[i] - f0[i]) / d
        ytmp[j] = y[j]


@njit(cache=True)
def build_lu(jac, h, ar, pr, ac, pc):
    """LU factors of the real and complex Newton matrices lam I - J_dd (lam = LAM_R / h,
    LAM_C / h), or, in the second-order form (ar.shape[0] = pr.shape[0] / 2, see
    :func:`block_solve`), of lam^2 I - lam J22 - J21."""
    n = ar.shape[0]
    fr = LAM_R / h
    fc = LAM_C / h
    if n == pr.shape[0]:
        for i in range(n):
            for j in range(n):
                ar[i, j] = -jac[i, j]
                ac[i, j] = -jac[i, j]
            ar[i, i] += fr
            ac[i, i] += fc
    else:
        for i in range(n):
            for j in range(n):
                ar[i, j] = -fr * jac[n + i, n + j] - jac[n + i, j]
                ac[i, j] = -fc * jac[n + i, n + j] - jac[n + i, j]
            ar[i, i] += fr * fr
            ac[i, i] += fc * fc
    ok1 = lu_factor(ar, pr)
    ok2 = lu_factor(ac, pc)
    return ok1 and ok2


@njit(cache=True)
def newton(rhs, t, y0, h, p, s, z, jac, ar, pr, ac, pc, scale, nerr, maxit, fnewt, eta_in,
           ftmp, ytmp, w0, w1, r0, r1, fst, cnt):
    """Simplified Newton on the stage equations. z (3 x n) holds the guess and the result.

    Returns (converged, iterations, theta, eta).
    """
    n = y0.shape[0]
    for i in range(n):
        w0[i] = VI0[0] * z[0, i] + VI0[1] * z[1, i] + VI0[2] * z[2, i]
        w1[i] = VI1[0] * z[0, i] + VI1[1] * z[1, i] + VI1[2] * z[2, i]
    fr = LAM_R / h
    fc = LAM_C / h
    eta = max(eta_in, UROUND) ** 0.8
    dn_old = 1.0
    theta = 0.0
    for it in range(maxit):
        for k in range(3):
            for i in range(n):
                ytmp[i] = y0[i] + z[k, i]
            rhs(t + C[k] * h, ytmp, p, s, ftmp)
            cnt[C_FEV] += 1
            for i in range(n):
                fst[k, i] = ftmp[i]
        for i in range(n):
            if not np.isfinite(fst[0, i] + fst[1, i] + fst[2, i]):
                return False, it + 1, 2.0, eta
            r0[i] = -fr * w0[i] + VI0[0] * fst[0, i] + VI0[1] * fst[1, i] + VI0[2] * fst[2, i]
            r1[i] = -fc * w1[i] + VI1[0] * fst[0, i] + VI1[1] * fst[1, i] + VI1[2] * fst[2, i]
        block_solve(ar, pr, jac, fr, r0)
        block_solve(ac, pc, jac, fc, r1)
        acc = 0.0
        for i in range(n):
            w0[i] += r0[i]
            w1[i] += r1[i]
            for k in range(3):
                dz = V0[k] * r0[i] + 2.0 * (V1[k] * r1[i]).real
                z[k, i] = V0[k] * w0[i] + 2.0 * (V1[k] * w1[i]).real
                if i < nerr:
                    x = dz / scale[i]
                    acc += x * x
        dn = np.sqrt(acc / (3 * nerr))
        if not np.isfinite(dn):
            return False, it + 1, 2.0, eta
        if it > 0:
            theta = dn / dn_old
            if theta >= 0.99:
                return False, it + 1, theta, eta
            eta = theta / (1.0 - theta)
            if theta ** (maxit - 1 - it) / (1.0 - theta) * dn > fnewt:
                return False, it + 1, theta, eta
        if (it > 0 and eta * dn <= fnewt) or dn == 0.0:
            return True, it + 1, theta, eta
        dn_old = dn
    return False, maxit, theta, eta


@njit(cache=True, inline='always')
def error_norm(rhs, t, y0, y1, h, p, s, z, f0, jac, ar, pr, scale_a, rtol, nerr, refine,
               ftmp, ytmp, err, cnt):
    """Hairer's filtered error estimate (I - h gamma0 J)^-1 (gamma0 h f0 + sum E_j Z_j)."""
    n = y0.shape[0]
    inv = 1.0 / (h * GAMMA0)
    for i in range(n):
        ytmp[i] = (E[0] * z[0, i] + E[1] * z[1, i] + E[2] * z[2, i]) * inv
        err[i] = f0[i] + ytmp[i]
    block_solve(ar, pr, jac, LAM_R / h, err)
    acc = 0.0
    for i in range(nerr):
        sc = scale_a[i] + rtol * max(abs(y0[i]), abs(y1[i]))
        x = err[i] / sc
        acc += x * x
    en = np.sqrt(acc / nerr)
    if en > 1.0 and refine:
        for i in range(n):
            ftmp[i] = y0[i] + err[i]
        rhs(t, ftmp, p, s, err)
        cnt[C_FEV] += 1
        for i in range(n):
            err[i] += ytmp[i]
        block_solve(ar, pr, jac, LAM_R / h, err)
        acc = 0.0
        for i in range(nerr):
            sc = scale_a[i] + rtol * max(abs(y0[i]), abs(y1[i]))
            x = err[i] / sc
            acc += x * x
        en = np.sqrt(acc / nerr)
    return en


@njit(cache=True)
def _sgn(x, prev):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return prev


@njit(cache=True)
def locate_root(events, t0, h, y0, q, p, idx, ga, gb, ytmp, gtmp, tol_t):
    """Illinois iteration for the zero of events[idx] on the dense output in [0, 1].

    Returns theta on the far side of the crossing (the sign of gb), within tol_t in time.
    """
    a = 0.0
    b = 1.0
    fa = ga
    fb = gb
    side = 0
    tol = tol_t / h
    for _ in range(200):
        if b - a <= tol:
            break
        m = b - fb * (b - a) / (fb - fa)
        if not (m > a and m < b) or not np.isfinite(m):
            m = 0.5 * (a + b)
        # keep the trial strictly inside the bracket so that it always shrinks
        w = b - a
        m = min(max(m, a + 1e-6 * w), b - 1e-6 * w)
        dense_eval(y0, q, m, ytmp)
        events(t0 + m * h, ytmp, p, gtmp)
        fm = gtmp[idx]
        if fm == 0.0:
            b = m
            fb = fm
            break
        if (fm > 0.0) == (fb > 0.0):
            b = m
            fb = fm
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a = m
            fa = fm
            if side == 1:
                fb *= 0.5
            side = 1
    return b


@njit(cache=True, inline='always')
def step_core(rhs, t, y, h, p, s, z, jac, ar, pr, ac, pc, scale, nerr, maxit, fnewt, eta,
              ftmp, ytmp, w0, w1, r0, r1, fst, cnt):
    ok = build_lu(jac, h, ar, pr, ac, pc)
    cnt[C_LU] += 1
    if not ok:
        return False, 0, 2.0, eta
    return newton(rhs, t, y, h, p, s, z, jac, ar, pr, ac, pc, scale, nerr, maxit, fnewt, eta,
                  ftmp, ytmp, w0, w1, r0, r1, fst, cnt)


# ---------------------------------------------------------------------------------------
# integrate() and its pieces, one per decision of a step. numba inlines the pieces
# (inline='always'): integrate compiles to one function, as before the split. The two
# exceptions, trial_step and error_test, take the place of a call the step made anyway
# (to step_core and error_norm, now inlined into them), and take their arrays one by one:
# a compiled call increments and decrements the reference count of every array it is
# handed, a few nanoseconds each, 25 for a whole Work.
@njit(cache=True, inline='always')
def new_work(n, m, ndyn, zeno_n, second=False):
    """The work arrays of one integrate() call, for n states (the first ndyn dynamic: the
    factored block), m switching functions and a Zeno ring of zeno_n switch times. The
    pivots are ndyn long; the factored matrices ndyn x ndyn, or ndyn / 2 square in the
    second-order form (second, O_SECOND: see :func:`block_solve`)."""
    nf = ndyn // 2 if second else ndyn
    return Work(jac=np.zeros((n, n)), ar=np.empty((nf, nf)),
                pr=np.empty(ndyn, dtype=np.int64),
                ac=np.empty((nf, nf), dtype=np.complex128),
                pc=np.empty(ndyn, dtype=np.int64), z=np.zeros((3, n)), q=np.zeros((3, n)),
                fst=np.zeros((3, n)), f0=np.empty(n), y1=np.empty(n), scale=np.empty(n),
                ftmp=np.empty(n), ytmp=np.empty(n), err=np.empty(n), w0=np.empty(n),
                w1=np.empty(n, dtype=np.complex128), r0=np.empty(n),
                r1=np.empty(n, dtype=np.complex128), g0=np.empty(m), g1=np.empty(m),
                order=np.empty(m, dtype=np.int64), gtmp=np.empty(m), s_trial=np.empty(m),
                th_cross=np.empty(m), zeno_ring=np.full(zeno_n, -np.inf))


@njit(cache=True, inline='always')
def all_finite(v):
    """True if no entry of v is NaN or infinite."""
    for i in range(v.shape[0]):
        if not np.isfinite(v[i]):
            return False
    return True


@njit(cache=True, inline='always')
def next_step(t, t_end, h, f0, steps, opt, cnt, hl, io, h_cap, cap_left):
    """Whether and how far to step next: the status that ends the call (t_end reached,
    f0 = f(t, y) not finite, the step or event budget used up, the step log full, the step
    size below hmin) or GO_ON, and the step size, at most hmax, below 0.8 h_cap while a
    Newton failure at h_cap is recent (cap_left > 0), and ending exactly at t_end once that
    is (nearly) reached. Returns (status, h, last)."""
    if t >= t_end:
        return ST_DONE, h, False
    if not all_finite(f0):
        # a NaN parameter or input, say: Newton would fail at every step size down to hmin
        return ST_NAN, h, False
    if steps >= int(opt[O_MAXSTEPS]):
        return ST_MAXSTEPS, h, False
    if cnt[C_EVENTS] >= int(opt[O_MAXEVENTS]):
        return ST_EVENTS, h, False
    if hl.shape[0] > 0 and io[2] >= hl.shape[0]:
        return ST_LOGFULL, h, False
    h = min(h, opt[O_HMAX])
    if cap_left > 0:
        h = min(h, 0.8 * h_cap)
    if t + h >= t_end or t + 1.0001 * h >= t_end:
        return GO_ON, t_end - t, True
    if h < opt[O_HMIN]:
        return ST_HMIN, h, False
    return GO_ON, h, False


@njit(cache=True)
def trial_step(rhs, t, y, h, p, s, atol, rtol, nerr, maxit, fnewt, eta, z, jac, ar, pr, ac,
               pc, scale, ftmp, ytmp, w0, w1, r0, r1, fst, cnt, q, ratio):
    """Newton on the stage equations of the step [t, t + h] with the error scales of y,
    from zero stage increments z (a guess that is safe across switches) when ratio <= 0,
    else (O_EXTRAP) from the polynomial q of the previous step, which ended at t, read at
    the new stages: ratio = h / (that step's size). Returns (ok, nit, theta, eta_new) as
    :func:`newton`."""
    n = y.shape[0]
    for i in range(n):
        scale[i] = atol[i] + rtol * abs(y[i])
    if ratio > 0.0:
        # z_k = u(1 + c_k ratio) - u(1), u the previous step's polynomial (u(1) = y)
        for k in range(3):
            th = 1.0 + C[k] * ratio
            th2 = th * th
            d0 = th - 1.0
            d1 = th2 - 1.0
            d2 = th2 * th - 1.0
            for i in range(n):
                z[k, i] = q[0, i] * d0 + q[1, i] * d1 + q[2, i] * d2
    else:
        for k in range(3):
            for i in range(n):
                z[k, i] = 0.0
    return step_core(rhs, t, y, h, p, s, z, jac, ar, pr, ac, pc, scale, nerr, maxit, fnewt,
                     eta, ftmp, ytmp, w0, w1, r0, r1, fst, cnt)


@njit(cache=True)
def error_test(rhs, t, y, y1, h, p, s, z, f0, jac, ar, pr, atol, rtol, nerr, refine, maxit,
               nit, fixed, ftmp, ytmp, err, cnt):
    """The end state y1 of the solved step, its error norm en (> 1: reject; a non-finite
    estimate counts as 1e10) and the step size factor hfac it asks for. Fixed steps
    (fixed > 0) skip the error control: en = 0, hfac = 1. Returns (en, hfac)."""
    for i in range(y.shape[0]):
        y1[i] = y[i] + z[2, i]
    en = error_norm(rhs, t, y, y1, h, p, s, z, f0, jac, ar, pr, atol, rtol, nerr, refine,
                    ftmp, ytmp, err, cnt)
    fac = 0.9 * (2 * maxit + 1) / (2 * maxit + nit)
    if not np.isfinite(en):
        en = 1e10
    hfac = fac * max(en, 1e-10) ** -0.25
    if fixed > 0.0:
        en = 0.0
        hfac = 1.0
    return en, hfac


@njit(cache=True, inline='always')
def find_crossings(s, g1, order):
    """The switching functions whose sign at the step end (g1) is not their frozen sign s,
    into order[:ncross] by index. Returns ncross."""
    ncross = 0
    for i in range(g1.shape[0]):
        if _sgn(g1[i], s[i]) != s[i]:
            order[ncross] = i
            ncross += 1
    return ncross


@njit(cache=True, inline='always')
def sort_by_time(order, ncross, th_cross):
    """Insertion sort of order[:ncross] by th_cross (stable: ties keep index order)."""
    for a in range(1, ncross):
        key = order[a]
        b = a - 1
        while b >= 0 and th_cross[order[b]] > th_cross[key]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = key


@njit(cache=True, inline='always')
def first_stop(mode_key, s, ncross, ev_kind, ev_dir, w):
    """Pass the time-sorted crossings w.order[:ncross], flipping their signs in w.s_trial
    (from s), up to the first one that stops the step: a switch that changes the mode key,
    or a recorded or terminal crossing in its ev_dir. Returns (i_stop, th_stop), or
    (-1, 2.0) when none does; w.s_trial then holds the signs just before the stop."""
    s_trial = w.s_trial
    for i in range(s_trial.shape[0]):
        s_trial[i] = s[i]
    key0 = mode_key(s_trial)
    for c in range(ncross):
        i = w.order[c]
        newsign = -s_trial[i]
        if ev_kind[i] == EV_SWITCH or ev_kind[i] == EV_SWITCH_LOG:
            s_trial[i] = newsign
            key1 = mode_key(s_trial)
            if key1 != key0:
                s_trial[i] = -newsign
                return i, w.th_cross[i]
            s_trial[i] = newsign   # an irrelevant crossing: pass through it
        else:
            if ev_dir[i] == 0 or ev_dir[i] == int(newsign):
                return i, w.th_cross[i]
            s_trial[i] = newsign
    return -1, 2.0


@njit(cache=True, inline='always')
def switch_order(events, mode_key, t, h, y, p, s, ncross, ev_kind, ev_dir, w, cnt):
    """Order the crossings w.order[:ncross] of the accepted trial step [t, t + h]: locate
    each on the step's polynomial (into w.q) at w.th_cross[i] (0..1; 0 without a bracket:
    w.g0 had the new sign already, it recrossed at the start, C_UNLOC), sort them by time
    and find the first that stops the step. Returns (i_stop, th_stop), i_stop = -1 when
    the whole step stands (see :func:`first_stop`)."""
    poly_coeffs(w.z, w.q)
    g0 = w.g0
    g1 = w.g1
    th_cross = w.th_cross
    for c in range(ncross):
        i = w.order[c]
        if _sgn(g0[i], s[i]) == _sgn(g1[i], s[i]):
            th_cross[i] = 0.0
            cnt[C_UNLOC] += 1
        else:
            th_cross[i] = locate_root(events, t, h, y, w.q, p, i, g0[i], g1[i], w.ytmp,
                                      w.gtmp, TOL_T)
    sort_by_time(w.order, ncross, th_cross)
    return first_stop(mode_key, s, ncross, ev_kind, ev_dir, w)


@njit(cache=True, inline='always')
def commit_step(t, h, y, y1, q, ts, ys, hl, io, ytmp):
    """Emit the samples in (t, t + h], log the step (start y, polynomial q), then y = y1."""
    emit_samples(t, h, y, q, ts, ys, io, ytmp)
    log_step(hl, io, t, h, y, q)
    for i in range(y.shape[0]):
        y[i] = y1[i]


@njit(cache=True, inline='always')
def accept_whole_step(rhs, t, h, last, t_end, y, y1, p, s, z, q, f0, g0, g1, order, ncross,
                      ts, ys, hl, io, ytmp, cnt):
    """Take the whole trial step: pass its crossings order[:ncross] (none changes the
    right-hand side), emit, log, move to y1 at t + h (t_end exactly for the last step)
    and evaluate g0 = g1 and f0 there. Returns the new t."""
    for c in range(ncross):
        s[order[c]] = -s[order[c]]
    t_new = t + h
    if ncross == 0:
        poly_coeffs(z, q)
    commit_step(t, h, y, y1, q, ts, ys, hl, io, ytmp)
    for i in range(g0.shape[0]):
        g0[i] = g1[i]
    t = t_new
    if last:
        t = t_end
    rhs(t, y, p, s, f0)
    cnt[C_FEV] += 1
    return t


@njit(cache=True, inline='always')
def zeno_guard(t_ev, ring, k, zeno_dt):
    """Chattering test for a switch at t_ev: False when the oldest of the last len(ring)
    switches (ring[k]) lies within zeno_dt, else t_ev replaces it. Returns (ok, next k)."""
    if t_ev - ring[k] < zeno_dt:
        return False, k
    ring[k] = t_ev
    return True, (k + 1) % ring.shape[0]


@njit(cache=True, inline='always')
def substep_guess(y, q, th, z, ytmp):
    """Stage increments z of the sub-step [0, th] of the step whose polynomial is q, read
    off that polynomial at the sub-step's collocation nodes."""
    for k in range(3):
        dense_eval(y, q, C[k] * th, ytmp)
        for i in range(y.shape[0]):
            z[k, i] = ytmp[i] - y[i]


@njit(cache=True, inline='always')
def step_to_switch(rhs, t, y, h, th_stop, p, s, opt, fnewt, eta, eta_new, ts, ys, hl, io,
                   w, cnt):
    """Redo the trial step [t, t + h] so that it ends exactly at the switch t + th_stop h:
    Newton from the trial step's polynomial; when that fails, the trial step's dense value
    at the switch and its polynomial rescaled to the shorter step (C_DENSE_FALLBACK). At
    th_stop = 1 the trial step stands, at 0 no step is taken. Commits the step (w.y1, w.q)
    unless its end state is not finite; returns (finite, t at the switch, eta_new of the
    last Newton)."""
    hs = th_stop * h
    if hs > 0.0:
        y1 = w.y1
        if th_stop < 1.0:
            substep_guess(y, w.q, th_stop, w.z, w.ytmp)
            ok, nit, theta, eta_new = step_core(rhs, t, y, hs, p, s, w.z, w.jac, w.ar, w.pr,
                                                w.ac, w.pc, w.scale, int(opt[O_NERR]),
                                                int(opt[O_MAXIT]), fnewt, eta, w.ftmp,
                                                w.ytmp, w.w0, w.w1, w.r0, w.r1, w.fst, cnt)
            if ok:
                poly_coeffs(w.z, w.q)
                for i in range(y.shape[0]):
                    y1[i] = y[i] + w.z[2, i]
            else:
                cnt[C_DENSE_FALLBACK] += 1
                dense_eval(y, w.q, th_stop, y1)
                substep_guess(y, w.q, th_stop, w.z, w.ytmp)
                poly_coeffs(w.z, w.q)
            if not all_finite(y1):
                return False, t, eta_new
        commit_step(t, hs, y, y1, w.q, ts, ys, hl, io, w.ytmp)
        t = t + hs
    return True, t, eta_new


@njit(cache=True, inline='always')
def record_event(t, y, s, i_stop, ev_kind, maxrec, ev_t, ev_i, ev_d, ev_y, io):
    """Log the recorded or terminal crossing i_stop at (t, y) as entry io[0] of ev_t, ev_i,
    ev_d, ev_y (io[0] counts on past their capacity; the caller checks it). Returns
    ST_TERMINAL for a terminal crossing, ST_RECORDS once maxrec (> 0) are logged, or GO_ON."""
    k = io[0]
    if k < ev_t.shape[0]:
        ev_t[k] = t
        ev_i[k] = i_stop
        ev_d[k] = int(s[i_stop])
        for i in range(y.shape[0]):
            ev_y[k, i] = y[i]
    io[0] = k + 1
    if ev_kind[i_stop] == EV_TERMINAL:
        return ST_TERMINAL
    if maxrec > 0 and io[0] >= maxrec:
        return ST_RECORDS
    return GO_ON


@njit(cache=True, inline='always')
def log_switch(t, y, s, i_stop, ev_t, ev_i, ev_d, ev_y, io):
    """Log the mode switch i_stop (kind EV_SWITCH_LOG, its new sign s[i_stop]) at (t, y)
    as entry io[0], like :func:`record_event` but with no status: the call goes on (a
    driver that stops at its max_records-th record counts these entries too, so it stops
    at the first record after them)."""
    k = io[0]
    if k < ev_t.shape[0]:
        ev_t[k] = t
        ev_i[k] = i_stop
        ev_d[k] = int(s[i_stop])
        for i in range(y.shape[0]):
            ev_y[k, i] = y[i]
    io[0] = k + 1


@njit(cache=True, inline='always')
def take_switch(rhs, events, t, y, h, h_new, i_stop, th_stop, p, s, ev_kind, opt, fnewt,
                eta, eta_new, zeno_k, ts, ys, hl, io, ev_t, ev_i, ev_d, ev_y, w, cnt):
    """The crossing i_stop at th_stop stops the trial step [t, t + h]: unless the Zeno
    guard finds chattering (mode switches only), redo the step to end there, enter the new
    mode (all crossings up to and including i_stop flip; g0, f0 there) and log a recorded
    or terminal crossing. The next step size is h_new, after a mode switch at most h_event
    (adaptive steps). Returns (status, t, h, eta, zeno_k), the status ST_EVENTS or ST_NAN
    (the redone step is not finite; either way t, y, s are unchanged), that of
    :func:`record_event`, or GO_ON."""
    cnt[C_EVENTS] += 1
    switch = ev_kind[i_stop] == EV_SWITCH or ev_kind[i_stop] == EV_SWITCH_LOG
    if switch:
        # Zeno guard: zeno_n located switches within zeno_dt means chattering contact
        ok, zeno_k = zeno_guard(t + th_stop * h, w.zeno_ring, zeno_k, opt[O_ZENO_DT])
        if not ok:
            return ST_EVENTS, t, h, eta, zeno_k
    ok, t_sw, eta_sw = step_to_switch(rhs, t, y, h, th_stop, p, s, opt, fnewt, eta, eta_new,
                                      ts, ys, hl, io, w, cnt)
    if not ok:
        return ST_NAN, t, h, eta, zeno_k
    t, eta = t_sw, eta_sw
    for i in range(w.s_trial.shape[0]):
        s[i] = w.s_trial[i]
    s[i_stop] = -s[i_stop]
    events(t, y, p, w.g0)
    rhs(t, y, p, s, w.f0)
    cnt[C_FEV] += 1
    if switch:
        if ev_kind[i_stop] == EV_SWITCH_LOG:
            log_switch(t, y, s, i_stop, ev_t, ev_i, ev_d, ev_y, io)
        h_event = opt[O_HEVENT]
        h = min(h_new, h_event) if (h_event > 0.0 and opt[O_FIXED] <= 0.0) else h_new
        return GO_ON, t, h, eta, zeno_k
    status = record_event(t, y, s, i_stop, ev_kind, int(opt[O_MAXREC]), ev_t, ev_i, ev_d,
                          ev_y, io)
    return status, t, h_new, eta, zeno_k


@njit(cache=True, inline='always')
def step_loop(rhs, jacobian, analytic, events, mode_key, t, h, eta, last_rej, y, p, s, atol,
              ev_kind, ev_dir, t_end, opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io,
              w):
    """The step loop of :func:`integrate` from (t, y), with step size h, Newton contraction
    estimate eta and last_rej (the last step was rejected); w.g0 and w.f0 hold the
    switching functions and the right-hand side at the start. The Jacobian is the model's
    ``jacobian`` when analytic, else forward differences of rhs. Returns (status, t, h,
    eta, last_rej)."""
    rtol, fixed = opt[O_RTOL], opt[O_FIXED]     # fixed > 0: fixed steps, no error control
    nerr, ndyn, maxit = int(opt[O_NERR]), int(opt[O_NDYN]), int(opt[O_MAXIT])
    fnewt = max(10.0 * UROUND / rtol, min(0.03, np.sqrt(rtol)))
    theta_jac = opt[O_THETA_JAC] if opt[O_THETA_JAC] > 0.0 else THETA_JAC
    adapt = opt[O_HEV_ADAPT] > 0.0 and fixed <= 0.0 and mem.shape[0] >= N_MEM + s.shape[0]
    after = -1           # the switch the step being tried follows (adapt), else -1
    extrap = opt[O_EXTRAP] > 0.0 and fixed <= 0.0
    h_prev = 0.0         # extrap: size of the accepted step whose polynomial is in q, or 0
    jac, ar, pr, ac, pc, z, q, fst, f0, y1, scale, ftmp, ytmp, err, w0, w1, r0, r1, g0, g1, \
        order = w[:21]                          # the arrays of the per-step pieces
    steps, jac_fresh, need_jac = 0, False, True
    zeno_k = 0
    h_cap, cap_left = np.inf, 0      # step size at which Newton last failed, kept a while
    while True:
        status, h, last = next_step(t, t_end, h, f0, steps, opt, cnt, hl, io, h_cap,
                                    cap_left)
        if status != GO_ON:
            return status, t, h, eta, last_rej
        if need_jac:
            if analytic:
                jacobian(t, y, p, s, jac)
            else:
                fd_jacobian(rhs, t, y, p, s, f0, jac, ndyn, ytmp, ftmp)
                cnt[C_FEV] += ndyn
            cnt[C_JEV] += 1
            jac_fresh, need_jac = True, False
        ratio = h / h_prev if h_prev > 0.0 else 0.0     # 0: Newton from zero increments
        ok, nit, theta, eta_new = trial_step(rhs, t, y, h, p, s, atol, rtol, nerr, maxit,
                                             fnewt, eta, z, jac, ar, pr, ac, pc, scale, ftmp,
                                             ytmp, w0, w1, r0, r1, fst, cnt, q, ratio)
        steps += 1
        cnt[C_STEPS] += 1
        if not ok:
            # Newton failed at this h: do not come back to it for the next 20 steps
            cnt[C_NFAIL] += 1
            h_cap, cap_left, h, last_rej = h, 20, h * 0.5, True
            h_prev = 0.0
            need_jac = need_jac or not jac_fresh
            if h < opt[O_HMIN]:
                return ST_HMIN, t, h, eta, last_rej
            continue
        en, hfac = error_test(rhs, t, y, y1, h, p, s, z, f0, jac, ar, pr, atol, rtol, nerr,
                              last_rej or steps == 1, maxit, nit, fixed, ftmp, ytmp, err, cnt)
        if en > 1.0:
            cnt[C_REJ] += 1
            h *= max(0.1, hfac)
            last_rej = True
            continue
        if not all_finite(y1):    # an overflow: the error test, scaled by |y1|, passes it
            return ST_NAN, t, h, eta, last_rej
        h_first = h
        # ---- accepted: look for switches inside [t, t + h]
        cap_left = max(cap_left - 1, 0)
        h_new = fixed if fixed > 0.0 else h * min(1.0 if last_rej else 4.0, max(0.2, hfac))
        events(t + h, y1, p, g1)
        ncross = find_crossings(s, g1, order)
        i_stop, th_stop = -1, 2.0
        if ncross > 0:
            i_stop, th_stop = switch_order(events, mode_key, t, h, y, p, s, ncross, ev_kind,
                                           ev_dir, w, cnt)
        if i_stop < 0:         # no crossing changes the right-hand side: the step stands
            t = accept_whole_step(rhs, t, h, last, t_end, y, y1, p, s, z, q, f0, g0, g1,
                                  order, ncross, ts, ys, hl, io, ytmp, cnt)
            if after >= 0:      # the first step after that switch: start there next time
                h_cap_ev = opt[O_HEVENT] if opt[O_HEVENT] > 0.0 else opt[O_HMAX]
                mem[N_MEM + after] = min(h_new, 2.0 * h_first, h_cap_ev)
                after = -1
            if extrap:
                h_prev = h
            eta, h, last_rej, jac_fresh = eta_new, h_new, False, False
            need_jac = need_jac or theta > theta_jac
            continue
        # ---- a crossing stops the step: redo it to end there, enter the new mode
        status, t, h, eta, zeno_k = take_switch(rhs, events, t, y, h, h_new, i_stop, th_stop,
                                                p, s, ev_kind, opt, fnewt, eta, eta_new,
                                                zeno_k, ts, ys, hl, io, ev_t, ev_i, ev_d,
                                                ev_y, w, cnt)
        if status == ST_EVENTS or status == ST_NAN:
            return status, t, h, eta, last_rej
        last_rej = False
        h_prev = 0.0
        if ev_kind[i_stop] == EV_SWITCH or ev_kind[i_stop] == EV_SWITCH_LOG:
            need_jac = True
            if adapt:
                if mem[N_MEM + i_stop] > 0.0:
                    h = mem[N_MEM + i_stop]
                after = i_stop
        else:
            jac_fresh = False
        if status != GO_ON:
            return status, t, h, eta, last_rej


@njit(JAC_SIG, cache=True)
def no_jacobian(t, y, p, s, jac):
    """Stands for the model's Jacobian in :func:`integrate`, which never calls it."""


@njit(cache=True, inline='always')
def integrate_body(rhs, jacobian, analytic, events, mode_key, tv, y, p, s, atol, ev_kind,
                   ev_dir, t_end, opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io):
    """What :func:`integrate` and :func:`integrate_jac` do (see integrate)."""
    w = new_work(y.shape[0], ev_kind.shape[0], int(opt[O_NDYN]), max(1, int(opt[O_ZENO_N])),
                 opt[O_SECOND] > 0.0)
    t = tv[0]
    h = mem[M_H] if mem[M_H] > 0.0 else opt[O_HINIT]
    if opt[O_FIXED] > 0.0:
        h = opt[O_FIXED]
    events(t, y, p, w.g0)
    rhs(t, y, p, s, w.f0)
    cnt[C_FEV] += 1
    status, t, h, eta, last_rej = step_loop(rhs, jacobian, analytic, events, mode_key, t, h,
                                            mem[M_ETA], mem[M_LAST_REJ] > 0.0, y, p, s,
                                            atol, ev_kind, ev_dir, t_end, opt, mem, cnt,
                                            ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io, w)
    tv[0] = t
    mem[M_H] = h
    mem[M_ETA] = eta
    mem[M_LAST_REJ] = 1.0 if last_rej else 0.0
    return status


# 22 positional arguments: numba compiles integrate for one explicit signature (so that the
# model functions can be FunctionType arguments: one compiled, disk-cached integrator for
# every model), and such a signature takes neither keywords, defaults nor a struct.
_ARGS_AFTER_MODEL = (F8A, F8A, F8A, F8A, F8A, types.int64[::1], types.int64[::1],
                     types.float64, F8A, F8A, types.int64[::1], F8A, types.int64[::1],
                     types.int64[::1], types.float64[:, ::1], F8A, types.float64[:, ::1],
                     types.float64[:, ::1], types.int64[::1])


@njit(types.int64(RHS_T, EVENTS_T, KEY_T, *_ARGS_AFTER_MODEL), cache=True)
def integrate(rhs, events, mode_key, tv, y, p, s, atol, ev_kind, ev_dir, t_end, opt, mem,
              cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io):
    """Integrate from tv[0] to t_end in place (tv[0], y, s, mem are updated).

    :param ev_kind: per switching function: EV_SWITCH (0) mode change located, EV_RECORD
        (1) located and logged when crossing in ev_dir, EV_TERMINAL (2) located, logged,
        stops, EV_SWITCH_LOG (3) a mode change that is also logged (it neither stops the
        step at a record nor ends the call: :func:`log_switch`).
    :param ev_dir: +1, -1 or 0 (both): crossing direction that records or terminates.
    :param ev_t, ev_i, ev_d, ev_y: log of recorded events (time, index, direction, state);
        io[0] is the number already in the log and is advanced.
    :param ts, ys: sample times and their dense-output states; io[1] is the next sample.
    :param hl: step log (empty: off): one row per accepted step, [t0, h, y0 (n), q (3 n)],
        the collocation polynomial of the step (see :func:`dense_eval`), which a delay
        model reads its past from; io[2] is the number of rows written. A full log stops
        the call with ST_LOGFULL before the next step.
    :returns: a status code ST_*; after ST_NAN, tv[0] and y hold the last finite state.

    The Jacobian is taken by forward differences of rhs (ndyn evaluations, counted in
    C_FEV); :func:`integrate_jac` is the same with the model's own.
    """
    return integrate_body(rhs, no_jacobian, False, events, mode_key, tv, y, p, s, atol,
                          ev_kind, ev_dir, t_end, opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts,
                          ys, hl, io)


def _integrate_jac(rhs, jacobian, events, mode_key, tv, y, p, s, atol, ev_kind, ev_dir, t_end,
                   opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io):
    """:func:`integrate` with the model's Jacobian ``jacobian(t, y, p, s, jac)`` (JAC_SIG:
    d rhs / d y for the frozen signs s, every entry of the n x n jac written) in place of
    forward differences (``Radau(analytic_jac=True)``): no evaluations of rhs for it."""
    return integrate_body(rhs, jacobian, True, events, mode_key, tv, y, p, s, atol, ev_kind,
                          ev_dir, t_end, opt, mem, cnt, ev_t, ev_i, ev_d, ev_y, ts, ys, hl, io)


def __getattr__(name):
    """``integrate_jac`` (:func:`_integrate_jac` compiled for its explicit signature) is
    made on first use: a second integrator doubles the cold compilation of this module
    (29 s -> 51 s here), which only ``analytic_jac`` users should pay; numba's disk cache
    serves it after that."""
    if name != 'integrate_jac':
        raise AttributeError('module %r has no attribute %r' % (__name__, name))
    globals()[name] = njit(types.int64(RHS_T, JAC_T, EVENTS_T, KEY_T, *_ARGS_AFTER_MODEL),
                           cache=True)(_integrate_jac)     # found directly from now on
    return globals()[name]
