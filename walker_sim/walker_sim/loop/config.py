"""What defines a closed-loop run and what it returns (pure data, no computation).

Couplings (see ``closed_loop``): ``sampled`` is what the node graph computes (period index
k, t_k = k h; the sample of period k gives each leg's command for period k + N, held over
[t_k, t_{k+1})); ``continuous`` is the paper's model (walker and CPGs as one stiff system,
the delayed leg state read from the integrator's own step polynomials).
"""

import dataclasses
import math
from typing import List, Optional

from cpg_controller.core.cpg_core import HIP_MOMENT_SIGN
from cpg_controller.core import cpg_params
from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core.gait_metrics import StrideMetrics
from walker_sim.core.gait_watchdog import DEFAULT_MAX_STRIDE_TIME
from walker_sim.core import walker_params
from walker_sim.core.walker_params import DEFAULT_SLOPE, WalkerParams

COUPLINGS = ('sampled', 'continuous')

#: The paper's default closed loop (Sect. 3.2): level ground, K_h = 10 N m/rad, g_p = 19.
PAPER_WALKER = walker_params.PAPER_RUN
PAPER_CPG = cpg_params.PAPER_RUN


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """Everything that defines a closed-loop run."""

    walker: WalkerParams = PAPER_WALKER
    cpg_right: CpgParams = PAPER_CPG
    cpg_left: CpgParams = PAPER_CPG
    coupling: str = 'sampled'
    control_period: float = 1e-3        # h [s] (sampled coupling; trace spacing otherwise)
    warmup: float = 20.0                # open-loop warm start [s]; 0 = cold start
    warmup_slope: float = DEFAULT_SLOPE        # slope of the passive gait during the warm start
    hip_moment_sign: float = HIP_MOMENT_SIGN   # generalized force on theta_j per unit M_j
    history: tuple = (0.0, 0.0)         # (theta, omega) of both legs before t = 0
    rtol: float = 1e-8                  # integrator tolerance
    max_stride_time: float = DEFAULT_MAX_STRIDE_TIME   # no stride for this long: stalled
    # each leg's reflex (cpg_controller.core.reflex.Reflex) beside its CPG, or None: the
    # CPG alone (sampled coupling only)
    reflex_right: Optional[object] = None
    reflex_left: Optional[object] = None

    def __post_init__(self):
        if self.coupling not in COUPLINGS:
            raise ValueError('coupling = %r; allowed: %s' % (self.coupling,
                                                             ', '.join(COUPLINGS)))
        if not (self.warmup >= 0.0 and math.isfinite(self.warmup)):
            raise ValueError('warmup = %r must be >= 0 s' % (self.warmup,))
        if self.hip_moment_sign not in (-1.0, 1.0):
            raise ValueError('hip_moment_sign must be -1 or +1')
        if self.cpg_right.tau_c != self.cpg_left.tau_c:
            raise ValueError('both CPGs must have the same tau_c')
        if self.has_reflex and self.coupling != 'sampled':
            raise ValueError('the reflex runs in the sampled coupling only (for now)')
        # the warm-up must end on a control period (the graph switches there)
        n = self.warmup / self.control_period
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):
            raise ValueError('warmup = %g s is not a whole number of control periods' %
                             self.warmup)

    @property
    def has_reflex(self) -> bool:
        """A reflex is on at either leg."""
        return any(r is not None and r.on for r in (self.reflex_right, self.reflex_left))

    @property
    def warmup_walker(self) -> WalkerParams:
        """The walker during the warm start: the run's, on ``warmup_slope``."""
        return dataclasses.replace(self.walker, slope=self.warmup_slope)

    @property
    def start_walker(self) -> WalkerParams:
        """The walker at t = 0: on the warm-start slope, or the run's for a cold start."""
        return self.warmup_walker if self.warmup > 0 else self.walker


@dataclasses.dataclass
class LoopResult:
    """What a closed-loop run did."""

    config: LoopConfig
    strides: List[StrideMetrics]
    walks: bool
    kind: str                   # 'walking', 'fall' or 'stall'
    reason: str
    t_end: float                # [s]
    t_closed: float             # when the loop closed [s]
    converged: bool
    trace: Optional[dict] = None   # arrays t, theta_r/l, omega_r/l, M_r/l at period spacing
    stats: Optional[dict] = None
    outcome: str = 'walking'    # the watchdog's named outcome (core.gait_watchdog.Outcome)
    steps: Optional[list] = None   # core.steps.Step per step, when asked for
    floor_differences: Optional[list] = None   # floor-height difference per footfall [m]

    @property
    def last(self) -> Optional[StrideMetrics]:
        return self.strides[-1] if self.strides else None
