"""The core pieces the walker side applies: the gait watchdog and the command buffer."""

import dataclasses
import math

import numpy as np
import pytest

from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core import radau_status as rs
from walker_sim.core import walker_model as wm
from walker_sim.core.command_buffer import CommandBuffer
from walker_sim.core.gait_watchdog import GaitWatchdog, Outcome
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import closed_loop as cl
from walker_sim.loop.stride_map import StrideSimulator
from walker_sim.loop.passive_gait import default_initial_state

Y = np.zeros(wm.N_STATE)


def test_watchdog_names_each_way_a_walk_ends():
    cases = [
        (rs.ST_TERMINAL, Outcome.FALL, 'fall', 'fall: the hip dropped below 0.50 m'),
        (rs.ST_EVENTS, Outcome.CHATTERING, 'stall', 'stall: chattering contact'),
        (rs.ST_HMIN, Outcome.INTEGRATION_FAILED, 'stall', 'step size fell below'),
        (rs.ST_NAN, Outcome.INTEGRATION_FAILED, 'stall', 'non-finite'),
    ]
    for status, outcome, kind, text in cases:
        w = GaitWatchdog(0.5)
        v = w.status(status, 3.0, Y)
        assert v.outcome is outcome and v.kind == kind and text in v.reason, v
        assert not w.walking
    w = GaitWatchdog(0.5)
    assert w.status(rs.ST_DONE, 100.0, Y) is None     # not armed: nothing to judge


def test_watchdog_no_stride_and_backwards_only_once_armed():
    w = GaitWatchdog(0.5, max_stride_time=2.0)
    assert w.crossing(1.0, +1, 0.3) is None
    assert w.crossing(2.0, +1, 0.1) is None          # backwards, but not armed yet
    w.arm(5.0)
    assert w.status(rs.ST_DONE, 6.9, Y) is None      # 1.9 s since it was armed
    assert w.crossing(7.0, -1, 0.2) is None          # half a stride does not count
    v = w.status(rs.ST_DONE, 7.0, Y)
    assert v.outcome is Outcome.NO_STRIDE and 'within 2.0 s' in v.reason
    w = GaitWatchdog(0.5, max_stride_time=2.0)
    w.arm(0.0, x_hip=1.0)
    assert w.crossing(1.0, +1, 1.4) is None
    assert w.status(rs.ST_DONE, 2.9, Y) is None      # 1.9 s after the last stride
    v = w.crossing(2.5, +1, 1.35)
    assert v.outcome is Outcome.BACKWARDS and 'S = -0.0500 m' in v.reason
    # the first verdict sticks
    assert w.status(rs.ST_TERMINAL, 3.0, Y).outcome is Outcome.BACKWARDS
    with pytest.raises(ValueError, match='max_stride_time'):
        GaitWatchdog(0.5, max_stride_time=0.0)


def test_the_offline_walks_report_the_watchdogs_outcomes():
    # a passive walker below its smallest slope comes to rest: chattering contact
    p = WalkerParams(slope=6e-4, hip_stiffness=0.0)
    y0, on_section, _ = default_initial_state(p)
    res = StrideSimulator(p).walk(y0, 40, on_section=on_section)
    assert not res.walks and res.kind == 'stall' and 'chattering' in res.reason
    # an overdriven CPG loop throws the walker down within a few strides
    c = CpgParams(g_p=19.0, u0=40.0)
    r = cl.run_sampled(dataclasses.replace(cl.LoopConfig(), cpg_right=c, cpg_left=c), 6.0)
    assert not r.walks and r.outcome in ('fall', 'chattering'), (r.outcome, r.reason)
    assert r.reason.startswith(r.kind)


def test_command_buffer_applies_fresh_commands_and_holds_missing_ones():
    b = CommandBuffer(ring=100)
    ms = 1_000_000
    b.sample_published(0, 10 * ms)
    assert not b.have(50) and b.missing(50) == ['right', 'left']
    # the command for period 50 made from the sample of period 0, received 0.3 ms later
    assert b.put('right', 50, 1.5, 0, 10 * ms + 200_000, 10 * ms + 250_000,
                 10 * ms + 300_000, next_period=0)
    assert b.lookahead == 50 and not b.have(50) and b.missing(50) == ['left']
    b.put('left', 50, -0.5, 0, 10 * ms + 100_000, 10 * ms + 150_000, 10 * ms + 400_000, 0)
    assert b.have(50)
    r = b.take('right', 50)
    assert (r.effort, r.step, r.fresh) == (1.5, 50, True)
    assert r.latency.state == pytest.approx(0.2e-3) and r.latency.command == \
        pytest.approx(0.05e-3) and r.latency.round_trip == pytest.approx(0.3e-3)
    b.take('left', 50)
    # period 51 has no right command: the previous one is held and counted
    b.put('left', 51, -0.6, 1, 1, 2, 3, next_period=51)
    r = b.take('right', 51)
    assert (r.effort, r.step, r.fresh, b.misses) == (1.5, 50, False, 1)
    assert math.isnan(r.latency.round_trip)
    # a command for a period already applied is late: refused, counted, not stored
    assert not b.put('right', 40, 9.0, 0, 1, 2, 3, next_period=52)
    assert b.late == 1 and not b.have(40)
    # a command of the defined history (no sample behind it) has no round trip
    b.put('right', 52, 0.1, -1, 0, 5, 8, next_period=52)
    a = b.take('right', 52)
    assert math.isnan(a.latency.round_trip) and a.latency.command == pytest.approx(3e-9)
