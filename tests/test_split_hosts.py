"""`cpgwalk run --split-hosts`: the options (no ROS), the emulated link on its own (network
namespaces, no ROS), and the graph over it (one lockstep run against the offline loop;
one realtime run with a link cut, marked realtime and slow).

The namespace tests need root and iproute2's ``ip``; without them they are skipped with
that reason.
"""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest

from helpers import Run, cli
from helpers.graph import assert_lockstep_held_nothing_closed_loop
from cpgwalk_common import exit_codes
from walker_sim.cli.run import split_hosts as sh

NETNS = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which('ip') is None,
    reason='needs root and iproute2 (ip netns, ip link) for the network namespaces')


# -- the options ----------------------------------------------------------------------------


@pytest.mark.parametrize('argv, why', [
    (['--link-delay', '5'], '--link-delay needs --split-hosts'),
    (['--split-hosts', '--link-delay', '-1'], '--link-delay = -1 is out of range'),
    (['--split-hosts', '--link-delay', '20000'], 'allowed: 0 to 10000 ms'),
    (['--split-hosts', '--link-delay', '5', '--link-jitter', '6'], '--link-jitter = 6'),
    (['--split-hosts', '--link-loss', '100'], '--link-loss = 100 is out of range'),
    (['--split-hosts', '--link-loss', 'nan'], '--link-loss'),
    (['--split-hosts', '--mode', 'realtime', '--link-cut', '2'], "--link-cut '2' is not"),
    (['--split-hosts', '--mode', 'realtime', '--link-cut', '2:0'], 'D > 0'),
    (['--split-hosts', '--link-cut', '2:1'], '--link-cut with --mode lockstep'),
    (['--split-hosts', '--mode', 'realtime', '--link-cut', '40:1'], 'not within the run'),
    (['--split-hosts', '--composed'], '--composed with --split-hosts')])
def test_bad_link_options_are_refused_in_one_line_and_nothing_starts(capsys, argv, why):
    # only this process's namespaces (cpgw<pid>p/c/l) are its own: the other worker may be
    # running a split-host graph of its own at the same time
    mine = set(sh.names(os.getpid()).values())

    def own_namespaces():
        if not shutil.which('ip'):
            return set()
        listed = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True)
        return {line.split()[0] for line in listed.stdout.splitlines() if line.strip()} & mine

    before = own_namespaces()
    code, out, err = cli(capsys, 'run', *argv)
    assert code == exit_codes.BAD_ARGUMENTS and why in err, err
    assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err
    assert own_namespaces() == before == set()


def test_the_plan_puts_each_node_on_its_host_over_udp(tmp_path):
    from walker_sim.cli.main import build_parser
    from walker_sim.cli.run.plan import build_plan
    if os.geteuid() != 0 or shutil.which('ip') is None:
        pytest.skip('needs root and iproute2 (the plan checks the host)')
    args = build_parser().parse_args(['run', '--split-hosts', '--link-delay', '10',
                                      '--link-jitter', '2', '--link-loss', '0.5',
                                      '--log-dir', str(tmp_path)])
    plan = build_plan(args, environ={})
    assert plan.link == sh.LinkSpec(10.0, 2.0, 0.5)
    ns = sh.names(os.getpid())
    assert plan.prefix['cpg_left'][:4] == ['ip', 'netns', 'exec', ns['control']]
    assert plan.prefix['walker_sim'][:4] == ['ip', 'netns', 'exec', ns['plant']]
    assert 'ROS_STATIC_PEERS=%s' % sh.PLANT_ADDR in plan.prefix['cpg_right']
    assert plan.env['FASTDDS_BUILTIN_TRANSPORTS'] == 'UDPv4'
    assert plan.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    with open(plan.env['FASTRTPS_DEFAULT_PROFILES_FILE']) as fh:
        assert '<useBuiltinTransports>false</useBuiltinTransports>' in fh.read()


def test_the_outage_report_orders_the_events_of_a_cut():
    spec = sh.LinkSpec(10.0, 2.0, 0.0, 3.0, 0.5)
    link = SimpleNamespace(cut_down=100.0, cut_up=100.5, cut_sim=3.02)
    events = [(99.0, 'walker_sim/safety', {'event': 'tripped', 'leg': 'left'}),
              (100.02, 'walker_sim/safety', {'event': 'tripped', 'leg': 'left',
                                             'period': '5020'}),
              (100.6, 'cpg_left', {'event': 'resync', 'period': '5600',
                                   'samples_lost': '520'}),
              (100.65, 'walker_sim/safety', {'event': 'accepted_again', 'leg': 'left'})]
    rep = sh.link_report(spec, link, {'directions': {}}, events)
    cut = rep['cut']
    assert cut['down_s'] == 0.5 and cut['safe_state'] and cut['back']
    assert [e['after_down_s'] for e in cut['tripped']] == [pytest.approx(0.02)]  # not 99.0
    assert cut['resync'][0]['samples_lost'] == '520'
    lines = sh.link_lines(rep)
    assert lines[1].startswith('outage: link down at closed-loop 3.02 s for 0.50 s')
    assert 'cpg_left at period 5600 (520 samples lost)' in lines[2]
    assert sh.link_lines(None) == []


# -- the link alone: two namespaces, the relay between ---------------------------------------


def _in(ns, code, *args):
    return subprocess.Popen(['ip', 'netns', 'exec', ns, sys.executable, '-c', code] +
                            [str(a) for a in args], stdout=subprocess.PIPE, text=True)


ECHO = '''import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("0.0.0.0", 7777))
s.settimeout(5)
try:
    while True:
        d, a = s.recvfrom(100); s.sendto(d, a)
except socket.timeout:
    pass
'''
PING = '''import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(0.5)
rtts, lost = [], 0
for i in range(int(sys.argv[2])):
    t = time.monotonic(); s.sendto(b"%d" % i, (sys.argv[1], 7777))
    try:
        s.recvfrom(100); rtts.append(time.monotonic() - t)
    except socket.timeout:
        lost += 1
rtts.sort()
print(rtts[0], rtts[len(rtts) // 2], lost)
'''


@NETNS
def test_the_relay_delays_each_way_and_is_gone_afterwards(tmp_path):
    from walker_sim.cli.run.link import Link
    link = Link(sh.LinkSpec(15.0, 0.0, 0.0), str(tmp_path), 'lockstep')
    try:
        link.open()
        echo = _in(link.ns['control'], ECHO)
        time.sleep(0.5)
        ping = _in(link.ns['plant'], PING, sh.CONTROL_ADDR, 20)
        lo, mid, lost = ping.communicate(timeout=60)[0].split()
        echo.kill()
        echo.wait()
    finally:
        stats = link.close()
    # 2 x 15 ms a round trip (the first also waits for ARP's round trip over the link);
    # the relay runs at SCHED_FIFO but these two Python ends do not, and on a busy host
    # their wake-ups add milliseconds (a suite run had a median of 40.07 ms): below 60 ms,
    # a relay that delayed a frame twice each way would not pass
    assert int(lost) == 0 and 0.030 <= float(lo) <= float(mid) < 0.060
    assert stats['directions']['lp->lc']['sent'] >= 20
    names = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    assert not any(n in names for n in link.ns.values())


# -- the graph over the link --------------------------------------------------------------------


@NETNS
def test_lockstep_over_a_slow_link_equals_the_offline_loop(offline_closed_loop, domain):
    """The same strides as one host (test_graph compares that one with the same offline
    run): the link's delay changes when the messages arrive, never what they say."""
    run = Run(domain, '--split-hosts', '--link-delay', '5', '--link-jitter', '1',
              '--duration', '4', '--set', 'walker_sim.warmup=3.0', '--json')
    code, out, err = run.wait(timeout=300)
    assert code == 0, err
    g = json.loads(out)
    o = offline_closed_loop('--duration', '4', '--warmup', '3')
    assert len(g['strides']) == len(o['strides']) >= 6
    for a, b in zip(g['strides'], o['strides']):
        for key in ('t_start', 't_end', 'T', 'S', 'W', 'E_exp', 'eta', 'E_m'):
            assert a[key] == pytest.approx(b[key], rel=1e-12, abs=0.0), key
    assert_lockstep_held_nothing_closed_loop(g, warmup=3.0)
    relay = g['link']['relay']
    assert relay['held_ms']['p50'] == pytest.approx(5.0, abs=1.5)
    assert all(d['sent'] > 1000 for d in relay['directions'].values())


@NETNS
@pytest.mark.realtime
@pytest.mark.slow
def test_realtime_over_a_10_ms_link_and_a_cut_trips_to_the_safe_state_and_resyncs(domain):
    """One realtime run over 10 +- 2 ms with a 0.5 s cut: the link's delay in the
    latencies, the cut in the summary, both hips' watchdogs tripped (zero torque) by it,
    and after it commands taken again. Deadline misses are not asserted: on a busy shared
    machine the loop misses periods with or without the link (tests may not assume that
    stalls never happen); the docs give the figures measured on a quieter one."""
    run = Run(domain, '--split-hosts', '--mode', 'realtime', '--link-delay', '10',
              '--link-jitter', '2', '--link-cut', '3:0.5', '--duration', '7',
              '--set', 'walker_sim.warmup=2.0', '--json')
    code, out, err = run.wait(timeout=300)
    assert code in (exit_codes.OK, exit_codes.NOT_VALID), err    # the cut's misses count
    g = json.loads(out)
    cut = g['link']['cut']
    # the link's 2 x 10 ms in the round trip, judged on the strides before the cut (the
    # whole run's median moves with the outage's late backlog: 43 ms in one CI run)
    # (a stride the busy host stalled through has no round trip: None)
    before = [x['round_trip_p50'] for x in g['strides']
              if x['t_end'] - 2.0 < cut['down_at_closed_loop_s']
              and x['round_trip_p50'] is not None]
    assert before, g['strides'][:3]
    assert 1e3 * sorted(before)[len(before) // 2] == pytest.approx(22.0, abs=6.0), before
    assert g['link']['relay']['held_ms']['p50'] == pytest.approx(10.0, abs=1.0)
    assert cut['down_s'] == pytest.approx(0.5, abs=0.2) and cut['down_at_closed_loop_s'] >= 3
    assert cut['safe_state'] and {e['leg'] for e in cut['tripped']} == {'left', 'right'}
    assert cut['back'], cut
    # realtime by default: the loop nodes asked for SCHED_FIFO 50 themselves (no flag)
    assert g['rt_priority_asked'] == 50
    assert g['rt_priority'] == {'walker_sim': 50, 'cpg_left': 50, 'cpg_right': 50}


@NETNS
def test_namespaces_left_by_a_killed_run_are_removed_by_the_next():
    dead = 4194303 + 1          # above the kernel's largest pid: no such process
    name = 'cpgw%dp' % dead
    subprocess.run(['ip', 'netns', 'add', name], check=True)
    mine = sh.names(os.getpid())['plant']
    assert sh.remove_stale() == [name]
    names = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    assert name not in names and mine not in names
