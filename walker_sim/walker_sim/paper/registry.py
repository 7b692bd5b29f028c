"""The paper's registry: every product, figure and claim of `cpgwalk figures`, listed here.

Each figure module defines its entries (:mod:`walker_sim.paper.entries`) as the tuples
``PRODUCTS``, ``FIGURES`` and ``CLAIMS``; this module imports the modules and lists them,
in the order the figures are numbered and the claims table reads (nothing registers itself
on import). Adding a figure: write its module (products, rows, plot, claims) and add it to
the tuples below.

========================  =====================================================
module                    computes
========================  =====================================================
``slope``                 Fig. 3 (Sect. 3.1); products ``slope_sweep``,
                          ``slope_limits`` (also used by Fig. 4)
``route_to_chaos``        Fig. 4 (Sect. 3.1); product ``bifurcations``
``hip_stiffness``         Fig. 5 (Sect. 3.1); product ``kh_sweep``
``closed_loop_base``      product ``cl_base``, the seed of Figs. 6 to 10
``fig6``                  Fig. 6 (Sect. 3.2.1); product ``fig6_series``
``speed_matched``         Figs. 7, 8 (Sect. 3.2.1, 3.2.2); ``speed_starts``,
                          ``speed_matched``, ``speed_edges``; claim ``f_cpg``
``delay``                 Fig. 9 (Sect. 3.2.3); ``tau_sweep``, ``max_delay``
``speed_control``         Fig. 10 and Sect. 3.3; ``gp_seeds``, ``gp_kh``,
                          ``gp2_kh``, ``speed_seed``, ``speed_control``
========================  =====================================================
"""

from typing import Dict, Sequence, Tuple

from walker_sim.paper import (closed_loop_base, delay, fig6, hip_stiffness, route_to_chaos,
                              slope, speed_control, speed_matched)
from walker_sim.paper.entries import Claim, Figure, Product


def _by(entries: Sequence, attr: str, kind: str) -> dict:
    out = {}
    for e in entries:
        name = getattr(e, attr)
        if name in out:
            raise ValueError('%s %r listed twice' % (kind, name))
        out[name] = e
    return out


#: Every product by its name.
PRODUCTS: Dict[str, Product] = _by(
    slope.PRODUCTS + route_to_chaos.PRODUCTS + hip_stiffness.PRODUCTS
    + closed_loop_base.PRODUCTS + speed_matched.PRODUCTS + fig6.PRODUCTS + delay.PRODUCTS
    + speed_control.PRODUCTS, 'name', 'product')

#: Every figure by its key ('3' .. '10'), in the order of their numbers.
FIGURES: Dict[str, Figure] = _by(
    slope.FIGURES + route_to_chaos.FIGURES + hip_stiffness.FIGURES + fig6.FIGURES
    + speed_matched.FIGURES + delay.FIGURES + speed_control.FIGURES, 'key', 'figure')

#: The claims table's rows in order: the CPG's own frequency, then Sect. 3.1 (Figs. 3, 4,
#: 5), 3.2 (Figs. 7, 8, 9) and 3.3 (Fig. 10).
CLAIMS: Tuple[Claim, ...] = (
    (speed_matched.F_CPG_CLAIM,) + slope.CLAIMS + route_to_chaos.CLAIMS + hip_stiffness.CLAIMS
    + speed_matched.CLAIMS + delay.CLAIMS + speed_control.CLAIMS)
_by(CLAIMS, 'key', 'claim')
