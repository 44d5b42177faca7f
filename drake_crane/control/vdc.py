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

import numpy as np
from numba.extending import register_jitable

from drake_crane.config import CraneConfig, CylinderConfig, FrictionConfig
from drake_crane.model import friction
from drake_crane.model.geometry import CraneGeometry
from drake_crane.model.hydraulics import chamber_volumes, orifice_root
from drake_crane.model.jit import LinkageParams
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


ChainLink = namedtuple(
    "ChainLink", "prismatic pivot angle axis rod barrel"
)  # one joint of the chain in its parent body's frame, and its cylinder's pins (``ChainJoint``)
Lean = namedtuple("Lean", "cylinders links thetas fixed gravity K_A")
# ``fixed``: every link's adaptation slot (``_chain``) at -1, none adapting
AdaptingLink = namedtuple(
    "AdaptingLink", "index name field rho theta_min theta_max"
)  # one link whose inertial parameters adapt: its place in the chain (base to tip), its name,
# its settings' path in the configuration and its gains and bounds (``adaptation_rate_of``)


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
        links=tuple(
            ChainLink(
                prismatic=j.prismatic,
                pivot=j.pivot,
                angle=j.angle,
                axis=j.axis,
                rod=j.cylinder.rod_pin_child,
                barrel=j.cylinder.barrel_pin_parent,
            )
            for j in g.joints
        ),
        thetas=tuple(b.theta for b in model.bodies),
        fixed=tuple(-1 for _ in model.bodies),
        gravity=model.gravity,
        K_A=model.K_A,
    )


@dc.dataclass(frozen=True)
class ControllerModel:
    """The controller's own model of the crane and its cylinders.

    ``bodies``: one rigid body per link, base to tip (each the composite of its boom and
    what is welded to it). ``lean`` holds its constants, unpacked once at construction for
    the per-step paths, so the configs it holds must not change afterwards.
    """

    geometry: CraneGeometry
    bodies: tuple  # BodyParams per link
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


def controller_model(config: CraneConfig, geometry, bodies, gains) -> ControllerModel:
    """The controller's model, with the configured deliberate model errors.

    ``bodies``: each link's ``BodyParams`` as the controller believes them (its payload);
    ``gains``: each cylinder's ``CylinderGains`` as the valve set-up uses them.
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
        bodies=tuple(b.scaled(c.model_mass_scale) for b in bodies),
        K_A=c.K_A,
        gains=tuple(gains),
        cylinders=tuple(cylinders),
        frictions=tuple(c.model_friction(name) for name, _ in config.cylinders()),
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


@register_jitable
def _turn(c, s, v):
    """``v`` turned by the angle whose cosine and sine are ``c``, ``s``."""
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


@dc.dataclass
class ChainResult:
    """The rigid-body chain at one instant, one entry per link (base to tip), each in its
    body's own frame at its origin (the joint).

    ``V``/``V_r``: actual and required twists; ``F_star``: the required net forces;
    ``Y``: the regressor columns (for adaptation); ``f_c``: the required cylinder forces;
    ``f_T``: the required joint wrench on each link from its parent (a revolute joint
    carries no moment about its axis, a prismatic one no force along it); ``n``/``n_parent``:
    each cylinder's axis (barrel to rod) in its link's and in its parent's frame.
    """

    V: list
    V_r: list
    F_star: list
    Y: list
    f_c: list
    f_T: list
    n: list
    n_parent: list


@register_jitable
def _chain(m, q, qd, w_r, a_r, K, slots, adapted, G):
    """``rigid_chain`` on the lean constants: ``ChainResult``'s fields, in order.

    Zhu's open chain: the twists from the base to the tip through each joint's velocity
    transformation (``^k V = U_k^T ^(k-1) V + z_k qdot_k``), every link's required net
    force ``Y theta + K (V_r - V)`` (eq. 15 with [9]), then the force distribution from the
    tip to the base: what each link must receive is its own net force plus what it passes
    to its child through the joint and the child's cylinder's barrel pin. Link ``k``'s
    inertial parameters are ``adapted[slots[k]]`` where ``slots[k] >= 0`` (adaptation), else
    the model's; ``G``: gravity [m/s^2].
    """
    n = len(m.links)
    zero = 0.0 * (q[0] + qd[0] + w_r[0] + a_r[0])  # of the arguments' type
    V = []
    V_r = []
    F = []
    Y = []
    n_c = []
    n_p = []
    turns = []
    origins = []
    V_prev = (zero, zero, zero)
    Vr_prev = (zero, zero, zero)
    dVr_prev = (zero, zero, zero)
    phi = zero
    for k in range(n):
        L = m.links[k]
        if L.prismatic:  # the child slides along the axis: its frame keeps the joint's angle
            th = L.angle + zero
            d = _turn(cos(L.angle), sin(L.angle), L.axis)
            o = (L.pivot[0] + d[0] * q[k], L.pivot[1] + d[1] * q[k])
            do = (d[0] * qd[k], d[1] * qd[k])  # the origin's rate in the parent frame
        else:
            th = L.angle + q[k]
            o = (L.pivot[0] + zero, L.pivot[1] + zero)
            do = (zero, zero)
        c, s = cos(-th), sin(-th)  # R_k^T
        ct, st = cos(th), sin(th)  # R_k
        phi = phi + th
        # ^k V = R_k^T (v + w J o) + z_k qdot_k, the same for the required twist
        vx, vz, w = V_prev
        u = _turn(c, s, (vx - w * o[1], vz + w * o[0]))
        vx, vz, wr = Vr_prev
        ur = _turn(c, s, (vx - wr * o[1], vz + wr * o[0]))
        ax, az, dwr = dVr_prev
        # d/dt (v_r + w_r J o) with the actual d/dt o
        du = _turn(c, s, (ax - dwr * o[1] - wr * do[1], az + dwr * o[0] + wr * do[0]))
        if L.prismatic:
            ax_, az_ = L.axis
            Vk = (u[0] + ax_ * qd[k], u[1] + az_ * qd[k], w)
            Vrk = (ur[0] + ax_ * w_r[k], ur[1] + az_ * w_r[k], wr)
            dVrk = (du[0] + ax_ * a_r[k], du[1] + az_ * a_r[k], dwr)
        else:
            Vk = (u[0], u[1], w + qd[k])
            Vrk = (ur[0], ur[1], wr + w_r[k])
            # d/dt R_k^T = -qdot_k J R_k^T, with the actual qdot_k
            dVrk = (du[0] - qd[k] * -ur[1], du[1] - qd[k] * ur[0], dwr + a_r[k])
        Yk = rigid_body_regressor(Vk[2], Vrk, dVrk, (sin(-phi) * G, -cos(-phi) * G))
        if slots[k] >= 0:
            Fk = regressor_force(Yk, adapted[slots[k]])
        else:
            Fk = regressor_force(Yk, m.thetas[k])
        Fk = (
            Fk[0] + K * (Vrk[0] - Vk[0]),
            Fk[1] + K * (Vrk[1] - Vk[1]),
            Fk[2] + K * (Vrk[2] - Vk[2]),
        )
        # the cylinder's axis, barrel to rod, in the parent frame then the link's
        r = _turn(ct, st, L.rod)
        npk = _unit(o[0] + r[0] - L.barrel[0], o[1] + r[1] - L.barrel[1])
        V.append(Vk)
        V_r.append(Vrk)
        F.append(Fk)
        Y.append(Yk)
        n_p.append(npk)
        n_c.append(_turn(c, s, npk))
        turns.append((ct, st))
        origins.append(o)
        V_prev, Vr_prev, dVr_prev = Vk, Vrk, dVrk
    W = [F[k] for k in range(n)]
    f_c = [zero for _ in range(n)]
    f_T = [(zero, zero, zero) for _ in range(n)]
    for k in range(n - 1, -1, -1):
        L, Wk, nk = m.links[k], W[k], n_c[k]
        lever = L.rod[0] * nk[1] - L.rod[1] * nk[0]  # the moment of a unit pin force
        if L.prismatic:  # the cylinder carries the force along the joint, the joint the rest
            f = Wk[0] * nk[0] + Wk[1] * nk[1]
            T = (Wk[0] - f * nk[0], Wk[1] - f * nk[1], Wk[2] - f * lever)
        else:  # the joint carries no moment about its axis: the cylinder supplies it
            f = Wk[2] / lever
            T = (Wk[0] - f * nk[0], Wk[1] - f * nk[1], zero)
        f_c[k], f_T[k] = f, T
        if k > 0:  # the parent delivers it through the joint and the barrel pin
            ct, st = turns[k]
            F_B = _turn(ct, st, (T[0], T[1]))
            o, P, npk, b = origins[k], W[k - 1], n_p[k], L.barrel
            P = (P[0] + F_B[0], P[1] + F_B[1], P[2] + (o[0] * F_B[1] - o[1] * F_B[0]) + T[2])
            W[k - 1] = (
                P[0] + f * npk[0],
                P[1] + f * npk[1],
                P[2] + f * (b[0] * npk[1] - b[1] * npk[0]),
            )
    return V, V_r, F, Y, f_c, f_T, n_c, n_p


def _floats(values):
    return [float(v) for v in values]


def _slots(m, adapted):
    """``_chain``'s ``slots, adapted`` from ``{link index: theta}`` (``None``: no link)."""
    if not adapted:
        return m.fixed, []
    links = sorted(adapted)
    slots = [-1 for _ in m.thetas]
    for j, k in enumerate(links):
        slots[k] = j
    return tuple(slots), [tuple(map(float, adapted[k])) for k in links]


def rigid_chain(model: ControllerModel, q, qd, w_r, a_r, K, adapted=None):
    """Every link's required net force and their distribution to the cylinders.

    ``w_r``/``a_r`` are the required joint rates and accelerations. With
    ``w_r = qd``, ``a_r = qdd`` and ``K = 0`` this is the inverse dynamics.
    ``adapted``: ``{link index: theta}`` replacing those links' inertial parameters
    (adaptation).
    """
    m = model.lean
    args = [list(map(float, v)) for v in (q, qd, w_r, a_r)]
    return ChainResult(*_chain(m, *args, K, *_slots(m, adapted), m.gravity))


@register_jitable
def _kappa(s, theta, low, high):
    """``s`` where ``theta`` may move that way, else 0 (the P-function's projection)."""
    if (theta <= low and s < 0) or (theta >= high and s > 0):
        return 0.0
    return s


@register_jitable
def adaptation_rate_of(V, V_r, Y, theta, rho, low, high):
    """``adaptation_rate`` on one link's twists and regressor columns."""
    d0, d1, d2 = V_r[0] - V[0], V_r[1] - V[1], V_r[2] - V[2]
    Ya, Yb, Yc, Yd = Y
    return (
        rho[0] * _kappa(Ya[0] * d0 + Ya[1] * d1 + Ya[2] * d2, theta[0], low[0], high[0]),
        rho[1] * _kappa(Yb[0] * d0 + Yb[1] * d1 + Yb[2] * d2, theta[1], low[1], high[1]),
        rho[2] * _kappa(Yc[0] * d0 + Yc[1] * d1 + Yc[2] * d2, theta[2], low[2], high[2]),
        rho[3] * _kappa(Yd[0] * d0 + Yd[1] * d1 + Yd[2] * d2, theta[3], low[3], high[3]),
    )


@register_jitable
def adaptation_rates_of(chain, slots, adapted, rho, low, high, out):
    """``out[4 j : 4 j + 4]``: the rates of ``adapted[j]``, the parameters of the link ``k``
    with ``slots[k] = j`` (``adaptation_rate_of`` with that link's ``rho[k]``, ``low[k]``,
    ``high[k]``); ``chain``: ``ChainResult``'s fields."""
    for k in range(len(slots)):
        j = slots[k]
        if j >= 0:
            r = adaptation_rate_of(
                chain[0][k], chain[1][k], chain[3][k], adapted[j], rho[k], low[k], high[k]
            )
            for i in range(4):
                out[4 * j + i] = r[i]


def adaptation_rate(chain: ChainResult, adapted, links):
    """Zhu's P-function adaptation of each adapting link: ``d theta_i/dt = rho_i s_i kappa_i``.

    ``s = Y^T (V_r - V)`` of that link; ``kappa_i = 0`` where ``theta_i`` sits on a bound
    and ``s_i`` would push it out, else 1. With ``1/2 sum (theta_i - theta_hat_i)^2 /
    rho_i`` of every adapting link added to the accompanying functions, the
    parameter-error terms cancel in the virtual-stability inequality of each.
    ``adapted``: ``{link index: theta}``; ``links``: their ``AdaptingLink`` settings.
    Returns ``{link index: dtheta/dt}``.
    """
    n = len(chain.V)
    slots, thetas = [-1] * n, []
    rho, low, high = [(0.0,) * 4] * n, [(0.0,) * 4] * n, [(0.0,) * 4] * n
    for j, a in enumerate(sorted(links, key=lambda a: a.index)):
        slots[a.index] = j
        thetas.append(tuple(map(float, adapted[a.index])))
        rho[a.index], low[a.index], high[a.index] = a.rho, a.theta_min, a.theta_max
    fields = (chain.V, chain.V_r, chain.F_star, chain.Y)
    out = np.zeros(4 * len(thetas))
    adaptation_rates_of(fields, slots, thetas, rho, low, high, out)
    return {k: list(out[4 * slots[k] : 4 * slots[k] + 4]) for k in adapted}


def inverse_dynamics(model: ControllerModel, q, qd, qdd):
    """Cylinder forces that give joint accelerations ``qdd`` (no control terms)."""
    m = model.lean
    qd = list(map(float, qd))
    return _chain(
        m, list(map(float, q)), qd, qd, list(map(float, qdd)), 0.0, m.fixed, m.thetas, m.gravity
    )[4]


@register_jitable
def solve(A, b):
    """``A x = b`` by Gaussian elimination with partial pivoting (``A`` and ``b`` overwritten):
    the same floats in Python and compiled."""
    n = len(b)
    for i in range(n):
        p = i
        for r in range(i + 1, n):
            if abs(A[r, i]) > abs(A[p, i]):
                p = r
        if p != i:
            for j in range(n):
                A[i, j], A[p, j] = A[p, j], A[i, j]
            b[i], b[p] = b[p], b[i]
        for r in range(i + 1, n):
            f = A[r, i] / A[i, i]
            for j in range(i, n):
                A[r, j] -= f * A[i, j]
            b[r] -= f * b[i]
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]
    return x


@register_jitable
def forward_dynamics_of(m, q, qd, f_c):
    """``forward_dynamics`` on the lean constants."""
    n = len(m.links)
    still = [0.0 for _ in range(n)]
    b = _chain(m, q, qd, qd, still, 0.0, m.fixed, m.thetas, m.gravity)[4]
    A = np.empty((n, n))
    for j in range(n):
        e = [0.0 for _ in range(n)]
        e[j] = 1.0
        column = _chain(m, q, still, still, e, 0.0, m.fixed, m.thetas, 0.0)[4]
        for i in range(n):
            A[i, j] = column[i]
    r = np.empty(n)
    for i in range(n):
        r[i] = f_c[i] - b[i]
    return solve(A, r)


def forward_dynamics(model: ControllerModel, q, qd, f_c):
    """Joint accelerations of the model under cylinder forces ``f_c``.

    The inverse dynamics is affine in ``qdd``: ``f = A qdd + b``. ``b`` is the
    chain at ``qdd = 0``; column ``j`` of ``A`` is the chain at rest, without
    gravity, at ``qdd = e_j`` (``Y theta`` is linear in ``dV_r/dt``, see
    ``rigid_body_regressor``).
    """
    q, qd = list(map(float, q)), list(map(float, qd))
    return tuple(forward_dynamics_of(model.lean, q, qd, list(map(float, f_c))))


@dc.dataclass
class Required:
    """Required quantities of every cylinder at one instant."""

    x: list
    xdot: list
    xdot_r: list
    qdot_r: list
    chain: ChainResult
    f_pr: list


@register_jitable
def required_tuple(m, kin, q, qd, d, friction_at_required, slots, adapted):
    """``required``'s fields as plain lists: the controllers' per-step path.

    ``m``: ``model.lean``; ``kin``: each cylinder's ``piston(q)``; ``d``:
    ``x_d, xdot_d, xddot_d`` (``3 n`` values, each for every cylinder in turn);
    ``slots``/``adapted``: the adapting links' parameters (``_chain``). The chain comes as
    ``ChainResult``'s fields, in order.
    """
    n = len(m.cylinders)
    x = []
    v = []
    xr = []
    w = []
    a = []
    for k in range(n):
        c = m.cylinders[k]
        vk, xrk, wk, ak = _rates(c, kin[k], qd[k], d[k], d[n + k], d[2 * n + k])
        x.append(kin[k][0])
        v.append(vk)
        xr.append(xrk)
        w.append(wk)
        a.append(ak)
    chain = _chain(m, q, qd, w, a, m.K_A, slots, adapted, m.gravity)
    f_c = chain[4]
    f_pr = []
    for k in range(n):
        c = m.cylinders[k]
        if friction_at_required:
            f_pr.append(f_c[k] + _friction(c, xr[k]))  # eq. 16
        else:
            f_pr.append(f_c[k] + _friction(c, v[k]))
    return x, v, xr, w, chain, f_pr


def _as_required(fields):
    x, xdot, xr, wr, chain, f_pr = fields
    return Required(x, xdot, xr, wr, ChainResult(*chain), f_pr)


@register_jitable
def pistons(m, q):
    """Each cylinder's ``piston(q_k)``: ``x, J_x, dJ_x/dq``."""
    return [m.cylinders[k].link.piston(q[k]) for k in range(len(q))]


def required(
    model: ControllerModel, q, qd, x_d, xd_d, xdd_d, friction_at_required=False, adapted=None
):
    """Required velocities (piston space, then joints) and forces, eqs. 16 and [9].

    Friction is compensated at the actual piston velocity (eq. 16 with eq. 5),
    or, with ``friction_at_required``, at the required one. The second keeps
    sensor noise out of ``f_pr`` and keeps Lemma 1's inequality: friction is
    monotone in velocity, so ``(xdot_r - xdot)(Y_f(xdot_r) - Y_f(xdot)) theta_f >= 0``
    only adds dissipation to eq. 27. ``adapted``: ``{link index: theta}`` (``rigid_chain``).
    """
    m = model.lean
    q, qd = list(map(float, q)), list(map(float, qd))
    d = _floats([*x_d, *xd_d, *xdd_d])
    fields = required_tuple(m, pistons(m, q), q, qd, d, friction_at_required, *_slots(m, adapted))
    return _as_required(fields)


@register_jitable
def required_along_tuple(m, eps, q, qd, qdd, d, slots, adapted, rates):
    """``required_along``'s fields as plain lists (see ``required_tuple``); ``rates``: the
    adapted parameters' rates, ``adapted``'s entry by entry."""
    n = len(m.cylinders)
    qe = [q[k] + eps * qd[k] for k in range(n)]
    qde = [qd[k] + eps * qdd[k] for k in range(n)]
    de = [d[i] + eps * d[n + i] for i in range(3 * n)]
    kin = pistons(m, qe)
    moved = [
        (
            adapted[j][0] + eps * rates[j][0],
            adapted[j][1] + eps * rates[j][1],
            adapted[j][2] + eps * rates[j][2],
            adapted[j][3] + eps * rates[j][3],
        )
        for j in range(len(adapted))
    ]
    return required_tuple(m, kin, qe, qde, de, False, slots, moved)


def required_along(model: ControllerModel, eps, q, qd, qdd, desired, adapted=None, rates=None):
    """``required`` at the state moved by ``eps`` along its time derivative.

    ``desired`` is ``[x_d, xdot_d, xddot_d, xdddot_d]`` (``4 n`` values), so each
    reference moves along the next derivative; with ``eps = i h`` this is the
    complex step of the ideal controller. ``adapted``/``rates``: ``{link index: theta}``
    and ``{link index: dtheta/dt}`` of the adapting links; the other links keep the
    model's own parameters, and they do not move.
    """
    m = model.lean
    slots, thetas = _slots(m, adapted)
    moving = [tuple(map(float, rates[k])) for k in sorted(adapted)] if adapted else []
    args = [_floats(v) for v in (q, qd, qdd, desired)]
    return _as_required(required_along_tuple(m, eps, *args, slots, thetas, moving))


@register_jitable
def model_cylinder_forces_of(m, p, xdot):
    """``model_cylinder_forces`` on the lean constants; ``p``: ``[p_a, p_b]`` per cylinder."""
    n = len(m.cylinders)
    out = np.empty(n)
    for k in range(n):
        c = m.cylinders[k]
        out[k] = c.area_a * p[2 * k] - c.area_b * p[2 * k + 1] - _friction(c, xdot[k])
    return out


def model_cylinder_forces(model: ControllerModel, pressures, xdot):
    """``f_c = A_a p_a - A_b p_b - Y_f theta_f`` (eqs. 5-6) in the model."""
    p = np.array([v for pair in pressures for v in pair], dtype=float)
    return tuple(model_cylinder_forces_of(model.lean, p, np.asarray(xdot, dtype=float)))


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
    if type(z) in (tuple, list):
        return tuple([v.real for v in z]), tuple([v.imag / h for v in z])
    return z.real, z.imag / h
