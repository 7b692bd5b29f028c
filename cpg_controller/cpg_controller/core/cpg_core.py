"""The Matsuoka half-centre CPG of Appendix C as pure functions (no ROS, numpy only).

State x = [u_F, v_F, u_E, v_E, phi]: flexor and extensor membrane and adaptation states
(dimensionless) and the leaky integral phi of the leg angle [rad s]. The afferent input is
the delayed leg angle, angular velocity and integral, weighted by g_p, g_d, g_i; it excites
the extensor and inhibits the flexor (Eqs. C.1, C.3). This first piece provides the
equations, the hip moment of Eq. C.8 and the endogenous frequency; the delay line and the
sampled step the CPG node runs come with the closed loop.
"""

import numpy as np

from cpg_controller.core.cpg_params import CpgParams

U_F, V_F, U_E, V_E, PHI = range(5)
N_CPG = 5


def outputs(x):
    """(y_F, y_E) = (max(0, u_F), max(0, u_E)), Eqs. C.6 and C.7."""
    return max(0.0, x[U_F]), max(0.0, x[U_E])


def hip_moment(x, p: CpgParams) -> float:
    """M = k_eE y_E - k_eF y_F [N m], Eq. C.8 (extensor positive, as the paper writes it)."""
    y_f, y_e = outputs(x)
    return p.k_ee * y_e - p.k_ef * y_f


def feedback(theta_d, omega_d, phi_d, p: CpgParams) -> float:
    """g_p theta(t - tau_c) + g_d omega(t - tau_c) + g_i phi(t - tau_c) [-]."""
    return p.g_p * theta_d + p.g_d_effective * omega_d + p.g_i_effective * phi_d


def derivative(x, theta, fb, p: CpgParams) -> np.ndarray:
    """dx/dt from Eqs. C.1 to C.5, given the current leg angle theta [rad] (for the
    integrator C.5) and the delayed feedback fb (see :func:`feedback`)."""
    y_f, y_e = outputs(x)
    return np.array([
        (p.u0 - x[U_F] - p.beta * x[V_F] - p.w * y_e - fb) / p.tau_r,
        (y_f - x[V_F]) / p.tau_a,
        (p.u0 - x[U_E] - p.beta * x[V_E] - p.w * y_f + fb) / p.tau_r,
        (y_e - x[V_E]) / p.tau_a,
        (p.tau_i * theta - x[PHI]) / p.tau_i,
    ])


def rk4_step(x, theta, fb, dt, p: CpgParams) -> np.ndarray:
    """One classical Runge-Kutta step with theta and fb held over the step."""
    k1 = derivative(x, theta, fb, p)
    k2 = derivative(x + 0.5 * dt * k1, theta, fb, p)
    k3 = derivative(x + 0.5 * dt * k2, theta, fb, p)
    k4 = derivative(x + dt * k3, theta, fb, p)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def endogenous_frequency(p: CpgParams = CpgParams(), dt: float = 1e-3,
                         settle: float = 30.0, measure: float = 30.0) -> float:
    """Frequency of the uncoupled CPG (no afferent input) [1/s].

    Integrates from a slightly unbalanced start, drops the first ``settle`` seconds and
    averages the period between upward zero crossings of u_F - u_E (linear interpolation).
    """
    x = np.array([0.1, 0.0, 0.0, 0.0, 0.0])
    n_settle = int(round(settle / dt))
    n = n_settle + int(round(measure / dt))
    prev = x[U_F] - x[U_E]
    crossings = []
    for k in range(1, n + 1):
        x = rk4_step(x, 0.0, 0.0, dt, p)
        cur = x[U_F] - x[U_E]
        if k > n_settle and prev < 0.0 <= cur:
            crossings.append((k - 1 + prev / (prev - cur)) * dt)
        prev = cur
    if len(crossings) < 3:
        raise RuntimeError('the uncoupled CPG does not oscillate with these parameters '
                           '(%d zero crossings in %g s)' % (len(crossings), measure))
    return float((len(crossings) - 1) / (crossings[-1] - crossings[0]))
