"""The realtime loop's timing, period by period, and its summary statistics (pure: numpy).

walker_sim, asked to (``timing_file``), keeps for every period k: how late its loop woke up
to publish the sample of t_k (against the wall-clock schedule t0 + k h / speed_factor), and
for each leg the latencies of the command it applied (``command_buffer.Latency``: sample
published -> received by the CPG, command published -> received by the walker, and the
round trip) and whether it was fresh or held (a deadline miss). Preallocated arrays, one
store per value per period, written to an ``.npz`` when the node ends; the benchmark
(``bench.realtime``) summarises them with :func:`summary`. The parameter that asks
for the record is :class:`LoopTimingOptions`; :func:`recorder` makes it (or :class:`NoTiming`).

Times are in seconds; NaN where nothing was measured (a held command, a command of the
defined history, the first sample).
"""

import dataclasses
import math
import sys
from typing import Dict, Sequence

import numpy as np

from cpgwalk_common.schema import param, validate

#: the iRobot ros2-performance thresholds, as fractions of the period
LATE_FRACTION = 0.2           # late: latency above 20 % of the period
TOO_LATE_FRACTION = 1.0       # too late: above one period
PERCENTILES = (50.0, 99.0, 99.9)
FIELDS = ('wake', 'round_trip_right', 'round_trip_left', 'state_right', 'state_left',
          'command_right', 'command_left')


class LoopTiming:
    """Per-period timing of ``capacity`` periods (0 .. capacity-1); later ones are not
    kept (counted in ``dropped``)."""

    def __init__(self, capacity: int):
        n = int(capacity)
        if n < 1:
            raise ValueError('capacity = %r periods; allowed: at least 1' % (capacity,))
        self.data = {f: np.full(n, np.nan, dtype=np.float32) for f in FIELDS}
        self.fresh = np.zeros((n, 2), dtype=np.int8)     # right, left; -1: not applied yet
        self.fresh[:] = -1
        self.capacity = n
        self.dropped = 0
        self.last = -1
        # applied() runs every period: its arrays looked up once
        self._legs = tuple((self.data['round_trip_' + leg], self.data['state_' + leg],
                            self.data['command_' + leg], i)
                           for i, leg in enumerate(('right', 'left')))

    def wake(self, k: int, late: float) -> None:
        """The loop published the sample of period k ``late`` seconds after its time."""
        if 0 <= k < self.capacity:
            self.data['wake'][k] = late

    def applied(self, k: int, right, left) -> None:
        """The commands (``command_buffer.Applied``) applied over period k."""
        if not 0 <= k < self.capacity:
            self.dropped += 1
            return
        for (rt, st, cm, i), a in zip(self._legs, (right, left)):
            lat = a.latency
            rt[k] = lat.round_trip
            st[k] = lat.state
            cm[k] = lat.command
            self.fresh[k, i] = 1 if a.fresh else 0
        if k > self.last:
            self.last = k

    def arrays(self) -> Dict[str, np.ndarray]:
        n = self.last + 1
        out = {f: v[:n] for f, v in self.data.items()}
        out['fresh'] = self.fresh[:n]
        out['dropped'] = np.array(self.dropped)
        return out

    def save(self, path: str, **meta) -> None:
        """Write the arrays (and ``meta`` scalars such as the period) to ``path`` (.npz)."""
        arrays = self.arrays()
        arrays.update({k: np.array(v) for k, v in meta.items()})
        np.savez(path, **arrays)


def summary(values: Sequence[float], period: float) -> dict:
    """p50, p99, p99.9 and max [s] of the finite ``values``, and the ros2-performance
    counts: ``late`` (above 20 % of ``period``) and ``too_late`` (above one period)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    out = {'n': int(v.size)}
    if v.size == 0:
        out.update({'p50': math.nan, 'p99': math.nan, 'p99.9': math.nan, 'max': math.nan,
                    'late': 0, 'too_late': 0})
        return out
    for q in PERCENTILES:
        out['p%g' % q] = float(np.percentile(v, q))
    out['max'] = float(v.max())
    out['late'] = int(np.count_nonzero(v > LATE_FRACTION * period))
    out['too_late'] = int(np.count_nonzero(v > TOO_LATE_FRACTION * period))
    return out


def histogram_summary(counts: Sequence[int], bin_width: float, overflow: int,
                      maximum: float, period: float) -> dict:
    """The same statistics from a histogram of ``counts`` per bin of ``bin_width`` [s]
    (bin i holds [i w, (i+1) w); cyclictest's -h), ``overflow`` samples beyond the last
    bin and the measured ``maximum`` [s]. A percentile is its bin's upper edge (an
    overflowing one: the maximum)."""
    c = np.asarray(counts, dtype=np.int64)
    total = int(c.sum()) + int(overflow)
    out = {'n': total}
    if total == 0:
        out.update({'p50': math.nan, 'p99': math.nan, 'p99.9': math.nan, 'max': math.nan,
                    'late': 0, 'too_late': 0})
        return out
    cum = np.cumsum(c)
    for q in PERCENTILES:
        rank = q / 100.0 * total
        i = int(np.searchsorted(cum, rank, side='left'))
        out['p%g' % q] = (i + 1) * bin_width if i < c.size else float(maximum)
    out['max'] = float(maximum)
    edges = (np.arange(c.size) + 1) * bin_width      # a bin counts as late when all of it is
    out['late'] = int(c[edges - bin_width >= LATE_FRACTION * period].sum()) + int(overflow)
    out['too_late'] = int(c[edges - bin_width >= TOO_LATE_FRACTION * period].sum()) + (
        int(overflow) if (c.size * bin_width) >= TOO_LATE_FRACTION * period else 0)
    return out

#: the longest record kept: 20 minutes at 1 kHz (7 float32 and 2 int8 a period, 37 MB)
MAX_PERIODS = 1_200_000


@dataclasses.dataclass(frozen=True)
class LoopTimingOptions:
    """walker_sim's timing record (read-only)."""

    timing_file: str = param('', '-', 'Write the loop\'s per-period timing (how late each '
                             'sample went out against the wall-clock schedule, each leg\'s '
                             'latencies, fresh or held) to this .npz file when the node '
                             'ends; empty: not kept.')

    def __post_init__(self):
        validate(self)


class NoTiming:
    """The recorder when none is asked for: keeps nothing."""

    def wake(self, k, late):
        pass

    def applied(self, k, right, left):
        pass

    def save(self, path, **meta):
        pass


def save(rec, path: str, **meta) -> None:
    """Write the record ``rec`` to ``path`` if one was asked for; a file that cannot be
    written is one error line on stderr (the run's results stand)."""
    if not path:
        return
    try:
        rec.save(path, **meta)
    except OSError as e:
        print('walker_sim: error: timing_file %s could not be written: %s' % (path, e),
              file=sys.stderr, flush=True)


def recorder(opts: LoopTimingOptions, periods):
    """A LoopTiming for ``periods`` periods (None: as many as allowed), or NoTiming."""
    if not opts.timing_file:
        return NoTiming()
    n = MAX_PERIODS if periods is None else min(int(periods), MAX_PERIODS)
    return LoopTiming(max(n, 1))
