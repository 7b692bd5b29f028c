"""`cpgwalk param get|set|list NODE [NAME [VALUE]]`: parameters of a running node.

For machines without ros2cli (it is not on PyPI): the same parameter services that
``ros2 param get/set/list`` call, through rclpy's parameter client, on ``$ROS_DOMAIN_ID``.
VALUE is parsed like ``ros2 param set`` does (YAML: 3 is an integer, 3.0 a double, true a
bool; nan and inf are the floats, so that the node can refuse them with its reason); a
refused value prints the node's reason and exits 1.
"""

import sys

import yaml

from cpg_controller.ros import exit_codes


def run(args) -> int:
    import rclpy
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('cpgwalk_param', context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    target = args.node if args.node.startswith('/') else '/' + args.node

    def answer(fut, what):
        ex.spin_until_future_complete(fut, timeout_sec=args.timeout)
        if not fut.done() or fut.result() is None:
            raise _NoAnswer('%s did not answer the %s request within %g s'
                            % (target, what, args.timeout))
        return fut.result()
    try:
        cli = AsyncParameterClient(node, target)
        if not cli.wait_for_services(timeout_sec=args.timeout):
            print('cpgwalk: error: no node %s on ROS domain %s (its parameter services did '
                  'not answer within %g s)' % (target, _domain(), args.timeout),
                  file=sys.stderr)
            return 1
        if args.action == 'list':
            for name in sorted(answer(cli.list_parameters(), 'list').result.names):
                print(name)
            return exit_codes.OK
        if not args.name:
            print('cpgwalk: error: param %s needs a parameter NAME' % args.action,
                  file=sys.stderr)
            return exit_codes.BAD_ARGUMENTS
        if args.action == 'get':
            vals = answer(cli.get_parameters([args.name]), 'get').values
            if not vals or vals[0].type == 0:
                print('cpgwalk: error: %s has no parameter %r' % (target, args.name),
                      file=sys.stderr)
                return 1
            print(parameter_value_to_python(vals[0]))
            return exit_codes.OK
        if args.value is None:
            print('cpgwalk: error: param set needs a VALUE', file=sys.stderr)
            return exit_codes.BAD_ARGUMENTS
        value = parse_value(args.value)
        if value is None or isinstance(value, (dict, list)):
            print('cpgwalk: error: VALUE %r is not a single bool, number or string'
                  % args.value, file=sys.stderr)
            return exit_codes.BAD_ARGUMENTS
        res = answer(cli.set_parameters([Parameter(args.name, value=value)]),
                     'set').results[0]
        if res.successful:
            print('Set parameter successful')
            return exit_codes.OK
        print('Setting parameter failed: %s' % res.reason, file=sys.stderr)
        return 1
    except _NoAnswer as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


class _NoAnswer(Exception):
    pass


def parse_value(text):
    """A command-line value as ``ros2 param set`` reads it (YAML), with nan/inf as floats;
    None when it is not valid YAML."""
    low = text.strip().lower()
    if low in ('nan', '+nan', '-nan', 'inf', '+inf', '-inf', 'infinity', '-infinity'):
        return float(low.replace('infinity', 'inf'))
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return None


def _domain():
    import os
    return os.environ.get('ROS_DOMAIN_ID', '0 (unset)')
