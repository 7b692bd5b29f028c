"""Disturbances of the walker (core.disturbance, loop.disturbed, the sampled loop's and the
CLI's): no disturbance changes nothing to the bit, the floor rule, the push, rough ground
reproducible, heel strikes exact, bad values refused."""

import numpy as np
import pytest

from helpers import cli
from walker_sim.core import walker_model as wm
from walker_sim.core.disturbance import Disturbance, Schedule, resync_signs
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import disturbed, stride_map

PARAMS = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)
# the passive gait of PARAMS (cpgwalk passive --hip-stiffness 10), polished once per module
_GAIT = {}


def gait():
    if not _GAIT:
        from walker_sim.loop import passive_gait
        res = passive_gait.find_passive_gait(PARAMS, max_strides=150)
        _GAIT['g'] = res.gait
    return _GAIT['g']


def test_zero_floor_and_push_leave_the_equations_to_the_bit():
    m = WalkerModel(PARAMS)
    y = WalkerModel.state(0.1, 0.99, 0.12, -0.1, 0.5, -0.01, -0.3, 0.9)
    p0 = m.param_vector()
    p1 = np.concatenate([p0[:wm.P_FLOOR_R], [0.0, 0.0, 0.0]])
    s = -np.ones(wm.N_EVENTS)
    a, b = np.zeros(wm.N_STATE), np.zeros(wm.N_STATE)
    m.rhs(0.0, y, p0, s, a)
    m.rhs(0.0, y, p1, s, b)
    assert a.tobytes() == b.tobytes()


def test_the_contact_is_the_same_on_a_raised_floor():
    """Translation invariance: the walker D higher on a floor D higher has the same
    accelerations (to rounding) and switching functions."""
    m = WalkerModel(PARAMS)
    y = WalkerModel.state(0.1, 0.99, 0.12, -0.1, 0.5, -0.01, -0.3, 0.9)
    s = -np.ones(wm.N_EVENTS)
    d = 0.0123
    yd = y.copy()
    yd[wm.Y_H] += d
    a, b = np.zeros(wm.N_STATE), np.zeros(wm.N_STATE)
    m.rhs(0.0, y, m.param_vector(), s, a)
    m.rhs(0.0, yd, m.param_vector(floor_r=d, floor_l=d), s, b)
    assert np.allclose(a, b, rtol=1e-9, atol=1e-6)
    ga, gb = m.switching(y), m.switching(yd, m.param_vector(floor_r=d, floor_l=d))
    assert np.allclose(ga, gb, atol=1e-12)


def test_a_push_accelerates_the_hip_along_x():
    m = WalkerModel(PARAMS)
    y = WalkerModel.state(0.0, 1.2, 0.1, -0.1)      # both feet in the air: a free body
    s = np.ones(wm.N_EVENTS)
    a, b = np.zeros(wm.N_STATE), np.zeros(wm.N_STATE)
    m.rhs(0.0, y, m.param_vector(), s, a)
    m.rhs(0.0, y, m.param_vector(push_x=2.0), s, b)
    # in the air the centre of mass takes F / m_total
    mf, mt = PARAMS.foot_mass, PARAMS.total_mass
    com = lambda r: (PARAMS.hip_mass * r[wm.VX_H] + mf * sum(
        r[wm.VX_H] + PARAMS.leg_length * (np.cos(y[wm.TH_R + j]) * r[wm.OM_R + j])
        for j in (0, 1))) / mt
    assert com(b) - com(a) == pytest.approx(2.0 / mt, rel=1e-9)


def test_resync_puts_a_foot_below_its_new_floor_into_the_ground():
    m = WalkerModel(PARAMS)
    y = WalkerModel.state(0.0, 0.999, 0.05, -0.05)
    s = np.ones(wm.N_EVENTS)
    p = m.param_vector(floor_r=0.01)
    resync_signs(m.events, 0.0, y, p, s)
    assert s[wm.G_YF_R] == -1.0 and s[wm.G_YF_L] == 1.0


def test_schedule_places_the_step_and_keeps_the_stance_foot():
    sch = Schedule(Disturbance(step=-0.01, step_at_stride=1))
    levels = []
    for c in range(6):
        d = +1 if c % 2 == 0 else -1
        before = list(sch.floor)
        sch.crossing(0.25 * c, d)
        stance = 1 if d > 0 else 0
        assert sch.floor[stance] == before[stance]      # the stance foot's ground stays
        levels.append(sch.footfalls[-1][2])
    assert levels == [0.0, 0.0, -0.01, -0.01, -0.01, -0.01]


def test_rough_ground_is_reproducible_and_has_its_sigma():
    def diffs(seed):
        sch = Schedule(Disturbance(rough=1e-3, seed=seed))
        for c in range(4000):
            sch.crossing(0.1 * c, +1 if c % 2 == 0 else -1)
        return np.array(sch.differences)
    a, b, c = diffs(5), diffs(5), diffs(6)
    assert a.tobytes() == b.tobytes() and a.tobytes() != c.tobytes()
    assert np.std(a) == pytest.approx(1e-3, rel=0.05)       # 4000 draws: 1.1 % std error


def test_push_window_follows_the_phase_of_the_previous_stride():
    sch = Schedule(Disturbance(push=3.0, push_duration=0.1, push_at_stride=1,
                               push_phase=0.5), period_hint=0.5)
    sch.crossing(0.0, +1)
    sch.crossing(0.26, -1)
    sch.crossing(0.6, +1)                 # stride 1 starts; stride 0 took 0.6 s
    assert sch.push_window == pytest.approx((0.9, 1.0))
    assert sch.push_at(0.95) == 3.0 and sch.push_at(1.0) == 0.0


def test_an_undisturbed_walk_is_the_stride_simulator_s_to_the_bit():
    g = gait()
    y0 = stride_map.full_state(g.z)
    plain = stride_map.StrideSimulator(PARAMS, rtol=1e-9).walk(y0, 4, on_section=True)
    dw = disturbed.walk(PARAMS, y0, 4, period_hint=g.T)
    assert [(s.T, s.S, s.T1) for s in plain.strides] == [(s.T, s.S, s.T1) for s in dw.strides]
    # two steps per stride, each heel strike to heel strike, adding up to the strides
    assert len(dw.steps) == 7
    assert sum(s.time for s in dw.steps[:2]) == pytest.approx(g.T, rel=1e-6)
    assert sum(s.length for s in dw.steps[:2]) == pytest.approx(g.S, rel=1e-6)


def test_after_a_step_down_the_feet_strike_on_the_new_level():
    g = gait()
    D = -0.004
    dw = disturbed.walk(PARAMS, stride_map.full_state(g.z), 8,
                        Disturbance(step=D, step_at_stride=2), period_hint=g.T)
    assert dw.walks, dw.reason
    # the walk lost height D: the end state's hip is about a leg's height above D
    assert dw.end_state[wm.Y_H] == pytest.approx(PARAMS.leg_length * np.cos(
        dw.end_state[wm.TH_L]) + D, abs=2e-4)
    assert [round(f[2], 12) for f in dw.footfalls[:6]] == [0.0] * 4 + [D] * 2
    # the step-down speeds it up for a while, then it returns to the gait
    assert dw.strides[2].T != g.T and abs(dw.strides[-1].T - g.T) < 5e-3


def test_a_push_at_phase_zero_starts_at_the_section_crossing():
    """A push at phase 0 switches on at the crossing that starts its stride (once it did
    not switch on at all: no switch time lies after the crossing itself): the walk is the
    limit of pushes starting ever closer after the crossing, and a strong one fells the
    walker as one at phase 0.5 does."""
    g = gait()
    y0 = stride_map.full_state(g.z)

    def w(phase, force=1.0, n=4):
        return disturbed.walk(PARAMS, y0, n, Disturbance(push=force, push_at_stride=2,
                                                         push_phase=phase), period_hint=g.T)
    plain = disturbed.walk(PARAMS, y0, 4, period_hint=g.T)
    at0, near, nearer = w(0.0), w(1e-4), w(1e-6)
    assert at0.walks and abs(at0.strides[2].T - plain.strides[2].T) > 1e-4
    d_near = abs(near.strides[2].T - at0.strides[2].T)
    d_nearer = abs(nearer.strides[2].T - at0.strides[2].T)
    assert d_nearer < 0.05 * d_near, (d_near, d_nearer)     # first order in the phase
    assert not w(0.0, 200.0, 6).walks and not w(0.5, 200.0, 6).walks


def test_a_deep_step_down_is_a_fall_relative_to_the_new_floor():
    g = gait()
    dw = disturbed.walk(PARAMS, stride_map.full_state(g.z), 20,
                        Disturbance(step=-0.02, step_at_stride=2), period_hint=g.T)
    assert not dw.walks and dw.kind == 'fall', dw.reason
    # it fell after the step, beyond the fall height above the new floor
    assert dw.t_end > 2 * g.T and dw.end_state[wm.Y_H] < 0.5 * PARAMS.leg_length - 0.02 + 1e-6


@pytest.mark.parametrize('args, message', [
    (['passive', '--step', 'nan'], '--step = nan is not finite'),
    (['passive', '--step', '1.5'], '--step = 1.5 is out of range'),
    (['passive', '--rough', '-0.001'], '--rough = -0.001 is out of range'),
    (['passive', '--push-phase', '1'], '--push-phase = 1 is out of range; allowed: 0 <= P < 1'),
    (['closed-loop', '--push-duration', '-0.1'], '--push-duration = -0.1 is out of range'),
    (['closed-loop', '--push', 'inf'], '--push = inf is not finite'),
    (['closed-loop', '--step-at-stride', '-1'], '--step-at-stride = -1 is out of range'),
    (['closed-loop', '--seed', 'x'], "--seed = 'x' is not an integer"),
    (['closed-loop', '--step', '0.01', '--coupling', 'continuous', '--plot', 'x.png'],
     '--plot with a disturbance needs the sampled coupling'),
])
def test_bad_disturbances_exit_2_with_one_line(capsys, args, message):
    code, out, err = cli(capsys, *args)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0], err


def test_the_sampled_loop_logs_steps_without_moving_a_stride_and_takes_a_step():
    from walker_sim.loop import closed_loop as cl
    cfg = cl.LoopConfig()
    plain = cl.run(cfg, 3.0)
    logged = cl.run(cfg, 3.0, steps=True)
    assert [s.as_dict() for s in plain.strides] == [s.as_dict() for s in logged.strides]
    assert len(logged.steps) >= 2 * len(logged.strides) - 1
    for st in logged.steps:
        assert 0.2 < st.time < 0.3 and 0.1 < st.length < 0.16
    down = cl.run(cfg, 3.0, disturbance=Disturbance(step=-0.002, step_at_stride=1))
    assert down.walks and down.floor_differences[:4] == [0.0, 0.0, -0.002, 0.0]
    assert [s.as_dict() for s in down.strides[:1]] == [s.as_dict() for s in plain.strides[:1]]
    assert down.strides[2].T != plain.strides[2].T


def test_the_continuous_coupling_takes_a_step_and_a_push_as_the_sampled_loop_does():
    """The continuous coupling under a disturbance (loop.continuous_disturbed): without
    one it is the plain continuous run to 1e-6 s per stride (rtol 1e-8; it stops at every
    crossing); a -3 mm step and a 1 N push move the strides as in the sampled loop, to
    2 % (the sampled loop applies them at the next control period, its gait is O(h) off)."""
    import dataclasses
    from walker_sim.loop import closed_loop as cl
    cfg = cl.LoopConfig(warmup=4.0)
    cc = dataclasses.replace(cfg, coupling='continuous')
    plain = cl.run(cc, 3.0)
    zero = cl.run(cc, 3.0, disturbance=Disturbance())
    assert max(abs(a.T - b.T) for a, b in zip(plain.strides, zero.strides)) < 1e-6
    assert len(zero.steps) >= 2 * len(zero.strides) - 1
    sampled = cl.run(cfg, 3.0)
    for d in (Disturbance(step=-0.003, step_at_stride=2),
              Disturbance(push=1.0, push_phase=0.5, push_at_stride=2)):
        c = cl.run(cc, 3.0, disturbance=d)
        s = cl.run(cfg, 3.0, disturbance=d)
        assert c.walks and s.walks
        for k in (2, 3):
            dc = c.strides[k].T - plain.strides[k].T
            ds = s.strides[k].T - sampled.strides[k].T
            assert abs(dc) > 5e-3 and dc == pytest.approx(ds, rel=0.02), (d, k, dc, ds)


@pytest.mark.slow
def test_a_walk_from_the_closed_loop_fixed_point_is_its_stride_map():
    """closed-loop --fixed-point with a disturbance walks the continuous coupling from the
    fixed point (loop.continuous_disturbed.run_from_fixed_point): without one its strides
    are the gait's, and with a step they are the disturbed stride map's iterates (to the
    integrator: 1e-8 s)."""
    from walker_sim.loop import closed_loop as cl
    from walker_sim.loop import coupled_fixed_point as fpm
    from walker_sim.loop.continuous_disturbed import run_from_fixed_point
    from walker_sim.loop.disturbed_coupled import DisturbedCoupledStrideMap
    cfg = cl.LoopConfig()
    fp = fpm.closed_loop_fixed_point(cfg)
    r0 = run_from_fixed_point(fp, 2.6, Disturbance())
    assert len(r0.strides) == 5 and all(abs(s.T - fp.stride.T) < 1e-8 for s in r0.strides)
    r1 = run_from_fixed_point(fp, 3.6, Disturbance(step=-0.003, step_at_stride=2))
    m = DisturbedCoupledStrideMap(cfg)
    z = fp.z.copy()
    for k, st in enumerate(r1.strides):
        ms = m.disturbed_stride(z, -0.003 if k == 2 else 0.0)
        assert st.T == pytest.approx(ms.T, abs=1e-8)
        z = ms.z_end
    assert abs(r1.strides[2].T - fp.stride.T) > 1e-2


def test_a_scuffing_swing_foot_is_a_stall_not_an_event_log_overflow():
    """The g_d = 0 gait at tau_c = 0 (cpgwalk robustness, study (c)) after a 4 mm step up
    at stride 2: the swing foot chatters on the raised floor, thousands of contact switches
    within one 50 ms chunk. The Zeno guard restarts with each integrator call (a chunk is
    split every 512 steps), so the event log overflowed (a RuntimeError); it is the
    watchdog's stall, a result (coupled_kernels.run_chunks)."""
    from walker_sim.loop import coupled_fixed_point as fpm
    from walker_sim.loop import limits
    from walker_sim.paper.closed_loop_points import _gd_config
    from walker_sim.paper.robustness_points import PLACEMENT
    fp = fpm.closed_loop_fixed_point(_gd_config(10.0, 19.0, 1.0, 0.0, 'zero'))
    trial = limits.fixed_point_trial(fp, 'step_up', PLACEMENT, 20)
    r = trial(0.004)
    assert not r.survived and r.reason.startswith('stall: chattering'), r
    assert trial(0.001).survived
