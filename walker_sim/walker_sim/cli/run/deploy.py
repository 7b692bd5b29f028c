"""`cpgwalk run` for deployment: realtime settings, respawn of a dead CPG, DDS Security.

The options (README: "Deploying", "Realtime" and "Security"):

* ``--rt-priority N``, ``--lock-memory``, ``--cpu-affinity LIST``: the realtime settings
  (``cpgwalk_common.realtime_options``) of the three nodes of the loop (walker_sim,
  cpg_left, cpg_right), passed as ``-p`` before the user's ``--set`` (so a ``--set`` wins);
  the monitor and the recorder are not in the loop and keep their defaults. In realtime
  mode the loop nodes ask for SCHED_FIFO at :data:`DEFAULT_RT_PRIORITY` and locked memory
  by default, as ros2_control's controller manager does (``--rt-priority 0`` opts out of
  both; ``--no-lock-memory`` of the lock alone). SCHED_FIFO is refused in lockstep mode: a
  lockstep graph computes as fast as it can, and at a realtime priority it would take
  every core from the rest of the machine; lockstep's defaults stay normal scheduling.
  What each loop node got is read back from the kernel (:func:`sched_priority`) for the
  run's summary and ``--json`` (``rt_priority``).
* ``--respawn``: a CPG node that dies while the walker runs is started again with the same
  command line, as ``ros2 launch``'s ``respawn=True`` does (at most :data:`MAX_RESPAWNS`
  times per node; a node that refused its parameters is not restarted). The new process
  re-synchronises with the walker's period counter (the CPG node's ``_resync``), and
  every outage is reported: which node, when it died (wall seconds since the run
  started), its exit status, when it was restarted and when it was back (its re-sync
  report on /diagnostics), and the period it came back at. walker_sim (the plant, the
  hardware side), the monitor and the recorder are not restarted: their death still ends
  the run with exit code 3.
* ``--secure KEYSTORE``: SROS2, the graph with ``ROS_SECURITY_ENABLE=true``,
  ``ROS_SECURITY_STRATEGY=Enforce`` and ``ROS_SECURITY_KEYSTORE``; each node gets the
  enclave ``/<node name>`` and `cpgwalk run`'s own node ``/cpgwalk_run``. Only where a
  ROS 2 Jazzy from the ROS repositories is installed (``/opt/ros/jazzy``): the Fast DDS of
  the PyPI wheels has no security plugins, so there it is refused (exit 2).
"""

import argparse
import dataclasses
import os
import signal
import subprocess
import time
from typing import Dict, List, Optional

from cpgwalk_common.realtime_options import parse_cpu_list
from cpgwalk_common import exit_codes

LOOP_NODES = ('walker_sim', 'cpg_left', 'cpg_right')
#: the SCHED_FIFO priority of the loop nodes in realtime mode unless --rt-priority says
#: otherwise: ros2_control's controller manager asks for the same by default
DEFAULT_RT_PRIORITY = 50
RESPAWNABLE = ('cpg_left', 'cpg_right')
MAX_RESPAWNS = 5            # per node and run
SYSTEM_ROS = '/opt/ros/jazzy'
WATCHER_ENCLAVE = '/cpgwalk_run'
NO_SECURITY = ('--secure needs DDS Security, which this installation does not have: the Fast '
               'DDS of the PyPI ROS 2 wheels is built without the security plugins '
               '(authentication, access control, cryptography), and no ROS 2 Jazzy from the '
               'ROS repositories is installed (%s). Run without --secure (discovery then '
               'stays on localhost unless --discovery subnet), or on a host with %s')


def add_arguments(p) -> None:
    """The deployment options of `cpgwalk run`."""
    p.add_argument('--rt-priority', type=_priority, default=None, metavar='N',
                   help='SCHED_FIFO priority 1-99 of walker_sim and the CPGs (their loop '
                        'and middleware threads); 0: normal scheduling. Default: %d in '
                        '--mode realtime, normal scheduling in lockstep (which refuses a '
                        'priority above 0). A host that refuses it is warned about and '
                        'the run goes on at normal priority; the summary says what each '
                        'node got' % DEFAULT_RT_PRIORITY)
    p.add_argument('--lock-memory', action=argparse.BooleanOptionalAction, default=None,
                   help='lock the memory of walker_sim and the CPGs (mlockall); default: '
                        'on in --mode realtime with a priority above 0, else off')
    p.add_argument('--cpu-affinity', type=_cpus, default='', metavar='LIST',
                   help='CPUs for walker_sim and the CPGs, as taskset lists them ("1", '
                        '"0,1"); default: all')
    p.add_argument('--respawn', action='store_true',
                   help='restart a CPG node that dies (at most %d times each); the run '
                        'reports every outage' % MAX_RESPAWNS)
    p.add_argument('--secure', metavar='KEYSTORE',
                   help='run with DDS Security (SROS2, Enforce) from this keystore; needs '
                        'ROS 2 Jazzy from the ROS repositories (%s)' % SYSTEM_ROS)


def _priority(text):
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= 99:
        raise argparse.ArgumentTypeError('--rt-priority %r is not allowed; allowed: an '
                                         'integer from 0 (off) to 99' % text)
    return n


def _cpus(text):
    """--cpu-affinity: a CPU list (as taskset writes it) of CPUs this process may run on:
    the nodes would only warn that the host refused the others, and run anywhere."""
    try:
        cpus = parse_cpu_list(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError('--cpu-affinity: %s' % e)
    try:
        usable = os.sched_getaffinity(0)
    except AttributeError:          # no sched_getaffinity: the nodes judge
        usable = None
    missing = sorted(set(cpus) - usable) if usable and cpus else []
    if missing:
        raise argparse.ArgumentTypeError(
            '--cpu-affinity %s: CPU %s %s not available here; allowed: CPUs of %s'
            % (text, ', '.join(map(str, missing)), 'is' if len(missing) == 1 else 'are',
               ','.join(map(str, sorted(usable)))))
    return text.strip()


def rt_priority(args) -> int:
    """The SCHED_FIFO priority the loop nodes are asked for: ``--rt-priority``, else
    :data:`DEFAULT_RT_PRIORITY` in realtime mode and 0 (normal scheduling) in lockstep."""
    prio = getattr(args, 'rt_priority', None)
    if prio is None:
        return DEFAULT_RT_PRIORITY if args.mode == 'realtime' else 0
    return prio


def lock_memory(args) -> bool:
    """``--lock-memory``/``--no-lock-memory``, else on with a realtime priority."""
    lock = getattr(args, 'lock_memory', None)
    if lock is None:
        return args.mode == 'realtime' and rt_priority(args) > 0
    return bool(lock)


def realtime_sets(args) -> Dict[str, List[str]]:
    """The ``-p`` arguments the realtime options give each loop node; ValueError if the
    combination is not allowed."""
    prio = rt_priority(args)
    if prio > 0 and args.mode != 'realtime':
        raise ValueError('--rt-priority %d with --mode %s is not allowed: a lockstep graph '
                         'computes as fast as it can and at a realtime priority would take '
                         'every core; allowed: --mode realtime, or --rt-priority 0'
                         % (prio, args.mode))
    ours = []
    if prio > 0:
        ours += ['-p', 'rt_priority:=%d' % prio]
    if lock_memory(args):
        ours += ['-p', 'lock_memory:=true']
    cpus = getattr(args, 'cpu_affinity', '') or ''
    if cpus:
        ours += ['-p', 'cpu_affinity:=%s' % cpus]
    return {n: list(ours) for n in LOOP_NODES} if ours else {}


def sched_priority(pid: int) -> Optional[int]:
    """The SCHED_FIFO/SCHED_RR priority process ``pid``'s main thread (a node's loop
    thread) runs at, 0 for normal scheduling; None when it cannot be read (gone)."""
    try:
        policy = os.sched_getscheduler(pid)
        prio = os.sched_getparam(pid).sched_priority
    except OSError:
        return None
    return prio if policy in (os.SCHED_FIFO, os.SCHED_RR) else 0


def secure_env(args, environ, have_system_ros=None) -> Dict[str, str]:
    """The security variables of ``--secure KEYSTORE`` ({} without it); ValueError where it
    cannot run (no /opt/ros/jazzy, no keystore)."""
    keystore = getattr(args, 'secure', None)
    if not keystore:
        return {}
    if have_system_ros is None:
        have_system_ros = os.path.isdir(SYSTEM_ROS)
    if not have_system_ros:
        raise ValueError(NO_SECURITY % (SYSTEM_ROS, SYSTEM_ROS))
    keystore = os.path.abspath(keystore)
    if not os.path.isdir(os.path.join(keystore, 'enclaves')):
        raise ValueError('--secure %s is not an SROS2 keystore (it has no enclaves folder); '
                         'make one with `ros2 security create_keystore %s` and an enclave '
                         'per node (`ros2 security create_enclave %s /walker_sim`, '
                         '/cpg_left, /cpg_right, /monitor, /recorder, %s)'
                         % (keystore, keystore, keystore, WATCHER_ENCLAVE))
    return {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
            'ROS_SECURITY_KEYSTORE': keystore}


def enclave_sets(nodes) -> Dict[str, List[str]]:
    """Each node's enclave argument under --secure."""
    return {n: ['--enclave', '/%s' % n] for n in nodes}


def watcher_args(plan) -> Optional[List[str]]:
    """rclpy.init arguments of `cpgwalk run`'s own node (its enclave under --secure)."""
    if plan.env.get('ROS_SECURITY_ENABLE') == 'true':
        for k in ('ROS_SECURITY_ENABLE', 'ROS_SECURITY_STRATEGY', 'ROS_SECURITY_KEYSTORE'):
            os.environ[k] = plan.env[k]
        return ['--ros-args', '--enclave', WATCHER_ENCLAVE]
    return None


# -- respawn ----------------------------------------------------------------------------


@dataclasses.dataclass
class Outage:
    """One node's death and return, wall seconds since the run started."""

    node: str
    died: float
    returncode: int
    respawned: Optional[float] = None
    back: Optional[float] = None          # its re-sync report arrived
    resync_period: Optional[int] = None   # the walker's period it re-synchronised at

    @property
    def seconds(self) -> Optional[float]:
        return None if self.back is None else self.back - self.died

    def as_dict(self, h: Optional[float] = None) -> dict:
        d = {'node': self.node, 'died_s': self.died, 'returncode': self.returncode,
             'exit': describe_exit(self.returncode), 'respawned_s': self.respawned,
             'back_s': self.back, 'outage_s': self.seconds,
             'resync_period': self.resync_period}
        if h is not None and self.resync_period is not None:
            d['resync_sim_time'] = self.resync_period * h
        return d

    def line(self) -> str:
        if self.back is None:
            return ('outage: %s died at %.2f s (%s), %s, not back by the end'
                    % (self.node, self.died, describe_exit(self.returncode),
                       'restarted at %.2f s' % self.respawned if self.respawned is not None
                       else 'not restarted'))
        return ('outage: %s died at %.2f s (%s), restarted at %.2f s, back at %.2f s '
                '(re-synchronised at period %s): %.2f s without it'
                % (self.node, self.died, describe_exit(self.returncode), self.respawned,
                   self.back, self.resync_period, self.seconds))


def describe_exit(rc: int) -> str:
    if rc is not None and rc < 0:
        try:
            return 'killed by %s' % signal.Signals(-rc).name
        except ValueError:
            return 'killed by signal %d' % -rc
    return 'exit code %s' % rc


class Respawner:
    """Restarts dead CPG nodes of a :class:`.processes.Graph` and keeps the outages."""

    def __init__(self, graph, watcher, say, t0: float):
        self.graph, self.watcher, self.say, self.t0 = graph, watcher, say, t0
        self.wall0 = time.time() - (time.monotonic() - t0)    # t0 on the system clock
        self.outages: List[Outage] = []
        self.count: Dict[str, int] = {}
        self._seen_events = 0

    def revive(self, child) -> bool:
        """Restart ``child`` if it may be (True), else False (the run then ends)."""
        rc = child.proc.returncode
        n = self.count.get(child.name, 0)
        if (child.name not in RESPAWNABLE or rc == exit_codes.BAD_ARGUMENTS
                or n >= MAX_RESPAWNS or child.cmd is None):
            return False
        now = time.monotonic() - self.t0
        out = Outage(child.name, now, rc)
        self.outages.append(out)
        self.count[child.name] = n + 1
        with open(child.log_path, 'ab') as fh:
            fh.write(b'\n[cpgwalk run] %s %s; restarting it\n'
                     % (child.name.encode(), describe_exit(rc).encode()))
            fh.flush()
            child.proc = subprocess.Popen(child.cmd, stdout=fh, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, env=self.graph.plan.env,
                                          start_new_session=True)
        out.respawned = time.monotonic() - self.t0
        self.say('node %s %s at %.2f s: restarted (pid %d, restart %d of at most %d)'
                 % (child.name, describe_exit(rc), now, child.proc.pid, n + 1, MAX_RESPAWNS))
        return True

    def poll(self) -> None:
        """Mark the outages that ended since the last poll: the node's own re-sync report,
        or else walker_sim's safety event that its hip accepts commands again after the
        restart (the first word wins; the re-sync report carries the period)."""
        events = self.watcher.events
        for t, node, kv in events[self._seen_events:]:
            out = self._open_outage(node, kv, t)
            if out is None:
                continue
            try:        # when it happened (the reporter's system clock)
                out.back = float(kv['wall_time']) - self.wall0
            except (KeyError, ValueError):
                out.back = t - self.t0          # else: when the report arrived
            try:
                out.resync_period = int(kv.get('period', ''))
            except ValueError:
                pass
            self.say(out.line())
        self._seen_events = len(events)

    def _open_outage(self, node: str, kv: dict, t: float) -> Optional[Outage]:
        """The outage an event ends, if any."""
        if kv.get('event') == 'resync':
            name = node
        elif kv.get('event') == 'accepted_again' and node == 'walker_sim/safety':
            name = 'cpg_%s' % kv.get('leg', '')
        else:
            return None
        for out in self.outages:
            if (out.node == name and out.back is None and out.respawned is not None
                    and t - self.t0 >= out.respawned):
                return out
        return None


# -- a dead node leaves the graph soon ----------------------------------------------------

#: DDS participant lease under --respawn [s]: a SIGKILLed node cannot say goodbye, so its
#: publishers stay in everyone's graph until its lease runs out (Fast DDS's default: 20 s).
#: Meanwhile walker_sim's guard sees two publishers on the respawned CPG's command topic
#: (the dead one and the new one) and refuses both (safe, but the CPG is not back for up
#: to 20 s: seen in a fresh-clone test run). With a 2 s lease the dead one goes within 2 s.
RESPAWN_LEASE_S = 2
RESPAWN_ANNOUNCE_S = 0.5
LEASE_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- written by cpgwalk run --respawn: a short participant lease, so that a killed node's
     endpoints leave the graph within %(lease)g s (deploy.RESPAWN_LEASE_S) -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="cpgwalk_respawn" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>%(lease)d</sec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>%(announce_ns)d</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def respawn_env(env: dict, log_dir: str) -> Optional[str]:
    """Point the graph's Fast DDS at a profile with a short participant lease (see
    RESPAWN_LEASE_S); the file's path, or None when the user gave a profile of their own
    (theirs is kept: its lease is theirs to set)."""
    if any(env.get(v) for v in PROFILE_VARS):
        return None
    os.makedirs(log_dir, exist_ok=True)
    path = os.path.join(log_dir, 'fastdds_respawn_profile.xml')
    with open(path, 'w') as fh:
        fh.write(LEASE_PROFILE % {'lease': RESPAWN_LEASE_S,
                                  'announce_ns': int(RESPAWN_ANNOUNCE_S * 1e9)})
    for v in PROFILE_VARS:
        env[v] = path
    return path
