"""What a sweep is made of: its items (:class:`Task`, :class:`Chain`), the result of one
point (:class:`PointResult`) and the exception a point function raises for an outcome
that is not a result (:class:`PointFailure`).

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
"""

import dataclasses
from typing import Any, Callable, List, Union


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
    cpu_seconds: float = 0.0   # CPU time of that computation on its worker [s]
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
