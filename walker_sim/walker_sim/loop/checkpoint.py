"""Many disturbed walks of the sampled loop from one undisturbed run (pure).

A disturbance at stride N of a sampled closed-loop run (``loop.sampled``) changes nothing
before stride N's section crossing: the walk up to it is the undisturbed run's. A
:class:`Checkpoint` runs the undisturbed loop once (warm start included) to just after
stride N - 1's crossing and keeps the compiled loop there
(``sampled.CompiledLoop``); each walk continues a copy of it with its own disturbance.
For a step or a push at stride >= N a walk computes what ``run_sampled(cfg, duration,
disturbance=...)`` computes over the same strides, to the bit
(``tests/test_sampled_resume.py``), in the time of the strides after the checkpoint.

Rough ground is different: ``Disturbance.rough`` draws a level for every footfall from the
first, so from the checkpoint it is the walk on rough ground *from stride N - 1 on*
(the seed's draws from the first footfall after the checkpoint), the sampled loop's
version of a walk from the gait as ``first_passage.coupled_passage`` walks the continuous
coupling from its fixed point; no ``cpgwalk closed-loop`` run computes it.
"""

import numpy as np

from walker_sim.core.disturbance import Disturbance
from walker_sim.loop import first_passage as fpt
from walker_sim.loop import limits
from walker_sim.loop.config import LoopConfig, LoopResult
from walker_sim.loop.sampled import start_compiled

#: closed-loop seconds the undisturbed run may take per stride before the checkpoint
#: (a run slower than this has no gait to disturb)
SECONDS_PER_STRIDE = 2.0


class NoGait(ValueError):
    """The undisturbed run falls or stalls before the checkpoint."""


class Checkpoint:
    """The undisturbed sampled loop of ``cfg`` stopped just after the crossing that
    begins stride ``at_stride`` - 1: :attr:`strides` are the strides 0 to at_stride - 2,
    :attr:`gait` the last of them (the gait's T, S, E_exp, eta as the loop has it when
    the disturbance comes). A walk survives when it has its strides within twice their
    time on the gait."""

    def __init__(self, cfg: LoopConfig, at_stride: int, y0=None):
        if at_stride < 2:
            raise ValueError('at_stride = %d; allowed: >= 2' % at_stride)
        self.cfg = cfg
        self.at_stride = int(at_stride)
        loop = start_compiled(cfg, SECONDS_PER_STRIDE * at_stride, Disturbance(), y0=y0)
        loop.advance(until=lambda lp: len(lp.run.tracker.strides) >= at_stride - 1)
        res = loop.result()
        if not res.walks or len(res.strides) < at_stride - 1:
            raise NoGait('the undisturbed loop does not reach stride %d (%s)'
                         % (at_stride, res.reason or 'too slow'))
        self.loop = loop
        self.t = loop.integ.t
        self.strides = res.strides
        self.gait = res.strides[-1]

    def walk(self, dist: Disturbance, strides: int) -> LoopResult:
        """The walk with ``dist`` (its steps and pushes at stride >= at_stride; rough
        ground from the checkpoint) until ``strides`` strides since the loop closed, a
        fall or a stall; its result (strides from the first closed-loop one)."""
        for size, field, at in ((dist.step, 'step_at_stride', dist.step_at_stride),
                                (dist.push, 'push_at_stride', dist.push_at_stride)):
            if size != 0.0 and at < self.at_stride:
                raise ValueError('%s = %d is before the checkpoint\'s stride %d'
                                 % (field, at, self.at_stride))
        lp = self.loop.copy()
        lp.dist.sched.dist = dist
        if dist.rough > 0.0:
            lp.dist.sched.rng = np.random.default_rng(dist.seed)
        todo = max(1, strides - len(self.strides))
        lp.n_total = lp.kk + int(round(2.0 * (todo + 1) * self.gait.T
                                       / self.cfg.control_period))
        lp.advance(until=lambda l: len(l.run.tracker.strides) >= strides)
        return lp.result()

    def steps_since(self, res: LoopResult) -> int:
        """Steps (heel strike to heel strike) of a walk's result after the checkpoint."""
        return sum(1 for s in (res.steps or []) if s.t_start >= self.t)

    # -- the robustness metrics from the checkpoint ------------------------------------------
    def trial(self, kind: str, placement: Disturbance, strides_after: int):
        """``limits.bisect_limit``'s trial: a walk with the disturbance of ``kind`` at
        ``placement``'s stride (which must be ``at_stride``), survived when it walks
        ``strides_after`` strides after that stride."""
        if limits.disturbance_stride(kind, placement) != self.at_stride:
            raise ValueError('the disturbance is at stride %d, the checkpoint at %d'
                             % (limits.disturbance_stride(kind, placement), self.at_stride))
        n = self.at_stride + 1 + strides_after
        g, tol = self.gait, limits.RECOVERY_TOL

        def trial(size: float) -> limits.Trial:
            res = self.walk(limits.disturbance_of(kind, size, placement), n)
            ok = res.walks and len(res.strides) >= n
            last = res.strides[-1] if ok else None
            back = ok and abs(last.T - g.T) <= tol * g.T and abs(last.S - g.S) <= tol * g.S
            return limits.Trial(size, ok, res.reason, back)
        return trial

    def passage(self, sigma: float, seed: int, cap: int) -> fpt.Passage:
        """A walk on rough ground of ``sigma`` from the checkpoint to a fall or ``cap``
        steps."""
        res = self.walk(Disturbance(rough=float(sigma), seed=int(seed)),
                        len(self.strides) + cap // 2 + 2)
        return fpt.passage(self.steps_since(res), not res.walks, cap, res.reason)

    def recovery(self, step: float, strides_after: int) -> fpt.Recovery:
        """Recovery after a floor step of ``step`` at ``at_stride`` (``first_passage``;
        the gait is :attr:`gait`). ValueError when the walk falls."""
        dist = Disturbance(step=float(step), step_at_stride=self.at_stride)
        res = self.walk(dist, self.at_stride + 1 + strides_after)
        if not res.walks:
            raise ValueError('fell after the step of %g m: %s' % (step, res.reason))
        g = self.gait
        return fpt.recovery(res.strides, self.at_stride, g.T, g.S, g.E_exp,
                            self.cfg.walker.total_mass)
