"""What runs on a sweep's worker: one point computed and cached, and the warm-up.

:func:`run_task` and :func:`run_chain_point` compute one point, record a
:class:`~walker_sim.sweep.items.PointFailure` or any other exception as a failed point,
and store the result in the cache as soon as it is there. :func:`warm_walker` loads (or
compiles) the walker's numba kernels before the first task; :class:`WarmPlugin` does it
for a worker that joins later.
"""

import os
import time
import traceback
from typing import Optional

from walker_sim.sweep.cache import store
from walker_sim.sweep.items import PointFailure, PointResult


def failure_text(exc: BaseException) -> str:
    """Why a point failed with an unexpected exception: its type, message and the file
    and line that raised it."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = ' (%s:%d)' % (os.path.basename(tb[-1].filename), tb[-1].lineno) if tb else ''
    return 'error: %s: %s%s' % (type(exc).__name__, exc, where)


def run_task(func, params, key, path, label='') -> PointResult:
    """Compute one task point and cache it (on the worker)."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        value = func(**params)
        res = PointResult(params, True, value, key=key, label=label)
    except PointFailure as e:
        res = PointResult(params, False, e.data, e.reason, key=key, label=label)
    except Exception as e:  # noqa: BLE001  (recorded, never fatal)
        res = PointResult(params, False, None, failure_text(e), key=key, label=label,
                          deterministic=False)
    res.seconds, res.cpu_seconds = time.perf_counter() - t0, time.process_time() - c0
    if path:
        store(path, res)
    return res


def run_chain_point(func, params, key, path, prev: Optional[PointResult], seed,
                    stop_after: int = 0, label='') -> PointResult:
    """Compute one chain point from its predecessor's state and cache it (on the worker).

    The predecessor is a PointResult (or None for the first point, which starts from
    ``seed``); a failed predecessor hands on the state it was given."""
    state = seed if prev is None else prev.state
    failures = 0 if prev is None else prev.failures_in_a_row
    if stop_after and failures >= stop_after:
        last = prev.reason
        if last.startswith('skipped'):
            last = last[last.find('(last: ') + 7:-1]
        return PointResult(params, False, None, 'skipped: the chain stopped after %d '
                           'failure%s in a row (last: %s)' % (failures, 's' * (failures > 1),
                                                            last),
                           state=state, key=key, label=label, deterministic=False,
                           failures_in_a_row=failures)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        value, new_state = func(state, **params)
        res = PointResult(params, True, value, state=new_state, key=key, label=label)
    except PointFailure as e:
        res = PointResult(params, False, e.data, e.reason, state=state, key=key, label=label)
    except Exception as e:  # noqa: BLE001
        res = PointResult(params, False, None, failure_text(e), state=state, key=key,
                          label=label, deterministic=False)
    res.seconds, res.cpu_seconds = time.perf_counter() - t0, time.process_time() - c0
    res.failures_in_a_row = 0 if res.ok else failures + 1
    if path:
        store(path, res)
    return res


def warm_walker() -> float:
    """Load (or compile) the walker's numba kernels: one stride of the passive walker.
    Returns the seconds it took."""
    t0 = time.perf_counter()
    from walker_sim.core.walker_params import WalkerParams
    from walker_sim.loop import passive_gait, stride_map
    params = WalkerParams()
    y0, on_section, _ = passive_gait.default_initial_state(params)
    stride_map.StrideSimulator(params, rtol=1e-6).walk(y0, 1, on_section=on_section)
    return time.perf_counter() - t0


def stop_heartbeat(dask_worker=None) -> bool:
    """Stop this Dask worker's periodic heartbeat to the scheduler (run by
    ``Sweep.close`` just before the cluster closes its workers); True when there was one."""
    pc = getattr(dask_worker, 'periodic_callbacks', {}).get('heartbeat')
    if pc is None:
        return False
    pc.stop()
    return True


def warm_all(funcs) -> float:
    t0 = time.perf_counter()
    for f in funcs:
        f()
    return time.perf_counter() - t0


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPluginBase
except ImportError:        # no distributed: only scheduler='inline' works
    _WorkerPluginBase = object


class WarmPlugin(_WorkerPluginBase):
    """Warms a worker that joins after the sweep started (the cache is written by then)."""

    name = 'cpgwalk-warmup'

    def __init__(self, funcs):
        self.funcs = tuple(funcs)

    def setup(self, worker):
        warm_all(self.funcs)
