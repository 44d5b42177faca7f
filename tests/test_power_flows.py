"""The recorder's pieces against independent derivations: Drake's own forces and inertias,
and the chamber equations the plant integrates."""

import dataclasses as dc
import math

import numpy as np
import pytest
from conftest import piston_motion
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator

from drake_crane.config import ConfigError, CraneConfig, HydraulicsConfig
from drake_crane.control import vdc
from drake_crane.control.references import make_path
from drake_crane.control.references.rectangle import Rectangle
from drake_crane.control.references.waypoints import Waypoints
from drake_crane.control.setups import setup_for
from drake_crane.control.vdc import controller_model
from drake_crane.loop.build import build_diagram
from drake_crane.model import friction
from drake_crane.model.geometry import crane_geometry, cross, planar, rot
from drake_crane.model.hydraulics import chamber_rates, four_way_flows, smimo_flows
from drake_crane.model.plant import boom_params, make_plant, set_payload
from drake_crane.verification.excitation import ToolForcePulse, corner_times, piston_offsets
from drake_crane.verification.power_flows import (
    CylinderState,
    Decomposition,
    Layout,
    RecorderOptions,
    Snapshot,
    _planar_twist_body,
    _planar_wrench,
    _scale,
    chain_joint_forces,
    cylinder_axes,
    cylinder_terms,
    friction_slope,
    joint_force_from_motion,
    physical_joint_force,
    pressure_sensitivity,
    recorder_extension,
    rigid_body_terms,
    vcp_sides,
    vpf,
)

STATES = [((-2.0, -1.0), (0.1, -0.2)), ((-1.3, -0.4), (-0.3, 0.4)), ((-1.75, -1.9), (0.0, 0.0))]
# (q, qd, qdd), the last at rest: statics.
VDC_STATES = [
    ((-2.0, -1.0), (0.1, -0.2), (0.5, -0.3)),
    ((-1.3, -0.4), (-0.3, 0.4), (-1.0, 2.0)),
    ((-1.75, -1.9), (0.0, 0.0), (0.0, 0.0)),
]
FORCES = [(5.0e4, -2.0e4), (-3.0e4, 1.5e4)]


def _unit(a, b):
    d = (b[0] - a[0], b[1] - a[1])
    n = math.hypot(*d)
    return (d[0] / n, d[1] / n)


def _reactions(plant, q, qd, tau=None, spatial=None):
    """Joint reaction forces (planar, on the child at the joint) and accelerations."""
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, qd)
    plant.get_applied_generalized_force_input_port().FixValue(
        ctx, np.zeros(2) if tau is None else tau
    )
    plant.get_applied_spatial_force_input_port().FixValue(ctx, spatial or [])
    F = plant.get_reaction_forces_output_port().Eval(ctx)
    joints = [int(plant.GetJointByName(n).index()) for n in ("lift_joint", "tilt_joint")]
    accel = plant.get_generalized_acceleration_output_port().Eval(ctx)
    return [_planar_wrench(F[j]) for j in joints], accel


def _pin_force(plant, body, point, force_W):
    """An ExternallyAppliedSpatialForce of a pure planar force at a planar body point."""
    f = ExternallyAppliedSpatialForce()
    f.body_index = plant.GetBodyByName(body).index()
    f.p_BoBq_B = np.array([point[0], 0.0, point[1]])
    f.F_Bq_W = SpatialForce(np.zeros(3), np.array([force_W[0], 0.0, force_W[1]]))
    return f


@pytest.mark.parametrize("q,qd", STATES)
@pytest.mark.parametrize("f_c", FORCES)
def test_reaction_force_trap(plant, geometry, q, qd, f_c):
    """Generalized-force actuation, corrected, equals equal-and-opposite pin forces.

    With ``tau = J_x^T f_c`` the plant reports each joint as motor driven; after
    ``physical_joint_force`` the joint wrenches must equal those of a plant
    driven by ExternallyAppliedSpatialForce pairs at the pins, and carry no
    moment about the joint axis.
    """
    g = geometry
    pins = g.pins_world(*q)
    phi1, phi2 = g.body_angles(*q)
    n2_W = _unit(pins["lift_barrel"], pins["lift_rod"])
    n4_W = _unit(pins["tilt_barrel"], pins["tilt_rod"])
    tau = np.array([g.cylinders[k].piston(q[k])[1] * f_c[k] for k in range(2)])
    generalized, acc_a = _reactions(plant, q, qd, tau=tau)
    pairs = [
        _pin_force(plant, "lift_boom", g.lift.rod_pin_child, [f_c[0] * c for c in n2_W]),
        _pin_force(plant, "base", g.lift.barrel_pin_parent, [-f_c[0] * c for c in n2_W]),
        _pin_force(plant, "tilt_boom", g.tilt.rod_pin_child, [f_c[1] * c for c in n4_W]),
        _pin_force(plant, "lift_boom", g.tilt.barrel_pin_parent, [-f_c[1] * c for c in n4_W]),
    ]
    physical, acc_b = _reactions(plant, q, qd, spatial=pairs)
    np.testing.assert_allclose(acc_a, acc_b, rtol=1e-9, atol=1e-9)
    corrected = [
        physical_joint_force(generalized[0], f_c[0], rot(-phi1, n2_W), g.lift.rod_pin_child),
        physical_joint_force(generalized[1], f_c[1], rot(-phi2, n4_W), g.tilt.rod_pin_child),
    ]
    for k in range(2):
        assert abs(generalized[k][2]) > 1e3  # the trap: a motor moment the joint does not carry
        assert abs(physical[k][2]) < 1e-6 * abs(f_c[k])
        np.testing.assert_allclose(corrected[k], physical[k], rtol=1e-9, atol=1e-6)


def test_rigid_body_terms_match_drake_kinetic_energy(plant):
    """``1/2 e^T M e`` with the planar M equals Drake's spatial inertia quadratic form."""
    from drake_crane.model.plant import boom_params, set_payload

    ctx = plant.CreateDefaultContext()
    set_payload(plant, ctx, 200.0)
    names = ["tilt_boom", "payload"]
    body = boom_params(plant, ctx, "tilt_boom")
    M = plant.CalcSpatialInertia(
        ctx,
        plant.GetBodyByName(names[0]).body_frame(),
        [plant.GetBodyByName(n).index() for n in names],
    ).CopyToFullMatrix6()
    e = np.array([0.3, -0.2, 0.7])  # (v_x, v_z, w about -y)
    V3 = np.array([0.0, -e[2], 0.0, e[0], 0.0, e[1]])  # Drake: (w, v)
    v, diss = rigid_body_terms(body, (0.0, 0.0, 0.0), tuple(e), 500.0)
    assert v == pytest.approx(0.5 * V3 @ M @ V3, rel=1e-12)
    assert diss == pytest.approx(500.0 * e @ e, rel=1e-15)


def test_vpf_is_eq_1():
    assert vpf((1, 2, 3), (2, 4, 6), (0, 1, 0), (1, 3, 2)) == pytest.approx(1 * 1 + 2 * 2 + 3 * 2)


def _cylinder_case(model, k):
    cyl, h = model.cylinders[k], HydraulicsConfig()
    x, xdot, xdot_r = 0.25, 0.04, 0.05
    p, p_r, dp_r = (9.0e6, 5.0e6), (9.3e6, 4.8e6), (2.0e7, -1.0e7)
    f_f = friction.friction_force(xdot, model.frictions[k])
    return cyl, h, x, xdot, xdot_r, p, p_r, dp_r, f_f


@pytest.mark.parametrize("k", [0, 1])
def test_lemma1_identity_smimo(model_and_plant, k):
    """Eq. 36: with exact inversion, ``dv_fd/dt = -loss - k_x (xdot_r - xdot)(f_pr - f_p)``.

    ``dv_fd/dt`` comes from the plant's chamber rates under the controller's
    own valve commands (eqs. 10-11, 18-21), independently of ``cylinder_terms``.
    """
    model, _ = model_and_plant
    cyl, h, x, xdot, xdot_r, p, p_r, dp_r, f_f = _cylinder_case(model, k)
    (u1, u2), _ = vdc.smimo_commands(model, k, x, xdot, xdot_r, p, p_r, dp_r)
    q_a, q_b, _, _ = smimo_flows(u1, u2, p[0], p[1], cyl, h)
    dp = chamber_rates(p[0], p[1], q_a, q_b, x, xdot, cyl, h.bulk_modulus)
    A, beta = (cyl.area_a, cyl.area_b), h.bulk_modulus
    dv = sum(A[i] ** 2 / beta * (p_r[i] - p[i]) * (dp_r[i] - dp[i]) for i in range(2))
    f_pr = A[0] * p_r[0] - A[1] * p_r[1]
    f_p = A[0] * p[0] - A[1] * p[1]
    state = CylinderState(p, p_r, f_pr, f_pr - f_f, f_p - f_f, xdot, xdot_r)
    v_fd, loss, coupling, e = cylinder_terms(setup_for("smimo"), state, cyl, model.gains[k], beta)
    assert v_fd == pytest.approx(
        sum(A[i] ** 2 / (2 * beta) * (p_r[i] - p[i]) ** 2 for i in range(2))
    )
    assert e == pytest.approx((A[0] * (p_r[0] - p[0]), A[1] * (p_r[1] - p[1])))
    assert dv == pytest.approx(-loss - coupling, rel=1e-9)
    assert abs(coupling) > 0.1 * abs(loss)


@pytest.mark.parametrize("k", [0, 1])
def test_lemma1_identity_four_way(model_and_plant, k):
    """The 4-way analogue: ``d/dt (f_pr - f_p)^2/(2 beta) = -k_f e^2 - k_x (xdot_r - xdot) e``."""
    model, _ = model_and_plant
    cyl, h, x, xdot, xdot_r, p, _, _, f_f = _cylinder_case(model, k)
    f_pr, df_pr = cyl.area_a * 9.1e6 - cyl.area_b * 5.0e6, 3.0e4
    u, _ = vdc.four_way_command(model, k, x, xdot, xdot_r, p, f_pr, df_pr)
    q_a, q_b, _, _ = four_way_flows(u, p[0], p[1], cyl, h)
    dp = chamber_rates(p[0], p[1], q_a, q_b, x, xdot, cyl, h.bulk_modulus)
    f_p = cyl.area_a * p[0] - cyl.area_b * p[1]
    df_p = cyl.area_a * dp[0] - cyl.area_b * dp[1]
    dv = (f_pr - f_p) * (df_pr - df_p) / h.bulk_modulus
    state = CylinderState(p, (f_pr,), f_pr, f_pr - f_f, f_p - f_f, xdot, xdot_r)
    v_fd, loss, coupling, _ = cylinder_terms(
        setup_for("four_way"), state, cyl, model.gains[k], h.bulk_modulus
    )
    assert v_fd == pytest.approx((f_pr - f_p) ** 2 / (2 * h.bulk_modulus))
    assert dv == pytest.approx(-loss - coupling, rel=1e-9)


def test_realistic_recorder_uses_what_the_sampled_controller_held():
    """The chain rebuilt from the controller's discrete state reproduces its held ``f_cr``."""
    c = CraneConfig()
    c.trajectory.t_f, c.simulation.stop_time = 2.5, 0.05
    h = build_diagram(c, extend=recorder_extension(c))
    recorder = h.diagram.GetSubsystemByName("power_flow_recorder")
    simulator = Simulator(h.diagram)
    context = simulator.get_mutable_context()
    h.plant.SetPositions(h.plant.GetMyMutableContextFromRoot(context), h.q0)
    simulator.Initialize()
    rc = recorder.GetMyContextFromRoot(context)
    assert recorder.snapshot(rc) is None  # the t = 0 publish precedes the first sample
    held = []
    for t in (0.001, 0.0015, 0.002, 0.0102, 0.02, 0.0305):
        simulator.AdvanceTo(t)
        state = recorder.GetInputPort("plant_state").Eval(rc)
        req, rows, _ = recorder.required_quantities(rc, tuple(state[:2]), tuple(state[2:]))
        for k in range(2):
            assert req.chain.f_c[k] == pytest.approx(rows[k][1], rel=1e-12)
            assert req.xdot_r[k] == pytest.approx(rows[k][0], rel=1e-12)
        held.append(rows[1][1])
    # The rows are the controller's latest sample: 1.5 ms and 2 ms see the same one
    # (a publish at a sample instant precedes that sample's update), every other
    # instant a new one, carrying the tilt boom's gravity load (about 0.86 kN).
    assert held[1] == held[2] and len(set(held)) == 5
    assert all(800.0 < f < 900.0 for f in held)


def test_layout_is_unique_and_complete():
    layout = Layout()
    covered = np.zeros(layout.size, dtype=int)
    for s in layout.slices.values():
        covered[s] += 1
    assert np.all(covered == 1)
    assert "T4.p_driving" in layout.slices and "O2.v" in layout.slices


@pytest.mark.parametrize(
    "options",
    [
        RecorderOptions(flip_transform="B1"),
        RecorderOptions(wrong_side_joint="x"),
        RecorderOptions(uncorrected_joint="tilt"),
        RecorderOptions(K_A=-1.0),
    ],
)
def test_bad_recorder_options_are_config_errors(options):
    with pytest.raises(ConfigError):
        options.validate()


def _driven(plant, ctx, q, qd, f_c, tool_force=(0.0, 0.0)):
    """Drake's plant at ``(q, qd)`` in ``ctx`` driven by equal-and-opposite pin forces
    ``f_c`` (and a world force on the tool point): the joints' planar reactions (on the
    child, in its frame), the accelerations and the bodies' spatial accelerations."""
    g = crane_geometry(plant, CraneConfig())
    pins = g.pins_world(*q)
    n2_W = _unit(pins["lift_barrel"], pins["lift_rod"])
    n4_W = _unit(pins["tilt_barrel"], pins["tilt_rod"])
    spatial = [
        _pin_force(plant, "lift_boom", g.lift.rod_pin_child, [f_c[0] * c for c in n2_W]),
        _pin_force(plant, "base", g.lift.barrel_pin_parent, [-f_c[0] * c for c in n2_W]),
        _pin_force(plant, "tilt_boom", g.tilt.rod_pin_child, [f_c[1] * c for c in n4_W]),
        _pin_force(plant, "lift_boom", g.tilt.barrel_pin_parent, [-f_c[1] * c for c in n4_W]),
        _pin_force(plant, "tilt_boom", g.tool_point, tool_force),
    ]
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, qd)
    plant.get_applied_generalized_force_input_port().FixValue(ctx, np.zeros(2))
    plant.get_applied_spatial_force_input_port().FixValue(ctx, spatial)
    F = plant.get_reaction_forces_output_port().Eval(ctx)
    joints = [int(plant.GetJointByName(n).index()) for n in ("lift_joint", "tilt_joint")]
    qdd = plant.get_generalized_acceleration_output_port().Eval(ctx)
    return [_planar_wrench(F[j]) for j in joints], qdd, g, (n2_W, n4_W)


@pytest.mark.parametrize("q,qd,qdd", VDC_STATES)
def test_required_pivot_forces_are_drakes_joint_reactions(plant, model_and_plant, q, qd, qdd):
    """The required joint forces ``f_T1`` (lift pivot) and ``f_T3`` (tilt pivot), with zero
    moments by construction, against an independent derivation: Drake's plant at the
    required accelerations, driven by the required cylinder forces as pin-force pairs,
    reports exactly these pin forces at its joints (and its accelerations are ``qdd``)."""
    model, ctx = model_and_plant
    x, xd, xdd = piston_motion(model, q, qd, qdd)
    req = vdc.required(model, q, qd, x, xd, xdd)
    reactions, accel, _, _ = _driven(plant, ctx, q, qd, req.chain.f_c)
    np.testing.assert_allclose(accel, qdd, rtol=1e-9, atol=1e-9)
    for F, f_required in zip(reactions, (req.chain.f_T[0][:2], req.chain.f_T[1][:2])):
        size = math.hypot(*F[:2])
        assert size > 100.0  # the pivots carry the booms' weight
        np.testing.assert_allclose(F[:2], f_required, rtol=1e-9, atol=1e-9 * size)
        assert abs(F[2]) < 1e-9 * size  # a revolute joint carries no moment


@pytest.mark.parametrize("q,qd", STATES)
@pytest.mark.parametrize("f_c", FORCES)
def test_newton_euler_gives_drakes_joint_reactions(plant, model_and_plant, q, qd, f_c):
    """``joint_force_from_motion`` with the composite booms' inertias, Drake's body
    accelerations and every other load (pins, a world force on the tool point, gravity)
    gives the reaction Drake reports at each joint."""
    model, ctx = model_and_plant
    tool = (300.0, -800.0)
    reactions, qdd, g, (n2_W, n4_W) = _driven(plant, ctx, q, qd, f_c, tool)
    A = plant.CalcSpatialAccelerationsFromVdot(ctx, qdd)
    gravity = planar(plant.gravity_field().gravity_vector())
    phis = g.body_angles(*q)
    motion = []
    for name, phi in zip(("lift_boom", "tilt_boom"), phis):
        body = plant.GetBodyByName(name)
        a = A[int(body.index())]
        w = plant.EvalBodySpatialVelocityInWorld(ctx, body).rotational()
        a_o = rot(-phi, planar(a.translational()))
        motion.append((a_o, -float(a.rotational()[1]), -float(w[1]), rot(-phi, gravity)))
    O1, O2 = model.bodies[0], model.bodies[1]

    def at(f, n_W, r, phi):  # a pin force f n_W at r, in the body frame at its origin
        F = rot(-phi, (f * n_W[0], f * n_W[1]))
        return (F[0], F[1], cross(r, F))

    loads2 = [
        at(f_c[1], n4_W, g.tilt.rod_pin_child, phis[1]),
        at(1.0, tool, g.tool_point, phis[1]),
        at(O2.mass, gravity, O2.com, phis[1]),
    ]
    F3 = joint_force_from_motion(O2, *motion[1][:3], loads2)
    np.testing.assert_allclose(F3, reactions[1], rtol=1e-9, atol=1e-6)
    F3_W = rot(phis[1], F3[:2])  # the tilt joint's pin force, world frame, at the pivot
    loads1 = [
        at(f_c[0], n2_W, g.lift.rod_pin_child, phis[0]),
        at(-f_c[1], n4_W, g.tilt.barrel_pin_parent, phis[0]),
        at(-1.0, F3_W, g.tilt_pivot, phis[0]),
        at(O1.mass, gravity, O1.com, phis[0]),
    ]
    F1 = joint_force_from_motion(O1, *motion[0][:3], loads1)
    np.testing.assert_allclose(F1, reactions[0], rtol=1e-9, atol=1e-6)


def test_pressure_sensitivity_is_the_derivative_of_eq_26(model_and_plant):
    """SMIMO: ``d v_fd / d p_a = -A_a^2 (p_ar - p_a) / beta``; 4-way, with
    ``e = f_pr - (A_a p_a - A_b p_b)``: ``-A_a e / beta`` and ``+A_b e / beta``."""
    model, _ = model_and_plant
    cyl, beta = model.cylinders[1], HydraulicsConfig().bulk_modulus
    p, refs = (9.0e6, 5.0e6), (9.3e6, 4.8e6)
    state = CylinderState(p, refs, 0.0, 0.0, 0.0, 0.0, 0.0)
    got = pressure_sensitivity(setup_for("smimo"), state, cyl, model.gains[1], beta)
    A = (cyl.area_a, cyl.area_b)
    expected = [-(A[j] ** 2) * (refs[j] - p[j]) / beta for j in range(2)]
    np.testing.assert_allclose(got, expected, rtol=1e-7)
    f_pr = 2.0e4
    state = CylinderState(p, (f_pr,), f_pr, 0.0, 0.0, 0.0, 0.0)
    e = f_pr - (A[0] * p[0] - A[1] * p[1])
    got = pressure_sensitivity(setup_for("four_way"), state, cyl, model.gains[1], beta)
    np.testing.assert_allclose(got, [-A[0] * e / beta, A[1] * e / beta], rtol=1e-7)


@pytest.mark.parametrize("v", [0.0, 3e-4, -2e-3, 0.05])
def test_friction_slope_by_hand(v):
    """The default seals (symmetric, no Stribeck term): ``f = C tanh(d v) + B v``, so
    ``df/dv = C d (1 - tanh^2(d v)) + B``."""
    fc = HydraulicsConfig().tilt.friction
    C, B, d = fc.coulomb_pos, fc.viscous_pos, fc.smoothing
    expected = C * d * (1 - math.tanh(d * v) ** 2) + B
    assert friction_slope(v, fc) == pytest.approx(expected, rel=1e-6)


def test_tool_force_pulse(plant):
    """A Hann pulse from each start, on the tool point's body at the tool point."""
    pulse = ToolForcePulse(plant, (0.0, -1000.0), 0.2, (2.5, 5.0))
    assert pulse.force_at(2.4) == (0.0, 0.0) == pulse.force_at(2.71)
    assert pulse.force_at(2.6) == pytest.approx((0.0, -1000.0))
    assert pulse.force_at(5.05) == pytest.approx((0.0, -500.0))
    ctx = pulse.CreateDefaultContext()
    ctx.SetTime(5.1)
    (applied,) = pulse.GetOutputPort("spatial_forces").Eval(ctx)
    frame = plant.GetFrameByName("tool_point")
    assert applied.body_index == frame.body().index() == plant.GetBodyByName("tilt_boom").index()
    np.testing.assert_allclose(applied.p_BoBq_B, frame.GetFixedPoseInBodyFrame().translation())
    np.testing.assert_allclose(applied.F_Bq_W.translational(), [0.0, 0.0, -1000.0], atol=1e-9)
    np.testing.assert_allclose(pulse.GetOutputPort("tool_force").Eval(ctx), [0.0, -1000.0])


def test_corners_are_where_the_tool_sets_off_from_rest(geometry):
    """The rectangle's corners at ``k t_f``; the waypoints' moves after each dwell (and at a
    waypoint passed without one)."""
    t = Rectangle(t_f=2.5)
    assert corner_times(make_path(geometry, t), 10.0, 1e-3) == pytest.approx([2.5, 5.0, 7.5])
    t = Waypoints(
        waypoints=[[2.2, 0.2], [3.3, 0.2], [3.3, 1.0], [2.6, 1.4], [2.2, 1.0], [2.2, 0.2]],
        durations=[2.5, 2.0, 2.0, 2.0, 2.5],
        dwell=[0.0, 1.0, 0.0, 0.5, 0.0, 0.0],
    )
    times = corner_times(make_path(geometry, t), 12.5, 1e-3)
    assert times == pytest.approx([3.5, 5.5, 8.0, 10.0])


# The 3-DOF crane: lift and tilt revolute, the telescope prismatic along the tilt boom.
CRANE3 = "hiab_xs031_3dof.urdf"
# (q, qd, qdd, K) of the chain's links, within the joints' ranges; the last at rest.
CHAIN_STATES = [
    ((-1.8, -1.2, 0.3), (0.1, -0.2, 0.05), (0.5, -0.3, 0.4), 500.0),
    ((-1.3, -0.4, 0.9), (-0.3, 0.4, -0.12), (-1.0, 2.0, -0.7), 2000.0),
    ((-1.75, -1.9, 0.02), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0),
]
CHAIN_FORCES = [(5.0e4, -2.0e4, 3.0e3), (-3.0e4, 1.5e4, -1.2e4)]


@pytest.fixture(scope="module", params=[0.0, 200.0], ids=["no_payload", "payload"])
def crane3(request):
    """The 3-DOF crane's plant (a context with the payload), geometry and exact model."""
    config = CraneConfig()
    config.crane.urdf = CRANE3
    plant = make_plant(urdf=CRANE3)[0]
    ctx = plant.CreateDefaultContext()
    set_payload(plant, ctx, request.param)
    g = crane_geometry(plant, config)
    bodies = [boom_params(plant, ctx, j.child) for j in g.joints]
    gains = setup_for(config.valve).cylinder_gains(config)
    return plant, ctx, g, controller_model(config, g, bodies, gains)


def _axes_world(g, q):
    pins = g.pins_world(*q)
    return [_unit(pins[f"{c}_barrel"], pins[f"{c}_rod"]) for c in g.names]


def _chain_driven(plant, ctx, g, q, qd, f_c, pins, tool_force=(0.0, 0.0)):
    """Drake's plant at ``(q, qd)`` with each cylinder ``f_c[k]`` applied as the station
    applies it (the generalized force ``J_x f``, ``pins`` false) or as equal-and-opposite
    pin forces along the pin-to-pin axis (``pins`` true), and a world force on the tool
    point: each joint's planar reaction (on the child, in its frame) and the accelerations."""
    spatial = [_pin_force(plant, g.joints[-1].child, g.tool_point, tool_force)]
    tau = np.zeros(len(q))
    for k, (joint, n_W) in enumerate(zip(g.joints, _axes_world(g, q))):
        c = joint.cylinder
        if pins:
            spatial.append(
                _pin_force(plant, joint.child, c.rod_pin_child, [f_c[k] * x for x in n_W])
            )
            spatial.append(
                _pin_force(plant, joint.parent, c.barrel_pin_parent, [-f_c[k] * x for x in n_W])
            )
        else:
            tau[k] = c.piston(q[k])[1] * f_c[k]
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, qd)
    plant.get_applied_generalized_force_input_port().FixValue(ctx, tau)
    plant.get_applied_spatial_force_input_port().FixValue(ctx, spatial)
    F = plant.get_reaction_forces_output_port().Eval(ctx)
    joints = [int(plant.GetJointByName(f"{c}_joint").index()) for c in g.names]
    qdd = plant.get_generalized_acceleration_output_port().Eval(ctx).copy()
    return [_planar_wrench(F[j]) for j in joints], qdd


def _misalignment(g, q):
    """How far (rad) each prismatic cylinder's pin-to-pin axis is off its joint's axis."""
    n = cylinder_axes(g, q)[0]
    return max(
        (abs(cross(n[k], j.axis)) for k, j in enumerate(g.joints) if j.prismatic), default=0.0
    )


@pytest.mark.parametrize("q,qd,_qdd,_K", CHAIN_STATES)
@pytest.mark.parametrize("f_c", CHAIN_FORCES)
def test_chain_reaction_force_trap(crane3, q, qd, _qdd, _K, f_c):
    """On every joint of the chain, the prismatic one included, the station's generalized
    forces corrected by ``physical_joint_force`` give the wrench of a plant driven by
    pin-force pairs: a revolute joint then carries no moment, the prismatic one no force
    along its axis (the telescope's reported wrench carries its cylinder's force there)."""
    plant, ctx, g, _ = crane3
    generalized, acc_a = _chain_driven(plant, ctx, g, q, qd, f_c, pins=False)
    physical, acc_b = _chain_driven(plant, ctx, g, q, qd, f_c, pins=True)
    np.testing.assert_allclose(acc_a, acc_b, rtol=1e-9, atol=1e-9)
    n = cylinder_axes(g, q)[0]
    for k, joint in enumerate(g.joints):
        corrected = physical_joint_force(generalized[k], f_c[k], n[k], joint.cylinder.rod_pin_child)
        size = math.hypot(*physical[k][:2]) + abs(f_c[k])
        np.testing.assert_allclose(corrected, physical[k], rtol=1e-9, atol=1e-9 * size)
        if joint.prismatic:
            along = generalized[k][0] * joint.axis[0] + generalized[k][1] * joint.axis[1]
            assert along == pytest.approx(f_c[k], rel=1e-9)  # the trap: the axial force
            assert abs(physical[k][0] * joint.axis[0] + physical[k][1] * joint.axis[1]) < (
                1e-9 * size
            )
            assert abs(physical[k][2]) > 1.0  # the telescope carries a moment
        else:
            assert abs(generalized[k][2]) > 1e2  # the trap: a motor moment
            assert abs(physical[k][2]) < 1e-9 * size


@pytest.mark.parametrize("q,qd,qdd,_K", CHAIN_STATES)
def test_chain_required_forces_are_drakes_joint_reactions(crane3, q, qd, qdd, _K):
    """The chain's inverse dynamics (``rigid_chain`` at ``w_r = qd``, ``a_r = qdd``,
    ``K = 0``) against Drake's plant driven by its cylinder forces as pin-force pairs: the
    accelerations are ``qdd`` and each joint's reaction is ``f_T``, the telescope's
    transverse force and moment included. The chain splits the telescope's wrench along
    the pins' axis, Drake along the joint's: they differ by that misalignment."""
    plant, ctx, g, model = crane3
    chain = vdc.rigid_chain(model, q, qd, qd, qdd, 0.0)
    reactions, accel = _chain_driven(plant, ctx, g, q, qd, chain.f_c, pins=True)
    delta = _misalignment(g, q)
    assert 0.0 < delta < 1e-8  # the crane file's pins lie on the telescope's axis
    # The telescope's force along its joint differs from f_c by up to delta |f_T|: the
    # accelerations by M^-1 of that.
    along = [
        delta * math.hypot(*f[:2]) if j.prismatic else 0.0 for j, f in zip(g.joints, chain.f_T)
    ]
    slack = np.abs(np.linalg.solve(plant.CalcMassMatrix(ctx), along))
    np.testing.assert_array_less(
        np.abs(accel - np.array(qdd)), 1e-9 + 1e-9 * np.abs(qdd) + 2 * slack
    )
    for joint, F, f_T in zip(g.joints, reactions, chain.f_T):
        size = math.hypot(*F[:2]) + abs(F[2])
        assert size > 10.0  # every joint carries weight
        np.testing.assert_allclose(F, f_T, rtol=1e-9, atol=(1e-9 + 2 * delta) * size)
        if joint.prismatic:
            assert abs(F[2]) > 1.0
        else:
            assert abs(F[2]) < 1e-9 * size


def _chain_snapshot(crane3, q, qd, qdd, K, f_c, tool=(300.0, -800.0)):
    """A ``Snapshot`` of the 3-DOF crane: the actual quantities from Drake's plant driven by
    ``f_c`` as the station drives it (generalized forces, reactions corrected) and a world
    force on the tool point; the required ones from the chain at required rates
    ``w_r = qd + (0.2, -0.1, 0.05)`` and accelerations ``qdd`` with gain ``K``. Also each
    body's motion (``chain_joint_forces``'s argument) from Drake's accelerations."""
    plant, ctx, g, model = crane3
    reported, accel = _chain_driven(plant, ctx, g, q, qd, f_c, pins=False, tool_force=tool)
    n, n_parent = cylinder_axes(g, q)
    F_J = tuple(
        physical_joint_force(F, f_c[k], n[k], j.cylinder.rod_pin_child)
        for k, (F, j) in enumerate(zip(reported, g.joints))
    )
    phis = g.body_angles(*q)
    bodies = [plant.GetBodyByName(j.child) for j in g.joints]
    V = tuple(
        _planar_twist_body(plant.EvalBodySpatialVelocityInWorld(ctx, b), phi)
        for b, phi in zip(bodies, phis)
    )
    A = plant.CalcSpatialAccelerationsFromVdot(ctx, accel)
    gravity = planar(plant.gravity_field().gravity_vector())
    motion = []
    for b, phi in zip(bodies, phis):
        a = A[int(b.index())]
        w = plant.EvalBodySpatialVelocityInWorld(ctx, b).rotational()
        a_o = rot(-phi, planar(a.translational()))
        motion.append((a_o, -float(a.rotational()[1]), -float(w[1]), rot(-phi, gravity)))
    w_r = tuple(a + b for a, b in zip(qd, (0.2, -0.1, 0.05)))
    chain = vdc.rigid_chain(model, q, qd, w_r, qdd, K)
    J = [c.piston(q[k])[1] for k, c in enumerate(g.cylinders)]
    s = Snapshot(
        q=q,
        qd=qd,
        V=V,
        F_J=F_J,
        f_c=tuple(f_c),
        xdot=tuple(J[k] * qd[k] for k in range(3)),
        n=n,
        n_parent=n_parent,
        V_r=tuple(chain.V_r),
        qdot_r=w_r,
        xdot_r=tuple(J[k] * w_r[k] for k in range(3)),
        f_cr=tuple(chain.f_c),
        f_T=tuple(tuple(f) for f in chain.f_T),
        n_r=tuple(tuple(a) for a in chain.n),
        n_r_parent=tuple(tuple(a) for a in chain.n_parent),
        F_G=(*rot(-phis[-1], (-tool[0], -tool[1])), 0.0),
    )
    return s, motion, chain


@pytest.mark.parametrize("q,qd,qdd,K", CHAIN_STATES)
@pytest.mark.parametrize("f_c", CHAIN_FORCES)
def test_chain_vcps_agree_from_both_sides(crane3, q, qd, qdd, K, f_c):
    """At every VCP of the 3-DOF chain the driving and the driven side, each from its own
    body's quantities (Drake's twists and reactions, the chain's required twists and
    forces), give the same VPF to round-off; the flows are exercised everywhere but on the
    fixed base, and each subsystem's VPFs cancel in the whole chain's sum (eq. 31)."""
    _, _, g, _ = crane3
    s, _, chain = _chain_snapshot(crane3, q, qd, qdd, K, f_c)
    flows = Decomposition(g.names)
    sides = vcp_sides(s, g)
    assert tuple(sides) == flows.vcps
    scale = max(max(_scale(*a), _scale(*b)) for a, b in sides.values())
    for vcp, (driving, driven) in sides.items():
        p = vpf(*driving)
        assert p == pytest.approx(vpf(*driven), abs=1e-12 * scale), vcp
        if vcp not in ("BCC1", "B1", "B2", "T1"):  # the base is still; the lift pin too
            assert abs(p) > 1e-6 * scale, vcp  # exercised
    # The actual twists through the telescope (V_T = U^T V_B + (axis, 0) qdot) are Drake's,
    # and the chain's at w_r = qd.
    np.testing.assert_allclose(vdc.rigid_chain(crane3[3], q, qd, qd, qdd, K).V, s.V, atol=1e-12)
    net = {
        name: sum(vpf(*sides[a][1]) for a in driven) - sum(vpf(*sides[c][0]) for c in driving)
        for name, (driven, driving) in flows.subsystems.items()
    }
    boundary = vpf(*sides["BCC1"][1]) - vpf(*sides["G"][0])
    assert sum(net.values()) == pytest.approx(boundary, abs=1e-11 * scale)


@pytest.mark.parametrize("q,qd,qdd,K", CHAIN_STATES)
@pytest.mark.parametrize("f_c", CHAIN_FORCES)
def test_chain_newton_euler_gives_drakes_joint_reactions(crane3, q, qd, qdd, K, f_c):
    """``chain_joint_forces``: each link's Newton-Euler equations (the composite bodies,
    Drake's accelerations, every other load) give the corrected reaction Drake reports at
    its joint, on the 3-DOF chain; the reaction as reported (the telescope's cylinder force
    left in it) or from the wrong side does not."""
    _, _, g, model = crane3
    s, motion, _ = _chain_snapshot(crane3, q, qd, qdd, K, f_c)
    out = chain_joint_forces(g, model.bodies, s, motion, Decomposition(g.names).joints)
    assert list(out) == ["lift_joint", "tilt_joint", "extension_joint"]
    for F, newton, size in out.values():
        np.testing.assert_allclose(newton, F, rtol=0, atol=1e-11 * size)
    k = 2  # the telescope
    wrong = [
        dc.replace(s, F_J=s.F_J[:k] + (tuple(-x for x in s.F_J[k]),)),
        dc.replace(
            s,
            F_J=s.F_J[:k]
            + (tuple(a + b for a, b in zip(s.F_J[k], (f_c[k] * g.joints[k].axis[0], 0.0, 0.0))),),
        ),
    ]
    for broken in wrong:
        F, newton, size = chain_joint_forces(g, model.bodies, broken, motion, ("a", "b", "c"))["c"]
        assert np.max(np.abs(np.subtract(F, newton))) > 1e-3 * size


@pytest.mark.parametrize("vcp", ["B5", "T5", "B6", "T6", "B3", "T2"])
def test_a_flipped_transform_breaks_its_vcp_on_the_chain(crane3, vcp):
    """``flip_transform`` on the 3-DOF chain: the flipped VCP's sides disagree, no other's."""
    _, _, g, _ = crane3
    q, qd, qdd, K = CHAIN_STATES[1]
    s, _, _ = _chain_snapshot(crane3, q, qd, qdd, K, CHAIN_FORCES[0])
    flows = Decomposition(g.names)
    assert vcp in flows.flippable
    options = RecorderOptions(flip_transform=vcp)
    options.validate(flows)
    sides = vcp_sides(s, g, options)
    scale = max(max(_scale(*a), _scale(*b)) for a, b in sides.values())
    for name, (driving, driven) in sides.items():
        gap = abs(vpf(*driving) - vpf(*driven))
        assert (gap > 1e-6 * scale) == (name == vcp), name


def test_decomposition_names_every_link_from_its_cylinder():
    flows = Decomposition(("lift", "tilt", "extension"))
    assert flows.vcps == ("BCC1", *(f"{e}{i}" for i in range(1, 7) for e in "BT"), "G")
    assert flows.subsystems["O2"] == (("T3", "T4"), ("B5", "B6"))
    assert flows.subsystems["O3"] == (("T5", "T6"), ("G",))
    assert flows.storing == ("O1", "O2", "O3", "chain2", "chain4", "chain6")
    assert flows.labels["chain5"] == "extension joint (chain 5)"
    assert flows.labels["chain6"] == "extension cylinder (chain 6)"
    assert flows.label("B5") == "tilt boom -> extension joint"
    assert flows.label("T6") == "extension cylinder -> extension boom"
    assert flows.label("chain6") == "extension cylinder" and flows.label("O0") == "base"
    assert flows.label("G") == "extension boom's free end" and flows.label("x") is None
    assert flows.flippable == ("T2", "B3", "T3", "B4", "T4", "B5", "T5", "B6", "T6")
    two = Decomposition(("lift", "tilt"))
    assert two.vcps == ("BCC1", "B1", "T1", "B2", "T2", "B3", "T3", "B4", "T4", "G")
    assert list(two.subsystems) == ["O0", "chain1", "chain2", "O1", "chain3", "chain4", "O2"]
    assert two.labels["O1"] == "lift boom O1" and two.labels["chain2"] == "lift cylinder (chain 2)"
    layout = Layout(flows)
    assert "extension_joint.F_newton" in layout.slices and "chain6.v" in layout.slices
    with pytest.raises(ConfigError):
        RecorderOptions(uncorrected_joint="extension_joint").validate(two)
    RecorderOptions(uncorrected_joint="extension_joint").validate(flows)


def test_the_pistons_beyond_the_offsets_take_the_last():
    v = CraneConfig().verification
    assert piston_offsets(v, 2) == (1e-3, 1e-3) and piston_offsets(v, 3) == (1e-3, 1e-3, 1e-3)
    v.piston_offset = [2e-3, -1e-3]
    assert piston_offsets(v, 3) == (2e-3, -1e-3, -1e-3)
    v.piston_offset = []
    assert piston_offsets(v, 3) == (0.0, 0.0, 0.0)
    v.piston_offset = [1e-3, 2e-3, 5e-4]
    assert piston_offsets(v, 2) == (1e-3, 2e-3)
