"""The safety supervisor on the side that applies the hip torque (pure: no ROS import).

walker_sim stands in for the hardware driver, so it is where commands are judged before
they reach a joint, as ros2_control's resource manager and joint_limits sit between the
controllers and the actuators. Per hip and per control period, in this order:

1. **Refusal at the door** (:meth:`SafetySupervisor.check_command`): a command whose
   effort is not finite, whose |M| exceeds ``max_command``, or that is stamped for the
   wrong period (its header stamp is not its step's time, it claims a sample the walker
   has not published yet, its lead step - feedback_step is not the pipeline's N, or it
   repeats a period already queued) is refused, counted by reason and never applied. A
   well-formed command on a topic with an unexpected publisher (``publisher_ok``) is
   refused the same way (wrong_publisher).
2. **Command watchdog** (:meth:`watchdog`): a hip whose last fresh command is older than
   ``cmd_timeout`` (steady clock) is tripped: ``on_timeout = zero`` applies no torque on
   that hip (the passive walker), ``hold`` keeps the last command. A fresh command
   releases it. Both moments are events.
3. **Latched safe states**: an emergency stop or a detected fall applies zero torque on
   both hips until :meth:`reset` (a fall never resets: the run ends). ``stop_category``
   1 makes the emergency stop and a watchdog trip (``on_timeout = zero``) a controlled
   stop instead: each hip is braked by the damping law of ``core.controlled_stop``
   (within ``max_effort``) until it is at rest or ``brake_time`` passed, then zero. The
   fall latch is always category 0 (a falling walker is not braked by its hips).
4. **Limits** (:meth:`limit`): the hard clamp |M| <= ``max_effort``; the soft range of
   motion on theta by the soft-limit law of ros2_control's joint_limits (see
   :func:`soft_effort_bounds`); and the rate limit |dM/dt| <= ``max_effort_rate``. Each
   clamp that changed a value is counted per hip and kind. A safe-state zero is not rate
   limited: dropping the torque is what the passive walker is built for.

Defaults are chosen so that a healthy run never reaches a limit (the paper's gaits have
|M| < 0.1 N m, |dM/dt| < 2 N m/s, |theta| < 0.35 rad, hip height > 0.95 l): a healthy
run applies exactly the commands it would without the supervisor, bit for bit (when no
clamp acts, the value passes through unchanged).

Fall detection (:meth:`fall_check`), from what the model shows before a fall: the hip
sinks (below ``fall_hip_fraction`` times the leg length), a leg swings past
``fall_leg_angle``, or a stance foot slides faster than ``fall_foot_slip`` (the ground
springs let a stance foot creep by millimetres per second in a gait; sliding at
decimetres per second means the foot lost its grip).

Times are seconds of a steady clock passed in by the caller; the supervisor has no clock.
"""

import dataclasses
import math
from typing import Dict, List, Optional, Tuple

from cpgwalk_common.schema import param, validate
from walker_sim.core.controlled_stop import Brake

ON_TIMEOUT = ('zero', 'hold')
#: refusal reasons, as counted and reported
REFUSALS = ('non_finite', 'out_of_range', 'wrong_stamp', 'wrong_publisher', 'duplicate')
#: clamp kinds, as counted and reported
CLAMPS = ('effort', 'soft_limit', 'rate')


@dataclasses.dataclass(frozen=True)
class SafetyParams:
    """Parameters of walker_sim's safety supervisor (README: "Deploying", "Safety")."""

    cmd_timeout: float = param(
        0.01, 's', 'Command watchdog: a hip whose last fresh command is older than this '
        '(steady clock) is tripped (realtime); lockstep keeps waiting and reports it.',
        0.0, 60.0, low_open=True, live=True)
    on_timeout: str = param('zero', '-', 'What a tripped hip applies: zero torque (the '
                            'passive walker) or the last command held.',
                            choices=ON_TIMEOUT, live=True)
    max_effort: float = param(5.0, 'N m', 'Hard clamp of the applied hip moment |M|.', 0.0,
                              1e4, low_open=True, live=True)
    max_effort_rate: float = param(1000.0, 'N m/s', 'Rate limit of the applied hip moment '
                                   '|dM/dt| per joint.', 0.0, 1e9, low_open=True, live=True)
    max_command: float = param(100.0, 'N m', 'A command with |M| above this is refused as '
                               'out of range (not clamped, not applied).', 0.0, 1e6,
                               low_open=True, live=True)
    soft_theta_min: float = param(-1.0, 'rad', 'Soft range of motion: lower leg angle.',
                                  -3.2, 3.2)
    soft_theta_max: float = param(1.0, 'rad', 'Soft range of motion: upper leg angle.',
                                  -3.2, 3.2)
    soft_k_position: float = param(50.0, '1/s', 'Soft limit law: velocity allowed per radian '
                                   'of distance to the soft limit.', 0.0, 1e6)
    soft_k_velocity: float = param(10.0, 'N m s/rad', 'Soft limit law: torque bound per '
                                   'rad/s above the allowed velocity.', 0.0, 1e6)
    soft_max_velocity: float = param(100.0, 'rad/s', 'Soft limit law: the joint\'s velocity '
                                     'limit.', 0.0, 1e6, low_open=True)
    command_publisher: str = param('cpg_{leg}', '-', 'The only node allowed to publish a '
                                   'hip\'s commands ({leg}: right or left); empty: any node, '
                                   'as long as it is the only publisher on the topic.')
    fall_hip_fraction: float = param(0.88, '-', 'Fall: the hip below this fraction of the '
                                     'leg length (0: off).', 0.0, 1.0)
    fall_leg_angle: float = param(1.2, 'rad', 'Fall: a leg angle |theta| above this.', 0.0,
                                  3.2, low_open=True)
    fall_foot_slip: float = param(0.5, 'm/s', 'Fall: a stance foot sliding faster than '
                                  'this.', 0.0, 100.0, low_open=True)
    stop_category: int = param(0, '-', 'Stop category (IEC 60204-1) of the emergency '
                               'stop and of a watchdog trip with on_timeout zero: 0 zero '
                               'torque at once; 1 a controlled stop, a damping moment within '
                               'max_effort until the hip is at rest (brake_velocity) or '
                               'brake_time passed, then zero. A fall is always 0.', 0, 1,
                               live=True)
    brake_gain: float = param(0.5, 'N m s/rad', 'Stop category 1: damping c of the braking '
                              'moment tau = -c omega on each hip (clamped to max_effort).',
                              0.0, 1e3, low_open=True, live=True)
    brake_velocity: float = param(0.05, 'rad/s', 'Stop category 1: a hip with |omega| below '
                                  'this is at rest, and its brake ends (zero torque).', 0.0,
                                  100.0, low_open=True, live=True)
    brake_time: float = param(1.0, 's', 'Stop category 1: a brake ends after this long '
                              'even when the hip is not at rest (zero torque).', 0.0, 60.0,
                              low_open=True, live=True)

    def __post_init__(self):
        validate(self)
        if not self.soft_theta_min < self.soft_theta_max:
            raise ValueError('soft_theta_min = %r must be below soft_theta_max = %r'
                             % (self.soft_theta_min, self.soft_theta_max))


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def soft_effort_bounds(theta: float, omega: float, p: SafetyParams) -> Tuple[float, float]:
    """(lo, hi) bounds on the generalized force on theta [N m], the soft-limit law of
    joint_limits: the allowed velocity falls linearly to zero at each soft limit (slope
    ``soft_k_position``, capped at ``soft_max_velocity``), and the torque is bounded by
    ``soft_k_velocity`` times the distance of omega from that allowed velocity (capped at
    ``max_effort``). Deep inside the range both bounds are +-max_effort."""
    vmax = p.soft_max_velocity
    v_lo = _clamp(-p.soft_k_position * (theta - p.soft_theta_min), -vmax, vmax)
    v_hi = _clamp(-p.soft_k_position * (theta - p.soft_theta_max), -vmax, vmax)
    e = p.max_effort
    lo = _clamp(-p.soft_k_velocity * (omega - v_lo), -e, e)
    hi = _clamp(-p.soft_k_velocity * (omega - v_hi), -e, e)
    return lo, hi


@dataclasses.dataclass
class HipState:
    """What the supervisor keeps per hip."""

    last_fresh: float = math.nan      # steady time of the last fresh command [s]
    tripped: bool = False
    applied: float = 0.0              # M applied over the last period [N m]
    pipeline_started: bool = False    # a sample-based command was accepted
    clamps: Dict[str, int] = dataclasses.field(
        default_factory=lambda: {c: 0 for c in CLAMPS})
    trips: int = 0
    brake: Optional[Brake] = None     # the controlled stop under way (category 1)
    brakes: int = 0                   # controlled stops ended
    brake_peak: float = 0.0           # largest |braking moment| of any stop [N m]


@dataclasses.dataclass(frozen=True)
class Event:
    """A moment worth publishing: kind 'tripped', 'accepted_again', 'emergency_stop',
    'reset', 'fall', 'braked' (a controlled stop ended); leg '' for both."""

    kind: str
    leg: str
    t: float          # steady time [s]
    text: str


class SafetySupervisor:
    """Judges and limits the hip commands (see the module docstring).

    :param params: the limits.
    :param control_period: h [s] (the rate limit per period is max_effort_rate * h).
    :param leg_length: l [m] (fall height).
    :param hip_moment_sign: generalized force on theta_j per unit M_j.
    """

    def __init__(self, params: SafetyParams, control_period: float, leg_length: float,
                 hip_moment_sign: float = -1.0, legs=('right', 'left')):
        self.p = params
        self.h = float(control_period)
        self.leg_length = float(leg_length)
        self.sign = float(hip_moment_sign)
        self.legs = tuple(legs)
        self.hips = {leg: HipState() for leg in self.legs}
        self.refused = {leg: {r: 0 for r in REFUSALS} for leg in self.legs}
        self.estopped = False
        self.fallen: Optional[str] = None     # the reason, once latched
        self.armed = False
        self.lookahead: Optional[int] = None  # N [periods], learnt from the commands
        self.events: List[Event] = []         # from limit(): see take_events

    def set_params(self, params: SafetyParams) -> None:
        self.p = params

    # -- 1. at the door -------------------------------------------------------------------
    def check_command(self, leg: str, step: int, effort: float, stamp_ns: int, h_ns: int,
                      feedback_step: int, from_sample: bool, last_sample: int,
                      queued: bool, publisher_ok: bool = True) -> Optional[str]:
        """None to accept, or the refusal reason (counted). ``from_sample``: the command
        says it was computed from a sample (else it is one of the defined history's);
        ``last_sample``: the last sample period the walker published; ``queued``: a
        command for (leg, step) is queued; ``publisher_ok``: the topic's publisher is the
        expected one (the content is judged first, so a rogue's NaN counts as non_finite).
        The pipeline depth N is learnt from the first
        accepted sample-based command."""
        why = None
        lookahead = self.lookahead
        if not math.isfinite(effort):
            why = 'non_finite'
        elif abs(effort) > self.p.max_command:
            why = 'out_of_range'
        elif stamp_ns != step * h_ns or step < 0:
            why = 'wrong_stamp'
        elif from_sample and (feedback_step > last_sample or feedback_step < 0
                              or (lookahead is not None
                                  and step - feedback_step != lookahead)):
            why = 'wrong_stamp'
        elif not from_sample and (self.hips[leg].pipeline_started
                                  or (lookahead is not None and step >= lookahead)):
            why = 'wrong_stamp'          # history commands come only before the pipeline
        elif not publisher_ok:
            why = 'wrong_publisher'
        elif queued:
            why = 'duplicate'
        if why is None:
            if from_sample:
                self.hips[leg].pipeline_started = True
                if self.lookahead is None:
                    self.lookahead = step - feedback_step
            return None
        self.refused[leg][why] += 1
        return why

    def refuse(self, leg: str, why: str) -> None:
        """Count a refusal decided outside (an unexpected publisher)."""
        self.refused[leg][why] += 1

    # -- 2. the watchdog ------------------------------------------------------------------
    def arm(self, now: float) -> None:
        """Start watching (the loop closed): every hip counts as fresh at ``now``."""
        self.armed = True
        for hs in self.hips.values():
            hs.last_fresh = now

    def watchdog(self, leg: str, fresh: bool, now: float) -> Optional[Event]:
        """The hip got a fresh command for this period (or not) at steady time ``now``;
        an event when it trips or is released."""
        hs = self.hips[leg]
        if not self.armed:
            return None
        if fresh:
            hs.last_fresh = now
            if hs.tripped:
                hs.tripped = False
                return Event('accepted_again', leg, now, 'hip %s: commands accepted again'
                             % leg)
            return None
        if not hs.tripped and now - hs.last_fresh > self.p.cmd_timeout:
            hs.tripped = True
            hs.trips += 1
            return Event('tripped', leg, now, 'hip %s: no fresh command for %.4f s (> '
                         'cmd_timeout = %g s): %s' % (
                             leg, now - hs.last_fresh, self.p.cmd_timeout,
                             self.stop_text() if self.p.on_timeout == 'zero'
                             else 'holding the last command'))
        return None

    # -- 3. latched safe states -----------------------------------------------------------
    def emergency_stop(self, now: float) -> Event:
        self.estopped = True
        return Event('emergency_stop', '', now, 'emergency stop: %s on both hips, '
                     'latched until reset' % self.stop_text())

    def stop_text(self) -> str:
        """What a stop applies, in words."""
        if self.p.stop_category == 1:
            return ('a controlled stop (category 1: braking within %g N m to rest, then zero '
                    'torque)' % self.p.max_effort)
        return 'zero torque'

    def safe_to_release(self, hip_fraction: float, th_r: float, th_l: float
                        ) -> Tuple[bool, str]:
        """Whether a reset may release: no fall latched, no hip tripped (both get fresh
        commands), and the walker inside the fall limits."""
        if self.fallen is not None:
            return False, 'a fall is latched (%s); restart the run' % self.fallen
        tripped = [leg for leg, hs in self.hips.items() if hs.tripped]
        if tripped:
            return False, ('hip %s gets no fresh commands (watchdog tripped)'
                           % ', '.join(tripped))
        why = self._fall_reason(hip_fraction, th_r, th_l, 0.0)
        if why is not None:
            return False, 'the walker is outside its safe range: %s' % why
        return True, ''

    def reset(self, now: float, hip_fraction: float, th_r: float, th_l: float
              ) -> Tuple[bool, str, Optional[Event]]:
        ok, why = self.safe_to_release(hip_fraction, th_r, th_l)
        if not ok:
            return False, why, None
        was = self.estopped
        self.estopped = False
        return True, '', Event('reset', '', now, 'reset: %s' % (
            'emergency stop released' if was else 'nothing latched'))

    def _fall_reason(self, hip_fraction: float, th_r: float, th_l: float,
                     slip: float) -> Optional[str]:
        p = self.p
        if hip_fraction < p.fall_hip_fraction:
            return ('the hip sank to %.3f of the leg length (fall_hip_fraction = %g)'
                    % (hip_fraction, p.fall_hip_fraction))
        for leg, th in (('right', th_r), ('left', th_l)):
            if not abs(th) <= p.fall_leg_angle:
                return ('the %s leg angle %.3f rad is beyond fall_leg_angle = %g rad'
                        % (leg, th, p.fall_leg_angle))
        if slip > p.fall_foot_slip:
            return ('a stance foot slides at %.3f m/s (fall_foot_slip = %g m/s)'
                    % (slip, p.fall_foot_slip))
        return None

    def fall_check(self, now: float, y_hip: float, th_r: float, th_l: float,
                   slip: float) -> Optional[Event]:
        """Latch the fall state when the walker shows a fall; the event once."""
        if self.fallen is not None:
            return None
        why = self._fall_reason(y_hip / self.leg_length, th_r, th_l, slip)
        if why is None:
            return None
        self.fallen = why
        return Event('fall', '', now, 'fall detected: %s; zero torque latched' % why)

    # -- 4. limits ------------------------------------------------------------------------
    def limit(self, leg: str, m: float, theta: float, omega: float) -> float:
        """The moment to apply this period for the command ``m`` (after the watchdog);
        the hip at (theta [rad], omega [rad/s]) at the period's start."""
        hs = self.hips[leg]
        stop = self.estopped or (hs.tripped and self.p.on_timeout == 'zero')
        if stop and self.fallen is None and self.p.stop_category == 1:
            hs.applied = self._brake(leg, hs, omega)
            return hs.applied
        if stop or self.fallen is not None:
            hs.applied = 0.0
            return 0.0
        hs.brake = None             # released: a later stop brakes afresh
        p = self.p
        if hs.tripped:                  # hold
            m = hs.applied
        out = m
        e = p.max_effort
        if out > e or out < -e:
            out = _clamp(out, -e, e)
            hs.clamps['effort'] += 1
        lo, hi = soft_effort_bounds(theta, omega, p)
        tau = self.sign * out
        if tau < lo or tau > hi:
            out = self.sign * _clamp(tau, lo, hi)
            hs.clamps['soft_limit'] += 1
        step = p.max_effort_rate * self.h
        prev = hs.applied
        if out - prev > step or prev - out > step:
            out = _clamp(out, prev - step, prev + step)
            hs.clamps['rate'] += 1
        hs.applied = out
        return out

    def _brake(self, leg: str, hs: HipState, omega: float) -> float:
        """The controlled stop's moment M [N m] for this period (category 1); the end of
        the brake is an event (:meth:`take_events`)."""
        p = self.p
        if hs.brake is None:
            hs.brake = Brake(p.brake_gain, p.brake_velocity, p.brake_time, p.max_effort,
                             self.h)
        b = hs.brake
        if b.ended:
            return 0.0
        tau = b.step(omega)
        if b.ended:
            hs.brakes += 1
            hs.brake_peak = max(hs.brake_peak, b.peak)
            self.events.append(Event('braked', leg, math.nan, (
                'hip %s: controlled stop ended (%s) after %.3f s of braking, |omega| = '
                '%.4f rad/s, peak braking moment %.4f N m (max_effort %g): zero torque'
                % (leg, b.ended.replace('_', ' '), b.seconds, abs(omega), b.peak,
                   p.max_effort))))
        return tau / self.sign       # the generalized force tau = sign M

    def take_events(self) -> List[Event]:
        """The events the limits produced since the last call (a brake that ended)."""
        out, self.events = self.events, []
        return out

    # -- reporting ------------------------------------------------------------------------
    def counts(self) -> Dict[str, float]:
        """Flat counters for diagnostics: refused_<reason>_<leg>, clamp_<kind>_<leg>,
        trips_<leg>, and the totals refused and clamped; with stop category 1 also
        brakes_<leg> and brake_peak_<leg> (the largest braking moment [N m])."""
        out = {}
        for leg in self.legs:
            for r, n in self.refused[leg].items():
                out['refused_%s_%s' % (r, leg)] = n
            for c, n in self.hips[leg].clamps.items():
                out['clamp_%s_%s' % (c, leg)] = n
            out['trips_%s' % leg] = self.hips[leg].trips
            if self.p.stop_category == 1:     # (category 0 reports as before)
                out['brakes_%s' % leg] = self.hips[leg].brakes
                out['brake_peak_%s' % leg] = self.hips[leg].brake_peak
        out['refused'] = sum(sum(d.values()) for d in self.refused.values())
        out['clamped'] = sum(sum(hs.clamps.values()) for hs in self.hips.values())
        return out

    def state_text(self) -> str:
        if self.fallen is not None:
            return 'fallen'
        if self.estopped:
            return 'emergency_stop'
        tripped = [leg for leg, hs in self.hips.items() if hs.tripped]
        return 'tripped:' + ','.join(tripped) if tripped else 'ok'


def stance_slip(vx_hip: float, theta: float, omega: float, leg_length: float) -> float:
    """Horizontal speed of a foot [m/s] (foot x = x_hip + l sin theta, Eq. B.2)."""
    return abs(vx_hip + leg_length * math.cos(theta) * omega)


EVENT_KINDS: List[str] = ['tripped', 'accepted_again', 'emergency_stop', 'reset', 'fall',
                          'braked']
