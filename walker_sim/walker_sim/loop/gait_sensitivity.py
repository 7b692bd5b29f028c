"""The Gait Sensitivity Norm of the passive walker's and the closed loop's gaits (pure).

The norm itself (the lifted system, the Lyapunov solve) is ``loop.gsn``; here are the
disturbed stride maps it differentiates and their coordinates x:

* passive (:func:`passive_gsn`): ``loop.disturbed.DisturbedStrideMap``, x the slow section
  coordinates [theta, omega_r, omega_l] with the stance foot's contact offsets held at the
  gait's (``stride_map.lift_slow``: the map is not differentiable in those on the scale of
  a finite difference, see ``loop.stride_map``; their multipliers are about zero);
  central differences of 1e-6 (rad, rad/s, m);
* closed loop (:func:`coupled_gsn`): ``loop.disturbed_coupled.DisturbedCoupledStrideMap``,
  the continuous coupling's stride map with the floor levels, x its state z without the
  walker's three contact coordinates (held the same way): the slow walker coordinates,
  both CPGs, the delay line; central differences of 1e-5 of the block scales
  (``SectionLayout.scales``) and 1e-5 m.
"""

import dataclasses
from typing import Dict, Optional

import numpy as np

from walker_sim.loop import gsn, stride_map
from walker_sim.loop.gsn import LiftedSystem, Outcome

#: central-difference steps of the passive map: slow coordinates and floor differences
PASSIVE_STEP = 1e-6
#: central-difference steps of the coupled map: in block scales, and the floor [m]
COUPLED_REL_STEP = 1e-5
COUPLED_E_STEP = 1e-5
#: the walker's contact coordinates in z (y_h, vx_h, vy_h), held at the gait's offsets
FAST = (0, 2, 3)


@dataclasses.dataclass
class GsnResult:
    """The GSN of one gait, its lifted system and what it cost."""

    norms: Optional[Dict[str, float]]     # None: the lifted system is not stable
    system: LiftedSystem
    strides: int                          # stride-map evaluations

    def as_dict(self) -> dict:
        d = dict(self.norms) if self.norms is not None else {k: None for k in gsn.INDICATORS}
        d['units'] = dict(gsn.UNITS)
        d['spectral_radius'] = self.system.spectral_radius
        d['strides_simulated'] = self.strides
        d['nominal'] = {name: [float(self.system.nominal[2 * i]),
                               float(self.system.nominal[2 * i + 1])]
                        for i, name in enumerate(gsn.INDICATORS)}
        return d


def _outcome(x, ms, t0=0.0) -> Outcome:
    return Outcome(np.asarray(x, float), ms.strike_r[0] - t0, ms.strike_l[0] - t0,
                   ms.strike_r[1], ms.strike_l[1], ms.T - t0, ms.S)


def passive_gsn(params, z, rtol: float = 1e-10) -> GsnResult:
    """The GSN of the passive gait through the section state z (a period-1 fixed point)."""
    from walker_sim.loop.disturbed import DisturbedStrideMap
    smap = DisturbedStrideMap(params, rtol=rtol)
    l = params.leg_length
    offsets = stride_map.contact_offsets(z, l)
    count = [0]

    def sim(s, e1, e2):
        count[0] += 1
        ms = smap(stride_map.lift_slow(s, offsets, l), e1, e2)
        return _outcome(stride_map.project_slow(ms.z_end), ms)

    s0 = stride_map.project_slow(z)
    base, J = gsn.linearise(sim, s0, [PASSIVE_STEP] * len(s0), PASSIVE_STEP)
    system = gsn.lifted_system(base, J)
    return GsnResult(gsn.gait_sensitivity(system), system, count[0])


def coupled_gsn(cfg, z, spacing=None, rtol=None, interpolation: str = 'cubic') -> GsnResult:
    """The GSN of the closed loop's gait through the fixed point z of the continuous
    coupling's stride map (``coupled_fixed_point``; the same spacing and interpolation)."""
    from walker_sim.loop.coupled_stride_map import MAP_RTOL
    from walker_sim.loop.disturbed_coupled import DisturbedCoupledStrideMap
    smap = DisturbedCoupledStrideMap(cfg, spacing, MAP_RTOL if rtol is None else rtol,
                                     interpolation=interpolation)
    z = np.asarray(z, float)
    l = cfg.walker.leg_length
    offsets = stride_map.contact_offsets(z[:6], l)
    keep = np.array([i for i in range(len(z)) if i not in FAST])
    count = [0]

    def full(x):
        zz = np.empty(len(z))
        zz[:6] = stride_map.lift_slow(x[[0, 1, 2]], offsets, l)
        zz[6:] = x[3:]
        return zz

    def sim(x, e1, e2):
        count[0] += 1
        ms = smap.disturbed_stride(full(x), e1, e2)
        return _outcome(ms.z_end[keep], ms)

    x0 = z[keep]
    steps = COUPLED_REL_STEP * smap.layout.scales(z)[keep]
    base, J = gsn.linearise(sim, x0, steps, COUPLED_E_STEP)
    system = gsn.lifted_system(base, J)
    return GsnResult(gsn.gait_sensitivity(system), system, count[0])
