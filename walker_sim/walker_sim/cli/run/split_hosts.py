"""`cpgwalk run --split-hosts`: the graph on two emulated hosts joined by one link (no ROS).

The plant side (walker_sim, the monitor, the recorder, and `cpgwalk run`'s own node) runs
in one network namespace, the controller side (cpg_left, cpg_right) in another; each has
only its loopback and one Ethernet interface, ``eth0``, with an address of
:data:`SUBNET`. The two ``eth0`` are not joined directly: each is one end of a veth pair
whose other end is in a third namespace, the link, where :mod:`.link_relay` copies every
frame from one side to the other after the link's delay (with jitter) unless the loss
drops it. (The Linux netem qdisc would do that job in the kernel; the kernel of these
machines is built without it, CONFIG_NET_SCH_NETEM, so the relay emulates the link in
user space, at SCHED_FIFO in realtime mode.) ``--link-cut T:D`` takes the link's interfaces
down at closed-loop second T for D seconds of wall time: both hosts lose carrier, as when a
cable is pulled.

DDS runs over UDP only (Fast DDS's shared memory would bypass the link, since every process
is on one machine: :data:`PROFILE`, and ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``); discovery
is the subnet's (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``) with the other side's address as
a static peer; there is nothing else in either namespace to discover. The reliable topics
repair a lost packet by a NACK: the profile makes writers announce their state every
:data:`HEARTBEAT_MS` ms and both sides answer at once, so a repair costs about one round
trip of the link instead of Fast DDS's default 3 s heartbeat.

The namespaces are named ``cpgw<pid>p``, ``cpgw<pid>c`` and ``cpgw<pid>l`` and removed at the
end of the run, also when it fails or is interrupted (:meth:`Link.close`); namespaces left
by a run that was killed (SIGKILL) are removed by the next split-host run.
"""

import dataclasses
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional

SUBNET = '10.213.0.%d/24'
PLANT_ADDR, CONTROL_ADDR = '10.213.0.1', '10.213.0.2'
PLANT_NODES = ('walker_sim', 'monitor', 'recorder')
CONTROL_NODES = ('cpg_left', 'cpg_right')
MAX_DELAY_MS = 10000.0
DOMAIN = 0          # the ROS domain of a split-host run unless ROS_DOMAIN_ID says otherwise
#: the variables `cpgwalk run`'s own node takes from the graph's environment on the plant
WATCHER_VARS = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS',
                'FASTDDS_BUILTIN_TRANSPORTS', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                'FASTDDS_DEFAULT_PROFILES_FILE')
HEARTBEAT_MS = 2
PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- written by cpgwalk run --split-hosts (walker_sim.cli.run.split_hosts): UDP only, so
     that every message crosses the emulated link; fast repair of a lost packet -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor><transport_id>udp</transport_id><type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cpgwalk_split" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>udp</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>%(lease)s
    </rtps>
  </participant>
  <data_writer profile_name="cpgwalk_split_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>%(heartbeat_ns)d</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
    </times>
  </data_writer>
  <data_reader profile_name="cpgwalk_split_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
"""
LEASE = """
      <builtin><discovery_config>
        <leaseDuration><sec>%(lease)d</sec></leaseDuration>
        <leaseAnnouncement><sec>0</sec><nanosec>%(announce_ns)d</nanosec></leaseAnnouncement>
      </discovery_config></builtin>"""


def add_arguments(p) -> None:
    from walker_sim.arg_types import finite_float
    p.add_argument('--split-hosts', action='store_true',
                   help='run walker_sim and the monitor on one emulated host and the CPGs '
                        'on another (two network namespaces joined by an emulated link, '
                        'DDS over UDP only); needs root and iproute2 (ip)')
    p.add_argument('--link-delay', type=finite_float('--link-delay'), default=0.0,
                   metavar='MS', help='one-way delay of the link [ms] (0 to %g; default 0)'
                   % MAX_DELAY_MS)
    p.add_argument('--link-jitter', type=finite_float('--link-jitter'), default=0.0,
                   metavar='MS', help='jitter of the delay [ms]: each frame\'s delay is drawn '
                                      'uniformly within +- MS of --link-delay (0 to the '
                                      'delay; default 0)')
    p.add_argument('--link-loss', type=finite_float('--link-loss'), default=0.0,
                   metavar='PERCENT', help='frames lost at random [%%] (0 to below 100; '
                                           'default 0)')
    p.add_argument('--link-cut', metavar='T:D',
                   help='take the link down at closed-loop second T (sim time after the warm '
                        'start) for D seconds of wall time (realtime mode)')


@dataclasses.dataclass(frozen=True)
class LinkSpec:
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    loss_percent: float = 0.0
    cut_at: Optional[float] = None      # closed-loop sim seconds
    cut_for: Optional[float] = None     # wall seconds

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _cut(text: str):
    m = re.fullmatch(r'\s*([0-9.eE+-]+)\s*:\s*([0-9.eE+-]+)\s*', text or '')
    try:
        t, d = float(m.group(1)), float(m.group(2))
    except (AttributeError, ValueError):
        t = d = math.nan
    if not (math.isfinite(t) and math.isfinite(d) and t >= 0 and d > 0):
        raise ValueError('--link-cut %r is not allowed; allowed: T:D, the closed-loop second '
                         'T >= 0 at which the link goes down and the D > 0 seconds it stays '
                         'down, e.g. 5:0.5' % text)
    return t, d


def link_spec(args) -> Optional[LinkSpec]:
    """The link of ``--split-hosts`` (None without it); ValueError naming the option when
    one is out of range or given without --split-hosts."""
    delay, jitter, loss, cut = (getattr(args, 'link_%s' % k, d) for k, d in (
        ('delay', 0.0), ('jitter', 0.0), ('loss', 0.0), ('cut', None)))
    given = [o for o, v in (('--link-delay', delay), ('--link-jitter', jitter),
                            ('--link-loss', loss), ('--link-cut', cut)) if v not in (0.0, None)]
    if not getattr(args, 'split_hosts', False):
        if given:
            raise ValueError('%s needs --split-hosts (the link is between the two emulated '
                             'hosts)' % given[0])
        return None
    if not 0.0 <= delay <= MAX_DELAY_MS:
        raise ValueError('--link-delay = %g is out of range; allowed: 0 to %g ms'
                         % (delay, MAX_DELAY_MS))
    if not 0.0 <= jitter <= delay:
        raise ValueError('--link-jitter = %g is out of range; allowed: 0 to the delay '
                         '(--link-delay %g ms), so that no frame has a negative delay'
                         % (jitter, delay))
    if not 0.0 <= loss < 100.0:
        raise ValueError('--link-loss = %g is out of range; allowed: 0 <= PERCENT < 100'
                         % loss)
    t = d = None
    if cut is not None:
        t, d = _cut(cut)
        if args.mode != 'realtime':
            raise ValueError('--link-cut with --mode lockstep is not allowed: lockstep waits '
                             'for every command, so a cut only pauses it; allowed: --mode '
                             'realtime')
        if args.duration is not None and t >= args.duration:
            raise ValueError('--link-cut %s: T = %g is not within the run (--duration %g)'
                             % (cut, t, args.duration))
    return LinkSpec(delay, jitter, loss, t, d)


def check_host(args, environ=None) -> None:
    """ValueError when this host or the other options cannot run a split-host graph."""
    for opt, on in (('--composed', getattr(args, 'composed', False)),
                    ('--foxglove', getattr(args, 'foxglove', None) is not None),
                    ('--secure', bool(getattr(args, 'secure', None)))):
        if on:
            raise ValueError('%s with --split-hosts is not supported: %s' % (
                opt, {'--composed': 'one process cannot be on both hosts',
                      '--foxglove': 'the bridge would listen inside the plant\'s namespace, '
                                    'out of reach', '--secure': 'the security profile and '
                                    'the link\'s UDP-only profile are not merged'}[opt]))
    if os.geteuid() != 0:
        raise ValueError('--split-hosts needs root: it makes network namespaces and a veth '
                         'link (ip netns, ip link); run as root')
    if shutil.which('ip') is None:
        raise ValueError('--split-hosts needs iproute2\'s ip (Debian package iproute2)')


def names(pid: int) -> Dict[str, str]:
    return {side: 'cpgw%d%s' % (pid, side[0]) for side in ('plant', 'control', 'link')}


def node_prefix(node: str, ns: Dict[str, str]) -> List[str]:
    """The command prefix that starts ``node`` on its host, with the other host as its
    discovery peer."""
    control = node in CONTROL_NODES
    return ['ip', 'netns', 'exec', ns['control' if control else 'plant'], 'env',
            'ROS_STATIC_PEERS=%s' % (PLANT_ADDR if control else CONTROL_ADDR)]


def environment(env: dict, log_dir: str, respawn: bool) -> str:
    """The split-host variables of the graph's environment; the profile's path."""
    os.makedirs(log_dir, exist_ok=True)
    path = os.path.join(log_dir, 'fastdds_split_hosts_profile.xml')
    from walker_sim.cli.run import deploy
    lease = LEASE % {'lease': deploy.RESPAWN_LEASE_S,
                     'announce_ns': int(deploy.RESPAWN_ANNOUNCE_S * 1e9)} if respawn else ''
    with open(path, 'w') as fh:
        fh.write(PROFILE % {'lease': lease, 'heartbeat_ns': HEARTBEAT_MS * 1000000})
    for v in deploy.PROFILE_VARS:
        env[v] = path
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    env['ROS_STATIC_PEERS'] = CONTROL_ADDR
    return path


def _ip(*argv, check=True) -> subprocess.CompletedProcess:
    r = subprocess.run(['ip'] + list(argv), capture_output=True, text=True)
    if check and r.returncode != 0:
        raise RuntimeError('ip %s failed: %s' % (' '.join(argv), r.stderr.strip()))
    return r


def remove_stale(prefix: str = 'cpgw') -> List[str]:
    """Remove the namespaces of split-host runs whose process is gone; their names."""
    out = _ip('netns', 'list', check=False).stdout.split()
    gone = []
    for name in out:
        m = re.fullmatch(r'%s(\d+)[pcl]' % prefix, name)
        if m and not os.path.exists('/proc/%s' % m.group(1)):
            _ip('netns', 'del', name, check=False)
            gone.append(name)
    return gone


# -- the report ----------------------------------------------------------------------------


def link_report(spec: LinkSpec, link, stats: Optional[dict], events) -> dict:
    """``--json``'s ``link``: the link asked for, what the relay did (frames, losses, the
    delays it achieved), and with a cut the outage: when the link went down and up again
    (closed-loop sim time and wall seconds), the watchdog's trips and releases and the CPGs'
    re-synchronisations that followed, from the nodes' events (monotonic times of
    arrival ``events``: (t, node, key-values))."""
    out = {'spec': spec.as_dict(), 'relay': stats or {}}
    down, up = getattr(link, 'cut_down', None), getattr(link, 'cut_up', None)
    if spec.cut_at is None:
        return out
    cut = {'down_at_closed_loop_s': getattr(link, 'cut_sim', None),
           'down_s': None if down is None or up is None else up - down,
           'tripped': [], 'accepted_again': [], 'resync': []}
    for t, node, kv in events:
        if down is None or t < down:
            continue
        ev = kv.get('event')
        after_up = None if up is None else t - up
        if node == 'walker_sim/safety' and ev in ('tripped', 'accepted_again'):
            cut[ev].append({'leg': kv.get('leg', ''), 'after_down_s': t - down,
                            'after_up_s': after_up, 'period': kv.get('period')})
        elif ev == 'resync':
            cut['resync'].append({'node': node, 'period': kv.get('period'),
                                  'samples_lost': kv.get('samples_lost'),
                                  'after_up_s': after_up})
    cut['safe_state'] = bool(cut['tripped'])
    cut['back'] = bool(cut['accepted_again']) and up is not None
    out['cut'] = cut
    return out


def link_lines(rep: Optional[dict]) -> List[str]:
    """The summary's lines on the link (nothing without --split-hosts)."""
    if not rep:
        return []
    s, r = rep['spec'], rep.get('relay') or {}
    held = r.get('held_ms') or {}
    dirs = r.get('directions') or {}
    frames = sum(d.get('frames', 0) for d in dirs.values())
    lost = sum(d.get('lost', 0) for d in dirs.values())
    refused = sum(d.get('refused', 0) for d in dirs.values())

    def ms(x):
        return 'n/a' if x is None else '%.2f' % x
    lines = ['link: delay %g ms +- %g ms, loss %g %%: %d frames, %d lost, %d refused while '
             'down; held p50/p99/max %s/%s/%s ms' % (
                 s['delay_ms'], s['jitter_ms'], s['loss_percent'], frames, lost, refused,
                 ms(held.get('p50')), ms(held.get('p99')), ms(held.get('max')))]
    cut = rep.get('cut')
    if cut is not None:
        trips = ', '.join('%s after %.3f s' % (e['leg'], e['after_down_s'])
                          for e in cut['tripped']) or 'none'
        back = ', '.join('%s %.3f s after the link returned' % (e['leg'], e['after_up_s'])
                         for e in cut['accepted_again'] if e['after_up_s'] is not None)
        sync = ', '.join('%s at period %s (%s samples lost)' % (e['node'], e['period'],
                                                                e['samples_lost'])
                         for e in cut['resync']) or 'none'
        lines += ['outage: link down at closed-loop %s s for %s s; watchdog tripped (safe '
                  'state, zero torque): %s' % (ms(cut['down_at_closed_loop_s']),
                                               ms(cut['down_s']), trips),
                  '  commands accepted again: %s; re-synchronised: %s'
                  % (back or 'not by the end', sync)]
    return lines
