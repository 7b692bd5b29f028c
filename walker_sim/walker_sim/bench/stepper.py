"""`cpgwalk bench --stepper`: what walker_sim's integrator call costs per control period,
the way it was called before and the ways it is called now, in one command.

walker_sim advances the walker once per control period (1 ms) with the hip moments held
(``WalkerStepper.step``, one ``Radau.advance_period``). The rows, each a fresh stepper on
the paper's gait at K_h = 10 with the same varying hip inputs for the same periods:

* ``dispatcher, numba's lookups (before)``: the disk-cached ``radau_kernels.integrate``
  called through its dispatcher with the model's functions as arguments, numba looking up
  their compiled addresses on every call (how the not-bound call was made before);
* ``compiled entry, numba's lookups``: the kernel's compiled entry called directly (no
  typing of the arguments), the addresses still looked up on every call;
* ``compiled entry, memoized (not bound)``: the same with the addresses looked up once
  per process (``radau._memoize_function_addresses``): what walker_sim uses unless the
  run pays to bind;
* ``bound``: the integrator compiled with the walker's functions in it (not cacheable:
  compiled in each process, the first call's CPU seconds).

CPU microseconds per period of this process (best of the repeats, the first call left out
and reported on its own); the ratio is to the first row; ``same``: the final state equals
the first row's to the bit; ``pays after`` is the run length from which the bound row's
compilation is paid back by its cheaper calls against the compiled entry's
(``walker_stepper.BOUND_MIN_PERIODS`` is set from it).
"""

import math
import time

import numpy as np

from walker_sim.bench.table import Column, emit
from walker_sim.bench.table import print_table as print_rows
from walker_sim.bench.timing import best_cpu

COLUMNS = (Column('call', -38), Column('us/period', 10), Column('vs before', 10),
           Column('first call s', 12), Column('same', 5), Column('pays after', 11))


def _stepper(bound):
    from walker_sim.core.walker_params import WalkerParams
    from walker_sim.core.walker_stepper import WalkerStepper
    from walker_sim.loop.passive_gait import default_initial_state
    p = WalkerParams(hip_stiffness=10.0)
    y0, _, _ = default_initial_state(p)
    return WalkerStepper(p, 1e-3, y0, bound=bound)


def _steps(ws, periods, start=0):
    for k in range(start, start + periods):
        tau = 0.05 * math.sin(0.01 * k)
        ws.step(tau, -tau)
    return ws


def measure(label, make, periods, repeats):
    """One row: the first call's CPU seconds, then the best CPU per period over
    ``periods`` more."""
    t0 = time.process_time()
    ws = make()
    _steps(ws, 1)
    first = time.process_time() - t0
    best, ws = best_cpu(lambda w: _steps(w, periods, 1),
                        repeats, setup=lambda: _steps(make(), 1))
    return {'call': label, 'us_per_period': 1e6 * best / periods,
            'first_call_seconds': first, 'final_state': ws.y.copy()}


def run(quick=False):
    from walker_sim.core import radau
    periods, repeats = (1000, 2) if quick else (3000, 3)

    def entry_free():
        return _stepper(False)

    def dispatcher_free():
        ws = _stepper(False)
        integ = ws.integ
        integ._free_entry = integ.k.integrate      # the dispatcher, typing every call
        return ws

    rows = []
    with radau.numba_address_lookups():
        rows.append(measure("dispatcher, numba's lookups (before)", dispatcher_free,
                            periods, repeats))
        rows.append(measure("compiled entry, numba's lookups", entry_free, periods,
                            repeats))
    rows.append(measure('compiled entry, memoized (not bound)', entry_free, periods,
                        repeats))
    rows.append(measure('bound', lambda: _stepper(True), periods, 1))
    ref = rows[0]
    entry, bound = rows[2], rows[3]
    for r in rows:
        r['ratio_to_before'] = ref['us_per_period'] / r['us_per_period']
        r['same_state'] = bool(np.array_equal(r.pop('final_state'), ref['final_state'])) \
            if r is not ref else True
    saved = entry['us_per_period'] - bound['us_per_period']
    bound['pays_after_periods'] = (1e6 * (bound['first_call_seconds']
                                          - entry['first_call_seconds']) / saved
                                   if saved > 0 else float('inf'))
    ref.pop('final_state')
    return {'periods': periods, 'rows': rows}


def print_table(res):
    print('walker_sim\'s integrator call per control period (%d periods, CPU of this '
          'process)' % res['periods'])
    print_rows(COLUMNS, [(r['call'], '%.1f' % r['us_per_period'],
                          'x%.2f' % r['ratio_to_before'], '%.2f' % r['first_call_seconds'],
                          'yes' if r['same_state'] else 'NO',
                          ('%.0f' % r['pays_after_periods']) if 'pays_after_periods' in r
                          else '') for r in res['rows']])


def main(args):
    res = run(quick=getattr(args, 'quick', False))
    emit(res, args, print_table)
    return 0 if all(r['same_state'] for r in res['rows']) else 1
