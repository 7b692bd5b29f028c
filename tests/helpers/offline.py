"""Offline computations several test modules compare with."""


def passive_walk(rtol, duration=6.0, **opts):
    """Passive walking at K_h = 10 on 2.6e-3 rad from the default start, ``duration``
    seconds with these Radau options: the last stride's (T, S), the ground dissipation
    W_g, the change of mechanical energy, and the integrator's counters."""
    import numpy as np
    from walker_sim.core import walker_model as wm
    from walker_sim.core.radau import Radau
    from walker_sim.core.walker_model import WalkerModel
    from walker_sim.core.walker_params import WalkerParams
    from walker_sim.loop.passive_gait import default_initial_state
    params = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)
    model = WalkerModel(params)
    p = model.param_vector()
    y0, _, _ = default_initial_state(params)
    integ = Radau(model, rtol=rtol, log_capacity=10000, **opts)
    integ.reset(0.0, y0, p)
    integ.s[wm.G_SECTION] = 1.0
    res = integ.advance(duration, p)
    assert res.status == 0, res.message
    up = [(t, y) for t, i, d, y in zip(res.event_t, res.event_index, res.event_dir,
                                       res.event_y) if i == wm.G_SECTION and d > 0]
    (t0, ya), (t1, yb) = up[-2], up[-1]
    e = float(np.sum(model.energy(integ.y, p)) - np.sum(model.energy(y0, p)))
    return t1 - t0, yb[wm.X_H] - ya[wm.X_H], integ.y[wm.W_GROUND], e, integ.stats()
