"""Parameter sweeps on Dask: every point a task, every result cached on disk.

A sweep is a list of items, each either a :class:`Task` (one independent point) or a
:class:`Chain` (points computed one after another, each starting from the state the
previous one left: a continuation in a parameter). Every point becomes one task on a
``dask.distributed`` cluster; the points of a chain are tasks that depend on their
predecessor, so chains run in parallel with each other and with the tasks::

    with Sweep('figures', workers=2) as sweep:
        gaits = sweep.map(passive_point, [{'hip_stiffness': k} for k in (0, 5, 10)])
        runs = sweep.run([Chain(attractor, [{'slope': a} for a in slopes], label='up'),
                          Task(locate_pitchfork, {'tol': 1e-8})])

Point functions (module level, importable on the workers):

* task: ``func(**params) -> value``;
* chain point: ``func(state, **params) -> (value, state)``; ``state`` is the chain's
  ``seed`` (default None) for its first point, else what the previous point returned.

``value`` and ``state`` must pickle (dicts of numbers, lists and numpy arrays are best).
A function raises :class:`PointFailure` for a result that is an outcome, not a bug (the
walker fell or stalled): the point is recorded as failed with that reason and cached like
a result. Any other exception is recorded as failed with its type and message and not
cached (a rerun tries again). A failed chain point hands its input state on, so the chain
goes on from the last good state; after ``Chain.stop_after`` failures in a row the rest of
the chain is recorded as skipped. Nothing a point does stops the sweep.

Cache: ``<cache_dir>/<function>/<key[:2]>/<key>.pkl``, key = sha256 of the function's
qualified name, its parameters, the code version (sha256 of the sources of
walker_sim/core, walker_sim/loop, cpg_controller/core, the function's own module and the
walker_sim.analysis modules it uses, transitively, as modules or by the names of their
functions and classes, e.g. the closed-loop solver: :func:`code_version`) and, for a
chain point, the key of the point before it (the first one: the seed's fingerprint). Files are written atomically by the worker as soon as the
point finishes (and by the client if the worker's disk is not the client's), so a run
stopped by Ctrl-C and started again, or a rerun, computes only what is not there. A
sweep that finds everything cached does not start a cluster at all.

Cluster: ``scheduler='local'`` starts a ``LocalCluster`` of ``workers`` processes with one
thread each (default: the cores this process may use); an address (``tcp://HOST:8786``)
connects to a running scheduler; ``'inline'`` computes in this process, in order (no Dask,
for debugging). Before any task, every worker runs the warm-up functions (default
:func:`warm_walker`: loads or compiles the numba kernels): first one worker alone, so
that numba's on-disk cache is written by one process, then all the others together (they
only read it); a worker plugin warms workers that join later. Progress: a tqdm bar on
stderr with points done, failed, cached and the time left.
"""

import dataclasses
import hashlib
import json
import os
import pickle
import sys
import tempfile
import time
import traceback
import types
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
WALKER_SIM = os.path.dirname(HERE)
#: Source folders whose code decides the results of a point (the code version).
CODE_DIRS = (os.path.join(WALKER_SIM, 'core'), os.path.join(WALKER_SIM, 'loop'))


class PointFailure(Exception):
    """Raised by a point function for an outcome that is not a result (fell, stalled,
    no gait); ``reason`` says which. Recorded and cached like a result."""

    def __init__(self, reason: str, data: Any = None):
        super().__init__(reason)
        self.reason = reason
        self.data = data


@dataclasses.dataclass
class PointResult:
    """What became of one point."""

    params: dict
    ok: bool
    value: Any = None          # the function's value (None when it failed)
    reason: str = ''           # why it failed ('' when ok)
    state: Any = None          # chains: the state handed to the next point
    seconds: float = 0.0       # compute time when it was computed [s]
    cached: bool = False       # True: loaded from the cache in this run
    key: str = ''
    label: str = ''
    deterministic: bool = True  # False: an unexpected exception (not cached)
    failures_in_a_row: int = 0  # chains: failed points up to and including this one


@dataclasses.dataclass
class Task:
    """One independent point: ``func(**params)``."""

    func: Callable
    params: dict
    label: str = ''


@dataclasses.dataclass
class Chain:
    """Points computed in order, each from the state the previous left (continuation)."""

    func: Callable
    points: List[dict]
    seed: Any = None
    label: str = ''
    stop_after: int = 0        # after this many failures in a row skip the rest (0: never)


Item = Union[Task, Chain]


# -- keys and the code version -----------------------------------------------------------

def _canonical(obj):
    """A JSON-able, order-independent form of obj for hashing (floats by repr)."""
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return {'ndarray': hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest(),
                'shape': list(obj.shape), 'dtype': str(obj.dtype)}
    if isinstance(obj, (np.floating, float)):
        return repr(float(obj))
    if isinstance(obj, (np.integer, int, bool, str)) or obj is None:
        return obj.item() if isinstance(obj, np.generic) else obj
    if dataclasses.is_dataclass(obj):
        return {'dataclass': type(obj).__name__, 'fields': _canonical(dataclasses.asdict(obj))}
    raise TypeError('cannot fingerprint %r (%s)' % (obj, type(obj).__name__))


def fingerprint(obj) -> str:
    """sha256 of a canonical form of obj (dicts, lists, numbers, strings, arrays)."""
    return hashlib.sha256(json.dumps(_canonical(obj), sort_keys=True).encode()).hexdigest()


def func_name(func: Callable) -> str:
    return '%s.%s' % (func.__module__, func.__qualname__)


def _source_files(func: Callable) -> List[str]:
    import cpg_controller.core
    dirs = list(CODE_DIRS) + [os.path.dirname(os.path.abspath(cpg_controller.core.__file__))]
    files = []
    for d in dirs:
        files += [os.path.join(d, f) for f in sorted(os.listdir(d)) if f.endswith('.py')]
    for m in _analysis_modules(sys.modules.get(func.__module__)):
        path = getattr(m, '__file__', None)
        if path and os.path.abspath(path) not in files:
            files.append(os.path.abspath(path))
    return files


def _analysis_modules(mod) -> List[types.ModuleType]:
    """``mod`` and the walker_sim.analysis modules it uses, transitively: those imported as
    modules and those whose functions or classes it imported by name (a point that calls
    ``route_to_chaos`` through ``figures`` depends on what route_to_chaos imports too)."""
    out, todo = [], [mod] if mod is not None else []
    while todo:
        m = todo.pop()
        if m in out:
            continue
        out.append(m)
        for v in vars(m).values():
            if isinstance(v, types.ModuleType):
                dep = v
            elif isinstance(v, (types.FunctionType, type)):
                dep = sys.modules.get(getattr(v, '__module__', '') or '')
            else:
                continue
            if dep is not None and dep.__name__.startswith('walker_sim.analysis.') \
                    and dep not in out:
                todo.append(dep)
    return out


def code_version(func: Callable) -> str:
    """sha256 over the sources the point's result depends on (see the module docstring)."""
    h = hashlib.sha256()
    for path in _source_files(func):
        with open(path, 'rb') as f:
            h.update(os.path.basename(path).encode() + b'\0' + f.read())
    return h.hexdigest()


def point_key(func: Callable, params: dict, code: str, prev: str = '') -> str:
    return fingerprint({'func': func_name(func), 'params': params, 'code': code,
                        'prev': prev})


# -- the cache ----------------------------------------------------------------------------

def cache_path(cache_dir: str, func: Callable, key: str) -> str:
    return os.path.join(cache_dir, func_name(func), key[:2], key + '.pkl')


def load_cached(path: str) -> Optional[PointResult]:
    try:
        with open(path, 'rb') as f:
            res = pickle.load(f)
    except FileNotFoundError:
        return None
    except Exception:          # a damaged file: compute the point again
        return None
    res.cached = True
    return res


def store(path: str, res: PointResult) -> None:
    """Write atomically (a file appears complete or not at all)."""
    if not res.deterministic:
        return
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix='.tmp')
    try:
        with os.fdopen(fd, 'wb') as f:
            pickle.dump(dataclasses.replace(res, cached=False), f)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# -- what runs on a worker ----------------------------------------------------------------

def _failure_text(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = ' (%s:%d)' % (os.path.basename(tb[-1].filename), tb[-1].lineno) if tb else ''
    return 'error: %s: %s%s' % (type(exc).__name__, exc, where)


def run_task(func, params, key, path, label='') -> PointResult:
    """Compute one task point and cache it (on the worker)."""
    t0 = time.perf_counter()
    try:
        value = func(**params)
        res = PointResult(params, True, value, key=key, label=label)
    except PointFailure as e:
        res = PointResult(params, False, e.data, e.reason, key=key, label=label)
    except Exception as e:  # noqa: BLE001  (recorded, never fatal)
        res = PointResult(params, False, None, _failure_text(e), key=key, label=label,
                          deterministic=False)
    res.seconds = time.perf_counter() - t0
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
    t0 = time.perf_counter()
    try:
        value, new_state = func(state, **params)
        res = PointResult(params, True, value, state=new_state, key=key, label=label)
    except PointFailure as e:
        res = PointResult(params, False, e.data, e.reason, state=state, key=key, label=label)
    except Exception as e:  # noqa: BLE001
        res = PointResult(params, False, None, _failure_text(e), state=state, key=key,
                          label=label, deterministic=False)
    res.seconds = time.perf_counter() - t0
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


def _warm_all(funcs) -> float:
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
        _warm_all(self.funcs)


# -- the sweep ----------------------------------------------------------------------------

def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


class Sweep:
    """Runs sweeps; see the module docstring.

    :param out_dir: where results go; the cache defaults to ``<out_dir>/cache``.
    :param scheduler: ``'local'``, ``'inline'`` or a scheduler address.
    :param workers: LocalCluster worker processes (default :func:`default_workers`); with a
        scheduler address, the number of its workers once connected.
    :param warmup: functions every worker runs before any task (default: walker kernels).
    :param progress: show the tqdm bar on stderr.
    """

    def __init__(self, out_dir: str = '.', cache_dir: Optional[str] = None,
                 scheduler: str = 'local', workers: Optional[int] = None,
                 warmup: Sequence[Callable] = (warm_walker,), progress: bool = True,
                 code: Optional[str] = None):
        self.out_dir = out_dir
        self.cache_dir = cache_dir or os.path.join(out_dir, 'cache')
        self.scheduler = scheduler
        self.workers = workers or default_workers()
        if self.workers < 1:
            raise ValueError('workers = %r must be at least 1' % (workers,))
        self.warmup = tuple(warmup)
        self.progress = progress
        self._code = code
        self._codes: Dict[str, str] = {}
        self.client = None
        self.cluster = None
        self.warm_seconds: List[float] = []
        #: counts of the last run: points computed, loaded from the cache, failed, skipped
        self.stats = {'computed': 0, 'cached': 0, 'failed': 0, 'skipped': 0}
        self.totals = dict(self.stats)
        #: True: compute nothing; a point not in the cache is a failure saying so
        self.cached_only = False

    # context manager -------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.close()
            finally:
                self.client = None
        if self.cluster is not None:
            try:
                self.cluster.close()
            finally:
                self.cluster = None

    # public API ------------------------------------------------------------------------
    def map(self, func: Callable, points: Sequence[dict], label: str = '') -> List[PointResult]:
        """One task per point: ``func(**point)``; results in the order of ``points``."""
        return self.run([Task(func, dict(p), label) for p in points], label=label)

    def chains(self, chains: Sequence[Chain], label: str = '') -> List[List[PointResult]]:
        """Run chains in parallel; for each, the results of its points in order."""
        return self.run(list(chains), label=label)

    def run(self, items: Sequence[Item], label: str = '') -> list:
        """Run tasks and chains together; for each item, its PointResult (a Task) or the
        list of its points' results (a Chain)."""
        plan = [self._plan(item) for item in items]
        n_total = sum(len(p['points']) for p in plan)
        todo = sum(1 for p in plan for pt in p['points'] if pt['result'] is None)
        stats = {'computed': 0, 'cached': n_total - todo, 'failed': 0, 'skipped': 0}
        for p in plan:
            for pt in p['points']:
                if pt['result'] is not None and not pt['result'].ok:
                    stats['failed'] += 1
        if todo and self.cached_only:        # draw from the cache alone: the rest fails
            for p in plan:
                for pt in p['points']:
                    if pt['result'] is None:
                        pt['result'] = PointResult(pt['params'], False, None,
                                                   'not computed: not in the cache '
                                                   '(--cached-only)', key=pt['key'],
                                                   label=p['item'].label,
                                                   deterministic=False)
                        stats['skipped'] += 1
                        stats['failed'] += 1
            todo = 0
        bar = self._bar(n_total, n_total - todo, label, stats)
        try:
            if todo:
                if self.scheduler == 'inline':
                    self._run_inline(plan, bar, stats)
                else:
                    self._run_dask(plan, bar, stats)
        finally:
            if bar is not None:
                bar.close()
        self.stats = stats
        for k, v in stats.items():
            self.totals[k] += v
        out = []
        for item, p in zip(items, plan):
            results = [pt['result'] for pt in p['points']]
            out.append(results if isinstance(item, Chain) else results[0])
        return out

    # planning --------------------------------------------------------------------------
    def code(self, func: Callable) -> str:
        if self._code is not None:
            return self._code
        name = func_name(func)
        if name not in self._codes:
            self._codes[name] = code_version(func)
        return self._codes[name]

    def _plan(self, item: Item) -> dict:
        code = self.code(item.func)
        if isinstance(item, Task):
            key = point_key(item.func, item.params, code)
            path = cache_path(self.cache_dir, item.func, key)
            return {'item': item, 'points': [{'params': item.params, 'key': key,
                                              'path': path, 'result': load_cached(path)}]}
        prev = 'seed:' + fingerprint({'seed': item.seed})
        points = []
        resume = True          # load cached points only up to the first missing one
        for params in item.points:
            key = point_key(item.func, params, code, prev)
            path = cache_path(self.cache_dir, item.func, key)
            res = load_cached(path) if resume else None
            if res is None:
                resume = False
            points.append({'params': params, 'key': key, 'path': path, 'result': res})
            prev = key
        return {'item': item, 'points': points}

    # execution -------------------------------------------------------------------------
    def _bar(self, total, initial, label, stats):
        if not self.progress:
            return None
        from tqdm import tqdm
        bar = tqdm(total=total, initial=initial, desc=label or 'sweep', unit='pt',
                   file=sys.stderr, dynamic_ncols=True, smoothing=0.1,
                   bar_format='{desc}: {n_fmt}/{total_fmt} points |{bar}| '
                              '[{elapsed}<{remaining}{postfix}]')
        bar.set_postfix_str(self._postfix(stats), refresh=False)
        return bar

    @staticmethod
    def _postfix(stats):
        return 'done %d, failed %d, cached %d' % (stats['computed'] + stats['skipped'],
                                                  stats['failed'], stats['cached'])

    def _count(self, res: PointResult, bar, stats) -> None:
        if res.reason.startswith('skipped'):
            stats['skipped'] += 1
        else:
            stats['computed'] += 1
        if not res.ok:
            stats['failed'] += 1
        if bar is not None:
            bar.set_postfix_str(self._postfix(stats), refresh=False)
            bar.update(1)

    def _run_inline(self, plan, bar, stats) -> None:
        for p in plan:
            item = p['item']
            prev = None
            for i, pt in enumerate(p['points']):
                if pt['result'] is None:
                    if isinstance(item, Task):
                        pt['result'] = run_task(item.func, pt['params'], pt['key'],
                                                pt['path'], item.label)
                    else:
                        pt['result'] = run_chain_point(item.func, pt['params'], pt['key'],
                                                       pt['path'], prev, item.seed,
                                                       item.stop_after, label=item.label)
                    self._count(pt['result'], bar, stats)
                prev = pt['result']

    def start(self):
        """Start (or connect to) the cluster and warm its workers; returns the client."""
        if self.client is not None:
            return self.client
        import logging
        from distributed import Client, LocalCluster
        if self.scheduler == 'local':
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None,
                                        silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        else:
            self.client = Client(self.scheduler)
        self._warm()
        return self.client

    def _warm(self) -> None:
        if not self.warmup:
            return
        client = self.client
        names = sorted(client.scheduler_info()['workers'])
        if not names:
            client.wait_for_workers(1)
            names = sorted(client.scheduler_info()['workers'])
        if self.scheduler != 'local':
            self.workers = len(names)      # what the scheduler has, not our default
        first = client.run(_warm_all, self.warmup, workers=names[:1])
        rest = client.run(_warm_all, self.warmup, workers=names[1:]) if names[1:] else {}
        self.warm_seconds = [float(v) for v in list(first.values()) + list(rest.values())]
        client.register_plugin(WarmPlugin(self.warmup), name=WarmPlugin.name)

    def _run_dask(self, plan, bar, stats) -> None:
        from distributed import as_completed
        client = self.start()
        futures = {}
        for p in plan:
            item = p['item']
            prev_future = None
            prev_result = None
            for pt in p['points']:
                if pt['result'] is not None:
                    prev_result = pt['result']
                    continue
                if isinstance(item, Task):
                    fut = client.submit(run_task, item.func, pt['params'], pt['key'],
                                        pt['path'], item.label, pure=False)
                else:
                    dep = prev_future if prev_future is not None else prev_result
                    fut = client.submit(run_chain_point, item.func, pt['params'], pt['key'],
                                        pt['path'], dep, item.seed, item.stop_after,
                                        label=item.label, pure=False)
                    prev_future = fut
                futures[fut] = pt
        try:
            for fut in as_completed(list(futures)):
                pt = futures[fut]
                try:
                    res = fut.result()
                except Exception as e:  # noqa: BLE001  (a worker died, ...)
                    res = PointResult(pt['params'], False, None, _failure_text(e),
                                      key=pt['key'], deterministic=False)
                if not res.cached and not os.path.exists(pt['path']):
                    store(pt['path'], res)         # a worker without our disk
                pt['result'] = res
                self._count(res, bar, stats)
        except BaseException:
            client.cancel(list(futures))
            raise
