"""The controlled stop (stop category 1, core.controlled_stop) and how the safety
supervisor applies it: pure, no ROS."""

import math

from hypothesis import given, settings, strategies as st
import pytest

from walker_sim.core.controlled_stop import AT_REST, TIME_LIMIT, Brake, braking_moment
from walker_sim.core.safety import SafetyParams, SafetySupervisor

finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(omega=finite, gain=st.floats(1e-6, 1e3), limit=st.floats(1e-6, 1e4))
def test_the_braking_moment_only_takes_energy_out_and_stays_within_the_limit(omega, gain,
                                                                           limit):
    tau = braking_moment(omega, gain, limit)
    assert abs(tau) <= limit
    assert tau * omega <= 0.0                   # power into the joint: never positive
    if abs(gain * omega) <= limit:
        assert tau == -gain * omega             # plain damping inside the limit


def swing(gain, max_effort, rest=0.05, time_limit=2.0, h=1e-3, omega0=2.0, theta0=0.0):
    """A swinging leg (point foot of 0.04 kg on a 1 m leg, hip fixed) braked from
    (theta0, omega0): semi-implicit Euler at h; the (omega, tau) of every period and
    the brake."""
    inertia, mgl = 0.04, 0.04 * 9.81
    b = Brake(gain, rest, time_limit, max_effort, h)
    th, om, out = theta0, omega0, []
    for _ in range(int(time_limit / h) + 2):
        tau = b.step(om)
        out.append((om, tau))
        om += h * (-mgl * math.sin(th) + tau) / inertia
        th += h * om
    return out, b


def test_a_swinging_leg_is_braked_to_rest_within_the_effort_limit():
    out, b = swing(gain=0.5, max_effort=5.0)
    assert b.ended == AT_REST and 0.0 < b.seconds < 1.0
    braking = [(om, tau) for om, tau in out[:b.periods]]
    assert all(abs(tau) <= 5.0 and tau * om <= 0.0 for om, tau in braking)
    assert all(tau == 0.0 for _, tau in out[b.periods:])       # then zero, for good
    assert abs(out[b.periods][0]) < 0.05                       # at rest when it ended
    assert b.peak == pytest.approx(0.5 * 2.0)


def test_a_tight_effort_limit_saturates_the_brake_and_it_still_ends():
    out, b = swing(gain=10.0, max_effort=0.05)
    assert b.peak == 0.05                                      # the clamp held
    assert all(abs(tau) <= 0.05 for _, tau in out)
    assert b.ended in (AT_REST, TIME_LIMIT)
    # a brake that cannot stop the leg in time ends at the time limit, then zero
    out, b = swing(gain=1e-3, max_effort=5.0, time_limit=0.2)
    assert b.ended == TIME_LIMIT and b.periods == 200
    assert all(tau == 0.0 for _, tau in out[200:])


def test_stronger_braking_comes_to_rest_sooner():
    times = [swing(gain=g, max_effort=5.0)[1].seconds for g in (0.1, 0.2, 0.4)]
    assert times[0] > times[1] > times[2]


def sup(**kw):
    return SafetySupervisor(SafetyParams(**kw), 1e-3, 1.0, -1.0)


def test_category_0_is_zero_torque_at_once_as_before():
    s = sup()
    assert s.p.stop_category == 0
    s.emergency_stop(0.0)
    assert s.limit('right', 0.03, 0.1, 2.0) == 0.0
    assert not s.take_events() and 'brakes_right' not in s.counts()


def test_category_1_brakes_each_hip_on_its_own_velocity_then_zero():
    s = sup(stop_category=1, brake_gain=0.5, brake_velocity=0.05)
    ev = s.emergency_stop(0.0)
    assert 'controlled stop' in ev.text
    # M = tau / sign with tau = -c omega: sign -1, so M = c omega
    assert s.limit('right', 0.03, 0.1, 2.0) == pytest.approx(1.0)
    assert s.limit('left', 0.03, 0.1, -0.4) == pytest.approx(-0.2)
    assert s.limit('right', 0.03, 0.1, 100.0) == 5.0            # within max_effort
    assert s.limit('right', 0.03, 0.1, 0.01) == 0.0             # at rest: the brake ends
    [end] = s.take_events()
    assert end.kind == 'braked' and end.leg == 'right' and 'at rest' in end.text
    assert s.limit('right', 0.03, 0.1, 2.0) == 0.0              # and stays zero
    assert s.limit('left', 0.03, 0.1, -0.4) != 0.0              # the left hip still brakes
    assert s.counts()['brakes_right'] == 1 and s.counts()['brake_peak_right'] == 5.0


def test_a_fall_overrides_the_brake_and_a_reset_releases_it():
    s = sup(stop_category=1)
    s.emergency_stop(0.0)
    assert s.limit('right', 0.03, 0.1, 2.0) != 0.0
    assert s.fall_check(0.0, 0.5, 0.0, 0.0, 0.0) is not None    # the hip sank: a fall
    assert s.limit('right', 0.03, 0.1, 2.0) == 0.0              # category 0 for a fall
    s = sup(stop_category=1)
    s.emergency_stop(0.0)
    s.limit('right', 0.03, 0.1, 2.0)
    ok, _, _ = s.reset(0.0, 1.0, 0.0, 0.0)
    assert ok and s.limit('right', 0.03, 0.1, 2.0) == 0.03      # the command again


def test_a_watchdog_trip_brakes_with_category_1_but_hold_still_holds():
    s = sup(stop_category=1, cmd_timeout=0.01)
    s.arm(0.0)
    ev = s.watchdog('left', False, 0.02)
    assert ev.kind == 'tripped' and 'controlled stop' in ev.text
    assert s.limit('left', 0.03, 0.0, 1.0) == pytest.approx(0.5)
    assert s.limit('right', 0.03, 0.0, 1.0) == 0.03             # the other hip is fine
    s.watchdog('left', True, 0.03)                              # a fresh command again
    assert s.limit('left', 0.03, 0.0, 1.0) == 0.03
    s = sup(stop_category=1, on_timeout='hold', cmd_timeout=0.01)
    s.arm(0.0)
    s.limit('left', 0.03, 0.0, 1.0)
    s.watchdog('left', False, 0.02)
    assert s.limit('left', 0.07, 0.0, 1.0) == 0.03              # held, not braked


@pytest.mark.parametrize('bad', [{'stop_category': 3}, {'stop_category': -1},
                                 {'brake_gain': 0.0}, {'brake_velocity': math.nan},
                                 {'brake_time': 0.0}])
def test_bad_stop_parameters_are_refused(bad):
    with pytest.raises(ValueError, match=list(bad)[0]):
        SafetyParams(**bad)
