"""Disturbances in the running graph: a step given to `cpgwalk run` and a push asked for
through ~/disturb while it walks land on the control periods the offline sampled loop
puts them on (strides equal to the bit), are published on /walker_sim/disturbance and
recorded; bad requests (the service and `cpgwalk disturb`) are refused with the value
named and change nothing; the monitor's recovery report is the strides', and the run's
--json lists both. One recorded graph run for all of it."""

import json
import math
import subprocess

import pytest

from helpers import CPGWALK, Probe, Run, env_for, leased_domain
from helpers.graph import graph_slot
from walker_sim.bag.reader import BagReader
from walker_sim.core.recovery import RecoveryTracker

pytestmark = [pytest.mark.usefixtures('no_leftover_nodes'), pytest.mark.graph]

H = 1e-3
STEP = ('--step', '-0.002', '--step-at-stride', '1')
#: the live push: 1 N for 50 ms from phase 0.3 of the next stride
LIVE = dict(kind='push', magnitude=1.0, duration=0.05, phase=0.3, at_stride=0)
DURATION = '4'
WARMUP = '1.0'
#: the monitor's tolerance for "recovered" (after 1 s of warm start the gait still drifts
#: by a few per cent a stride: 1 % is not reached within the run)
TOL = 0.05
#: (request, what the refusal must name)
BAD = [(dict(kind='push', magnitude=math.nan), 'magnitude = nan'),
       (dict(kind='step', magnitude=10.0), 'step = 10.0 is out of range'),
       (dict(kind='push', magnitude=3.0, duration=-1.0), 'push_duration = -1.0'),
       (dict(kind='push', magnitude=3.0, phase=1.5), 'push_phase = 1.5'),
       (dict(kind='kick', magnitude=3.0), "kind = 'kick'"),
       (dict(kind='push', magnitude=3.0, at_stride=1), 'at_stride = 1 has begun')]


def _call(probe, **fields):
    from cpg_msgs.srv import Disturb
    cli = probe.node.create_client(Disturb, '/walker_sim/disturb')
    assert cli.wait_for_service(timeout_sec=30.0)
    req = Disturb.Request(kind=fields.get('kind', 'push'),
                          magnitude=float(fields.get('magnitude', 0.0)),
                          duration=float(fields.get('duration', 0.1)),
                          phase=float(fields.get('phase', 0.0)),
                          at_stride=int(fields.get('at_stride', 0)))
    fut = cli.call_async(req)
    probe.ex.spin_until_future_complete(fut, timeout_sec=30.0)
    assert fut.done()
    return fut.result()


@pytest.fixture(scope='module')
def disturbed(tmp_path_factory):
    """The run with the step; the live push and the bad requests sent while it walks
    (the last: a second push while the first is still to come or acting, or on a stride
    that has begun)."""
    bag = tmp_path_factory.mktemp('dist') / 'run'
    answers = []
    with leased_domain() as domain, graph_slot(exclusive=False):
        run = Run(domain, '--duration', DURATION, *STEP, '--set', 'walker_sim.warmup=%s' % WARMUP,
                  '--set', 'monitor.recovery_tol=%r' % TOL, '--record', str(bag), '--json')
        # started at once: it waits for walker_sim's service (a 3 s run is over before a
        # second process has started up): refused, the step at stride 1 still to come or
        # stride 1 begun
        cli = subprocess.Popen([CPGWALK, 'disturb', 'step', '0.001', '--at-stride', '1',
                                '--timeout', '240'], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env_for(domain))
        probe = Probe(domain)
        try:
            probe.wait_strides(1, timeout=240, run=run)      # stride 1 has begun
            live = _call(probe, **LIVE)
            for req, _ in BAD:
                answers.append(_call(probe, **req))
        finally:
            probe.close()
            cli_out, cli_err = cli.communicate(timeout=300)
            code, out, err = run.wait(timeout=300)
    cli = subprocess.CompletedProcess(cli.args, cli.returncode, cli_out, cli_err)
    assert code == 0, err
    assert live.accepted, live.reason
    return bag, json.loads(out), answers, cli, live.stride


def _disturbances(bag):
    return [m for _, _, _, m in BagReader(str(bag)).messages(['/walker_sim/disturbance'])]


def test_the_step_and_the_live_push_land_on_the_offline_periods_and_strides_equal_it(
        disturbed, offline_closed_loop):
    bag, g, _, _, n = disturbed
    push = ('--push', '1', '--push-at-stride', str(n), '--push-phase', '0.3',
            '--push-duration', '0.05')
    o = offline_closed_loop('--duration', DURATION, '--warmup', WARMUP, *STEP, *push)
    step_only = offline_closed_loop('--duration', DURATION, '--warmup', WARMUP, *STEP)
    assert len(g['strides']) == len(o['strides']) > n + 1
    for a, b in zip(g['strides'], o['strides']):
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'E_m'):
            assert a[key] == b[key], key
    # the live push did something
    assert any(a['T'] != b['T'] for a, b in zip(o['strides'], step_only['strides']))
    # on the bag: the step, then the push, at the periods the offline loop puts them on
    step, live = _disturbances(bag)
    # and in the run's --json, as walker_sim published them
    assert [(d['kind'], d['stride'], d['period'], d['time'], d['magnitude'], d['duration'])
            for d in g['disturbances']] == [(m.kind, m.stride, m.period, m.time, m.magnitude,
                                             m.duration) for m in (step, live)]
    st = g['strides']
    assert (step.kind, step.stride, step.magnitude, step.duration) == ('step', 1, -0.002, 0.0)
    assert step.period == math.ceil(st[1]['t_start'] / H)
    assert (step.floor_right, step.floor_left) == (-0.002, 0.0)    # the right leg swings
    t_on = st[n]['t_start'] + 0.3 * st[n - 1]['T']
    assert (live.kind, live.stride, live.magnitude) == ('push', n, 1.0)
    assert live.period == math.ceil(t_on / H - 1e-9) and live.duration == pytest.approx(0.05)
    assert live.time == live.period * H


def test_bad_requests_are_refused_naming_the_value(disturbed):
    _, _, answers, cli, _ = disturbed
    for res, (_, why) in zip(answers, BAD):
        assert not res.accepted and why in res.reason, res.reason
    # the step given at start is still to come, or stride 1 has begun
    assert cli.returncode == 2 and 'walker_sim refused the step' in cli.stderr, cli.stderr
    assert len(cli.stderr.strip().splitlines()) == 1


def test_the_monitor_reports_the_recovery_the_strides_show(disturbed):
    bag, g, _, _, _ = disturbed

    class S:
        def __init__(self, d):
            self.__dict__.update(d)
    # the same watch, fed the recorded disturbances and the run's strides in time order
    r = RecoveryTracker(TOL)
    events = [(m.time, 0, m) for m in _disturbances(bag)] + [
        (st['t_end'], 1, st) for st in g['strides']]
    ended = []
    for _, is_stride, x in sorted(events, key=lambda e: (e[0], e[1])):
        if is_stride:
            ended += r.stride(S(x))
        else:
            r.disturbance(x.kind, x.magnitude, x.time, x.stride)
    got = []
    for _, _, _, arr in BagReader(str(bag)).messages(['/diagnostics']):
        for st in arr.status:
            if st.name == 'monitor/recovery':
                got.append({kv.key: kv.value for kv in st.values})
    assert ended, 'no watch ended within the run'
    assert [(e.kind, e.outcome, e.strides) for e in ended] == [
        (d['kind'], d['outcome'], int(d['strides'])) for d in got]
    for e, d in zip(ended, got):
        assert float(d['extra_energy']) == pytest.approx(e.extra_energy, rel=1e-6,
                                                          abs=1e-12)
    # and on the run's report (the console prints it; --json has it in `diagnostics` and,
    # as numbers, in `recovery`)
    assert sum(d.startswith('monitor/recovery: ') for d in g['diagnostics']) == len(got)
    assert [(r['kind'], r['outcome'], r['strides'], r['stride']) for r in g['recovery']] == [
        (e.kind, e.outcome, e.strides, e.stride) for e in ended]
    for e, r in zip(ended, g['recovery']):
        assert r['time'] == e.t
        assert r['extra_energy'] == pytest.approx(e.extra_energy, rel=1e-6, abs=1e-12)
        assert r['extra_cost'] == pytest.approx(e.extra_cost, rel=1e-6, abs=1e-12)
