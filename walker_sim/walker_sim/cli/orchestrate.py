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
from typing import Dict, List, Optional

from cpg_controller.ros.node_main import PARENT_PID_ENV
from walker_sim.json_util import json_safe as _json_safe

NODES = (  # (name, package, executable, fixed arguments)
    ('monitor', 'walker_sim', 'monitor', []),
    ('cpg_left', 'cpg_controller', 'cpg', ['-p', 'leg:=left']),
    ('cpg_right', 'cpg_controller', 'cpg', ['-p', 'leg:=right']),
    ('walker_sim', 'walker_sim', 'walker_sim', []),
)
NODE_NAMES = tuple(n[0] for n in NODES)
RECORDER = ('recorder', 'walker_sim', 'recorder', [])


def root() -> str:
    return os.environ.get('CPGWALK_ROOT') or os.path.dirname(os.path.dirname(
        os.path.dirname(os.path.abspath(__file__))))


def executable(pkg: str, exe: str) -> str:
    return os.path.join(root(), 'install', pkg, 'lib', pkg, exe)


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
            raise ValueError('--set %r: empty parameter name or value' % it)
        out.setdefault(node, []).extend(['-p', '%s:=%s' % (name, value)])
    return out


def free_domain(rclpy, tries: int = 8) -> int:
    """A ROS domain with no participants visible on this host (probed for 0.4 s each)."""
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


@dataclasses.dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: str
    cpu: float = 0.0      # CPU seconds used, last sampled while it ran


class Graph:
    """The four processes of one run."""

    def __init__(self, params_file: str, sets: Dict[str, List[str]], env: dict,
                 log_dir: str, record: Optional[str] = None):
        self.record = record
        self.children: List[Child] = []
        self.params_file = params_file
        self.sets = sets
        self.env = env
        self.log_dir = log_dir

    def start(self, names=NODE_NAMES):
        os.makedirs(self.log_dir, exist_ok=True)
        nodes = list(NODES)
        if self.record:
            report = recorder_report_file(self.log_dir)
            if os.path.exists(report):
                os.unlink(report)      # a reused --log-dir: not the old counts
            # first, so that it listens before walker_sim publishes its first sample
            nodes.insert(0, RECORDER[:3] + (['-p', 'directory:=%s' % self.record,
                                             '-p', 'report_file:=%s' % report],))
        for name, pkg, exe, fixed in nodes:
            if name not in names and name != 'recorder':
                continue
            path = executable(pkg, exe)
            if not os.access(path, os.X_OK):
                raise RuntimeError('%s is not installed at %s; run scripts/setup' % (name, path))
            cmd = [path, '--ros-args', '-r', '__node:=%s' % name]
            if self.params_file:
                cmd += ['--params-file', self.params_file]
            cmd += fixed + self.sets.get(name, [])
            log = os.path.join(self.log_dir, name + '.log')
            # no preexec_fn: forking with DDS threads running may deadlock in the child;
            # the node sets its parent-death signal itself (node_main, CPGWALK_PARENT_PID)
            with open(log, 'wb') as fh:
                proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, env=self.env,
                                        start_new_session=True)
            self.children.append(Child(name, proc, log))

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


WALKER_STOPPED = 'the walker stopped: '   # walker_sim's old diagnostic text (fallback)


@dataclasses.dataclass(frozen=True)
class WalkerOutcome:
    """How walker_sim said its walk ended (not 'finished'): its outcome and reason."""

    outcome: str            # 'fall', 'chattering', 'no_stride', 'backwards', ...; '' if old
    reason: str
    structured: bool        # from the key-values (True) or parsed from the text (False)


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


def run(args) -> int:
    """The `cpgwalk run` command (see the module docstring)."""
    import rclpy
    out = sys.stderr if args.json else sys.stdout

    def say(text):
        print(text, file=out, flush=True)

    try:
        sets = parse_sets(args.set)
    except ValueError as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return 2
    params_file = args.params or os.path.join(root(), 'config', 'paper_default.yaml')
    if not os.path.isfile(params_file):
        print('cpgwalk: error: parameter file %s does not exist' % params_file,
              file=sys.stderr)
        return 2
    # ours first: the last -p wins in rcl, so the user's --set values override these
    ours = ['-p', 'mode:=%s' % args.mode]
    if args.duration is not None:
        ours += ['-p', 'duration:=%r' % float(args.duration)]
    record = getattr(args, 'record', None)
    if record:
        record = os.path.abspath(record)
        if os.path.exists(record) and (not os.path.isdir(record) or os.listdir(record)):
            print('cpgwalk: error: --record %s exists and is not an empty directory'
                  % record, file=sys.stderr)
            return 2
        # the walker starts once the recorder listens too
        ours += ['-p', 'min_subscribers:=3', '-p', 'min_state_subscribers:=2',
                 '-p', 'min_clock_subscribers:=1']
    sets['walker_sim'] = ours + sets.get('walker_sim', [])
    env = dict(os.environ)
    env[PARENT_PID_ENV] = str(os.getpid())     # the nodes die with us (node_main)
    if args.discovery == 'localhost':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    if os.environ.get('ROS_DOMAIN_ID', '').strip():
        try:
            domain = int(os.environ['ROS_DOMAIN_ID'])
        except ValueError:
            print('cpgwalk: error: ROS_DOMAIN_ID = %r is not an integer'
                  % os.environ['ROS_DOMAIN_ID'], file=sys.stderr)
            return 2
    else:
        try:
            domain = free_domain(rclpy)
        except RuntimeError as e:
            print('cpgwalk: error: %s' % e, file=sys.stderr)
            return 4
    env['ROS_DOMAIN_ID'] = str(domain)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    log_dir = args.log_dir or os.path.join(root(), 'log', 'cpgwalk-run-%s-%d'
                                           % (stamp, os.getpid()))
    say('cpgwalk run: domain %d (ROS_DOMAIN_ID=%d to attach), %s discovery, %s mode, '
        'params %s, logs in %s' % (domain, domain, args.discovery, args.mode, params_file,
                                   log_dir))

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('cpgwalk_run', context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    from cpg_msgs.msg import GaitMetrics
    from diagnostic_msgs.msg import DiagnosticArray
    strides: List[dict] = []
    diags: List[str] = []

    cpu_mark = {}

    def on_metrics(m):
        d = metrics_dict(m)
        strides.append(d)
        if not cpu_mark:          # CPU shares are measured from the first stride on
            graph.sample_cpu()
            cpu_mark.update({c.name: c.cpu for c in graph.children})
            cpu_mark['_t'] = time.monotonic()
        if not args.json:
            say('stride %3d  t=%8.3f s  T=%.5f s  S=%.5f m  v=%.5f m/s  eta=%7.3f %%  '
                'E_m=%.5f J/(kg m)  lat %.2f/%.2f ms  misses %d'
                % (d['index'], d['t_end'], d['T'], d['S'], d['v'],
                   d['eta'] if math.isfinite(d['eta']) else float('nan'), d['E_m'],
                   1e3 * d['latency_state_p99'] if math.isfinite(d['latency_state_p99'])
                   else float('nan'),
                   1e3 * d['latency_command_p99'] if math.isfinite(d['latency_command_p99'])
                   else float('nan'), d['deadline_misses']))

    sim_report = {}
    ended = []

    def on_diag(arr):
        for st in arr.status:
            kv = {v.key: v.value for v in st.values}
            if st.name == 'walker_sim' and (st.message.startswith('finished')
                                            or kv.get('outcome') == 'finished'):
                sim_report.update(kv)
            e = walker_outcome(st)
            if e is not None and (e.structured or not ended or not ended[0].structured):
                ended[:] = [e]          # the key-values win over the text
            level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
            if level >= 1 or st.name == 'walker_sim':
                diags.append('%s: %s' % (st.name, st.message))
                if level >= 1 and not args.json:
                    say('diagnostics: %s: %s' % (st.name, st.message))

    from cpg_controller.ros.qos import latched_qos
    latched = latched_qos()
    node.create_subscription(GaitMetrics, '/gait/metrics', on_metrics, latched)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)

    graph = Graph(params_file, sets, env, log_dir, record)
    stop_requested = []

    def on_term(signum, frame):
        stop_requested.append(signum)
    # our own handlers (also when started with SIGINT ignored, as a background job of a
    # non-interactive shell is): stop the graph cleanly on Ctrl-C and on SIGTERM
    old_term = signal.signal(signal.SIGTERM, on_term)
    old_int = signal.signal(signal.SIGINT, on_term)
    code, walks, reason = 0, True, ''
    t_wall = time.monotonic()
    last_cpu_time, t_cpu_end = [0.0], [0.0]
    try:
        # nodes of ours already on this domain would mix with the new ones
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.5:
            executor.spin_once(timeout_sec=0.05)
        present = {n for n, _ in node.get_node_names_and_namespaces()}
        clash = [n for n in NODE_NAMES + ('recorder',) if n in present]
        if clash:
            raise RuntimeError('domain %d already has nodes named %s; stop them or use '
                               'another ROS_DOMAIN_ID' % (domain, ', '.join(clash)))
        graph.start()
        # connected: every node visible in the graph
        t0 = time.monotonic()
        while True:
            executor.spin_once(timeout_sec=0.1)
            if stop_requested:
                raise KeyboardInterrupt
            names = {n for n, _ in node.get_node_names_and_namespaces()}
            expected = NODE_NAMES + (('recorder',) if record else ())
            if all(n in names for n in expected):
                say('graph connected: %s' % ', '.join(
                    '%s (pid %d)' % (c.name, c.proc.pid) for c in graph.children))
                break
            dead = graph.dead()
            if dead is not None:
                raise _NodeDied(dead)
            if time.monotonic() - t0 > args.connect_timeout:
                missing = [n for n in expected if n not in names]
                raise RuntimeError('the graph did not connect within %g s: missing %s'
                                   % (args.connect_timeout, ', '.join(missing)))
        while True:
            executor.spin_once(timeout_sec=0.05)
            graph.sample_cpu()
            last_cpu_time[0] = time.monotonic()
            if stop_requested:
                raise KeyboardInterrupt
            dead = graph.dead()
            if dead is None:
                continue
            if dead.name != 'walker_sim':
                raise _NodeDied(dead)
            t_cpu_end[0] = last_cpu_time[0]
            rc = dead.proc.returncode
            if rc == 0:
                break
            if rc in (1, 3):     # fell or stalled: 1 (NO_GAIT); 3 before the contract
                t0 = time.monotonic()      # its last diagnostics may still be on their way
                while not ended and time.monotonic() - t0 < 2.0:
                    executor.spin_once(timeout_sec=0.05)
                if ended:
                    walks, reason = False, ended[0].reason
                    break
                raise _NodeDied(dead, ' without reporting why the walk ended')
            raise _NodeDied(dead)
        # the last strides' metrics may still be on their way
        t0 = time.monotonic()
        n = len(strides)
        while time.monotonic() - t0 < 1.5:
            executor.spin_once(timeout_sec=0.05)
            if len(strides) != n:
                n, t0 = len(strides), time.monotonic()
        if record:
            rc = graph.stop_one('recorder')
            if rc != 0:
                raise _NodeDied(graph.get('recorder'))
    except _NodeDied as e:
        c = e.child
        code = 3
        reason = 'node %s exited with code %s%s' % (c.name, c.proc.returncode, e.why)
        print('cpgwalk: error: %s; last lines of its log (%s):\n%s'
              % (reason, c.log_path, graph.tail(c.name)), file=sys.stderr)
    except KeyboardInterrupt:
        code = 130
        reason = 'interrupted'
        say('interrupted: stopping the graph')
    except RuntimeError as e:
        code = 4
        reason = str(e)
        print('cpgwalk: error: %s' % e, file=sys.stderr)
    finally:
        graph.stop()
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    wall = time.monotonic() - t_wall
    summary = summarize(strides)
    result = {'walks': walks and code == 0, 'reason': reason, 'domain': domain,
              'mode': args.mode, 'params': params_file, 'wall_seconds': wall,
              'strides': strides, 'diagnostics': diags[-50:]}
    result.update(summary)
    if 'deadline_misses' in sim_report:       # the walker's own count, warm start included
        result['deadline_misses'] = int(sim_report['deadline_misses'])
    result['walker_sim'] = sim_report
    if record:
        result['recording'] = recording_report(
            read_recorder_report(recorder_report_file(log_dir)), record, sim_report)
        if not args.json:
            rec = result['recording']
            say('recorded %d messages on %d topics into %s; dropped: %s'
                % (sum(rec['message_counts'].values()), len(rec['message_counts']), record,
                   rec['dropped'] if rec['dropped'] is not None else 'unknown'))
    result['cpu_seconds'] = {c.name: c.cpu for c in graph.children}
    if cpu_mark and t_cpu_end[0] > cpu_mark['_t']:
        span = t_cpu_end[0] - cpu_mark['_t']
        result['cpu_share'] = {c.name: (c.cpu - cpu_mark[c.name]) / span
                               for c in graph.children}
    if args.json:
        print(json.dumps(_json_safe(result)))
    else:
        if strides:
            lat = summary['latency_ms']

            def ms(x):
                return 'n/a' if x is None else '%.2f' % x
            def num(x, fmt):
                return 'n/a' if x is None else fmt % x
            say('summary over the last %d strides: T = %s s, S = %s m, v = %s m/s, '
                'eta = %s %%, E_m = %s J/(kg m)'
                % (min(5, len(strides)), num(summary['T'], '%.5f'), num(summary['S'], '%.5f'),
                   num(summary['v'], '%.5f'), num(summary['eta'], '%.3f'),
                   num(summary['E_m'], '%.5f')))
            say('latency sample->CPG p50/p99 %s/%s ms, CPG->walker p50/p99 %s/%s ms, '
                'smallest slack %s ms, deadline misses %d'
                % (ms(lat['state_p50']), ms(lat['state_p99']), ms(lat['command_p50']),
                   ms(lat['command_p99']), ms(summary['slack_min_ms']),
                   summary['deadline_misses']))
        if not walks:
            say('the walker stopped: %s' % reason)
        say('%d strides in %.1f s wall' % (len(strides), wall))
    if code:
        return code
    return 0 if walks else 1


def recorder_report_file(log_dir: str) -> str:
    """The file the recorder writes its counts to on shutdown (-p report_file)."""
    return os.path.join(os.path.abspath(log_dir), 'recorder.json')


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


class _NodeDied(Exception):
    def __init__(self, child, why: str = ''):
        super().__init__(child.name)
        self.child = child
        self.why = why
