"""`cpgwalk bench --passive`: passive walking at K_h = 10, the integrator's settings before
and after, against the goal of 500x real time at a relative error of 1e-5 or better.

Where the time went (``cpgwalk bench``): the contact transient after each impact, entered
at h_event = 1e-5 s and cut down by rejections and Newton failures to about 1e-8 s, then
resolved step by step; and an error norm whose absolute tolerance (``model.atol * rtol``)
was far above the scale of the contact (the static sinking m g / K_y is about 1e-4 m), so
that rtol = 1e-5 resolved the contact badly (errors of 3e-3) and rtol = 1e-6 was needed.

The settings measured here:

* ``before``: Radau at rtol 1e-6 and 5e-7, the defaults (the fastest setting with an error
  of 1e-5 or less before);
* ``after``: rtol r with the absolute tolerances scaled by ``atol_scale`` (so the contact
  is resolved by its absolute scale and the swing by rtol) and ``h_event_adapt`` (the first
  step after a switch is the one that worked after that switch the last time, instead of
  h_event), ``extrapolate`` (Newton starts from the previous step's polynomial within a
  mode, not from zero), ``theta_jac = 3e-3`` (with that start the Newton contraction is
  measured from a better guess, and a Jacobian is kept a little longer) and
  ``second_order`` (Newton solves through the 4 x 4 matrix of the positions, the model's
  rates being its velocities) and ``analytic_jac`` (the walker's own Jacobian instead of
  8 forward-difference evaluations of the right-hand side per Jacobian), at r, r / 2 and
  r / 4 (atol halved with it) to show how the metrics move.

Errors are those of the last stride's T and S and of the ground dissipation quadrature
W_g at the end, against the defaults at rtol 1e-12; speed is simulated seconds per CPU
second of this process (best of the repeats; one thread): on a shared machine a process
may get a fraction of a core, and its wall time then says more about the others' load
than about the integrator (with the whole core, CPU and wall time agree).
Alternatives measured and not kept
are in the README's benchmark section.
"""


from walker_sim.bench.integrator import last_stride, start_state
from walker_sim.bench.table import Column, emit
from walker_sim.bench.table import print_table as print_rows
from walker_sim.bench.timing import best_cpu
from walker_sim.core import walker_model as wm
from walker_sim.core.radau import Radau
from walker_sim.core.walker_model import WalkerModel
from walker_sim.core.walker_params import DEFAULT_SLOPE, WalkerParams

#: (label, Radau options): each setting at a tolerance and at half of it, 'after' halved
#: twice (rtol and the absolute tolerances rtol * atol_scale * model.atol both halved)
BEFORE = (('before', dict(rtol=1e-6)), ('before', dict(rtol=5e-7)))
AFTER_OPTS = dict(atol_scale=5e-3, h_event_adapt=True, extrapolate=True, theta_jac=3e-3,
                  second_order=True, analytic_jac=True)
AFTER = tuple(('after', dict(rtol=r, **AFTER_OPTS)) for r in (2e-5, 1e-5, 5e-6))
GOAL_X, GOAL_ERR = 500.0, 1e-5


def run_one(params, y0, duration, repeats, **opts):
    model = WalkerModel(params)
    p = model.param_vector()

    def fresh():
        integ = Radau(model, log_capacity=100000, **opts)
        integ.reset(0.0, y0, p)
        integ.s[wm.G_SECTION] = 1.0
        return integ
    best, (integ, res) = best_cpu(lambda integ: (integ, integ.advance(duration, p)),
                                  repeats, setup=fresh)
    T, S, n = last_stride(res.event_t, res.event_index, res.event_dir, res.event_y)
    st = integ.stats()
    return {'wall': best, 'T': T, 'S': S, 'W_g': float(integ.y[wm.W_GROUND]),
            'strides': n - 1, 'steps': st['steps'], 'rejected': st['rejected'],
            'newton_failures': st['newton_failures'], 'jacobians': st['jacobians'],
            'rhs_evals': st['rhs_evals'],
            'status': res.status}


def _case(quick):
    """(duration, repeats, params, y0, reference run): the gait every row integrates."""
    duration = 6.0 if quick else 30.0
    params = WalkerParams(slope=DEFAULT_SLOPE, hip_stiffness=10.0)
    y0 = start_state(params)
    return duration, 2 if quick else 5, params, y0, run_one(params, y0, duration, 1,
                                                           rtol=1e-12)


def run(quick=False):
    duration, repeats, params, y0, ref = _case(quick)
    rows = []
    for label, opts in BEFORE + AFTER:
        r = run_one(params, y0, duration, repeats, **opts)
        r.update(label=label, opts={k: v for k, v in opts.items()},
                 err_T=abs(r['T'] - ref['T']) / abs(ref['T']),
                 err_S=abs(r['S'] - ref['S']) / abs(ref['S']),
                 err_W_g=abs(r['W_g'] - ref['W_g']) / abs(ref['W_g']),
                 x_realtime=duration / r['wall'])
        r['err'] = max(r['err_T'], r['err_S'])
        rows.append(r)
    out = {'duration': duration, 'reference': ref, 'rows': rows}
    for label in ('before', 'after'):
        rs = [r for r in rows if r['label'] == label]
        ok = [r for r in rs if r['err'] <= GOAL_ERR]
        out[label] = max(ok, key=lambda r: r['x_realtime']) if ok else None
        # convergence: how much the metrics move when the tolerance is halved (the
        # largest move over the successive halvings)
        out['halving_' + label] = max(
            max(abs(a['T'] - b['T']) / abs(ref['T']), abs(a['S'] - b['S']) / abs(ref['S']))
            for a, b in zip(rs[:-1], rs[1:]))
    if out['before'] and out['after']:
        out['ratio'] = out['after']['x_realtime'] / out['before']['x_realtime']
    return out


#: the integrator's work: steps, rejected steps, Newton failures, Jacobians, f evaluations
COUNT_COLUMNS = (Column('steps', 7), Column('rej', 5), Column('Nfail', 6), Column('jac', 6),
                 Column('f evals', 8))


def _counts(r):
    return ['%d' % r[k] for k in ('steps', 'rejected', 'newton_failures', 'jacobians',
                                  'rhs_evals')]


def _opts(o):
    return ', '.join('%s=%s' % (k, ('%g' % v) if isinstance(v, float) else v)
                     for k, v in o.items())


def print_table(res):
    print('Passive walking, K_h = 10 N m/rad, slope 2.6e-3 rad, %g s simulated per run; '
          'errors relative to rtol = 1e-12 (T = %.9f s, S = %.9f m)'
          % (res['duration'], res['reference']['T'], res['reference']['S']))
    print('  (x realtime: simulated seconds per CPU second of the integrating process)')
    w = max(len(_opts(r['opts'])) for r in res['rows'])
    print_rows((Column('setting', -7), Column('Radau options', -w)) + COUNT_COLUMNS + (
        Column('x realtime', 10), Column('err T,S', 9), Column('err W_g', 9),
        Column('strides', 7)), [
        [r['label'], _opts(r['opts'])] + _counts(r) + [
            '%.1f' % r['x_realtime'], '%.1e' % r['err'], '%.1e' % r['err_W_g'],
            '%d' % r['strides']] for r in res['rows']])
    b, a = res['before'], res['after']

    def fig(r):
        return ('%.0fx (%s, error %.1e)' % (r['x_realtime'], _opts(r['opts']), r['err'])
                if r else 'none within the error')
    print('  fastest with error <= %g: before %s; after %s' % (GOAL_ERR, fig(b), fig(a)))
    if 'ratio' in res:
        print('  after / before = %.2fx (goal: %gx real time)' % (res['ratio'], GOAL_X))
    print('  halving the tolerance moves T, S by %.1e (before) and %.1e (after)'
          % (res['halving_before'], res['halving_after']))


def main(args):
    res = run(quick=getattr(args, 'quick', False))
    emit(res, args, print_table)
    return 0


def jacobian_comparison(quick=False):
    """The after setting with its analytic Jacobian against the same with forward
    differences (``analytic_jac=False``), at each after tolerance, in one process and
    interleaved (so that both see the same machine load): the rows as :func:`run` makes
    them. ``python -m walker_sim.bench.passive [--quick]`` prints them."""
    duration, repeats, params, y0, ref = _case(quick)
    rows = []
    for _, opts in AFTER:
        for aj in (False, True):
            o = dict(opts, analytic_jac=aj)
            r = run_one(params, y0, duration, repeats, **o)
            r.update(label='after', opts=o, x_realtime=duration / r['wall'],
                     err=max(abs(r['T'] - ref['T']) / abs(ref['T']),
                             abs(r['S'] - ref['S']) / abs(ref['S'])),
                     err_W_g=abs(r['W_g'] - ref['W_g']) / abs(ref['W_g']))
            rows.append(r)
    return {'duration': duration, 'reference': ref, 'rows': rows}


def print_jacobian_comparison(res):
    print('Passive walking, K_h = 10: the after setting with analytic_jac=False (forward '
          'differences) and True, %g s simulated per run' % res['duration'])
    print_rows((Column('rtol', -5), Column('analytic_jac', -12)) + COUNT_COLUMNS + (
        Column('x realtime', 10), Column('err T,S', 9), Column('err W_g', 9)), [
        ['%g' % r['opts']['rtol'], str(r['opts']['analytic_jac'])] + _counts(r) + [
            '%.1f' % r['x_realtime'], '%.1e' % r['err'], '%.1e' % r['err_W_g']]
        for r in res['rows']])


if __name__ == '__main__':
    import sys
    print_jacobian_comparison(jacobian_comparison(quick='--quick' in sys.argv[1:]))
