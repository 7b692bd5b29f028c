"""Ramped live changes of u0, g_p, k_ee (cpg_controller.core.ramp): the law, the offline
replay, and the graph following the replay."""

import json
import subprocess

import pytest

from helpers import CPGWALK, Probe, Run, env_for
from cpg_controller.core.cpg_core import CpgStepper
from cpg_controller.core.cpg_params import CpgParams
from cpg_controller.core.ramp import (LiveParams, ramp_samples, sampled_changes, schedule,
                                      stage)


def test_a_change_for_a_later_sample_waits_joins_the_next_and_refuses_what_would_move_it():
    """The rule of ``apply_from_sample`` (core.ramp.stage), on which changing both legs at
    one period rests: a waiting change keeps its sample unless a request moves it."""
    p1, p2 = CpgParams(u0=2.0), CpgParams(u0=2.0, g_p=20.0)
    w, why = stage(None, 500, 100, [('u0', 2.0)], p1, None)
    assert why == '' and (w.sample, w.params, w.text) == (500, p1, 'u0 = 2.0')
    # a second request joins it and moves it to its own sample; a name again: its new value
    w2, why = stage(w, 700, 120, [('g_p', 20.0), ('u0', 2.5)], p2, None)
    assert why == '' and w2.sample == 700 and w2.params is p2
    assert w2.changes == (('u0', 2.5), ('g_p', 20.0))
    # apply_from_sample alone moves it, changing nothing else
    w3, why = stage(w2, 900, 130, [], p2, None)
    assert why == '' and w3.sample == 900 and w3.changes == w2.changes
    # refused, each with its reason: a stepped sample (with the one allowed) ...
    assert stage(w, 99, 100, [('u0', 3.0)], p1, None) == (
        None, 'apply_from_sample = 99 is past: sample 100 is next; allowed: 100 or later, '
              'or -1 (at once)')
    # ... a move of nothing (the change applied already) ...
    none, why = stage(None, 900, 600, [], p1, None, last_applied=500)
    assert none is None and 'none waits (the last one applied from sample 500)' in why
    # ... and a change at once that would take the waiting one off its sample
    none, why = stage(w, -1, 120, [('g_p', 20.0)], p2, None)
    assert none is None and 'a change waits for sample 500 (u0 = 2.0)' in why
    # a request with nothing of its own at once (ramp_time alone) leaves it waiting
    assert stage(w, -1, 120, [], p1, None) == (w, '')
    # with nothing waiting, at once: from the next sample
    now, why = stage(None, -1, 120, [('u0', 3.0)], p1, None)
    assert why == '' and now.sample == 120

def test_the_ramp_is_linear_ends_exactly_on_the_target_and_steps_other_fields():
    p0, p1 = CpgParams(u0=1.0, g_p=2.0), CpgParams(u0=3.0, g_p=4.0, beta=2.5)
    live = LiveParams(p0, 4)
    live.change(10, p1)
    assert live.at(9) is p0
    seq = [live.at(k) for k in range(10, 15)]
    assert [p.u0 for p in seq] == [1.5, 2.0, 2.5, 3.0, 3.0]
    assert [p.g_p for p in seq] == [2.5, 3.0, 3.5, 4.0, 4.0]
    assert all(p.beta == 2.5 for p in seq)          # not a torque-stepping field: at once
    assert seq[3] is p1 and not live.ramping
    # a change in the middle of a ramp starts from the values in use
    live = LiveParams(p0, 4)
    live.change(0, p1)
    live.at(0)
    live.at(1)                                      # u0 = 2.0
    live.change(2, p0)
    assert [live.at(k).u0 for k in range(2, 6)] == [1.75, 1.5, 1.25, 1.0]
    # no ramp: a step, as before
    live = LiveParams(p0, 0)
    live.change(5, p1)
    assert live.ramp_length == 1
    assert live.at(5) is p1 and live.ramp_length == 0
    # a ramp's length is what the node reports; a field that is not ramped steps
    live = LiveParams(p0, 4)
    live.change(0, p1)
    assert live.ramp_length == 4
    live = LiveParams(p0, 4)
    live.change(0, CpgParams(u0=1.0, g_p=2.0, beta=2.5))
    assert live.ramp_length == 1
    assert ramp_samples(0.5, 1e-3) == 500
    with pytest.raises(ValueError):
        ramp_samples(float('nan'), 1e-3)


def test_schedule_replays_what_the_live_params_give_the_stepper():
    p0, p1, p2 = CpgParams(), CpgParams(u0=2.0), CpgParams(u0=2.0, k_ee=0.06)
    changes = [(20, p1), (30, p2)]
    sched = dict(schedule(p0, changes, 25))
    live = LiveParams(p0, 25)
    a, b = CpgStepper(p0, 1e-3), CpgStepper(p0, 1e-3)
    todo = list(changes)
    for k in range(100):
        while todo and todo[0][0] <= k:
            live.change(*todo.pop(0))
        p = live.at(k)
        if p is not a.params:
            a.set_params(p)
        if k in sched:
            b.set_params(sched[k])
        assert a.step(0.1, 0.2, k) == b.step(0.1, 0.2, k)
    assert b.params == p2 and max(sched) == 30 + 24
    both = sampled_changes(1e-3, schedule(p0, changes, 25), [])
    assert both[0] == (0.020, sched[20], None, None) and len(both) == len(sched)


@pytest.mark.graph
@pytest.mark.usefixtures('no_leftover_nodes')
def test_a_ramped_change_in_the_graph_replays_offline(domain):
    from walker_sim.core.walker_params import WalkerParams
    from walker_sim.loop import closed_loop as cl
    probe = Probe(domain)           # (before the run: it discovers the nodes as they come)
    run = Run(domain, '--duration', '20', '--set', 'walker_sim.warmup=3.0', '--set',
              'cpg_left.ramp_time=0.5', '--set', 'cpg_right.ramp_time=0.5', '--json')
    try:
        probe.wait_strides(4, timeout=120, run=run)
        r = subprocess.run([CPGWALK, 'param', 'set', 'cpg_left,cpg_right', 'u0', '3'],
                           capture_output=True, text=True, env=env_for(domain), timeout=60)
        assert r.returncode == 0, r.stderr
        k = int(r.stdout.rsplit('applied from sample', 1)[1].split()[0])
    finally:
        probe.close()
        code, out, err = run.wait(timeout=300)
    assert code == 0, err
    g = json.loads(out)
    assert any('ramped over 500 samples' in d for d in g['diagnostics']), g['diagnostics']
    c0, c1 = CpgParams(g_p=19.0), CpgParams(g_p=19.0, u0=3.0)
    sched = schedule(c0, [(k, c1)], 500)
    assert len(sched) == 500
    cfg = cl.LoopConfig(walker=WalkerParams(slope=0.0, hip_stiffness=10.0), cpg_right=c0,
                        cpg_left=c0, warmup=3.0)
    o = cl.run_sampled(cfg, 20.0, changes=sampled_changes(1e-3, sched, sched))
    n = min(len(g['strides']), len(o.strides))
    assert n > 12
    for i in range(n):
        assert g['strides'][i]['S'] == pytest.approx(o.strides[i].S, rel=1e-9), i
        assert g['strides'][i]['T'] == pytest.approx(o.strides[i].T, rel=1e-9), i
