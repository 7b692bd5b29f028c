"""A nonlinear reflex per leg beside its CPG (the paper's Sect. 4.2 proposal), pure.

No ROS, no walker_sim. The reflex adds a hip moment to the CPG's (Eq. C.8) that is zero on
the unperturbed gait and grows faster than linearly with the leg's distance from it. It
uses only what the leg's controller has: the delayed sample (theta_d, omega_d) the CPG's
feedback uses (Eqs. C.1/C.3, at t - tau_c) and the CPG's own state x.

Phase. On the gait the CPG state turns once per stride around a closed orbit; its
half-centre differences (u_F - u_E, v_F - v_E) circle a centre, so

    psi = atan2(((v_F - v_E) - c_v) / s_v, ((u_F - u_E) - c_u) / s_u)      in (-pi, pi]

grows monotonically along the orbit (c, s: the orbit's centre and half-width in each
difference, the *frame*, taken from the gait with the table; they only make psi turn at a
more even rate).

Reference. A table of the gait's delayed sample against psi, n rows on the uniform grid
psi_i = -pi + 2 pi i / n: theta_ref(psi), omega_ref(psi) by periodic linear
interpolation. Built from the gait itself (``walker_sim.loop.reflex_reference``), so on the
gait e = (theta_d - theta_ref(psi), omega_d - omega_ref(psi)) is the table's interpolation
error only (about 3e-5 rad and 7e-3 rad/s at the paper's run, n = 256).

Moment. With the shape f_a(e) = a |e / a|^p sign(e) (p >= 1: the slope e^(p-1) is zero at
the gait for p > 1, and f_a(a) = a, so at |e| = a the term is the linear gain's),

    r = k_p f_{a_theta}(e_theta) + k_d f_{a_omega}(e_omega),
    tau_reflex = -clip(r, -M_max, M_max)          (generalized force on theta_j)

i.e. it pulls the leg back towards the gait. In the convention of Eq. C.8 (extensor
positive; generalized force = HIP_MOMENT_SIGN * M) the moment added to the CPG's is
M_reflex = -HIP_MOMENT_SIGN * clip(r). The sum M + M_reflex is the one hip command, which
the safety guard limits once.

The scalar functions are plain arithmetic that numba compiles unchanged (``register_
jitable``) into the offline sampled loop, so the node and the offline loop compute the same
numbers to the bit.
"""

import dataclasses
import math

from cpgwalk_common.schema import param, validate

# numba compiles the scalar functions marked @_jitable into the offline loops' kernels,
# unchanged; this module does not import numba (core.jitable)
from cpg_controller.core.jitable import jitable as _jitable

#: the generalized force on theta_j per unit of the CPG's M_j (cpg_core.HIP_MOMENT_SIGN,
#: repeated so that this module stands alone; tests/test_reflex.py checks they agree)
HIP_MOMENT_SIGN = -1.0
#: numbers of a reflex parameter row, in this order (see :func:`reflex_row`)
ROW_NAMES = ('on', 'k_p', 'k_d', 'power', 'angle_scale', 'velocity_scale', 'max_moment',
             'mode')
N_ROW = len(ROW_NAMES)
R_ON, R_KP, R_KD, R_POW, R_AS, R_VS, R_MAX, R_MODE = range(N_ROW)
#: how the error is measured (``reflex_mode``): against the table at the CPG's phase, or
#: against the nearest point of the gait's orbit in the leg's own (theta, omega) plane
MODES = ('phase', 'orbit')
#: the phase frame (c_u, c_v, s_u, s_v)
N_FRAME = 4


@dataclasses.dataclass(frozen=True)
class ReflexParams:
    """Gains and shape of one leg's reflex (off by default)."""

    reflex: bool = param(False, '-', 'Add the nonlinear reflex moment to the CPG\'s hip '
                         'command (false: the CPG alone, every result unchanged).', live=True)
    reflex_k_p: float = param(0.25, 'N m/rad', 'Reflex gain k_p on the angle error: the '
                              'moment per radian at |e_theta| = reflex_angle_scale.', 0.0,
                              100.0, live=True)
    reflex_k_d: float = param(0.025, 'N m s/rad', 'Reflex gain k_d on the angular-velocity '
                              'error: the moment per rad/s at |e_omega| = '
                              'reflex_velocity_scale.', 0.0, 100.0, live=True)
    reflex_power: float = param(3.0, '-', 'Exponent p of the shape a |e/a|^p sign(e): 1 '
                                'is a linear reflex, > 1 grows faster than linearly and has '
                                'zero slope on the gait.', 1.0, 9.0, live=True)
    reflex_angle_scale: float = param(0.05, 'rad', 'Angle error a_theta at which the shape '
                                      'equals the linear gain.', 0.0, 1.0, low_open=True,
                                      live=True)
    reflex_velocity_scale: float = param(0.5, 'rad/s', 'Angular-velocity error a_omega at '
                                         'which the shape equals the linear gain.', 0.0,
                                         20.0, low_open=True, live=True)
    reflex_max: float = param(0.5, 'N m', 'Saturation M_max of the reflex moment (the '
                              'summed hip command is limited again by the safety guard).',
                              0.0, 100.0, live=True)
    reflex_mode: str = param('orbit', '-', 'The gait point the error is measured from: '
                             'phase: the reference at the CPG\'s phase; orbit: the nearest '
                             'point of the gait\'s (theta, omega) orbit (scaled by the two '
                             'scales), whatever the phase.', choices=MODES, live=True)

    def __post_init__(self):
        validate(self)


#: the recommended setting: what ``cpgwalk closed-loop --reflex`` and ``cpgwalk run
#: --reflex`` turn on (docs/science/reflex.md: of the settings measured, the one that costs
#: no robustness; the phase mode resists the timing shifts a push needs and costs some)
RECOMMENDED = ReflexParams(reflex=True)


def reflex_row(p: ReflexParams) -> tuple:
    """The numbers :func:`reflex_moment` needs, in ROW_NAMES order (on = 1.0 or 0.0)."""
    return (1.0 if p.reflex else 0.0, float(p.reflex_k_p), float(p.reflex_k_d),
            float(p.reflex_power), float(p.reflex_angle_scale),
            float(p.reflex_velocity_scale), float(p.reflex_max),
            float(MODES.index(p.reflex_mode)))


@dataclasses.dataclass(frozen=True)
class ReflexReference:
    """One leg's gait as the reflex sees it: the phase frame and the table.

    ``table`` is flat, 2 n numbers: theta_ref [rad] at 2 i, omega_ref [rad/s] at 2 i + 1,
    for psi_i = -pi + 2 pi i / n."""

    frame: tuple            # (c_u, c_v, s_u, s_v)
    table: tuple

    def __post_init__(self):
        fr = tuple(float(v) for v in self.frame)
        tab = tuple(float(v) for v in self.table)
        if len(fr) != N_FRAME or not all(math.isfinite(v) for v in fr) \
                or not (fr[2] > 0.0 and fr[3] > 0.0):
            raise ValueError('reflex frame must be 4 finite numbers (c_u, c_v, s_u > 0, '
                             's_v > 0), got %r' % (self.frame,))
        if len(tab) < 8 or len(tab) % 2 or not all(math.isfinite(v) for v in tab):
            raise ValueError('reflex table must be an even number (>= 8) of finite numbers '
                             '(theta, omega per row), got %d' % len(tab))
        object.__setattr__(self, 'frame', fr)
        object.__setattr__(self, 'table', tab)

    @property
    def rows(self) -> int:
        return len(self.table) // 2

    def as_dict(self) -> dict:
        return {'frame': list(self.frame), 'table': list(self.table)}

    @classmethod
    def from_dict(cls, d) -> 'ReflexReference':
        return cls(tuple(d['frame']), tuple(d['table']))


@_jitable
def cpg_phase(uf, vf, ue, ve, fr):
    """The CPG's phase psi in (-pi, pi] [rad] in the frame fr = (c_u, c_v, s_u, s_v)."""
    return math.atan2(((vf - ve) - fr[1]) / fr[3], ((uf - ue) - fr[0]) / fr[2])


@_jitable
def table_at(tab, col, psi):
    """Column col (0: theta, 1: omega) of the flat table at phase psi, periodic linear
    interpolation on the grid psi_i = -pi + 2 pi i / n."""
    n = len(tab) // 2
    s = (psi + math.pi) * (n / (2.0 * math.pi))
    i = int(math.floor(s))
    f = s - i
    i0 = i % n
    i1 = (i0 + 1) % n
    a = tab[2 * i0 + col]
    return a + f * (tab[2 * i1 + col] - a)


@_jitable
def shape(e, scale, power):
    """f_a(e) = a |e / a|^p sign(e)."""
    m = scale * (abs(e) / scale) ** power
    return m if e >= 0.0 else -m


#: orbit mode searches the rows within this fraction of a stride of the CPG's phase
ORBIT_WINDOW = 0.125


@_jitable
def orbit_errors(tab, psi, th, om, a_t, a_o):
    """(e_theta, e_omega): (th, om) less the nearest point of the closed polygon through
    the table's rows, nearest in the metric (d_theta / a_t)^2 + (d_omega / a_o)^2, among
    the segments within ORBIT_WINDOW of a stride of the CPG's phase psi."""
    n = len(tab) // 2
    c = int(math.floor((psi + math.pi) * (n / (2.0 * math.pi))))
    w = int(ORBIT_WINDOW * n)
    best = -1.0
    e_t = 0.0
    e_o = 0.0
    for k in range(c - w, c + w + 1):
        i = k % n
        j = (i + 1) % n
        x0 = tab[2 * i] / a_t
        y0 = tab[2 * i + 1] / a_o
        dx = tab[2 * j] / a_t - x0
        dy = tab[2 * j + 1] / a_o - y0
        px = th / a_t - x0
        py = om / a_o - y0
        ll = dx * dx + dy * dy
        u = (px * dx + py * dy) / ll if ll > 0.0 else 0.0
        if u < 0.0:
            u = 0.0
        elif u > 1.0:
            u = 1.0
        qx = px - u * dx
        qy = py - u * dy
        d2 = qx * qx + qy * qy
        if best < 0.0 or d2 < best:
            best = d2
            e_t = qx * a_t
            e_o = qy * a_o
    return e_t, e_o


@_jitable
def reflex_moment(uf, vf, ue, ve, th, om, row, fr, tab):
    """M_reflex [N m] in Eq. C.8's convention for the CPG state (uf, vf, ue, ve) and the
    delayed sample (th [rad], om [rad/s]); row: :func:`reflex_row` (its ``on`` is not
    read here), fr, tab: a :class:`ReflexReference`'s frame and table."""
    psi = cpg_phase(uf, vf, ue, ve, fr)
    if row[R_MODE] == 0.0:
        e_t = th - table_at(tab, 0, psi)
        e_o = om - table_at(tab, 1, psi)
    else:
        e_t, e_o = orbit_errors(tab, psi, th, om, row[R_AS], row[R_VS])
    r = row[R_KP] * shape(e_t, row[R_AS], row[R_POW]) \
        + row[R_KD] * shape(e_o, row[R_VS], row[R_POW])
    mx = row[R_MAX]
    if r > mx:
        r = mx
    elif r < -mx:
        r = -mx
    return -HIP_MOMENT_SIGN * r


def errors(x, th, om, ref: ReflexReference):
    """(psi, e_theta, e_omega) of the CPG state x (u_F, v_F, u_E, v_E, ...) and the
    delayed sample, for reports and tests."""
    psi = cpg_phase(x[0], x[1], x[2], x[3], ref.frame)
    return (psi, th - table_at(ref.table, 0, psi), om - table_at(ref.table, 1, psi))


class Reflex:
    """One leg's reflex: its parameters and the reference, as :class:`CpgStepper` uses
    them (``moment`` is None while the reflex is off)."""

    def __init__(self, params: ReflexParams, reference: ReflexReference):
        if not isinstance(params, ReflexParams):
            raise TypeError('params must be a ReflexParams, got %r' % (type(params),))
        if not isinstance(reference, ReflexReference):
            raise TypeError('reference must be a ReflexReference, got %r' % (type(reference),))
        self.params = params
        self.reference = reference
        self.row = reflex_row(params)

    @property
    def on(self) -> bool:
        return self.params.reflex

    def moment(self, x, th, om) -> float:
        """M_reflex [N m] for the CPG state x and the delayed sample (th, om)."""
        return reflex_moment(x[0], x[1], x[2], x[3], th, om, self.row,
                             self.reference.frame, self.reference.table)

    def with_params(self, params: ReflexParams) -> 'Reflex':
        return Reflex(params, self.reference)


def paper_reference(leg: str) -> ReflexReference:
    """The reference of the paper's default run (``core.reflex_paper``, generated by
    scripts/make_reflex_reference.py) for leg 'right' or 'left': what a CPG node uses."""
    from cpg_controller.core import reflex_paper as rp
    if leg not in ('right', 'left'):
        raise ValueError('leg = %r; allowed: right, left' % (leg,))
    return ReflexReference(getattr(rp, 'FRAME_' + leg.upper()),
                           getattr(rp, 'TABLE_' + leg.upper()))
