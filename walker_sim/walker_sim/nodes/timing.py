"""walker_sim's per-period timing record, asked for by a parameter (no ROS import).

``timing_file`` non-empty: walker_sim keeps a ``core.loop_timing.LoopTiming`` of its run
(at most :data:`MAX_PERIODS` periods, the rest only counted) and writes it there when it
ends; the realtime benchmark reads it. Empty (the default): a recorder that keeps nothing.
"""

import dataclasses
import sys

from cpg_controller.core.parameters import param, validate
from walker_sim.core.loop_timing import LoopTiming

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
