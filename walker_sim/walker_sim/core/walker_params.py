"""Parameters of the passive dynamic walker (paper Appendices A and B), pure Python.

One frozen dataclass holds every physical parameter with its SI unit, default, valid range
and meaning. Defaults are the paper's; ``slope`` and ``hip_stiffness`` are the two
"variables with default values" of Appendix B.
"""

import dataclasses

import numpy as np

from cpgwalk_common.schema import param, validate


#: Appendix B's default ground slope alpha [rad] (Sect. 3.1, Fig. 5; the warm start's)
DEFAULT_SLOPE = 2.6e-3


@dataclasses.dataclass(frozen=True)
class WalkerParams:
    """Physical parameters of the walker and its ground contact (Appendices A, B)."""

    hip_mass: float = param(1.0, 'kg', 'Point mass m_h at the hip.', 0.0, 1e3, low_open=True)
    foot_mass: float = param(0.04, 'kg', 'Point mass m_f at each foot.', 0.0, 1e3,
                             low_open=True)
    leg_length: float = param(1.0, 'm', 'Leg length l_leg, hip to point foot.', 0.0, 100.0,
                              low_open=True)
    gravity: float = param(9.81, 'm/s^2', 'Gravitational acceleration g.', 0.0, 100.0)
    ground_stiffness: float = param(1e5, 'N/m', 'Ground stiffness K_y normal to the ground '
                                    '(Eq. A.1).', 0.0, 1e9, low_open=True)
    ground_damping_y: float = param(1e4, 'N s/m', 'One-sided ground damping B_y normal to '
                                    'the ground, active while the foot moves down (Eq. A.1).',
                                    0.0, 1e9)
    ground_damping_x: float = param(1e6, 'N s/m', 'Ground damping B_x along the ground that '
                                    'keeps a stance foot from slipping (Eq. A.1).', 0.0, 1e9)
    omega_ground: float = param(0.1, 'rad/s', 'Stance threshold omega_G: a foot below the '
                                'ground touches it only while its leg turns slower than this '
                                '(Appendix A).', -10.0, 10.0)
    slope: float = param(DEFAULT_SLOPE, 'rad', 'Ground slope alpha, positive downhill '
                         '(Appendix B).', -0.2, 0.2, live=True)
    hip_stiffness: float = param(0.0, 'N m/rad', 'Rotational hip spring K_h pulling each leg '
                                 'towards the torso perpendicular (Eq. B.4).', 0.0, 1e3,
                                 live=True)

    def __post_init__(self):
        validate(self)

    @property
    def total_mass(self) -> float:
        """m_h + 2 m_f [kg]."""
        return self.hip_mass + 2.0 * self.foot_mass

    def pendulum_frequency(self) -> float:
        """Free-hanging swing-leg frequency f_pend of Sect. 3.1 [1/s]."""
        l, m = self.leg_length, self.foot_mass
        return float(np.sqrt(self.gravity / l + self.hip_stiffness / (m * l * l)) / (2 * np.pi))


#: The walker of the paper's default CPG-driven run (Sect. 3.2.3, Fig. 9: K_h = 10 N m/rad
#: on level ground), the README's lead example: what walker_sim starts with when no
#: parameter file says otherwise. (The dataclass defaults are Appendix B's values.)
PAPER_RUN = WalkerParams(slope=0.0, hip_stiffness=10.0)
