"""Continuation of a passive gait across parameters, in one process (no Dask).

Follows a period-1 fixed point of the passive stride map (``loop.stride_map``) from one
(slope, K_h) to another by Newton steps along the straight line between them
(``scripts/make_gait_table.py`` builds the gait table of ``loop.gait_table`` with it).
A sweep's :class:`~walker_sim.sweep.items.Chain` is the same idea spread over workers.
"""

import dataclasses

import numpy as np

from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop.stride_map import GaitError, PeriodicGait, StrideMap
from walker_sim.loop.stride_map import find_passive_fixed_point


def continue_gait(params_from: WalkerParams, params_to: WalkerParams, z0, steps: int = 8,
                  rtol: float = 1e-10, min_fraction: float = 1.0 / 256) -> PeriodicGait:
    """Follow a period-1 gait from params_from (where z0 is near its fixed point) to
    params_to by Newton steps along the straight line between the two parameter sets,
    halving the step where Newton fails."""
    names = ('slope', 'hip_stiffness')
    a = np.array([getattr(params_from, n) for n in names])
    b = np.array([getattr(params_to, n) for n in names])
    lam, dlam = 0.0, 1.0 / steps
    z = np.asarray(z0, float)
    gait = None
    while lam < 1.0:
        trial = min(1.0, lam + dlam)
        vals = a + trial * (b - a)
        pr = dataclasses.replace(params_to, **dict(zip(names, map(float, vals))))
        try:
            gait = find_passive_fixed_point(StrideMap(pr, rtol=rtol), z)
        except GaitError:
            dlam *= 0.5
            if dlam < min_fraction:
                raise GaitError('continuation lost the gait at slope %.4g, K_h %.4g'
                                % tuple(vals))
            continue
        z = gait.z
        lam = trial
        dlam = min(1.0 / steps, dlam * 1.5)
    return gait
