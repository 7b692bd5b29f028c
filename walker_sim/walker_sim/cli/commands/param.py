"""`cpgwalk param get|set|list|describe|dump NODE[,NODE...] [NAME [VALUE]]`.

For machines without ros2cli (it is not on PyPI): the same parameter services that
``ros2 param`` calls, through rclpy's parameter client, on ``$ROS_DOMAIN_ID``.

* VALUE is read as rcl reads ``-p name:=value``: 3 an integer, 3.0, 1e-1, inf, -inf, nan
  doubles, true/false bools, anything else a string. A value the parameter's schema does
  not allow (for the graph's nodes, checked here first) or that the node refuses is one
  line with the reason and exit 2, as a misspelled parameter or node is (with the nearest
  names); a node that does not answer is exit 4.
* The domain is ``$ROS_DOMAIN_ID``; when it is unset, that of the `cpgwalk run` running
  (``cli.run.run_state``), so a second shell finds the graph the run put on a free domain.
* ``set`` on several nodes at once (``cpg_left,cpg_right``) applies the change at one
  control period on all of them: it reads the walker's sim time from ``/clock``, picks a
  sample k far enough ahead for every node to receive the request (from the measured rate
  of sim time, and at least three times what one round of requests took), and sets NAME
  together with ``apply_from_sample = k`` on each node atomically (every request sent
  before any answer is awaited). A node that could not take it in time refuses; then the
  others' waiting change moves to a later k and the late ones get it for that k. Should a
  node have applied it from an earlier k before its change could move, or the nodes run
  ahead of four k's, the late ones get the value at once and the error (exit 4) names each
  node's sample; any other failure after a node took the change says where it waits.
* ``describe`` prints a parameter's type, range, read-only flag and meaning; ``dump`` prints
  a parameter file of the running nodes that ``cpgwalk run --params`` accepts back.
* A parameter the node does not declare is named, with the nearest declared names.
"""

import re
import sys
import time

from cpgwalk_common import exit_codes
from walker_sim.arg_types import finite_float

#: parameters rclpy declares on every node
BUILTIN = ('use_sim_time', 'start_type_description_service')
#: how long the nodes may take to receive a scheduled change, in wall seconds
SCHEDULE_MARGIN = 1.0
_TYPES = {1: 'bool', 2: 'integer', 3: 'double', 4: 'string', 5: 'byte array',
          6: 'bool array', 7: 'integer array', 8: 'double array', 9: 'string array'}


def add_parser(sub):
    p = sub.add_parser('param', help="get/set/list/describe/dump running nodes' parameters")
    p.add_argument('action', choices=('get', 'set', 'list', 'describe', 'dump'))
    p.add_argument('node', help='node name, e.g. cpg_left or /walker_sim; several joined '
                               'by commas (set: applied at one control period on all; '
                               'dump: one file); graph: walker_sim,cpg_left,cpg_right,'
                               'monitor')
    p.add_argument('name', nargs='?')
    p.add_argument('value', nargs='?', help='value as rcl reads it: 3 integer, 3.0, 1e-1, '
                                            'inf, nan double, true bool, else a string')
    p.add_argument('--timeout', type=finite_float('--timeout'), default=10.0)
    p.set_defaults(func=run)


def value_is_positional(argv):
    """`cpgwalk param set NODE NAME -inf`: a VALUE that starts with '-' is a value, not an
    option (argparse would take it for one): put '--' before it."""
    if len(argv) >= 5 and argv[0] == 'param' and argv[1] == 'set' \
            and argv[4].startswith('-') and argv[4] not in ('-h', '--help', '--timeout'):
        return argv[:4] + ['--'] + argv[4:]
    return argv


class _Failed(Exception):
    """One line and the exit code: BAD_ARGUMENTS for what the user typed (a node, a name or
    a value that is not allowed), NOT_CONNECTED for a node that did not answer."""

    def __init__(self, message, code=exit_codes.BAD_ARGUMENTS):
        super().__init__(message)
        self.code = code


#: how long the domain's graph may take to show the other nodes before a node that is not
#: among them counts as misspelled rather than not (yet) there [s]
DISCOVERY_WAIT = 2.0
#: ... and for how long the set of nodes it shows must not have changed: on a loaded host
#: discovery brings a graph's nodes in over seconds, one at a time [s]
DISCOVERY_STEADY = 1.5
#: the graph's own nodes: never a misspelling, only not (yet) discovered, so a name among
#: them waits for the whole --timeout (discovery of one node can lag the others by seconds
#: on a loaded host) and is then NOT_CONNECTED
GRAPH_NODES = ('walker_sim', 'cpg_left', 'cpg_right', 'monitor')


class _Session:
    """One rclpy context with a node and parameter clients to the targets."""

    def __init__(self, timeout, domain, domain_source):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.timeout = timeout
        self.domain, self.domain_source = domain, domain_source
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('cpgwalk_param', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.clients = {}

    def where(self):
        """'ROS domain N (where N came from)', for the messages."""
        return 'ROS domain %d (%s)' % (self.domain, self.domain_source)

    def others(self):
        """The names of the other nodes visible on the domain."""
        return sorted({n for n, _ in self.node.get_node_names_and_namespaces()}
                      - {self.node.get_name()})

    def client(self, target):
        """A parameter client whose services answer (polled every 10 ms, so a running
        graph is found in about the discovery time rather than in whole seconds). A node
        that is not there while others are (after DISCOVERY_WAIT) is a misspelled name,
        unless it is one of the graph's own (GRAPH_NODES)."""
        from rclpy.parameter_client import AsyncParameterClient
        from cpgwalk_common.params_file import nearest
        if target not in self.clients:
            cli = AsyncParameterClient(self.node, target)
            t0 = time.monotonic()
            name = target.lstrip('/')
            seen, steady_since = None, t0
            while not cli.services_are_ready():
                now = time.monotonic()
                waited = now - t0
                others = self.others()
                if others != seen:             # discovery still bringing nodes in
                    seen, steady_since = others, now
                if waited > min(DISCOVERY_WAIT, self.timeout) and others \
                        and now - steady_since > DISCOVERY_STEADY and name not in others \
                        and name not in GRAPH_NODES:
                    near = nearest(name, others) or others[:3]
                    raise _Failed('no node %s on %s; nearest: %s%s' % (
                        target, self.where(), ', '.join(near),
                        '' if len(others) <= 3 else ' (of %d nodes)' % len(others)))
                if waited > self.timeout:
                    raise _Failed(
                        'no node %s answered on %s within %g s (its parameter services); '
                        'for a graph on another domain: ROS_DOMAIN_ID=N cpgwalk param ...'
                        % (target, self.where(), self.timeout), exit_codes.NOT_CONNECTED)
                self.ex.spin_once(timeout_sec=0.01)
            self.clients[target] = cli
        return self.clients[target]

    def answer(self, fut, target, what):
        self.ex.spin_until_future_complete(fut, timeout_sec=self.timeout)
        if not fut.done() or fut.result() is None:
            raise _Failed('%s did not answer the %s request within %g s'
                          % (target, what, self.timeout), exit_codes.NOT_CONNECTED)
        return fut.result()

    def names(self, target):
        return list(self.answer(self.client(target).list_parameters(), target,
                                'list').result.names)

    def check_declared(self, target, name):
        from cpgwalk_common.params_file import nearest
        names = self.names(target)
        if name not in names:
            near = nearest(name, names) or nearest(name, names, cutoff=0.0)
            raise _Failed("%s has no parameter %r; nearest: %s (all %d: cpgwalk param list "
                          "%s)" % (target, name, ', '.join(near), len(names),
                                   target.lstrip('/')))

    def close(self):
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def _targets(text):
    if text.strip() == 'graph':
        text = ','.join(GRAPH_NODES)
    return ['/' + t.strip().lstrip('/') for t in text.split(',') if t.strip()]


def run(args) -> int:
    """The `cpgwalk param` command."""
    targets = _targets(args.node)
    if not targets:
        print('cpgwalk: error: NODE must name a node, e.g. cpg_left or cpg_left,cpg_right',
              file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    if args.action in ('get', 'set', 'describe') and not args.name:
        print('cpgwalk: error: param %s needs a parameter NAME' % args.action, file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    if args.action == 'set' and args.value is None:
        print('cpgwalk: error: param set needs a VALUE', file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    if len(targets) > 1 and args.action not in ('set', 'dump', 'get'):
        print('cpgwalk: error: param %s takes one node' % args.action, file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    from walker_sim.cli.run.run_state import DomainError, domain_to_use
    try:
        domain, source = domain_to_use()
    except DomainError as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    s = _Session(args.timeout, domain, source)
    try:
        return ACTIONS[args.action](s, targets, args)
    except _Failed as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return e.code
    finally:
        s.close()


def _get(s, targets, args):
    from rclpy.parameter import parameter_value_to_python
    for target in targets:
        s.check_declared(target, args.name)
        vals = s.answer(s.client(target).get_parameters([args.name]), target, 'get').values
        value = parameter_value_to_python(vals[0])
        print(value if len(targets) == 1 else '%s: %s' % (target.lstrip('/'), value))
    return exit_codes.OK


def _list(s, targets, args):
    for name in sorted(s.names(targets[0])):
        print(name)
    return exit_codes.OK


def _describe(s, targets, args):
    target = targets[0]
    s.check_declared(target, args.name)
    d = s.answer(s.client(target).describe_parameters([args.name]), target,
                 'describe').descriptors[0]
    print('Parameter name: %s' % d.name)
    print('  Type: %s' % _TYPES.get(d.type, str(d.type)))
    print('  Description: %s' % d.description)
    print('  Read only: %s' % d.read_only)
    for r in d.floating_point_range:
        print('  Floating point range: %g .. %g' % (r.from_value, r.to_value))
    for r in d.integer_range:
        print('  Integer range: %d .. %d' % (r.from_value, r.to_value))
    if d.additional_constraints:
        print('  Constraints: %s' % d.additional_constraints)
    return exit_codes.OK


def _dump(s, targets, args):
    """A parameter file of the running nodes (all declared parameters but rclpy's own and
    the one-shot apply_from_sample)."""
    import yaml
    from rclpy.parameter import parameter_value_to_python
    out = {}
    for target in targets:
        names = [n for n in s.names(target) if n not in BUILTIN
                 and n != 'apply_from_sample' and not n.startswith('qos_overrides.')]
        vals = s.answer(s.client(target).get_parameters(names), target, 'get').values
        out[target.lstrip('/')] = {'ros__parameters': {
            n: parameter_value_to_python(v) for n, v in zip(names, vals)}}
    print(yaml.safe_dump(out, sort_keys=False, default_flow_style=False), end='')
    return exit_codes.OK


def _check_schema(target, name, value):
    """A value the schema of a graph node's parameter does not allow is refused here, in
    the user's words (``cpg_left.g_p = -1 is out of range; allowed: ...``); the node
    judges the rest (cross-field rules, read-only, a node of another graph)."""
    from walker_sim.cli.run import graph_config
    node = target.lstrip('/')
    if node in graph_config.NODE_SCHEMAS and name in graph_config.declared(node):
        problem = graph_config.check_one(node, name, value, 'param set')
        if problem:
            raise _Failed(problem)


def _set(s, targets, args):
    from rclpy.parameter import Parameter
    from cpgwalk_common.params_file import parse_value
    value = parse_value(args.value)
    for target in targets:
        _check_schema(target, args.name, value)
    for target in targets:
        s.check_declared(target, args.name)
    if len(targets) == 1:
        res = s.answer(s.client(targets[0]).set_parameters(
            [Parameter(args.name, value=value)]), targets[0], 'set').results[0]
        if not res.successful:
            raise _Failed('setting %s on %s failed: %s' % (args.name, targets[0], res.reason))
        print('Set parameter successful')
        return exit_codes.OK
    return _set_together(s, targets, args.name, value)


def _clock_samples(s, n=2, gap=0.1):
    """n (sim time [s], wall time) pairs from /clock, ``gap`` wall seconds apart."""
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    got = []
    sub = s.node.create_subscription(Clock, '/clock', lambda m: got.append(
        (m.clock.sec + 1e-9 * m.clock.nanosec, time.monotonic())), qos_profile_sensor_data)
    out = []
    t0 = time.monotonic()
    try:
        while len(out) < n:
            if time.monotonic() - t0 > s.timeout:
                raise _Failed('no /clock on %s within %g s: a change at one period needs '
                              'the running walker' % (s.where(), s.timeout),
                              exit_codes.NOT_CONNECTED)
            s.ex.spin_once(timeout_sec=0.005)
            if got and (not out or got[-1][1] - out[-1][1] >= gap):
                out.append(got[-1])
        return out
    finally:
        s.node.destroy_subscription(sub)


def _set_together(s, targets, name, value):
    """The same change on several nodes from one sample k: see the module docstring."""
    from rclpy.parameter import Parameter, parameter_value_to_python
    w0 = time.monotonic()
    hs = [parameter_value_to_python(s.answer(s.client(t).get_parameters(['control_period']),
                                             t, 'get').values[0]) for t in targets]
    if any(not isinstance(h, float) for h in hs) or len(set(hs)) != 1:
        raise _Failed('a change at one period needs nodes with the same control_period '
                      '(got %s)' % dict(zip(targets, hs)))
    h = hs[0]
    # ahead by what one round of requests took here, three times over, and at least 1 s
    margin = max(SCHEDULE_MARGIN, 3.0 * (time.monotonic() - w0))
    (t1, w1), (t2, w2) = _clock_samples(s)
    rate = max((t2 - t1) / max(w2 - w1, 1e-3), 0.0)      # sim seconds per wall second
    holding = {}        # node -> the sample its change waits for
    k, ahead = 0, 0     # ahead: the furthest next sample a late node reported
    try:
        for _ in range(4):
            # (k only grows: a waiting change that cannot move to a later k has applied)
            k = max(k + 1, ahead + int(round(rate * margin / h)),
                    int(round((t2 + rate * (time.monotonic() - w2 + margin)) / h)) + 1)
            # every request sent before any answer is awaited: the nodes get them together
            sent = [(t, s.client(t).set_parameters_atomically(
                ([] if t in holding else [Parameter(name, value=value)])
                + [Parameter('apply_from_sample', value=k)])) for t in targets]
            late, applied = [], {}
            for t, fut in sent:
                res = s.answer(fut, t, 'set').result
                if res.successful:
                    holding[t] = k
                elif t in holding:      # its change could not move: it applied already
                    applied[t] = holding.pop(t)
                elif 'is past' in res.reason:
                    late.append(t)
                    ahead = max(ahead, _next_sample(res.reason))
                else:
                    raise _Failed('setting %s failed: %s: %s' % (name, t, res.reason))
            if applied:
                return _split(s, targets, name, value, applied, holding, late)
            if not late:
                print('Set parameter successful on %s: applied from sample %d (t = %.6f s)'
                      % (', '.join(t.lstrip('/') for t in targets), k, k * h))
                return exit_codes.OK
            margin *= 3.0      # too late for one of them: all again, further ahead
        return _split(s, targets, name, value, {}, holding, late)  # late for every k
    except _Failed as e:
        if holding and not isinstance(e, _SplitFailed):
            e.args = ('%s; the change still waits on %s' % (e, ', '.join(
                '%s for sample %d' % (t.lstrip('/'), k) for t, k in holding.items())),)
        raise


def _next_sample(reason: str) -> int:
    """The node's next sample from its refusal of a past one ('... is past: sample N is
    next ...'); 0 if the reason does not say."""
    m = re.search(r'sample (\d+) is next', reason)
    return int(m.group(1)) if m else 0


class _SplitFailed(_Failed):
    """The change was made, but not at one period (the message says where)."""


def _split(s, targets, name, value, applied, holding, late):
    """A node applied the change from an earlier k before the others could take it, or
    some were late for every k tried: the value is set on the late ones at once, and the
    error names each node's sample, since they did not change at one period (exit 4, as
    for a graph that does not answer)."""
    from rclpy.parameter import Parameter
    where = ['%s from sample %d' % (t.lstrip('/'), k) for t, k in applied.items()]
    where += ['%s from sample %d' % (t.lstrip('/'), k) for t, k in holding.items()]
    for t in late:
        res = s.answer(s.client(t).set_parameters([Parameter(name, value=value)]), t,
                       'set').results[0]
        where.append('%s at once' % t.lstrip('/') if res.successful else
                     '%s not set (%s)' % (t.lstrip('/'), res.reason))
    raise _SplitFailed('%s = %r not at one period: %s (a node took an earlier sample '
                       'before the others could take it, or the nodes ran ahead of every '
                       'sample tried)' % (name, value, '; '.join(where)),
                       exit_codes.NOT_CONNECTED)


ACTIONS = {'get': _get, 'set': _set, 'list': _list, 'describe': _describe, 'dump': _dump}
