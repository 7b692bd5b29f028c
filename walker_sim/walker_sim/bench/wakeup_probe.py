"""The host's own wake-up latency, when cyclictest (Debian: rt-tests) is not installed.

One thread at SCHED_FIFO ``--priority`` (memory locked) sleeps to absolute times
t0 + i * interval on CLOCK_MONOTONIC (``clock_nanosleep(TIMER_ABSTIME)``, as cyclictest
does) and records how late it woke each time; the overshoots [s] go to an ``.npz``. It runs
in its own process, so no other Python thread holds the interpreter lock. The Python calls
around the sleep add a few microseconds that cyclictest (C) does not have: the probe's
figures are an upper bound of the host's.

    python -m walker_sim.bench.wakeup_probe --priority 80 --duration 60 --out probe.npz
"""

import argparse
import ctypes
import os
import signal
import sys
import time

import numpy as np

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


def measure(interval: float, duration: float, stop=lambda: False) -> np.ndarray:
    """Overshoots [s] of ``duration / interval`` absolute sleeps of ``interval`` [s]."""
    libc = ctypes.CDLL(None, use_errno=True)
    sleep = libc.clock_nanosleep
    n = int(round(duration / interval))
    out = np.full(n, np.nan, dtype=np.float64)
    step = int(round(interval * 1e9))
    ts = _Timespec()
    now = time.clock_gettime_ns
    target = now(time.CLOCK_MONOTONIC) + step
    for i in range(n):
        ts.tv_sec, ts.tv_nsec = divmod(target, 1_000_000_000)
        sleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None)
        out[i] = (now(time.CLOCK_MONOTONIC) - target) * 1e-9
        target += step
        if stop():
            return out[:i + 1]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='wakeup_probe', description=__doc__.split('\n\n')[0])
    ap.add_argument('--priority', type=int, default=0, help='SCHED_FIFO priority (0: none)')
    ap.add_argument('--interval', type=float, default=1e-3, help='[s] (default 1 ms)')
    ap.add_argument('--duration', type=float, required=True, help='[s]')
    ap.add_argument('--out', required=True, help='the .npz to write')
    a = ap.parse_args(argv)
    refused = []
    if a.priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.priority))
        except OSError as e:
            refused.append('SCHED_FIFO %d: %s' % (a.priority, e.strerror))
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(3) != 0:
        refused.append('mlockall: %s' % os.strerror(ctypes.get_errno()))
    for r in refused:
        print('wakeup_probe: refused by the host: %s' % r, file=sys.stderr)
    stopped = []
    signal.signal(signal.SIGINT, lambda *_: stopped.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stopped.append(1))
    lat = measure(a.interval, a.duration, stop=lambda: bool(stopped))
    np.savez(a.out, wake=lat, interval=np.array(a.interval),
             priority=np.array(a.priority if not refused else 0))
    return 0


if __name__ == '__main__':
    sys.exit(main())
