"""`cpgwalk run`: start the node graph as four processes, follow it, stop it cleanly.

Starts ``monitor``, ``cpg_left``, ``cpg_right`` and ``walker_sim`` from the installed
executables (``install/<pkg>/lib/<pkg>/<exe>``, what ``ros2 run <pkg> <exe>`` runs), each in
its own process group, on ``$ROS_DOMAIN_ID`` or else on a free domain it finds (printed,
so other tools can attach), discovery limited to localhost unless ``--discovery subnet``.
A small node of its own follows ``/gait/metrics`` and ``/diagnostics``: it prints every
stride as it arrives and a summary at the end. It stops every process it started when
walker_sim has finished, on Ctrl-C or SIGTERM, and when any node dies (then with exit
code 3 and the node's name). The walker falling or stalling is a result, not a failure:
exit code 1, like ``cpgwalk closed-loop``.

Four parts, each usable (and tested) on its own:

* the plan (:func:`build_plan`): every argument checked and translated into what the
  processes get (parameter file, ``-p`` arguments per node, environment, domain, log and
  bag folders); a bad one raises :class:`PlanError` with its exit code, nothing started;
* the watcher (:class:`Watcher`): the rclpy node that collects the strides, the
  diagnostics and walker_sim's final report and outcome;
* the supervisor (:class:`Supervisor`): starts the :class:`Graph`, waits until it is
  connected, follows it until walker_sim ends, a node dies or a signal comes, stops it,
  and returns an :class:`Outcome`;
* the report (:func:`build_result`, :func:`summary_lines`): the ``--json`` object and the
  text summary from the outcome and the watcher's data.
"""

import dataclasses
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional, Tuple

from rclpy.node import Node

from cpgwalk_common import exit_codes
from cpgwalk_common.ros.node_main import PARENT_PID_ENV
from walker_sim.cli import deploy
from walker_sim.cli import graph_config
from walker_sim.cli import lifecycle_manager
from walker_sim.json_util import json_safe as _json_safe

NODES = (  # (name, package, executable, fixed arguments)
    ('monitor', 'walker_sim', 'monitor', []),
    ('cpg_left', 'cpg_controller', 'cpg', ['-p', 'leg:=left']),
    ('cpg_right', 'cpg_controller', 'cpg', ['-p', 'leg:=right']),
    ('walker_sim', 'walker_sim', 'walker_sim', []),
)
NODE_NAMES = tuple(n[0] for n in NODES)
RECORDER = ('recorder', 'walker_sim', 'recorder', [])
FOXGLOVE = ('foxglove_bridge', 'walker_sim', 'foxglove_bridge', [])
MAX_DOMAIN_ID = 232          # the largest ROS_DOMAIN_ID the DDS port mapping allows
WALKER_STOPPED = 'the walker stopped: '   # walker_sim's old diagnostic text (fallback)


def root() -> str:
    return os.environ.get('CPGWALK_ROOT') or os.path.dirname(os.path.dirname(
        os.path.dirname(os.path.abspath(__file__))))


def executable(pkg: str, exe: str) -> str:
    return os.path.join(root(), 'install', pkg, 'lib', pkg, exe)


# -- the plan ---------------------------------------------------------------------------


class PlanError(Exception):
    """A bad argument (or no free domain): the one-line message and the exit code."""

    def __init__(self, message: str, code: int = exit_codes.BAD_ARGUMENTS):
        super().__init__(message)
        self.code = code


@dataclasses.dataclass(frozen=True)
class Plan:
    """Everything `cpgwalk run` will start, checked and translated from the arguments."""

    params_file: str
    sets: Dict[str, List[str]]     # node -> its '-p name:=value' arguments, in order
    env: Dict[str, str]            # the children's environment
    domain: int
    log_dir: str
    record: Optional[str]          # absolute bag folder, or None
    mode: str = 'lockstep'
    discovery: str = 'localhost'
    connect_timeout: float = 60.0
    as_json: bool = False          # --json: the object on stdout, progress on stderr
    foxglove: Optional[int] = None  # --foxglove PORT: the live view's bridge, or None
    composed: bool = False         # --composed: the four nodes in one process
    respawn: bool = False          # --respawn: a dead CPG is restarted (cli.deploy)
    lifecycle: bool = False        # --lifecycle: we drive the transitions (lifecycle_manager)

    @property
    def expected(self) -> Tuple[str, ...]:
        """The nodes that must be in the graph before the run counts as connected."""
        return NODE_NAMES + (('recorder',) if self.record else ()) + \
            (('foxglove_bridge',) if self.foxglove is not None else ())

    @property
    def recorder_report(self) -> str:
        """The file the recorder writes its counts to on shutdown."""
        return recorder_report_file(self.log_dir)

    def nodes(self) -> List[Tuple[str, str, str, List[str]]]:
        """(name, package, executable, arguments) in start order: the recorder first, so
        that it listens before walker_sim publishes its first sample."""
        nodes = ([RECORDER] if self.record else []) + \
            ([FOXGLOVE] if self.foxglove is not None else [])
        out = [(name, pkg, exe, fixed + self.sets.get(name, []))
               for name, pkg, exe, fixed in nodes + list(NODES)]
        if self.composed:       # cli.composed: one process, one --node block per node
            out = out[:len(nodes)] + [composed_entry(self.params_file, out[len(nodes):])]
        return out

    def banner(self) -> str:
        return ('cpgwalk run: domain %d (ROS_DOMAIN_ID=%d to attach), %s discovery, %s mode, '
                'params %s, logs in %s' % (self.domain, self.domain, self.discovery,
                                           self.mode, self.params_file, self.log_dir))


COMPOSED = 'composed'         # the process name (and executable) of --composed


def composed_entry(params_file, nodes):
    """The (name, package, executable, arguments) of the composed process that holds
    ``nodes`` ((name, package, executable, arguments) each), for ``cli.composed``."""
    from walker_sim.cli import composed
    blocks = [(name, ['--ros-args', '-r', '__node:=%s' % name]
               + (['--params-file', params_file] if params_file else []) + args)
              for name, _, _, args in nodes]
    return (COMPOSED, 'walker_sim', COMPOSED, composed.command('', blocks)[1:])


def recorder_report_file(log_dir: str) -> str:
    return os.path.join(os.path.abspath(log_dir), 'recorder.json')


def parse_sets(items: List[str]) -> Dict[str, List[str]]:
    """``node.param=value`` items -> {node: ['-p', 'param:=value', ...]}; ValueError if bad."""
    out: Dict[str, List[str]] = {}
    for it in items or []:
        if '=' not in it or '.' not in it.split('=', 1)[0]:
            raise ValueError('--set %r: expected node.param=value, e.g. cpg_left.u0=2.0' % it)
        key, value = it.split('=', 1)
        node, name = key.split('.', 1)
        if node not in NODE_NAMES:
            raise ValueError('--set %r: unknown node %r; nodes: %s'
                             % (it, node, ', '.join(NODE_NAMES)))
        if not name or not value:
            raise ValueError('--set %r: empty parameter name or value; expected '
                             'node.param=value, e.g. cpg_left.u0=2.0' % it)
        out.setdefault(node, []).extend(['-p', '%s:=%s' % (name, value)])
    return out


def domain_from_env(environ) -> Optional[int]:
    """``$ROS_DOMAIN_ID`` as an int, None when unset or empty; PlanError if not allowed."""
    text = environ.get('ROS_DOMAIN_ID', '').strip()
    if not text:
        return None
    try:
        domain = int(text)
    except ValueError:
        domain = -1
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise PlanError('ROS_DOMAIN_ID = %r is not allowed; allowed: an integer from 0 to '
                        '%d, or unset (then a free domain is chosen)'
                        % (environ['ROS_DOMAIN_ID'], MAX_DOMAIN_ID))
    return domain


def check_new_bag_dir(path: str) -> str:
    """The absolute bag folder; PlanError unless it is new or empty."""
    path = os.path.abspath(path)
    if os.path.exists(path) and (not os.path.isdir(path) or os.listdir(path)):
        raise PlanError('--record %s exists and is not an empty directory; a bag needs a '
                        'new (or empty) folder' % path)
    return path


def _walker_args(args, record: Optional[str]) -> List[str]:
    """What `cpgwalk run` itself sets on walker_sim (before the user's --set: the last -p
    wins in rcl, so a --set overrides these)."""
    ours = ['-p', 'mode:=%s' % args.mode]
    if args.duration is not None:
        ours += ['-p', 'duration:=%r' % float(args.duration)]
    if record:      # the walker starts once the recorder listens too
        ours += ['-p', 'min_subscribers:=3', '-p', 'min_state_subscribers:=1',
                 '-p', 'min_clock_subscribers:=1']
    return ours


def build_plan(args, environ=None, find_domain=None) -> Plan:
    """The plan of one run from the parsed arguments; :class:`PlanError` if one is bad.

    :param environ: the environment to start from (default ``os.environ``).
    :param find_domain: ``() -> int``, a free domain when ``ROS_DOMAIN_ID`` is unset
        (default :func:`free_domain`, which probes with rclpy); may raise RuntimeError.
    """
    environ = os.environ if environ is None else environ
    if args.duration is not None and not args.duration > 0.0:
        raise PlanError('--duration = %g is out of range; allowed: a positive number of '
                        'seconds of closed-loop sim time' % args.duration)
    timeout = getattr(args, 'connect_timeout', 60.0)
    if not timeout > 0.0:
        raise PlanError('--connect-timeout = %g is out of range; allowed: a positive number '
                        'of seconds' % timeout)
    try:
        sets = parse_sets(args.set)
    except ValueError as e:
        raise PlanError(str(e))
    params_file = args.params or os.path.join(root(), 'config', 'paper_default.yaml')
    if not os.path.isfile(params_file):
        raise PlanError('parameter file %s does not exist; --params takes a ROS 2 parameter '
                        'file (default config/paper_default.yaml)' % params_file)
    problems = (graph_config.check_params_file(params_file)
                + graph_config.check_sets(args.set))
    if problems:
        raise PlanError('\ncpgwalk: error: '.join(problems))
    record = getattr(args, 'record', None)
    record = check_new_bag_dir(record) if record else None
    sets['walker_sim'] = _walker_args(args, record) + sets.get('walker_sim', [])
    sets['monitor'] = ['-p', 'mode:=%s' % args.mode] + sets.get('monitor', [])
    try:        # realtime settings and DDS Security (cli.deploy), before the user's --set
        extra = deploy.realtime_sets(args)
        security = deploy.secure_env(args, environ)
    except ValueError as e:
        raise PlanError(str(e))
    if security:
        everyone = NODE_NAMES + ('recorder',)
        extra = {n: deploy.enclave_sets(everyone)[n] + extra.get(n, []) for n in everyone}
    for n, a in extra.items():
        sets[n] = a + sets.get(n, [])
    lifecycle = bool(getattr(args, 'lifecycle', False))
    if lifecycle:
        if getattr(args, 'respawn', False):
            raise PlanError('--lifecycle and --respawn together are not supported: a '
                            'respawned CPG would wait, unconfigured, for a manager')
        for n in lifecycle_manager.MANAGED:     # they wait for us (a --set may override)
            sets[n] = ['-p', 'autostart:=false'] + sets.get(n, [])
    env = dict(environ)
    env.update(security)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = ('LOCALHOST' if args.discovery == 'localhost'
                                            else 'SUBNET')
    env[PARENT_PID_ENV] = str(os.getpid())     # the nodes die with us (node_main)
    domain = domain_from_env(environ)
    if domain is None:
        try:
            domain = find_domain() if find_domain else free_domain()
        except RuntimeError as e:
            raise PlanError(str(e), exit_codes.NOT_CONNECTED)
    env['ROS_DOMAIN_ID'] = str(domain)
    log_dir = args.log_dir or os.path.join(root(), 'log', 'cpgwalk-run-%s-%d' % (
        time.strftime('%Y%m%d-%H%M%S'), os.getpid()))
    if record:
        # recorded on sim time: log times from /clock, the time base of the stamps
        sets['recorder'] = sets.get('recorder', []) + [
            '-p', 'use_sim_time:=true', '-p', 'directory:=%s' % record,
            '-p', 'report_file:=%s' % recorder_report_file(log_dir)]
    if getattr(args, 'respawn', False):
        deploy.respawn_env(env, log_dir)        # a killed CPG's endpoints go within 2 s
    foxglove = getattr(args, 'foxglove', None)
    if foxglove is not None:
        # the live view on sim time, as the bag: log times from /clock
        sets['foxglove_bridge'] = ['-p', 'use_sim_time:=true', '-p', 'port:=%d' % foxglove]
    return Plan(params_file, sets, env, domain, log_dir, record, args.mode, args.discovery,
                timeout, bool(args.json), foxglove, bool(getattr(args, 'composed', False)),
                bool(getattr(args, 'respawn', False)), lifecycle)


def free_domain(tries: int = 8) -> int:
    """A ROS domain with no participants visible on this host (probed for 0.4 s each)."""
    import rclpy
    cands = random.Random(os.getpid() ^ int(time.time())).sample(range(1, 102), tries)
    for d in cands:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=d)
        try:
            node = rclpy.create_node('cpgwalk_probe', context=ctx)
            t0 = time.monotonic()
            busy = False
            while time.monotonic() - t0 < 0.4 and not busy:
                time.sleep(0.05)
                busy = any(n != 'cpgwalk_probe' for n, _ in
                           node.get_node_names_and_namespaces())
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
        if not busy:
            return d
    raise RuntimeError('no free ROS domain found among %s; set ROS_DOMAIN_ID' % cands)


# -- the processes ----------------------------------------------------------------------


@dataclasses.dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: str
    cpu: float = 0.0      # CPU seconds used, last sampled while it ran
    cmd: Optional[List[str]] = None     # its command line (a respawn runs it again)


class Graph:
    """The processes of one run (the four nodes, and the recorder with --record)."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.children: List[Child] = []

    def start(self):
        os.makedirs(self.plan.log_dir, exist_ok=True)
        if self.plan.record and os.path.exists(self.plan.recorder_report):
            os.unlink(self.plan.recorder_report)    # a reused --log-dir: not the old counts
        for name, pkg, exe, extra in self.plan.nodes():
            path = executable(pkg, exe)
            if not os.access(path, os.X_OK):
                raise RuntimeError('%s is not installed at %s; run scripts/setup' % (name, path))
            cmd = [path, '--ros-args', '-r', '__node:=%s' % name]
            if self.plan.params_file:
                cmd += ['--params-file', self.plan.params_file]
            cmd += extra
            if name == COMPOSED:        # its --node blocks carry the per-node arguments
                cmd = [path] + extra
            log = os.path.join(self.plan.log_dir, name + '.log')
            # no preexec_fn: forking with DDS threads running may deadlock in the child;
            # the node sets its parent-death signal itself (node_main, CPGWALK_PARENT_PID)
            with open(log, 'wb') as fh:
                proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, env=self.plan.env,
                                        start_new_session=True)
            self.children.append(Child(name, proc, log, cmd=cmd))

    def sample_cpu(self) -> None:
        """Remember each running child's CPU seconds (user + system, from /proc)."""
        tick = os.sysconf('SC_CLK_TCK')
        for c in self.children:
            try:
                with open('/proc/%d/stat' % c.proc.pid) as fh:
                    fields = fh.read().rsplit(')', 1)[1].split()
                c.cpu = (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError):
                pass

    def dead(self) -> Optional[Child]:
        for c in self.children:
            if c.proc.poll() is not None:
                return c
        return None

    def stop_one(self, name, grace: float = 10.0) -> Optional[int]:
        """SIGINT one child and wait for it (SIGKILL after ``grace`` s); its exit code."""
        c = self.get(name)
        if c is None:
            return None
        if c.proc.poll() is None:
            try:
                os.killpg(c.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                c.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.wait()
        return c.proc.returncode

    def get(self, name) -> Optional[Child]:
        return next((c for c in self.children if c.name == name), None)

    def stop(self, grace: float = 5.0) -> None:
        """SIGINT to every process group, then SIGTERM, then SIGKILL; waits for all."""
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 2.0),
                          (signal.SIGKILL, 2.0)):
            alive = [c for c in self.children if c.proc.poll() is None]
            if not alive:
                break
            for c in alive:
                try:
                    os.killpg(c.proc.pid, sig)
                except ProcessLookupError:
                    pass
            t0 = time.monotonic()
            while time.monotonic() - t0 < wait and any(c.proc.poll() is None for c in alive):
                time.sleep(0.05)
        for c in self.children:      # also whatever the nodes started themselves
            try:
                os.killpg(c.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            c.proc.wait()

    def tail(self, name, n=15) -> str:
        c = self.get(name)
        if c is None:
            return ''
        try:
            with open(c.log_path, 'rb') as fh:
                lines = fh.read().decode(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join(lines[-n:])


# -- the watcher ------------------------------------------------------------------------


def metrics_dict(m) -> dict:
    return {'index': m.stride_index, 't_start': m.t_start, 't_end': m.t_end,
            'T': m.stride_period, 'S': m.stride_length, 'v': m.speed,
            'f': m.stride_frequency, 'W_r': m.work_right, 'W_l': m.work_left, 'W': m.work,
            'E_r': m.energy_right, 'E_l': m.energy_left, 'E_exp': m.energy_expenditure,
            'eta': m.efficiency, 'E_m': m.cost_per_distance,
            'latency_state_p50': m.latency_state_p50,
            'latency_state_p99': m.latency_state_p99,
            'latency_command_p50': m.latency_command_p50,
            'latency_command_p99': m.latency_command_p99,
            'round_trip_p50': m.round_trip_p50, 'round_trip_p99': m.round_trip_p99,
            'slack_min': m.slack_min, 'deadline_misses': m.deadline_misses,
            'converged': m.converged}


def stride_line(d: dict) -> str:
    """The line printed for each stride."""
    def fin(x, scale=1.0):
        return scale * x if math.isfinite(x) else float('nan')
    def ms(x):
        return 'n/a' if not math.isfinite(x) else '%.2f' % (1e3 * x)
    return ('stride %3d  t=%8.3f s  T=%.5f s  S=%.5f m  v=%.5f m/s  eta=%7.3f %%  '
            'E_m=%.5f J/(kg m)  p99 sample->CPG %s ms, CPG->walker %s ms  misses %d%s'
            % (d['index'], d['t_end'], d['T'], d['S'], d['v'], fin(d['eta']), d['E_m'],
               ms(d['latency_state_p99']), ms(d['latency_command_p99']),
               d['deadline_misses'], '  (NOT the model: commands held)'
               if d['deadline_misses'] else ''))


@dataclasses.dataclass(frozen=True)
class WalkerOutcome:
    """How walker_sim said its walk ended (not 'finished'): its outcome and reason."""

    outcome: str            # 'fall', 'chattering', 'no_stride', 'backwards', ...; '' if old
    reason: str
    structured: bool        # from the key-values (True) or parsed from the text (False)


def level_of(status) -> int:
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def walker_outcome(status) -> Optional[WalkerOutcome]:
    """The end of the walk reported in a walker_sim DiagnosticStatus, if it reports one:
    the key-values ``outcome`` and ``reason``; else (walker_sim before the contract) the
    text after 'the walker stopped: ' in the message. None for anything else."""
    if status.name != 'walker_sim':
        return None
    kv = {v.key: v.value for v in status.values}
    outcome = kv.get('outcome', '')
    if outcome and outcome != 'finished':
        reason = kv.get('reason') or status.message or 'the walker stopped (%s)' % outcome
        return WalkerOutcome(outcome, reason, True)
    if not outcome and WALKER_STOPPED in status.message:
        return WalkerOutcome('', status.message.split(WALKER_STOPPED, 1)[1], False)
    return None


class Watcher(Node):
    """The orchestrator's own node: the strides from /gait/metrics, the diagnostics, and
    walker_sim's final report ('finished' key-values) or how its walk ended."""

    def __init__(self, context, say=None):
        super().__init__('cpgwalk_run', context=context)
        self.say = say                  # prints progress (None: quiet, as with --json)
        self.strides: List[dict] = []
        self.diagnostics: List[str] = []
        self.sim_report: Dict[str, str] = {}
        self.walker_outcome: Optional[WalkerOutcome] = None
        self.events: List[Tuple[float, str, Dict[str, str]]] = []  # (monotonic, node, kv)
        from cpg_msgs.msg import GaitMetrics
        from diagnostic_msgs.msg import DiagnosticArray
        from cpgwalk_common.ros.qos import latched_qos
        self.create_subscription(GaitMetrics, '/gait/metrics', self.on_metrics,
                                 latched_qos())
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 100)

    def on_metrics(self, msg) -> None:
        d = metrics_dict(msg)
        self.strides.append(d)
        if self.say:
            self.say(stride_line(d))

    def on_diagnostics(self, arr) -> None:
        for st in arr.status:
            self.on_status(st)

    def on_status(self, st) -> None:
        kv = {v.key: v.value for v in st.values}
        if 'event' in kv:
            self.events.append((time.monotonic(), st.name, kv))
        if st.name == 'walker_sim' and (st.message.startswith('finished')
                                        or kv.get('outcome') == 'finished'):
            self.sim_report.update(kv)
        ended = walker_outcome(st)
        if ended is not None and (ended.structured or self.walker_outcome is None
                                  or not self.walker_outcome.structured):
            self.walker_outcome = ended     # the key-values win over the text
        level = level_of(st)
        event = kv.get('event') == 'parameter_change'
        if event and self.say:
            self.say('parameter change: %s: %s' % (st.name, st.message))
        if level >= 1 or st.name == 'walker_sim' or event:
            self.diagnostics.append('%s: %s' % (st.name, st.message))
            if level >= 1 and self.say:
                self.say('diagnostics: %s: %s' % (st.name, st.message))

    def node_names(self) -> set:
        return {n for n, _ in self.get_node_names_and_namespaces()}


# -- the supervisor ---------------------------------------------------------------------


@dataclasses.dataclass
class Outcome:
    """How one run ended."""

    code: int = exit_codes.OK
    walks: bool = True          # False: the walker fell or stalled (code NO_GAIT)
    reason: str = ''
    wall_seconds: float = 0.0
    cpu_mark: Dict[str, float] = dataclasses.field(default_factory=dict)  # at stride 1
    cpu_mark_time: Optional[float] = None   # monotonic time of that mark
    cpu_end_time: Optional[float] = None    # the last CPU sample while walker_sim ran
    failed: Optional[str] = None            # the node that died, if one did
    outages: List[dict] = dataclasses.field(default_factory=list)   # --respawn
    lifecycle: List[dict] = dataclasses.field(default_factory=list)  # --lifecycle: steps


class _NodeDied(Exception):
    def __init__(self, child, why: str = ''):
        super().__init__(child.name)
        self.child = child
        self.why = why


class _Interrupted(Exception):
    pass


class Supervisor:
    """Starts the graph of a plan, follows it with the watcher, stops it: :meth:`run`."""

    OUTCOME_WAIT = 2.0      # s to wait for walker_sim's outcome after it exited
    METRICS_WAIT = 1.5      # s without a new stride before the last ones count as in

    def __init__(self, plan: Plan, watcher: 'Watcher', executor, graph: Graph, say):
        self.plan, self.watcher, self.executor, self.graph = plan, watcher, executor, graph
        self.say = say
        self.signals: List[int] = []
        self.outcome = Outcome()
        self.respawner = None
        self.manager = None         # --lifecycle: the transitions (lifecycle_manager)

    def on_signal(self, signum, frame) -> None:
        self.signals.append(signum)

    def run(self) -> Outcome:
        """Start, connect, follow until the end, stop every process; the Outcome."""
        # our own handlers (also when started with SIGINT ignored, as a background job of
        # a non-interactive shell is): stop the graph cleanly on Ctrl-C and on SIGTERM
        old_term = signal.signal(signal.SIGTERM, self.on_signal)
        old_int = signal.signal(signal.SIGINT, self.on_signal)
        out = self.outcome
        t_wall = time.monotonic()
        if self.plan.respawn:
            self.respawner = deploy.Respawner(self.graph, self.watcher, self.say, t_wall)
        try:
            self.check_domain_is_ours()
            self.graph.start()
            self.wait_connected()
            if self.plan.lifecycle:
                self.bring_up()
            out.walks, out.reason = self.follow()
            if not out.walks:
                out.code = exit_codes.NO_GAIT
            self.finish()
        except _NodeDied as e:
            self.node_died(e)
        except _Interrupted:
            out.code, out.reason = exit_codes.INTERRUPTED, 'interrupted'
            self.say('interrupted: stopping the graph')
        except lifecycle_manager.TransitionFailed as e:
            self.transition_failed(e)
        except RuntimeError as e:
            out.code, out.reason = exit_codes.NOT_CONNECTED, str(e)
            print('cpgwalk: error: %s' % e, file=sys.stderr)
        finally:
            if self.manager is not None:
                self.bring_down()
            self.graph.stop()
            signal.signal(signal.SIGTERM, old_term)
            signal.signal(signal.SIGINT, old_int)
        out.wall_seconds = time.monotonic() - t_wall
        if self.respawner is not None:
            self.respawner.poll()
            out.outages = [o.as_dict() for o in self.respawner.outages]
        return out

    # -- --lifecycle (cli.lifecycle_manager) -------------------------------------------------
    def _spin_checked(self, timeout: float) -> None:
        self.spin(timeout)
        dead = self.graph.dead()
        if dead is not None:
            raise _NodeDied(dead)

    def bring_up(self) -> None:
        """Configure and activate the managed nodes (lifecycle_manager.UP)."""
        self.manager = lifecycle_manager.LifecycleManager(
            self.watcher, self._spin_checked, self.plan.connect_timeout)
        try:
            self.manager.up(self.say)
        finally:
            self.outcome.lifecycle = [s.as_dict() for s in self.manager.steps]

    def _alive(self, name: str) -> bool:
        c = self.graph.get(name) or self.graph.get(COMPOSED)
        return c is not None and c.proc.poll() is None

    def bring_down(self) -> None:
        """Deactivate what is still active (lifecycle_manager.DOWN); a failure is an
        error line, and the exit code when the run had none."""
        m = self.manager
        m.spin = lambda t: self.executor.spin_once(timeout_sec=t)     # signals or not
        failures = m.down(self._alive, min(5.0, self.plan.connect_timeout), self.say)
        self.outcome.lifecycle = [s.as_dict() for s in m.steps]
        for f in failures:
            print('cpgwalk: error: %s' % f, file=sys.stderr)
        if failures and self.outcome.code == exit_codes.OK:
            self.outcome.code = exit_codes.TRANSITION_FAILED
            self.outcome.reason = failures[0]

    def transition_failed(self, e) -> None:
        """A transition of the start-up failed: the reason, with the node's own error
        line when its log has one."""
        out = self.outcome
        out.code, out.failed = exit_codes.TRANSITION_FAILED, e.node
        lines = [ln for ln in self.graph.tail(e.node, 50).splitlines()
                 if 'failed' in ln or 'error' in ln.lower()]
        out.reason = str(e) + ('; %s says: %s' % (e.node, lines[-1].strip()) if lines else '')
        print('cpgwalk: error: %s' % out.reason, file=sys.stderr)

    def node_died(self, e: '_NodeDied') -> None:
        """A node exited: it refused its parameters (BAD_ARGUMENTS: a bad value, e.g. from
        --set, that only the node could judge) or died (NODE_DIED, with its log's tail)."""
        c, out = e.child, self.outcome
        out.failed = c.name
        if c.proc.returncode == exit_codes.BAD_ARGUMENTS:
            lines = [ln for ln in self.graph.tail(c.name, 50).splitlines() if ': error: ' in ln]
            out.code = exit_codes.BAD_ARGUMENTS
            out.reason = 'node %s refused its parameters: %s' % (
                c.name, lines[-1].split(': error: ', 1)[1] if lines else 'see %s' % c.log_path)
            print('cpgwalk: error: %s' % out.reason, file=sys.stderr)
            return
        out.code = exit_codes.NODE_DIED
        out.reason = 'node %s exited with code %s%s' % (c.name, c.proc.returncode, e.why)
        print('cpgwalk: error: %s; last lines of its log (%s):\n%s'
              % (out.reason, c.log_path, self.graph.tail(c.name)), file=sys.stderr)

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)
        if self.signals:
            raise _Interrupted()

    def check_domain_is_ours(self) -> None:
        """Nodes of ours already on this domain would mix with the new ones."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.5:
            self.spin(0.05)
        clash = [n for n in NODE_NAMES + ('recorder',) if n in self.watcher.node_names()]
        if clash:
            raise RuntimeError('domain %d already has nodes named %s; stop them or use '
                               'another ROS_DOMAIN_ID' % (self.plan.domain, ', '.join(clash)))

    def wait_connected(self) -> None:
        """Until every node is visible in the graph; prints them with their PIDs."""
        t0 = time.monotonic()
        while True:
            self.spin(0.1)
            names = self.watcher.node_names()
            if all(n in names for n in self.plan.expected):
                self.say('graph connected: %s' % ', '.join(
                    '%s (pid %d)' % (c.name, c.proc.pid) for c in self.graph.children))
                return
            dead = self.graph.dead()
            if dead is not None:
                raise _NodeDied(dead)
            if time.monotonic() - t0 > self.plan.connect_timeout:
                missing = [n for n in self.plan.expected if n not in names]
                raise RuntimeError('the graph did not connect within %g s: missing %s'
                                   % (self.plan.connect_timeout, ', '.join(missing)))

    def follow(self) -> Tuple[bool, str]:
        """Until walker_sim ends (walks, reason), a node dies or a signal comes."""
        out = self.outcome
        while True:
            self.executor.spin_once(timeout_sec=0.05)
            self.graph.sample_cpu()
            now = time.monotonic()
            if out.cpu_mark_time is None and self.watcher.strides:
                # CPU shares are measured from the first stride on
                out.cpu_mark = {c.name: c.cpu for c in self.graph.children}
                out.cpu_mark_time = now
            if self.signals:
                raise _Interrupted()
            if self.respawner is not None:
                self.respawner.poll()
            dead = self.graph.dead()
            if dead is None:
                continue
            if dead.name not in ('walker_sim', COMPOSED):
                if self.respawner is not None and self.respawner.revive(dead):
                    continue
                raise _NodeDied(dead)
            out.cpu_end_time = now       # the CPU shares count until walker_sim ended
            return self.walker_ended(dead)

    def walker_ended(self, child: Child) -> Tuple[bool, str]:
        """walker_sim exited: finished (exit 0), or fell or stalled (NO_GAIT, or the old
        code 3, with the outcome it published); anything else is a node that died."""
        rc = child.proc.returncode
        if rc == exit_codes.OK:
            return True, ''
        if rc == exit_codes.NOT_VALID:      # it walked, but too many deadline misses
            self.outcome.code = exit_codes.NOT_VALID
            return True, ''
        if rc in (exit_codes.NO_GAIT, exit_codes.NODE_DIED):
            t0 = time.monotonic()      # its last diagnostics may still be on their way
            while self.watcher.walker_outcome is None and \
                    time.monotonic() - t0 < self.OUTCOME_WAIT:
                self.spin(0.05)
            ended = self.watcher.walker_outcome
            if ended is not None:
                return False, ended.reason
            raise _NodeDied(child, ' without reporting why the walk ended')
        raise _NodeDied(child)

    def finish(self) -> None:
        """Collect the last strides' metrics, then stop the recorder (it closes the bag)."""
        t0 = time.monotonic()
        n = len(self.watcher.strides)
        while time.monotonic() - t0 < self.METRICS_WAIT:
            self.spin(0.05)
            if len(self.watcher.strides) != n:
                n, t0 = len(self.watcher.strides), time.monotonic()
        if self.plan.record:
            rc = self.graph.stop_one('recorder')
            if rc != exit_codes.OK:
                raise _NodeDied(self.graph.get('recorder'))


# -- the report -------------------------------------------------------------------------


def summarize(strides: List[dict], last_n: int = 5) -> dict:
    def finite(xs):
        return [x for x in xs if x is not None and math.isfinite(x)]
    out = {}
    tail = strides[-last_n:]
    for key in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m'):
        vals = finite([s[key] for s in tail])
        out[key] = sum(vals) / len(vals) if vals else None
    lat = {}
    for way, key in (('state', 'latency_state'), ('command', 'latency_command'),
                     ('round_trip', 'round_trip')):
        p50 = finite([s['%s_p50' % key] for s in strides])
        p99 = finite([s['%s_p99' % key] for s in strides])
        lat['%s_p50' % way] = 1e3 * sorted(p50)[len(p50) // 2] if p50 else None
        lat['%s_p99' % way] = 1e3 * max(p99) if p99 else None
    out['latency_ms'] = lat
    slack = finite([s['slack_min'] for s in strides])
    out['slack_min_ms'] = 1e3 * min(slack) if slack else None
    out['deadline_misses'] = int(sum(s['deadline_misses'] for s in strides))
    return out


def read_recorder_report(path: str) -> dict:
    """The recorder's result file (written on shutdown); {} if there is none."""
    try:
        with open(path) as fh:
            rep = json.load(fh)
    except (OSError, ValueError):
        return {}
    return rep if isinstance(rep, dict) else {}


def recording_report(report: dict, record: str, sim_report: dict) -> dict:
    """The recorder's per-topic counts (its result file) against what the nodes published;
    ``dropped`` is None when either is unknown."""
    counts = report.get('message_counts') or {}
    expected = {}
    if 'periods' in sim_report:
        samples = int(sim_report['periods']) + 1
        for topic in ('/joint_states', '/walker/state', '/clock'):
            expected[topic] = samples
        if 'lookahead' in sim_report:     # N pre-commands, then one per sample
            for leg in ('left', 'right'):
                expected['/cpg_%s/command' % leg] = samples + int(sim_report['lookahead'])
    dropped = (sum(max(0, n - counts.get(t, 0)) for t, n in expected.items())
               if expected and 'message_counts' in report else None)
    return {'bag': record, 'message_counts': counts, 'expected': expected,
            'dropped': dropped}


def cpu_report(outcome: Outcome, children: List[Child]) -> dict:
    """``cpu_seconds`` per node, and ``cpu_share`` from the first stride to the end."""
    out = {'cpu_seconds': {c.name: c.cpu for c in children}}
    t0, t1 = outcome.cpu_mark_time, outcome.cpu_end_time
    if t0 is not None and t1 is not None and t1 > t0:
        out['cpu_share'] = {c.name: (c.cpu - outcome.cpu_mark.get(c.name, 0.0)) / (t1 - t0)
                            for c in children}
    return out


def build_result(plan: Plan, outcome: Outcome, watcher, children: List[Child] = (),
                 recorder: Optional[dict] = None) -> dict:
    """The ``--json`` object of a run.

    :param watcher: what the watcher collected (``strides``, ``diagnostics``,
        ``sim_report``).
    :param recorder: the recorder's result file (with --record).
    """
    strides = watcher.strides
    result = {'walks': outcome.walks and outcome.code in (exit_codes.OK, exit_codes.NOT_VALID),
              'reason': outcome.reason, 'domain': plan.domain, 'mode': plan.mode,
              'params': plan.params_file, 'wall_seconds': outcome.wall_seconds,
              'strides': strides, 'diagnostics': watcher.diagnostics[-50:]}
    result.update(summarize(strides))
    sim_report = watcher.sim_report
    if 'deadline_misses' in sim_report:       # the walker's own count, warm start included
        result['deadline_misses'] = int(sim_report['deadline_misses'])
    result['walker_sim'] = sim_report
    result['valid'] = sim_report.get('valid', 'true') != 'false'
    result['invalid_reason'] = sim_report.get('invalid_reason', '')
    if plan.record:
        result['recording'] = recording_report(recorder or {}, plan.record, sim_report)
    result.update(cpu_report(outcome, list(children)))
    if plan.respawn:
        result['outages'] = outcome.outages
    if plan.lifecycle:
        result['lifecycle'] = outcome.lifecycle
    return result


def summary_lines(result: dict, outcome: Outcome, record: Optional[str] = None) -> List[str]:
    """The text printed at the end of a run (without --json)."""
    lines = []
    if 'recording' in result:
        rec = result['recording']
        lines.append('recorded %d messages on %d topics into %s; dropped: %s'
                     % (sum(rec['message_counts'].values()), len(rec['message_counts']),
                        record, rec['dropped'] if rec['dropped'] is not None else 'unknown'))
    strides = result['strides']
    if strides:
        s = summarize(strides)      # (deadline misses: of the strides, as they came)
        lat = s['latency_ms']

        def num(x, fmt='%.2f'):
            return 'n/a' if x is None else fmt % x
        lines.append('summary over the last %d strides: T = %s s, S = %s m, v = %s m/s, '
                     'eta = %s %%, E_m = %s J/(kg m)'
                     % (min(5, len(strides)), num(s['T'], '%.5f'), num(s['S'], '%.5f'),
                        num(s['v'], '%.5f'), num(s['eta'], '%.3f'), num(s['E_m'], '%.5f')))
        lines.append('latency sample->CPG p50/p99 %s/%s ms, CPG->walker p50/p99 %s/%s ms, '
                     'smallest slack %s ms, deadline misses %d'
                     % (num(lat['state_p50']), num(lat['state_p99']), num(lat['command_p50']),
                        num(lat['command_p99']), num(s['slack_min_ms']),
                        s['deadline_misses']))
    for o in result.get('outages', []):
        lines.append(deploy.Outage(o['node'], o['died_s'], o['returncode'], o['respawned_s'],
                                   o['back_s'], o['resync_period']).line())
    if not outcome.walks:
        lines.append('the walker stopped: %s' % outcome.reason)
    if not result.get('valid', True):
        lines.append('NOT VALID: %s' % result['invalid_reason'])
    lines.append('%d strides in %.1f s wall' % (len(strides), outcome.wall_seconds))
    return lines


# -- the command ------------------------------------------------------------------------


def run(args) -> int:
    """The `cpgwalk run` command (see the module docstring); the exit code."""
    out = sys.stderr if args.json else sys.stdout

    def say(text):
        print(text, file=out, flush=True)
    try:
        plan = build_plan(args)
    except PlanError as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return e.code
    say(plan.banner())
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    ctx = rclpy.Context()
    rclpy.init(args=deploy.watcher_args(plan), context=ctx, domain_id=plan.domain)
    watcher = Watcher(ctx, say=None if plan.as_json else say)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(watcher)
    graph = Graph(plan)
    try:
        outcome = Supervisor(plan, watcher, executor, graph, say).run()
    finally:
        executor.shutdown()
        watcher.destroy_node()
        rclpy.shutdown(context=ctx)
    recorder = read_recorder_report(plan.recorder_report) if plan.record else None
    result = build_result(plan, outcome, watcher, graph.children, recorder)
    if plan.as_json:
        print(json.dumps(_json_safe(result)))
    else:
        for line in summary_lines(result, outcome, plan.record):
            say(line)
    return outcome.code
