"""`cpgwalk record`: record the graph running on the domain into a rosbag2 bag (the
installed ``recorder`` node, which this process becomes)."""

import os
import sys

from walker_sim.cli.validators import folder_problem, usage_error
from walker_sim.cli.workspace import executable


def add_parser(sub):
    p = sub.add_parser('record', help='record the running graph into a rosbag2 bag')
    p.add_argument('directory', help='the bag directory to create')
    p.add_argument('--topics', nargs='+', help='topics to record (default: every topic)')
    p.add_argument('--sim-time', action='store_true',
                   help='log times in sim time (from /clock) instead of the system clock')
    p.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    p.set_defaults(func=run)


def run(args):
    path = executable('walker_sim', 'recorder')
    target = os.path.abspath(args.directory)
    if os.path.exists(target) and (not os.path.isdir(target) or os.listdir(target)):
        usage_error('%s exists and is not an empty directory; a bag needs a new one'
                    % target)
    bad = folder_problem('record', args.directory)
    if bad:
        usage_error(bad)
    argv = [path, '--ros-args', '-p', 'directory:=%s' % target, '-p',
            'compression:=%s' % args.compression]
    if args.topics:
        argv += ['-p', 'topics:=%s' % ','.join(args.topics)]
    if args.sim_time:
        argv += ['-p', 'use_sim_time:=true']
    from walker_sim.cli.run.run_state import DomainError, domain_to_use
    try:
        domain, source = domain_to_use()        # ROS_DOMAIN_ID, else the running run's
    except DomainError as e:
        usage_error(e)
    os.environ['ROS_DOMAIN_ID'] = str(domain)   # the recorder's, through exec
    print('recording %s on ROS domain %d (%s) into %s (Ctrl-C to stop)' % (
        ', '.join(args.topics) if args.topics else 'every topic', domain, source, target),
        file=sys.stderr, flush=True)
    os.execv(path, argv)
