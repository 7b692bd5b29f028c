"""The seed of every closed-loop chain of Figs. 6 to 10 and what those figures share.

Product ``cl_base``: the paper's default gait (K_h = 10, g_p = 19, level ground) from its
warm start (:func:`~walker_sim.paper.closed_loop_points.base_point`), so that the warm
start is simulated once per run, not once per chain; :func:`seed` is its state, the
first state of every chain.
"""

from typing import Dict, List

from walker_sim.paper import closed_loop_points as clp
from walker_sim.paper.entries import Product
from walker_sim.sweep.items import Task


def _base_items(ctx, inputs):
    return [Task(clp.base_point, {}, label='the paper\'s default gait')]


def _base_finish(ctx, inputs, results):
    r = results[0]
    return {'state': r.value['state'] if r.ok else None,
            'summary': r.value['summary'] if r.ok else None, 'reason': r.reason}


PRODUCTS = (
    Product('cl_base', _base_items, _base_finish,
            doc='the paper\'s default closed-loop gait from its warm start'),
)


def seed(inputs):
    """The chain state of the paper's default gait (product ``cl_base``)."""
    return inputs['cl_base']['state']


def split(grid: List[float], start: float):
    """Two chains from ``start`` over a grid: up (from start, included) and down (start
    first, then the grid values below it, falling)."""
    up = [k for k in grid if k >= start]
    down = [start] + sorted([k for k in grid if k < start], reverse=True)
    return up, down


def passive_v(inputs) -> Dict[float, float]:
    """{K_h: the passive gait's speed} from Fig. 5's sweep (product ``kh_sweep``)."""
    return {p['hip_stiffness']: p['v'] for p in inputs['kh_sweep']['points']}
