"""The reflex in the running graph (`cpgwalk run --reflex`): a lockstep run equals the
offline sampled loop with the same reflex and reference, and the bag holds the reflex's
moment as its own signal on /cpg_left/reflex and /cpg_right/reflex. One recorded run."""

import dataclasses
import json

import pytest

from helpers import Run, leased_domain
from helpers.graph import graph_slot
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
    assert g['walks'] and g['deadline_misses'] == 0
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
def test_a_step_down_the_cpg_alone_falls_on_is_walked_in_the_graph_with_the_reflex():
    # docs/science/reflex.md: -6 mm at stride 60 after the default 20 s warm start. The
    # lockstep graph computes what the offline loop does (above), and offline the CPG
    # alone stalls on it; the graph with the reflex walks on, stride for stride the
    # offline loop's
    from walker_sim.core.disturbance import Disturbance
    duration = 41.123
    dist = Disturbance(step=-0.006, step_at_stride=60)
    alone = cl.run_sampled(cl.LoopConfig(), duration, disturbance=dist)
    assert not alone.walks
    with leased_domain() as domain, graph_slot(exclusive=False):
        run = Run(domain, '--duration', repr(duration), '--reflex', '--step', '-0.006',
                  '--step-at-stride', '60', '--json')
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
