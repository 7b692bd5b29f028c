"""The passive dynamic walker as an integrator model (pure Python + numba, no ROS).

:class:`WalkerModel` bundles the compiled equations of ``walker_kernels`` with the layout
of the state, parameter and switching-function vectors, and offers helpers to build states
and read energies. The integrator (``radau.Radau``) takes it as its ``model``.

State vector (13): x_h, y_h [m], theta_r, theta_l [rad], vx_h, vy_h [m/s], omega_r,
omega_l [rad/s], then quadratures: W_ground [J] (work done by the ground on the walker,
<= 0 overall: minus the energy dissipated in the ground), W_hip_r, W_hip_l [J] (work of each
hip moment, integral of tau_j omega_j), E_abs_r, E_abs_l [J] (integral of |tau_j omega_j|,
Eq. 2). The hip inputs tau_r, tau_l are generalized forces on theta_j [N m], i.e. positive
when they turn the leg forward; how a CPG moment maps to them is decided by the caller
(see the README's note on the sign of M_j).
"""

import numpy as np

from walker_sim.core.walker_layout import (  # noqa: F401  (the model's public layout)
    X_H, Y_H, TH_R, TH_L, VX_H, VY_H, OM_R, OM_L, W_GROUND, W_HIP_R, W_HIP_L, E_ABS_R, E_ABS_L,
    N_DYN, N_STATE, G_YF_R, G_OM_R, G_VY_R, G_YF_L, G_OM_L, G_VY_L, G_SECTION, G_FALL,
    N_EVENTS, PARAM_FIELDS, PARAM_NAMES, N_PARAM, P_MH, P_MF, P_L, P_G, P_KY, P_BY, P_BX,
    P_OMG, P_ALPHA, P_KH, P_TAU_R, P_TAU_L, P_FALL, P_FLOOR_R, P_FLOOR_L, P_PUSH, EVENT_NAMES,
    EV_SWITCH_LOG)
from walker_sim.core.walker_params import WalkerParams


def _kernels():
    from walker_sim.core import walker_kernels
    return walker_kernels


class WalkerModel:
    """Walker equations + vector layouts, ready for :class:`walker_sim.core.radau.Radau`."""

    n_state = N_STATE
    n_dyn = N_DYN
    # the first 4 states are positions (x_h, y_h, theta_r, theta_l) whose rates are the
    # next 4 (Radau's second_order option)
    n_second = 4
    n_err = N_STATE
    # 0: switch (changes the right-hand side), 1: record, 2: terminal
    event_kind = np.array([0, 0, 0, 0, 0, 0, 1, 2], dtype=np.int64)
    # section: record both directions (+1: right leg passes the left going forward);
    # fall: terminal when the hip goes down through the threshold
    event_dir = np.array([0, 0, 0, 0, 0, 0, 0, -1], dtype=np.int64)
    # absolute tolerance per state, in units of rtol
    atol = np.array([1.0, 1.0, 0.1, 0.1, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])

    @property
    def integrate_jac(self):
        """The integrator with these functions and the Jacobian bound (compiled on first
        use: only ``Radau(analytic_jac=True, bound=True)`` asks for it)."""
        return _kernels().walker_integrate_jac

    def __init__(self, params: WalkerParams = WalkerParams(), fall_height: float = None,
                 log_contacts: bool = False):
        """:param log_contacts: give the feet's contact functions (foot height above its
            floor, omega - omega_G) the integrator's EV_SWITCH_LOG kind: the same switches,
            also written to the event log, so that heel strikes can be read off it
            (``core.steps``). The integration is the same to the bit."""
        if not isinstance(params, WalkerParams):
            raise TypeError('params must be a WalkerParams, got %r' % (type(params),))
        k = _kernels()
        self.rhs = k.walker_rhs
        self.events = k.walker_events
        self.mode_key = k.walker_mode_key
        self.integrate = k.walker_integrate      # the integrator with these bound (faster)
        self.jacobian = k.walker_jacobian        # d rhs / d y (Radau's analytic_jac)
        self._energy = k.walker_energy
        self.params = params
        self.fall_height = 0.5 * params.leg_length if fall_height is None else fall_height
        if log_contacts:
            kind = WalkerModel.event_kind.copy()
            kind[[G_YF_R, G_OM_R, G_YF_L, G_OM_L]] = EV_SWITCH_LOG
            self.event_kind = kind

    def param_vector(self, tau_r: float = 0.0, tau_l: float = 0.0, floor_r: float = 0.0,
                     floor_l: float = 0.0, push_x: float = 0.0) -> np.ndarray:
        """The kernel's parameter vector p, with the hip inputs tau_r, tau_l [N m], the
        feet's floor levels floor_r, floor_l [m] and the push on the hip push_x [N]
        (``core.disturbance``; all 0 on undisturbed ground)."""
        pr = self.params
        return np.array([getattr(pr, name) for name in PARAM_FIELDS]
                        + [float(tau_r), float(tau_l), self.fall_height, float(floor_r),
                           float(floor_l), float(push_x)])

    @staticmethod
    def state(x_h=0.0, y_h=1.0, theta_r=0.0, theta_l=0.0, vx_h=0.0, vy_h=0.0, omega_r=0.0,
              omega_l=0.0) -> np.ndarray:
        """A full state vector with zero quadratures."""
        y = np.zeros(N_STATE)
        y[:N_DYN] = [x_h, y_h, theta_r, theta_l, vx_h, vy_h, omega_r, omega_l]
        return y

    def energy(self, y, p=None) -> np.ndarray:
        """[kinetic, gravity potential, hip-spring potential] of state y [J]."""
        out = np.zeros(3)
        self._energy(np.ascontiguousarray(y, dtype=float),
                     self.param_vector() if p is None else p, out)
        return out

    def energy_into(self, y, p, out) -> np.ndarray:
        """:meth:`energy` into a preallocated ``out`` (3) for contiguous float arrays y, p
        (no allocation: the walker node calls it every control period)."""
        self._energy(y, p, out)
        return out

    def feet(self, y) -> np.ndarray:
        """Foot positions [x_fr, y_fr, x_fl, y_fl] (Eq. B.2) [m]."""
        l = self.params.leg_length
        return np.array([y[X_H] + l * np.sin(y[TH_R]), y[Y_H] - l * np.cos(y[TH_R]),
                         y[X_H] + l * np.sin(y[TH_L]), y[Y_H] - l * np.cos(y[TH_L])])

    def switching(self, y, p=None) -> np.ndarray:
        """Values of the switching functions at y."""
        g = np.zeros(N_EVENTS)
        self.events(0.0, np.ascontiguousarray(y, dtype=float),
                    self.param_vector() if p is None else p, g)
        return g

    @staticmethod
    def stance_flags(signs) -> tuple:
        """(right, left) stance flags from a sign vector (Appendix A rule)."""
        return (bool(signs[G_YF_R] < 0 and signs[G_OM_R] < 0),
                bool(signs[G_YF_L] < 0 and signs[G_OM_L] < 0))
