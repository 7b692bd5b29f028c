"""The largest disturbance a gait survives, by bisection (pure).

A limit is one of ``KINDS``: a step down or up of the floor (metres, ``Disturbance.step``
= -x or +x) or a push forward or backward (newtons, ``Disturbance.push`` = +x or -x),
placed as the other fields of a :class:`core.disturbance.Disturbance` place it (stride,
push phase and duration).

Survived: the walk with the disturbance neither falls nor stalls (the gait watchdog's
verdicts) up to ``strides_after`` strides after the disturbance's stride. Whether it is
back on the gait by then is reported (``recovered``: the last stride's T and S within
``RECOVERY_TOL`` of the gait's) but is not part of it, so a single run with that
disturbance shows the verdict (exit 0 walked, 1 fell or stalled).

Survival is not monotone in the size of a disturbance (the passive gait of slope 2.6e-3,
K_h = 10 falls after a step of -20 mm and walks on after -50 mm), so the limit is the
edge of the interval of sizes connected to zero that are survived, as far as bisection
from zero finds it: sizes x0, 2 x0, 4 x0, ... until the first one that is not survived
(the bracket [last survived, first failed], the survived end 0 when x0 already fails),
then bisection of the bracket (no upper end when the largest allowed size is
survived) until it is narrower than the tolerance (absolute for the
steps, 0.1 mm; relative for the pushes, 1 % of the bracket's upper end). The limit is the
bracket's lower end: a size that was run and survived; the upper end was run and failed.
"""

import dataclasses
from typing import Callable, List, Optional, Tuple

from walker_sim.core.disturbance import MAX_PUSH, MAX_STEP, Disturbance

KINDS = ('step_down', 'step_up', 'push_forward', 'push_backward')
#: the first size tried, the tolerance and whether it is relative, the largest size
SETTINGS = {'step': (1e-3, 1e-4, False, MAX_STEP), 'push': (1.0, 1e-2, True, MAX_PUSH)}
#: strides after the disturbance's stride that the walk must survive
STRIDES_AFTER = 40
#: the relative distance of the last stride's T and S from the gait's for ``recovered``
RECOVERY_TOL = 0.01


def disturbance_of(kind: str, size: float, placement: Disturbance) -> Disturbance:
    """``placement`` with the step or the push of this kind and size (>= 0)."""
    if kind not in KINDS:
        raise ValueError('limit = %r; allowed: %s' % (kind, ', '.join(KINDS)))
    sign = -1.0 if kind in ('step_down', 'push_backward') else 1.0
    field = 'step' if kind.startswith('step') else 'push'
    return dataclasses.replace(placement, **{field: sign * float(size), 'rough': 0.0})


def disturbance_stride(kind: str, placement: Disturbance) -> int:
    return placement.step_at_stride if kind.startswith('step') else placement.push_at_stride


@dataclasses.dataclass
class Trial:
    size: float
    survived: bool
    reason: str
    recovered: bool


@dataclasses.dataclass
class Limit:
    kind: str
    limit: float                  # the largest size survived (m or N), the bracket's low
    bracket: Tuple[float, Optional[float]]   # (survived, failed); failed None: none found
    unit: str
    trials: List[Trial]

    def as_dict(self) -> dict:
        return {'kind': self.kind, 'limit': self.limit, 'unit': self.unit,
                'bracket': list(self.bracket),
                'trials': [dataclasses.asdict(t) for t in self.trials]}


def bisect_limit(kind: str, trial: Callable[[float], Trial], x0: float = None,
                 tol: float = None) -> Limit:
    """The limit of ``kind`` (see the module docstring); ``trial(size)`` runs one walk."""
    field = 'step' if kind.startswith('step') else 'push'
    first, default_tol, relative, largest = SETTINGS[field]
    x = first if x0 is None else float(x0)
    tol = default_tol if tol is None else float(tol)
    trials: List[Trial] = []
    lo, hi = 0.0, None
    while hi is None:
        t = trial(min(x, largest))
        trials.append(t)
        if not t.survived:
            hi = t.size
            break
        lo, x = t.size, 2.0 * x
        if lo >= largest:
            break
    while hi is not None and hi - lo > (tol * hi if relative else tol):
        t = trial(0.5 * (lo + hi))
        trials.append(t)
        if t.survived:
            lo = t.size
        else:
            hi = t.size
    return Limit(kind, lo, (lo, hi), 'm' if field == 'step' else 'N', trials)


def passive_trial(params, gait, kind: str, placement: Disturbance,
                  strides_after: int = STRIDES_AFTER) -> Callable[[float], Trial]:
    """One walk of the passive walker from its gait (``loop.disturbed.walk``)."""
    from walker_sim.loop import disturbed, stride_map
    n = disturbance_stride(kind, placement) + 1 + strides_after
    y0 = stride_map.full_state(gait.z)

    def trial(size: float) -> Trial:
        dw = disturbed.walk(params, y0, n, disturbance_of(kind, size, placement),
                            period_hint=gait.T)
        ok = dw.walks and len(dw.strides) >= n
        return Trial(size, ok, dw.reason, ok and _back(dw.strides[-1], gait.T, gait.S))
    return trial


def sampled_trial(cfg, duration: float, reference, kind: str, placement: Disturbance,
                  strides_after: int = STRIDES_AFTER) -> Callable[[float], Trial]:
    """One run of the sampled closed loop (``closed_loop.run``, warm start included) for
    ``duration`` closed-loop seconds; ``reference`` the undisturbed run's result (its last
    stride is the gait's for ``recovered``). ValueError when the reference run has fewer
    strides than the disturbance's stride + 1 + strides_after."""
    from walker_sim.loop import closed_loop as cl
    n = disturbance_stride(kind, placement) + 1 + strides_after
    if len(reference.strides) < n:
        raise ValueError('--duration %g s gives %d closed-loop strides; the limit needs %d '
                         '(the disturbance\'s stride + 1 + %d after it)'
                         % (duration, len(reference.strides), n, strides_after))
    last = reference.strides[-1]

    def trial(size: float) -> Trial:
        res = cl.run(cfg, duration, disturbance=disturbance_of(kind, size, placement))
        ok = res.walks and len(res.strides) >= n
        return Trial(size, ok, res.reason, ok and _back(res.strides[-1], last.T, last.S))
    return trial


def _back(st, T, S) -> bool:
    return abs(st.T - T) <= RECOVERY_TOL * T and abs(st.S - S) <= RECOVERY_TOL * S


def fixed_point_trial(fp, kind: str, placement: Disturbance,
                      strides_after: int = STRIDES_AFTER) -> Callable[[float], Trial]:
    """One walk of the continuous coupling from its fixed point ``fp``
    (``continuous_disturbed.run_from_fixed_point``) over the disturbance's stride + 1 +
    strides_after strides (their time on the gait, and a quarter stride)."""
    from walker_sim.loop.continuous_disturbed import run_from_fixed_point
    n = disturbance_stride(kind, placement) + 1 + strides_after
    T = fp.stride.T
    duration = (n + 0.25) * T

    def trial(size: float) -> Trial:
        res = run_from_fixed_point(fp, duration, disturbance_of(kind, size, placement))
        ok = res.walks and len(res.strides) >= n
        return Trial(size, ok, res.reason, ok and _back(res.strides[-1], T, fp.stride.S))
    return trial
