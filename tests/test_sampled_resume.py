"""The sampled loop stopped and continued (``loop.sampled.CompiledLoop``,
``loop.checkpoint``): a walk continued from a checkpoint computes what one uninterrupted
run with the same disturbance computes, to the bit, and the checkpoint is not changed by
the walks taken from it."""

import pytest

from cpg_controller.core import reflex as rx
from walker_sim.core.disturbance import Disturbance
from walker_sim.loop import checkpoint as ckm
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import reflex_reference as rr
from walker_sim.loop.config import LoopConfig

AT = 6


def _same(walk, run, n):
    """The walk to n strides is the run's: the same strides, and the same end when it
    ended before n strides."""
    assert walk.strides == run.strides[:len(walk.strides)] and len(walk.strides) >= AT
    if len(walk.strides) < n:
        assert not walk.walks
        assert (walk.kind, walk.reason, walk.t_end) == (run.kind, run.reason, run.t_end)
    return walk.walks


@pytest.fixture(scope='module')
def paper_reflex():
    return rr.with_reflex(LoopConfig(), rx.RECOMMENDED,
                          (rx.paper_reference('right'), rx.paper_reference('left')))


@pytest.mark.slow
@pytest.mark.parametrize('reflex', [False, True])
def test_a_walk_from_the_checkpoint_is_the_uninterrupted_runs(reflex, paper_reflex):
    cfg = paper_reflex if reflex else LoopConfig()
    ck = ckm.Checkpoint(cfg, AT)
    assert len(ck.strides) == AT - 1 and ck.gait is ck.strides[-1]
    n = AT + 5
    duration = (n + 1) * ck.gait.T
    # a step that falls (the walk ends early), a step and a push that are walked
    walked = []
    for dist in (Disturbance(step=0.03, step_at_stride=AT),
                 Disturbance(step=-0.003, step_at_stride=AT),
                 Disturbance(push=-2.0, push_at_stride=AT + 1, push_phase=0.3)):
        before = ck.loop.kk, ck.loop.integ.y.copy(), ck.loop.cpgs.x.copy()
        walked.append(_same(ck.walk(dist, n), cl.run(cfg, duration, disturbance=dist), n))
        assert (ck.loop.kk == before[0] and (ck.loop.integ.y == before[1]).all()
                and (ck.loop.cpgs.x == before[2]).all())
    assert walked == [False, True, True]


def test_the_compiled_loop_continued_after_any_stop_is_one_run():
    """Stopping the compiled loop after each stride and going on changes nothing."""
    from walker_sim.loop.sampled import start_compiled
    cfg = LoopConfig()
    dist = Disturbance(step=0.002, step_at_stride=3)
    lp = start_compiled(cfg, 4.0, dist)
    seen = []
    while lp.kk < lp.n_total and not lp.stopped:
        lp.advance(until=lambda l: len(l.run.tracker.strides) > len(seen))
        seen = list(lp.run.tracker.strides)
        lp = lp.copy()
    whole = cl.run(cfg, 4.0, disturbance=dist)
    assert lp.result().strides == whole.strides and len(whole.strides) >= 6


def test_a_disturbance_before_the_checkpoint_is_refused():
    ck = ckm.Checkpoint(LoopConfig(), 3)
    with pytest.raises(ValueError, match='before the checkpoint'):
        ck.walk(Disturbance(step=0.001, step_at_stride=2), 5)
    with pytest.raises(ValueError, match='allowed: >= 2'):
        ckm.Checkpoint(LoopConfig(), 1)
