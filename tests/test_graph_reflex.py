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
