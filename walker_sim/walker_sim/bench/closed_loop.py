"""`cpgwalk bench`, closed-loop part: both couplings against a tight reference, and scipy.

Case: the paper's default (level ground, K_h = 10 N m/rad, g_p = 19), from the passive gait
with a 2 s open-loop warm start, then ``duration`` seconds closed. Every run covers the
same simulated interval from the same state; the errors are those of the last stride's T,
S and eta relative to the same coupling at a much tighter tolerance (continuous: rtol
1e-10; sampled: rtol 1e-11 at the same h). The sampled coupling's own model error (the
zero-order hold at h against the continuous model) is printed beside it. The baseline is
the continuous model through ``scipy.integrate.solve_ivp(method='Radau')``: the same
compiled right-hand side, chunks of tau_c, the delayed leg state interpolated from the
previous chunks' dense output, a restart at every switch. All in one process.

:func:`offline` times the sampled loop over the interval of a graph run, compiled and
period by period in Python: the reference the graph benchmarks (:mod:`.graph`,
:mod:`.lockstep`) give their ratios to.
"""

import dataclasses
import time

import numpy as np

from cpg_controller.core.cpg_params import CpgParams
from walker_sim.bench.table import Column
from walker_sim.bench.table import print_table as print_rows
from walker_sim.core import walker_model as wm
from walker_sim.core.gait_metrics import Crossing, StrideTracker
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import closed_loop as cl
from walker_sim.loop import coupled_model as cm
from walker_sim.loop.coupled_model import CoupledModel

WARMUP = 2.0


def base_config():
    c = CpgParams(g_p=19.0)
    return cl.LoopConfig(walker=WalkerParams(slope=0.0, hip_stiffness=10.0), cpg_right=c,
                         cpg_left=c, warmup=WARMUP)


def offline(duration, warmup):
    """The offline sampled loop of :func:`base_config` over ``warmup`` + ``duration``
    simulated seconds (the interval of a graph run): compiled and period by period in
    Python (the graph's arithmetic without transport), as sim seconds and control periods
    per wall second."""
    cfg = dataclasses.replace(base_config(), warmup=warmup)
    y0, _ = cl.initial_walker_state(cfg)
    # compile (or load from numba's cache) both paths outside the timing: the compiled
    # loop's first call used to fall inside it (1x real time after a kernel change)
    cl.run_sampled(cfg, 0.5, y0=y0)
    cl.run_sampled(cfg, 0.5, y0=y0, reference=True)
    t0 = time.perf_counter()
    cl.run_sampled(cfg, duration, y0=y0)
    w_kernel = time.perf_counter() - t0
    t0 = time.perf_counter()
    cl.run_sampled(cfg, duration, y0=y0, reference=True)
    w_python = time.perf_counter() - t0
    sim = duration + warmup
    return {'compiled_x_realtime': sim / w_kernel, 'python_x_realtime': sim / w_python,
            'compiled_steps_per_second': sim / cfg.control_period / w_kernel,
            'python_steps_per_second': sim / cfg.control_period / w_python}


def _timed(cfg, duration, y0, repeats):
    best, res = float('inf'), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = cl.run(cfg, duration, y0=y0)
        best = min(best, time.perf_counter() - t0)
    return best, res


def _errs(last, ref):
    return {k: abs(getattr(last, k) / getattr(ref, k) - 1.0) for k in ('T', 'S', 'eta')}


class _ScipyCoupled:
    """The coupled model as solve_ivp callables: the right-hand side reads the delayed leg
    state from the dense solutions of the pieces already solved."""

    def __init__(self, cfg, rtol):
        self.cfg = cfg
        self.model_w = WalkerModel(cfg.warmup_walker)
        self.cmodel = CoupledModel(cfg.warmup_walker)
        self.tau_c = cfg.cpg_right.tau_c
        self.hist = (tuple(cfg.history), tuple(cfg.history))
        # one constant "segment" carries the delayed values into the compiled rhs
        self.p = self.cmodel.param_vector(cfg.cpg_right, cfg.cpg_left, False,
                                          cfg.hip_moment_sign, self.hist,
                                          np.zeros((1, cm.SEG_LEN)))
        self.sols = []                 # (t_lo, t_hi, OdeSolution) of finished pieces
        self.cols = list(cm.HIST_COLUMNS)
        self.out = np.zeros(cm.N_STATE)
        self.g = np.zeros(wm.N_EVENTS)
        self.atol = self.cmodel.atol * rtol
        self.s = None

    def start(self, y):
        self.model_w.events(0.0, y, self.p, self.g)
        self.s = np.where(self.g < 0, -1.0, 1.0)

    def delayed_into_p(self, t):
        p, seg, hist, sols = self.p, cm.P_SEG, self.hist, self.sols
        td = t - self.tau_c
        p[seg] = td - 1.0
        p[seg + 1] = 2.0
        p[seg + 6:seg + 18] = 0.0
        for lo, hi, so in reversed(sols):
            if lo <= td <= hi:
                p[seg + 2:seg + 6] = so(td)[self.cols]
                return
        if sols and td > sols[-1][1]:
            p[seg + 2:seg + 6] = sols[-1][2](sols[-1][1])[self.cols]
            return
        p[seg + 2:seg + 6] = [hist[0][0], hist[1][0], hist[0][1], hist[1][1]]

    def fun(self, tt, yy):
        self.delayed_into_p(tt)
        self.cmodel.rhs(tt, np.ascontiguousarray(yy), self.p, self.s, self.out)
        return self.out.copy()

    def event(self, i):
        def ev(tt, yy):
            self.model_w.events(tt, np.ascontiguousarray(yy), self.p, self.g)
            return self.g[i]
        ev.terminal = i != wm.G_SECTION
        ev.direction = -self.s[i] if i != wm.G_SECTION else 0.0
        return ev

    def piece(self, t, t_chunk, y, rtol, tracker):
        """solve_ivp from t to the next switch or t_chunk; (t_new, y_new, steps)."""
        from scipy.integrate import solve_ivp
        p, s = self.p, self.s
        evs = [self.event(i) for i in range(wm.G_SECTION + 1)]
        sol = solve_ivp(self.fun, (t, t_chunk), y, method='Radau', rtol=rtol, atol=self.atol,
                        events=evs, dense_output=True)
        for tt, yy in zip(sol.t_events[wm.G_SECTION], sol.y_events[wm.G_SECTION]):
            d = 1 if yy[wm.OM_R] > yy[wm.OM_L] else -1
            if p[cm.P_CLOSED] > 0.0:
                q = cm.Q0
                tracker.add(Crossing(tt, d, yy[wm.X_H], yy[q + 1], yy[q + 2], yy[q + 3],
                                     yy[q + 4]))
            s[wm.G_SECTION] = float(d)
        if sol.status == 1:
            i = [i for i in range(wm.G_SECTION) if len(sol.t_events[i])][0]
            t_new, y_new = float(sol.t_events[i][0]), np.array(sol.y_events[i][0])
            s[i] = -s[i]
        elif sol.status == 0:
            t_new, y_new = t_chunk, sol.y[:, -1].copy()
        else:
            raise RuntimeError('solve_ivp failed: %s' % sol.message)
        self.sols.append((t, t_new, sol.sol))
        return t_new, y_new, len(sol.t)


def scipy_continuous(cfg, duration, y0, rtol):
    """The continuous coupling through solve_ivp(Radau): returns (wall, strides, steps)."""
    m = _ScipyCoupled(cfg, rtol)
    p = m.p
    y = CoupledModel.state(y0)
    m.start(y)
    tracker = StrideTracker(cfg.walker.total_mass)
    t, t_end, steps = 0.0, cfg.warmup + duration, 0
    t_start = time.perf_counter()
    while t < t_end - 1e-12:
        if t >= cfg.warmup - 1e-12 and p[cm.P_CLOSED] == 0.0:
            p[cm.P_CLOSED] = 1.0
            p[:wm.N_PARAM] = WalkerModel(cfg.walker).param_vector()
        t_chunk = min(t + m.tau_c, t_end)
        if p[cm.P_CLOSED] == 0.0:
            t_chunk = min(t_chunk, cfg.warmup)
        while t < t_chunk - 1e-12:
            t, y, n = m.piece(t, t_chunk, y, rtol, tracker)
            steps += n
        while len(m.sols) > 1 and m.sols[1][1] < t - m.tau_c - 1e-9:
            m.sols.pop(0)
    return time.perf_counter() - t_start, tracker.strides, steps


def run(quick=False):
    duration = 4.0 if quick else 10.0
    repeats = 1 if quick else 3
    cfg = base_config()
    y0, _ = cl.initial_walker_state(cfg)
    sim = WARMUP + duration
    out = {'case': 'level ground, K_h = 10 N m/rad, g_p = 19, u0 = 1, tau_c = 0.05 s',
           'warmup': WARMUP, 'duration': duration, 'rows': []}
    cont = dataclasses.replace(cfg, coupling='continuous')
    _, ref_c = _timed(dataclasses.replace(cont, rtol=1e-10), duration, y0, 1)
    ref_c_last = ref_c.strides[-1]
    for rtol in ([1e-6] if quick else [1e-5, 1e-6, 1e-7, 1e-8]):
        wall, r = _timed(dataclasses.replace(cont, rtol=rtol), duration, y0, repeats)
        row = {'method': 'cpgwalk continuous', 'h': None, 'rtol': rtol, 'wall': wall,
               'x_realtime': sim / wall, 'steps': r.stats['steps']}
        row.update(_errs(r.strides[-1], ref_c_last))
        out['rows'].append(row)
    for h in ([1e-3] if quick else [1e-3, 5e-4]):
        samp = dataclasses.replace(cfg, control_period=h)
        _, ref_s = _timed(dataclasses.replace(samp, rtol=1e-11), duration, y0, 1)
        for rtol in ([1e-6] if quick else [1e-6, 1e-7, 1e-8]):
            wall, r = _timed(dataclasses.replace(samp, rtol=rtol), duration, y0, repeats)
            row = {'method': 'cpgwalk sampled', 'h': h, 'rtol': rtol, 'wall': wall,
                   'x_realtime': sim / wall, 'steps': r.stats['steps']}
            row.update(_errs(r.strides[-1], ref_s.strides[-1]))
            row['model_diff'] = _errs(ref_s.strides[-1], ref_c_last)
            out['rows'].append(row)
    sp_dur = 2.0 if quick else 4.0
    _, ref_sp = _timed(dataclasses.replace(cont, rtol=1e-10), sp_dur, y0, 1)
    wall, strides, steps = scipy_continuous(dataclasses.replace(cont, rtol=1e-6), sp_dur, y0,
                                            1e-6)
    row = {'method': 'scipy continuous', 'h': None, 'rtol': 1e-6, 'wall': wall,
           'x_realtime': (WARMUP + sp_dur) / wall, 'steps': steps, 'duration': sp_dur}
    row.update(_errs(strides[-1], ref_sp.strides[-1]))
    ours = min((r for r in out['rows'] if r['method'] == 'cpgwalk continuous'
                and max(r['T'], r['S'], r['eta']) <= max(row['T'], row['S'], row['eta'])),
               key=lambda r: r['wall'] / (WARMUP + duration), default=None)
    if ours is not None:
        row['ratio'] = ((wall / (WARMUP + sp_dur)) / (ours['wall'] / (WARMUP + duration)))
        row['matched_rtol'] = ours['rtol']
    out['rows'].append(row)
    return out


COLUMNS = (Column('method', -19), Column('h [s]', 7), Column('rtol', 7), Column('steps', 8),
           Column('wall [s]', 10), Column('x realtime', 10), Column('err T', 9),
           Column('err S', 9), Column('err eta', 9), Column('notes', 0, '  '))


def _note(r, res):
    if 'ratio' in r:
        return ('%g s simulated; ours %.0fx faster (continuous at rtol %.0e)'
                % (r['duration'] + res['warmup'], r['ratio'], r['matched_rtol']))
    if 'model_diff' in r:
        m = r['model_diff']
        return 'vs continuous model: T %.1e S %.1e eta %.1e' % (m['T'], m['S'], m['eta'])
    return ''


def print_table(res):
    print('Closed loop, %s: %g s warm start + %g s closed per run; errors of the last '
          "stride's T, S, eta against the same coupling at a much tighter rtol"
          % (res['case'], res['warmup'], res['duration']))
    print_rows(COLUMNS, [[
        r['method'], '-' if r['h'] is None else '%g' % r['h'], '%.0e' % r['rtol'],
        '%d' % r['steps'], '%.3f' % r['wall'], '%.1f' % r['x_realtime'], '%.1e' % r['T'],
        '%.1e' % r['S'], '%.1e' % r['eta'], _note(r, res)] for r in res['rows']])
