"""The closed loop at long feedback delays (Fig. 9's range, tau_c up to about 0.27 s with
g_d following the delay): the continuous coupling's chunk driver and the fixed point of
its stride map."""

import dataclasses

import pytest

from cpg_controller.core.cpg_params import CpgParams
from walker_sim.loop import closed_loop as cl
from walker_sim.loop.continuous import run_continuous


def delayed_loop(tau_c: float, **kw) -> cl.LoopConfig:
    """The paper's closed loop (K_h 10, g_p 19, u0 1) with g_d following tau_c."""
    cpg = CpgParams(g_p=19.0, u0=1.0, tau_c=tau_c, g_d_follows_delay=True)
    return dataclasses.replace(cl.LoopConfig(), cpg_right=cpg, cpg_left=cpg,
                               coupling='continuous', **kw)


def test_continuous_coupling_goes_on_after_a_chunk_of_one_ulp():
    # ten 0.2 s chunks summed in floating point end at 1.9999999999999998 s, one ulp
    # before the first batch (and here the warm start) ends at 2 s: the driver integrates
    # the 2.2e-16 s left as one step, whose successor (4 times as long) is far below the
    # integrator's minimum step; the next call must not start from it
    res = run_continuous(delayed_loop(0.2, warmup=2.0), 0.5)
    assert 'step size' not in res.reason, res.reason
    assert res.t_end > 2.5 - 1e-9, (res.t_end, res.reason)
