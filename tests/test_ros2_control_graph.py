"""The whole graph on the ros2_control contract (issue 21, item 2): four real processes,
the CPGs sending Float64MultiArray efforts and walker_sim playing the effort controllers;
one lockstep run (the delayed model exactly) and one short realtime run (the delay as
transport makes it). The in-process tests are in test_ros2_control.py."""

import json

import pytest

from helpers import Run
from helpers.graph import assert_lockstep_held_nothing_closed_loop
from cpgwalk_common import exit_codes

pytestmark = [pytest.mark.usefixtures('no_leftover_nodes'), pytest.mark.graph]


def test_the_ros2_control_graph_is_the_delayed_model_and_reports_its_delay(
        offline_closed_loop, domain):
    # lockstep: the n-th array of a hip is period n's, so the graph computes the delayed
    # model exactly, as the stamped graph does (test_graph.py, same arguments)
    run = Run(domain, '--command-interface', 'ros2_control', '--duration', '4', '--set',
              'walker_sim.warmup=3.0', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == exit_codes.OK, err
    g = json.loads(out)
    o = offline_closed_loop('--duration', '4', '--warmup', '3')
    assert len(g['strides']) == len(o['strides']) >= 6
    for a, b in zip(g['strides'], o['strides']):
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
            assert a[key] == pytest.approx(b[key], rel=1e-12, abs=0.0), key
    assert_lockstep_held_nothing_closed_loop(g, warmup=3.0)
    # the effective delay: every closed-loop period of both hips acted on the sample of
    # exactly tau_c before it
    assert g['command_interface'] == 'ros2_control'
    d = g['feedback_delay_ms']
    assert d['min'] == d['p50'] == d['p99'] == d['max'] == d['tau_c'] == 50.0, d
    w = g['walker_sim']
    # (the record of the last period or two may come after walker_sim's final report)
    unknown = int(w['feedback_delay_unknown'])
    assert d['periods'] + unknown == 2 * 4000 and unknown <= 4, (d, unknown)
    assert w['records_mismatched'] == '0'
    assert all(w['forward_%s_%s' % (r, leg)] == '0' for r in ('non_finite', 'wrong_length')
               for leg in ('left', 'right'))
    assert int(w['refused']) == 0


@pytest.mark.realtime
def test_a_realtime_ros2_control_run_never_acts_on_fresher_feedback_than_tau_c(domain):
    # (misses on a busy host are measured, not judged: the validity threshold is lifted;
    # a late reply only ever makes the delay longer, never shorter than tau_c)
    run = Run(domain, '--mode', 'realtime', '--command-interface', 'ros2_control',
              '--duration', '3', '--set', 'walker_sim.warmup=1.0', '--set',
              'walker_sim.max_miss_fraction=1.0', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == exit_codes.OK, err
    g = json.loads(out)
    assert g['walks'], g['reason']
    d = g['feedback_delay_ms']
    assert d['min'] == d['tau_c'] == 50.0 and d['min'] <= d['p50'] <= d['p99'] <= d['max']
    unknown = int(g['walker_sim']['feedback_delay_unknown'])
    assert d['periods'] + unknown == 2 * 3000 and unknown < 100, (d, unknown)
    assert g['walker_sim']['records_mismatched'] == '0'
    assert 'ros2_control: effective feedback delay' not in err      # --json: no text
