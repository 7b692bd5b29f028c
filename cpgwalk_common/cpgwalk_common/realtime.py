"""Realtime settings a node applies to its own process: the host's part (pure: os calls and
ctypes; the node side is :mod:`cpgwalk_common.ros.realtime`).

Every node of the workspace declares ``cpgwalk_common.realtime_options.RealtimeOptions`` and
``node_main.run_node`` applies them once the node is built (its start-up work, such as the
walker's compile and warm start, done) and its executor exists, just before it spins:

* ``rt_priority`` > 0: SCHED_FIFO at that priority for every thread the process has then.
  The loop thread is the main thread: it runs the executor, so every callback and, in
  walker_sim, the paced loop itself. The middleware's threads (Fast DDS's shared-memory and
  UDP receivers, its event thread) are included on purpose: they hand each message to the
  executor, and a receiver left at normal priority delays the loop as much as a loop
  thread left there. Left out: the threads of :data:`NORMAL_PRIORITY_THREADS` (Fast DDS's
  resend thread), which stay at normal scheduling. Threads started later inherit the
  policy of the thread that starts them.
  Before that, the process's RLIMIT_RTTIME is set to :data:`RT_CPU_LIMIT` (soft; the hard
  limit :data:`RT_CPU_KILL`): a thread at SCHED_FIFO that runs that long without one
  blocking system call ends the node (SIGXCPU, then SIGKILL), instead of holding a core
  against everything below its priority for good. Every loop thread sleeps each period;
  a thread that does not is a runaway, as Fast DDS's asynchronous writer thread was once
  in the split-host cut test (12 minutes at 93 % of a core, no system call, the host's
  other processes starved).
* ``cpu_affinity``: the same threads restricted to those CPUs.
* ``lock_memory``: ``mlockall(MCL_CURRENT | MCL_FUTURE)``.
* ``gc_period`` > 0: one full collection, then ``gc.freeze()`` (the start-up objects are
  never scanned again), automatic collection off, and a full collection every
  ``gc_period`` seconds from a timer of the node's executor (the young generations; every
  60th time all of them), so it runs between callbacks
  (in walker_sim: in the wait before the next period), never inside one. How long each
  took is measured and logged when the node ends.

When the host refuses a setting (no permission, no such CPU, not enough lockable memory),
the node logs a warning naming the setting and the reason, reports it on /diagnostics
(WARN), and goes on without it.
"""

import ctypes
import dataclasses
import errno
import os
from typing import Callable, List, Sequence

from cpgwalk_common.schema import specs
from cpgwalk_common.realtime_options import RealtimeOptions

MCL_CURRENT = 1
MCL_FUTURE = 2
#: [s] of CPU a SCHED_FIFO thread may run without blocking before the kernel sends
#: SIGXCPU (RLIMIT_RTTIME, soft): far above any start-up work done at that priority (a
#: lifecycle configure compiling the bound integrator: about 5 s)
RT_CPU_LIMIT = 20.0
RT_CPU_KILL = 25.0      # [s] the hard limit: SIGKILL
#: threads (by the start of their name) left at normal scheduling by ``rt_priority``: Fast
#: DDS's sender thread of the participant's flow controllers, which with rmw_fastrtps's
#: synchronous publication (Jazzy's default) sends no new sample, only the resends of
#: reliable writers and the history a late-joining reader is owed. At SCHED_FIFO it spun
#: for minutes without a system call after a link cut (the split-host test), holding its
#: core against every other thread of its priority; at normal scheduling it cannot
NORMAL_PRIORITY_THREADS = ('dds.asyn',)


@dataclasses.dataclass(frozen=True)
class Setting:
    """How one realtime setting went: ``ok`` False means the host refused it."""

    name: str
    ok: bool
    detail: str


class HostOps:
    """The operating-system calls the settings need (Linux); tests substitute their own."""

    def thread_ids(self) -> List[int]:
        return sorted(int(t) for t in os.listdir('/proc/self/task'))

    def thread_name(self, tid: int) -> str:
        """The thread's name (its comm, as ps -L shows it); '' once it has ended."""
        try:
            with open('/proc/self/task/%d/comm' % tid) as fh:
                return fh.read().strip()
        except OSError:
            return ''

    def set_fifo(self, tid: int, priority: int) -> None:
        os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))

    def limit_rt_cpu(self, soft_s: float, hard_s: float) -> None:
        import resource
        resource.setrlimit(resource.RLIMIT_RTTIME, (int(soft_s * 1e6), int(hard_s * 1e6)))

    def set_affinity(self, tid: int, cpus: Sequence[int]) -> None:
        os.sched_setaffinity(tid, cpus)

    def lock_all(self) -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            e = ctypes.get_errno()
            raise OSError(e, os.strerror(e))

    def locked_kib(self) -> int:
        try:
            with open('/proc/self/status') as fh:
                for line in fh:
                    if line.startswith('VmLck:'):
                        return int(line.split()[1])
        except (OSError, ValueError, IndexError):
            pass
        return -1


def _why(e: OSError) -> str:
    name = errno.errorcode.get(e.errno, '') if e.errno else ''
    return '%s%s' % ('%s: ' % name if name else '', e.strerror or e)


def _each_thread(ops: HostOps, call: Callable[[int], None], tids=None):
    """call(tid) for every thread (or those of ``tids``); (threads done, first refusal or
    None). A thread that ended meanwhile does not count."""
    done, refused = 0, None
    for tid in ops.thread_ids() if tids is None else tids:
        try:
            call(tid)
            done += 1
        except ProcessLookupError:
            continue
        except OSError as e:
            refused = refused or e
    return done, refused


def _fifo_threads(ops: HostOps):
    """(the threads rt_priority moves to SCHED_FIFO, the names of those it leaves)."""
    fifo, kept = [], set()
    for tid in ops.thread_ids():
        name = ops.thread_name(tid)
        if name.startswith(NORMAL_PRIORITY_THREADS):
            kept.add(name)
        else:
            fifo.append(tid)
    return fifo, kept


def apply_host(opts: RealtimeOptions, ops: HostOps = None) -> List[Setting]:
    """Apply the process-wide settings of ``opts`` (priority, affinity, memory lock);
    one :class:`Setting` for each one asked for. Never raises for a refusal."""
    ops = ops or HostOps()
    out = []
    if opts.cpus:
        done, e = _each_thread(ops, lambda t: ops.set_affinity(t, opts.cpus))
        out.append(Setting('cpu_affinity', e is None,
                           'CPUs %s for %d threads' % (opts.cpu_affinity, done) if e is None
                           else 'CPUs %s refused by the host (%s)' % (opts.cpu_affinity,
                                                                      _why(e))))
    if opts.rt_priority > 0:
        try:
            ops.limit_rt_cpu(RT_CPU_LIMIT, RT_CPU_KILL)
            notes = '; a thread %g s at it without blocking ends the node' % RT_CPU_LIMIT
        except (OSError, ValueError) as e:
            notes = '; RLIMIT_RTTIME refused (%s): no bound on a runaway thread' % e
        fifo, kept = _fifo_threads(ops)
        done, e = _each_thread(ops, lambda t: ops.set_fifo(t, opts.rt_priority), fifo)
        if kept:
            notes += '; %s kept at normal scheduling (resends only)' % ', '.join(sorted(kept))
        if e is None:
            out.append(Setting('rt_priority', True, 'SCHED_FIFO priority %d for %d threads%s'
                               % (opts.rt_priority, done, notes)))
        else:
            out.append(Setting('rt_priority', False, 'SCHED_FIFO priority %d refused by the '
                               'host (%s)%s; normal scheduling' % (
                                   opts.rt_priority, _why(e),
                                   ' after %d threads' % done if done else '')))
    if opts.lock_memory:
        try:
            ops.lock_all()
            out.append(Setting('lock_memory', True, 'memory locked (%d MiB now)'
                               % (ops.locked_kib() // 1024)))
        except OSError as e:
            out.append(Setting('lock_memory', False, 'mlockall refused by the host (%s); '
                               'memory not locked' % _why(e)))
    return out


def owns_all(params) -> bool:
    """Whether every parameter of a set request is one of the realtime settings (which a
    node's own on-set callback sees when they are declared, and leaves alone)."""
    names = {s.name for s in specs(RealtimeOptions)}
    return all(p.name in names for p in params)
