"""Disturbances in the running graph: a push given to `cpgwalk run` lands on the control
period the offline sampled loop puts it on (strides equal to the bit), is published on
/walker_sim/disturbance and recorded; bad requests to ~/disturb (the service and `cpgwalk
disturb`) are refused with the value named and change nothing; the monitor's recovery
report is the offline strides'. One recorded graph run for all of it."""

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
PUSH = ('--push', '1', '--push-at-stride', '1', '--push-phase', '0.3',
        '--push-duration', '0.05')
RUN = ('--duration', '3', *PUSH)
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
    """The run, with the bad requests sent while it walks (the last: a second push while
    the first is still to come or acting, or on a stride that has begun)."""
    bag = tmp_path_factory.mktemp('dist') / 'run'
    answers = []
    with leased_domain() as domain, graph_slot(exclusive=False):
        run = Run(domain, *RUN, '--set', 'walker_sim.warmup=%s' % WARMUP,
                  '--set', 'monitor.recovery_tol=%r' % TOL, '--record', str(bag), '--json')
        # started at once: it waits for walker_sim's service (a 3 s run is over before a
        # second process has started up); the push given at start is still to come then
        cli = subprocess.Popen([CPGWALK, 'disturb', 'push', '3', '--at-stride', '1',
                                '--timeout', '240'], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env_for(domain))
        probe = Probe(domain)
        try:
            probe.wait_strides(1, timeout=240)      # stride 1 has begun
            for req, _ in BAD:
                answers.append(_call(probe, **req))
        finally:
            probe.close()
            cli_out, cli_err = cli.communicate(timeout=300)
            code, out, err = run.wait(timeout=300)
    cli = subprocess.CompletedProcess(cli.args, cli.returncode, cli_out, cli_err)
    assert code == 0, err
    return bag, json.loads(out), answers, cli


def test_the_push_lands_on_the_offline_period_and_the_strides_equal_it(
        disturbed, offline_closed_loop):
    bag, g, _, _ = disturbed
    o = offline_closed_loop('--duration', '3', '--warmup', WARMUP, *PUSH)
    plain = offline_closed_loop('--duration', '3', '--warmup', WARMUP)
    assert len(g['strides']) == len(o['strides']) >= 3
    for a, b in zip(g['strides'], o['strides']):
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'E_m'):
            assert a[key] == b[key], key
    assert any(a['T'] != b['T'] for a, b in zip(o['strides'], plain['strides']))
    # on the bag: one push, at the period the offline loop puts it on
    msgs = [m for t, _, _, m in BagReader(str(bag)).messages(['/walker_sim/disturbance'])]
    assert len(msgs) == 1
    m = msgs[0]
    t_on = g['strides'][1]['t_start'] + 0.3 * g['strides'][0]['T']
    assert (m.kind, m.stride, m.magnitude) == ('push', 1, 1.0)
    assert m.period == math.ceil(t_on / H - 1e-9) and m.duration == pytest.approx(0.05)
    assert (m.floor_right, m.floor_left) == (0.0, 0.0)


def test_bad_requests_are_refused_naming_the_value(disturbed):
    _, _, answers, cli = disturbed
    for res, (_, why) in zip(answers, BAD):
        assert not res.accepted and why in res.reason, res.reason
    # the push given at start is still to come or acting, or stride 1 has begun
    assert cli.returncode == 2 and 'walker_sim refused the push' in cli.stderr, cli.stderr
    assert len(cli.stderr.strip().splitlines()) == 1


def test_the_monitor_reports_the_recovery_the_offline_strides_show(disturbed):
    bag, g, _, _ = disturbed

    class S:
        def __init__(self, d):
            self.__dict__.update(d)
    r = RecoveryTracker(TOL)
    r.disturbance('push', 1.0, g['strides'][1]['t_start'], 1)   # before stride 1 ends
    ended = []
    for st in g['strides']:
        ended += r.stride(S(st))
    got = []
    for _, _, _, arr in BagReader(str(bag)).messages(['/diagnostics']):
        for st in arr.status:
            if st.name == 'monitor/recovery':
                got.append({kv.key: kv.value for kv in st.values})
    assert len(ended) == 1 and ended[0].outcome == 'recovered'
    assert [(e.outcome, e.strides) for e in ended] == [
        (d['outcome'], int(d['strides'])) for d in got]
    # and on the run's report (the console prints it; --json has it in `diagnostics`)
    assert any(d.startswith('monitor/recovery: recovered from the push 1 N at stride 1')
               for d in g['diagnostics']), g['diagnostics']
    assert float(got[0]['extra_energy']) == pytest.approx(ended[0].extra_energy, rel=1e-6,
                                                           abs=1e-12)
