"""The closed loop's fixed points, measured: every number the README's section "Fixed
points of the closed loop" gives.

Run with ``scripts/cpgwalk python scripts/fixed_point_checks.py [SECTION ...]`` (all
sections: about 3 to 5 minutes on two shared cores). Sections:

* ``default``: the fixed point of the paper's default (level ground, K_h = 10, g_p = 19),
  at the default history spacing and at h = 1 ms (N = tau_c / h with the control period);
* ``transient``: the continuous-coupling transient it replaces: how many seconds until its
  strides are within 1e-5 of the fixed point, and where ``until_converged`` stops it;
* ``spacing``: the fixed point of the samples interpolated alone (``exact_history=False``)
  as the history spacing is halved, linear and cubic history;
* ``delay``: long delays (g_d following tau_c), where the delay line holds a heel strike:
  the fixed point of the samples alone and the one on its own exact history against the
  limit of the continuous coupling started on it;
* ``sampled``: the sampled coupling's converged transient (what the node graph computes)
  against the fixed point, at h = 1 ms and 0.5 ms, and its strides' dependence on the
  sampling phase t* mod h (the torus: no exact fixed point);
* ``noise``: how smooth the map is at each integrator tolerance, and what that does to the
  forward-difference multipliers;
* ``slow``: Sect. 3.3's slowest gait (K_h = 5, g_p = 20, u0 = 0.12), whose transient takes
  over 1000 s;
* ``fold``: the continuation in K_h at g_p = 19 up to where the gait is lost.
"""

import dataclasses
import sys
import time

import numpy as np

from cpg_controller.core.cpg_params import CpgParams
from walker_sim.core.gait_watchdog import GaitWatchdog
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import coupled_fixed_point as fp
from walker_sim.loop import coupled_jacobian as cj
from walker_sim.loop.coupled_stride_map import CoupledStrideMap

PAPER = cl.LoopConfig()          # level ground, K_h = 10, g_p = 19, u0 = 1, tau_c = 50 ms
KEYS = ('T', 'S', 'eta')


def rel(a, b):
    return abs(a / b - 1.0)


def worst(stride, ref):
    """Largest relative difference in T, S, eta of a stride to a fixed point."""
    return max(rel(getattr(stride, k), getattr(ref, k)) for k in KEYS)


def show(label, r):
    mu = r.abs_multipliers
    print('%s: T = %.9f s, S = %.9f m, v = %.6f m/s, W = %.6e J, E_exp = %.6e J, '
          'eta = %.6f %%, E_m = %.6f J/(kg m)' % (label, r.T, r.S, r.v, r.W, r.E_exp, r.eta,
                                                  r.E_m))
    print('  N = %d samples at h = %.4g s (%s); |mu| largest first: %s; %s; residual %.1e, '
          '%d Newton iterations, %d Jacobians; %.1f s simulated (start %.1f s), %.1f s wall'
          % (r.layout.n_delay, r.layout.spacing, r.interpolation,
             ' '.join('%.4f' % m for m in mu[:6]), 'stable' if r.stable else 'UNSTABLE',
             r.residual, r.newton_iterations, r.jacobians, r.seconds_simulated,
             r.seconds_start, r.wall_seconds), flush=True)


_CACHE = {}


def paper_fixed_point():
    if 'fp' not in _CACHE:
        _CACHE['fp'] = fp.closed_loop_fixed_point(PAPER)
    return _CACHE['fp']


def section_default():
    show('paper default, default spacing', paper_fixed_point())
    show('paper default, h = 1 ms (N = 50)', fp.closed_loop_fixed_point(PAPER, spacing=1e-3))


def section_transient():
    ref = paper_fixed_point()
    cfg = dataclasses.replace(PAPER, coupling='continuous')
    t0 = time.perf_counter()
    res = cl.run(cfg, 600.0, until_converged=1e-6)
    wall = time.perf_counter() - t0
    within = next((s.t_end for s in res.strides if worst(s, ref) < 1e-5), None)
    last = res.last
    print('continuous transient (rtol %g) from the warm start: within 1e-5 of the fixed point '
          'in T, S, eta from t = %s s; until_converged 1e-6 stops it at %.1f s (%.1f s wall) '
          'with T, S, eta off by %.1e, %.1e, %.1e' % (
              cfg.rtol, 'never' if within is None else '%.1f' % within, res.t_end, wall,
              rel(last.T, ref.T), rel(last.S, ref.S), rel(last.eta, ref.eta)))
    print('  the fixed point: %.1f s simulated (%.1f s wall), %.2f of the transient\'s time'
          % (ref.seconds_simulated, ref.wall_seconds, ref.seconds_simulated / res.t_end))
    s = np.array([st.S for st in res.strides])
    d = np.diff(s)
    ratio = d[1:] / d[:-1]
    print('  ratio of successive changes of S over strides 60 to 160: median %.4f (the '
          'largest multiplier: %.4f)' % (np.median(ratio[60:160]), ref.abs_multipliers[0]),
          flush=True)


def section_spacing():
    ref = paper_fixed_point()
    rows = {}
    for interp, hs in (('cubic', (0.025, 0.01, 0.005, 0.0025, 0.00125)),
                       ('linear', (0.01, 0.005, 0.0025, 0.00125, 0.001))):
        rows[interp] = [(h, fp.closed_loop_fixed_point(PAPER, start=ref, spacing=h,
                                                       interpolation=interp,
                                                       exact_history=False)) for h in hs]
    lim = rows['cubic'][-1][1]
    print('differences to the cubic history at h = %g s (the limit to 1e-9):'
          % rows['cubic'][-1][0])
    for interp in ('cubic', 'linear'):
        for h, r in rows[interp]:
            print('  %-6s h = %-8g N = %3d  T = %.10f  S = %.10f  eta = %.8f  |dT|/T %.1e  '
                  '|dS|/S %.1e  |deta|/eta %.1e  |mu|max %.5f' % (
                      interp, h, r.layout.n_delay, r.T, r.S, r.eta, rel(r.T, lim.T),
                      rel(r.S, lim.S), rel(r.eta, lim.eta), r.abs_multipliers[0]),
                  flush=True)


def _continuous_limit(r, n=60, k0=10):
    """The S the continuous coupling converges to from the fixed point r (its delay line
    the samples of r.z joined by cubics, then its own history): S_k = S_inf + sum c_i
    mu_i^k along r's three slowest multipliers, fitted to strides k0..n."""
    cfg = r.config
    smap = CoupledStrideMap(cfg, r.layout.spacing)
    smap.load(r.z)
    wd = GaitWatchdog(smap.model.walker.fall_height, cfg.max_stride_time)
    wd.arm(0.0, 0.0)
    t, y, S = 0.0, smap.integ.y.copy(), []
    for k in range(n):
        S.append(smap._stride(k, t, y, wd).metrics.S)
        t, y = smap.integ.t, smap.integ.y.copy()
    k = np.arange(k0, n)
    basis = np.column_stack([np.ones(len(k))] + [m.real ** k for m in r.multipliers[:3]])
    return float(np.linalg.lstsq(basis, np.array(S)[k0:], rcond=None)[0][0])


def section_delay():
    def cfg(tau_c):
        c = CpgParams(g_p=19.0, u0=1.0, tau_c=tau_c, g_d_follows_delay=True)
        return dataclasses.replace(PAPER, cpg_right=c, cpg_left=c)
    base = {}
    for exact in (False, True):
        base[exact] = fp.closed_loop_fixed_point(cfg(0.2), exact_history=exact)
    for tau_c in (0.05, 0.15, 0.2, 0.25, 0.27):
        for exact in (False, True):
            if tau_c <= 0.2:
                r = base[exact] if tau_c == 0.2 else fp.closed_loop_fixed_point(
                    cfg(tau_c), exact_history=exact)
            else:
                (p,) = fp.continue_fixed_points(cfg(0.2), 'tau_c', [tau_c],
                                                start=base[exact], exact_history=exact)
                if not p.ok:
                    print('tau_c %g: no fixed point: %s' % (tau_c, p.reason), flush=True)
                    continue
                r = p.result
            lim = _continuous_limit(r)
            print('tau_c %-5g %-21s S = %.10f m, the continuous coupling\'s limit %.10f m: '
                  '%+.1e; |mu|max %.5f, %d Jacobians, %.1f s simulated' % (
                      tau_c, 'exact history:' if exact else 'samples alone:', r.S, lim,
                      lim / r.S - 1.0, r.abs_multipliers[0], r.jacobians,
                      r.seconds_simulated), flush=True)


def _phase_dependence(strides, h):
    """Amplitude of T's first harmonic in the sampling phase t* mod h, and the rest."""
    ph = np.array([(s.t_end % h) / h for s in strides])
    T = np.array([s.T for s in strides])
    a = np.column_stack([np.ones_like(ph), np.cos(2 * np.pi * ph), np.sin(2 * np.pi * ph)])
    c, *_ = np.linalg.lstsq(a, T, rcond=None)
    rest = T - a @ c
    return float(np.hypot(c[1], c[2]) / c[0]), float(np.std(rest) / c[0])


def section_sampled():
    ref = paper_fixed_point()
    for h in (1e-3, 5e-4):
        cfg = dataclasses.replace(PAPER, control_period=h)
        t0 = time.perf_counter()
        res = cl.run(cfg, 400.0)
        wall = time.perf_counter() - t0
        tail = res.strides[-60:]
        means = {k: np.mean([getattr(s, k) for s in tail]) for k in KEYS}
        spread = {k: np.ptp([getattr(s, k) for s in tail]) / means[k] for k in KEYS}
        amp, rest = _phase_dependence(tail, h)
        print('sampled coupling, h = %g s, 400 s closed loop (%.1f s wall): mean of the last '
              '60 strides against the fixed point: T %.2e, S %.2e, eta %.2e; their spread '
              '(max - min) T %.1e, S %.1e, eta %.1e; T against the phase t* mod h: first '
              'harmonic %.1e, rest %.1e (relative)' % (
                  h, wall, rel(means['T'], ref.T), rel(means['S'], ref.S),
                  rel(means['eta'], ref.eta), spread['T'], spread['S'], spread['eta'], amp,
                  rest), flush=True)


def section_noise():
    ref = paper_fixed_point()
    z = ref.z
    rng = np.random.default_rng(1)
    for rtol in (1e-9, 1e-10, 1e-11, 1e-12):
        smap = CoupledStrideMap(PAPER, rtol=rtol)
        sc = smap.layout.scales(z)
        d = rng.standard_normal(len(z)) * sc
        eps = np.arange(-5, 6) * 1e-8
        t0 = time.perf_counter()
        f = np.array([smap.stride(z + e * d).z_end for e in eps])
        wall = (time.perf_counter() - t0) / len(eps)
        a = np.column_stack([np.ones_like(eps), eps, eps ** 2])
        c, *_ = np.linalg.lstsq(a, f, rcond=None)
        dev = np.max(np.abs(f - a @ c) / sc, axis=0)
        print('rtol %g: map noise (deviation from a smooth curve, block scales) walker '
              '%.1e, CPGs %.1e, delay line %.1e; %.3f s wall per stride' % (
                  rtol, dev[:6].max(), dev[6:16].max(), dev[16:].max(), wall), flush=True)
    smap = CoupledStrideMap(PAPER)
    for rel_step in (1e-6, 1e-5, 1e-4):
        jac = cj.map_jacobian(smap, z, smap.stride(z), smap.layout.scales(z), rel_step)
        mu = np.sort(np.abs(np.linalg.eigvals(jac)))[::-1]
        print('forward differences, step %g block scales: |mu| %s' % (
            rel_step, ' '.join('%.5f' % m for m in mu[:4])), flush=True)


def section_slow():
    c = CpgParams(g_p=20.0, u0=0.12)
    cfg = cl.LoopConfig(walker=WalkerParams(slope=0.0, hip_stiffness=5.0), cpg_right=c,
                        cpg_left=c)
    r = fp.closed_loop_fixed_point(cfg)
    show('K_h 5, g_p 20, u0 0.12', r)
    t0 = time.perf_counter()
    res = cl.run(dataclasses.replace(cfg, coupling='continuous'), 2500.0,
                 until_converged=1e-4)
    wall = time.perf_counter() - t0
    within = [next(('%.1f' % s.t_end for s in res.strides if worst(s, r) < tol),
                   'never (in %.0f s)' % res.t_end) for tol in (1e-3, 1e-4, 1e-5)]
    last = res.last
    print('  continuous transient (rtol %g): within 1e-3, 1e-4, 1e-5 of it from t = %s, %s, '
          '%s s; until_converged 1e-4 stops it at %.1f s (%.1f s wall), T, S, eta off by '
          '%.1e, %.1e, %.1e' % (cfg.rtol, within[0], within[1], within[2], res.t_end, wall,
                                rel(last.T, r.T), rel(last.S, r.S), rel(last.eta, r.eta)),
          flush=True)


def section_fold():
    def show_point(p):
        r = p.result
        if r is None:
            print('  K_h = %g: no fixed point: %s' % (p.value, p.reason), flush=True)
        else:
            print('  K_h = %g: T = %.5f s, S = %.5f m, eta = %.3f %%, |mu| %s, %s' % (
                p.value, r.T, r.S, r.eta, ' '.join('%.4f' % m for m in r.abs_multipliers[:3]),
                'stable' if r.stable else 'UNSTABLE'), flush=True)
    print('continuation in K_h at g_p = 19 from the paper default:')
    fp.continue_fixed_points(PAPER, 'K_h', [20.0, 25.0, 28.0, 30.0, 31.0, 32.0],
                             start=paper_fixed_point(), max_halvings=2, on_point=show_point)


SECTIONS = {'default': section_default, 'transient': section_transient,
            'spacing': section_spacing, 'delay': section_delay, 'sampled': section_sampled,
            'noise': section_noise,
            'slow': section_slow, 'fold': section_fold}


def main(argv):
    names = argv or list(SECTIONS)
    bad = [n for n in names if n not in SECTIONS]
    if bad:
        print('unknown section(s) %s; allowed: %s' % (', '.join(bad), ', '.join(SECTIONS)),
              file=sys.stderr)
        return 2
    for n in names:
        print('== %s' % n, flush=True)
        SECTIONS[n]()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
