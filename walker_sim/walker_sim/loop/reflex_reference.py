"""The reflex's reference taken from the gait itself (pure).

``core.reflex`` needs, per leg, the gait's delayed sample as a function of the CPG's phase.
It is taken from the converged CPG-only gait of the sampled loop (what the node graph
computes): the run is traced, each leg's CpgStepper is replayed on its trace (the same
samples in the same order give the same states to the bit), and over the last stride the
pairs (psi(x_j), sample_j) -- the state and the delayed sample the command of period j is
made of -- are resampled on the uniform phase grid (periodic linear interpolation).
"""

import dataclasses
from typing import Tuple

import numpy as np

from cpg_controller.core import reflex as rx
from cpg_controller.core.cpg_core import CpgStepper, U_E, U_F, V_E, V_F
from walker_sim.loop.config import LoopConfig, LoopResult
from walker_sim.loop.sampled import run_sampled

#: rows of the phase table (residual on the paper's gait: 3e-5 rad, 7e-3 rad/s)
ROWS = 256
#: closed-loop seconds the CPG-only gait is given to converge before the table is taken
#: (its slowest mode, the leaky integrator, has a multiplier near 0.97: S moves by 3e-3
#: between 30 s and 120 s, by 1e-7 per stride at 300 s)
DURATION = 300.0


class NoGait(ValueError):
    """The CPG-only loop does not walk: there is no gait to take a reference from."""


def reference_from(states, theta, omega, rows: int = ROWS) -> rx.ReflexReference:
    """The reference of one stride of CPG states (rows u_F, v_F, u_E, v_E, ...) and the
    delayed samples paired with them."""
    x = np.asarray(states, float)
    du = x[:, U_F] - x[:, U_E]
    dv = x[:, V_F] - x[:, V_E]
    frame = (0.5 * (du.max() + du.min()), 0.5 * (dv.max() + dv.min()),
             0.5 * (du.max() - du.min()), 0.5 * (dv.max() - dv.min()))
    psi = np.array([rx.cpg_phase(r[U_F], r[V_F], r[U_E], r[V_E], frame) for r in x])
    grid = -np.pi + 2.0 * np.pi * np.arange(rows) / rows
    tab = np.empty(2 * rows)
    tab[0::2] = np.interp(grid, psi, np.asarray(theta, float), period=2.0 * np.pi)
    tab[1::2] = np.interp(grid, psi, np.asarray(omega, float), period=2.0 * np.pi)
    return rx.ReflexReference(frame, tuple(tab))


def replay_states(cpg, control_period, history, theta, omega) -> np.ndarray:
    """The CPG state each sample's command is made of (x_{k+N} for sample k), replayed."""
    st = CpgStepper(cpg, control_period, history=history)
    out = np.empty((len(theta), 5))
    for k, (th, om) in enumerate(zip(theta, omega)):
        st.step(float(th), float(om), k)
        out[k] = st.x
    return out


def gait_reference(cfg: LoopConfig, duration: float = DURATION, rows: int = ROWS
                   ) -> Tuple[rx.ReflexReference, rx.ReflexReference, LoopResult]:
    """Both legs' references from the CPG-only gait of ``cfg`` (its reflexes dropped) after
    ``duration`` closed-loop seconds, and that run; :class:`NoGait` if it does not walk."""
    base = dataclasses.replace(cfg, coupling='sampled', reflex_right=None, reflex_left=None)
    res = run_sampled(base, duration, trace=True)
    if not res.walks or len(res.strides) < 2:
        raise NoGait('the CPG-only loop does not walk (%s): no gait for the reflex\'s '
                     'reference' % (res.reason or 'fewer than 2 strides'))
    h = cfg.control_period
    n = int(round(res.last.T / h)) + 1
    refs = []
    for cpg, leg in ((base.cpg_right, 'r'), (base.cpg_left, 'l')):
        th, om = res.trace['theta_' + leg], res.trace['omega_' + leg]
        x = replay_states(cpg, h, base.history, th, om)
        refs.append(reference_from(x[-n:], th[-n:], om[-n:], rows))
    return refs[0], refs[1], res


def with_reflex(cfg: LoopConfig, params: rx.ReflexParams, refs) -> LoopConfig:
    """``cfg`` with both legs' reflex (``params``, the references ``refs`` = (right,
    left))."""
    return dataclasses.replace(cfg, reflex_right=rx.Reflex(params, refs[0]),
                               reflex_left=rx.Reflex(params, refs[1]))


def residual(cfg: LoopConfig, res: LoopResult, refs) -> dict:
    """The largest |e_theta|, |e_omega| and |M_reflex| over the last stride of the traced
    run ``res`` (CPG states replayed), per the references ``refs`` and the gains of
    ``cfg``'s reflexes: how far from zero the reflex is on that gait."""
    h = cfg.control_period
    n = int(round(res.last.T / h)) + 1
    out = {'e_theta': 0.0, 'e_omega': 0.0, 'M_reflex': 0.0}
    for cpg, leg, ref, r in ((cfg.cpg_right, 'r', refs[0], cfg.reflex_right),
                             (cfg.cpg_left, 'l', refs[1], cfg.reflex_left)):
        th, om = res.trace['theta_' + leg], res.trace['omega_' + leg]
        x = replay_states(cpg, h, cfg.history, th, om)[-n:]
        for xs, a, b in zip(x, th[-n:], om[-n:]):
            _, et, eo = rx.errors(xs, a, b, ref)
            out['e_theta'] = max(out['e_theta'], abs(et))
            out['e_omega'] = max(out['e_omega'], abs(eo))
            if r is not None:
                out['M_reflex'] = max(out['M_reflex'], abs(r.moment(xs, a, b)))
    return out
