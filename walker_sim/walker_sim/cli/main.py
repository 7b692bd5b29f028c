"""`cpgwalk`: one entry point for the offline analyses, the node graph and its bags.

Run through ``scripts/cpgwalk SUBCOMMAND ...`` which sets up the workspace environment.
Subcommands:

* ``passive``: find the stable passive gait for a slope and hip stiffness.
* ``demo``: the main job for now: walk passively, print each stride, write a PNG.
* ``cpg-frequency``: the endogenous frequency of the uncoupled CPG (Appendix C).
* ``closed-loop``: the walker driven by two CPGs, offline (Sect. 3.2, 3.3).
* ``run``: the ROS 2 node graph (walker_sim, cpg_left, cpg_right, monitor) as processes.
* ``param``: get, set or list a running node's parameters (like ``ros2 param``).
* ``record``: record the graph running on the domain into a rosbag2 bag.
* ``bag``: ``info``, ``export``, ``plot``, ``metrics`` of a recorded bag (no ROS needed).
* ``bench``: integrator speed and accuracy against scipy's Radau.
* ``figures``: the paper's figures (3, 4, 5 so far) and the claims table, on Dask.
* ``python``: run a Python script or module with the workspace environment.
"""

import argparse
import json
import math
import runpy
import sys
import time

import numpy as np

from cpg_controller.core.cpg_params import CpgParams
from cpg_controller.ros import exit_codes
from walker_sim.core.walker_params import WalkerParams
from walker_sim.json_util import json_safe as _json_safe

_CPG = CpgParams()                                  # Appendix C defaults
DEFAULT_TOTAL_MASS = WalkerParams().total_mass      # 2 m_f + m_h [kg]


def _finite_float(name):
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError('%s must be a number, got %r' % (name, text))
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError('%s must be finite, got %r' % (name, text))
        return v
    return conv


def _usage_error(message):
    """Exit BAD_ARGUMENTS (2) with one line on stderr, as argparse does."""
    print('cpgwalk: error: %s' % message, file=sys.stderr)
    raise SystemExit(exit_codes.BAD_ARGUMENTS)


def _walker_params(args):
    from walker_sim.core.walker_params import WalkerParams
    try:
        return WalkerParams(slope=args.slope, hip_stiffness=args.hip_stiffness)
    except ValueError as e:
        _usage_error(e)


def _print_stride(st):
    print('stride %3d  t=%8.3f s  S=%.5f m  T=%.5f s  v=%.5f m/s' % (st.index, st.t_start,
                                                                   st.S, st.T, st.v),
          flush=True)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def cmd_passive(args):
    from walker_sim.loop import passive_gait
    params = _walker_params(args)
    t0 = time.perf_counter()
    res = passive_gait.find_passive_gait(params, max_strides=args.strides,
                                    on_stride=None if args.json else _print_stride,
                                    sample_dt=0.002 if args.plot else None)
    wall = time.perf_counter() - t0
    d = res.as_dict()
    d.update({'slope': params.slope, 'hip_stiffness': params.hip_stiffness,
              'pendulum_frequency': params.pendulum_frequency(), 'wall_seconds': wall})
    if args.plot and res.samples is not None:
        from walker_sim.analysis.plots import plot_passive
        plot_passive(args.plot, res.sample_times, res.samples, res.strides,
                     'passive walker, slope %g rad, K_h %g N m/rad' % (params.slope,
                                                                       params.hip_stiffness),
                     last_seconds=max(6.0, 3 * (res.gait.T if res.gait else 2.0)))
        d['plot'] = args.plot
    if args.json:
        if not args.transient:
            d.pop('transient')
        print(json.dumps(d, default=_json_default))
    else:
        print()
        if res.aperiodic:
            print('aperiodic walking (from the %s):' % res.initial_state)
            print('  %s' % res.reason)
            print('  mean T = %.6f s   S = %.6f m (%.6f .. %.6f)   v = %.6f m/s'
                  % (d['T'], d['S'], d['S_range'][0], d['S_range'][1], d['v']))
        elif not res.walks and res.gait is None:
            print('no stable gait: %s' % res.reason)
        else:
            g = res.gait
            print('periodic gait (period %d stride%s, from the %s):'
                  % (g.period, 's' if g.period > 1 else '', res.initial_state))
            print('  T = %.6f s   S = %.6f m   v = %.6f m/s   f = 1/T = %.6f 1/s'
                  % (g.T, g.S, g.v, 1.0 / g.T))
            print('  free swing-leg pendulum frequency f_pend = %.4f 1/s'
                  % params.pendulum_frequency())
            for i, s in enumerate(g.strides):
                print('  half-strides of stride %d: (T %.6f s, S %.6f m) and (T %.6f s, S %.6f m)'
                      % (i + 1, s.T1, s.S1, s.T - s.T1, s.S - s.S1))
            print('  Floquet multipliers |mu|: %s'
                  % ', '.join('%.4g' % m for m in d['multipliers']))
            print('  %s; transient: %s strides'
                  % ('stable' if g.stable else 'UNSTABLE: ' + res.reason,
                     res.strides_to_converge))
        if args.plot:
            print('plot written to %s' % args.plot)
    return exit_codes.OK if res.walks else exit_codes.NO_GAIT


def cmd_demo(args):
    """Walk passively for a number of strides, printing each, then write the gait PNG."""
    from walker_sim.loop import passive_gait, stride_map
    from walker_sim.analysis.plots import plot_passive
    params = _walker_params(args)
    y0, on_section, desc = passive_gait.default_initial_state(params)
    print('passive walker: slope %g rad, K_h %g N m/rad, %d strides from the %s'
          % (params.slope, params.hip_stiffness, args.strides, desc), flush=True)
    sim = stride_map.StrideSimulator(params, rtol=1e-9)
    ts = np.arange(0.0, args.strides * sim.max_stride_time, 0.002)
    wr = sim.walk(y0, args.strides, on_section=on_section, sample_times=ts,
                  callback=_print_stride)
    if not wr.walks:
        print('the walker stopped: %s' % wr.reason)
    if wr.samples is not None:
        times = np.arange(len(wr.samples)) * 0.002
        plot_passive(args.plot, times, wr.samples, wr.strides,
                     'passive walker, slope %g rad, K_h %g N m/rad'
                     % (params.slope, params.hip_stiffness), last_seconds=6.0)
        print('gait plot written to %s' % args.plot)
    if wr.strides:
        last = wr.strides[-1]
        print('last stride: S = %.5f m, T = %.5f s, v = %.5f m/s, f = %.5f 1/s'
              % (last.S, last.T, last.v, last.f))
    return exit_codes.OK if wr.walks else exit_codes.NO_GAIT


def cmd_cpg_frequency(args):
    from cpg_controller.core.cpg_core import endogenous_frequency
    from cpg_controller.core.cpg_params import CpgParams
    try:
        p = CpgParams(u0=args.u0)
    except ValueError as e:
        _usage_error(e)
    f = endogenous_frequency(p)
    if args.json:
        print(json.dumps({'f_cpg': f, 'u0': p.u0}))
    else:
        print('endogenous frequency of the uncoupled CPG: f_CPG = %.4f 1/s (paper: 0.62)' % f)
    return exit_codes.OK


def _print_loop_stride(st):
    print('stride %3d  t=%8.3f s  T=%.5f s  S=%.5f m  v=%.5f m/s  W=%.3e J  E_exp=%.3e J  '
          'eta=%7.3f %%  E_m=%.5f J/(kg m)' % (st.index, st.t_end, st.T, st.S, st.v, st.W,
                                               st.E_exp, st.eta, st.E_m), flush=True)


def cmd_closed_loop(args):
    """The CPG-driven walker offline: warm start, then the closed loop for --duration."""
    from cpg_controller.core.cpg_params import CpgParams
    from walker_sim.loop import closed_loop as cl
    nan = float('nan')
    try:
        walker = _walker_params(args)
        cpg = CpgParams(g_p=args.g_p, u0=args.u0, k_ee=args.k_ee, tau_c=args.tau_c,
                        g_d=nan if args.g_d is None else args.g_d,
                        g_i=nan if args.g_i is None else args.g_i,
                        g_d_follows_delay=args.g_d_follows_delay)
        cfg = cl.LoopConfig(walker=walker, cpg_right=cpg, cpg_left=cpg,
                            coupling=args.coupling, control_period=args.control_period,
                            warmup=args.warmup, rtol=args.rtol)
        from cpg_controller.core.cpg_core import delay_samples
        if cfg.coupling == 'sampled':
            delay_samples(cpg.tau_c, cfg.control_period)
    except ValueError as e:
        _usage_error(e)
    if args.duration <= 0.0:
        _usage_error('--duration must be positive, got %g' % args.duration)
    t0 = time.perf_counter()
    y0, desc = cl.initial_walker_state(cfg)
    if not args.json:
        print('closed loop (%s coupling, h = %g s): level %g rad, K_h %g N m/rad, g_p %g, '
              'u0 %g, tau_c %g s; warm start: %g s open loop from the %s'
              % (cfg.coupling, cfg.control_period, walker.slope, walker.hip_stiffness,
                 cpg.g_p, cpg.u0, cpg.tau_c, cfg.warmup, desc), flush=True)
    res = cl.run(cfg, args.duration, y0=y0, trace=bool(args.plot),
                 on_stride=None if args.json else _print_loop_stride,
                 until_converged=args.until_converged)
    wall = time.perf_counter() - t0
    last = res.last
    d = {'walks': res.walks, 'reason': res.reason, 'kind': res.kind,
         'converged': res.converged, 'coupling': cfg.coupling,
         'control_period': cfg.control_period, 'warmup': cfg.warmup,
         't_closed': res.t_closed, 't_end': res.t_end, 'wall_seconds': wall,
         'params': {'hip_stiffness': walker.hip_stiffness, 'slope': walker.slope,
                    'g_p': cpg.g_p, 'g_d': cpg.g_d_effective, 'g_i': cpg.g_i_effective,
                    'u0': cpg.u0, 'k_ee': cpg.k_ee, 'tau_c': cpg.tau_c},
         'f_pendulum': walker.pendulum_frequency()}
    for key in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m'):
        d[key] = getattr(last, key) if last is not None else None
    d['strides'] = [st.as_dict() for st in res.strides]
    if args.plot:
        from walker_sim.analysis.plots import plot_closed_loop
        plot_closed_loop(args.plot, res, 'CPG walker: K_h %g N m/rad, g_p %g, u0 %g, slope %g'
                         % (walker.hip_stiffness, cpg.g_p, cpg.u0, walker.slope))
    if args.json:
        print(json.dumps(_json_safe(d), default=_json_default))
    else:
        if not res.walks:
            print('the walker stopped: %s' % res.reason)
        if last is not None:
            print('last stride (%s): T = %.5f s (f = %.4f 1/s), S = %.5f m, v = %.5f m/s, '
                  'W = %.4e J, E_exp = %.4e J, eta = %.3f %%, E_m = %.5f J/(kg m)'
                  % ('converged' if res.converged else 'not converged', last.T, last.f,
                     last.S, last.v, last.W, last.E_exp, last.eta, last.E_m))
        print('%.1f s simulated in %.2f s wall' % (res.t_end, wall))
        if args.plot:
            print('plot written to %s' % args.plot)
    return exit_codes.OK if res.walks else exit_codes.NO_GAIT


def cmd_run(args):
    from walker_sim.cli import orchestrate
    return orchestrate.run(args)     # it checks its arguments itself (orchestrate.Plan)


def cmd_param(args):
    from walker_sim.cli import param_tool
    return param_tool.run(args)


def cmd_record(args):
    import os
    from walker_sim.cli import orchestrate
    path = orchestrate.executable('walker_sim', 'recorder')
    target = os.path.abspath(args.directory)
    if os.path.exists(target) and (not os.path.isdir(target) or os.listdir(target)):
        _usage_error('%s exists and is not an empty directory; a bag needs a new one'
                     % target)
    argv = [path, '--ros-args', '-p', 'directory:=%s' % target, '-p',
            'compression:=%s' % args.compression]
    if args.topics:
        argv += ['-p', 'topics:=%s' % ','.join(args.topics)]
    print('recording %s on ROS domain %s into %s (Ctrl-C to stop)' % (
        ', '.join(args.topics) if args.topics else 'every topic',
        os.environ.get('ROS_DOMAIN_ID', '0'), target), file=sys.stderr, flush=True)
    os.execv(path, argv)


def cmd_bag(args):
    from walker_sim.bag import tools
    from walker_sim.bag.writer import BagError
    try:
        if args.bag_command == 'info':
            return tools.info(args.path, args.json)
        if args.bag_command == 'export':
            return tools.export(args.path, args.topic, args.csv)
        if args.bag_command == 'plot':
            return tools.plot(args.path, args.out)
        return tools.metrics(args.path, args.json, args.total_mass)
    except (BagError, OSError) as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return 1


def cmd_bench(args):
    from walker_sim.analysis import bench
    return bench.main(args)


def _interruptible():
    """Ctrl-C and SIGTERM stop a long computation cleanly (KeyboardInterrupt), also when
    this process was started with SIGINT ignored (a background job of a script)."""
    import signal

    def stop(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, stop)


def cmd_figures(args):
    """Figures (CSV + PNG) and the claims table, computed on the sweep engine."""
    import os
    from walker_sim.analysis import claims, figures
    from walker_sim.analysis.sweep import Sweep
    try:
        keys = [] if (args.claim and not args.only) else figures.parse_only(args.only)
        claim_keys = list(args.claim or [])
        needs = claims.claims_needs(claim_keys)
    except ValueError as e:
        _usage_error(e)
    if args.workers is not None and args.workers < 1:
        _usage_error('--workers must be at least 1, got %d' % args.workers)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)

    def log(msg):
        print('[figures] %s' % msg, file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    sweep = Sweep(out, cache_dir=args.cache, scheduler=args.scheduler, workers=args.workers)
    ctx = figures.Context(sweep, out, quick=args.quick, log=log)
    files = []
    _interruptible()
    try:
        with sweep:
            if keys:
                files += figures.make_figures(ctx, keys)
            if needs:
                ctx.compute(needs)
    except KeyboardInterrupt:
        log('interrupted: the points finished so far are cached in %s; the same command '
            'resumes from them' % sweep.cache_dir)
        return exit_codes.INTERRUPTED
    wall = time.perf_counter() - t0
    rows = claims.evaluate(ctx, claim_keys or None)
    meta = {'figures': keys, 'quick': args.quick, 'workers': sweep.workers,
            'scheduler': args.scheduler, 'wall_seconds': round(wall, 1),
            'product_seconds': {k: round(v, 1) for k, v in ctx.seconds.items()},
            'points': sweep.totals, 'warm_seconds': [round(x, 2) for x in sweep.warm_seconds],
            'cache': sweep.cache_dir}
    if not claim_keys:
        md, js = os.path.join(out, 'claims.md'), os.path.join(out, 'claims.json')
        claims.write(rows, md, js, meta)
        files += [md, js]
    log('wall time %.1f s (%s points computed, %s from the cache, %s failed) on %d worker%s'
        % (wall, sweep.totals['computed'], sweep.totals['cached'], sweep.totals['failed'],
           sweep.workers, 's' if sweep.workers > 1 else ''))
    if args.json:
        print(json.dumps(_json_safe({'claims': rows, 'files': files, 'meta': meta}),
                         default=_json_default))
    else:
        for r in rows.values():
            if claim_keys or r['ours'] is not None:
                print('%-26s paper %-10s ours %-12s %s' % (
                    r['key'], claims.fmt_value(r['paper']), claims.fmt_value(r['ours']),
                    '' if r['agrees'] is None else ('agrees' if r['agrees'] else 'differs')))
        for f in files:
            print('wrote %s' % f)
    return exit_codes.OK


def cmd_python(args):
    sys.argv = [args.script] + args.args
    if args.script == '-m':
        if not args.args:
            raise SystemExit('cpgwalk python -m MODULE [ARGS]')
        sys.argv = args.args
        runpy.run_module(args.args[0], run_name='__main__', alter_sys=True)
    else:
        runpy.run_path(args.script, run_name='__main__')
    return exit_codes.OK


def _add_passive(sub):
    p = sub.add_parser('passive', help='find the stable passive gait')
    p.add_argument('--slope', type=_finite_float('--slope'), default=2.6e-3,
                   help='ground slope alpha [rad], positive downhill (default 2.6e-3)')
    p.add_argument('--hip-stiffness', type=_finite_float('--hip-stiffness'), default=0.0,
                   help='hip spring K_h [N m/rad] (default 0)')
    p.add_argument('--strides', type=int, default=150,
                   help='most strides simulated for the transient (default 150)')
    p.add_argument('--plot', metavar='FILE.png', help='write a PNG of the gait')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--transient', action='store_true',
                   help='with --json: include the per-stride transient list')
    p.set_defaults(func=cmd_passive)


def _add_demo(sub):
    p = sub.add_parser('demo', help='the main job: walk, print strides, write a PNG')
    p.add_argument('--slope', type=_finite_float('--slope'), default=2.6e-3)
    p.add_argument('--hip-stiffness', type=_finite_float('--hip-stiffness'), default=10.0)
    p.add_argument('--strides', type=int, default=30)
    p.add_argument('--plot', default='passive_gait.png', metavar='FILE.png')
    p.set_defaults(func=cmd_demo)


def _add_cpg_frequency(sub):
    p = sub.add_parser('cpg-frequency', help="the uncoupled CPG's endogenous frequency")
    p.add_argument('--u0', type=_finite_float('--u0'), default=1.0,
                   help='tonic input u0 (the frequency does not depend on it)')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=cmd_cpg_frequency)


def _add_closed_loop(sub):
    p = sub.add_parser('closed-loop', help='the walker driven by two CPGs, offline')
    p.add_argument('--hip-stiffness', type=_finite_float('--hip-stiffness'), default=10.0,
                   help='hip spring K_h [N m/rad] (default 10)')
    p.add_argument('--slope', type=_finite_float('--slope'), default=0.0,
                   help='ground slope [rad] once the loop is closed (default 0: level)')
    p.add_argument('--g-p', type=_finite_float('--g-p'), default=19.0,
                   help='afferent gain g_p [1/rad] (default 19); g_d, g_i follow it')
    p.add_argument('--u0', type=_finite_float('--u0'), default=1.0,
                   help='tonic supra-spinal input u0 (default 1)')
    p.add_argument('--k-ee', type=_finite_float('--k-ee'), default=_CPG.k_ee,
                   help='efferent gain k_eE [N m] (default 0.04; k_eF = 0.1 k_eE)')
    p.add_argument('--tau-c', type=_finite_float('--tau-c'), default=_CPG.tau_c,
                   help='feedback delay tau_c [s] (default %g)' % _CPG.tau_c)
    p.add_argument('--g-d', type=_finite_float('--g-d'), default=None,
                   help='velocity gain g_d [s/rad] (default: 0.08 g_p)')
    p.add_argument('--g-i', type=_finite_float('--g-i'), default=None,
                   help='integral gain g_i [1/(rad s)] (default: 2 pi 0.62 g_p)')
    p.add_argument('--g-d-follows-delay', action='store_true',
                   help='g_d = 0.08 g_p tau_c / 0.05 (Sect. 3.2.3)')
    p.add_argument('--coupling', choices=('sampled', 'continuous'), default='sampled')
    p.add_argument('--control-period', type=_finite_float('--control-period'), default=1e-3,
                   help='control period h [s] of the sampled coupling (default 1e-3)')
    p.add_argument('--duration', type=_finite_float('--duration'), default=30.0,
                   help='closed-loop time after the warm start [s] (default 30)')
    p.add_argument('--warmup', type=_finite_float('--warmup'), default=20.0,
                   help='open-loop warm start on the passive slope [s] (default 20; 0: none)')
    p.add_argument('--until-converged', type=_finite_float('--until-converged'),
                   default=None, metavar='RTOL',
                   help='stop early once successive strides agree to RTOL (relative)')
    p.add_argument('--rtol', type=_finite_float('--rtol'), default=1e-8,
                   help='integrator tolerance (default 1e-8)')
    p.add_argument('--plot', metavar='FILE.png',
                   help='theta, omega, M of the right leg over the last stride, and the '
                        'metrics per stride')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=cmd_closed_loop)


def _add_run(sub):
    p = sub.add_parser('run', help='run the node graph (four processes) and print metrics')
    p.add_argument('--params', metavar='FILE',
                   help='ROS 2 parameter file for all nodes (default '
                        'config/paper_default.yaml)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep')
    p.add_argument('--duration', type=_finite_float('--duration'), default=30.0,
                   help='closed-loop sim seconds after the warm start (default 30)')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='override one parameter of one node (repeatable)')
    p.add_argument('--discovery', choices=('localhost', 'subnet'), default='localhost',
                   help='ROS discovery range of the graph (default localhost)')
    p.add_argument('--connect-timeout', type=_finite_float('--connect-timeout'),
                   default=60.0, help='seconds to wait for all nodes (default 60)')
    p.add_argument('--log-dir', help='where the nodes write their logs (default '
                                     'log/cpgwalk-run-<time>-<pid>)')
    p.add_argument('--record', metavar='DIR',
                   help='record every topic into the rosbag2 bag DIR (a new folder)')
    p.add_argument('--json', action='store_true', help='print one JSON summary object')
    p.set_defaults(func=cmd_run)


def _add_param(sub):
    p = sub.add_parser('param', help="get/set/list a running node's parameters")
    p.add_argument('action', choices=('get', 'set', 'list'))
    p.add_argument('node', help='node name, e.g. cpg_left or /walker_sim')
    p.add_argument('name', nargs='?')
    p.add_argument('value', nargs='?', help='YAML value (3 int, 3.0 double, true bool)')
    p.add_argument('--timeout', type=_finite_float('--timeout'), default=10.0)
    p.set_defaults(func=cmd_param)


def _add_record(sub):
    p = sub.add_parser('record', help='record the running graph into a rosbag2 bag')
    p.add_argument('directory', help='the bag directory to create')
    p.add_argument('--topics', nargs='+', help='topics to record (default: every topic)')
    p.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    p.set_defaults(func=cmd_record)


def _add_bag(sub):
    p = sub.add_parser('bag', help='inspect a recorded bag (info, export, plot, metrics)')
    bsub = p.add_subparsers(dest='bag_command', required=True)
    q = bsub.add_parser('info', help='duration, start, end; per topic type, count, rate, '
                                     'size')
    q.add_argument('path', help='bag directory, or an .mcap file')
    q.add_argument('--json', action='store_true')
    q = bsub.add_parser('export', help="one topic's decoded messages as CSV")
    q.add_argument('path')
    q.add_argument('--topic', required=True)
    q.add_argument('--csv', metavar='FILE', help='output file (default: stdout)')
    q = bsub.add_parser('plot', help='leg angles, velocities, moments; stride metrics; '
                                     'latencies')
    q.add_argument('path')
    q.add_argument('--out', default='bag.png', metavar='FILE.png')
    q = bsub.add_parser('metrics', help='recompute the stride metrics and compare with '
                                        '/gait/metrics')
    q.add_argument('path')
    q.add_argument('--json', action='store_true')
    q.add_argument('--total-mass', type=_finite_float('--total-mass'),
                   default=DEFAULT_TOTAL_MASS,
                   help='2 m_f + m_h [kg] for E_m (default %g, the WalkerParams default)'
                   % DEFAULT_TOTAL_MASS)
    p.set_defaults(func=cmd_bag)


def _add_bench(sub):
    p = sub.add_parser('bench', help='integrator speed and accuracy against scipy Radau')
    p.add_argument('--quick', action='store_true', help='short runs (for tests)')
    p.add_argument('--no-graph', action='store_true', help='skip the node-graph part')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=cmd_bench)


def _scheduler(text):
    if text in ('local', 'inline') or '://' in text or ':' in text:
        return text
    raise argparse.ArgumentTypeError("--scheduler must be 'local', 'inline' or a scheduler "
                                     "address such as tcp://HOST:8786, got %r" % text)


def _add_figures(sub):
    p = sub.add_parser('figures', help="the paper's figures and the claims table, on Dask")
    p.add_argument('--only', metavar='3,4,5', help='comma-separated figures (default: all '
                                                   'registered)')
    p.add_argument('--claim', action='append', metavar='KEY',
                   help='compute and print one claim alone (repeatable); with --only, '
                        'besides the figures')
    p.add_argument('--out', default='figures', metavar='DIR',
                   help='output folder for figN.png, figN.csv, claims.md, claims.json '
                        '(default ./figures)')
    p.add_argument('--cache', metavar='DIR', help='point cache (default DIR/cache)')
    p.add_argument('--quick', action='store_true', help='coarse grids (CI): about a minute')
    p.add_argument('--scheduler', type=_scheduler, default='local',
                   help="'local' (a LocalCluster, default), 'inline' (no Dask) or a "
                        "scheduler address tcp://HOST:8786")
    p.add_argument('--workers', type=int, default=None,
                   help='LocalCluster worker processes, one thread each (default: cores)')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object: claims, files written, timing')
    p.set_defaults(func=cmd_figures)


def _add_python(sub):
    p = sub.add_parser('python', help='run a script with the workspace environment')
    p.add_argument('script')
    p.add_argument('args', nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_python)


def build_parser():
    ap = argparse.ArgumentParser(prog='cpgwalk', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    for add in (_add_passive, _add_demo, _add_cpg_frequency, _add_closed_loop, _add_run,
                _add_param, _add_record, _add_bag, _add_bench, _add_figures, _add_python):
        add(sub)
    return ap


def main(argv=None):
    args = build_parser().parse_args(argv)
    if getattr(args, 'strides', 1) is not None and getattr(args, 'strides', 1) < 1:
        _usage_error('--strides must be at least 1, got %d' % args.strides)
    return args.func(args)

