"""`cpgwalk bench`, integrator part: speed and accuracy of the walker integrator, with a
scipy baseline.

For each case (passive walking at K_h = 0 and K_h = 10 on the default slope) the walk
starts from the stored fixed point and runs for a fixed simulated time. The reference is
the same code at rtol = 1e-12. For each tolerance the table gives wall seconds per simulated
second, the speed as a multiple of real time, and the relative error of the last stride's
T and S against the reference. The baseline integrates the same compiled model with
``scipy.integrate.solve_ivp(method='Radau')``, restarting at every switch (found by
solve_ivp's own event location), at tolerances that give errors of the same size; the
ratio column is scipy's wall time over ours at the nearest error not worse than scipy's.
All in one process, one core, so the ratios are comparable even on a noisy machine.
"""

import time

import numpy as np

from walker_sim.bench.table import Column
from walker_sim.bench.table import print_table as print_rows
from walker_sim.core import walker_model as wm
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import DEFAULT_SLOPE, WalkerParams
from walker_sim.loop import stride_map
from walker_sim.loop.passive_gait import default_initial_state


def start_state(params):
    """The passive gait of ``params`` on the section, settled onto its attractor (three
    strides at rtol 1e-11 from the stored gait table's state), so that every run of a
    benchmark starts from the same state."""
    y0, on_section, _ = default_initial_state(params)
    if not on_section:
        raise RuntimeError('bench needs the stored gait table (scripts/make_gait_table.py)')
    smap = stride_map.StrideMap(params, rtol=1e-11)
    z = stride_map.reduce_state(y0)
    for _ in range(3):
        z, _ = smap(z)
    return stride_map.full_state(z)


def last_stride(ev_t, ev_i, ev_d, ev_y):
    """(T, S, crossings) of the last stride in an event log: the time and hip travel
    between the last two upward section crossings, and how many there were."""
    up = [(t, y) for t, i, d, y in zip(ev_t, ev_i, ev_d, ev_y)
          if i == wm.G_SECTION and d > 0]
    if len(up) < 2:
        return float('nan'), float('nan'), len(up)
    (t0, y0), (t1, y1) = up[-2], up[-1]
    return t1 - t0, y1[wm.X_H] - y0[wm.X_H], len(up)


def run_ours(params, y0, duration, rtol, repeats=3):
    model = WalkerModel(params)
    p = model.param_vector()
    best = float('inf')
    for _ in range(repeats):
        integ = Radau(model, rtol=rtol, log_capacity=100000)
        integ.reset(0.0, y0, p)
        integ.s[wm.G_SECTION] = 1.0
        t0 = time.perf_counter()
        res = integ.advance(duration, p)
        best = min(best, time.perf_counter() - t0)
    T, S, n = last_stride(res.event_t, res.event_index, res.event_dir, res.event_y)
    return {'wall': best, 'T': T, 'S': S, 'strides': n - 1, 'steps': integ.stats()['steps'],
            'status': res.status}


def run_scipy(params, y0, duration, rtol):
    """The same model through solve_ivp(Radau), restarting at each located switch."""
    from scipy.integrate import solve_ivp
    model = WalkerModel(params)
    p = model.param_vector()
    atol = model.atol * rtol
    g = np.zeros(wm.N_EVENTS)
    y = np.array(y0, float)
    model.events(0.0, y, p, g)
    s = np.where(g < 0, -1.0, 1.0)
    s[wm.G_SECTION] = 1.0
    out = np.zeros(wm.N_STATE)
    t = 0.0
    ev_t, ev_i, ev_d, ev_y = [], [], [], []

    def fun(tt, yy):
        model.rhs(tt, np.ascontiguousarray(yy), p, s, out)
        return out.copy()

    def make_event(i):
        def ev(tt, yy):
            model.events(tt, np.ascontiguousarray(yy), p, g)
            return g[i]
        ev.terminal = i != wm.G_SECTION
        return ev

    t_start = time.perf_counter()
    steps = 0
    while t < duration:
        evs = []
        for i in range(wm.G_SECTION + 1):
            e = make_event(i)
            e.direction = -s[i]
            evs.append(e)
        sol = solve_ivp(fun, (t, duration), y, method='Radau', rtol=rtol, atol=atol,
                        events=evs)
        steps += len(sol.t)
        for tt, yy in zip(sol.t_events[wm.G_SECTION], sol.y_events[wm.G_SECTION]):
            ev_t.append(tt)
            ev_i.append(wm.G_SECTION)
            ev_d.append(int(-s[wm.G_SECTION]))
            ev_y.append(yy)
        # the section flips sign on every crossing; count both directions
        n_sec = len(sol.t_events[wm.G_SECTION])
        if n_sec % 2:
            s[wm.G_SECTION] = -s[wm.G_SECTION]
        if sol.status == 1:
            hit = [i for i in range(wm.G_SECTION) if len(sol.t_events[i])]
            i = hit[0]
            t = float(sol.t_events[i][0])
            y = np.array(sol.y_events[i][0])
            s[i] = -s[i]
        elif sol.status == 0:
            t = duration
        else:
            raise RuntimeError('solve_ivp failed: %s' % sol.message)
    wall = time.perf_counter() - t_start
    # keep only the upward crossings, as for our integrator
    T, S, n = last_stride(ev_t, ev_i, ev_d, ev_y)
    return {'wall': wall, 'T': T, 'S': S, 'strides': n - 1, 'steps': steps, 'status': 0}


def _rel(a, b):
    return abs(a - b) / abs(b)


def bench_case(kh, duration, our_tols, scipy_tols):
    params = WalkerParams(slope=DEFAULT_SLOPE, hip_stiffness=kh)
    y0 = start_state(params)
    ref = run_ours(params, y0, duration, 1e-12, repeats=1)
    rows = []
    for tol in our_tols:
        r = run_ours(params, y0, duration, tol)
        r.update(method='cpgwalk Radau5', rtol=tol, err_T=_rel(r['T'], ref['T']),
                 err_S=_rel(r['S'], ref['S']))
        rows.append(r)
    for tol in scipy_tols:
        r = run_scipy(params, y0, duration, tol)
        r.update(method='scipy Radau', rtol=tol, err_T=_rel(r['T'], ref['T']),
                 err_S=_rel(r['S'], ref['S']))
        rows.append(r)
    for r in rows:
        r['err'] = max(r['err_T'], r['err_S'])
        r['x_realtime'] = duration / r['wall']
        r['wall_per_sim_s'] = r['wall'] / duration
    ours = [r for r in rows if r['method'].startswith('cpgwalk')]
    for r in rows:
        if r['method'].startswith('scipy'):
            ok = [o for o in ours if o['err'] <= max(r['err'], 1e-13)]
            if ok:
                o = min(ok, key=lambda o: o['wall'])
                r['ratio'] = r['wall'] / o['wall']
                r['matched_rtol'] = o['rtol']
    return {'hip_stiffness': kh, 'duration': duration, 'reference_T': ref['T'],
            'reference_S': ref['S'], 'rows': rows}


def run(quick=False):
    """Both cases (K_h = 0 and 10), ``quick``: 6 s instead of 30 s and fewer tolerances."""
    duration = 6.0 if quick else 30.0
    our_tols = [1e-6, 1e-8] if quick else [1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
    scipy_tols = [1e-6] if quick else [1e-6, 1e-7, 1e-8]
    return [bench_case(kh, duration, our_tols, scipy_tols) for kh in (0.0, 10.0)]


COLUMNS = (Column('method', -15), Column('rtol', 8), Column('steps', 10),
           Column('wall/sim s', 12), Column('x realtime', 10), Column('rel err', 10),
           Column('strides', 8), Column('scipy/ours at <= error'))


def print_table(cases):
    print('Passive walking, slope 2.6e-3 rad, %g s simulated per run; errors relative to '
          'rtol = 1e-12' % cases[0]['duration'])
    for c in cases:
        print('\nK_h = %g N m/rad (reference T = %.9f s, S = %.9f m)'
              % (c['hip_stiffness'], c['reference_T'], c['reference_S']))
        print_rows(COLUMNS, [[
            r['method'], '%.0e' % r['rtol'], '%d' % r['steps'], '%.3e' % r['wall_per_sim_s'],
            '%.1f' % r['x_realtime'], '%.2e' % r['err'], '%d' % r['strides'],
            ('%.1fx (ours at rtol %.0e)' % (r['ratio'], r['matched_rtol'])
             if 'ratio' in r else '')] for r in c['rows']])
