"""The plan of a `cpgwalk run` (no ROS): what every process gets, checked before any starts.

:func:`build_plan` turns the parsed arguments into a :class:`Plan`: the parameter file,
each node's ``-p`` arguments in the order rcl reads them (ours first, the user's ``--set``
after: the last ``-p`` wins), the children's environment, the domain, the log and bag
folders. A bad argument raises :class:`PlanError` with its one-line message and exit code.
"""

import dataclasses
import os
import time
from typing import Dict, List, Optional, Tuple

from cpgwalk_common import exit_codes
from cpgwalk_common.parent_pid import PARENT_PID_ENV
from cpgwalk_common.ros.domain import free_domain
from walker_sim.cli import disturbance_options
from walker_sim.cli.run import deploy, graph_config, lifecycle_manager, split_hosts
from walker_sim.cli.validators import folder_problem
from walker_sim.cli.workspace import root

NODES = (  # (name, package, executable, fixed arguments)
    ('monitor', 'walker_sim', 'monitor', []),
    ('cpg_left', 'cpg_controller', 'cpg', ['-p', 'leg:=left']),
    ('cpg_right', 'cpg_controller', 'cpg', ['-p', 'leg:=right']),
    ('walker_sim', 'walker_sim', 'walker_sim', []),
)
NODE_NAMES = tuple(n[0] for n in NODES)
RECORDER = ('recorder', 'walker_sim', 'recorder', [])
FOXGLOVE = ('foxglove_bridge', 'walker_sim', 'foxglove_bridge', [])
WATCHER_NODE = 'cpgwalk_run'  # the node of `cpgwalk run` itself (run.watcher)
COMPOSED = 'composed'         # the process name (and executable) of --composed
MAX_DOMAIN_ID = 232          # the largest ROS_DOMAIN_ID the DDS port mapping allows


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
    respawn: bool = False          # --respawn: a dead CPG is restarted (run.deploy)
    lifecycle: bool = False        # --lifecycle: we drive the transitions (lifecycle_manager)
    warmup: Optional[float] = None  # walker_sim's warm start [s sim] as it will start
    rt_priority: int = 0           # the SCHED_FIFO priority the loop nodes ask for (deploy)
    link: Optional[split_hosts.LinkSpec] = None     # --split-hosts: the emulated link
    prefix: Dict[str, List[str]] = dataclasses.field(default_factory=dict)  # node -> argv
    command_interface: str = 'stamped'    # --command-interface
    tau_c: Optional[float] = None   # the CPGs' tau_c as they will start [s]

    @property
    def managed(self) -> bool:
        """`cpgwalk run` drives the managed nodes' lifecycle: with --lifecycle, and with
        --record (but not --respawn, which restarts a CPG that then starts itself), so
        that the recorder listens to every /NODE/transition_event before the first
        transition (a node that starts itself transitions before anyone can have
        subscribed, and those topics are volatile)."""
        return self.lifecycle or (self.record is not None and not self.respawn)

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
        text = ('cpgwalk run: domain %d (ROS_DOMAIN_ID=%d to attach; cpgwalk param and '
                'record find it by themselves), %s discovery, %s mode, params %s, logs in %s'
                % (self.domain, self.domain, self.discovery if self.link is None else
                   'split-host (subnet, between the two hosts only)', self.mode,
                   self.params_file, self.log_dir))
        if self.link is not None:
            text += ('\nsplit hosts: walker_sim and the monitor on %s, the CPGs on %s, '
                     'over UDP; link delay %g ms +- %g ms, loss %g %%%s' % (
                         split_hosts.PLANT_ADDR, split_hosts.CONTROL_ADDR,
                         self.link.delay_ms, self.link.jitter_ms, self.link.loss_percent,
                         '' if self.link.cut_at is None else ', cut at closed-loop %g s for '
                         '%g s' % (self.link.cut_at, self.link.cut_for)))
        return text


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
    """The absolute bag folder; PlanError unless it is new or empty, in a place this
    process can write (the recorder would die at start-up)."""
    path = os.path.abspath(path)
    if os.path.exists(path) and (not os.path.isdir(path) or os.listdir(path)):
        raise PlanError('--record %s exists and is not an empty directory; a bag needs a '
                        'new (or empty) folder' % path)
    bad = folder_problem('--record', path)
    if bad:
        raise PlanError(bad)
    return path


def _walker_args(args, record: Optional[str]) -> List[str]:
    """What `cpgwalk run` itself sets on walker_sim (before the user's --set: the last -p
    wins in rcl, so a --set overrides these)."""
    ours = ['-p', 'mode:=%s' % args.mode]
    if args.duration is not None:
        ours += ['-p', 'duration:=%r' % float(args.duration)]
    ours += disturbance_options.node_params(args)     # --step, --push, --rough
    if record:      # the walker starts once the recorder listens too
        ours += ['-p', 'min_subscribers:=3', '-p', 'min_state_subscribers:=1',
                 '-p', 'min_clock_subscribers:=1']
    # the loop starts once this run's own node reads /diagnostics: a composed lockstep run
    # can end within a second, its report gone before a late reader matched
    return ours + ['-p', 'report_reader:=%s' % WATCHER_NODE]


def _connect_timeout(args) -> float:
    """--connect-timeout, after --duration is checked; PlanError if one is out of range."""
    longest = graph_config.declared('walker_sim')['duration'][1].high   # its schema's bound
    if args.duration is not None and not 0.0 < args.duration <= longest:
        raise PlanError('--duration = %g is out of range; allowed: a positive number of '
                        'seconds of closed-loop sim time, at most %g' % (args.duration,
                                                                          longest))
    timeout = getattr(args, 'connect_timeout', 60.0)
    if not timeout > 0.0:
        raise PlanError('--connect-timeout = %g is out of range; allowed: a positive number '
                        'of seconds' % timeout)
    return timeout


def _user_sets(args) -> Tuple[Dict[str, List[str]], str]:
    """(the --set arguments per node, the parameter file), both checked against the
    nodes' schemas (graph_config)."""
    try:
        sets = parse_sets(args.set)
    except ValueError as e:
        raise PlanError(str(e))
    params_file = args.params or os.path.join(root(), 'config', 'paper_default.yaml')
    if not os.path.isfile(params_file):
        raise PlanError('parameter file %s %s; --params takes a ROS 2 parameter file '
                        '(default config/paper_default.yaml)' % (
                            params_file, 'is not a regular file' if os.path.exists(
                                params_file) else 'does not exist'))
    problems = (graph_config.check_params_file(params_file)
                + graph_config.check_sets(args.set))
    if not problems:        # each value allowed on its own: do the nodes agree?
        problems = graph_config.check_shared(params_file, args.set)
    if problems:
        raise PlanError('\ncpgwalk: error: '.join(problems))
    return sets, params_file


def _interface_sets(args) -> Dict[str, List[str]]:
    """--command-interface ros2_control: the CPGs and walker_sim on that contract; in
    lockstep the CPGs' feedback watchdog off (the walker waits for every reply there, and
    a zero sent on a stall would be taken as the next period's command)."""
    if getattr(args, 'command_interface', 'stamped') != 'ros2_control':
        return {}
    ours = ['-p', 'command_interface:=ros2_control']
    cpg = ours + (['-p', 'cmd_timeout:=0.0'] if args.mode == 'lockstep' else [])
    return {'walker_sim': ours, 'cpg_left': cpg, 'cpg_right': cpg}


def _our_sets(args, sets, record, environ) -> Dict[str, str]:
    """Put what `cpgwalk run` sets itself before the user's --set in ``sets`` (mode,
    duration, realtime, enclaves, lifecycle); the security variables of --secure."""
    sets['walker_sim'] = _walker_args(args, record) + sets.get('walker_sim', [])
    sets['monitor'] = ['-p', 'mode:=%s' % args.mode] + sets.get('monitor', [])
    for n, a in _interface_sets(args).items():
        sets[n] = a + sets.get(n, [])
    try:        # realtime settings and DDS Security (run.deploy), before the user's --set
        extra = deploy.realtime_sets(args)
        security = deploy.secure_env(args, environ)
    except ValueError as e:
        raise PlanError(str(e))
    if security:
        everyone = NODE_NAMES + ('recorder',)
        extra = {n: deploy.enclave_sets(everyone)[n] + extra.get(n, []) for n in everyone}
    for n, a in extra.items():
        sets[n] = a + sets.get(n, [])
    if getattr(args, 'lifecycle', False) and getattr(args, 'respawn', False):
        raise PlanError('--lifecycle and --respawn together are not supported: a '
                        'respawned CPG would wait, unconfigured, for a manager')
    if getattr(args, 'lifecycle', False) or (record and not getattr(args, 'respawn', False)):
        for n in lifecycle_manager.MANAGED:     # they wait for us (a --set may override)
            sets[n] = ['-p', 'autostart:=false'] + sets.get(n, [])
    return security


def _environment(args, environ, security, find_domain) -> Tuple[Dict[str, str], int]:
    """(the children's environment, the domain)."""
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
    return env, domain


def build_plan(args, environ=None, find_domain=None) -> Plan:
    """The plan of one run from the parsed arguments; :class:`PlanError` if one is bad.

    :param environ: the environment to start from (default ``os.environ``).
    :param find_domain: ``() -> int``, a free domain when ``ROS_DOMAIN_ID`` is unset
        (default ``cpgwalk_common.ros.domain.free_domain``, which probes with rclpy); may raise
        RuntimeError.
    """
    environ = os.environ if environ is None else environ
    timeout = _connect_timeout(args)
    sets, params_file = _user_sets(args)
    record = getattr(args, 'record', None)
    record = check_new_bag_dir(record) if record else None
    security = _our_sets(args, sets, record, environ)
    if getattr(args, 'split_hosts', False):
        # nothing else is on the emulated hosts, so any domain is free; and a probe here,
        # outside them, would leave this process's DDS with the interfaces of this host
        # (Fast DDS reads them once), not those of the plant's host where its node runs
        find_domain = find_domain or (lambda: split_hosts.DOMAIN)
    env, domain = _environment(args, environ, security, find_domain)
    log_dir = args.log_dir or os.path.join(root(), 'log', 'cpgwalk-run-%s-%d' % (
        time.strftime('%Y%m%d-%H%M%S'), os.getpid()))
    bad = folder_problem('--log-dir' if args.log_dir else 'the log folder', log_dir)
    if bad:
        raise PlanError(bad)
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
    link, prefix = _split_hosts(args, env, log_dir)
    warmup, _ = graph_config.effective('walker_sim', 'warmup', params_file, args.set)
    tau_c, _ = graph_config.effective('cpg_left', 'tau_c', params_file, args.set)
    return Plan(params_file, sets, env, domain, log_dir, record, args.mode, args.discovery,
                timeout, bool(args.json), foxglove, bool(getattr(args, 'composed', False)),
                bool(getattr(args, 'respawn', False)),
                bool(getattr(args, 'lifecycle', False)), float(warmup),
                deploy.rt_priority(args), link, prefix,
                getattr(args, 'command_interface', 'stamped'), float(tau_c))


def _split_hosts(args, env, log_dir):
    """(the link, each node's command prefix) of --split-hosts ((None, {}) without it);
    its variables put in ``env``; PlanError for a bad link option or a host that cannot."""
    try:
        link = split_hosts.link_spec(args)
        if link is not None:
            split_hosts.check_host(args)
    except ValueError as e:
        raise PlanError(str(e))
    if link is None:
        return None, {}
    split_hosts.environment(env, log_dir, bool(getattr(args, 'respawn', False)))
    ns = split_hosts.names(os.getpid())
    return link, {n: split_hosts.node_prefix(n, ns) for n in NODE_NAMES + ('recorder',)}
