"""The reflex in the running graph (`cpgwalk run --reflex`): a lockstep run equals the
offline sampled loop with the same reflex and reference, and the bag holds the reflex's
moment as its own signal on /cpg_left/reflex and /cpg_right/reflex. One recorded run."""

import dataclasses
import json

import pytest

from helpers import Run, leased_domain
from helpers.graph import assert_lockstep_held_nothing_closed_loop, graph_slot
from cpg_controller.core import reflex as rx
from walker_sim.bag.reader import BagReader
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import reflex_reference as rr

pytestmark = [pytest.mark.usefixtures('no_leftover_nodes'), pytest.mark.graph]

DURATION = 4.0
WARMUP = 3.0


@pytest.fixture(scope='module')
def reflex_run(tmp_path_factory):
    bag = tmp_path_factory.mktemp('reflex') / 'run'
    with leased_domain() as domain, graph_slot(exclusive=False):
        run = Run(domain, '--duration', repr(DURATION), '--reflex', '--set',
                  'walker_sim.warmup=%r' % WARMUP, '--record', str(bag), '--json')
        code, out, err = run.wait(timeout=300)
    assert code == 0, err
    cfg = rr.with_reflex(dataclasses.replace(cl.LoopConfig(), warmup=WARMUP), rx.RECOMMENDED,
                         (rx.paper_reference('right'), rx.paper_reference('left')))
    return json.loads(out), cl.run_sampled(cfg, DURATION), bag


def test_lockstep_graph_with_the_reflex_equals_the_offline_loop(reflex_run):
    g, o, _ = reflex_run
    assert_lockstep_held_nothing_closed_loop(g, warmup=WARMUP)
    assert len(g['strides']) == len(o.strides) >= 6
    for a, b in zip(g['strides'], o.strides):
        b = b.as_dict()
        assert a['index'] == b['index']
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
            assert a[key] == pytest.approx(b[key], rel=1e-12, abs=0.0), key


def test_bag_shows_the_reflex_moment_beside_the_command(reflex_run):
    _, _, bag = reflex_run
    topics = ['/cpg_left/reflex', '/cpg_left/command']
    got = {t: {} for t in topics}
    for topic, _, _, msg in BagReader(str(bag)).messages(topics):
        got[topic][msg.step] = msg.effort
    reflex, command = got['/cpg_left/reflex'], got['/cpg_left/command']
    assert len(reflex) > 1000
    assert set(reflex) <= set(command)
    # it acts (3 s of warm start leave the gait far from the converged one) and stays
    # inside its saturation
    assert max(abs(v) for v in reflex.values()) > 1e-3
    assert max(abs(v) for v in reflex.values()) <= rx.RECOMMENDED.reflex_max


@pytest.mark.slow
def test_a_push_the_cpg_alone_falls_on_is_walked_in_the_graph_with_the_reflex(tmp_path):
    # issue 22's done-criterion: a recorded push that the CPG alone does not survive is
    # survived with the reflex. docs/science/reflex.md's grid: 6 N forward for 0.1 s at
    # stride 60 (phase 0) after the default 20 s warm start. Offline the CPG alone stalls
    # on it; the lockstep graph with the reflex walks on, stride for stride the offline
    # reflex loop's, and its bag holds the push and the reflex's moment answering it
    from walker_sim.core.disturbance import Disturbance
    duration = 41.123
    dist = Disturbance(push=6.0, push_at_stride=60)
    alone = cl.run_sampled(cl.LoopConfig(), duration, disturbance=dist)
    assert not alone.walks and len(alone.strides) < 81
    bag = tmp_path / 'push'
    with leased_domain() as domain, graph_slot(exclusive=False):
        run = Run(domain, '--duration', repr(duration), '--reflex', '--push', '6',
                  '--push-at-stride', '60', '--record', str(bag), '--json')
        code, out, err = run.wait(timeout=900)
    assert code == 0, err
    g = json.loads(out)
    cfg = rr.with_reflex(cl.LoopConfig(), rx.RECOMMENDED,
                         (rx.paper_reference('right'), rx.paper_reference('left')))
    o = cl.run_sampled(cfg, duration, disturbance=dist)
    assert g['walks'] and o.walks and len(g['strides']) == len(o.strides) >= 81
    for a, b in zip(g['strides'], o.strides):
        assert a['T'] == pytest.approx(b.T, rel=1e-12, abs=0.0)
        assert a['S'] == pytest.approx(b.S, rel=1e-12, abs=0.0)
    # the bag: the push where the run put it, and the reflex acting after it
    pushes = [m for _, _, _, m in BagReader(str(bag)).messages(['/walker_sim/disturbance'])]
    assert [(m.kind, m.stride, m.magnitude, m.duration) for m in pushes] == [
        ('push', 60, 6.0, pytest.approx(0.1))]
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
