"""The Gait Sensitivity Norm (Hobbelen and Wisse 2007) of a gait (pure: numpy, scipy).

The input is the floor-height difference e of each footfall (``core.disturbance``: footfall
c lands e_c above footfall c - 1), i.i.d. with variance sigma^2; the gait indicators are
per step (heel strike to heel strike, ``core.steps``): the **step time**, the **stride
length** (the distance along the ground from the striking foot's previous strike to this
one: the two steps before the strike) and the **speed** (that stride length over its
time, the two steps' durations). The GSN of an indicator is its standard deviation over
sigma in the limit sigma -> 0, the H2 norm of the linearised gait's response.

The lifted system. The stride map (upward section crossing to the next, both footfalls
inside: the right foot's level is assigned at the start, the left foot's at the downward
crossing) is linearised at the gait. A step runs across the stride boundary (the left
foot strikes in stride k - 1, the right one in stride k), so the state q of stride k holds
the map's coordinates x (for the passive walker its slow coordinates theta, omega_r,
omega_l; for the closed loop also both CPGs and the delay line) and what is left of the
previous stride after its strikes: a_r = T - t_r, a_l = T - t_l [s] and b_r = S - x_r,
b_l = S - x_l [m] (t_j, x_j leg j's strike time and foot position from the stride's
start, T the stride's duration, S the hip's advance). Inputs w = (e_1, e_2), the two
footfalls' differences; outputs y the three indicators at the right and at the left strike:

    q_{k+1} = A q_k + B w_k,       y_k = C q_k + D w_k,

    step time:      t_r + a_l,  t_l - t_r
    stride length:  x_r + b_r,  x_l + b_l
    speed:          (x_r + b_r) / (t_r + a_r),  (x_l + b_l) / (t_l + a_l)

(linearised: dv = (dL - v0 dtau) / tau0). The derivatives of x', t_j, x_j, T and S with
respect to x and w are central differences of the disturbed stride map (one pair of
strides per coordinate); the leftover coordinates enter linearly. With w white of
covariance sigma^2 I the stationary covariance of q is sigma^2 P, P the solution of the
discrete Lyapunov equation

    P = A P A^T + B B^T,

and the indicator's variance averaged over the two steps of a stride is sigma^2 trace(C P
C^T + D D^T) / 2, so

    GSN = sqrt( trace(C P C^T + D D^T) / 2 )     [indicator unit per metre].

It exists when every eigenvalue of A is inside the unit circle (the gait is stable).
"""

import dataclasses
from typing import Callable, Dict, Optional

import numpy as np

#: the indicators, in the order of the output rows (two rows each: right, left strike)
INDICATORS = ('step_time', 'stride_length', 'speed')
#: their units per metre of floor-height difference
UNITS = {'step_time': 's/m', 'stride_length': 'm/m', 'speed': '(m/s)/m'}


@dataclasses.dataclass
class Outcome:
    """What one stride of a disturbed stride map gives the GSN: the map's coordinates at
    its end, both strikes (time from the stride's start [s], foot position from the hip's
    start [m]), the stride's duration T and the hip's advance S."""

    x: np.ndarray
    t_r: float
    t_l: float
    x_r: float
    x_l: float
    T: float
    S: float

    def vector(self) -> np.ndarray:
        return np.concatenate([self.x, [self.t_r, self.t_l, self.x_r, self.x_l, self.T,
                                        self.S]])


@dataclasses.dataclass
class LiftedSystem:
    """The linearised gait over one stride (see the module docstring)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray          # (6, n + 4): rows INDICATORS x (right, left)
    D: np.ndarray          # (6, 2)
    nominal: np.ndarray    # the six outputs on the gait
    base: Outcome          # the stride from the gait

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))


def linearise(sim: Callable, x0, x_steps, e_step: float):
    """(base Outcome, J) with J the central differences of Outcome.vector() with respect
    to x (steps ``x_steps``, one per coordinate) and the two footfalls' differences
    (step ``e_step``): columns x..., e_1, e_2. ``sim(x, e1, e2)`` -> Outcome."""
    x0 = np.asarray(x0, float)
    n = len(x0)
    base = sim(x0, 0.0, 0.0)
    J = np.empty((n + 6, n + 2))
    for i in range(n + 2):
        h = x_steps[i] if i < n else e_step
        out = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            e = [0.0, 0.0]
            if i < n:
                x[i] += sign * h
            else:
                e[i - n] = sign * h
            out.append(sim(x, e[0], e[1]).vector())
        J[:, i] = (out[0] - out[1]) / (2.0 * h)
    return base, J


def lifted_system(base: Outcome, J) -> LiftedSystem:
    """A, B, C, D of the lifted system from the stride's derivatives J (:func:`linearise`)."""
    n = len(base.x)
    Jx, Je = J[:, :n], J[:, n:]
    TR, TL, XR, XL, TT, SS = range(n, n + 6)
    m = n + 4
    A = np.zeros((m, m))
    B = np.zeros((m, 2))
    A[:n, :n] = Jx[:n]
    B[:n] = Je[:n]
    for k, (end, strike) in enumerate(((TT, TR), (TT, TL), (SS, XR), (SS, XL))):
        A[n + k, :n] = Jx[end] - Jx[strike]            # a_r, a_l, b_r, b_l
        B[n + k] = Je[end] - Je[strike]
    a_r, a_l, b_r, b_l = range(n, n + 4)

    def row(terms):
        """(C row, D row) of a sum of outcome rows (sign, row) and leftovers (sign, col)."""
        c, d = np.zeros(m), np.zeros(2)
        for sign, r, lo in terms:
            if r is not None:
                c[:n] += sign * Jx[r]
                d += sign * Je[r]
            if lo is not None:
                c[lo] += sign
        return c, d

    v = base.vector()
    lo0 = {a_r: base.T - base.t_r, a_l: base.T - base.t_l, b_r: base.S - base.x_r,
           b_l: base.S - base.x_l}

    def value(terms):
        return sum(s * (v[r] if r is not None else 0.0) + s * (lo0[lo] if lo is not None
                                                                else 0.0)
                   for s, r, lo in terms)

    step = ([(1, TR, None), (1, None, a_l)], [(1, TL, None), (-1, TR, None)])
    length = ([(1, XR, None), (1, None, b_r)], [(1, XL, None), (1, None, b_l)])
    time = ([(1, TR, None), (1, None, a_r)], [(1, TL, None), (1, None, a_l)])
    rows = [row(t) for t in step] + [row(t) for t in length]
    nominal = [value(t) for t in step] + [value(t) for t in length]
    for j in range(2):
        (cl, dl), (ct, dt) = rows[2 + j], row(time[j])
        L0, tau0 = value(length[j]), value(time[j])
        v0 = L0 / tau0
        rows.append(((cl - v0 * ct) / tau0, (dl - v0 * dt) / tau0))
        nominal.append(v0)
    C = np.array([r[0] for r in rows])
    D = np.array([r[1] for r in rows])
    return LiftedSystem(A, B, C, D, np.array(nominal), base)


def gait_sensitivity(sys: LiftedSystem) -> Optional[Dict[str, float]]:
    """The GSN of each indicator (``INDICATORS``), or None when A is not stable."""
    from scipy.linalg import solve_discrete_lyapunov
    if not sys.spectral_radius < 1.0:
        return None
    P = solve_discrete_lyapunov(sys.A, sys.B @ sys.B.T)
    cov = sys.C @ P @ sys.C.T + sys.D @ sys.D.T
    return {name: float(np.sqrt(0.5 * (cov[2 * i, 2 * i] + cov[2 * i + 1, 2 * i + 1])))
            for i, name in enumerate(INDICATORS)}


def linear_response(sys: LiftedSystem, e) -> np.ndarray:
    """The outputs' deviations (strides, 6) of the lifted system started on the gait
    (q = 0) for the footfalls' differences e (2 per stride: e_1, e_2 of stride 0, ...)."""
    w = np.asarray(e, float).reshape(-1, 2)
    q = np.zeros(sys.A.shape[0])
    out = np.empty((len(w), sys.C.shape[0]))
    for k, wk in enumerate(w):
        out[k] = sys.C @ q + sys.D @ wk
        q = sys.A @ q + sys.B @ wk
    return out
