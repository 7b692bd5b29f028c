"""The paper's stated numbers, each once: its value as printed, its unit and where it says it.

Every figure marks these and every claim compares with them (Verdaasdonk, Koopman and van
der Helm 2009, Sect. 3). A :class:`Stated` keeps the number as the paper prints it
(``'6.44e-4'``), so that the value (``float`` of it), the precision the paper implies
(half a unit of its last printed digit, the tolerance of a claim's ``agrees``) and the
text of a label or a claim all come from the same digits.

The walker's default slope is no stated result but a parameter: it is
:class:`~walker_sim.core.walker_params.WalkerParams`' default (Appendix B), named here
:data:`DEFAULT_SLOPE` for every use in the paper's figures.
"""

import dataclasses
from typing import Dict

from walker_sim.core.walker_params import WalkerParams


@dataclasses.dataclass(frozen=True)
class Stated:
    """One number of the paper."""

    printed: str               # as the paper prints it: '6.44e-4'
    unit: str                  # SI, '' for none; '%' for efficiencies
    where: str                 # the section (and figure or equation) that states it
    what: str                  # what it is, in one sentence

    @property
    def value(self) -> float:
        return float(self.printed)

    @property
    def half_unit(self) -> float:
        """Half a unit of the last printed digit: '6.44e-4' -> 5e-7, '96.9' -> 0.05."""
        mantissa, _, exponent = self.printed.lower().partition('e')
        decimals = len(mantissa.partition('.')[2])
        return float('5e%d' % (-(decimals - int(exponent or 0)) - 1))


def sci(x: float, digits: int = 1) -> str:
    """x in the paper's scientific notation, without the exponent's zeros: 2.6e-3."""
    mantissa, _, exponent = ('%.*e' % (digits, x)).partition('e')
    return '%se%d' % (mantissa, int(exponent))


#: Appendix B's default slope alpha [rad] (WalkerParams' default): the slope of the
#: passive gaits of Fig. 5 (and of Figs. 6 to 8, whose speed they set) and the first slope
#: of Fig. 3's sweep down.
DEFAULT_SLOPE = WalkerParams().slope

# -- Sect. 3.1: passive dynamic walking (Figs. 3 to 5) -------------------------------------

MIN_SLOPE = Stated('6.44e-4', 'rad', 'Sect. 3.1, Fig. 3',
                   'the smallest slope with a stable passive gait')
MAX_SLOPE = Stated('0.0114', 'rad', 'Sect. 3.1, Fig. 3',
                   'the largest slope with stable passive walking')
ALPHA_CHAOS = Stated('0.0103', 'rad', 'Sect. 3.1, Eq. 5',
                     'the onset of chaos, estimated with Eq. 5 for n = 4')
FEIGENBAUM_DELTA = Stated('4.6692', '', 'Sect. 3.1, Eq. 4',
                          'Feigenbaum\'s delta, the ratio of successive period-doubling '
                          'intervals')
F_PDW_KH10 = Stated('2.0', '1/s', 'Sect. 3.2.3, Fig. 5',
                    'the passive stride frequency f_PDW at K_h = 10 N m/rad')

# -- Sect. 3.2: CPG-driven walking, resonance tuning (Figs. 6 to 9) -------------------------

F_CPG = Stated('0.62', '1/s', 'Sect. 3.2.1', 'the endogenous frequency of the uncoupled CPG')
KH_FIG6B = Stated('61.05', 'N m/rad', 'Sect. 3.2.1, Fig. 6b',
                  'the highest hip stiffness of Figs. 5 to 8 (Fig. 6b\'s)')
ETA_MIN_SPEED_MATCHED = Stated('96.9', '%', 'Sect. 3.2.1, Fig. 8',
                               'the smallest efficiency of speed-matched CPG walking, at '
                               'K_h = 0')
ETA_KH61 = Stated('99.4', '%', 'Sect. 3.2.1, Fig. 6b',
                  'the efficiency of speed-matched CPG walking at K_h = 61.05 N m/rad')
KH_MIN_NO_DI = Stated('0.05', 'N m/rad', 'Sect. 3.2.2, Fig. 7',
                      'without g_d, g_i: the smallest K_h with a stable gait')
ETA_MIN_NO_DI = Stated('66.8', '%', 'Sect. 3.2.2, Fig. 8',
                       'without g_d, g_i: the efficiency at the smallest stride length')
ETA_TOP_NO_DI = Stated('58.3', '%', 'Sect. 3.2.2, Fig. 8',
                       'without g_d, g_i: the efficiency at the highest stride frequency')
ETA_TOP_NO_DELAY = Stated('99.97', '%', 'Sect. 3.2.2, Fig. 8',
                          'without g_d, g_i, tau_c: the efficiency at the highest stride '
                          'frequency')
ETA_BOTTOM_NO_DELAY = Stated('62.5', '%', 'Sect. 3.2.2, Fig. 8',
                             'without g_d, g_i, tau_c: the efficiency at the lowest stride '
                             'frequency')
KH_MIN_NO_DELAY = Stated('0.15', 'N m/rad', 'Sect. 3.2.2, Fig. 7',
                         'without g_d, g_i, tau_c: the smallest K_h with a stable gait')
MAX_DELAY = Stated('0.244', 's', 'Sect. 3.2.3, Fig. 9',
                   'the largest delay tau_c with stable walking, g_d proportional to tau_c')
GOOD_ETA_DELAY = Stated('0.15', 's', 'Sect. 3.2.3, Fig. 9',
                        'the delay up to which g_d proportional to tau_c keeps a very good '
                        'resonance tuning')

# -- Sect. 3.3: speed control by u0 (g_p = 20, K_h = 5) ------------------------------------

SPEED_U0_MIN = Stated('0.12', '', 'Sect. 3.3', 'the smallest tonic input u0')
SPEED_U0_MAX = Stated('8.19', '', 'Sect. 3.3', 'the largest tonic input u0')
SPEED_V_MIN = Stated('0.28', 'm/s', 'Sect. 3.3', 'the gait velocity at the smallest u0')
SPEED_V_MAX = Stated('0.75', 'm/s', 'Sect. 3.3', 'the gait velocity at the largest u0')
SPEED_S_MIN = Stated('0.20', 'm', 'Sect. 3.3', 'the stride length at the smallest u0')
SPEED_S_MAX = Stated('0.54', 'm', 'Sect. 3.3', 'the stride length at the largest u0')

#: Every stated number by its name here.
ALL: Dict[str, Stated] = {k: v for k, v in dict(globals()).items() if isinstance(v, Stated)}
