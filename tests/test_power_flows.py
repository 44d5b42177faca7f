"""The recorder's pieces against independent derivations: Drake's own forces and inertias,
and the chamber equations the plant integrates."""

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
from drake_crane.loop.build import build_diagram
from drake_crane.model import friction
from drake_crane.model.geometry import crane_geometry, cross, planar, rot
from drake_crane.model.hydraulics import chamber_rates, four_way_flows, smimo_flows
from drake_crane.verification.excitation import ToolForcePulse, corner_times
from drake_crane.verification.power_flows import (
    CylinderState,
    Layout,
    RecorderOptions,
    _planar_wrench,
    cylinder_terms,
    friction_slope,
    joint_force_from_motion,
    physical_joint_force,
    pressure_sensitivity,
    recorder_extension,
    rigid_body_terms,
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
