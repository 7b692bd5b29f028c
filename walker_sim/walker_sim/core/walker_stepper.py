"""The walker advanced one control period at a time: what the walker_sim node runs.

Pure (no ROS). The offline sampled closed loop's per-period path
(``loop.sampled.run_sampled(..., reference=True)``) uses this same class, so the node graph
in lockstep and the offline model compute the same numbers.
"""

from typing import List, NamedTuple, Tuple

import numpy as np

from walker_sim.core import walker_model as wm
from walker_sim.core.radau import Radau
from walker_sim.core import radau_status
from walker_sim.core.radau_status import ST_DONE
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams


class PeriodResult(NamedTuple):
    """What one control period did (a NamedTuple: one is made every period)."""

    status: int                 # integrator status (radau_status; ST_DONE: period end)
    crossings: List[Tuple[float, int, np.ndarray]]   # (t, direction, state) on the section

    @property
    def message(self) -> str:
        return radau_status.message(self.status)

    @property
    def ok(self) -> bool:
        return self.status == ST_DONE


#: the run length [periods] from which the bound integrator pays for its compilation:
#: about 5 s of a core against some 25 us a call less than the cached integrator's
#: compiled entry (`cpgwalk bench --stepper`: 2e5 to 8e5 periods on this host)
BOUND_MIN_PERIODS = 300_000


def pays_to_bind(periods) -> bool:
    """Whether a run of ``periods`` calls (None: open-ended) should use the bound
    integrator (``WalkerStepper(bound=...)``)."""
    return periods is None or periods >= BOUND_MIN_PERIODS


class WalkerStepper:
    """The walker state at t_k = k h and one method to integrate it over [t_k, t_{k+1})
    with the hip inputs held (generalized forces tau_j on theta_j [N m])."""

    def __init__(self, params: WalkerParams, control_period: float, y0, rtol: float = 1e-8,
                 fall_height: float = None, bound: bool = True):
        if not (control_period > 0.0):
            raise ValueError('control_period = %r must be positive' % (control_period,))
        self.h = float(control_period)
        self.k = 0
        self._fall = fall_height
        self.model = WalkerModel(params, fall_height)
        self.params = params
        self.p = self.model.param_vector()
        # bound: the integrator compiled with the walker's functions in it, about 25 us a
        # call here, but compiled anew in every process (numba cannot cache it; about 5 s
        # of a core). Not bound: the disk-cached integrator with the functions as
        # arguments, called at its compiled entry (about 50 us a call; 0.3 ms through
        # numba's dispatcher). The same steps to the bit (tests/test_speed.py); bound
        # pays off after about BOUND_MIN_PERIODS calls (`cpgwalk bench --stepper`).
        self.integ = Radau(self.model, rtol=rtol, bound=bound)
        self.integ.reset(0.0, np.asarray(y0, float), self.p)

    @property
    def t(self) -> float:
        return self.k * self.h

    @property
    def y(self) -> np.ndarray:
        return self.integ.y

    def leg_sample(self):
        """(theta_r, omega_r, theta_l, omega_l) at t_k [rad, rad/s]."""
        y = self.integ.y
        return y[wm.TH_R], y[wm.OM_R], y[wm.TH_L], y[wm.OM_L]

    def set_params(self, params: WalkerParams) -> None:
        """New walker parameters (slope, K_h live) from the next period on."""
        if not isinstance(params, WalkerParams):
            raise TypeError('params must be a WalkerParams, got %r' % (type(params),))
        self.model = WalkerModel(params, self._fall)
        self.params = params
        tau = self.p[wm.P_TAU_R], self.p[wm.P_TAU_L]
        self.p = self.model.param_vector(*tau)

    def step(self, tau_r: float, tau_l: float) -> PeriodResult:
        """Integrate over [t_k, t_{k+1}) with tau held; k advances when it got there."""
        self.p[wm.P_TAU_R] = tau_r
        self.p[wm.P_TAU_L] = tau_l
        status, n_events = self.integ.advance_period((self.k + 1) * self.h, self.p)
        crossings = [(te, de, ye) for te, ie, de, ye in
                     self.integ.recorded_events(n_events, wm.G_SECTION)] if n_events else []
        if status == ST_DONE:
            self.k += 1
        return PeriodResult(status, crossings)
