"""The walker driven by two CPGs, offline (pure): one entry point for both couplings.

* ``sampled`` (``loop.sampled``): what the node graph computes, period by period, with the
  feedback delay as an N-sample pipeline.
* ``continuous`` (``loop.continuous``): the paper's model, walker and CPGs as one stiff DDE;
  with a disturbance or the steps asked for, ``loop.continuous_disturbed``.

Both start from the warm start (``loop.warm_start``) and report strides, the watchdog's
verdict and optionally a trace in a :class:`LoopResult` (``loop.config``).
"""

from walker_sim.core.disturbance import Disturbance
from walker_sim.loop.config import COUPLINGS, LoopConfig, LoopResult  # noqa: F401
from walker_sim.loop.continuous import run_continuous
from walker_sim.loop.sampled import run_sampled
from walker_sim.loop.warm_start import initial_walker_state  # noqa: F401


def run(cfg: LoopConfig, duration: float, **kw) -> LoopResult:
    """Run the configured coupling for ``duration`` seconds after the warm start."""
    if cfg.coupling == 'sampled':
        return run_sampled(cfg, duration, **kw)
    dist = kw.pop('disturbance', None)
    steps = kw.pop('steps', False)
    if dist is not None or steps:
        from walker_sim.loop.continuous_disturbed import run_continuous_disturbed
        if kw.pop('trace', False):
            raise ValueError('the continuous coupling has no trace with a disturbance')
        return run_continuous_disturbed(cfg, duration, dist or Disturbance(), **kw)
    return run_continuous(cfg, duration, **kw)
