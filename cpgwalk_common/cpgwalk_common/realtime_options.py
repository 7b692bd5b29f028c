"""Realtime settings every node of the graph declares, as a core schema (pure: no ROS import).

The node applies them itself once it is built (``cpgwalk_common.realtime``): a
SCHED_FIFO priority, memory locking, a CPU set, and garbage collection kept out of the
callbacks. All are off by default (normal scheduling, Python's automatic collection) except
the collector's timer, which costs nothing and removes the long collections (README:
"Deploying", "Realtime"). Kept apart from the nodes so that `cpgwalk run` can check a
``--set`` of them against this schema without starting ROS.
"""

import dataclasses
from typing import Tuple

from cpgwalk_common.schema import param, validate

#: the highest CPU number a list may name (Linux's default CONFIG_NR_CPUS is far below)
MAX_CPU = 4095


def parse_cpu_list(text: str) -> Tuple[int, ...]:
    """CPUs of a list as taskset and /sys/devices/system/cpu print it: ``'1'``,
    ``'0,2'``, ``'0-3,6'``; ``''`` is no restriction (an empty tuple).

    :raises ValueError: saying which item is wrong and what is allowed.
    """
    text = text.strip()
    if not text:
        return ()
    cpus = set()
    for item in text.split(','):
        item = item.strip()
        lo, sep, hi = item.partition('-')
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            a = b = -1
        if not (0 <= a <= b <= MAX_CPU):
            raise ValueError('cpu_affinity = %r: %r is not a CPU number or range; allowed: '
                             'CPU numbers 0 to %d and ranges a-b (a <= b) joined by commas, '
                             'e.g. "1" or "0,2-3", or empty (all CPUs)'
                             % (text, item, MAX_CPU))
        cpus.update(range(a, b + 1))
    return tuple(sorted(cpus))


def cpu_list_text(value):
    """A CPU list in any form a parameter can hold it, as its text: 1 -> '1', [0, 2] ->
    '0,2', '[0, 2]' -> '0, 2'; a string is kept once :func:`parse_cpu_list` accepts it
    (ValueError if not);
    anything else is returned as it is (and refused as not a string)."""
    if isinstance(value, str):
        text = value.strip()
        if text.startswith('[') and text.endswith(']'):     # '[0, 1]' as a --set gives it
            text = text[1:-1]
        parse_cpu_list(text)
        return text
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (list, tuple)) and all(
            isinstance(v, int) and not isinstance(v, bool) for v in value):
        return ','.join(str(v) for v in value)
    return value


@dataclasses.dataclass(frozen=True)
class RealtimeOptions:
    """The node's realtime settings (read-only: applied once, after start-up)."""

    rt_priority: int = param(0, '-', 'SCHED_FIFO priority of the node\'s threads (the loop '
                             'thread, which runs the executor and every callback, and the '
                             'middleware threads that deliver its messages); 0: normal '
                             'scheduling (SCHED_OTHER).', 0, 99)
    lock_memory: bool = param(False, '-', 'Lock the process\'s memory, present and future '
                              '(mlockall): no page is swapped out or reclaimed under the '
                              'loop.')
    cpu_affinity: str = param('', '-', 'CPUs the node\'s threads may run on, listed as '
                              'taskset does ("1", "0,2-3"; also an integer or an integer '
                              'array); empty: all CPUs.', convert=cpu_list_text)
    gc_period: float = param(1.0, 's', 'Garbage collection: > 0: after start-up the objects '
                             'are frozen (gc.freeze), automatic collection is off and a '
                             'collection runs every gc_period seconds from a timer, between '
                             'callbacks (the young generations; every 60th a full one); 0: '
                             'Python\'s automatic collection, which may pause any '
                             'callback.', 0.0, 3600.0)

    def __post_init__(self):
        validate(self)
        parse_cpu_list(self.cpu_affinity)

    @property
    def cpus(self) -> Tuple[int, ...]:
        return parse_cpu_list(self.cpu_affinity)
