"""The controlled stop of one hip (IEC 60204-1 stop category 1), as pure functions.

A category 0 stop removes the hip torque at once: the leg swings on as a passive pendulum
until the ground catches it. A category 1 stop brakes first, with power, and removes it at
standstill. The braking law is viscous damping on the joint's own angular velocity, within
the effort limit:

    tau_b(omega) = clamp(-c omega, -M_max, +M_max)                                 (1)

where tau_b is the generalized force on the joint coordinate theta_j [N m] (positive
accelerates theta_j forward), c = ``brake_gain`` [N m s/rad] and M_max = ``max_effort``
[N m]. It brakes until the first period at whose start |omega| < ``brake_velocity``
(the hip is at rest) or ``brake_time`` has passed since the stop began; from then on the
hip gets zero torque, as in category 0. Eq. (1) only ever takes energy out of the joint
(tau_b omega <= 0), so the brake cannot make a swing worse, and |tau_b| <= M_max always.

Time is counted in control periods of the plant (period n of the brake lasts from n h to
(n + 1) h after the stop began): the brake acts on the joint in the plant's time, which is
the wall clock on hardware and in realtime mode, and sim time in lockstep, where the
brake is then deterministic.
"""

import dataclasses
import math

#: why a brake ended
AT_REST, TIME_LIMIT, NON_FINITE = 'at_rest', 'time_limit', 'non_finite'


def braking_moment(omega: float, gain: float, max_effort: float) -> float:
    """tau_b of Eq. (1) [N m] for the joint velocity omega [rad/s]."""
    tau = -gain * omega
    return max_effort if tau > max_effort else -max_effort if tau < -max_effort else tau


@dataclasses.dataclass
class Brake:
    """One hip's controlled stop from the period it began: :meth:`step` once per period.

    :param gain: c of Eq. (1) [N m s/rad].
    :param rest_velocity: the hip counts as at rest below this |omega| [rad/s].
    :param time_limit: brake at most this long [s].
    :param max_effort: M_max of Eq. (1) [N m].
    :param control_period: h [s].
    """

    gain: float
    rest_velocity: float
    time_limit: float
    max_effort: float
    control_period: float
    periods: int = 0            # periods braked so far
    ended: str = ''             # '' while braking, else AT_REST, TIME_LIMIT or NON_FINITE
    peak: float = 0.0           # largest |tau_b| applied [N m]

    def step(self, omega: float) -> float:
        """tau_b [N m] for this period, the joint at omega [rad/s] at its start; 0 once the
        brake has ended (and from the period it ends in)."""
        if self.ended:
            return 0.0
        if not math.isfinite(omega):      # no velocity to brake on: zero, as category 0
            self.ended = NON_FINITE
            return 0.0
        if abs(omega) < self.rest_velocity:
            self.ended = AT_REST
            return 0.0
        if self.periods * self.control_period >= self.time_limit - 1e-12:
            self.ended = TIME_LIMIT
            return 0.0
        self.periods += 1
        tau = braking_moment(omega, self.gain, self.max_effort)
        self.peak = max(self.peak, abs(tau))
        return tau

    @property
    def seconds(self) -> float:
        """How long it braked [s]."""
        return self.periods * self.control_period
