"""Parameters of the Matsuoka half-centre CPG with P/D/I afferent feedback (Appendix C).

One frozen dataclass, pure Python. g_d and g_i follow g_p by the paper's rules unless
given explicitly (NaN means "follow"): g_d = 0.08 g_p (the PD zero for a 50 ms delay, or
0.08 g_p tau_c / 0.05 with ``g_d_follows_delay``, Sect. 3.2.3) and g_i = 2 pi f_CPG g_p
with f_CPG = 0.62 1/s (the PI pole at the CPG's endogenous frequency, Sect. 2.2).
"""

import dataclasses
import math

from cpgwalk_common.schema import param, validate

F_CPG_PAPER = 0.62   # [1/s] endogenous frequency the paper states for these parameters


@dataclasses.dataclass(frozen=True)
class CpgParams:
    """Appendix C parameters of one leg's CPG."""

    tau_r: float = param(0.18, 's', 'Rise time constant tau_r of the neurons (Eq. C.1, C.3).',
                         0.0, 100.0, low_open=True)
    tau_a: float = param(0.36, 's', 'Adaptation time constant tau_a (Eq. C.2, C.4).', 0.0,
                         100.0, low_open=True)
    tau_i: float = param(10.0, 's', 'Time constant tau_i of the leaky integrator of the leg '
                         'angle (Eq. C.5).', 0.0, 1e4, low_open=True)
    beta: float = param(2.0, '-', 'Strength beta of the adaptation effect.', 0.0, 100.0)
    w: float = param(2.0, '-', 'Strength w of the reciprocal inhibition.', 0.0, 100.0)
    k_ee: float = param(0.04, 'N m', 'Efferent gain k_eE of the extensor centre (Eq. C.8).',
                        0.0, 100.0, live=True)
    k_ef_ratio: float = param(0.1, '-', 'Flexor efferent gain as a fraction of k_eE '
                              '(k_eF = 0.1 k_eE).', 0.0, 100.0)
    u0: float = param(1.0, '-', 'Tonic supra-spinal input u_0.', 0.0, 100.0, live=True)
    g_p: float = param(2.0, '1/rad', 'Feedback strength g_p of the delayed leg angle.', 0.0,
                       1e4, live=True)
    g_d: float = param(math.nan, 's/rad', 'Feedback strength g_d of the delayed angular '
                       'velocity; NaN follows g_p (0.08 g_p).', 0.0, 1e4, nan_ok=True)
    g_i: float = param(math.nan, '1/(rad s)', 'Feedback strength g_i of the delayed integral '
                       'of the angle; NaN follows g_p (2 pi f_CPG g_p).', 0.0, 1e5, nan_ok=True)
    tau_c: float = param(0.05, 's', 'Feedback delay tau_c of the loop.', 0.0, 1.0)
    g_d_follows_delay: bool = param(False, '-', 'When g_d follows g_p, scale it with the '
                                    'delay: 0.08 g_p tau_c / 0.05 (Sect. 3.2.3).')

    def __post_init__(self):
        validate(self)

    @property
    def k_ef(self) -> float:
        """Flexor efferent gain k_eF [N m]."""
        return self.k_ef_ratio * self.k_ee

    @property
    def g_d_effective(self) -> float:
        """g_d in use: explicit, or 0.08 g_p (times tau_c / 0.05 when following the delay)."""
        if not math.isnan(self.g_d):
            return self.g_d
        scale = self.tau_c / 0.05 if self.g_d_follows_delay else 1.0
        return 0.08 * self.g_p * scale

    @property
    def g_i_effective(self) -> float:
        """g_i in use: explicit, or 2 pi f_CPG g_p."""
        if not math.isnan(self.g_i):
            return self.g_i
        return 2.0 * math.pi * F_CPG_PAPER * self.g_p


#: The CPG of the paper's default run (Sect. 3.2.3: g_p = 19 at K_h = 10 N m/rad): what a
#: CPG node starts with when no parameter file says otherwise.
PAPER_RUN = CpgParams(g_p=19.0)
