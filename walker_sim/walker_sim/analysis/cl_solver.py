"""Closed-loop fixed points for the figures' sweeps: Newton that carries its Jacobian along
a continuation, and Floquet multipliers by Arnoldi (pure; the map is
``loop.fixed_point.CoupledStrideMap``, the same as ``cpgwalk closed-loop --fixed-point``).

Why not ``loop.fixed_point.find_fixed_point`` point by point: it computes a forward-
difference Jacobian column by column, one stride per coordinate of z (56 strides at the
paper's tau_c = 50 ms, 216 at 0.25 s) at the start and again at the fixed point. Along a
sweep the map changes little from one point to the next, and its Jacobian has only a
dozen multipliers above 1e-5 (the rest are the delay line and stiff neuron states,
forgotten within a stride), so:

* Newton starts with the previous point's Jacobian and updates it by Broyden's rule after
  each step (no extra strides); when a step does not lower the residual (or lowers it
  less than threefold) it refreshes the Jacobian on a Krylov subspace (below) at the
  current z, and when that does not help either, computes it in full, column by column.
* The multipliers are the Ritz values of an Arnoldi iteration on the Jacobian at the
  fixed point: ``m`` directional derivatives (forward differences of the map, one stride
  each), orthogonalised in block-scaled coordinates. Since A = D^-1 DP D (D the block
  scales) has so few multipliers that are not tiny, its dominant invariant subspace is
  inside a Krylov space of dimension m = 20; the Ritz values there equal the eigenvalues
  of the full forward-difference Jacobian to about 1e-6 (tested in tests/test_figures.py).
* The Jacobian carried on is then corrected on that subspace exactly (multi-secant:
  A <- A + (A Q - A_old Q) Q^T, Q the Arnoldi basis), and keeps its old values elsewhere.

A point is stable when every Ritz value is inside the unit circle (``stable``): the
dominant multiplier is what decides, and it is among them.
"""

import dataclasses
import math
from typing import Optional

import numpy as np

from walker_sim.loop import fixed_point as fp
from walker_sim.loop.stride_map import GaitError

#: Krylov dimension of the multipliers (directional derivatives = strides).
KRYLOV = 20
#: The largest map for which a stalled Newton computes the full Jacobian (one stride per
#: coordinate; beyond, a stall after a Krylov refresh is the end).
FULL_MAX = 64
#: Perturbation of the forward differences, in block scales (as ``loop.fixed_point``).
REL_STEP = 1e-5
#: Perturbation of the Arnoldi directions (all coordinates at once: smaller, since the
#: contact makes the map rough in mixed directions; 1e-5 moves |mu|max by 2e-4).
ARNOLDI_STEP = 1e-6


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
    multipliers: Optional[np.ndarray] = None   # Ritz values, largest |mu| first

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
    """The scaled forward-difference Jacobian, column by column (n strides)."""
    n = len(z)
    A = np.empty((n, n))
    for i in range(n):
        zp = z.copy()
        zp[i] += REL_STEP * sc[i]
        A[:, i] = (smap.stride(zp).z_end - base.z_end) / (REL_STEP * sc[i])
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


def solve(smap, z0, A0=None, tol: float = 1e-8, max_iter: int = 14, max_step: float = 0.2,
          multipliers: bool = True, m: int = KRYLOV) -> Solution:
    """Newton on P(z) = z from z0 with the scaled Jacobian A0 (None: a full one), Broyden
    updates and Krylov refreshes; the multipliers by Arnoldi at the fixed point.
    SolveError when there is none (the walker falls or stalls, Newton stalls)."""
    s0 = smap.strides
    z = np.asarray(z0, float).copy()
    n = len(z)
    try:
        base = smap.stride(z)
    except GaitError as e:
        raise SolveError('the start does not walk: %s' % e) from None
    sc = smap.layout.scales(z)
    if A0 is None or A0.shape != (n, n):
        A = full_jacobian(smap, z, base, sc)
    else:
        A = A0.copy()
    fresh = 2 if A0 is None else 0      # 0 carried/updated, 1 Krylov refresh, 2 full
    res = _res(z, base.z_end, sc)
    it = 0
    eye = np.eye(n)
    while res >= tol:
        if it >= max_iter:
            raise SolveError('Newton did not converge: residual %.2e after %d iterations'
                             % (res, it))
        it += 1
        r = (base.z_end - z) / sc
        try:
            du = np.linalg.solve(A - eye, -r)
        except np.linalg.LinAlgError:
            raise SolveError('DP - I is singular (a multiplier at 1: a fold)') from None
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
            if fresh == 2:
                raise SolveError('Newton stalled at residual %.2e (iteration %d)' % (res, it))
            if fresh == 1 and n > FULL_MAX:
                raise SolveError('Newton stalled at residual %.2e (iteration %d, after a '
                                 'Krylov refresh)' % (res, it))
            if fresh == 1:               # the Krylov refresh was not enough: all columns
                A = full_jacobian(smap, z, base, sc)
                fresh = 2
            else:
                _, Q, AQ = arnoldi(smap, z, base, sc, m)
                A = _secant_update(A, Q, AQ)
                fresh = 1
            continue
        y = (new.z_end - base.z_end) / sc
        A += np.outer(y - A @ du, du) / float(du @ du)
        slow = res_new > 0.3 * res
        z, base, res = z + sc * du, new, res_new
        fresh = 0
        if slow and res >= tol:
            _, Q, AQ = arnoldi(smap, z, base, sc, m)
            A = _secant_update(A, Q, AQ)
            fresh = 1
    mu = None
    if multipliers:
        mu, Q, AQ = arnoldi(smap, z, base, sc, m)
        A = _secant_update(A, Q, AQ)
    return Solution(z, base, A, sc, res, it, smap.strides - s0, mu)
