"""`cpgwalk`: one entry point for the offline analyses, the node graph and its bags.

Run through ``scripts/cpgwalk SUBCOMMAND ...`` which sets up the workspace environment.
Subcommands:

* ``passive``: find the stable passive gait for a slope and hip stiffness.
* ``passive-walk`` (old name ``demo``, still accepted): walk passively offline, print
  each stride, write a plot. (``scripts/demo`` is something else: the node graph.)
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
import os
import re
import runpy
import sys
import tempfile
import time

import numpy as np

from cpg_controller.core.cpg_params import CpgParams
from cpg_controller.ros import exit_codes
from walker_sim.core.walker_params import WalkerParams
from walker_sim.json_util import json_default as _json_default
from walker_sim.json_util import json_safe as _json_safe

_CPG = CpgParams()                                  # Appendix C defaults
DEFAULT_TOTAL_MASS = WalkerParams().total_mass      # 2 m_f + m_h [kg]


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line on stderr and exit BAD_ARGUMENTS (2).

    argparse prints the usage before the message; the README promises one line naming the
    option and what is allowed, so the usage is left to ``--help``. Messages of this
    module's validators name their option already ("--rtol = 0 is out of range; ..."),
    so argparse's "argument --rtol: " prefix is dropped there."""

    def error(self, message):
        m = re.match(r'argument (\S+): (.*)$', message, re.S)
        if m and any(m.group(2).startswith(opt) for opt in m.group(1).split('/')):
            message = m.group(2)
        else:
            message += ' (see %s --help)' % self.prog
        print('%s: error: %s' % (self.prog, message.replace('\n', ' ')), file=sys.stderr)
        raise SystemExit(exit_codes.BAD_ARGUMENTS)


def _float_in(name, allowed='a finite number', ok=None):
    """argparse type: a finite float for which ok(v) holds; the message says what is
    allowed, e.g. _float_in('--rtol', '0 < rtol < 1e-2', lambda v: 0 < v < 1e-2)."""
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError('%s = %r is not a number; allowed: %s'
                                             % (name, text, allowed))
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError('%s = %s is not finite; allowed: %s'
                                             % (name, text, allowed))
        if ok is not None and not ok(v):
            raise argparse.ArgumentTypeError('%s = %s is out of range; allowed: %s'
                                             % (name, text, allowed))
        return v
    return conv


def _finite_float(name):
    return _float_in(name)


def _positive(name, unit=''):
    return _float_in(name, '%s > 0%s' % (name.lstrip('-').replace('-', '_'), unit),
                     lambda v: v > 0.0)


def _int_at_least(name, low):
    def conv(text):
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError('%s = %r is not an integer; allowed: an integer '
                                             '>= %d' % (name, text, low))
        if n < low:
            raise argparse.ArgumentTypeError('%s = %d is out of range; allowed: an integer '
                                             '>= %d' % (name, n, low))
        return n
    return conv


def _writable_file(name, plot=False):
    """argparse type: an output file this process can create or overwrite, checked when
    the arguments are parsed, i.e. before anything is computed. With ``plot`` the
    extension must name a format matplotlib writes. Returns the name as given."""
    def conv(text):
        path = os.path.abspath(os.path.expanduser(text))
        if os.path.isdir(path):
            raise argparse.ArgumentTypeError('%s = %r is a folder; allowed: a file name'
                                             % (name, text))
        if plot:
            from walker_sim.analysis.plots import writable_formats
            formats = writable_formats()
            ext = os.path.splitext(path)[1].lstrip('.').lower()
            allowed = 'a file name ending in %s' % ', '.join('.' + f for f in formats)
            if not ext:
                raise argparse.ArgumentTypeError(
                    '%s = %r has no extension to name the plot format; allowed: %s'
                    % (name, text, allowed))
            if ext not in formats:
                raise argparse.ArgumentTypeError(
                    '%s = %r: matplotlib cannot write .%s files; allowed: %s'
                    % (name, text, ext, allowed))
        folder = os.path.dirname(path)
        if not os.path.isdir(folder):
            raise argparse.ArgumentTypeError(
                '%s = %r: the folder %s %s; allowed: a file in an existing, writable folder'
                % (name, text, folder, 'is not a folder' if os.path.exists(folder)
                   else 'does not exist'))
        try:        # a real write: os.access says yes to root on a read-only mount
            fd, probe = tempfile.mkstemp(dir=folder, prefix='.cpgwalk-write-test-')
            os.close(fd)
            os.unlink(probe)
        except OSError as e:
            raise argparse.ArgumentTypeError(
                '%s = %r: cannot create a file in the folder %s (%s); allowed: a file in a '
                'writable folder' % (name, text, folder, e.strerror or e))
        if os.path.exists(path) and not os.access(path, os.W_OK):
            raise argparse.ArgumentTypeError('%s = %r exists and is not writable'
                                             % (name, text))
        return text
    return conv


def _write_plot(option, path, draw):
    """draw(path) once the results are printed; a failure is one line on stderr and exit
    BAD_ARGUMENTS (the results stay printed). Returns None on success, else the code."""
    try:
        draw(path)
    except Exception as e:       # matplotlib and the OS raise many kinds; all mean the same
        print('cpgwalk: error: %s %s: the plot could not be written (the results above '
              'stand): %s: %s' % (option, path, type(e).__name__, e), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    return None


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
    plot = args.plot if args.plot and res.samples is not None else None
    if plot:
        d['plot'] = plot        # the file it is written to next
    # the results first: a plot that fails to write must not lose them
    if args.json:
        if not args.transient:
            d.pop('transient')
        print(json.dumps(d, default=_json_default), flush=True)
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
        sys.stdout.flush()
    code = exit_codes.OK if res.walks else exit_codes.NO_GAIT
    if plot:
        from walker_sim.analysis.plots import plot_passive
        g = res.gait
        title = ('passive walker: slope %g rad, K_h %g N m/rad, from the %s\n%s'
                 % (params.slope, params.hip_stiffness, res.initial_state,
                    'periodic gait T = %.6f s, S = %.6f m' % (g.T, g.S) if g is not None
                    else 'no stable gait: %s' % res.reason))
        failed = _write_plot('--plot', plot, lambda path: plot_passive(
            path, res.sample_times, res.samples, res.strides, title,
            last_seconds=max(6.0, 3 * (g.T if g else 2.0))))
        if failed:
            return failed
        if not args.json:
            print('plot written to %s' % plot)
    return code


def cmd_passive_walk(args):
    """Walk passively for a number of strides, printing each, then write the gait plot."""
    from walker_sim.loop import passive_gait, stride_map
    from walker_sim.analysis.plots import plot_passive
    if args.command == 'demo':
        print('cpgwalk: note: `cpgwalk demo` is now `cpgwalk passive-walk` (scripts/demo '
              'runs the node graph)', file=sys.stderr, flush=True)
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
        failed = _write_plot('--plot', args.plot, lambda path: plot_passive(
            path, times, wr.samples, wr.strides, title, last_seconds=6.0))
        if failed:
            return failed
        print('gait plot written to %s' % args.plot)
    return code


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


def _loop_params(walker, cpg):
    """The parameters of a closed-loop run, as closed-loop --json reports them."""
    return {'hip_stiffness': walker.hip_stiffness, 'slope': walker.slope, 'g_p': cpg.g_p,
            'g_d': cpg.g_d_effective, 'g_i': cpg.g_i_effective, 'u0': cpg.u0,
            'k_ee': cpg.k_ee, 'tau_c': cpg.tau_c}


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
                            warmup=args.warmup,
                            rtol=args.rtol if args.rtol is not None else 1e-8)
        from cpg_controller.core.cpg_core import delay_samples
        if cfg.coupling == 'sampled' and not args.fixed_point:
            delay_samples(cpg.tau_c, cfg.control_period)
    except ValueError as e:
        _usage_error(e)
    if args.fixed_point:
        return _closed_loop_fixed_point(args, cfg)
    for flag, given in (('--history-spacing', args.history_spacing is not None),
                        ('--newton-tol', args.newton_tol is not None)):
        if given:
            _usage_error('%s needs --fixed-point' % flag)
    t0 = time.perf_counter()
    y0, desc = cl.initial_walker_state(cfg)
    if not args.json:
        print('closed loop (%s coupling, h = %g s): slope %g rad, K_h %g N m/rad, g_p %g, '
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
         'params': _loop_params(walker, cpg),
         'f_pendulum': walker.pendulum_frequency()}
    for key in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m'):
        d[key] = getattr(last, key) if last is not None else None
    d['strides'] = [st.as_dict() for st in res.strides]
    if args.plot:
        d['plot'] = args.plot   # the file it is written to next
    # the results first: a plot that fails to write must not lose them
    if args.json:
        print(json.dumps(_json_safe(d), default=_json_default), flush=True)
    else:
        if not res.walks:
            print('the walker stopped: %s' % res.reason)
        if last is not None:
            print('last stride (%s): T = %.5f s (f = %.4f 1/s), S = %.5f m, v = %.5f m/s, '
                  'W = %.4e J, E_exp = %.4e J, eta = %.3f %%, E_m = %.5f J/(kg m)'
                  % ('converged' if res.converged else 'not converged', last.T, last.f,
                     last.S, last.v, last.W, last.E_exp, last.eta, last.E_m))
        print('%.1f s simulated in %.2f s wall' % (res.t_end, wall), flush=True)
    code = exit_codes.OK if res.walks else exit_codes.NO_GAIT
    if args.plot:
        from walker_sim.analysis.plots import plot_closed_loop
        title = ('CPG walker, closed loop: %s coupling, h = %g s, rtol %g, %g s warm start\n'
                 'K_h %g N m/rad, slope %g rad, g_p %g, g_d %.4g, g_i %.4g, u0 %g, '
                 'k_eE %g N m, tau_c %g s'
                 % (cfg.coupling, cfg.control_period, cfg.rtol, cfg.warmup,
                    walker.hip_stiffness, walker.slope, cpg.g_p, cpg.g_d_effective,
                    cpg.g_i_effective, cpg.u0, cpg.k_ee, cpg.tau_c))
        failed = _write_plot('--plot', args.plot,
                             lambda path: plot_closed_loop(path, res, title))
        if failed:
            return failed
        if not args.json:
            print('plot written to %s' % args.plot)
    return code


def _closed_loop_fixed_point(args, cfg):
    """closed-loop --fixed-point: the gait as a fixed point of the continuous coupling's
    stride map (Newton) with its Floquet multipliers, instead of a long transient."""
    from walker_sim.loop import coupled_fixed_point as fp
    if args.plot:
        _usage_error('--plot is not available with --fixed-point (run closed-loop without '
                     'it for the plot)')
    rtol = fp.MAP_RTOL if args.rtol is None else args.rtol
    newton = {} if args.newton_tol is None else {'tol': args.newton_tol}
    start_tol = 1e-2 if args.until_converged is None else args.until_converged
    walker, cpg = cfg.walker, cfg.cpg_right
    t0 = time.perf_counter()
    try:
        smap = fp.CoupledStrideMap(cfg, args.history_spacing, rtol)   # checks the layout
    except ValueError as e:
        _usage_error(e)
    lay = smap.layout
    if not args.json:
        print('closed-loop fixed point (continuous coupling; delay line of %d samples at '
              'h = %.4g s, %s; rtol %g): slope %g rad, K_h %g N m/rad, g_p %g, u0 %g, '
              'tau_c %g s; Newton from a warm start of %g s and a continuous transient to '
              '%g' % (lay.n_delay, lay.spacing, smap.interpolation, rtol, walker.slope,
                      walker.hip_stiffness, cpg.g_p, cpg.u0, cpg.tau_c, cfg.warmup,
                      start_tol), flush=True)
    res, reason, seconds = None, '', 0.0
    try:
        res = fp.closed_loop_fixed_point(cfg, spacing=args.history_spacing, rtol=rtol,
                                         until_converged=start_tol,
                                         max_duration=args.duration, **newton)
    except fp.GaitError as e:
        reason = 'no fixed point: %s' % e
        seconds = getattr(e, 'seconds_simulated', 0.0)
    wall = time.perf_counter() - t0
    walks = res is not None and res.stable
    if res is not None and not res.stable:
        reason = 'the fixed point is unstable (largest |mu| = %.4f)' % res.abs_multipliers[0]
    if args.json:
        print(json.dumps(_json_safe(_fixed_point_json(cfg, res, walks, reason, seconds,
                                                      wall)), default=_json_default))
    else:
        _print_fixed_point(res, wall)
        if not walks:
            print('no gait: %s' % reason)
            if res is None:
                print('%.1f s simulated in %.2f s wall' % (seconds, wall))
    return exit_codes.OK if walks else exit_codes.NO_GAIT


def _fixed_point_json(cfg, res, walks, reason, seconds, wall):
    """closed-loop's keys for a fixed point (its one stride), and the fixed point's own."""
    d = {'walks': walks, 'reason': reason,
         'kind': 'walking' if walks else ('unstable' if res is not None else 'no_gait'),
         'converged': res is not None, 'coupling': 'continuous', 'fixed_point_method':
         'newton', 'warmup': cfg.warmup, 'wall_seconds': wall,
         'params': _loop_params(cfg.walker, cfg.cpg_right),
         'f_pendulum': cfg.walker.pendulum_frequency()}
    for key in ('T', 'S', 'v', 'f', 'W', 'E_exp', 'eta', 'E_m'):
        d[key] = getattr(res.stride, key) if res is not None else None
    d['strides'] = [res.stride.as_dict()] if res is not None else []
    if res is not None:
        d.update(res.summary())
    else:
        d.update(multipliers=None, stable=False, seconds_simulated=seconds)
    return d


def _print_fixed_point(res, wall):
    if res is None:
        return
    st = res.stride
    print('fixed point: T = %.6f s (f = %.4f 1/s), S = %.6f m, v = %.6f m/s, W = %.4e J, '
          'E_exp = %.4e J, eta = %.4f %%, E_m = %.5f J/(kg m)'
          % (st.T, st.f, st.S, st.v, st.W, st.E_exp, st.eta, st.E_m))
    mu = res.abs_multipliers
    print('Floquet multipliers |mu| (largest first, %d of %d): %s'
          % (min(8, len(mu)), len(mu), ' '.join('%.4f' % m for m in mu[:8])))
    print('%s: largest |mu| = %.4f; residual %.1e after %d Newton iterations, %d '
          'Jacobians' % ('stable' if res.stable else 'unstable', mu[0], res.residual,
                         res.newton_iterations, res.jacobians))
    print('%.1f s simulated (%.1f s of them the start transient) in %.2f s wall'
          % (res.seconds_simulated, res.seconds_start, wall))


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
    if args.sim_time:
        argv += ['-p', 'use_sim_time:=true']
    print('recording %s on ROS domain %s into %s (Ctrl-C to stop)' % (
        ', '.join(args.topics) if args.topics else 'every topic',
        os.environ.get('ROS_DOMAIN_ID', '0'), target), file=sys.stderr, flush=True)
    os.execv(path, argv)


def cmd_bag(args):
    """Exit codes: 0 done; 1 the bag holds no gait to report (no stride); 2 a bad bag, a
    bag without what the command needs, or an output that could not be written."""
    from walker_sim.bag import tools
    from walker_sim.bag.writer import BagError
    try:
        if args.bag_command == 'info':
            return tools.info(args.path, args.json, args.scan)
        if args.bag_command == 'export':
            return tools.export(args.path, args.topic, args.out or args.csv, args.format,
                                args.per_message)
        if args.bag_command == 'plot':
            return tools.plot(args.path, args.out, args.stride)
        return tools.metrics(args.path, args.json, args.total_mass, args.per_message)
    except tools.NoStride as e:
        print('cpgwalk: %s' % e, file=sys.stderr)
        return exit_codes.NO_GAIT
    except (BagError, OSError) as e:
        print('cpgwalk: error: %s' % e, file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS


def cmd_bench(args):
    if args.target == 'realtime':
        from walker_sim.analysis import bench_realtime
        return bench_realtime.main(args)
    if args.lockstep:
        from walker_sim.analysis import bench_lockstep
        return bench_lockstep.main(args)
    if args.passive:
        from walker_sim.analysis import bench_passive
        return bench_passive.main(args)
    if getattr(args, 'figures', False):
        from walker_sim.analysis import bench_figures
        return bench_figures.main(args)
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
        needs = claims.claims_needs(claim_keys, quick=args.quick)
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
    sweep.cached_only = bool(getattr(args, 'cached_only', False))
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
    p.add_argument('--strides', type=_int_at_least('--strides', 1), default=150,
                   help='most strides simulated for the transient (default 150)')
    p.add_argument('--plot', metavar='FILE.png', type=_writable_file('--plot', plot=True),
                   help='write a plot of the gait (format from the extension: png, pdf, '
                        'svg, ...; checked before the run)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--transient', action='store_true',
                   help='with --json: include the per-stride transient list')
    p.set_defaults(func=cmd_passive)


def _add_passive_walk(sub):
    p = sub.add_parser('passive-walk', aliases=['demo'],
                       help='walk passively (offline): print each stride, write a plot '
                            '(`demo` is the old name)')
    p.add_argument('--slope', type=_finite_float('--slope'), default=2.6e-3,
                   help='ground slope alpha [rad] (default 2.6e-3)')
    p.add_argument('--hip-stiffness', type=_finite_float('--hip-stiffness'), default=10.0,
                   help='hip spring K_h [N m/rad] (default 10)')
    p.add_argument('--strides', type=_int_at_least('--strides', 1), default=30,
                   help='strides to walk (default 30)')
    p.add_argument('--plot', default='passive_gait.png', metavar='FILE.png',
                   type=_writable_file('--plot', plot=True),
                   help='the plot to write (default passive_gait.png; format from the '
                        'extension: png, pdf, svg, ...)')
    p.set_defaults(func=cmd_passive_walk)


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
    p.add_argument('--control-period', type=_positive('--control-period', ' s'),
                   default=1e-3, metavar='H',
                   help='control period h [s] of the sampled coupling, > 0, with tau_c a '
                        'whole number of periods (default 1e-3)')
    p.add_argument('--duration', type=_positive('--duration', ' s'), default=30.0,
                   help='closed-loop time after the warm start [s], > 0 (default 30)')
    p.add_argument('--warmup', type=_float_in('--warmup', 'warmup >= 0 s',
                                              lambda v: v >= 0.0), default=20.0,
                   help='open-loop warm start on the passive slope [s], >= 0, a whole '
                        'number of control periods (default 20; 0: cold start)')
    p.add_argument('--until-converged', default=None, metavar='RTOL',
                   type=_float_in('--until-converged', '0 < RTOL < 1',
                                  lambda v: 0.0 < v < 1.0),
                   help='0 < RTOL < 1: stop as soon as T, S and E_exp are each estimated '
                        'to be within RTOL (relative) of the value they converge to, by '
                        'extrapolating the geometric decay of their net change over the '
                        'last two windows of 10 strides (so after 21 strides at the '
                        'earliest; not "two strides agree"). Default: run the whole '
                        '--duration; `converged` then uses RTOL = 1e-4')
    p.add_argument('--rtol', type=_float_in('--rtol', '0 < rtol < 1e-2',
                                            lambda v: 0.0 < v < 1e-2), default=None,
                   help='integrator tolerance, 0 < rtol < 1e-2 (default 1e-8; 1e-10 with '
                        '--fixed-point)')
    p.add_argument('--plot', metavar='FILE.png', type=_writable_file('--plot', plot=True),
                   help='theta, omega, M of both legs over the last stride (Fig. 6) and '
                        'S, v, T, eta, E_m per stride (format from the extension: png, '
                        'pdf, svg, ...; checked before the run)')
    p.add_argument('--fixed-point', action='store_true',
                   help='the gait as a fixed point of the stride map of the continuous '
                        'coupling (Newton, Floquet multipliers) instead of a transient; '
                        '--until-converged is then the start transient\'s tolerance '
                        '(default 1e-2) and --duration its longest closed-loop time')
    p.add_argument('--history-spacing', type=_positive('--history-spacing', ' s'),
                   default=None, metavar='H',
                   help='with --fixed-point: spacing of the delay-line samples [s] '
                        '(default tau_c / ceil(tau_c / 5 ms); tau_c must be a whole number '
                        'of it)')
    p.add_argument('--newton-tol', type=_positive('--newton-tol', ''), default=None,
                   help='with --fixed-point: residual tolerance of Newton (default 1e-8)')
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
    p.add_argument('--foxglove', nargs='?', const=8765, default=None, metavar='PORT',
                   type=_port,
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
    p.add_argument('--json', action='store_true', help='print one JSON summary object')
    from walker_sim.cli import deploy
    deploy.add_arguments(p)         # --rt-priority, --lock-memory, --cpu-affinity, ...
    p.set_defaults(func=cmd_run)


def _port(text):
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError('--foxglove = %r; allowed: a TCP port from 1 to '
                                         '65535' % text)
    return port


def _add_param(sub):
    p = sub.add_parser('param', help="get/set/list/describe/dump running nodes' parameters")
    p.add_argument('action', choices=('get', 'set', 'list', 'describe', 'dump'))
    p.add_argument('node', help='node name, e.g. cpg_left or /walker_sim; several joined '
                               'by commas (set: applied at one control period on all; '
                               'dump: one file); graph: walker_sim,cpg_left,cpg_right,'
                               'monitor')
    p.add_argument('name', nargs='?')
    p.add_argument('value', nargs='?', help='value as rcl reads it: 3 integer, 3.0, 1e-1, '
                                            'inf, nan double, true bool, else a string')
    p.add_argument('--timeout', type=_finite_float('--timeout'), default=10.0)
    p.set_defaults(func=cmd_param)


def _add_record(sub):
    p = sub.add_parser('record', help='record the running graph into a rosbag2 bag')
    p.add_argument('directory', help='the bag directory to create')
    p.add_argument('--topics', nargs='+', help='topics to record (default: every topic)')
    p.add_argument('--sim-time', action='store_true',
                   help='log times in sim time (from /clock) instead of the system clock')
    p.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    p.set_defaults(func=cmd_record)


def _add_bag(sub):
    p = sub.add_parser('bag', help='inspect a recorded bag (info, export, plot, metrics)')
    bsub = p.add_subparsers(dest='bag_command', required=True)
    q = bsub.add_parser('info', help='duration, start, end; per topic type, count, rate, '
                                     'size')
    q.add_argument('path', help='bag directory, or an .mcap file')
    q.add_argument('--json', action='store_true')
    q.add_argument('--scan', action='store_true',
                   help='read every record instead of the MCAP summary (also gives the '
                        'size per topic; what is done anyway when a file has no summary)')
    q = bsub.add_parser('export', help="one topic's decoded messages as CSV or Parquet")
    q.add_argument('path')
    q.add_argument('--topic', required=True)
    q.add_argument('--format', choices=('csv', 'parquet'), default='csv',
                   help='csv (default) or parquet (needs --out)')
    q.add_argument('--out', metavar='FILE', type=_writable_file('--out'),
                   help='output file (default for csv: stdout)')
    q.add_argument('--csv', metavar='FILE', type=_writable_file('--csv'),
                   help='the same as --format csv --out FILE')
    q.add_argument('--per-message', action='store_true',
                   help='decode message by message (the older, slower path; same table)')
    q = bsub.add_parser('plot', help='one stride as in Fig. 6 (theta, omega, M of each '
                                     'leg); S, v, T, eta, E_m and latencies per stride')
    q.add_argument('path')
    q.add_argument('--out', default='bag.png', metavar='FILE.png',
                   type=_writable_file('--out', plot=True),
                   help='the plot to write (default bag.png; format from the extension: '
                        'png, pdf, svg, ...)')
    q.add_argument('--stride', type=_int_at_least('--stride', 0), default=None,
                   metavar='N',
                   help='the stride to draw, by its index as `bag metrics` prints it '
                        '(default: the last complete one)')
    q = bsub.add_parser('metrics', help='recompute the stride metrics and compare with '
                                        '/gait/metrics')
    q.add_argument('path')
    q.add_argument('--json', action='store_true')
    q.add_argument('--total-mass', type=_positive('--total-mass', ' kg'),
                   default=DEFAULT_TOTAL_MASS,
                   help='2 m_f + m_h [kg] for E_m (default %g, the WalkerParams default)'
                   % DEFAULT_TOTAL_MASS)
    q.add_argument('--per-message', action='store_true',
                   help='decode message by message (the older, slower path; same numbers)')
    p.set_defaults(func=cmd_bag)


def _add_bench(sub):
    p = sub.add_parser('bench', help='integrator speed and accuracy against scipy Radau; '
                                     '`bench realtime`: the graph\'s realtime timing beside '
                                     'the host\'s wake-up latency')
    p.add_argument('target', nargs='?', choices=('integrator', 'realtime'),
                   default='integrator', help='what to measure (default integrator)')
    from walker_sim.analysis import bench_realtime_cli
    bench_realtime_cli.add_arguments(p)
    p.add_argument('--quick', action='store_true', help='short runs (for tests)')
    p.add_argument('--no-graph', action='store_true', help='skip the node-graph part')
    p.add_argument('--bag', metavar='DIR',
                   help='only the bag-reading part, on this bag: bag info, metrics and '
                        'export by the older path and by the current one, with ratios')
    p.add_argument('--lockstep', action='store_true',
                   help='only the lockstep graph: separate processes before/after, composed, '
                        'and the offline loop (analysis/bench_lockstep.py)')
    p.add_argument('--passive', action='store_true',
                   help='only passive walking at K_h = 10, integrator settings before and '
                        'after (analysis/bench_passive.py)')
    p.add_argument('--repeat', type=_int_at_least('--repeat', 1), default=1,
                   help='with --lockstep: rounds of runs, the best of each kept (default 1)')
    p.add_argument('--realtime-check', action='store_true',
                   help='with --lockstep: a short realtime run before and after')
    p.add_argument('--figures', action='store_true', help='the figures part alone: a fixed '
                   'point against its transient, the figure set on 1 and 2 workers')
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
    p.add_argument('--cached-only', action='store_true',
                   help='compute nothing: draw from the points in the cache (the rest are '
                        'failures saying so), e.g. while a long run is stopped')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object: claims, files written, timing')
    p.set_defaults(func=cmd_figures)


def _add_python(sub):
    p = sub.add_parser('python', help='run a script with the workspace environment')
    p.add_argument('script')
    p.add_argument('args', nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_python)


def build_parser():
    ap = _Parser(prog='cpgwalk', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    for add in (_add_passive, _add_passive_walk, _add_cpg_frequency, _add_closed_loop,
                _add_run, _add_param, _add_record, _add_bag, _add_bench, _add_figures,
                _add_python):
        add(sub)
    return ap


def _value_is_positional(argv):
    """`cpgwalk param set NODE NAME -inf`: a VALUE that starts with '-' is a value, not an
    option (argparse would take it for one): put '--' before it."""
    if len(argv) >= 5 and argv[0] == 'param' and argv[1] == 'set' \
            and argv[4].startswith('-') and argv[4] not in ('-h', '--help', '--timeout'):
        return argv[:4] + ['--'] + argv[4:]
    return argv


def main(argv=None):
    argv = _value_is_positional(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(argv)
    return args.func(args)

