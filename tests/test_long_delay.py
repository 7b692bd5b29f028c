"""The closed loop at long feedback delays (Fig. 9's range, tau_c up to about 0.27 s with
g_d following the delay): the continuous coupling's chunk driver and the fixed point of
its stride map."""

import dataclasses

import numpy as np
import pytest

from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core.gait_watchdog import GaitWatchdog
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import coupled_fixed_point as fp
from walker_sim.loop import coupled_model as cm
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


def _evaluate(seg, t):
    """Piecewise cubics (segment rows) at times t (within them): (4, len(t))."""
    k = np.clip(np.searchsorted(seg[:, 0], t, 'right') - 1, 0, len(seg) - 1)
    th = ((t - seg[k, 0]) / seg[k, 1])[:, None]
    c = seg[k]
    return (c[:, 2:6] + th * (c[:, 6:10] + th * (c[:, 10:14] + th * c[:, 14:18]))).T


def test_sum_of_two_histories_on_their_joint_break_points():
    rng = np.random.default_rng(3)
    a_t = np.concatenate([[-0.2], np.sort(rng.uniform(-0.2, 0.01, 40)), [0.01]])
    b_t = np.linspace(-0.15, 0.0, 31)
    segs = []
    for t in (a_t, b_t):
        s = np.zeros((len(t) - 1, cm.SEG_LEN))
        s[:, 0], s[:, 1] = t[:-1], np.diff(t)
        s[:, 2:] = rng.normal(size=(len(t) - 1, 16))
        segs.append(s)
    out = cm.sum_segments(segs[0], segs[1], -0.15, 0.0)
    assert out[0, 0] == -0.15 and abs(out[-1, 0] + out[-1, 1]) < 1e-15
    assert np.all(out[:, 1] > 0.0) and np.allclose(out[:-1, 0] + out[:-1, 1], out[1:, 0])
    t = np.concatenate([rng.uniform(-0.15, 0.0, 500), a_t[(a_t > -0.15) & (a_t < 0.0)]])
    want = _evaluate(segs[0], t) + _evaluate(segs[1], t)
    assert np.allclose(_evaluate(out, t), want, rtol=1e-12, atol=1e-12)


def continuous_strides(cfg, z, spacing: float, n: int) -> np.ndarray:
    """S of n strides of the continuous coupling from the section state z: over the first
    tau_c its delay line is z's samples joined by cubics, then the integrator's own
    history, as in any continuous run."""
    smap = fp.CoupledStrideMap(cfg, spacing)
    smap.load(z)
    watchdog = GaitWatchdog(smap.model.walker.fall_height, cfg.max_stride_time)
    watchdog.arm(0.0, 0.0)
    t, y, out = 0.0, smap.integ.y.copy(), []
    for k in range(n):
        out.append(smap._stride(k, t, y, watchdog).metrics.S)
        t, y = smap.integ.t, smap.integ.y.copy()
    return np.array(out)


def transient_limit(S, mu, k0: int):
    """(S_inf, largest misfit) of S_k = S_inf + sum_i c_i mu_i^k fitted to the strides
    k >= k0 by least squares: the limit of the transient along its slowest modes."""
    k = np.arange(k0, len(S))
    basis = np.column_stack([np.ones(len(k))] + [m ** k for m in mu])
    c = np.linalg.lstsq(basis, S[k0:], rcond=None)[0]
    return c[0], float(np.max(np.abs(basis @ c - S[k0:])))


@pytest.mark.slow   # a fixed point with 30 and 40 samples per channel: 15 to 20 s CPU each
@pytest.mark.parametrize('tau_c', [0.15, 0.2])
def test_fixed_point_is_the_limit_of_the_continuous_coupling(tau_c):
    # the delay line holds the last heel strike (0.126 s before the section), a kink no
    # interpolation of the samples follows: solved on the samples alone, the fixed point's
    # S is 3.1e-5 (0.15 s) and 2.3e-5 (0.2 s) off this limit; on its own exact history
    # 1e-8 and 1e-9. The continuous coupling started on the fixed point converges along
    # the three slowest multipliers (about 0.97, 0.95, 0.91, real; the next |mu| is 0.36,
    # gone by k0 = 10), so its limit is fitted from 60 strides instead of 1500 s.
    cfg = delayed_loop(tau_c)
    r = fp.closed_loop_fixed_point(cfg)
    assert r.stable, r.summary()
    mu = r.multipliers[:4]
    assert np.all(mu[:3].imag == 0.0) and abs(mu[3]) < 0.5, mu
    S = continuous_strides(cfg, r.z, r.layout.spacing, 60)
    limit, misfit = transient_limit(S, mu[:3].real, 10)
    print('\ntau_c %g: fixed point S %.10f, the continuous coupling\'s limit %.10f (%.1e; '
          'misfit %.1e)' % (tau_c, r.S, limit, limit / r.S - 1.0, misfit))
    assert misfit < 1e-9, misfit
    assert abs(limit / r.S - 1.0) < 1e-6
