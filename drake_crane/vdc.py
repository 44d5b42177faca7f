"""Virtual Decomposition Control of the crane: the math, free of Drake systems.

Decomposition (paper Fig. 4, DESIGN.md section 3): base O0 -> lift joint
chain (B1 -> T1) and lift cylinder (B2 -> T2) -> lift boom O1 -> tilt joint
chain (B3 -> T3) and tilt cylinder (B4 -> T4) -> tilt boom O2 -> free end G.

Planar spatial vectors are ``(x, z, about -y)``: velocities ``V = (v, w)``
and forces ``F = (f, n)`` in the body frame at its origin (O1 at the lift
pivot, O2 at the tilt pivot). The out-of-plane components are identically
zero for this mechanism, so they add nothing to any virtual power flow.

Every function takes real or complex numbers: the ideal-mode controller
differentiates the required pressures along the state by complex step.
"""

import dataclasses as dc

from drake_crane import friction
from drake_crane.config import CraneConfig, CylinderConfig
from drake_crane.geometry import CraneGeometry, cross, perp, rot, sqrt
from drake_crane.hydraulics import chamber_volumes, orifice_root
from drake_crane.plant import BodyParams

GRAVITY = 9.81


@dc.dataclass(frozen=True)
class ControllerModel:
    """The controller's own model of the crane and its cylinders."""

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


def controller_model(config: CraneConfig, geometry, lift_body, tilt_body) -> ControllerModel:
    """The controller's model, with the configured deliberate model errors."""
    c, h = config.controller, config.hydraulics
    cylinders = []
    for _, cyl, _, _ in config.cylinders():
        v = cyl.valve
        s = c.model_flow_scale
        valve = dc.replace(v, c_pa=v.c_pa * s, c_na=v.c_na * s, c_pb=v.c_pb * s, c_nb=v.c_nb * s)
        cylinders.append(dc.replace(cyl, valve=valve))
    return ControllerModel(
        geometry=geometry,
        lift_body=lift_body.scaled(c.model_mass_scale),
        tilt_body=tilt_body.scaled(c.model_mass_scale),
        K_A=c.K_A,
        gains=tuple(g for _, _, g, _ in config.cylinders()),
        cylinders=tuple(cylinders),
        frictions=(c.model_friction_lift, c.model_friction_tilt),
        bulk_modulus=h.bulk_modulus if c.model_bulk_modulus is None else c.model_bulk_modulus,
        supply_pressure=h.supply_pressure,
        return_pressure=h.return_pressure,
        laminar_pressure=h.laminar_pressure,
    )


def rigid_body_regressor(w, V_r, dV_r, g_B):
    """The columns of ``Y`` in ``Y theta = M dV_r/dt + C(w) V_r + G`` (Zhu).

    For a planar rigid body with ``theta = (m, m c_x, m c_z, I_o)``,
    ``M = [[m I, m J c], [m (J c)^T, I_o]]`` and
    ``C(w) = [[m w J, -m w c], [m w c^T, 0]]``, so that ``C + C^T = 0``;
    ``w`` is the actual angular velocity and ``g_B`` gravity in the body frame.
    """
    (vx, vz), wr = V_r[:2], V_r[2]
    (ax, az), dw = dV_r[:2], dV_r[2]
    gx, gz = g_B
    return (
        (ax - w * vz - gx, az + w * vx - gz, 0.0),
        (-w * wr, dw, az + w * vx - gz),
        (-dw, -w * wr, -ax + w * vz + gx),
        (0.0, 0.0, dw),
    )


def regressor_force(Y, theta):
    """``Y theta``."""
    return tuple(sum(Y[j][i] * theta[j] for j in range(4)) for i in range(3))


def rigid_body_force(theta, w, V_r, dV_r, g_B):
    """``Y theta`` of a planar rigid body with parameters ``theta``."""
    return regressor_force(rigid_body_regressor(w, V_r, dV_r, g_B), theta)


def _unit(v):
    norm = sqrt(v[0] * v[0] + v[1] * v[1])
    return (v[0] / norm, v[1] / norm)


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


def rigid_chain(model: ControllerModel, q, qd, w_r, a_r, K, theta2=None):
    """Required net forces of O1, O2 and their distribution to the cylinders.

    ``w_r``/``a_r`` are the required joint rates and accelerations. With
    ``w_r = qd``, ``a_r = qdd`` and ``K = 0`` this is the inverse dynamics.
    ``theta2`` replaces O2's inertial parameters (adaptation).
    """
    g = model.geometry
    phi1 = g.lift_angle + q[0]
    th2 = g.tilt_angle + q[1]
    grav = (0.0, -model.gravity)
    # O1: the lift boom turns about its fixed pivot.
    V1 = (0.0, 0.0, qd[0])
    V1r = (0.0, 0.0, w_r[0])
    dV1r = (0.0, 0.0, a_r[0])
    F1 = rigid_body_force(model.lift_body.theta, qd[0], V1r, dV1r, rot(-phi1, grav))
    F1 = tuple(F1[i] + K * (V1r[i] - V1[i]) for i in range(3))
    # O2: ^O2 V = U^T ^O1 V + z qdot_2, the same for the required twist.
    Jp = perp(g.tilt_pivot)
    v2 = rot(-th2, (Jp[0] * qd[0], Jp[1] * qd[0]))
    v2r = rot(-th2, (Jp[0] * w_r[0], Jp[1] * w_r[0]))
    d = rot(-th2, (Jp[0] * a_r[0], Jp[1] * a_r[0]))
    pv = perp(v2r)  # d/dt R^T = -qdot_2 J R^T, with the actual qdot_2
    V2 = (v2[0], v2[1], qd[0] + qd[1])
    V2r = (v2r[0], v2r[1], w_r[0] + w_r[1])
    dV2r = (d[0] - qd[1] * pv[0], d[1] - qd[1] * pv[1], a_r[0] + a_r[1])
    Y2 = rigid_body_regressor(V2[2], V2r, dV2r, rot(-(phi1 + th2), grav))
    F2 = regressor_force(Y2, model.tilt_body.theta if theta2 is None else theta2)
    F2 = tuple(F2[i] + K * (V2r[i] - V2[i]) for i in range(3))
    # O2's required force: the tilt joint carries no moment about its axis,
    # so the tilt cylinder must supply it.
    r4 = g.tilt.rod_pin_child
    rod4_O1 = tuple(g.tilt_pivot[i] + rot(th2, r4)[i] for i in range(2))
    b4 = g.tilt.barrel_pin_parent
    n4_O1 = _unit((rod4_O1[0] - b4[0], rod4_O1[1] - b4[1]))
    n4 = rot(-th2, n4_O1)
    f_c2 = F2[2] / cross(r4, n4)
    f_T3 = (F2[0] - f_c2 * n4[0], F2[1] - f_c2 * n4[1])
    # O1 must deliver what O2 needs through B3 and B4, plus its own F*.
    r2 = g.lift.rod_pin_child
    b2 = rot(
        -phi1,
        (
            g.lift.barrel_pin_parent[0] - g.lift_pivot[0],
            g.lift.barrel_pin_parent[1] - g.lift_pivot[1],
        ),
    )
    n2 = _unit((r2[0] - b2[0], r2[1] - b2[1]))
    F_B3 = rot(th2, f_T3)
    f_c1 = (F1[2] + cross(g.tilt_pivot, F_B3) + f_c2 * cross(b4, n4_O1)) / cross(r2, n2)
    f_T1 = tuple(F1[i] - f_c1 * n2[i] + F_B3[i] + f_c2 * n4_O1[i] for i in range(2))
    return ChainResult(
        V=(V1, V2),
        V_r=(V1r, V2r),
        F_star=(F1, F2),
        Y2=Y2,
        f_c=(f_c1, f_c2),
        f_T1=f_T1,
        f_T3=f_T3,
        n2=n2,
        n4=n4,
        n4_O1=n4_O1,
    )


def adaptation_rate(chain: ChainResult, theta, adaptation):
    """Zhu's P-function adaptation of O2: ``d theta_i/dt = rho_i s_i kappa_i``.

    ``s = Y^T (V_r - V)``; ``kappa_i = 0`` where ``theta_i`` sits on a bound
    and ``s_i`` would push it out, else 1. With ``1/2 sum (theta_i -
    theta_hat_i)^2 / rho_i`` added to O2's accompanying function, the
    parameter-error terms cancel in its virtual-stability inequality.
    """
    dV = [chain.V_r[1][i] - chain.V[1][i] for i in range(3)]
    rates = []
    for j in range(4):
        s = sum(chain.Y2[j][i] * dV[i] for i in range(3))
        if (theta[j] <= adaptation.theta_min[j] and s < 0) or (
            theta[j] >= adaptation.theta_max[j] and s > 0
        ):
            s = 0.0
        rates.append(adaptation.rho[j] * s)
    return rates


def inverse_dynamics(model: ControllerModel, q, qd, qdd):
    """Cylinder forces that give joint accelerations ``qdd`` (no control terms)."""
    return rigid_chain(model, q, qd, qd, qdd, 0.0).f_c


def forward_dynamics(model: ControllerModel, q, qd, f_c):
    """Joint accelerations of the model under cylinder forces ``f_c``.

    The inverse dynamics is affine in ``qdd``: ``f = A qdd + b``.
    """
    b = inverse_dynamics(model, q, qd, (0.0, 0.0))
    a1 = inverse_dynamics(model, q, qd, (1.0, 0.0))
    a2 = inverse_dynamics(model, q, qd, (0.0, 1.0))
    A = ((a1[0] - b[0], a2[0] - b[0]), (a1[1] - b[1], a2[1] - b[1]))
    r = (f_c[0] - b[0], f_c[1] - b[1])
    det = A[0][0] * A[1][1] - A[0][1] * A[1][0]
    return (
        (r[0] * A[1][1] - A[0][1] * r[1]) / det,
        (A[0][0] * r[1] - r[0] * A[1][0]) / det,
    )


@dc.dataclass
class Required:
    """Required quantities of both cylinders at one instant."""

    x: tuple
    xdot: tuple
    xdot_r: tuple
    qdot_r: tuple
    chain: ChainResult
    f_pr: tuple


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
    x, xdot, xr, wr, ar = [], [], [], [], []
    for k, cyl in enumerate(model.geometry.cylinders):
        xk, J, dJ = cyl.piston(q[k])
        vk = J * qd[k]
        lam = model.gains[k].lambda_
        xr_dot = xd_d[k] + lam * (x_d[k] - xk)
        xr_ddot = xdd_d[k] + lam * (xd_d[k] - vk)
        w = xr_dot / J  # qdot_r = xdot_r / J_x(q)
        x.append(xk)
        xdot.append(vk)
        xr.append(xr_dot)
        wr.append(w)
        ar.append((xr_ddot - dJ * qd[k] * w) / J)
    chain = rigid_chain(model, q, qd, wr, ar, model.K_A, theta2)
    v_f = xr if friction_at_required else xdot
    f_pr = tuple(
        chain.f_c[k] + friction.friction_force(v_f[k], model.frictions[k])  # eq. 16
        for k in range(2)
    )
    return Required(tuple(x), tuple(xdot), tuple(xr), tuple(wr), chain, f_pr)


def required_along(model: ControllerModel, eps, q, qd, qdd, desired, theta2=None, dtheta2=None):
    """``required`` at the state moved by ``eps`` along its time derivative.

    ``desired`` is ``[x_d, xdot_d, xddot_d, xdddot_d]`` (8 values), so each
    reference moves along the next derivative; with ``eps = i h`` this is the
    complex step of the ideal controller.
    """
    d = desired
    return required(
        model,
        (q[0] + eps * qd[0], q[1] + eps * qd[1]),
        (qd[0] + eps * qdd[0], qd[1] + eps * qdd[1]),
        (d[0] + eps * d[2], d[1] + eps * d[3]),
        (d[2] + eps * d[4], d[3] + eps * d[5]),
        (d[4] + eps * d[6], d[5] + eps * d[7]),
        theta2=None if theta2 is None else [t + eps * r for t, r in zip(theta2, dtheta2)],
    )


def model_cylinder_forces(model: ControllerModel, pressures, xdot):
    """``f_c = A_a p_a - A_b p_b - Y_f theta_f`` (eqs. 5-6) in the model."""
    return tuple(
        model.cylinders[k].area_a * pressures[k][0]
        - model.cylinders[k].area_b * pressures[k][1]
        - friction.friction_force(xdot[k], model.frictions[k])
        for k in range(2)
    )


# Pressure split policies: f_pr -> (p_ar, p_br) with A_a p_ar - A_b p_br = f_pr (eq. 17).


def _re(z):
    return z.real if isinstance(z, complex) else z


@dc.dataclass(frozen=True)
class Bounds:
    """Required pressures stay in ``[low, high]``; ``high`` is ``margin`` below supply."""

    low: float
    high: float
    margin: float = 0.0

    def under(self, p_supply):
        """These bounds, capped ``margin`` below a measured supply pressure."""
        if p_supply is None or p_supply - self.margin >= self.high:
            return self
        return Bounds(self.low, max(self.low, p_supply - self.margin), self.margin)

    def clip(self, p):
        if _re(p) < self.low:
            return self.low
        if _re(p) > self.high:
            return self.high
        return p


def _hold_b(p_b, f_pr, cyl: CylinderConfig, bounds: Bounds):
    """Hold chamber b at ``p_b`` and meet the force with chamber a."""
    return bounds.clip((f_pr + cyl.area_b * p_b) / cyl.area_a), p_b


def _hold_a(p_a, f_pr, cyl: CylinderConfig, bounds: Bounds):
    return p_a, bounds.clip((cyl.area_a * p_a - f_pr) / cyl.area_b)


def _larger(a, b):
    return a if _re(a) >= _re(b) else b


@dc.dataclass(frozen=True)
class MinPressureSplit:
    """The lowest chamber pressures that meet ``f_pr`` and let the meter-out flow pass.

    Each chamber has a floor: ``p_floor``, raised while that chamber meters
    out so that its valve passes the required outflow ``A |xdot_r|`` at
    ``headroom`` of full opening: ``p_r + (A |xdot_r| / (c_n u_lim))^2``. If
    ``f_pr >= A_a floor_a - A_b floor_b`` chamber b sits at its floor and a
    carries the load; otherwise a sits at its floor. Continuous in ``f_pr``
    and ``xdot_r``.
    """

    floor: float
    bounds: Bounds
    return_pressure: float
    outflow_a: float  # c_na u_lim: the a-to-return conductance at the usable opening
    outflow_b: float
    name: str = "min_pressure"

    def floors(self, xdot_r, cyl: CylinderConfig):
        out_a = cyl.area_a * _larger(-xdot_r, 0.0) / self.outflow_a
        out_b = cyl.area_b * _larger(xdot_r, 0.0) / self.outflow_b
        return (
            _larger(self.floor, self.return_pressure + out_a * out_a),
            _larger(self.floor, self.return_pressure + out_b * out_b),
        )

    def split(self, f_pr, xdot_r, cyl: CylinderConfig, p_supply=None):
        bounds = self.bounds.under(p_supply)
        floor_a, floor_b = self.floors(xdot_r, cyl)
        if _re(f_pr) >= _re(cyl.area_a * floor_a - cyl.area_b * floor_b):
            return _hold_b(floor_b, f_pr, cyl, bounds)
        return _hold_a(floor_a, f_pr, cyl, bounds)


@dc.dataclass(frozen=True)
class Eq32Split:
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

    def split(self, f_pr, xdot_r, cyl: CylinderConfig, p_supply=None):
        bounds = self.bounds.under(p_supply)
        p_ar = bounds.clip(self.p_a0 + self.alpha * (f_pr - self.f_pr0))
        p_br = (cyl.area_a * p_ar - f_pr) / cyl.area_b
        if _re(p_br) < bounds.low:
            return _hold_b(bounds.low, f_pr, cyl, bounds)
        if _re(p_br) > bounds.high:
            return _hold_b(bounds.high, f_pr, cyl, bounds)
        return p_ar, p_br


OUTFLOW_HEADROOM = 0.7  # meter-out valves plan for 70 % of full opening


def make_split(config: CraneConfig, k: int, f_pr0: float):
    """The configured split policy for cylinder ``k``, anchored at ``f_pr0``."""
    c, h = config.controller, config.hydraulics
    bounds = Bounds(
        h.return_pressure + c.pressure_margin,
        h.supply_pressure - c.pressure_margin,
        c.pressure_margin,
    )
    cyl = config.cylinders()[k][1]
    u_lim = OUTFLOW_HEADROOM * h.command_limit * c.model_flow_scale
    floor = MinPressureSplit(
        c.meter_out_pressure,
        bounds,
        h.return_pressure,
        cyl.valve.c_na * u_lim,
        cyl.valve.c_nb * u_lim,
    )
    if c.split_policy == "min_pressure":
        return floor
    p_a0, _ = floor.split(f_pr0, 0.0, cyl)
    return Eq32Split(config.cylinders()[k][2].alpha, f_pr0, p_a0, bounds)


def _inv_root(dp, model: ControllerModel):
    """``v(dp)`` for the inversions, kept >= 0.1 as eq. 9 does at ``dp = 0``."""
    return max(orifice_root(dp, model.laminar_pressure), 0.1)


def _valve_law_terms(model: ControllerModel, k, ps):
    """Cylinder ``k``'s model, gains, bulk modulus, return and (measured) supply pressure."""
    ps = model.supply_pressure if ps is None else ps
    return model.cylinders[k], model.gains[k], model.bulk_modulus, model.return_pressure, ps


def smimo_commands(model: ControllerModel, k, x, xdot, xdot_r, p, p_r, dp_r, ps=None):
    """Valve voltages ``u_1, u_2`` from eqs. 18-21 (with dead volumes and leakage).

    ``u_fa = A_a Q_a / V_a`` generalises eq. 12's ``Q_a / x`` to
    ``V_a = V0a + A_a x``; eq. 10 is then ``A_a/beta dp_a = u_fa - A_a^2 xdot/V_a``.
    ``ps``: the measured supply pressure (default: the model's).
    """
    cyl, gains, beta, pr, ps = _valve_law_terms(model, k, ps)
    A_a, A_b = cyl.area_a, cyl.area_b
    V_a, V_b = chamber_volumes(x, cyl)
    q_leak = cyl.leakage * (p[0] - p[1])
    dv = xdot_r - xdot
    u_fad = (
        A_a / beta * dp_r[0]
        + A_a * A_a * xdot / V_a
        + A_a * q_leak / V_a
        + gains.k_fa * (A_a * p_r[0] - A_a * p[0])
        + gains.k_x * dv
    )  # eq. 18
    u_fbd = (
        A_b / beta * dp_r[1]
        - A_b * A_b * xdot / V_b
        - A_b * q_leak / V_b
        + gains.k_fb * (A_b * p_r[1] - A_b * p[1])
        - gains.k_x * dv
    )  # eq. 19
    v = cyl.valve
    q_a, q_b = u_fad * V_a / A_a, u_fbd * V_b / A_b
    u1 = (
        q_a / (v.c_pa * _inv_root(ps - p[0], model))
        if q_a >= 0
        else (q_a / (v.c_na * _inv_root(p[0] - pr, model)))
    )  # eq. 20
    u2 = (
        q_b / (v.c_pb * _inv_root(ps - p[1], model))
        if q_b >= 0
        else (q_b / (v.c_nb * _inv_root(p[1] - pr, model)))
    )  # eq. 21
    return (u1, u2), (u_fad, u_fbd)


def four_way_command(model: ControllerModel, k, x, xdot, xdot_r, p, f_pr, df_pr, ps=None):
    """The 4-way valve voltage from the load-pressure law of Zhu & Piedboeuf.

    ``u_f = A_a Q_a/V_a - A_b Q_b/V_b`` must equal
    ``dF_pr/beta + xdot (A_a^2/V_a + A_b^2/V_b) + Q_L (A_a/V_a + A_b/V_b)
    + k_f (f_pr - f_p) + k_x (xdot_r - xdot)``; it is inverted through the
    orifice law for the sign of ``u_f``.
    """
    cyl, gains, beta, pr, ps = _valve_law_terms(model, k, ps)
    A_a, A_b = cyl.area_a, cyl.area_b
    V_a, V_b = chamber_volumes(x, cyl)
    q_leak = cyl.leakage * (p[0] - p[1])
    f_p = A_a * p[0] - A_b * p[1]
    u_f = (
        df_pr / beta
        + xdot * (A_a * A_a / V_a + A_b * A_b / V_b)
        + q_leak * (A_a / V_a + A_b / V_b)
        + gains.k_f * (f_pr - f_p)
        + gains.k_x * (xdot_r - xdot)
    )
    v = cyl.valve
    if u_f >= 0:
        gain = A_a * v.c_pa * _inv_root(ps - p[0], model) / V_a + (
            A_b * v.c_nb * _inv_root(p[1] - pr, model) / V_b
        )
    else:
        gain = A_a * v.c_na * _inv_root(p[0] - pr, model) / V_a + (
            A_b * v.c_pb * _inv_root(ps - p[1], model) / V_b
        )
    return u_f / gain, u_f


def complex_step(f, h=1e-30):
    """Value and exact derivative of the real-analytic ``f(i h)`` parts (Squire & Trapp 1998)."""
    z = f(complex(0.0, h))
    if type(z) is tuple:
        return tuple(_re(v) for v in z), tuple(_im(v) / h for v in z)
    return _re(z), _im(z) / h


def _im(z):
    return z.imag if isinstance(z, complex) else 0.0
