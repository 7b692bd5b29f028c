"""The reflex in the running graph (`cpgwalk run --reflex`): a lockstep run equals the
offline sampled loop with the same reflex and reference, and the bag holds the reflex's
moment as its own signal on /cpg_left/reflex and /cpg_right/reflex; a push the CPG alone
falls on is walked. One recorded run, shared."""

import json

import pytest

from helpers import Run, leased_domain
from helpers.graph import assert_lockstep_held_nothing_closed_loop, graph_slot
from cpg_controller.core import reflex as rx
from walker_sim.bag.reader import BagReader
from walker_sim.core.disturbance import Disturbance
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import reflex_reference as rr

pytestmark = [pytest.mark.usefixtures('no_leftover_nodes'), pytest.mark.graph]

#: the recorded run the tests share: docs/science/reflex.md's push, 6 N forward for 0.1 s
#: (phase 0), in the lockstep graph with the reflex on, 20 closed-loop strides after an
#: 8 s warm start (the docs' run: 20 strides after the default 20 s one, stride 60; the
#: same push and outcome, in 13 s less sim time). Offline the CPG alone stalls on it.
WARMUP = 8.0
DURATION = 28.0
PUSH = Disturbance(push=6.0, push_at_stride=36)
STRIDES = 56           # the offline reflex loop's (the CPG alone: 39)


@pytest.fixture(scope='module')
def push_run(tmp_path_factory):
    bag = tmp_path_factory.mktemp('reflex') / 'push'
    with leased_domain() as domain, graph_slot(exclusive=False):
        run = Run(domain, '--duration', repr(DURATION), '--reflex', '--push', '6',
                  '--push-at-stride', str(PUSH.push_at_stride), '--set',
                  'walker_sim.warmup=%r' % WARMUP, '--record', str(bag), '--json')
        code, out, err = run.wait(timeout=900)
    assert code == 0, err
    cfg = rr.with_reflex(cl.LoopConfig(warmup=WARMUP), rx.RECOMMENDED,
                         (rx.paper_reference('right'), rx.paper_reference('left')))
    return json.loads(out), cl.run_sampled(cfg, DURATION, disturbance=PUSH), bag


@pytest.mark.slow
def test_lockstep_graph_with_the_reflex_equals_the_offline_loop(push_run):
    g, o, _ = push_run
    assert_lockstep_held_nothing_closed_loop(g, warmup=WARMUP)
    assert len(g['strides']) == len(o.strides) >= STRIDES
    for a, b in zip(g['strides'], o.strides):
        b = b.as_dict()
        assert a['index'] == b['index']
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
            assert a[key] == pytest.approx(b[key], rel=1e-12, abs=0.0), key


@pytest.mark.slow
def test_bag_shows_the_reflex_moment_beside_the_command(push_run):
    _, _, bag = push_run
    topics = ['/cpg_left/reflex', '/cpg_left/command']
    got = {t: {} for t in topics}
    for topic, _, _, msg in BagReader(str(bag)).messages(topics):
        got[topic][msg.step] = msg.effort
    reflex, command = got['/cpg_left/reflex'], got['/cpg_left/command']
    assert len(reflex) > 1000
    assert set(reflex) <= set(command)
    # it acts and stays inside its saturation
    assert max(abs(v) for v in reflex.values()) > 1e-3
    assert max(abs(v) for v in reflex.values()) <= rx.RECOMMENDED.reflex_max


@pytest.mark.slow
def test_a_push_the_cpg_alone_falls_on_is_walked_in_the_graph_with_the_reflex(push_run):
    # issue 22's done-criterion: a recorded push that the CPG alone does not survive is
    # survived with the reflex: the lockstep graph with the reflex walks on, stride for
    # stride the offline reflex loop's (above), and its bag holds the push and the reflex's
    # moment answering it
    g, o, bag = push_run
    alone = cl.run_sampled(cl.LoopConfig(warmup=WARMUP), DURATION, disturbance=PUSH)
    assert not alone.walks and len(alone.strides) < STRIDES
    assert g['walks'] and o.walks and len(g['strides']) == len(o.strides) >= STRIDES
    # the bag: the push where the run put it, and the reflex acting after it
    pushes = [m for _, _, _, m in BagReader(str(bag)).messages(['/walker_sim/disturbance'])]
    assert [(m.kind, m.stride, m.magnitude, m.duration) for m in pushes] == [
        ('push', PUSH.push_at_stride, 6.0, pytest.approx(0.1))]
    k_on = pushes[0].period
    reflex = {}
    for _, _, _, msg in BagReader(str(bag)).messages(['/cpg_left/reflex',
                                                      '/cpg_right/reflex']):
        reflex[msg.step] = max(reflex.get(msg.step, 0.0), abs(msg.effort))
    before = [v for k, v in reflex.items() if k_on - 2000 <= k < k_on]
    after = [v for k, v in reflex.items() if k_on <= k < k_on + 2000]
    assert len(before) > 1000 and len(after) > 1000
    # on the converged gait the reflex is near zero (reflex.md: below 1e-6 N m); the
    # push takes the legs off it, and the reflex pulls, inside its saturation
    assert max(before) < 1e-4 < max(after) <= rx.RECOMMENDED.reflex_max
