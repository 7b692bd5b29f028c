"""Is the walker still walking? One classification of falls and stalls (pure, no ROS).

The passive stride simulator (``loop.stride_map``), the offline closed loop
(``loop.closed_loop``) and the walker_sim node all ask the same questions of a running
walk, and answer them here, with named outcomes:

* ``fall``: the hip went down through its fall height (the walker model's terminal event,
  integrator status ``ST_TERMINAL``);
* ``chattering``: switching events piled up (the integrator's Zeno guard, ``ST_EVENTS``):
  the feet bounce in place, the walker came to rest or rolls back;
* ``integration_failed``: any other integrator stop (step size underflow, non-finite
  state, step budget): the model left the region it can be integrated in;
* ``no_stride``: no upward section crossing for ``max_stride_time`` seconds while armed;
* ``backwards``: a stride ended behind the hip position where it began (S <= 0).

``walking`` is the outcome until one of these happens; the first verdict sticks.
"""

import dataclasses
import enum
from typing import Optional

from walker_sim.core import radau_status as rs
from walker_sim.core import walker_model as wm

#: Longest time without a completed stride before a walk counts as stalled [s]. The
#: slowest gaits of the paper take about 3.5 s per stride (K_h = 0 on shallow slopes).
DEFAULT_MAX_STRIDE_TIME = 10.0


class Outcome(str, enum.Enum):
    """How a walk ended (or ``WALKING``: it has not)."""

    WALKING = 'walking'
    FALL = 'fall'
    CHATTERING = 'chattering'
    INTEGRATION_FAILED = 'integration_failed'
    NO_STRIDE = 'no_stride'
    BACKWARDS = 'backwards'

    @property
    def kind(self) -> str:
        """The coarse class the results report: 'walking', 'fall' or 'stall'."""
        if self is Outcome.WALKING:
            return 'walking'
        return 'fall' if self is Outcome.FALL else 'stall'


@dataclasses.dataclass(frozen=True)
class Verdict:
    """Why and when a walk stopped."""

    outcome: Outcome
    t: float          # [s]
    reason: str       # one sentence, starting with the kind ('fall: ...', 'stall: ...')

    @property
    def kind(self) -> str:
        return self.outcome.kind


class GaitWatchdog:
    """Watches one walk: feed it the integrator's status after each advance and every
    section crossing; :attr:`verdict` is None while it walks.

    :param fall_height: the hip height of the model's fall event [m] (for the text).
    :param max_stride_time: longest time without an upward crossing while armed [s].
    """

    def __init__(self, fall_height: float,
                 max_stride_time: float = DEFAULT_MAX_STRIDE_TIME):
        if not (max_stride_time > 0.0):
            raise ValueError('max_stride_time = %r must be > 0 s' % (max_stride_time,))
        self.fall_height = float(fall_height)
        self.max_stride_time = float(max_stride_time)
        self.verdict: Optional[Verdict] = None
        self.armed = False
        self._t_armed = 0.0
        self._last_up = None        # (t, x_hip) of the last upward crossing

    @property
    def walking(self) -> bool:
        return self.verdict is None

    def arm(self, t: float, x_hip: Optional[float] = None) -> None:
        """Start judging strides from time t (the loop closed, or the walk started); with
        ``x_hip`` the hip position at t is the start of the first stride."""
        self.armed = True
        self._t_armed = float(t)
        if x_hip is not None:
            self._last_up = (float(t), float(x_hip))

    def _decide(self, outcome: Outcome, t: float, reason: str) -> Verdict:
        if self.verdict is None:
            self.verdict = Verdict(outcome, float(t), reason)
        return self.verdict

    def crossing(self, t: float, direction: int, x_hip: float) -> Optional[Verdict]:
        """A section crossing (direction +1: a stride ends) at time t with the hip at x."""
        if direction <= 0:
            return self.verdict
        prev = self._last_up
        self._last_up = (float(t), float(x_hip))
        if self.armed and prev is not None and x_hip <= prev[1]:
            return self._decide(Outcome.BACKWARDS, t, 'stall: the stride went backwards '
                                '(S = %.4f m)' % (x_hip - prev[1]))
        return self.verdict

    def status(self, status: int, t: float, y, signs=None) -> Optional[Verdict]:
        """The integrator stopped at time t in state y (walker layout, 13 or more states
        with the walker's first 8) with ``status`` (``radau_status.ST_*``); ``signs`` are
        its switch signs (for the stance flags in the chattering text)."""
        if status == rs.ST_TERMINAL:
            return self._decide(Outcome.FALL, t, 'fall: the hip dropped below %.2f m at '
                                't = %.3f s' % (self.fall_height, t))
        if status == rs.ST_EVENTS:
            extra = ''
            if signs is not None:
                right, left = wm.WalkerModel.stance_flags(signs)
                extra = '; stance flags right=%s left=%s' % (right, left)
            return self._decide(Outcome.CHATTERING, t, 'stall: chattering contact at t = '
                                '%.3f s (the walker came to rest or rolled back%s, hip '
                                'speed %.3f m/s)' % (t, extra, y[wm.VX_H]))
        if status < 0:
            return self._decide(Outcome.INTEGRATION_FAILED, t, 'integration stopped at t = '
                                '%.3f s: %s' % (t, rs.message(status)))
        if self.armed:
            ref = self._t_armed
            if self._last_up is not None:
                ref = max(ref, self._last_up[0])
            if t - ref >= self.max_stride_time - 1e-9:     # (1e-9: t0 + T - t0 < T)
                return self._decide(Outcome.NO_STRIDE, t, 'stall: no stride completed '
                                    'within %.1f s (t = %.3f s, hip speed %.3f m/s)'
                                    % (self.max_stride_time, t, y[wm.VX_H]))
        return self.verdict
