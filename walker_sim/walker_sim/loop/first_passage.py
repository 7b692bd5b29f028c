"""Steps to fall on rough ground and recovery after a disturbance (pure: numpy, scipy).

**Steps to fall** (Byl and Tedrake's mean first passage time). A walk starts on the gait
(the passive walker's fixed point, ``loop.disturbed.walk``; the CPG walker's continuous
coupling from its fixed point, ``loop.continuous_disturbed.run_from_fixed_point``, as the
limits of ``loop.limits`` walk) on rough ground of standard deviation sigma with its own
seed, and goes on until it falls or stalls (the gait watchdog's verdicts) or has walked
``cap`` steps (heel strike to heel strike, ``core.steps``): censored. With far-from-fall
dynamics that forget their start, the first passage is memoryless: every step fails with
the same probability p, so the steps to fall are geometric with mean 1/p. Over N walks
with d falls, a walk that fell after k_i completed steps has taken k_i + 1 steps (the last
one failed), a censored walk its cap of completed steps; the maximum-likelihood estimate
with censoring is

    MFPT = 1 / p_hat = (sum of steps taken) / d,

the exposure over the falls. Its confidence interval treats the falls as a Poisson count
over that exposure (the exponential limit of the geometric law, p small):

    [ 2 E / chi2_{1 - a/2}(2 d + 2),  2 E / chi2_{a/2}(2 d) ]     (E the exposure),

no upper end when d = 0 (every walk censored; the lower end still bounds it).

**Recovery.** After a disturbance at stride N, the walk is back when a stride's T and S
are within ``tol`` (relative, default 1 %) of the gait's and every stride after it to the
end of the walk is too; the recovery strides are the strides from N to that stride
(0: none was off). The extra energy is the muscles' expenditure over strides N to the
recovery stride less the gait's over as many strides, normalised as E_m (Eq. 3: per total
mass and per metre of the gait's stride length):

    extra E_m = sum_k (E_exp,k - E_exp*) / (M S*)      [J/(kg m)],

for the passive walker 0 by definition (no muscles).
"""

import dataclasses
import math
from typing import List, Optional, Sequence

from scipy.stats import chi2

#: default relative tolerance of T and S for recovery
RECOVERY_TOL = 0.01


@dataclasses.dataclass
class Passage:
    """One walk to a fall (or to the cap)."""

    steps: int          # steps taken: completed, plus the failed one when it fell
    fell: bool
    reason: str = ''

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class Mfpt:
    mean: Optional[float]     # steps; None when no walk fell (then see ``lower``)
    lower: float
    upper: Optional[float]
    walks: int
    falls: int
    censored: int
    exposure: int             # steps taken in all walks
    cap: int
    confidence: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def passage(completed: int, fell: bool, cap: int, reason: str = '') -> Passage:
    """A walk's passage from its completed steps (a walk past the cap is censored)."""
    if completed >= cap or not fell:
        return Passage(min(int(completed), int(cap)), False, '')
    return Passage(int(completed) + 1, True, reason)


def estimate(passages: Sequence[Passage], cap: int, confidence: float = 0.95) -> Mfpt:
    """The mean first passage time with its confidence interval (module docstring)."""
    if not passages:
        raise ValueError('no walks to estimate the steps to fall from')
    d = sum(1 for p in passages if p.fell)
    e = sum(int(p.steps) for p in passages)
    a = 1.0 - confidence
    lower = 2.0 * e / chi2.ppf(1.0 - a / 2.0, 2 * d + 2)
    upper = 2.0 * e / chi2.ppf(a / 2.0, 2 * d) if d > 0 else None
    return Mfpt(e / d if d else None, float(lower), None if upper is None else float(upper),
                len(passages), d, len(passages) - d, e, int(cap), confidence)


def passive_passage(params, gait, sigma: float, seed: int, cap: int) -> Passage:
    """The passive walker from its gait on rough ground until a fall or ``cap`` steps."""
    from walker_sim.core.disturbance import Disturbance
    from walker_sim.loop import disturbed, stride_map
    dw = disturbed.walk(params, stride_map.full_state(gait.z), cap // 2 + 2,
                        Disturbance(rough=float(sigma), seed=int(seed)), period_hint=gait.T)
    return passage(len(dw.steps), not dw.walks, cap, dw.reason)


def coupled_passage(fp, sigma: float, seed: int, cap: int) -> Passage:
    """The CPG walker (continuous coupling) from its fixed point ``fp`` on rough ground
    until a fall or ``cap`` steps (their time on the gait, and a stride)."""
    from walker_sim.core.disturbance import Disturbance
    from walker_sim.loop.continuous_disturbed import run_from_fixed_point
    duration = (cap / 2.0 + 1.5) * fp.stride.T
    res = run_from_fixed_point(fp, duration, Disturbance(rough=float(sigma), seed=int(seed)))
    return passage(len(res.steps or []), not res.walks, cap, res.reason)


@dataclasses.dataclass
class Recovery:
    recovered: bool
    strides: Optional[int]          # strides from the disturbance's to the one back
    extra_E_m: Optional[float]      # J/(kg m), 0 for the passive walker
    extra_E_exp: Optional[float]    # J
    tol: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def recovery(strides: List, from_stride: int, T: float, S: float, E_exp: float = 0.0,
             mass: float = 1.0, tol: float = RECOVERY_TOL, energy: bool = True) -> Recovery:
    """Recovery of a walk's ``strides`` (each with T, S and, when ``energy``, E_exp)
    after a disturbance at stride ``from_stride`` (module docstring)."""
    def back(st):
        return abs(st.T - T) <= tol * T and abs(st.S - S) <= tol * S
    n = len(strides)
    last_off = None
    for k in range(from_stride, n):
        if not back(strides[k]):
            last_off = k
    if last_off is not None and last_off >= n - 1:
        return Recovery(False, None, None, None, tol)
    back_at = from_stride if last_off is None else last_off + 1
    if not energy:
        return Recovery(True, back_at - from_stride, 0.0, 0.0, tol)
    extra = sum(strides[k].E_exp - E_exp for k in range(from_stride, back_at + 1))
    return Recovery(True, back_at - from_stride, extra / (mass * S), float(extra), tol)


def fixed_point_of(cfg, z, spacing, rtol: Optional[float] = None,
                   interpolation: str = 'cubic'):
    """A :class:`coupled_newton.FixedPoint` stand-in for a gait's state z (a chain state
    of ``paper.closed_loop_points``): the map evaluated once at z for the stride."""
    import numpy as np

    from walker_sim.loop import coupled_newton as cn
    from walker_sim.loop.coupled_stride_map import MAP_RTOL, CoupledStrideMap
    rtol = MAP_RTOL if rtol is None else rtol
    smap = CoupledStrideMap(cfg, spacing, rtol, interpolation=interpolation)
    z = np.asarray(z, float)
    ms = smap.stride(z)
    res = float(np.max(np.abs((ms.z_end - z) / smap.layout.scales(z))))
    if not math.isfinite(res):
        raise ValueError('the gait state does not walk')
    return cn.FixedPoint(z, ms, smap.layout.scales(z), res, 0, config=cfg,
                         layout=smap.layout, rtol=rtol, interpolation=interpolation)
