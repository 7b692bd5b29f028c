"""`cpgwalk run`: the ROS 2 node graph (walker_sim, cpg_left, cpg_right, monitor) as
processes; the parts are in :mod:`walker_sim.cli.run`."""

import json
import os
import sys

from walker_sim.cli import disturbance_options
from walker_sim.cli.run import deploy, split_hosts
from walker_sim.arg_types import finite_float
from walker_sim.cli.validators import port
from walker_sim.node_options import SimNodeOptions
from cpgwalk_common.schema import spec_map


#: the longest --duration: walker_sim's own bound on its parameter ``duration``
_LONGEST = spec_map(SimNodeOptions)['duration'].high


def add_parser(sub):
    p = sub.add_parser('run', help='run the node graph (four processes) and print metrics')
    p.add_argument('--params', metavar='FILE',
                   help='ROS 2 parameter file for all nodes (default '
                        'config/paper_default.yaml)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep')
    p.add_argument('--duration', type=finite_float('--duration'), default=30.0,
                   help='closed-loop sim seconds after the warm start, > 0 and at most '
                        'walker_sim\'s bound %g (default 30)' % _LONGEST)
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='override one parameter of one node (repeatable)')
    p.add_argument('--discovery', choices=('localhost', 'subnet'), default='localhost',
                   help='ROS discovery range of the graph (default localhost)')
    p.add_argument('--connect-timeout', type=finite_float('--connect-timeout'),
                   default=60.0, help='seconds to wait for all nodes (default 60)')
    p.add_argument('--log-dir', help='where the nodes write their logs (default '
                                     'log/cpgwalk-run-<time>-<pid>)')
    p.add_argument('--record', metavar='DIR',
                   help='record every topic into the rosbag2 bag DIR (a new folder)')
    p.add_argument('--foxglove', nargs='?', const=8765, default=None, metavar='PORT',
                   type=port,
                   help='serve the running graph to Foxglove on ws://127.0.0.1:PORT '
                        '(default 8765; layout: config/foxglove_layout.json)')
    p.add_argument('--composed', action='store_true',
                   help='all four nodes in one process on one executor (still over the '
                        'rmw transport; the recorder stays a process of its own)')
    p.add_argument('--lifecycle', action='store_true',
                   help='start the managed nodes unconfigured and drive their lifecycle '
                        'transitions: configure walker_sim, configure and activate the '
                        'CPGs, activate walker_sim; deactivate at the end (exit code 6 '
                        'when a transition fails)')
    p.add_argument('--command-interface', choices=('stamped', 'ros2_control'),
                   default='stamped',
                   help='how the CPGs command the hips: stamped (default) sends '
                        'cpg_msgs/HipEffortCommand N periods ahead, each stamped for its '
                        'period; ros2_control sends a one-element std_msgs/Float64MultiArray '
                        'on /<leg>_hip_effort_controller/commands, as a leg running '
                        'ros2_control takes it, one period ahead (the CPGs keep tau_c from '
                        'the /joint_states stamps) and walker_sim plays the effort '
                        'controllers; --json then has feedback_delay_ms, the effective '
                        'delay against tau_c')
    p.add_argument('--json', action='store_true', help='print one JSON summary object')
    disturbance_options.add_arguments(p, 'the first stride after the loop closes; passed '
                                      'to walker_sim as its parameters, so the disturbance '
                                      'falls on the same control period as in '
                                      '`cpgwalk closed-loop`')
    p.add_argument('--reflex', action='store_true',
                   help='turn the nonlinear reflex on at both CPG nodes with its '
                        'recommended gains and the paper run\'s reference (the same as '
                        '--set cpg_left.reflex=true --set cpg_right.reflex=true; gains with '
                        '--set cpg_left.reflex_k_p=...; docs/science/reflex.md); each '
                        'node then also publishes the reflex\'s moment on ~/reflex')
    deploy.add_arguments(p)         # --rt-priority, --lock-memory, --cpu-affinity, ...
    split_hosts.add_arguments(p)    # --split-hosts, --link-delay, ...
    p.set_defaults(func=run)


def run(args) -> int:
    """The `cpgwalk run` command: the plan (it checks the arguments itself), the graph
    under the supervisor, the report; the exit code."""
    from walker_sim.cli.run.plan import PlanError, build_plan
    out = sys.stderr if args.json else sys.stdout
    if getattr(args, 'reflex', False):     # before the user's --set, which may refine it
        args.set = ['cpg_left.reflex=true', 'cpg_right.reflex=true'] + list(args.set)

    def say(text):
        print(text, file=out, flush=True)
    try:
        plan = build_plan(args)
    except PlanError as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return e.code
    say(plan.banner())
    from walker_sim.cli.run import run_state
    state = run_state.write(plan.domain, plan.log_dir)   # for cpgwalk param in another shell
    try:
        return _run_graph(plan, say, out)
    finally:
        run_state.remove(state)


def _run_graph(plan, say, out) -> int:
    """The graph of a checked plan, under the supervisor (with --split-hosts on its two
    emulated hosts, removed again whatever happens); the report; the exit code."""
    link = None
    if plan.link is not None:
        from walker_sim.cli.run.link import Link
        link = Link(plan.link, plan.log_dir, plan.mode, plan.rt_priority)
    try:
        if link is not None:
            try:
                link.open()
            except (RuntimeError, OSError) as e:
                print('cpgwalk: error: the split hosts could not be made: %s' % e,
                      file=sys.stderr)
                return 4
            link.enter()            # our own node on the plant's host
            for k in split_hosts.WATCHER_VARS:   # and discovering as the plant's nodes do
                if k in plan.env:
                    os.environ[k] = plan.env[k]
        outcome, watcher, children = _supervise(plan, say, link)
    finally:
        stats = link.close() if link is not None else None
    from walker_sim.cli.run import report
    from walker_sim.json_util import json_safe
    recorder = report.read_recorder_report(plan.recorder_report) if plan.record else None
    result = report.build_result(plan, outcome, watcher, children, recorder)
    if link is not None:
        result['link'] = split_hosts.link_report(plan.link, link, stats, watcher.events)
    if plan.as_json:
        print(json.dumps(json_safe(result)))
    else:
        for line in report.summary_lines(result, outcome, plan.record):
            say(line)
        for line in split_hosts.link_lines(result.get('link')):
            say(line)
    return outcome.code


def _supervise(plan, say, link):
    """rclpy, the watcher and the graph under the supervisor: (outcome, watcher,
    children)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from walker_sim.cli.run.processes import Graph
    from walker_sim.cli.run.supervisor import Supervisor
    from walker_sim.cli.run.watcher import Watcher
    ctx = rclpy.Context()
    rclpy.init(args=deploy.watcher_args(plan), context=ctx, domain_id=plan.domain)
    watcher = Watcher(ctx, say=None if plan.as_json else say, mode=plan.mode,
                      clock=link is not None and plan.link.cut_at is not None)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(watcher)
    graph = Graph(plan)
    try:
        outcome = Supervisor(plan, watcher, executor, graph, say, link=link).run()
    finally:
        executor.shutdown()
        watcher.destroy_node()
        rclpy.shutdown(context=ctx)
    return outcome, watcher, graph.children
