"""Closed-loop fixed points for the figures' sweeps: Newton that carries its Jacobian along
a continuation, and their Floquet multipliers (pure; the map is
``loop.fixed_point.CoupledStrideMap``, the same as ``cpgwalk closed-loop --fixed-point``).

Why not ``loop.fixed_point.find_fixed_point`` point by point: it computes a forward-
difference Jacobian column by column, one stride per coordinate of z (56 strides at the
paper's tau_c = 50 ms, 216 at 0.25 s) at the start and again at the fixed point. Along a
sweep the map changes little from one point to the next, and its Jacobian has only a
dozen multipliers above 1e-5 (the rest are the delay line and stiff neuron states,
forgotten within a stride), so:

* Each Newton step solves (J - I) du = -r by GMRES on directional derivatives of the map
  (forward differences, one stride each), right-preconditioned by the Jacobian carried
  from the previous point of the chain, (A - I)^-1 (:func:`gmres_step`). Carrying A alone
  (Broyden updates, refreshes on a Krylov space from a random start) was not enough: near
  a multiplier at 1, (J - I) is nearly singular, A's error is amplified by 1/(1 - mu) in
  the step and Newton converged linearly (at K_h 1.875 of a speed-matched chain: a
  residual falling fourfold per iteration, 14 iterations and 13 refreshes, no fixed
  point). With the preconditioner the spectrum of (J - I)(A - I)^-1 clusters at 1 and
  one to three directions per step suffice; the step is accurate against the true J
  (inner residual ``ETA``) whatever A's error.
* A is corrected on the directions used (multi-secant: A V = J V) and by Broyden's rule
  on each accepted step, so the next point starts with a better one.
* The multipliers (:func:`floquet`) are the eigenvalues of the full forward-difference
  Jacobian at the fixed point (one stride per coordinate), which also becomes the A
  carried on. Arnoldi (``m`` directional derivatives, :func:`arnoldi`) would be cheaper,
  since A = D^-1 DP D (D the block scales) has only about a dozen multipliers that are
  not tiny, and at the paper's default its Ritz values equal the full Jacobian's to
  about 2e-5 (tested in tests/test_figures.py); but on the low-K_h gaits they do not
  (see :func:`floquet`), so it is used only for maps beyond ``FULL_MAX`` coordinates.

A point is stable when every multiplier is inside the unit circle (``stable``).
"""

import dataclasses
import math
from typing import Optional

import numpy as np

from walker_sim.loop import fixed_point as fp
from walker_sim.loop.stride_map import GaitError

#: Krylov dimension of the multipliers (directional derivatives = strides).
KRYLOV = 20
#: The largest map whose multipliers come from the full Jacobian (one stride per coordinate:
#: 56 at the paper's tau_c = 50 ms, 256 at 0.3 s); beyond, from Arnoldi (see floquet).
FULL_MAX = 300
#: Perturbation of the forward differences, in block scales (as ``loop.fixed_point``).
REL_STEP = 1e-5
#: Perturbation of the Arnoldi directions (all coordinates at once: smaller, since the
#: contact makes the map rough in mixed directions; 1e-5 moves |mu|max by 2e-4).
ARNOLDI_STEP = 1e-6
#: Relative accuracy of each Newton step's inner (GMRES) solve.
ETA = 1e-3
#: Inner iterations (strides) per Newton step before it is tried as it is.
MAX_INNER = 40


class SolveError(GaitError):
    """No fixed point (the reason says why)."""


@dataclasses.dataclass
class Solution:
    """A fixed point found by :func:`solve`."""

    z: np.ndarray
    stride: object             # CoupledStride from z (metrics, z_end)
    A: np.ndarray              # the scaled Jacobian carried on (D^-1 DP D)
    scales: np.ndarray
    residual: float
    iterations: int
    strides: int               # map evaluations of this solve
    multipliers: Optional[np.ndarray] = None   # largest |mu| first
    newton_strides: int = 0    # map evaluations of Newton alone (without the multipliers)

    @property
    def stable(self) -> Optional[bool]:
        if self.multipliers is None:
            return None
        return bool(np.max(np.abs(self.multipliers)) < 1.0)

    @property
    def mu_max(self) -> Optional[float]:
        return None if self.multipliers is None else float(np.max(np.abs(self.multipliers)))


def _res(z, f, sc):
    return float(np.max(np.abs(f - z) / sc))


def full_jacobian(smap, z, base, sc):
    """The scaled forward-difference Jacobian D^-1 DP D (D = diag(sc)), column by column
    (n strides): column i is the change of z_end in block scales per block scale of
    z_i."""
    n = len(z)
    A = np.empty((n, n))
    for i in range(n):
        zp = z.copy()
        zp[i] += REL_STEP * sc[i]
        A[:, i] = (smap.stride(zp).z_end - base.z_end) / (REL_STEP * sc)
    return A


def arnoldi(smap, z, base, sc, m: int = KRYLOV, seed: int = 1):
    """(Ritz values largest |mu| first, Q (n, k), A Q (n, k)) of the scaled Jacobian at z
    from k <= m directional derivatives (one stride each)."""
    n = len(z)
    m = min(m, n)
    rng = np.random.default_rng(seed)
    q = rng.standard_normal(n)
    Q = np.zeros((n, m + 1))
    H = np.zeros((m + 1, m))
    AQ = np.zeros((n, m))
    Q[:, 0] = q / np.linalg.norm(q)
    k = m
    for j in range(m):
        u = Q[:, j]
        # perturb by REL_STEP block scales along u (max |u| normalised)
        s = ARNOLDI_STEP / float(np.max(np.abs(u)))
        w = (smap.stride(z + s * sc * u).z_end - base.z_end) / (s * sc)
        AQ[:, j] = w
        for _ in range(2):                     # modified Gram-Schmidt, twice
            for i in range(j + 1):
                h = float(Q[:, i] @ w)
                H[i, j] += h
                w = w - h * Q[:, i]
        H[j + 1, j] = np.linalg.norm(w)
        if H[j + 1, j] < 1e-12:
            k = j + 1
            break
        Q[:, j + 1] = w / H[j + 1, j]
    mu = np.linalg.eigvals(H[:k, :k])
    mu = mu[np.argsort(-np.abs(mu), kind='stable')]
    return mu, Q[:, :k], AQ[:, :k]


def _secant_update(A, Q, AQ):
    return A + (AQ - A @ Q) @ Q.T


def _direction(smap, z, base, sc, d, step: float = ARNOLDI_STEP):
    """J d of the scaled map at z (forward difference along d, one stride)."""
    s = step / float(np.max(np.abs(d)))
    try:
        st = smap.stride(z + s * sc * d)
    except GaitError as e:
        raise SolveError('a perturbed stride does not walk: %s' % e) from None
    return (st.z_end - base.z_end) / (s * sc)


def gmres_step(smap, z, base, sc, A, r, eta: float = ETA, max_inner: int = MAX_INNER):
    """The Newton step du with (J - I) du = -r to relative accuracy ``eta``: GMRES on the
    directional derivatives of the map (one stride each), right-preconditioned by the
    carried Jacobian, (A - I)^-1.

    Why: where a multiplier is near 1, (J - I) is nearly singular and any error of A
    (carried from the previous point, Broyden-updated) is amplified by 1/(1 - mu) in the
    step, so Newton on A alone converges linearly (measured: a residual falling only
    fourfold per iteration at K_h 1.875 even with a Krylov refresh each time, whose
    random start misses the residual). Here the step is solved against the true J; A only
    clusters the spectrum of (J - I)(A - I)^-1 near 1, so one to three inner iterations
    suffice when A is close, and more (up to ``max_inner``) when it is not.

    Returns (du, V, JV, relative inner residual): V, JV the directions (scaled) and
    their derivatives, for the secant correction of A.
    """
    n = len(r)
    b = -r
    beta = float(np.linalg.norm(b))
    pre = np.linalg.inv(A - np.eye(n))    # n <= a few hundred: cheap next to a stride
    m = min(max_inner, n)
    Q = np.zeros((n, m + 1))
    H = np.zeros((m + 1, m))
    V = np.zeros((n, m))
    JV = np.zeros((n, m))
    Q[:, 0] = b / beta
    rel, y, k = 1.0, np.zeros(0), 0
    for j in range(m):
        v = pre @ Q[:, j]
        jv = _direction(smap, z, base, sc, v)
        V[:, j], JV[:, j] = v, jv
        w = jv - v
        for _ in range(2):
            for i in range(j + 1):
                h = float(Q[:, i] @ w)
                H[i, j] += h
                w = w - h * Q[:, i]
        H[j + 1, j] = np.linalg.norm(w)
        k = j + 1
        e1 = np.zeros(k + 1)
        e1[0] = beta
        y = np.linalg.lstsq(H[:k + 1, :k], e1, rcond=None)[0]
        rel = float(np.linalg.norm(H[:k + 1, :k] @ y - e1)) / beta
        if rel <= eta or H[j + 1, j] < 1e-14 * beta:
            break
        Q[:, j + 1] = w / H[j + 1, j]
    # du = (A - I)^-1 Q y = V y
    return V[:, :k] @ y, V[:, :k], JV[:, :k], rel


def _multi_secant(A, V, JV):
    """A corrected so that A V = JV exactly (least change, V not orthonormal)."""
    Qv, R = np.linalg.qr(V)
    keep = np.abs(np.diag(R)) > 1e-10 * max(1e-300, float(np.max(np.abs(np.diag(R)))))
    if not np.all(keep):
        Qv, R, JV = Qv[:, keep], R[np.ix_(keep, keep)], JV[:, keep]
    return A + (JV @ np.linalg.inv(R) - A @ Qv) @ Qv.T


def solve(smap, z0, A0=None, tol: float = 1e-8, max_iter: int = 14, max_step: float = 0.2,
          multipliers: bool = True, m: int = KRYLOV) -> Solution:
    """Newton on P(z) = z from z0: each step by :func:`gmres_step` (the true Jacobian's
    directional derivatives, preconditioned by the carried A0; None: a zero A0, plain
    GMRES), damped (at most ``max_step`` block scales, halved when it does not lower the
    residual); A is corrected on the directions used and by Broyden's rule on the step.
    The multipliers by Arnoldi at the fixed point (``m`` directions). SolveError when
    there is none (the walker falls or stalls, Newton stalls)."""
    s0 = smap.strides
    z = np.asarray(z0, float).copy()
    n = len(z)
    try:
        base = smap.stride(z)
    except GaitError as e:
        raise SolveError('the start does not walk: %s' % e) from None
    sc = smap.layout.scales(z)
    A = np.zeros((n, n)) if A0 is None or A0.shape != (n, n) else np.array(A0, float)
    res = _res(z, base.z_end, sc)
    it = 0
    inner = MAX_INNER
    while res >= tol:
        if it >= max_iter:
            raise SolveError('Newton did not converge: residual %.2e after %d iterations'
                             % (res, it))
        it += 1
        r = (base.z_end - z) / sc
        try:
            du, V, JV, rel = gmres_step(smap, z, base, sc, A, r, max_inner=inner)
        except np.linalg.LinAlgError:
            raise SolveError('A - I is singular (a multiplier at 1: a fold)') from None
        A = _multi_secant(A, V, JV)
        big = float(np.max(np.abs(du)))
        if big > max_step:
            du *= max_step / big
        new, res_new = None, math.inf
        for _ in range(6):
            try:
                new = smap.stride(z + sc * du)
                res_new = _res(z + sc * du, new.z_end, sc)
            except GaitError:
                res_new = math.inf
            if res_new < res:
                break
            du = du * 0.5
        if not res_new < res:
            if inner < n and rel > ETA:         # the inner solve was cut short: longer
                inner = min(n, 2 * inner)
                continue
            raise SolveError('Newton stalled at residual %.2e (iteration %d; inner '
                             'residual %.1e)' % (res, it, rel))
        y = (new.z_end - base.z_end) / sc
        A += np.outer(y - A @ du, du) / float(du @ du)
        z, base, res = z + sc * du, new, res_new
    sol = Solution(z, base, A, sc, res, it, smap.strides - s0)
    sol.newton_strides = sol.strides
    if multipliers:
        floquet(smap, sol, m)
    return sol


def floquet(smap, sol: Solution, m: int = KRYLOV) -> Solution:
    """The multipliers of the fixed point ``sol`` (in place; its A becomes the Jacobian
    they are the eigenvalues of): the eigenvalues of the full forward-difference Jacobian
    (one stride per coordinate) for maps of up to ``FULL_MAX`` coordinates, else the Ritz
    values of ``m`` Arnoldi steps.

    Why not Arnoldi always: on the low-K_h gaits its Ritz values are not the Jacobian's.
    Measured at the speed-matched K_h = 0, g_p = 2.085 gait: the full Jacobian's largest
    |mu| is 0.692, and a perturbation along its eigenvector shrinks by 0.692 per stride for
    ten strides, while 20 Arnoldi steps gave 2.59, 0.98, 1.27, 4.97, 0.86, 2.27, 0.84, 0.76
    for perturbations of 1e-7 to 1e-4 and two random starts. Not Arnoldi's fault: on the
    full Jacobian itself (exact products) 20 steps give its eigenvalues to all digits from
    any start; but that Jacobian is far from normal (||J||_2 = 24.9 against |mu|max
    0.69), so the error of the directional forward differences (the map's noise over a
    perturbation of 1e-6) is amplified into the Ritz values, and a spurious |mu| > 1
    would call a stable gait unstable."""
    z, base, sc = sol.z, sol.stride, sol.scales
    s0 = smap.strides
    if len(z) <= FULL_MAX:
        A = full_jacobian(smap, z, base, sc)
        mu = np.linalg.eigvals(A)
        mu = mu[np.argsort(-np.abs(mu), kind='stable')]
        sol.A = A
    else:
        mu, Q, AQ = arnoldi(smap, z, base, sc, m)
        sol.A = _secant_update(sol.A, Q, AQ)
    sol.multipliers = mu
    sol.strides = sol.newton_strides + smap.strides - s0
    return sol
