"""Disturbances at control-period boundaries (core.period_disturber), the graph's and the
sampled loop's one implementation: the per-period path walker_sim runs equals the
compiled sampled loop to the bit with a disturbance; live requests are checked and a
refused one changes nothing; recovery (core.recovery); the CLI's refusals."""

import dataclasses
import math

import pytest

from helpers import cli
from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core import walker_model as wm
from walker_sim.core.disturbance import Disturbance
from walker_sim.core.period_disturber import PeriodDisturber
from walker_sim.core.recovery import RecoveryTracker
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import closed_loop as cl

C = CpgParams(g_p=19.0)
CFG = cl.LoopConfig(walker=WalkerParams(slope=0.0, hip_stiffness=10.0), cpg_right=C,
                    cpg_left=C, warmup=1.0)


@pytest.mark.parametrize('dist', [
    Disturbance(step=-0.004, step_at_stride=1),
    Disturbance(push=4.0, push_at_stride=1, push_phase=0.3, push_duration=0.05),
    Disturbance(rough=0.002, seed=5),
], ids=['step', 'push', 'rough'])
def test_the_per_period_path_equals_the_compiled_sampled_loop_to_the_bit(dist):
    # reference=True steps WalkerStepper and CpgStepper period by period with the
    # PeriodDisturber, as walker_sim's SimDriver does
    a = cl.run_sampled(CFG, 2.5, disturbance=dist)
    b = cl.run_sampled(CFG, 2.5, disturbance=dist, reference=True)
    plain = cl.run_sampled(CFG, 2.5)
    assert len(a.strides) == len(b.strides) >= 3
    for x, y in zip(a.strides, b.strides):
        assert (x.t_start, x.t_end, x.T, x.S, x.E_exp) == (y.t_start, y.t_end, y.T, y.S,
                                                           y.E_exp)
    # and the disturbance did something
    assert any(x.T != y.T for x, y in zip(a.strides, plain.strides))


def _started(d: PeriodDisturber, strides: int) -> PeriodDisturber:
    t = 0.0
    for _ in range(strides):
        d.crossing(t, +1)
        d.crossing(t + 0.4, -1)
        t += 0.8
    return d


@pytest.mark.parametrize('kind, magnitude, extra, why', [
    ('step', math.nan, {}, 'magnitude = nan'),
    ('step', 10.0, {}, 'step = 10.0 is out of range'),
    ('step', 0.0, {}, 'magnitude = 0'),
    ('push', -math.inf, {}, 'magnitude = -inf'),
    ('push', 3.0, {'duration': -1.0}, 'push_duration = -1.0'),
    ('push', 3.0, {'phase': 1.0}, 'push_phase = 1.0'),
    ('push', 3.0, {'at_stride': 2}, 'at_stride = 2 has begun'),
    ('kick', 3.0, {}, "kind = 'kick'"),
])
def test_a_bad_request_is_refused_with_its_value_and_changes_nothing(kind, magnitude,
                                                                     extra, why):
    d = _started(PeriodDisturber(1e-3), 3)
    before = (d.sched.dist, d.sched.push_window, list(d.sched.floor))
    ok, reason, _ = d.request(kind, magnitude, **extra)
    assert not ok and why in reason, reason
    assert (d.sched.dist, d.sched.push_window, list(d.sched.floor)) == before


def test_a_live_step_lands_on_the_next_stride_and_a_second_waits_its_turn():
    d = _started(PeriodDisturber(1e-3), 3)
    assert d.next_stride == 3
    ok, why, stride = d.request('step', -0.01)
    assert ok and stride == 3, why
    ok, why, _ = d.request('step', 0.01, at_stride=5)
    assert not ok and 'still to come' in why
    d.crossing(2.4, +1)                 # stride 3: the swing foot's level is 1 cm down
    integ = _Integ()
    notes = d.apply(integ, integ.p, 2401)
    assert [(n.kind, n.stride, n.magnitude) for n in notes] == [('step', 3, -0.01)]
    assert d.sched.floor == [-0.01, 0.0] and integ.p[wm.P_FLOOR_R] == -0.01


class _Integ:
    """What apply needs of an integrator when a level changes (signs resynchronised)."""

    def __init__(self):
        import numpy as np
        from walker_sim.core.walker_model import WalkerModel
        from walker_sim.core import walker_model as wm
        m = WalkerModel(WalkerParams())
        self.model, self.t, self.p = m, 0.0, m.param_vector()
        self.y = WalkerModel.state(0.0, 1.0, 0.1, -0.1, 0.5, 0.0, -0.3, 0.9)
        self.s = np.ones(wm.N_EVENTS)


@dataclasses.dataclass
class _S:
    t_end: float
    T: float
    S: float
    E_exp: float = 1.0
    E_m: float = 0.1


def test_recovery_counts_the_strides_out_of_tolerance_and_the_extra_energy():
    r = RecoveryTracker(tol=0.01)
    r.stride(_S(1.0, 1.0, 0.5))
    r.disturbance('push', 5.0, 1.2, 1)
    assert r.stride(_S(2.0, 1.1, 0.5, 1.5, 0.2)) == []
    assert r.stride(_S(3.0, 1.02, 0.5, 1.2, 0.12)) == []
    (w,) = r.stride(_S(4.0, 1.001, 0.5005))
    assert w.outcome == 'recovered' and w.strides == 2
    assert w.extra_energy == pytest.approx(0.7) and w.extra_cost == pytest.approx(0.12)
    r.disturbance('step', -0.05, 4.5, 4)
    (f,) = r.fall()
    assert f.outcome == 'fell' and 'fell after the step' in f.message()
    r.disturbance('rough', 0.001, 5.0, 5)        # footfalls of rough ground: not watched
    assert r.watching == []


@pytest.mark.parametrize('args, message', [
    (('disturb', 'step', '10'), 'MAGNITUDE = 10 is out of range for a step'),
    (('disturb', 'push', 'nan'), 'MAGNITUDE'),
    (('disturb', 'push', '0'), 'MAGNITUDE'),
    (('disturb', 'push', '3', '--phase', '1'), '--phase'),
    (('disturb', 'push', '3', '--duration', '-0.1'), '--duration'),
    (('disturb', 'step', '0.01', '--at-stride', '-1'), '--at-stride'),
    (('run', '--rough', '-0.1'), '--rough'),
    (('run', '--step', '10'), '--step'),
    (('run', '--push', 'nan'), '--push'),
])
def test_bad_disturbances_on_the_graph_commands_exit_2_with_one_line(capsys, args, message):
    code, out, err = cli(capsys, *args)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_run_gives_walker_sim_the_disturbance_only_when_one_is_on():
    from walker_sim.cli.main import build_parser
    from walker_sim.cli.run.plan import _walker_args
    p = build_parser()
    assert _walker_args(p.parse_args(['run', '--duration', '4']), None) == [
        '-p', 'mode:=lockstep', '-p', 'duration:=4.0', '-p', 'report_reader:=cpgwalk_run']
    args = _walker_args(p.parse_args(['run', '--push', '5', '--push-at-stride', '3',
                                      '--rough', '0.001', '--seed', '7']), None)
    assert {'push:=5.0', 'push_at_stride:=3', 'rough_sigma:=0.001', 'rough_seed:=7'} <= set(
        args)
