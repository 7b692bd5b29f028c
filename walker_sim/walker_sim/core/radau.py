"""A model-agnostic Radau IIA (order 5) integrator with located switches and dense output.

Pure Python front end over the compiled kernels in ``radau_kernels.py`` (imported on first
use, so importing this module compiles nothing). The reasons for the method are in that
module's docstring and in the README's design section.

Usage::

    integ = Radau(model, rtol=1e-8)
    integ.reset(0.0, y0, p)
    res = integ.advance(t_end, p, max_records=1)

``model`` is any object with the attributes ``rhs``, ``events``, ``mode_key`` (compiled
functions with the signatures in ``radau_kernels``), ``n_state``, ``n_dyn`` (states that
feed back into the dynamics; the rest are quadratures), ``n_err`` (states in the error
norm), ``event_kind`` and ``event_dir`` (int arrays, see :func:`radau_kernels.integrate`)
and ``atol`` (absolute tolerance per state, scaled by ``rtol``); optionally ``jacobian``
(compiled, ``radau_kernels.JAC_SIG``: d rhs / d y for the frozen signs) for
``Radau(analytic_jac=True)``, and ``integrate_jac`` (the integrator with it bound, for
``bound=True``).

Compiled drivers that run many periods or chunks without returning to Python (the closed
loop's ``sampled_kernels.run_periods`` and ``coupled_kernels.run_chunks``) call the same
``radau_kernels.integrate`` on this object's arrays; they get them from the public
:meth:`Radau.kernel_args` and :meth:`Radau.log_args`, and read what happened back through
:meth:`Radau.recorded_events`. Status codes are in ``radau_status``. Those drivers call
``integrate``, whose Jacobian is by forward differences: ``analytic_jac`` applies to
:meth:`Radau.advance` and :meth:`Radau.advance_period` only.
"""

import contextlib
import dataclasses
from typing import Optional, Tuple

import numpy as np

from walker_sim.core import radau_status
from walker_sim.core.radau_status import STATUS_TEXT  # noqa: F401  (re-exported)

def kernels():
    """The compiled kernel module (first call compiles or loads the on-disk cache)."""
    from walker_sim.core import radau_kernels
    _memoize_function_addresses()
    return radau_kernels


_ADDRESSES_MEMOIZED = False


def _memoize_function_addresses() -> None:
    """Make numba look up a first-class function's compiled address once per process.

    ``radau_kernels.integrate`` takes the model's functions as first-class function
    arguments (which is what lets numba cache it on disk). Each call from Python unboxes
    them, and numba's unboxing asks ``numba.experimental.function_type`` for the address
    of the function's compiled wrapper and entry point (``_get_wrapper_address``,
    ``_get_jit_address``, looked up by name on every call): a compile-result lookup and an
    LLVM symbol search each time, most of the cost of a short call. The answer for one
    (function, signature) never changes once compiled, so a memo keyed by the two objects'
    identities (held, so the identities stay theirs) returns the same addresses. Nothing
    else changes: the same compiled code runs. Without those two names (another numba
    version) this does nothing and calls cost what they did."""
    global _ADDRESSES_MEMOIZED
    if _ADDRESSES_MEMOIZED:
        return
    _ADDRESSES_MEMOIZED = True
    try:
        import numba.experimental.function_type as ft
        originals = ft._get_wrapper_address, ft._get_jit_address
    except (ImportError, AttributeError):
        return

    def memoized(lookup):
        memo = {}

        def address(func, sig):
            key = (id(func), id(sig))
            hit = memo.get(key)
            if hit is None or hit[0] is not func or hit[1] is not sig:
                hit = memo[key] = (func, sig, lookup(func, sig))
            return hit[2]
        address.original = lookup
        return address
    ft._get_wrapper_address, ft._get_jit_address = (memoized(f) for f in originals)


@contextlib.contextmanager
def numba_address_lookups():
    """Within: numba's own address lookups, unmemoized (what a call cost before; for
    ``cpgwalk bench --stepper``)."""
    import numba.experimental.function_type as ft
    _memoize_function_addresses()
    memos = ft._get_wrapper_address, ft._get_jit_address
    ft._get_wrapper_address, ft._get_jit_address = (getattr(f, 'original', f) for f in memos)
    try:
        yield
    finally:
        ft._get_wrapper_address, ft._get_jit_address = memos


def _entry_point(dispatcher):
    """The compiled entry of a kernel with one explicit signature (called with exactly
    those types: it skips the dispatcher's typing of every argument, 0.1 to 0.3 ms a call
    with function arguments), or the dispatcher itself when there is no single one."""
    overloads = list(getattr(dispatcher, 'overloads', {}).values())
    if len(overloads) == 1 and hasattr(overloads[0], 'entry_point'):
        return overloads[0].entry_point
    return dispatcher


@dataclasses.dataclass
class AdvanceResult:
    """What one :meth:`Radau.advance` call did."""

    status: int
    t: float
    event_t: np.ndarray          # times of recorded/terminal events [s]
    event_index: np.ndarray      # which switching function
    event_dir: np.ndarray        # +1 upward, -1 downward crossing
    event_y: np.ndarray          # state at each event (exact step end)
    samples: Optional[np.ndarray]  # dense-output states at the requested sample times
    step_log: Optional[np.ndarray] = None  # rows [t0, h, y0, q] of the accepted steps

    @property
    def ok(self) -> bool:
        return self.status >= 0

    @property
    def message(self) -> str:
        return radau_status.message(self.status)


def _param_vector(p) -> np.ndarray:
    """``p`` as the 1-D C-contiguous float64 array the compiled entry takes."""
    p = np.ascontiguousarray(p, dtype=float)
    if p.ndim != 1:
        raise ValueError('p must be 1-D (model.param_vector()), got shape %s' % (p.shape,))
    return p


def _options(k, model, *, rtol, hmax, hmin, h_init, h_event, max_steps, max_events,
             newton_maxit, zeno_events, zeno_window, fixed_step, theta_jac, h_event_adapt,
             extrapolate, second_order) -> np.ndarray:
    """The kernels' option vector (radau_kernels' O_* slots)."""
    opt = np.zeros(k.N_OPT)
    opt[k.O_RTOL] = rtol
    opt[k.O_HMAX] = hmax
    opt[k.O_HMIN] = hmin
    opt[k.O_HINIT] = h_init
    opt[k.O_HEVENT] = h_event
    opt[k.O_NERR] = model.n_err
    opt[k.O_NDYN] = model.n_dyn
    opt[k.O_MAXSTEPS] = max_steps
    opt[k.O_MAXEVENTS] = max_events
    opt[k.O_MAXIT] = newton_maxit
    opt[k.O_ZENO_N] = zeno_events
    opt[k.O_ZENO_DT] = zeno_window
    opt[k.O_FIXED] = fixed_step
    # theta_jac: a Newton contraction slower than this asks for a new Jacobian;
    # h_event_adapt: the first step after a switch is the one that worked after the
    # previous switch of that function (kept in mem), not h_event (radau_kernels)
    opt[k.O_THETA_JAC] = theta_jac
    opt[k.O_HEV_ADAPT] = 1.0 if h_event_adapt else 0.0
    # extrapolate: Newton starts from the previous step's polynomial (same mode only),
    # as in RADAU5, instead of zero stage increments (radau_kernels, O_EXTRAP)
    opt[k.O_EXTRAP] = 1.0 if extrapolate else 0.0
    # second_order: the model's dynamic states are positions then their rates
    # (model.n_second positions, n_dyn = 2 n_second), and Newton solves through a
    # matrix of half the size (radau_kernels, O_SECOND)
    opt[k.O_SECOND] = 1.0 if second_order else 0.0
    return opt


def _check_second_order(model) -> None:
    m2 = getattr(model, 'n_second', 0)
    if not (m2 > 0 and 2 * m2 == model.n_dyn):
        raise ValueError('second_order needs a model whose n_dyn dynamic states are '
                         'n_second positions then their rates (2 n_second = n_dyn);'
                         ' this model has n_second = %r, n_dyn = %r'
                         % (m2, model.n_dyn))


def _model_jacobian(model):
    jac = getattr(model, 'jacobian', None)
    if jac is None:
        raise ValueError('analytic_jac needs a model with a compiled jacobian(t, y, '
                         'p, s, jac) (signature radau_kernels.JAC_SIG); this model '
                         '(%s) has none: use analytic_jac=False (forward '
                         'differences)'
                         % ((model if isinstance(model, type) else type(model)).__name__,))
    return jac


class Radau:
    """Radau IIA integrator state for one model: time, state, switch signs, step memory."""

    def __init__(self, model, rtol: float = 1e-8, atol_scale: float = 1.0,
                 hmax: float = 0.02, hmin: float = 1e-14, h_init: float = 1e-5,
                 h_event: float = 1e-5, max_steps: int = 10_000_000,
                 max_events: int = 10_000_000, newton_maxit: int = 7,
                 zeno_events: int = 200, zeno_window: float = 0.01,
                 fixed_step: float = 0.0, theta_jac: float = 1e-3,
                 h_event_adapt: bool = False, extrapolate: bool = False,
                 second_order: bool = False, analytic_jac: bool = False,
                 log_capacity: int = 4096, step_log: int = 0, bound: bool = False):
        if not (0.0 < rtol < 1e-2):
            raise ValueError('rtol = %r out of range; allowed: 0 < rtol < 1e-2' % (rtol,))
        if not (hmax > 0.0):
            raise ValueError('hmax = %r must be positive' % (hmax,))
        k = kernels()
        self.model = model
        # bound: call the model's own integrate (the same integrator compiled with the
        # model's functions bound in): about 25 us per call against about 50 us at the
        # cached integrator's compiled entry (_free), at the price of compiling it once
        # per process (about 5 s of a core; numba cannot cache it): for long runs of short
        # calls only (walker_stepper.pays_to_bind; `cpgwalk bench --stepper`)
        self._bound = getattr(model, 'integrate', None) if bound else None
        self.k = k
        self.rtol = float(rtol)
        self.atol = np.ascontiguousarray(np.asarray(model.atol, float) * rtol * atol_scale)
        if second_order:
            _check_second_order(model)
        self.opt = _options(k, model, rtol=rtol, hmax=hmax, hmin=hmin, h_init=h_init,
                            h_event=h_event, max_steps=max_steps, max_events=max_events,
                            newton_maxit=newton_maxit, zeno_events=zeno_events,
                            zeno_window=zeno_window, fixed_step=fixed_step,
                            theta_jac=theta_jac, h_event_adapt=h_event_adapt,
                            extrapolate=extrapolate, second_order=second_order)
        # analytic_jac: the model's compiled Jacobian instead of forward differences of rhs
        # (radau_kernels.integrate_jac); the same steps up to the Jacobian's rounding
        self._jacobian = None
        if analytic_jac:
            self._jacobian = _model_jacobian(model)
            if bound:
                self._bound = getattr(model, 'integrate_jac', None)
        self._allocate(model, log_capacity, step_log)
        # not bound: the disk-cached integrator's compiled entry with the model's functions
        # (:meth:`_free`); its argument types are this object's own arrays, float t_end
        # and the checked p (:meth:`advance`, :meth:`advance_period`)
        if self._jacobian is not None:
            self._free_entry = _entry_point(k.integrate_jac)
            self._free_fns = (model.rhs, self._jacobian, model.events, model.mode_key)
        else:
            self._free_entry = _entry_point(k.integrate)
            self._free_fns = (model.rhs, model.events, model.mode_key)

    def _allocate(self, model, log_capacity: int, step_log: int) -> None:
        """The integrator's memory, counters, event log, step log and state arrays."""
        k = self.k
        self.mem = np.zeros(k.N_MEM + len(model.event_kind))
        self.counters = np.zeros(k.N_CNT, dtype=np.int64)
        self.ev_kind = np.ascontiguousarray(model.event_kind, dtype=np.int64)
        self.ev_dir = np.ascontiguousarray(model.event_dir, dtype=np.int64)
        n, m = model.n_state, len(self.ev_kind)
        self._ev_t = np.zeros(log_capacity)
        self._ev_i = np.zeros(log_capacity, dtype=np.int64)
        self._ev_d = np.zeros(log_capacity, dtype=np.int64)
        self._ev_y = np.zeros((log_capacity, n))
        self._no_ts = np.zeros(0)
        self._no_ys = np.zeros((0, n))
        # step log (for delay models): rows [t0, h, y0 (n), q (3 n)]; 0 rows = off
        self._hl = np.zeros((int(step_log), 2 + 4 * n))
        self.tv = np.zeros(1)        # the time, as the 1-array the kernels update in place
        self.y = np.zeros(n)
        self.s = np.ones(m)

    @property
    def t(self) -> float:
        """The integrator's time [s]."""
        return float(self.tv[0])

    @t.setter
    def t(self, value: float) -> None:
        self.tv[0] = value

    def reset(self, t: float, y, p, signs=None) -> None:
        """Start at time t in state y; the switch signs default to those of the state."""
        self.t = float(t)
        self.y = np.ascontiguousarray(np.array(y, dtype=float))
        if self.y.shape != (self.model.n_state,):
            raise ValueError('state has shape %s, expected (%d,)'
                             % (self.y.shape, self.model.n_state))
        if not np.all(np.isfinite(self.y)):
            raise ValueError('initial state is not finite: %s' % (self.y,))
        if signs is None:
            g = np.zeros(len(self.ev_kind))
            self.model.events(self.t, self.y, np.ascontiguousarray(p, dtype=float), g)
            signs = np.where(g < 0.0, -1.0, 1.0)
        self.s = np.ascontiguousarray(np.array(signs, dtype=float))
        self.mem[:] = 0.0

    def advance(self, t_end: float, p, sample_times=None, max_records: int = 0
                ) -> AdvanceResult:
        """Integrate to t_end (or to a terminal event / the max_records-th record)."""
        p = _param_vector(p)
        if sample_times is None:
            ts, ys = self._no_ts, self._no_ys
        else:
            ts = np.ascontiguousarray(sample_times, dtype=float)
            if ts.ndim != 1:
                raise ValueError('sample_times must be 1-D, got shape %s' % (ts.shape,))
            ys = np.full((len(ts), self.model.n_state), np.nan)
        self.set_max_records(max_records)
        io = np.zeros(3, dtype=np.int64)
        tv, y, p, s, atol, ev_kind, ev_dir = self.kernel_args(p)
        args = ((tv, y, p, s, atol, ev_kind, ev_dir, float(t_end)) + self.log_args()
                + (ts, ys, self._hl, io))
        status = (self._bound or self._free)(*args)
        self._check_log(io)
        ne = int(io[0])
        samples = None if sample_times is None else ys[:io[1]]
        log = self._hl[:io[2]].copy() if len(self._hl) else None
        return AdvanceResult(int(status), self.t, self._ev_t[:ne].copy(),
                             self._ev_i[:ne].copy(), self._ev_d[:ne].copy(),
                             self._ev_y[:ne].copy(), samples, log)

    def advance_period(self, t_end: float, p: np.ndarray) -> Tuple[int, int]:
        """:meth:`advance` for a caller that steps often (walker_sim's control period): the
        same integration, without its per-call copies. ``p`` must be a C-contiguous float
        array (``model.param_vector``); no samples, no step log, no record limit. Returns
        (status, events): the events of this call are :meth:`recorded_events` (events)."""
        if len(self._hl):
            raise RuntimeError('advance_period keeps no step log; use advance()')
        self.opt[self.k.O_MAXREC] = 0
        if not (type(p) is np.ndarray and p.dtype == np.float64 and p.ndim == 1
                and p.flags.c_contiguous):
            raise TypeError('advance_period: p must be a 1-D C-contiguous float64 array '
                            '(model.param_vector()), got %r' % (p,))
        io = np.zeros(3, dtype=np.int64)
        status = (self._bound or self._free)(
            self.tv, self.y, p, self.s, self.atol, self.ev_kind, self.ev_dir, float(t_end),
            self.opt, self.mem, self.counters, self._ev_t, self._ev_i, self._ev_d,
            self._ev_y, self._no_ts, self._no_ys, self._hl, io)
        self._check_log(io)
        return int(status), int(io[0])

    def _check_log(self, io) -> None:
        if io[0] > len(self._ev_t):
            raise RuntimeError('event log overflow: %d events, capacity %d; advance in '
                               'shorter pieces' % (io[0], len(self._ev_t)))

    def _free(self, *args):
        """The integrator with the model's functions as arguments (not bound)."""
        return self._free_entry(*self._free_fns, *args)

    # -- the public interface of compiled drivers ---------------------------------------
    def kernel_args(self, p) -> tuple:
        """(tv, y, p, s, atol, ev_kind, ev_dir): the arrays ``radau_kernels.integrate``
        takes before t_end, updated in place by it (tv[0] is :attr:`t`)."""
        return (self.tv, self.y, p, self.s, self.atol, self.ev_kind, self.ev_dir)

    def log_args(self) -> tuple:
        """(opt, mem, counters, ev_t, ev_i, ev_d, ev_y): the options, the step memory
        carried between calls, the counters and the event log, in integrate's order after
        t_end. The event log holds :attr:`event_capacity` events; a driver passes
        io[0] = 0 and reads io[0] events back with :meth:`recorded_events`."""
        return (self.opt, self.mem, self.counters, self._ev_t, self._ev_i, self._ev_d,
                self._ev_y)

    @property
    def event_capacity(self) -> int:
        return len(self._ev_t)

    @property
    def step_log(self) -> np.ndarray:
        """The step-log rows [t0, h, y0 (n), q (3 n)] (0 rows: off), see
        ``radau_kernels.integrate``."""
        return self._hl

    def set_max_records(self, n: int) -> None:
        """Stop with ST_RECORDS after n recorded events in one call (0: never)."""
        self.opt[self.k.O_MAXREC] = n

    def recorded_events(self, count: int, index: int = None):
        """The first ``count`` events of the log as (t, function index, direction, state
        copy), only those of switching function ``index`` when given."""
        if count > len(self._ev_t):
            raise RuntimeError('event log overflow: %d events, capacity %d'
                               % (count, len(self._ev_t)))
        return [(float(self._ev_t[i]), int(self._ev_i[i]), int(self._ev_d[i]),
                 self._ev_y[i].copy()) for i in range(int(count))
                if index is None or self._ev_i[i] == index]

    def stats(self) -> dict:
        """Counters since construction: steps, rejections, evaluations, events."""
        names = ['steps', 'rejected', 'rhs_evals', 'jacobians', 'lu', 'events',
                 'newton_failures', 'unlocated', 'dense_fallbacks']
        return {nm: int(v) for nm, v in zip(names, self.counters)}
