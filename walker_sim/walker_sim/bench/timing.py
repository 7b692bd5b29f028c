"""The timing loop of the CPU-time benchmarks (`cpgwalk bench --passive`, `cpgwalk bench
robustness`): the best CPU time of this process over a few repeats.

CPU time (``time.process_time``), not wall time: on a shared machine a process may get a
fraction of a core, and its wall time then says more about the others' load than about
the code measured. The best of the repeats, since load only ever adds time. (The wall-time
benchmarks, ``bench.integrator`` against scipy and ``bench.closed_loop``, measure
something else, a whole command as a user waits for it, and keep their own loops.)
"""

import time


def best_cpu(fn, repeats: int, setup=None):
    """(the best CPU seconds of ``repeats`` calls, the last call's value).

    :param fn: what is timed; called with no argument, or with ``setup()``'s value.
    :param setup: called before each repeat, untimed (a fresh integrator, say).
    """
    best, value = float('inf'), None
    for _ in range(repeats):
        args = () if setup is None else (setup(),)
        t0 = time.process_time()
        value = fn(*args)
        best = min(best, time.process_time() - t0)
    return best, value
