"""The VDC math against Drake's inverse dynamics and the paper's identities."""

import dataclasses

import numpy as np
import pytest
from conftest import drake_tau as _drake_tau
from conftest import piston_motion

from drake_crane.config import CraneConfig, HydraulicsConfig
from drake_crane.control import vdc
from drake_crane.control.controllers.vdc import vdc_models
from drake_crane.loop.build import build_diagram
from drake_crane.model.geometry import cross
from drake_crane.model.hydraulics import chamber_volumes, four_way_flows, smimo_flows

STATES = [
    ((-2.0, -1.0), (0.1, -0.2), (0.5, -0.3)),
    ((-1.3, -0.4), (-0.3, 0.4), (-1.0, 2.0)),
    ((-1.75, -1.9), (0.0, 0.0), (0.0, 0.0)),
]


def test_coriolis_matrix_is_skew(model_and_plant):
    """C(w) from ``rigid_body_force`` (columns by unit required twists) has C + C^T = 0."""
    model, _ = model_and_plant
    for body in (model.bodies[0], model.bodies[1]):
        w = 0.7
        C = np.column_stack(
            [vdc.rigid_body_force(body.theta, w, tuple(e), (0, 0, 0), (0, 0)) for e in np.eye(3)]
        )
        np.testing.assert_allclose(C + C.T, 0.0, atol=1e-12)
        assert np.linalg.norm(C) > 1.0


@pytest.mark.parametrize("q,qd,qdd", STATES)
def test_required_force_reproduces_drake_inverse_dynamics(plant, model_and_plant, q, qd, qdd):
    """With V = V_r and exact parameters, f_cr gives Drake's CalcInverseDynamics torques."""
    model, ctx = model_and_plant
    tau = _drake_tau(plant, ctx, q, qd, qdd)
    x, xd, xdd = piston_motion(model, q, qd, qdd)
    req = vdc.required(model, q, qd, x, xd, xdd)
    for k, cyl in enumerate(model.geometry.cylinders):
        assert req.xdot_r[k] == pytest.approx(xd[k], abs=1e-15)
        J = cyl.piston(q[k])[1]
        assert J * req.chain.f_c[k] == pytest.approx(tau[k], rel=1e-9)


@pytest.fixture(scope="module", params=["smimo", "four_way"])
def closed_loop(request):
    c = CraneConfig()
    c.valve, c.mode = request.param, "ideal"
    return build_diagram(c)


# (q, qd, qdd) with both pistons inside their strokes (no end-stop force).
INSIDE = [STATES[0], ((-1.5, -1.2), (-0.3, 0.4), (-1.0, 2.0)), STATES[2]]


@pytest.mark.parametrize("q,qd,qdd", INSIDE)
def test_required_pressure_force_drives_the_plant_as_required(closed_loop, q, qd, qdd):
    """Eq. 16 against the plant itself: chamber pressures whose force ``A_a p_a - A_b p_b``
    is the required ``f_pr`` make the plant's own cylinders (their seals' friction at the
    actual piston speed, eq. 5) drive Drake's plant at the required accelerations."""
    h = closed_loop
    model = vdc_models(h.station.config, h.station).plant_model
    x, xd, xdd = [], [], []
    for k, cyl in enumerate(model.geometry.cylinders):
        xk, J, dJ = cyl.piston(q[k])
        assert 0.0 < xk < cyl.stroke
        x.append(xk)
        xd.append(J * qd[k])
        xdd.append(J * qdd[k] + dJ * qd[k] ** 2)
    req = vdc.required(model, q, qd, x, xd, xdd)
    context = h.diagram.CreateDefaultContext()
    plant_context = h.plant.GetMyMutableContextFromRoot(context)
    h.plant.SetPositions(plant_context, q)
    h.plant.SetVelocities(plant_context, qd)
    for k, (pair, cyl) in enumerate(zip(h.station.chambers, model.cylinders)):
        pair_context = pair.GetMyContextFromRoot(context)
        p0 = pair.GetOutputPort("pressures").Eval(pair_context).copy()
        p_b = p0[1]
        p_a = (req.f_pr[k] + cyl.area_b * p_b) / cyl.area_a
        z = pair_context.get_continuous_state_vector().CopyToVector()
        z[1:3] = (np.array([p_a, p_b]) - p0) / 1e6  # the MPa offsets of the chamber states
        pair.set_state(context, z)
        np.testing.assert_allclose(
            pair.GetOutputPort("pressures").Eval(pair.GetMyContextFromRoot(context)),
            [p_a, p_b],
            rtol=1e-12,
        )
    accel = h.plant.get_generalized_acceleration_output_port().Eval(plant_context)
    np.testing.assert_allclose(accel, qdd, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("q,qd,qdd", STATES)
def test_forward_dynamics_inverts_drake(plant, model_and_plant, q, qd, qdd):
    model, ctx = model_and_plant
    tau = _drake_tau(plant, ctx, q, qd, qdd)
    f_c = [tau[k] / cyl.piston(q[k])[1] for k, cyl in enumerate(model.geometry.cylinders)]
    np.testing.assert_allclose(vdc.forward_dynamics(model, q, qd, f_c), qdd, atol=1e-9)


def test_cylinder_moment_arm_is_jacobian(model_and_plant):
    """The force distribution's lever ``r x n`` equals ``J_x = dx/dq`` (virtual work)."""
    model, _ = model_and_plant
    g = model.geometry
    for q in [(-2.0, -1.0), (-1.2, -0.3)]:
        chain = vdc.rigid_chain(model, q, (0, 0), (0, 0), (0, 0), 0.0)
        assert cross(g.lift.rod_pin_child, chain.n[0]) == pytest.approx(g.lift.piston(q[0])[1])
        assert cross(g.tilt.rod_pin_child, chain.n[1]) == pytest.approx(g.tilt.piston(q[1])[1])


def _inputs():
    return dict(x=0.25, xdot=0.04, xdot_r=0.05, p=(6e6, 3.5e6))


@pytest.mark.parametrize("k", [0, 1])
@pytest.mark.parametrize(
    "p_r,dp_r", [((7e6, 3.2e6), (2e6, -1e6)), ((5e6, 4e6), (-3e7, 5e6)), ((6e6, 3.5e6), (0, 0))]
)
def test_smimo_inversion_recovers_u_fad(model_and_plant, k, p_r, dp_r):
    """Eqs. 20-21 invert eqs. 12-13 exactly: the plant's valve flows give back u_fad, u_fbd."""
    model, _ = model_and_plant
    i = _inputs()
    (u1, u2), (u_fad, u_fbd) = vdc.smimo_commands(
        model, k, i["x"], i["xdot"], i["xdot_r"], i["p"], p_r, dp_r
    )
    cyl = model.cylinders[k]
    q_a, q_b, _, _ = smimo_flows(u1, u2, *i["p"], cyl, HydraulicsConfig())
    v_a, v_b = chamber_volumes(i["x"], cyl)
    assert cyl.area_a * q_a / v_a == pytest.approx(u_fad, rel=1e-13)
    assert cyl.area_b * q_b / v_b == pytest.approx(u_fbd, rel=1e-13)


@pytest.mark.parametrize("k", [0, 1])
@pytest.mark.parametrize("f_pr,df_pr", [(20e3, 1e5), (-5e3, -3e5), (12e3, 0.0)])
def test_four_way_inversion_recovers_u_f(model_and_plant, k, f_pr, df_pr):
    model, _ = model_and_plant
    i = _inputs()
    u, u_f = vdc.four_way_command(model, k, i["x"], i["xdot"], i["xdot_r"], i["p"], f_pr, df_pr)
    cyl = model.cylinders[k]
    q_a, q_b, _, _ = four_way_flows(u, *i["p"], cyl, HydraulicsConfig())
    v_a, v_b = chamber_volumes(i["x"], cyl)
    assert cyl.area_a * q_a / v_a - cyl.area_b * q_b / v_b == pytest.approx(u_f, rel=1e-13)


@pytest.mark.parametrize("policy", ["min_pressure", "eq32"])
def test_split_meets_the_required_force(config, policy):
    """Eq. 17 (with the minus sign): A_a p_ar - A_b p_br = f_pr inside the bounds."""
    smimo = dataclasses.replace(config.valve, split_policy=policy)
    for k, (_, cyl) in enumerate(config.cylinders()):
        split = vdc.make_split(config, smimo, k, 8e3)
        for f_pr, xdot_r in [(8e3, 0.0), (25e3, 0.1), (-6e3, -0.2), (2e3, 0.05)]:
            p_a, p_b = split.split(f_pr, xdot_r, cyl)
            assert cyl.area_a * p_a - cyl.area_b * p_b == pytest.approx(f_pr, rel=1e-12)
            lo = config.hydraulics.return_pressure + smimo.pressure_margin
            assert p_a >= lo and p_b >= lo


def test_min_pressure_floor_lets_the_outflow_pass(config):
    """While extending, chamber b's floor lets its valve pass A_b xdot_r at 70 % opening."""
    cyl = config.hydraulics.tilt
    split = vdc.make_split(config, config.valve, 1, 0.0)
    _, p_b = split.split(5e3, 0.25, cyl)
    q_out = cyl.valve.c_nb * 7.0 * np.sqrt(p_b - config.hydraulics.return_pressure)
    assert q_out == pytest.approx(cyl.area_b * 0.25, rel=1e-12)


def test_complex_step_matches_finite_differences(model_and_plant):
    """The ideal controller's directional derivative of f_pr is exact."""
    model, _ = model_and_plant
    q, qd, qdd = (-1.6, -0.9), (0.2, -0.3), (0.4, 0.1)
    d = (0.2, 0.3, 0.05, -0.04, 0.01, 0.02, 0.3, -0.2)

    def f(eps):
        return vdc.required_along(model, eps, q, qd, qdd, d).f_pr

    value, rate = vdc.complex_step(f)
    h = 1e-6
    fd = (np.array(f(h)) - np.array(f(-h))) / (2 * h)
    np.testing.assert_allclose(value, f(0.0), rtol=1e-14)
    np.testing.assert_allclose(rate, fd, rtol=1e-6)


def test_forward_dynamics_inverts_inverse_dynamics(model_and_plant):
    """The exact mass-matrix columns make ``forward_dynamics`` the inverse to round-off."""
    model, _ = model_and_plant
    for q, qd, _ in STATES:
        for f_c in [(2e4, -5e3), (-1e4, 3e4), (0.0, 0.0)]:
            qdd = vdc.forward_dynamics(model, q, qd, f_c)
            np.testing.assert_allclose(vdc.inverse_dynamics(model, q, qd, qdd), f_c, atol=1e-9)
