"""Newton on the closed loop's stride map (pure): the one solver for P(z) = z, with two
ways of getting its steps, and the fixed point it returns.

:func:`closed_loop_newton` is damped Newton on the map of ``coupled_stride_map``. What
both ways share: the residual is max |P(z) - z| in block scales
(``coupled_jacobian.scaled_residual``), converged below ``tol``; a step longer than
``max_step`` block scales is cut back to that; a step that does not lower the residual, or
whose stride falls or stalls, is halved, at most 5 times; an accepted step corrects the
Jacobian approximation by Broyden's rank-one secant rule (no extra strides); the result
is a :class:`FixedPoint`, a failure a :class:`FixedPointError` with the reason.

The ``jacobian`` option, how each step is found:

* ``'forward'`` (``closed_loop_fixed_point``, so ``cpgwalk closed-loop --fixed-point``):
  the step solves (DP - I) dz = -(P(z) - z) with a full forward-difference Jacobian DP
  (``coupled_jacobian.map_jacobian``, one stride per coordinate: 56 at the paper's
  tau_c = 50 ms), Broyden-updated between Jacobians; a fresh one is computed when the
  residual fell less than twofold or no step helped. The multipliers are the eigenvalues
  of a forward-difference DP computed at the fixed point (never of an updated one). It
  needs no Jacobian to start from, which is all a first point (the warm start) has; given
  one (``DP0``, a nearby map's) it starts with it instead of a new one, as the passes of
  ``coupled_fixed_point`` on the fixed point's own exact history do.
* ``'krylov'`` (the figures' chains, ``paper.closed_loop_points``): along a sweep the
  map changes little from one point to the next, so a point starts from the previous
  one's z and scaled Jacobian A0; the forward path's Jacobians (one stride per coordinate,
  at the start and again at the fixed point) would be most of the cost of a point.
  Each step solves (J - I) du = -r by GMRES on directional derivatives of the map (one
  stride each), right-preconditioned by the carried A, (A - I)^-1 (:func:`gmres_step`);
  A is then corrected on the directions GMRES used (multi-secant, A V = J V) as well as by
  Broyden's rule, so the next point starts with a better one. The multipliers come from
  ``coupled_jacobian.floquet`` (the full scaled Jacobian, Arnoldi beyond ``FULL_MAX``).
  Why not carry A alone (Broyden updates, refreshes on a Krylov space from a random
  start): near a multiplier at 1, (J - I) is nearly singular, A's error is amplified by
  1/(1 - mu) in the step and Newton converged linearly (at K_h 1.875 of a speed-matched
  chain: a residual falling fourfold per iteration, 14 iterations and 13 refreshes, no
  fixed point). With the preconditioner the spectrum of (J - I)(A - I)^-1 clusters at 1,
  one to three directions per step suffice, and the step is accurate against the true J
  (inner residual ``ETA``) whatever A's error.

Where the two differ in a detail, the detail is an option (each path's default being what
it has always computed, so its results stay the same to the last bit) or, for the wording
of failures, part of the strategy:

* ``scales``: ``'iterate'`` (the forward default) measures the residual at each point and
  the step at each iterate in that point's own block scales; the forward path keeps its
  Jacobian in the units of z, so nothing it carries is tied to one set of scales.
  ``'start'`` (the Krylov path's, and the only one it allows) keeps the block scales of z0
  throughout: its steps, GMRES directions and carried A are all in that one scaled
  coordinate system.
* ``max_iter``: 12 for the forward path; 14 for the Krylov path, the figures' cap on what a
  point without a gait may cost (each Krylov step takes only a few strides).
* the messages of a failure, which the two paths word differently (kept: the figures
  cache them as the reasons of failed points).
"""

import dataclasses
import math
import time
from typing import List, Optional

import numpy as np

from walker_sim.loop.config import LoopConfig
from walker_sim.loop.coupled_jacobian import (ARNOLDI_STEP, KRYLOV, REL_STEP,
                                              directional_derivative, floquet,
                                              map_jacobian, map_seconds, multipliers_of,
                                              scaled_residual, stable)
from walker_sim.loop.coupled_stride_map import CoupledStride, SectionLayout
from walker_sim.loop.stride_map import GaitError

#: The Jacobian strategies of :func:`closed_loop_newton`.
JACOBIANS = ('forward', 'krylov')
#: Relative accuracy of each Krylov Newton step's inner (GMRES) solve.
ETA = 1e-3
#: Inner iterations (strides) per Krylov Newton step before it is tried as it is.
MAX_INNER = 40
#: Newton's tolerance on the residual max |P(z) - z| in block scales.
NEWTON_TOL = 1e-8


class FixedPointError(GaitError):
    """Newton found no fixed point (the reason says why). ``seconds_simulated``: what
    the attempt simulated (set by ``coupled_fixed_point.closed_loop_fixed_point``)."""

    seconds_simulated = 0.0


@dataclasses.dataclass
class FixedPoint:
    """A fixed point of the closed loop's stride map, the periodic gait of the continuous
    coupling, with (when computed) its Floquet multipliers. Both Jacobian strategies of
    :func:`closed_loop_newton` return one; the map's description (config, layout, rtol,
    interpolation) is None for a stand-in map that has none.

    Its Jacobians: ``A`` is the scaled one, D^-1 DP D with D = diag(``scales``), the one
    to carry on to a neighbouring point: with the multipliers, the Jacobian they are the
    eigenvalues of (the Krylov path's) or the forward path's DP(z) scaled; without them,
    the approximation Newton ended with. ``jacobian`` is DP(z) itself as the forward path
    computed it at z for the multipliers (None otherwise).
    """

    z: np.ndarray
    map_stride: CoupledStride    # the stride from z: .metrics, .z_end = P(z)
    scales: np.ndarray           # the block scales D of residual and A
    residual: float              # max |P(z) - z| in block scales
    newton_iterations: int
    multipliers: Optional[np.ndarray] = None   # complex, largest |mu| first (or None)
    A: Optional[np.ndarray] = None           # D^-1 DP D (see above)
    jacobian: Optional[np.ndarray] = None    # DP(z), the forward path's (see above)
    jacobians: int = 0           # full forward-difference Jacobians computed
    newton_strides: int = 0      # map evaluations until Newton converged
    strides_simulated: int = 0   # map evaluations, the multipliers' included
    seconds_simulated: float = 0.0   # all of it: start transient, Newton, Jacobians [s]
    seconds_start: float = 0.0   # the part spent on the start transient [s]
    residuals: List[float] = dataclasses.field(default_factory=list)  # per iteration
    config: Optional[LoopConfig] = None
    layout: Optional[SectionLayout] = None
    rtol: Optional[float] = None
    interpolation: str = 'cubic'     # how the map joins the delay-line samples
    method: str = 'forward'      # the Jacobian strategy that found it
    start: str = ''              # where Newton started
    wall_seconds: float = 0.0

    @property
    def stride(self):
        """The StrideMetrics of the stride from z (T, S, W, E_exp, eta, E_m, ...)."""
        return self.map_stride.metrics

    @property
    def stable(self) -> Optional[bool]:
        """``coupled_jacobian.stable`` of the multipliers; None without them."""
        return None if self.multipliers is None else stable(self.multipliers)

    @property
    def abs_multipliers(self) -> np.ndarray:
        return np.abs(self.multipliers)

    @property
    def mu_max(self) -> Optional[float]:
        return None if self.multipliers is None else float(np.max(np.abs(self.multipliers)))

    @property
    def error_bound(self) -> float:
        """About how far z is from the exact fixed point, in block scales: the residual
        divided by the distance of the largest multiplier from 1 (a slow mode amplifies
        the residual)."""
        return self.residual / max(abs(1.0 - self.multipliers[0]), 1e-12)

    def summary(self) -> dict:
        """The numbers as plain Python values (for JSON)."""
        d = {k: getattr(self.stride, k) for k in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta',
                                                   'E_m', 'T1', 'S1')}
        d.update(multipliers=[float(a) for a in self.abs_multipliers],
                 multipliers_complex=[[float(m.real), float(m.imag)]
                                      for m in self.multipliers],
                 stable=self.stable, residual=self.residual, error_bound=self.error_bound,
                 newton_iterations=self.newton_iterations, jacobians=self.jacobians,
                 residuals=list(self.residuals),
                 seconds_simulated=self.seconds_simulated,
                 seconds_start=self.seconds_start,
                 strides_simulated=self.strides_simulated,
                 history_spacing=self.layout.spacing, delay_samples=self.layout.n_delay,
                 history_interpolation=self.interpolation,
                 rtol=self.rtol, start=self.start,
                 fixed_point=dict(zip(self.layout.names(), map(float, self.z))))
        return d


def _stride_value(key):
    return property(lambda self: getattr(self.stride, key),
                    doc='%s of the stride at the fixed point (see StrideMetrics)' % key)


for _key in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m', 'T1', 'S1'):
    setattr(FixedPoint, _key, _stride_value(_key))


# -- the two ways of getting a step ------------------------------------------------------

class _ForwardSteps:
    """Steps from a full forward-difference DP (in the units of z), Broyden-updated
    between fresh ones (see the module docstring)."""

    max_iter = 12

    def __init__(self, smap, scales: str, rel_step: float, DP0=None):
        self.smap, self.scale_mode, self.rel_step = smap, scales, rel_step
        self.DP0 = DP0
        self.sc0 = self.sc = self.jac = self.eye = None
        self.fresh, self.jacobians = False, 0

    def scales(self, z) -> np.ndarray:
        return self.smap.layout.scales(z) if self.scale_mode == 'iterate' else self.sc0

    def residual(self, z, fz) -> float:
        return scaled_residual(z, fz, self.scales(z))

    def trial(self, z, dz) -> np.ndarray:
        return z + dz

    def _refresh(self, z, base) -> None:
        self.jac = map_jacobian(self.smap, z, base, self.scales(z), self.rel_step)
        self.fresh, self.jacobians = True, self.jacobians + 1

    def start(self, z):
        self.sc0 = self.smap.layout.scales(z)
        self.eye = np.eye(len(z))
        try:
            base = self.smap.stride(z)
            if self.DP0 is None:
                self._refresh(z, base)
            else:               # a nearby map's or z's: Broyden and refreshes go on from it
                self.jac = np.array(self.DP0, float)
        except GaitError as e:
            raise FixedPointError('the start of Newton does not walk: %s' % e) from None
        return base

    def no_convergence(self, res, it, tol) -> str:
        return ('Newton did not converge: residual %.2e after %d iterations (tolerance '
                '%.1e)' % (res, it, tol))

    def step(self, z, base, max_step: float) -> np.ndarray:
        self.sc = sc = self.scales(z)
        try:
            dz = np.linalg.solve(self.jac - self.eye, z - base.z_end)
        except np.linalg.LinAlgError:
            raise FixedPointError('DP - I is singular (a multiplier at 1: a fold or the '
                                  'edge of the gait)') from None
        big = float(np.max(np.abs(dz) / sc))
        if big > max_step:
            dz *= max_step / big
        return dz

    def stalled(self, z, base, res, it) -> None:
        """No step lowered the residual: a fresh Jacobian, or FixedPointError when the
        one used was fresh."""
        if self.fresh:
            raise FixedPointError(
                'Newton stalled: no step lowers the residual %.2e (iteration %d)%s'
                % (res, it, '; that is the map\'s noise floor at rtol %g: loosen tol '
                   'or tighten rtol' % self.smap.integ.rtol if res < 1e-7 else ''))
        self._refresh(z, base)

    def accept(self, dz, base, new) -> None:
        """Broyden: make the Jacobian map this step onto the change of P it produced."""
        u = dz / self.sc
        self.jac += np.outer(new.z_end - base.z_end - self.jac @ dz, u / self.sc) / float(u @ u)
        self.fresh = False

    def accepted(self, z, base, slow: bool) -> None:
        if slow:
            self._refresh(z, base)

    def finish(self, fp: FixedPoint, multipliers: bool, m: int) -> None:
        """The multipliers from a DP computed at the fixed point (the last Newton one
        when it was), and the result's Jacobians."""
        if multipliers:
            if not self.fresh:
                self._refresh(fp.z, fp.map_stride)
            fp.multipliers = multipliers_of(self.jac)
            fp.jacobian = self.jac
        sc = fp.scales
        fp.A = (self.jac * sc[None, :]) / sc[:, None]
        fp.jacobians = self.jacobians


class _KrylovSteps:
    """Steps by GMRES on directional derivatives, preconditioned by the carried scaled
    Jacobian A (see the module docstring and :func:`gmres_step`)."""

    max_iter = 14

    def __init__(self, smap, A0):
        self.smap, self.A0 = smap, A0
        self.sc = self.A = None
        self.inner, self.rel, self.n = MAX_INNER, 1.0, 0

    def scales(self, z) -> np.ndarray:
        return self.sc                      # z0's, throughout

    def residual(self, z, fz) -> float:
        return scaled_residual(z, fz, self.sc)

    def trial(self, z, du) -> np.ndarray:
        return z + self.sc * du

    def start(self, z):
        self.n = n = len(z)
        try:
            base = self.smap.stride(z)
        except GaitError as e:
            raise FixedPointError('the start does not walk: %s' % e) from None
        self.sc = self.smap.layout.scales(z)
        A0 = self.A0
        self.A = np.zeros((n, n)) if A0 is None or A0.shape != (n, n) else np.array(A0, float)
        return base

    def no_convergence(self, res, it, tol) -> str:
        return 'Newton did not converge: residual %.2e after %d iterations' % (res, it)

    def step(self, z, base, max_step: float) -> np.ndarray:
        r = (base.z_end - z) / self.sc
        try:
            du, V, JV, self.rel = gmres_step(self.smap, z, base, self.sc, self.A, r,
                                             max_inner=self.inner)
        except np.linalg.LinAlgError:
            raise FixedPointError('A - I is singular (a multiplier at 1: a fold)') from None
        self.A = _multi_secant(self.A, V, JV)
        big = float(np.max(np.abs(du)))
        if big > max_step:
            du *= max_step / big
        return du

    def stalled(self, z, base, res, it) -> None:
        """No step lowered the residual: a longer inner solve when the last one was cut
        short, else FixedPointError."""
        if self.inner < self.n and self.rel > ETA:
            self.inner = min(self.n, 2 * self.inner)
            return
        raise FixedPointError('Newton stalled at residual %.2e (iteration %d; inner '
                              'residual %.1e)' % (res, it, self.rel))

    def accept(self, du, base, new) -> None:
        y = (new.z_end - base.z_end) / self.sc
        self.A += np.outer(y - self.A @ du, du) / float(du @ du)

    def accepted(self, z, base, slow: bool) -> None:
        pass                                # GMRES sees the true J: no refresh needed

    def finish(self, fp: FixedPoint, multipliers: bool, m: int) -> None:
        fp.A = self.A
        if multipliers:
            floquet(self.smap, fp, m)


# -- the solver -------------------------------------------------------------------------

def closed_loop_newton(smap, z0, jacobian: str = 'forward', tol: float = NEWTON_TOL,
                       max_iter: Optional[int] = None, max_step: float = 0.2,
                       scales: Optional[str] = None, rel_step: float = REL_STEP,
                       A0=None, multipliers: bool = True, m: int = KRYLOV,
                       seconds_start: float = 0.0, start: str = '', DP0=None) -> FixedPoint:
    """Newton's method on P(z) - z = 0 from z0 (see the module docstring).

    :param smap: the map: a ``CoupledStrideMap``, or any object with ``stride(z)``
        (returning ``.z_end``, and ``.metrics`` for the result's T, S, ...),
        ``strides`` and ``layout.scales(z)``.
    :param jacobian: ``'forward'`` (full forward-difference Jacobians) or ``'krylov'``
        (GMRES steps preconditioned by the carried ``A0``).
    :param max_iter: Newton iterations (None: 12 forward, 14 Krylov).
    :param scales: ``'iterate'`` or ``'start'`` (None: the strategy's, 'iterate' forward,
        'start' Krylov, which allows no other).
    :param rel_step: the forward path's perturbation, in block scales.
    :param A0: the Krylov path's preconditioner, a scaled Jacobian D^-1 DP D in the block
        scales of z0 (e.g. a previous point's ``FixedPoint.A``); None or a wrong shape:
        zeros (plain GMRES).
    :param multipliers: compute the Floquet multipliers at the fixed point.
    :param m: Arnoldi directions, for Krylov-path maps beyond ``FULL_MAX`` coordinates.
    :param seconds_start, start: recorded in the result (what the start cost, and what
        it was).
    :param DP0: the forward path's start Jacobian, DP in the units of z (e.g. the
        ``FixedPoint.jacobian`` of a nearby map, as ``coupled_fixed_point`` passes on from
        one pass on the exact history to the next); None: a forward-difference one at z0.
    Raises FixedPointError when there is none (the start falls or stalls, Newton stalls
    or does not converge); GaitError when a forward Jacobian or the multipliers' strides
    fall.
    """
    t_wall = time.perf_counter()
    sec0, str0 = map_seconds(smap), smap.strides
    steps = _strategy(smap, jacobian, scales, rel_step, A0, DP0)
    max_iter = steps.max_iter if max_iter is None else max_iter
    z = np.asarray(z0, float).copy()
    base = steps.start(z)
    res = steps.residual(z, base.z_end)
    history = [res]
    it = 0
    while res >= tol:
        if it >= max_iter:
            raise FixedPointError(steps.no_convergence(res, it, tol))
        it += 1
        d, zt, new, res_new = _line_search(smap, steps, z, steps.step(z, base, max_step),
                                           res)
        if not res_new < res:
            steps.stalled(z, base, res, it)
            continue
        steps.accept(d, base, new)
        slow = res_new > 0.5 * res
        z, base, res = zt, new, res_new
        history.append(res)
        steps.accepted(z, base, res >= tol and slow)
    fp = FixedPoint(z, base, steps.scales(z), res, it, newton_strides=smap.strides - str0,
                    residuals=history, method=jacobian, start=start,
                    **_map_description(smap))
    steps.finish(fp, multipliers, m)
    fp.strides_simulated = smap.strides - str0
    fp.seconds_start = seconds_start
    fp.seconds_simulated = seconds_start + map_seconds(smap) - sec0
    fp.wall_seconds = time.perf_counter() - t_wall
    return fp


def _strategy(smap, jacobian, scales, rel_step, A0, DP0=None):
    if jacobian == 'forward':
        if scales not in (None, 'iterate', 'start'):
            raise ValueError("scales = %r; allowed: 'iterate', 'start'" % (scales,))
        return _ForwardSteps(smap, scales or 'iterate', rel_step, DP0)
    if DP0 is not None:
        raise ValueError('DP0 is the forward path\'s start Jacobian; the Krylov path '
                         'starts from A0')
    if jacobian == 'krylov':
        if scales not in (None, 'start'):
            raise ValueError("scales = %r: the Krylov steps allow only 'start' (their "
                             "directions and carried Jacobian are in z0's block scales)"
                             % (scales,))
        return _KrylovSteps(smap, A0)
    raise ValueError('jacobian = %r; allowed: %s' % (jacobian, ', '.join(map(repr, JACOBIANS))))


def _line_search(smap, steps, z, d, res):
    """(step, z + step, its stride, its residual): the step halved until its stride lowers
    the residual below ``res`` (at most 5 halvings; a stride that falls counts as no
    lower). The residual is not below ``res`` when none did."""
    new, zt, res_new = None, None, math.inf
    for _ in range(6):
        zt = steps.trial(z, d)
        try:
            new = smap.stride(zt)
            res_new = steps.residual(zt, new.z_end)
        except GaitError:
            res_new = math.inf
        if res_new < res:
            break
        d = d * 0.5
    return d, zt, new, res_new


def _map_description(smap) -> dict:
    """The FixedPoint fields that describe the map (None for a stand-in map)."""
    integ = getattr(smap, 'integ', None)
    return dict(config=getattr(smap, 'cfg', None), layout=getattr(smap, 'layout', None),
                rtol=getattr(integ, 'rtol', None),
                interpolation=getattr(smap, 'interpolation', 'cubic'))


# -- the Krylov step ----------------------------------------------------------------------

def _direction(smap, z, base, sc, d):
    """J d of the scaled map at z (``coupled_jacobian.directional_derivative``), a
    stride that falls being a FixedPointError."""
    try:
        return directional_derivative(smap, z, base, sc, d, ARNOLDI_STEP)
    except GaitError as e:
        raise FixedPointError('a perturbed stride does not walk: %s' % e) from None


def gmres_step(smap, z, base, sc, A, r, eta: float = ETA, max_inner: int = MAX_INNER):
    """The Newton step du with (J - I) du = -r to relative accuracy ``eta``: GMRES on the
    directional derivatives of the scaled map (one stride each), right-preconditioned by
    the carried Jacobian, (A - I)^-1.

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
