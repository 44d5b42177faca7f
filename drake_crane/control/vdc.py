"""Virtual Decomposition Control of the crane: the math, free of Drake systems.

Decomposition (paper Fig. 4, docs/design.md): base O0 -> lift joint
chain (B1 -> T1) and lift cylinder (B2 -> T2) -> lift boom O1 -> tilt joint
chain (B3 -> T3) and tilt cylinder (B4 -> T4) -> tilt boom O2 -> free end G.

Planar spatial vectors are ``(x, z, about -y)``: velocities ``V = (v, w)``
and forces ``F = (f, n)`` in the body frame at its origin (O1 at the lift
pivot, O2 at the tilt pivot). The out-of-plane components are identically
zero for this mechanism, so they add nothing to any virtual power flow.

Every function takes real or complex numbers: the ideal-mode controller
differentiates the required pressures along the state by complex step. The
laws are straight-line scalar code on constants precomputed once per model
(``ControllerModel.lean``, named tuples), and every function the controllers
call per step is ``register_jitable``: plain Python here, and compiled by
numba from this same source in ``compiled`` (``math`` or ``cmath`` picked by
the argument types, see ``model.jit``).
"""

import dataclasses as dc
import math
from collections import namedtuple

from numba.extending import register_jitable

from drake_crane.config import CraneConfig, CylinderConfig, FrictionConfig
from drake_crane.model import friction
from drake_crane.model.geometry import CraneGeometry
from drake_crane.model.hydraulics import chamber_volumes, orifice_root
from drake_crane.model.jit import LinkageParams
from drake_crane.model.plant import BodyParams
from drake_crane.model.scalar import cos, sin, sqrt

GRAVITY = 9.81

ChamberParams = namedtuple(
    "ChamberParams", "dead_volume_a area_a dead_volume_b area_b stroke"
)  # what ``chamber_volumes`` reads of a ``CylinderConfig``
FrictionParams = namedtuple("FrictionParams", [f.name for f in dc.fields(FrictionConfig)])


@register_jitable
def _friction(c, v):
    """``Y_f(v) theta_f`` (eq. 5)."""
    return friction.friction_force(v, c.fc)


@register_jitable
def _rates(c, kin, qd, x_d, xd_d, xdd_d):
    """``xdot, xdot_r, qdot_r, qddot_r``: required piston and joint rates (section 3)."""
    x, J, dJ = kin
    v = J * qd
    lam = c.lam
    xr_dot = xd_d + lam * (x_d - x)
    xr_ddot = xdd_d + lam * (xd_d - v)
    w = xr_dot / J  # qdot_r = xdot_r / J_x(q)
    return v, xr_dot, w, (xr_ddot - dJ * qd * w) / J


@register_jitable
def _inv_root(c, dp):
    """``v(dp)`` for the inversions, kept >= 0.1 as eq. 9 does at ``dp = 0``."""
    r = orifice_root(dp, c.dl)
    return 0.1 if r < 0.1 else r


@register_jitable
def smimo_law(c, x, xdot, xdot_r, p_a, p_b, p_ar, p_br, dp_ar, dp_br, ps):
    """``u_1, u_2, u_fad, u_fbd`` of eqs. 18-21 (see ``smimo_commands``)."""
    A_a, A_b = c.area_a, c.area_b
    V_a, V_b = chamber_volumes(x, c.chambers)
    q_leak = c.leakage * (p_a - p_b)
    dv = xdot_r - xdot
    k_x = c.k_x
    u_fad = (
        c.A_a_beta * dp_ar
        + c.A_aa * xdot / V_a
        + A_a * q_leak / V_a
        + c.k_fa * (A_a * p_ar - A_a * p_a)
        + k_x * dv
    )  # eq. 18
    u_fbd = (
        c.A_b_beta * dp_br
        - c.A_bb * xdot / V_b
        - A_b * q_leak / V_b
        + c.k_fb * (A_b * p_br - A_b * p_b)
        - k_x * dv
    )  # eq. 19
    q_a, q_b = u_fad * V_a / A_a, u_fbd * V_b / A_b
    if q_a >= 0:
        u1 = q_a / (c.c_pa * _inv_root(c, ps - p_a))  # eq. 20
    else:
        u1 = q_a / (c.c_na * _inv_root(c, p_a - c.pr))
    if q_b >= 0:
        u2 = q_b / (c.c_pb * _inv_root(c, ps - p_b))  # eq. 21
    else:
        u2 = q_b / (c.c_nb * _inv_root(c, p_b - c.pr))
    return u1, u2, u_fad, u_fbd


@register_jitable
def four_way_law(c, x, xdot, xdot_r, p_a, p_b, f_pr, df_pr, ps):
    """``u, u_f`` of the 4-way load-pressure law (see ``four_way_command``)."""
    A_a, A_b = c.area_a, c.area_b
    V_a, V_b = chamber_volumes(x, c.chambers)
    q_leak = c.leakage * (p_a - p_b)
    u_f = (
        df_pr / c.beta
        + xdot * (c.A_aa / V_a + c.A_bb / V_b)
        + q_leak * (A_a / V_a + A_b / V_b)
        + c.k_f * (f_pr - (A_a * p_a - A_b * p_b))
        + c.k_x * (xdot_r - xdot)
    )
    if u_f >= 0:
        gain = A_a * c.c_pa * _inv_root(c, ps - p_a) / V_a + (
            A_b * c.c_nb * _inv_root(c, p_b - c.pr) / V_b
        )
    else:
        gain = A_a * c.c_na * _inv_root(c, p_a - c.pr) / V_a + (
            A_b * c.c_pb * _inv_root(c, ps - p_b) / V_b
        )
    return u_f / gain, u_f


class CylinderModel(
    namedtuple(
        "CylinderModel",
        "link chambers fc lam beta area_a area_b A_a_beta A_b_beta A_aa A_bb leakage "
        "c_pa c_na c_pb c_nb k_fa k_fb k_f k_x pr dl",
    )
):
    """One cylinder's constants in the controller's model, and its valve laws.

    ``link`` carries ``CylinderLinkage.piston`` (law of cosines); the laws call
    ``friction.friction_force`` (eq. 5) and ``hydraulics.orifice_root`` (eq. 9).
    """

    __slots__ = ()
    inv_root = _inv_root
    smimo = smimo_law
    four_way = four_way_law

    @classmethod
    def of(cls, linkage, cyl: CylinderConfig, gains, fc, model):
        beta = model.bulk_modulus
        A_a, A_b = cyl.area_a, cyl.area_b
        v = cyl.valve
        return cls(
            link=LinkageParams.of(linkage),
            chambers=ChamberParams(
                cyl.dead_volume_a, cyl.area_a, cyl.dead_volume_b, cyl.area_b, cyl.stroke
            ),
            fc=FrictionParams(**dc.asdict(fc)),
            lam=gains.lambda_,
            beta=beta,
            area_a=A_a,
            area_b=A_b,
            A_a_beta=A_a / beta,
            A_b_beta=A_b / beta,
            A_aa=A_a * A_a,
            A_bb=A_b * A_b,
            leakage=cyl.leakage,
            c_pa=v.c_pa,
            c_na=v.c_na,
            c_pb=v.c_pb,
            c_nb=v.c_nb,
            k_fa=gains.k_fa,
            k_fb=gains.k_fb,
            k_f=gains.k_f,
            k_x=gains.k_x,
            pr=model.return_pressure,
            dl=model.laminar_pressure,
        )


Lean = namedtuple(
    "Lean",
    "cylinders lift_angle tilt_angle tilt_pivot lift_rod lift_barrel tilt_rod tilt_barrel "
    "theta1 theta2 gravity K_A",
)


def _lean(model):
    """The model's constants, unpacked for the scalar chain."""
    g = model.geometry
    return Lean(
        cylinders=tuple(
            CylinderModel.of(link, cyl, gains, fc, model)
            for link, cyl, gains, fc in zip(
                g.cylinders, model.cylinders, model.gains, model.frictions
            )
        ),
        lift_angle=g.lift_angle,
        tilt_angle=g.tilt_angle,
        tilt_pivot=g.tilt_pivot,
        lift_rod=g.lift.rod_pin_child,
        lift_barrel=(
            g.lift.barrel_pin_parent[0] - g.lift_pivot[0],
            g.lift.barrel_pin_parent[1] - g.lift_pivot[1],
        ),  # in the lift joint's parent frame, from the pivot
        tilt_rod=g.tilt.rod_pin_child,
        tilt_barrel=g.tilt.barrel_pin_parent,
        theta1=model.lift_body.theta,
        theta2=model.tilt_body.theta,
        gravity=model.gravity,
        K_A=model.K_A,
    )


@dc.dataclass(frozen=True)
class ControllerModel:
    """The controller's own model of the crane and its cylinders.

    ``lean`` holds its constants, unpacked once at construction for the
    per-step paths, so the configs it holds must not change afterwards.
    """

    geometry: CraneGeometry
    lift_body: BodyParams
    tilt_body: BodyParams
    K_A: float
    gains: tuple  # CylinderGains per cylinder
    cylinders: tuple  # CylinderConfig per cylinder (the controller's copy)
    frictions: tuple  # FrictionConfig per cylinder
    bulk_modulus: float
    supply_pressure: float
    return_pressure: float
    laminar_pressure: float
    gravity: float = GRAVITY
    lean: Lean = dc.field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "lean", _lean(self))


def controller_model(config: CraneConfig, geometry, lift_body, tilt_body, gains) -> ControllerModel:
    """The controller's model, with the configured deliberate model errors.

    ``gains``: both cylinders' ``CylinderGains`` as the valve set-up uses them.
    """
    c, h = config.controller, config.hydraulics
    cylinders = []
    for _, cyl in config.cylinders():
        v = cyl.valve
        s = c.model_flow_scale
        valve = dc.replace(v, c_pa=v.c_pa * s, c_na=v.c_na * s, c_pb=v.c_pb * s, c_nb=v.c_nb * s)
        cylinders.append(dc.replace(cyl, valve=valve))
    return ControllerModel(
        geometry=geometry,
        lift_body=lift_body.scaled(c.model_mass_scale),
        tilt_body=tilt_body.scaled(c.model_mass_scale),
        K_A=c.K_A,
        gains=tuple(gains),
        cylinders=tuple(cylinders),
        frictions=(c.model_friction_lift, c.model_friction_tilt),
        bulk_modulus=h.bulk_modulus if c.model_bulk_modulus is None else c.model_bulk_modulus,
        supply_pressure=h.supply_pressure,
        return_pressure=h.return_pressure,
        laminar_pressure=h.laminar_pressure,
    )


@register_jitable
def rigid_body_regressor(w, V_r, dV_r, g_B):
    """The columns of ``Y`` in ``Y theta = M dV_r/dt + C(w) V_r + G`` (Zhu).

    For a planar rigid body with ``theta = (m, m c_x, m c_z, I_o)``,
    ``M = [[m I, m J c], [m (J c)^T, I_o]]`` and
    ``C(w) = [[m w J, -m w c], [m w c^T, 0]]``, so that ``C + C^T = 0``;
    ``w`` is the actual angular velocity and ``g_B`` gravity in the body frame.
    """
    vx, vz, wr = V_r
    ax, az, dw = dV_r
    gx, gz = g_B
    fx = ax - w * vz - gx
    fz = az + w * vx - gz
    return (
        (fx, fz, 0.0),
        (-w * wr, dw, fz),
        (-dw, -w * wr, -ax + w * vz + gx),
        (0.0, 0.0, dw),
    )


@register_jitable
def regressor_force(Y, theta):
    """``Y theta``."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2), (d0, d1, d2) = Y
    t0, t1, t2, t3 = theta
    return (
        a0 * t0 + b0 * t1 + c0 * t2 + d0 * t3,
        a1 * t0 + b1 * t1 + c1 * t2 + d1 * t3,
        a2 * t0 + b2 * t1 + c2 * t2 + d2 * t3,
    )


@register_jitable
def rigid_body_force(theta, w, V_r, dV_r, g_B):
    """``Y theta`` of a planar rigid body with parameters ``theta``."""
    return regressor_force(rigid_body_regressor(w, V_r, dV_r, g_B), theta)


@register_jitable
def _unit(x, z):
    norm = sqrt(x * x + z * z)
    return (x / norm, z / norm)


@dc.dataclass
class ChainResult:
    """The rigid-body chain at one instant, in each body's own frame.

    ``V``/``V_r``: actual and required twists of O1 and O2; ``F_star``: the
    required net forces; ``Y2``: O2's regressor columns (for adaptation);
    ``f_c``: the required cylinder forces; ``f_T1`` and
    ``f_T3``: the required joint forces on O1 (O1 frame) and O2 (O2 frame);
    ``n2``/``n4``: cylinder axes in O1's and O2's frames; ``n4_O1``: the tilt
    axis in O1's frame.
    """

    V: tuple
    V_r: tuple
    F_star: tuple
    Y2: tuple
    f_c: tuple
    f_T1: tuple
    f_T3: tuple
    n2: tuple
    n4: tuple
    n4_O1: tuple


@register_jitable
def _frames(m, q):
    """What the chain needs of the pose ``q``: rotations and the cylinder axes.

    ``(cos, sin)`` of ``-phi1``, ``-theta2``, ``-(phi1 + theta2)`` and
    ``theta2``; then ``n2``, ``n4`` and ``n4_O1`` (see ``ChainResult``) and the
    levers ``r_T2 x n2`` and ``r_T4 x n4``.
    """
    phi1 = m.lift_angle + q[0]
    th2 = m.tilt_angle + q[1]
    c1, s1 = cos(-phi1), sin(-phi1)
    c2, s2 = cos(-th2), sin(-th2)
    ct, st = cos(th2), sin(th2)
    px, pz = m.tilt_pivot
    r4x, r4z = m.tilt_rod
    b4x, b4z = m.tilt_barrel
    n4_O1 = _unit(px + (ct * r4x - st * r4z) - b4x, pz + (st * r4x + ct * r4z) - b4z)
    n4 = (c2 * n4_O1[0] - s2 * n4_O1[1], s2 * n4_O1[0] + c2 * n4_O1[1])
    r2x, r2z = m.lift_rod
    bx, bz = m.lift_barrel
    n2 = _unit(r2x - (c1 * bx - s1 * bz), r2z - (s1 * bx + c1 * bz))
    return (
        (c1, s1),
        (c2, s2),
        (cos(-(phi1 + th2)), sin(-(phi1 + th2))),
        (ct, st),
        n2,
        n4,
        n4_O1,
        r2x * n2[1] - r2z * n2[0],
        r4x * n4[1] - r4z * n4[0],
    )


@register_jitable
def _distribute(m, frames, F1, F2):
    """The force distribution: ``f_c``, ``f_T1`` and ``f_T3`` from ``F1``, ``F2`` (linear)."""
    _, _, _, (ct, st), n2, n4, n4_O1, lever2, lever4 = frames
    # O2's required force: the tilt joint carries no moment about its axis,
    # so the tilt cylinder must supply it.
    f_c2 = F2[2] / lever4
    f_T3 = (F2[0] - f_c2 * n4[0], F2[1] - f_c2 * n4[1])
    # O1 must deliver what O2 needs through B3 and B4, plus its own F*.
    px, pz = m.tilt_pivot
    b4x, b4z = m.tilt_barrel
    F_B3 = (ct * f_T3[0] - st * f_T3[1], st * f_T3[0] + ct * f_T3[1])
    f_c1 = (
        F1[2] + (px * F_B3[1] - pz * F_B3[0]) + f_c2 * (b4x * n4_O1[1] - b4z * n4_O1[0])
    ) / lever2
    f_T1 = (
        F1[0] - f_c1 * n2[0] + F_B3[0] + f_c2 * n4_O1[0],
        F1[1] - f_c1 * n2[1] + F_B3[1] + f_c2 * n4_O1[1],
    )
    return (f_c1, f_c2), f_T1, f_T3


@register_jitable
def _chain(m, frames, qd, w_r, a_r, K, theta2):
    """``rigid_chain`` on the lean constants: ``ChainResult``'s fields, in order."""
    (c1, s1), (c2, s2), (c12, s12), _, n2, n4, n4_O1, _, _ = frames
    w1, w2 = qd
    r1, r2 = w_r
    a1, a2 = a_r
    G = m.gravity
    # O1: the lift boom turns about its fixed pivot, so ``rigid_body_force``
    # with zero linear V_r reduces to these terms; gravity R(-phi1) (0, -G).
    gx, gz = s1 * G, -c1 * G
    t0, t1, t2, t3 = m.theta1
    wr1 = -w1 * r1
    F1 = (
        -gx * t0 + wr1 * t1 - a1 * t2,
        -gz * t0 + a1 * t1 + wr1 * t2,
        -gz * t1 + gx * t2 + a1 * t3 + K * (r1 - w1),
    )
    # O2: ^O2 V = U^T ^O1 V + z qdot_2, the same for the required twist.
    px, pz = m.tilt_pivot
    ux, uz = -pz * w1, px * w1
    V2 = (c2 * ux - s2 * uz, s2 * ux + c2 * uz, w1 + w2)
    ux, uz = -pz * r1, px * r1
    v2rx, v2rz = c2 * ux - s2 * uz, s2 * ux + c2 * uz
    V2r = (v2rx, v2rz, r1 + r2)
    ux, uz = -pz * a1, px * a1
    dx, dz = c2 * ux - s2 * uz, s2 * ux + c2 * uz
    # d/dt R^T = -qdot_2 J R^T, with the actual qdot_2.
    dV2r = (dx - w2 * -v2rz, dz - w2 * v2rx, a1 + a2)
    Y2 = rigid_body_regressor(V2[2], V2r, dV2r, (s12 * G, -c12 * G))
    F2 = regressor_force(Y2, theta2)
    F2 = (
        F2[0] + K * (v2rx - V2[0]),
        F2[1] + K * (v2rz - V2[1]),
        F2[2] + K * (V2r[2] - V2[2]),
    )
    f_c, f_T1, f_T3 = _distribute(m, frames, F1, F2)
    V1, V1r = (0.0, 0.0, w1), (0.0, 0.0, r1)
    return (V1, V2), (V1r, V2r), (F1, F2), Y2, f_c, f_T1, f_T3, n2, n4, n4_O1


def rigid_chain(model: ControllerModel, q, qd, w_r, a_r, K, theta2=None):
    """Required net forces of O1, O2 and their distribution to the cylinders.

    ``w_r``/``a_r`` are the required joint rates and accelerations. With
    ``w_r = qd``, ``a_r = qdd`` and ``K = 0`` this is the inverse dynamics.
    ``theta2`` replaces O2's inertial parameters (adaptation).
    """
    m = model.lean
    theta2 = m.theta2 if theta2 is None else tuple(theta2)
    return ChainResult(*_chain(m, _frames(m, q), qd, w_r, a_r, K, theta2))


@register_jitable
def _kappa(s, theta, low, high):
    """``s`` where ``theta`` may move that way, else 0 (the P-function's projection)."""
    if (theta <= low and s < 0) or (theta >= high and s > 0):
        return 0.0
    return s


@register_jitable
def adaptation_rate_of(V2, V2r, Y2, theta, rho, low, high):
    """``adaptation_rate`` on the chain's fields: O2's twists and regressor columns."""
    d0, d1, d2 = V2r[0] - V2[0], V2r[1] - V2[1], V2r[2] - V2[2]
    Ya, Yb, Yc, Yd = Y2
    return (
        rho[0] * _kappa(Ya[0] * d0 + Ya[1] * d1 + Ya[2] * d2, theta[0], low[0], high[0]),
        rho[1] * _kappa(Yb[0] * d0 + Yb[1] * d1 + Yb[2] * d2, theta[1], low[1], high[1]),
        rho[2] * _kappa(Yc[0] * d0 + Yc[1] * d1 + Yc[2] * d2, theta[2], low[2], high[2]),
        rho[3] * _kappa(Yd[0] * d0 + Yd[1] * d1 + Yd[2] * d2, theta[3], low[3], high[3]),
    )


def adaptation_rate(chain: ChainResult, theta, adaptation):
    """Zhu's P-function adaptation of O2: ``d theta_i/dt = rho_i s_i kappa_i``.

    ``s = Y^T (V_r - V)``; ``kappa_i = 0`` where ``theta_i`` sits on a bound
    and ``s_i`` would push it out, else 1. With ``1/2 sum (theta_i -
    theta_hat_i)^2 / rho_i`` added to O2's accompanying function, the
    parameter-error terms cancel in its virtual-stability inequality.
    """
    return list(
        adaptation_rate_of(
            chain.V[1],
            chain.V_r[1],
            chain.Y2,
            theta,
            adaptation.rho,
            adaptation.theta_min,
            adaptation.theta_max,
        )
    )


def inverse_dynamics(model: ControllerModel, q, qd, qdd):
    """Cylinder forces that give joint accelerations ``qdd`` (no control terms)."""
    m = model.lean
    return _chain(m, _frames(m, q), qd, qd, qdd, 0.0, m.theta2)[4]


@register_jitable
def forward_dynamics_of(m, q, qd, f_c):
    """``forward_dynamics`` on the lean constants."""
    frames = _frames(m, q)
    b = _chain(m, frames, qd, qd, (0.0, 0.0), 0.0, m.theta2)[4]
    _, i1x, i1z, I1 = m.theta1
    m2, i2x, i2z, I2 = m.theta2
    c2, s2 = frames[1]
    px, pz = m.tilt_pivot
    ax, az = c2 * -pz - s2 * px, s2 * -pz + c2 * px  # dV2r/dt per unit qddot_1
    A1 = _distribute(
        m, frames, (-i1z, i1x, I1), (m2 * ax - i2z, m2 * az + i2x, i2x * az - i2z * ax + I2)
    )[0]
    A2 = _distribute(m, frames, (0.0, 0.0, 0.0), (-i2z, i2x, I2))[0]
    r0, r1 = f_c[0] - b[0], f_c[1] - b[1]
    det = A1[0] * A2[1] - A2[0] * A1[1]
    return (r0 * A2[1] - A2[0] * r1) / det, (A1[0] * r1 - r0 * A1[1]) / det


def forward_dynamics(model: ControllerModel, q, qd, f_c):
    """Joint accelerations of the model under cylinder forces ``f_c``.

    The inverse dynamics is affine in ``qdd``: ``f = A qdd + b``. ``b`` is the
    chain at ``qdd = 0``; the columns of ``A`` are the distribution of the
    net forces' derivatives along each joint acceleration (``Y theta`` is
    linear in ``dV_r/dt``, see ``rigid_body_regressor``).
    """
    return forward_dynamics_of(model.lean, q, qd, f_c)


@dc.dataclass
class Required:
    """Required quantities of both cylinders at one instant."""

    x: tuple
    xdot: tuple
    xdot_r: tuple
    qdot_r: tuple
    chain: ChainResult
    f_pr: tuple


@register_jitable
def required_tuple(m, kin, q, qd, d, friction_at_required, theta2):
    """``required``'s fields as plain tuples: the controllers' per-step path.

    ``m``: ``model.lean``; ``kin``: each cylinder's ``piston(q)``; ``d``:
    ``x_d, xdot_d, xddot_d`` (6 values, lift then tilt); ``theta2``: O2's
    inertial parameters. The chain comes as ``ChainResult``'s fields, in order.
    """
    c1, c2 = m.cylinders
    v1, xr1, w1, a1 = _rates(c1, kin[0], qd[0], d[0], d[2], d[4])
    v2, xr2, w2, a2 = _rates(c2, kin[1], qd[1], d[1], d[3], d[5])
    chain = _chain(m, _frames(m, q), qd, (w1, w2), (a1, a2), m.K_A, theta2)
    f_c1, f_c2 = chain[4]
    if friction_at_required:
        f_pr = (f_c1 + _friction(c1, xr1), f_c2 + _friction(c2, xr2))  # eq. 16
    else:
        f_pr = (f_c1 + _friction(c1, v1), f_c2 + _friction(c2, v2))
    return (kin[0][0], kin[1][0]), (v1, v2), (xr1, xr2), (w1, w2), chain, f_pr


def _as_required(fields):
    x, xdot, xr, wr, chain, f_pr = fields
    return Required(x, xdot, xr, wr, ChainResult(*chain), f_pr)


def required(
    model: ControllerModel, q, qd, x_d, xd_d, xdd_d, friction_at_required=False, theta2=None
):
    """Required velocities (piston space, then joints) and forces, eqs. 16 and [9].

    Friction is compensated at the actual piston velocity (eq. 16 with eq. 5),
    or, with ``friction_at_required``, at the required one. The second keeps
    sensor noise out of ``f_pr`` and keeps Lemma 1's inequality: friction is
    monotone in velocity, so ``(xdot_r - xdot)(Y_f(xdot_r) - Y_f(xdot)) theta_f >= 0``
    only adds dissipation to eq. 27.
    """
    m = model.lean
    d = (*x_d, *xd_d, *xdd_d)
    kin = (m.cylinders[0].link.piston(q[0]), m.cylinders[1].link.piston(q[1]))
    theta2 = m.theta2 if theta2 is None else tuple(theta2)
    return _as_required(required_tuple(m, kin, q, qd, d, friction_at_required, theta2))


@register_jitable
def required_along_tuple(m, eps, q, qd, qdd, d, theta2, dtheta2):
    """``required_along``'s fields as plain tuples (see ``required_tuple``)."""
    q = (q[0] + eps * qd[0], q[1] + eps * qd[1])
    qd = (qd[0] + eps * qdd[0], qd[1] + eps * qdd[1])
    d = (
        d[0] + eps * d[2],
        d[1] + eps * d[3],
        d[2] + eps * d[4],
        d[3] + eps * d[5],
        d[4] + eps * d[6],
        d[5] + eps * d[7],
    )
    c1, c2 = m.cylinders
    kin = (c1.link.piston(q[0]), c2.link.piston(q[1]))
    theta2 = (
        theta2[0] + eps * dtheta2[0],
        theta2[1] + eps * dtheta2[1],
        theta2[2] + eps * dtheta2[2],
        theta2[3] + eps * dtheta2[3],
    )
    return required_tuple(m, kin, q, qd, d, False, theta2)


def required_along(model: ControllerModel, eps, q, qd, qdd, desired, theta2=None, dtheta2=None):
    """``required`` at the state moved by ``eps`` along its time derivative.

    ``desired`` is ``[x_d, xdot_d, xddot_d, xdddot_d]`` (8 values), so each
    reference moves along the next derivative; with ``eps = i h`` this is the
    complex step of the ideal controller. Without ``theta2`` the model's own
    parameters are used, and they do not move.
    """
    m = model.lean
    if theta2 is None:
        theta2, dtheta2 = m.theta2, (0.0, 0.0, 0.0, 0.0)
    fields = required_along_tuple(m, eps, q, qd, qdd, desired, tuple(theta2), tuple(dtheta2))
    return _as_required(fields)


@register_jitable
def model_cylinder_forces_of(m, p_a1, p_b1, p_a2, p_b2, xdot):
    c1, c2 = m.cylinders
    return (
        c1.area_a * p_a1 - c1.area_b * p_b1 - _friction(c1, xdot[0]),
        c2.area_a * p_a2 - c2.area_b * p_b2 - _friction(c2, xdot[1]),
    )


def model_cylinder_forces(model: ControllerModel, pressures, xdot):
    """``f_c = A_a p_a - A_b p_b - Y_f theta_f`` (eqs. 5-6) in the model."""
    (p_a1, p_b1), (p_a2, p_b2) = pressures
    return model_cylinder_forces_of(model.lean, p_a1, p_b1, p_a2, p_b2, xdot)


# Pressure split policies: f_pr -> (p_ar, p_br) with A_a p_ar - A_b p_br = f_pr (eq. 17).
# Each is a function of scalars (compiled with the laws) behind a small frozen dataclass.


@register_jitable
def _under(low, high, margin, p_supply):
    """The upper bound, capped ``margin`` below a measured supply pressure (inf: none)."""
    if p_supply - margin >= high:
        return high
    return max(low, p_supply - margin)


@dc.dataclass(frozen=True)
class Bounds:
    """Required pressures stay in ``[low, high]``; ``high`` is ``margin`` below supply."""

    low: float
    high: float
    margin: float = 0.0

    def under(self, p_supply):
        """The upper bound, capped ``margin`` below a measured supply pressure."""
        ps = math.inf if p_supply is None else p_supply
        return _under(self.low, self.high, self.margin, ps)


@register_jitable
def _clip(p, low, high):
    """``p`` held in ``[low, high]``, compared by its real part."""
    if p.real < low:
        return low
    if p.real > high:
        return high
    return p


@register_jitable
def _hold_b(p_b, f_pr, area_a, area_b, low, high):
    """Hold chamber b at ``p_b`` and meet the force with chamber a."""
    return _clip((f_pr + area_b * p_b) / area_a, low, high), p_b


@register_jitable
def _hold_a(p_a, f_pr, area_a, area_b, low, high):
    return p_a, _clip((area_a * p_a - f_pr) / area_b, low, high)


@register_jitable
def _floors(floor, pr, outflow_a, outflow_b, area_a, area_b, xdot_r):
    retract = -xdot_r
    out_a = area_a * (retract if retract.real >= 0.0 else 0.0) / outflow_a
    out_b = area_b * (xdot_r if xdot_r.real >= 0.0 else 0.0) / outflow_b
    floor_a, floor_b = pr + out_a * out_a, pr + out_b * out_b
    return (
        floor if floor >= floor_a.real else floor_a,
        floor if floor >= floor_b.real else floor_b,
    )


@register_jitable
def _min_pressure_split(s, f_pr, xdot_r, area_a, area_b, p_supply):
    low, high = s.low, _under(s.low, s.high, s.margin, p_supply)
    floor_a, floor_b = _floors(
        s.floor, s.return_pressure, s.outflow_a, s.outflow_b, area_a, area_b, xdot_r
    )
    if f_pr.real >= (area_a * floor_a - area_b * floor_b).real:
        return _hold_b(floor_b, f_pr, area_a, area_b, low, high)
    return _hold_a(floor_a, f_pr, area_a, area_b, low, high)


@register_jitable
def _eq32_split(s, f_pr, area_a, area_b, p_supply):
    low, high = s.low, _under(s.low, s.high, s.margin, p_supply)
    p_ar = _clip(s.p_a0 + s.alpha * (f_pr - s.f_pr0), low, high)
    p_br = (area_a * p_ar - f_pr) / area_b
    if p_br.real < low:
        return _hold_b(low, f_pr, area_a, area_b, low, high)
    if p_br.real > high:
        return _hold_b(high, f_pr, area_a, area_b, low, high)
    return p_ar, p_br


SplitParams = namedtuple(
    "SplitParams",
    "eq32 low high margin floor return_pressure outflow_a outflow_b alpha f_pr0 p_a0",
)  # both policies' constants, for compiled code; ``eq32`` picks the policy


@register_jitable
def split_pressures(s, f_pr, xdot_r, area_a, area_b, p_supply):
    """``(p_ar, p_br)`` of the policy ``s`` (a ``SplitParams``)."""
    if s.eq32:
        return _eq32_split(s, f_pr, area_a, area_b, p_supply)
    return _min_pressure_split(s, f_pr, xdot_r, area_a, area_b, p_supply)


# The ``SplitParams`` fields a policy leaves unused (outflows 1.0: never a division by zero).
_UNUSED_SPLIT_PARAMS = dict(
    floor=0.0, return_pressure=0.0, outflow_a=1.0, outflow_b=1.0, alpha=0.0, f_pr0=0.0, p_a0=0.0
)


class _SplitPolicy:
    """What both policies share: their ``SplitParams`` and the split through them."""

    def _params(self, eq32, **own):
        """``SplitParams`` from ``bounds`` and the policy's ``own`` constants."""
        b = self.bounds
        fields = {**_UNUSED_SPLIT_PARAMS, **own}
        return SplitParams(eq32=eq32, low=b.low, high=b.high, margin=b.margin, **fields)

    def split(self, f_pr, xdot_r, cyl, p_supply=None):
        """``(p_ar, p_br)`` for ``f_pr`` (``p_supply``: the measured supply, ``None``: none)."""
        ps = math.inf if p_supply is None else p_supply
        return split_pressures(self.params, f_pr, xdot_r, cyl.area_a, cyl.area_b, ps)


@dc.dataclass(frozen=True)
class MinPressureSplit(_SplitPolicy):
    """The lowest chamber pressures that meet ``f_pr`` and let the meter-out flow pass.

    Each chamber has a floor: ``p_floor``, raised while that chamber meters
    out so that its valve passes the required outflow ``A |xdot_r|`` at
    ``headroom`` of full opening: ``p_r + (A |xdot_r| / (c_n u_lim))^2``. If
    ``f_pr >= A_a floor_a - A_b floor_b`` chamber b sits at its floor and a
    carries the load; otherwise a sits at its floor. Continuous in ``f_pr``
    and ``xdot_r``.

    ``cyl`` (here and in ``Eq32Split``): anything with ``area_a`` and ``area_b``.
    """

    floor: float
    bounds: Bounds
    return_pressure: float
    outflow_a: float  # c_na u_lim: the a-to-return conductance at the usable opening
    outflow_b: float
    name: str = "min_pressure"

    @property
    def params(self):
        return self._params(
            False,
            floor=self.floor,
            return_pressure=self.return_pressure,
            outflow_a=self.outflow_a,
            outflow_b=self.outflow_b,
        )

    def floors(self, xdot_r, cyl):
        return _floors(
            self.floor,
            self.return_pressure,
            self.outflow_a,
            self.outflow_b,
            cyl.area_a,
            cyl.area_b,
            xdot_r,
        )


@dc.dataclass(frozen=True)
class Eq32Split(_SplitPolicy):
    """The paper's eq. 32 as reconstructed from its text (Sec. VI).

    ``p_ar = p_ad0 + alpha (f_pr - f_pr0)`` and ``p_br = (A_a p_ar - f_pr) / A_b``,
    both bounded: if ``p_br`` would leave its bounds it is held there and
    ``p_ar`` meets the force.
    """

    alpha: float
    f_pr0: float
    p_a0: float
    bounds: Bounds
    name: str = "eq32"

    @property
    def params(self):
        return self._params(True, alpha=self.alpha, f_pr0=self.f_pr0, p_a0=self.p_a0)


OUTFLOW_HEADROOM = 0.7  # meter-out valves plan for 70 % of full opening


def make_split(config: CraneConfig, smimo, k: int, f_pr0: float):
    """The split policy of the SMIMO settings ``smimo`` for cylinder ``k``, at ``f_pr0``."""
    h = config.hydraulics
    # the controller's model of the valve coefficients (VDC's ``model_flow_scale``)
    flow_scale = getattr(config.controller, "model_flow_scale", 1.0)
    bounds = Bounds(*smimo.pressure_bounds(h), smimo.pressure_margin)
    name, cyl = config.cylinders()[k]
    u_lim = OUTFLOW_HEADROOM * h.command_limit * flow_scale
    floor = MinPressureSplit(
        smimo.meter_out_pressure,
        bounds,
        h.return_pressure,
        cyl.valve.c_na * u_lim,
        cyl.valve.c_nb * u_lim,
    )
    if smimo.split_policy == "min_pressure":
        return floor
    p_a0, _ = floor.split(f_pr0, 0.0, cyl)
    return Eq32Split(getattr(smimo, name).alpha, f_pr0, p_a0, bounds)


def smimo_commands(model: ControllerModel, k, x, xdot, xdot_r, p, p_r, dp_r, ps=None):
    """Valve voltages ``u_1, u_2`` from eqs. 18-21 (with dead volumes and leakage).

    ``u_fa = A_a Q_a / V_a`` generalises eq. 12's ``Q_a / x`` to
    ``V_a = V0a + A_a x``; eq. 10 is then ``A_a/beta dp_a = u_fa - A_a^2 xdot/V_a``.
    ``ps``: the measured supply pressure (default: the model's).
    """
    ps = model.supply_pressure if ps is None else ps
    u1, u2, u_fad, u_fbd = model.lean.cylinders[k].smimo(
        x, xdot, xdot_r, p[0], p[1], p_r[0], p_r[1], dp_r[0], dp_r[1], ps
    )
    return (u1, u2), (u_fad, u_fbd)


def four_way_command(model: ControllerModel, k, x, xdot, xdot_r, p, f_pr, df_pr, ps=None):
    """The 4-way valve voltage from the load-pressure law of Zhu & Piedboeuf.

    ``u_f = A_a Q_a/V_a - A_b Q_b/V_b`` must equal
    ``dF_pr/beta + xdot (A_a^2/V_a + A_b^2/V_b) + Q_L (A_a/V_a + A_b/V_b)
    + k_f (f_pr - f_p) + k_x (xdot_r - xdot)``; it is inverted through the
    orifice law for the sign of ``u_f``.
    """
    ps = model.supply_pressure if ps is None else ps
    return model.lean.cylinders[k].four_way(x, xdot, xdot_r, p[0], p[1], f_pr, df_pr, ps)


def complex_step(f, h=1e-30):
    """Value and exact derivative of the real-analytic ``f(i h)`` parts (Squire & Trapp 1998)."""
    z = f(complex(0.0, h))
    if type(z) is tuple:
        return tuple([v.real for v in z]), tuple([v.imag / h for v in z])
    return z.real, z.imag / h
