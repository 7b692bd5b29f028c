"""The registry of `cpgwalk robustness` (issue 20, the paper's Sect. 4.2 as measured
science): its products (the paper's, which its gaits start from, and those of
:mod:`walker_sim.paper.robustness` and
:mod:`walker_sim.paper.robustness_tradeoff`), figures and claims, as
:mod:`walker_sim.paper.registry` lists those of `cpgwalk figures`.
"""

from typing import Dict, Tuple

from walker_sim.paper import registry, robustness, robustness_tradeoff
from walker_sim.paper import robustness_reflex as _rx   # issue 22: the reflex study
from walker_sim.paper.entries import Claim, Figure, Product

PRODUCTS: Dict[str, Product] = dict(registry.PRODUCTS)
for _p in robustness.PRODUCTS + robustness_tradeoff.PRODUCTS + _rx.PRODUCTS:
    if _p.name in PRODUCTS:
        raise ValueError('product %r listed twice' % _p.name)
    PRODUCTS[_p.name] = _p

FIGURES: Dict[str, Figure] = {f.key: f for f in robustness.FIGURES +
                               robustness_tradeoff.FIGURES + _rx.FIGURES}

CLAIMS: Tuple[Claim, ...] = robustness.CLAIMS + robustness_tradeoff.CLAIMS + _rx.CLAIMS
registry._by(CLAIMS, 'key', 'claim')
