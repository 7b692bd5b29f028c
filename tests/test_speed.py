"""Issue 12, sections 1 and 4: the composed graph, the topics the loop no longer needs per
period, the integrator's settings after a switch, and the benchmark commands (smoke: no
timing is asserted; the figures are the benchmark's business)."""

import json
import math

import numpy as np
import pytest

from helpers import Run, passive_walk
from helpers.graph import assert_lockstep_held_nothing_closed_loop
from walker_sim.cli import composed
from walker_sim.core import walker_model as wm
from walker_sim.core.command_buffer import Latency
from walker_sim.core.latency_log import LatencyLog
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop.passive_gait import default_initial_state


# -- composed: the command line -----------------------------------------------------------

def test_composed_blocks_parse_and_round_trip():
    blocks = [('monitor', ['--ros-args', '-r', '__node:=monitor']),
              ('walker_sim', ['--ros-args', '-p', 'duration:=1.0'])]
    cmd = composed.command('/x/composed', blocks)
    assert cmd[0] == '/x/composed'
    assert composed.parse_blocks(cmd[1:]) == blocks


@pytest.mark.parametrize('argv,needle', [
    ([], 'no --node blocks'),
    (['--ros-args'], 'expected --node NAME'),
    (['--node', 'plant', '--ros-args'], "unknown node; allowed: monitor"),
    (['--node', 'monitor', '--node', 'monitor'], 'given twice'),
    (['--node', 'monitor'], 'no --node walker_sim'),
])
def test_composed_refuses_a_bad_command_line(argv, needle, capsys):
    assert composed.main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count('\n') == 1


def test_latency_log_hands_out_each_period_once_right_then_left():
    log = LatencyLog()
    log.add(Latency(1.0, 2.0, 3.0), Latency(4.0, 5.0, 6.0))
    log.add(Latency(), Latency(7.0, 8.0, 9.0))
    state, command, rt = log.take()
    assert state[:2] == [1.0, 4.0] and math.isnan(state[2]) and state[3] == 7.0
    assert command == [2.0, 5.0, command[2], 8.0] and rt[-1] == 9.0
    assert log.take() == ([], [], [])


def test_advance_period_integrates_as_advance_does_to_the_bit():
    """WalkerStepper's per-period path (Radau.advance_period, no per-call copies) against
    Radau.advance over 3000 periods with varying hip inputs: the same states, statuses and
    section crossings, bit for bit."""
    from walker_sim.core.walker_stepper import WalkerStepper
    p = WalkerParams(hip_stiffness=10.0)
    y0, _, _ = default_initial_state(p)
    a, b = WalkerStepper(p, 1e-3, y0), WalkerStepper(p, 1e-3, y0)
    got, want = [], []
    for k in range(3000):
        tau = 0.05 * math.sin(0.01 * k)
        r = a.step(tau, -tau)
        got += r.crossings
        b.p[wm.P_TAU_R], b.p[wm.P_TAU_L] = tau, -tau
        res = b.integ.advance((k + 1) * 1e-3, b.p)
        want += [(float(te), int(de), ye) for te, ie, de, ye in zip(
            res.event_t, res.event_index, res.event_dir, res.event_y) if ie == wm.G_SECTION]
        assert r.status == res.status == 0 and r.ok and r.message == res.message
        assert np.array_equal(a.y, b.y), k
    assert len(got) == len(want) >= 5
    for (t1, d1, y1), (t2, d2, y2) in zip(got, want):
        assert t1 == t2 and d1 == d2 and np.array_equal(y1, y2)
        assert isinstance(t1, float) and isinstance(d1, int)


def test_the_bound_and_the_cached_integrator_take_the_same_steps_to_the_bit():
    """walker_sim in lockstep takes the cached integrator for a short run (no compilation in
    the node) and the bound one for a long or a realtime run: the same states, crossings
    and counters over 3000 periods with varying hip inputs and the model's contact events."""
    from walker_sim.core.walker_stepper import BOUND_MIN_PERIODS, WalkerStepper, pays_to_bind
    p = WalkerParams(hip_stiffness=10.0)
    y0, _, _ = default_initial_state(p)
    a, b = WalkerStepper(p, 1e-3, y0), WalkerStepper(p, 1e-3, y0, bound=False)
    assert a.integ._bound is not None and b.integ._bound is None
    for k in range(3000):
        tau = 0.05 * math.sin(0.01 * k)
        ra, rb = a.step(tau, -tau), b.step(tau, -tau)
        assert ra.status == rb.status == 0 and np.array_equal(a.y, b.y), k
        assert [(t, d) for t, d, _ in ra.crossings] == [(t, d) for t, d, _ in rb.crossings]
    assert a.integ.stats() == b.integ.stats() and a.integ.stats()['events'] > 5
    assert pays_to_bind(None) and pays_to_bind(BOUND_MIN_PERIODS)
    assert not pays_to_bind(BOUND_MIN_PERIODS - 1)


def test_the_compiled_entry_takes_the_dispatchers_steps_and_refuses_what_it_cannot_type():
    """The not-bound integrator is called at its compiled entry (no typing of the
    arguments, the functions' addresses looked up once): the same states to the bit as
    through numba's dispatcher with its own lookups; a parameter vector the entry could
    not take as it is (wrong dtype, not contiguous, not 1-D) is refused, not reinterpreted."""
    from walker_sim.core import radau
    from walker_sim.core.walker_stepper import WalkerStepper
    p = WalkerParams(hip_stiffness=10.0)
    y0, _, _ = default_initial_state(p)
    a, b = WalkerStepper(p, 1e-3, y0, bound=False), WalkerStepper(p, 1e-3, y0, bound=False)
    assert a.integ._free_entry is not a.integ.k.integrate      # the entry, not the dispatcher
    b.integ._free_entry = b.integ.k.integrate
    for k in range(1500):
        tau = 0.05 * math.sin(0.01 * k)
        ra = a.step(tau, -tau)
        with radau.numba_address_lookups():
            rb = b.step(tau, -tau)
        assert ra.status == rb.status == 0 and np.array_equal(a.y, b.y), k
    assert a.integ.stats() == b.integ.stats() and a.integ.stats()['events'] > 2
    t = a.integ.t + 1e-3
    for bad in (a.p.astype(np.float32), np.repeat(a.p, 2)[::2], a.p[None, :], list(a.p)):
        with pytest.raises(TypeError, match='1-D C-contiguous float64'):
            a.integ.advance_period(t, bad)
    with pytest.raises(ValueError, match='must be 1-D'):
        a.integ.advance(t, a.p[None, :])


def test_advance_period_refuses_a_step_log():
    model = WalkerModel(WalkerParams())
    integ = Radau(model, rtol=1e-6, step_log=10)
    integ.reset(0.0, default_initial_state(WalkerParams())[0], model.param_vector())
    with pytest.raises(RuntimeError, match='keeps no step log'):
        integ.advance_period(1e-3, model.param_vector())


def test_monitor_takes_the_latencies_from_the_crossings(ros):
    """Default latency_source: the per-stride p50/p99, slack and misses come from the
    lists each crossing carries (no /walker/state reader)."""
    from cpg_msgs.msg import GaitMetrics, SectionCrossing
    from cpgwalk_common.ros.qos import latched_qos
    from walker_sim.nodes.monitor_node import MonitorNode
    node = ros.add(MonitorNode(context=ros.ctx))
    assert node.from_crossings
    assert '/walker/state' not in [s.topic_name for s in node.subscriptions]
    out = []
    ros.probe.create_subscription(GaitMetrics, '/gait/metrics', out.append, latched_qos())
    pub = ros.probe.create_publisher(SectionCrossing, '/gait/crossings', latched_qos())
    ros.spin_until(lambda: pub.get_subscription_count() > 0)
    rows = [(0.0, 1, [9.0, 9.0], 0), (0.25, -1, [1e-3, 2e-3], 1), (0.5, 1, [3e-3, 4e-3], 3)]
    for t, d, lat, misses in rows:
        pub.publish(SectionCrossing(time=t, direction=d, loop_closed=True, x_hip=t,
                                    state_latency=lat, command_latency=lat, round_trip=lat,
                                    deadline_misses=misses))
    ros.spin_until(lambda: len(out) == 1)
    m = out[0]
    # the values before the first stride (9.0) do not count; those of both halves do
    assert m.round_trip_p50 == pytest.approx(np.percentile([1e-3, 2e-3, 3e-3, 4e-3], 50))
    assert m.slack_min == pytest.approx(0.05 - 4e-3)
    assert m.deadline_misses == 3


# -- the integrator: the first step after a switch ------------------------------------------

_walk = passive_walk       # helpers.offline: the same run for both test files


def test_adaptive_first_step_after_a_switch_keeps_the_gait_and_the_energy_balance():
    """The benchmark's 'after' settings: the stride converges as the tolerance is halved,
    and the power balance (passive: the walker's energy change is the ground's dissipation
    quadrature) holds as well as with the 'before' setting (rtol 1e-6, defaults)."""
    T_ref, S_ref, Wg_ref, _, _ = _walk(1e-11)
    *_, W_old, dE_old, st_old = _walk(1e-6)
    old_balance = abs(dE_old - W_old)
    errs = []
    for rtol in (4e-5, 2e-5, 1e-5):
        T, S, W_g, dE, st = _walk(rtol, atol_scale=5e-3, h_event_adapt=True)
        errs.append(max(abs(T - T_ref) / T_ref, abs(S - S_ref) / S_ref))
        if rtol <= 2e-5:
            assert abs(dE - W_g) <= 1.5 * old_balance, (rtol, dE - W_g, old_balance)
            assert W_g == pytest.approx(Wg_ref, rel=1e-4)
    assert errs[2] < 1e-5 and errs[2] < errs[0], errs
    # fewer rejected steps than when every switch starts from h_event
    *_, st_fixed = _walk(1e-5, atol_scale=5e-3)
    assert st['rejected'] < st_fixed['rejected']


# -- the benchmark commands -----------------------------------------------------------------

@pytest.mark.slow
def test_bench_passive_runs(cpgwalk):
    r = cpgwalk('bench', '--passive', '--quick', '--json', timeout=900)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert {row['label'] for row in d['rows']} == {'before', 'after'}
    assert all(row['strides'] > 5 and row['x_realtime'] > 0 for row in d['rows'])


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.usefixtures('no_leftover_nodes')
def test_bench_lockstep_runs(cpgwalk):
    r = cpgwalk('bench', '--lockstep', '--quick', '--duration', '2', timeout=1800)
    assert r.returncode == 0, r.stderr
    assert 'composed' in r.stdout and 'offline sampled loop' in r.stdout
    assert '3 s simulated per run' in r.stdout      # --duration 2 after --quick's 1 s warm start
    assert ' NO ' not in r.stdout           # every layout computed the same strides
    # walker_sim reports its loop's CPU (every row has a number in the walker us column)
    rows = [ln.split() for ln in r.stdout.splitlines()
            if ln.strip().startswith(('separate', 'composed'))]
    assert len(rows) == 5 and all('nan' not in row for row in rows), r.stdout


def test_bench_lockstep_refuses_a_bad_duration(cpgwalk):
    r = cpgwalk('bench', '--lockstep', '--duration', '0')
    assert r.returncode == 2 and '--duration must be > 0 s' in r.stderr and not r.stdout


# -- composed: the graph ----------------------------------------------------------------

@pytest.mark.graph
@pytest.mark.usefixtures('no_leftover_nodes')
def test_composed_graph_equals_the_offline_sampled_loop(offline_closed_loop, domain):
    run = Run(domain, '--composed', '--duration', '4', '--set',
              'walker_sim.warmup=3.0', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == 0, err
    g = json.loads(out)
    assert set(g['cpu_seconds']) == {'composed'}         # one process
    o = offline_closed_loop('--duration', '4', '--warmup', '3')
    assert len(g['strides']) == len(o['strides']) >= 6
    for a, b in zip(g['strides'], o['strides']):
        assert a['index'] == b['index']
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
            assert a[key] == b[key], key                # to the bit
        assert math.isfinite(a['round_trip_p99'])       # latencies from the crossings
    assert_lockstep_held_nothing_closed_loop(g, warmup=3.0)


@pytest.mark.slow
def test_bench_stepper_prints_the_four_calls_with_the_same_final_state(capsys):
    """`cpgwalk bench --stepper`: the rows in order, each ending in the first row's state,
    a ratio against the first row, and the bound row's pay-back length (what they measure
    is the host's; no speed is asserted)."""
    from walker_sim.bench import stepper
    res = stepper.run(quick=True)
    calls = [r['call'] for r in res['rows']]
    assert calls == ["dispatcher, numba's lookups (before)", "compiled entry, numba's lookups",
                     'compiled entry, memoized (not bound)', 'bound']
    assert all(r['same_state'] for r in res['rows'])
    assert res['rows'][0]['ratio_to_before'] == 1.0
    assert all(r['us_per_period'] > 0 and math.isfinite(r['ratio_to_before'])
               for r in res['rows'])
    # (the bound row's first call compiles only in a process that has not bound before:
    # in the suite's worker an earlier test may have, so its size is not asserted)
    assert all(r['first_call_seconds'] >= 0.0 for r in res['rows'])
    assert 'pays_after_periods' in res['rows'][3]
    stepper.print_table(res)
    out = capsys.readouterr().out
    assert out.count(' yes ') == 4 and 'vs before' in out
