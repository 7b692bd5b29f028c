"""The closed loop's stride map linearised (pure): forward-difference Jacobians and
directional derivatives, Arnoldi, the Floquet multipliers and what stable means.

Every perturbation is measured in block scales (``SectionLayout.scales``: one scale per
walker coordinate, one for the CPG neuron states, the CPG integrals, the delayed angles and
the delayed rates), so a step of 1e-5 means the same for an angle, a rate and a neuron
state. The map (``coupled_stride_map.CoupledStrideMap``) is smooth to about 5e-10 of those
scales at its rtol of 1e-10, far below the perturbations used here.

:func:`map_jacobian` perturbs one coordinate per stride (n strides for n coordinates) and
returns the same differences in one of two normalisations:

* ``scaled=False``: DP(z) itself, column i divided by the perturbation of z_i. The
  command's Newton (``coupled_newton``, ``jacobian='forward'``) steps in the units of z
  and takes its multipliers from this one.
* ``scaled=True``: A = D^-1 DP D (D the diagonal of the block scales), row j divided by
  the perturbation of z_j. The figures' Newton (``jacobian='krylov'``) works in block-
  scaled coordinates, so the Jacobian it carries from one point of a chain to the next
  and preconditions with is this one.

The Floquet multipliers are the eigenvalues of such a Jacobian at the fixed point, largest
|mu| first (:func:`multipliers_of`; A and DP are similar, so they are the same numbers up to
rounding). :func:`floquet` computes them for a fixed point from the full scaled Jacobian,
or for maps beyond ``FULL_MAX`` coordinates from the Ritz values of :func:`arnoldi`. Why
not Arnoldi always: on the low-K_h gaits its Ritz values are not the Jacobian's. Measured at
the speed-matched K_h = 0, g_p = 2.085 gait: the full Jacobian's largest |mu| is 0.692, and
a perturbation along its eigenvector shrinks by 0.692 per stride for ten strides, while 20
Arnoldi steps gave 2.59, 0.98, 1.27, 4.97, 0.86, 2.27, 0.84, 0.76 for perturbations of 1e-7
to 1e-4 and two random starts. Arnoldi itself is not at fault: on the full Jacobian with
exact products 20 steps give its eigenvalues to all digits from any start. But that
Jacobian is far from normal (||J||_2 = 24.9 against |mu|max 0.69), so the error of the
directional forward differences (the map's noise over a perturbation of 1e-6) is amplified
into the Ritz values, and a spurious |mu| > 1 would call a stable gait unstable. At the
paper's default the Ritz values do equal the full Jacobian's to about 2e-5 (tested in
tests/test_figures.py): the scaled Jacobian there has only about a dozen multipliers above
1e-5, the rest being the delay line and the stiff neuron states, forgotten within a stride.

A fixed point is stable when every multiplier is inside the unit circle (:func:`stable`),
the one definition the closed loop's results use.
"""

import numpy as np

#: Perturbation of the coordinate-by-coordinate forward differences, in block scales.
REL_STEP = 1e-5
#: Perturbation of the directional derivatives (all coordinates at once: smaller, since
#: the contact makes the map rough in mixed directions; 1e-5 moves |mu|max by 2e-4).
ARNOLDI_STEP = 1e-6
#: Krylov dimension of the Arnoldi multipliers (directional derivatives = strides).
KRYLOV = 20
#: The largest map whose multipliers come from the full Jacobian (one stride per
#: coordinate: 56 at the paper's tau_c = 50 ms, 256 at 0.3 s); beyond, from Arnoldi.
FULL_MAX = 300


def scaled_residual(z, fz, sc) -> float:
    """max |P(z) - z| in the block scales ``sc``: the residual Newton drives below tol."""
    return float(np.max(np.abs(fz - z) / sc))


def map_seconds(smap) -> float:
    """The seconds ``smap`` has simulated so far (0 for a stand-in map that does not
    count them, such as the tests' linear maps)."""
    return getattr(smap, 'seconds', 0.0)


def difference_columns(smap, z, f0, steps) -> np.ndarray:
    """P(z + steps[i] e_i) - f0 as column i, for every coordinate i (one stride each),
    f0 = P(z). Raises the map's GaitError when a perturbed stride falls or stalls."""
    n = len(z)
    diff = np.empty((n, n))
    for i in range(n):
        zp = z.copy()
        zp[i] += steps[i]
        diff[:, i] = smap.stride(zp).z_end - f0
    return diff


def map_jacobian(smap, z, base, sc, rel_step: float = REL_STEP,
                 scaled: bool = False) -> np.ndarray:
    """The forward-difference Jacobian of the map at z, each coordinate perturbed by
    ``rel_step`` times its block scale ``sc`` (n strides). ``base``: the stride from z.

    ``scaled=False``: DP(z) (column i divided by its perturbation); ``scaled=True``:
    D^-1 DP D with D = diag(sc) (row j divided by the perturbation of z_j): column i is
    the change of P in block scales per block scale of z_i.
    """
    steps = rel_step * sc
    diff = difference_columns(smap, z, base.z_end, steps)
    if scaled:
        return diff / steps[:, None]
    return diff / steps[None, :]


def directional_derivative(smap, z, base, sc, d, step: float = ARNOLDI_STEP) -> np.ndarray:
    """A d of the scaled map at z (A = D^-1 DP D): the forward difference along d, its
    largest component perturbed by ``step`` block scales (one stride). Raises the map's
    GaitError when the perturbed stride falls or stalls."""
    s = step / float(np.max(np.abs(d)))
    return (smap.stride(z + s * sc * d).z_end - base.z_end) / (s * sc)


def multipliers_of(jac) -> np.ndarray:
    """The eigenvalues of a Jacobian (or of a Hessenberg matrix of Ritz values), largest
    |mu| first (ties kept in LAPACK's order)."""
    mu = np.linalg.eigvals(jac)
    return mu[np.argsort(-np.abs(mu), kind='stable')]


def stable(multipliers) -> bool:
    """Whether a fixed point with these Floquet multipliers is stable: all of them
    strictly inside the unit circle."""
    return bool(np.max(np.abs(multipliers)) < 1.0)


def arnoldi(smap, z, base, sc, m: int = KRYLOV, seed: int = 1):
    """(Ritz values largest |mu| first, Q (n, k), A Q (n, k)) of the scaled Jacobian A at
    z from k <= m directional derivatives (one stride each), from a random start."""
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
        w = directional_derivative(smap, z, base, sc, Q[:, j])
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
    mu = multipliers_of(H[:k, :k])
    return mu, Q[:, :k], AQ[:, :k]


def secant_update(A, Q, AQ) -> np.ndarray:
    """A corrected so that it maps the orthonormal directions Q onto AQ."""
    return A + (AQ - A @ Q) @ Q.T


def floquet(smap, fp, m: int = KRYLOV, full_max: int = FULL_MAX):
    """The multipliers of the fixed point ``fp`` (a ``coupled_newton.FixedPoint``, in
    place): the eigenvalues of the full scaled forward-difference Jacobian at fp.z (one
    stride per coordinate, which also becomes fp.A) for maps of up to ``full_max``
    coordinates, else the Ritz values of ``m`` Arnoldi steps (fp.A secant-corrected on
    their directions). Why not Arnoldi always: see the module docstring.

    fp.strides_simulated becomes Newton's strides plus these; fp.seconds_simulated grows
    by what these simulated."""
    z, base, sc = fp.z, fp.map_stride, fp.scales
    s0, sec0 = smap.strides, map_seconds(smap)
    if len(z) <= full_max:
        A = map_jacobian(smap, z, base, sc, REL_STEP, scaled=True)
        mu = multipliers_of(A)
        fp.A = A
        fp.jacobians += 1
    else:
        mu, Q, AQ = arnoldi(smap, z, base, sc, m)
        fp.A = secant_update(fp.A, Q, AQ)
    fp.multipliers = mu
    fp.strides_simulated = fp.newton_strides + smap.strides - s0
    fp.seconds_simulated += map_seconds(smap) - sec0
    return fp
