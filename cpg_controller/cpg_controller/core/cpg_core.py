"""The Matsuoka half-centre CPG of Appendix C as pure functions, and its sampled step.

No ROS, no numpy in the hot path: the CPG node and the offline closed loop call exactly
the same :class:`CpgStepper.step`, so the node graph and the offline model agree number
for number. :func:`rates` is also compiled by numba (unchanged source) into the
continuous-coupling model of ``walker_sim`` (``register_jitable``: called from Python they
stay plain Python functions).

State x = [u_F, v_F, u_E, v_E, phi]: flexor and extensor membrane and adaptation states
(dimensionless) and the leaky integral phi of the leg angle [rad s].

The delay of the integral. Eq. C.5 integrates the current angle and Eqs. C.1/C.3 feed back
phi(t - tau_c). The integrator is linear and time invariant, so integrating the *delayed*
angle and feeding back phi(t) is the same signal (the paper's text says this too: the CPG
"integrates the delayed leg angle"). We use that form, because a CPG that only receives
delayed samples can compute it: the state holds phi_ours(t) = phi_paper(t - tau_c).

Sign convention. Eq. C.8 gives M = k_eE y_E - k_eF y_F, extensor positive. Extension at
the hip turns the leg backwards, so the generalized force on theta_j (positive forward)
is -M: see :data:`HIP_MOMENT_SIGN` and the README's section on the sign of M_j.
"""

import math

from cpg_controller.core.cpg_params import CpgParams

# numba compiles the scalar functions marked @_jitable into the offline loops' kernels,
# unchanged; this module does not import numba (core.jitable)
from cpg_controller.core.jitable import jitable as _jitable

U_F, V_F, U_E, V_E, PHI = range(5)
N_CPG = 5
STATE_NAMES = ('u_F', 'v_F', 'u_E', 'v_E', 'phi')

#: The generalized force on theta_j produced by a CPG moment M_j (Eq. C.8) is
#: HIP_MOMENT_SIGN * M_j. -1: the extensor (M > 0) pushes the leg backwards. The literal
#: reading of Eq. B.6 (+1) makes the muscles brake the legs; see the README.
HIP_MOMENT_SIGN = -1.0

# Order of the numbers in a parameter tuple (see :func:`param_tuple`); the P_* indices
# below are derived from it, so a kernel reading prm[P_U0] cannot drift from the tuple.
PARAM_NAMES = ('tau_r', 'tau_a', 'tau_i', 'beta', 'w', 'k_ee', 'k_ef', 'u0', 'g_p', 'g_d',
               'g_i')
N_PARAM = len(PARAM_NAMES)
_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}
P_TAU_R, P_TAU_A, P_TAU_I, P_BETA, P_W = (_INDEX[n] for n in ('tau_r', 'tau_a', 'tau_i',
                                                                'beta', 'w'))
P_K_EE, P_K_EF, P_U0, P_G_P, P_G_D, P_G_I = (_INDEX[n] for n in ('k_ee', 'k_ef', 'u0', 'g_p',
                                                                   'g_d', 'g_i'))
# the CpgParams attribute behind each entry (g_d and g_i resolved: NaN follows g_p)
_SOURCE = {'g_d': 'g_d_effective', 'g_i': 'g_i_effective'}


def param_tuple(p: CpgParams) -> tuple:
    """The numbers :func:`rates` and :func:`moment` need, in PARAM_NAMES order, with g_d
    and g_i resolved."""
    return tuple(float(getattr(p, _SOURCE.get(n, n))) for n in PARAM_NAMES)


@_jitable
def rates(uf, vf, ue, ve, phi, theta_d, omega_d, tau_r, tau_a, tau_i, beta, w, u0, g_p,
          g_d, g_i):
    """dx/dt of Eqs. C.1 to C.5 for the delayed leg angle theta_d [rad] and angular
    velocity omega_d [rad/s] (both at t - tau_c); phi integrates theta_d (see above).

    Scalars in, a 5-tuple out: plain Python arithmetic that numba also compiles.
    """
    yf = uf if uf > 0.0 else 0.0                 # Eq. C.6
    ye = ue if ue > 0.0 else 0.0                 # Eq. C.7
    fb = g_p * theta_d + g_d * omega_d + g_i * phi
    return ((u0 - uf - beta * vf - w * ye - fb) / tau_r,     # C.1
            (yf - vf) / tau_a,                               # C.2
            (u0 - ue - beta * ve - w * yf + fb) / tau_r,     # C.3
            (ye - ve) / tau_a,                               # C.4
            theta_d - phi / tau_i)                           # C.5 (delayed form)


@_jitable
def moment(uf, ue, k_ee, k_ef):
    """M = k_eE y_E - k_eF y_F [N m], Eq. C.8 (extensor positive, as the paper writes it)."""
    return k_ee * (ue if ue > 0.0 else 0.0) - k_ef * (uf if uf > 0.0 else 0.0)


def outputs(x):
    """(y_F, y_E) = (max(0, u_F), max(0, u_E)), Eqs. C.6 and C.7."""
    return max(0.0, x[U_F]), max(0.0, x[U_E])


def hip_moment(x, p: CpgParams) -> float:
    """M of Eq. C.8 for state x [N m]."""
    return moment(x[U_F], x[U_E], p.k_ee, p.k_ef)


def feedback(x, theta_d, omega_d, p: CpgParams) -> float:
    """Afferent input g_p theta_d + g_d omega_d + g_i phi [-] of state x."""
    return p.g_p * theta_d + p.g_d_effective * omega_d + p.g_i_effective * x[PHI]


@_jitable
def rk4_advance(uf, vf, ue, ve, phi, th0, om0, th1, om1, dt, tau_r, tau_a, tau_i, beta, w,
                u0, g_p, g_d, g_i):
    """Advance the state by dt with the delayed input varying linearly from (th0, om0) to
    (th1, om1) over the step: one classical Runge-Kutta step. Scalars in, a 5-tuple out
    (plain arithmetic: numba compiles this same source for the offline sampled loop)."""
    thm = 0.5 * (th0 + th1)
    omm = 0.5 * (om0 + om1)
    hd = 0.5 * dt
    a0, a1, a2, a3, a4 = rates(uf, vf, ue, ve, phi, th0, om0, tau_r, tau_a, tau_i, beta, w,
                               u0, g_p, g_d, g_i)
    b0, b1, b2, b3, b4 = rates(uf + hd * a0, vf + hd * a1, ue + hd * a2, ve + hd * a3,
                               phi + hd * a4, thm, omm, tau_r, tau_a, tau_i, beta, w, u0, g_p,
                               g_d, g_i)
    c0, c1, c2, c3, c4 = rates(uf + hd * b0, vf + hd * b1, ue + hd * b2, ve + hd * b3,
                               phi + hd * b4, thm, omm, tau_r, tau_a, tau_i, beta, w, u0, g_p,
                               g_d, g_i)
    d0, d1, d2, d3, d4 = rates(uf + dt * c0, vf + dt * c1, ue + dt * c2, ve + dt * c3,
                               phi + dt * c4, th1, om1, tau_r, tau_a, tau_i, beta, w, u0, g_p,
                               g_d, g_i)
    s6 = dt / 6.0
    return (uf + s6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
            vf + s6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            ue + s6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
            ve + s6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            phi + s6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4))


def advance_prm(x, th0, om0, th1, om1, dt, prm):
    """:func:`rk4_advance` for a state sequence x and a :func:`param_tuple`."""
    return rk4_advance(x[U_F], x[V_F], x[U_E], x[V_E], x[PHI], th0, om0, th1, om1, dt,
                       prm[P_TAU_R], prm[P_TAU_A], prm[P_TAU_I], prm[P_BETA], prm[P_W],
                       prm[P_U0], prm[P_G_P], prm[P_G_D], prm[P_G_I])


def delay_samples(tau_c: float, control_period: float) -> int:
    """N = tau_c / h as an exact whole number of control periods, or ValueError."""
    if not (control_period > 0.0 and math.isfinite(control_period)):
        raise ValueError('control_period = %r must be a positive number of seconds'
                         % (control_period,))
    if not (tau_c >= 0.0 and math.isfinite(tau_c)):
        raise ValueError('tau_c = %r must be >= 0 s' % (tau_c,))
    n = round(tau_c / control_period)
    if abs(n * control_period - tau_c) > 1e-9 * max(tau_c, control_period):
        raise ValueError('tau_c = %g s is not a whole number of control periods h = %g s '
                         '(tau_c / h = %.6g); allowed: tau_c = N h with N = 0, 1, 2, ...'
                         % (tau_c, control_period, tau_c / control_period))
    return int(n)


class CpgStepper:
    """One leg's CPG at the control period h, with the feedback delay N = tau_c / h.

    The computation the CPG node performs (README: "Timing"). Time is the integer period
    index j, t_j = j h. The state x_j is the CPG at t_j and the command for the period
    [t_j, t_{j+1}) is M(x_j) (zero-order hold). Going from x_j to x_{j+1} needs the delayed
    input over [t_j, t_{j+1}], i.e. the leg samples j - N and j + 1 - N, joined linearly.
    Hence the sample of period k yields the command of period k + N; the N commands before
    the first sample (periods 0 .. N-1) follow from the defined history: the leg at
    ``history`` = (theta, omega) for all t < 0, which also stands in for sample -1.
    With a ``reflex`` that is on (``core.reflex``) the command is M(x_j) plus the reflex's
    moment of x_j and the same delayed sample the advance ended with.
    """

    def __init__(self, params: CpgParams, control_period: float, x0=None,
                 history=(0.0, 0.0), reflex=None):
        if not isinstance(params, CpgParams):
            raise TypeError('params must be a CpgParams, got %r' % (type(params),))
        self.reflex = None          # a core.reflex.Reflex, or None: the CPG alone
        self._rx = None             # the reflex while it is on
        self.reflex_last = 0.0      # the reflex's part of the last command [N m]
        self.set_reflex(reflex)
        self.h = float(control_period)
        self.n_delay = delay_samples(params.tau_c, self.h)
        self.params = params
        self._prm = param_tuple(params)
        x0 = (0.0,) * N_CPG if x0 is None else tuple(float(v) for v in x0)
        if len(x0) != N_CPG or not all(math.isfinite(v) for v in x0):
            raise ValueError('x0 must be 5 finite numbers [u_F, v_F, u_E, v_E, phi], got %r'
                             % (x0,))
        hist = tuple(float(v) for v in history)
        if len(hist) != 2 or not all(math.isfinite(v) for v in hist):
            raise ValueError('history must be (theta, omega), finite, got %r' % (history,))
        self.x0 = x0
        self.x = x0                 # state at t_j, j = self.next_command - 1 once started
        self.prev = hist            # the newest sample used so far (sample k - 1)
        self.next_sample = 0        # index k of the sample step() expects next
        self.first = True           # x is x_0, no command issued yet
        self.pre_commands = []      # (period, M) for periods 0 .. N-1, from the history
        for j in range(self.n_delay):
            self.pre_commands.append((j, self._emit(hist)))

    def _emit(self, sample):
        """Advance to the next period with the input ending at ``sample``; its command."""
        if self.first:
            self.first = False
        else:
            x = advance_prm(self.x, self.prev[0], self.prev[1], sample[0], sample[1], self.h,
                            self._prm)
            isf = math.isfinite          # (per sample: no generator)
            if not (isf(x[0]) and isf(x[1]) and isf(x[2]) and isf(x[3]) and isf(x[4])):
                raise FloatingPointError('CPG state became non-finite: %r' % (x,))
            self.x = x
        self.prev = sample
        m = moment(self.x[U_F], self.x[U_E], self._prm[P_K_EE], self._prm[P_K_EF])
        if self._rx is not None:    # the reflex (core.reflex): same state, same sample
            self.reflex_last = self._rx.moment(self.x, sample[0], sample[1])
            m = m + self.reflex_last
        return m

    def step(self, theta: float, omega: float, k: int = None):
        """Feed the leg sample of period k (theta [rad], omega [rad/s] at t_k); returns
        (k + N, M): the period the command applies to and the moment M [N m] (Eq. C.8)."""
        if k is not None and k != self.next_sample:
            raise ValueError('sample for period %d, expected period %d (samples must come '
                             'in order, none missing)' % (k, self.next_sample))
        if not (math.isfinite(theta) and math.isfinite(omega)):
            raise ValueError('leg sample is not finite: theta = %r, omega = %r'
                             % (theta, omega))
        m = self._emit((float(theta), float(omega)))
        k = self.next_sample
        self.next_sample += 1
        return k + self.n_delay, m

    def restart_at(self, k: int, history, fresh: bool = False) -> list:
        """Re-synchronise with a walker already at period k (README: "Realtime"): the
        delay line starts again at t_k, with the leg at ``history`` = (theta, omega) for
        all t < t_k. ``fresh``: from the initial state x0, exactly as a CpgStepper started
        at period k; else the oscillator keeps its state. Returns the N commands
        (period, M) for periods k .. k+N-1 that follow from that history; the sample of
        period k comes next."""
        if fresh:
            self.x = self.x0
        hist = tuple(float(v) for v in history)
        if len(hist) != 2 or not all(math.isfinite(v) for v in hist):
            raise ValueError('history must be (theta, omega), finite, got %r' % (history,))
        if int(k) < 0:
            raise ValueError('restart period k = %r; allowed: k >= 0' % (k,))
        self.first = True
        self.prev = hist
        self.next_sample = int(k)
        return [(int(k) + j, self._emit(hist)) for j in range(self.n_delay)]

    def set_params(self, params: CpgParams) -> None:
        """Switch to new parameters from the next step on (live change; the state and the
        delay line stay). tau_c must not change: it is the pipeline depth."""
        if not isinstance(params, CpgParams):
            raise TypeError('params must be a CpgParams, got %r' % (type(params),))
        n = delay_samples(params.tau_c, self.h)
        if n != self.n_delay:
            raise ValueError('tau_c cannot change while running (it sets the pipeline depth '
                             'N = %d); restart with the new tau_c' % self.n_delay)
        self.params = params
        self._prm = param_tuple(params)

    def set_reflex(self, reflex) -> None:
        """Use ``reflex`` (a ``core.reflex.Reflex`` or None) from the next command on; a
        reflex that is off leaves the command the CPG's alone, to the bit."""
        if reflex is not None and not hasattr(reflex, 'moment'):
            raise TypeError('reflex must be a core.reflex.Reflex or None, got %r'
                            % (type(reflex),))
        self.reflex = reflex
        self._rx = reflex if reflex is not None and reflex.on else None
        if self._rx is None:
            self.reflex_last = 0.0

    def feedback(self) -> float:
        """The afferent input at the current state with the newest delayed sample [-]."""
        return feedback(self.x, self.prev[0], self.prev[1], self.params)


def endogenous_frequency(p: CpgParams = CpgParams(), dt: float = 1e-3,
                         settle: float = 30.0, measure: float = 30.0) -> float:
    """Frequency of the uncoupled CPG (no afferent input: g_p = g_d = g_i = 0) [1/s].

    Integrates from a slightly unbalanced start, drops the first ``settle`` seconds and
    averages the period between upward zero crossings of u_F - u_E (linear interpolation).
    """
    prm = list(param_tuple(p))
    prm[P_G_P] = prm[P_G_D] = prm[P_G_I] = 0.0
    x = (0.1, 0.0, 0.0, 0.0, 0.0)
    n_settle = int(round(settle / dt))
    n = n_settle + int(round(measure / dt))
    prev = x[U_F] - x[U_E]
    crossings = []
    for k in range(1, n + 1):
        x = advance_prm(x, 0.0, 0.0, 0.0, 0.0, dt, prm)
        cur = x[U_F] - x[U_E]
        if k > n_settle and prev < 0.0 <= cur:
            crossings.append((k - 1 + prev / (prev - cur)) * dt)
        prev = cur
    if len(crossings) < 3:
        raise RuntimeError('the uncoupled CPG does not oscillate with these parameters '
                           '(%d zero crossings in %g s)' % (len(crossings), measure))
    return float((len(crossings) - 1) / (crossings[-1] - crossings[0]))
