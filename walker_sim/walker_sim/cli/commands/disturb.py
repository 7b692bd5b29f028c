"""`cpgwalk disturb step D | push F`: a step in the floor or a push on the hip of the
running graph, through walker_sim's ``~/disturb`` service on ``$ROS_DOMAIN_ID`` (the
domain `cpgwalk run` prints, as `cpgwalk param` finds the nodes).

The values are checked here (exit 2, nothing sent) and again by walker_sim, which refuses
a request while it is not active or for a stride that has begun (exit 2 with its reason;
nothing changes). Exit 4 when no walker_sim answers.
"""

import os
import sys
import time

from cpgwalk_common import exit_codes
from walker_sim.arg_types import finite_float, float_in, int_at_least
from walker_sim.core import disturbance as dm


def add_parser(sub):
    p = sub.add_parser('disturb', help='a step in the floor or a push on the hip of the '
                                       'running graph (walker_sim ~/disturb)')
    p.add_argument('kind', choices=('step', 'push'),
                   help='step: the floor from that stride\'s swing footfall on is D higher '
                        '(negative: down); push: a horizontal force on the hip')
    p.add_argument('magnitude', type=float_in(
        'MAGNITUDE', 'a non-zero step |D| <= %g m or push |F| <= %g N'
        % (dm.MAX_STEP, dm.MAX_PUSH), lambda v: v != 0.0 and abs(v) <= dm.MAX_PUSH),
        help='step: D [m], |D| <= %g; push: F [N] along the walking direction (negative '
             'backwards), |F| <= %g' % (dm.MAX_STEP, dm.MAX_PUSH))
    p.add_argument('--at-stride', type=int_at_least('--at-stride', 0), default=0,
                   metavar='N', help='the stride it falls on, counted as the run\'s '
                                     'strides (from the first after the loop closed); '
                                     '0: the next (default)')
    p.add_argument('--duration', type=float_in('--duration', '0 < S <= 10 s',
                                               lambda v: 0.0 < v <= 10.0),
                   default=0.1, metavar='S', help='push: how long it lasts [s] (default 0.1)')
    p.add_argument('--phase', type=float_in('--phase', '0 <= P < 1',
                                            lambda v: 0.0 <= v < 1.0),
                   default=0.0, metavar='P',
                   help='push: its start, P times the previous stride\'s period after the '
                        'stride\'s section crossing (default 0)')
    p.add_argument('--timeout', type=finite_float('--timeout'), default=10.0,
                   help='seconds to wait for walker_sim (default 10)')
    p.add_argument('--json', action='store_true',
                   help='print the answer as JSON: accepted, reason, stride')
    p.set_defaults(func=run)


def run(args) -> int:
    """The `cpgwalk disturb` command."""
    if args.kind == 'step' and abs(args.magnitude) > dm.MAX_STEP:
        print('cpgwalk: error: MAGNITUDE = %g is out of range for a step; allowed: '
              '0 < |D| <= %g m' % (args.magnitude, dm.MAX_STEP), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    import rclpy
    from cpg_msgs.srv import Disturb
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node('cpgwalk_disturb', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        cli = node.create_client(Disturb, '/walker_sim/disturb')
        t0 = time.monotonic()
        while not cli.service_is_ready():
            if time.monotonic() - t0 > args.timeout:
                print('cpgwalk: error: no walker_sim on ROS domain %s (its ~/disturb service '
                      'did not answer within %g s)'
                      % (os.environ.get('ROS_DOMAIN_ID', '0 (unset)'), args.timeout),
                      file=sys.stderr)
                return exit_codes.NOT_CONNECTED
            ex.spin_once(timeout_sec=0.01)
        req = Disturb.Request(kind=args.kind, magnitude=float(args.magnitude),
                              duration=float(args.duration), phase=float(args.phase),
                              at_stride=int(args.at_stride))
        fut = cli.call_async(req)
        ex.spin_until_future_complete(fut, timeout_sec=args.timeout)
        if not fut.done() or fut.result() is None:
            print('cpgwalk: error: walker_sim did not answer within %g s' % args.timeout,
                  file=sys.stderr)
            return exit_codes.NOT_CONNECTED
        res = fut.result()
        return _report(args, res)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _report(args, res) -> int:
    if args.json:
        import json
        print(json.dumps({'accepted': bool(res.accepted), 'reason': res.reason,
                          'stride': int(res.stride)}))
    if not res.accepted:
        print('cpgwalk: error: walker_sim refused the %s: %s' % (args.kind, res.reason),
              file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    if not args.json:
        print('%s of %g %s at stride %d' % (args.kind, args.magnitude,
                                            'm' if args.kind == 'step' else 'N', res.stride))
    return exit_codes.OK
