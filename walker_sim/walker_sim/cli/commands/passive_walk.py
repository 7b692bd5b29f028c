"""`cpgwalk passive-walk` (old name ``demo``, still accepted): walk passively offline,
print each stride, write the gait plot. (``scripts/demo`` is something else: the node
graph.)"""

import sys

from cpgwalk_common import exit_codes
from walker_sim.cli.commands.common import print_stride, write_plot
from walker_sim.arg_types import finite_float, int_at_least
from walker_sim.cli.validators import walker_params, writable_file
from walker_sim.core.walker_params import DEFAULT_SLOPE


def add_parser(sub):
    p = sub.add_parser('passive-walk', aliases=['demo'],
                       help='walk passively (offline): print each stride, write a plot '
                            '(`demo` is the old name)')
    p.add_argument('--slope', type=finite_float('--slope'), default=DEFAULT_SLOPE,
                   help='ground slope alpha [rad] (default 2.6e-3)')
    p.add_argument('--hip-stiffness', type=finite_float('--hip-stiffness'), default=10.0,
                   help='hip spring K_h [N m/rad] (default 10)')
    p.add_argument('--strides', type=int_at_least('--strides', 1), default=30,
                   help='strides to walk (default 30)')
    p.add_argument('--plot', default='passive_gait.png', metavar='FILE.png',
                   type=writable_file('--plot', plot=True),
                   help='the plot to write (default passive_gait.png; format from the '
                        'extension: png, pdf, svg, ...)')
    p.set_defaults(func=run)


def run(args):
    """Walk passively for a number of strides, printing each, then write the gait plot."""
    import numpy as np
    from walker_sim.loop import passive_gait, stride_map
    from walker_sim.plots import plot_passive
    if args.command == 'demo':
        print('cpgwalk: note: `cpgwalk demo` is now `cpgwalk passive-walk` (scripts/demo '
              'runs the node graph)', file=sys.stderr, flush=True)
    params = walker_params(args)
    y0, on_section, desc = passive_gait.default_initial_state(params)
    print('passive walker: slope %g rad, K_h %g N m/rad, %d strides from the %s'
          % (params.slope, params.hip_stiffness, args.strides, desc), flush=True)
    sim = stride_map.StrideSimulator(params, rtol=1e-9)
    ts = np.arange(0.0, args.strides * sim.max_stride_time, 0.002)
    wr = sim.walk(y0, args.strides, on_section=on_section, sample_times=ts,
                  callback=print_stride)
    if not wr.walks:
        print('the walker stopped: %s' % wr.reason)
    if wr.strides:
        last = wr.strides[-1]
        print('last stride: S = %.5f m, T = %.5f s, v = %.5f m/s, f = %.5f 1/s'
              % (last.S, last.T, last.v, last.f), flush=True)
    code = exit_codes.OK if wr.walks else exit_codes.NO_GAIT
    if wr.samples is not None:
        times = np.arange(len(wr.samples)) * 0.002
        title = ('passive walker: slope %g rad, K_h %g N m/rad\n%d strides from the %s%s'
                 % (params.slope, params.hip_stiffness, len(wr.strides), desc,
                    '' if wr.walks else '; stopped: %s' % wr.reason))
        failed = write_plot('--plot', args.plot, lambda path: plot_passive(
            path, times, wr.samples, wr.strides, title, last_seconds=6.0))
        if failed:
            return failed
        print('gait plot written to %s' % args.plot)
    return code
