"""Parameter sweeps on Dask: every point a task, every result cached on disk.

A sweep is a list of items, each either a :class:`~walker_sim.sweep.items.Task` (one
independent point) or a :class:`~walker_sim.sweep.items.Chain` (points computed one after
another, each starting from the state the previous one left: a continuation in a
parameter). Every point becomes one task on a ``dask.distributed`` cluster; the points of
a chain are tasks that depend on their predecessor, so chains run in parallel with each
other and with the tasks::

    with Sweep('figures', workers=2) as sweep:
        gaits = sweep.map(passive_point, [{'hip_stiffness': k} for k in (0, 5, 10)])
        runs = sweep.run([Chain(attractor, [{'slope': a} for a in slopes], label='up'),
                          Task(locate_pitchfork, {'tol': 1e-8})])

What a point function is and does: :mod:`walker_sim.sweep.items`. Each point's result is
cached under a key that covers its parameters and the code it depends on
(:mod:`walker_sim.sweep.cache`); files are written by the worker as soon as the point
finishes (:mod:`walker_sim.sweep.worker`; by the client if the worker's disk is not the
client's), so a run stopped by Ctrl-C and started again, or a rerun, computes only what
is not there. A sweep that finds everything cached does not start a cluster at all.

Cluster: ``scheduler='local'`` starts a ``LocalCluster`` of ``workers`` processes with one
thread each (default: the cores this process may use); an address (``tcp://HOST:8786``)
connects to a running scheduler; ``'inline'`` computes in this process, in order (no Dask,
for debugging). Before any task, every worker runs the warm-up functions (default
:func:`~walker_sim.sweep.worker.warm_walker`: loads or compiles the numba kernels): first
one worker alone, so that numba's on-disk cache is written by one process, then all the
others together (they only read it); a worker plugin warms workers that join later.
Progress: a tqdm bar on stderr with points done, failed, cached and the time left.
"""

import os
import sys
from typing import Callable, Dict, List, Optional, Sequence

from walker_sim.sweep.cache import (cache_path, code_version, fingerprint, func_name,
                                    load_cached, point_key, store)
from walker_sim.sweep.items import Chain, Item, PointResult, Task
from walker_sim.sweep.worker import (WarmPlugin, failure_text, run_chain_point, run_task,
                                     stop_heartbeat, warm_all, warm_walker)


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
        """Close the client, then our LocalCluster. Its workers' heartbeats are stopped
        first: when the cluster closes a worker, the scheduler drops that worker's
        connections, and a heartbeat in flight then failed with a CommClosedError that
        the worker printed as a traceback (a loaded host widens that window)."""
        if self.client is not None:
            try:
                if self.cluster is not None:
                    self._quiet_workers()
                self.client.close()
            finally:
                self.client = None
        if self.cluster is not None:
            try:
                self.cluster.close()
            finally:
                self.cluster = None

    def _quiet_workers(self) -> None:
        """Stop every worker's heartbeat (they close right after); a worker that is gone
        already (it died, the connection broke) has nothing to stop."""
        try:
            self.client.run(stop_heartbeat)
        except (OSError, TimeoutError):
            pass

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
            # (the scheduler serves HTTP even without a dashboard: on a free port, so that
            # a second sweep on the host, or anything on dask's 8787, gives no warning)
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                        processes=True, dashboard_address=':0',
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
        first = client.run(warm_all, self.warmup, workers=names[:1])
        rest = client.run(warm_all, self.warmup, workers=names[1:]) if names[1:] else {}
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
                    res = PointResult(pt['params'], False, None, failure_text(e),
                                      key=pt['key'], deterministic=False)
                if not res.cached and not os.path.exists(pt['path']):
                    store(pt['path'], res)         # a worker without our disk
                pt['result'] = res
                self._count(res, bar, stats)
        except BaseException:
            client.cancel(list(futures))
            raise
