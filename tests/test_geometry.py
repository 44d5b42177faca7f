"""Closed-form kinematics against Drake's own frame kinematics and finite differences."""

import numpy as np
import pytest

Q_SAMPLES = [(-2.0, -1.0), (-1.3, -0.4), (-1.75, -1.9), (-1.05, -1.2)]


@pytest.mark.parametrize("q", Q_SAMPLES)
def test_pins_match_plant_frames(plant, geometry, q):
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    pins = geometry.pins_world(*q)
    for name, frame in [
        ("lift_barrel", "lift_barrel_pin"),
        ("lift_rod", "lift_rod_pin"),
        ("tilt_barrel", "tilt_barrel_pin"),
        ("tilt_rod", "tilt_rod_pin"),
    ]:
        p = plant.GetFrameByName(frame).CalcPoseInWorld(ctx).translation()
        assert p[1] == pytest.approx(0.0, abs=1e-15)
        np.testing.assert_allclose(pins[name], (p[0], p[2]), atol=1e-12)
    tool = plant.GetFrameByName("tool_point").CalcPoseInWorld(ctx).translation()
    np.testing.assert_allclose(geometry.tool_position(*q), (tool[0], tool[2]), atol=1e-12)


@pytest.mark.parametrize("q", Q_SAMPLES)
def test_piston_is_pin_distance_minus_dead_length(geometry, q):
    pins = geometry.pins_world(*q)
    for k, cyl in enumerate(geometry.cylinders):
        d = np.subtract(pins[f"{cyl.name}_rod"], pins[f"{cyl.name}_barrel"])
        assert cyl.piston(q[k])[0] == pytest.approx(np.hypot(*d) - 0.83, abs=1e-12)


def test_reference_zero_pose(geometry):
    """The reference's theta = 0 pose puts the tool at about (3.41, 1.10) m."""
    b1, b2 = np.arctan2(374.261, 935), np.arctan2(45.757, 373.313)
    b3, b4 = np.arctan2(139.50, 1132.19), np.arctan2(88.061, 296.198)
    tool = geometry.tool_position(-np.pi / 2 - b1 - b2, -b3 - b4)
    np.testing.assert_allclose(tool, (3.41, 1.10), atol=0.01)


@pytest.mark.parametrize("q", Q_SAMPLES)
def test_jacobian_and_derivatives_match_finite_differences(geometry, q):
    h = 1e-6
    for k, cyl in enumerate(geometry.cylinders):
        ell, l1, l2, l3 = cyl.length_derivatives(q[k])
        fd = [cyl.length_derivatives(q[k] + s * h) for s in (1, -1)]
        assert l1 == pytest.approx((fd[0][0] - fd[1][0]) / (2 * h), rel=1e-8)
        assert l2 == pytest.approx((fd[0][1] - fd[1][1]) / (2 * h), rel=1e-7, abs=1e-9)
        assert l3 == pytest.approx((fd[0][2] - fd[1][2]) / (2 * h), rel=1e-6, abs=1e-8)
        x, J, dJ = cyl.piston(q[k])
        assert (J, dJ) == (l1, l2)
        assert cyl.joint_angle(x) == pytest.approx(q[k], abs=1e-12)


@pytest.mark.parametrize("point", [(2.2, 0.2), (3.3, 1.4), (2.7, 0.8)])
def test_inverse_kinematics_round_trip(geometry, point):
    q = geometry.joint_angles(point)
    np.testing.assert_allclose(geometry.tool_position(*q), point, atol=1e-12)


def test_joint_rates_from_tool_rates(geometry):
    """Joint velocity, acceleration and jerk along a tool path, against finite differences."""

    def p(t):
        return (2.6 + 0.3 * np.sin(t), 0.7 + 0.2 * np.cos(1.3 * t))

    def derivs(t):
        return (
            (0.3 * np.cos(t), -0.26 * np.sin(1.3 * t)),
            (-0.3 * np.sin(t), -0.338 * np.cos(1.3 * t)),
            (-0.3 * np.cos(t), 0.4394 * np.sin(1.3 * t)),
        )

    t, h = 0.4, 1e-4
    q = geometry.joint_angles(p(t))
    dq, ddq, dddq = geometry.tool_derivatives_to_joint(q, *derivs(t))
    qs = [np.array(geometry.joint_angles(p(t + s * h))) for s in (-2, -1, 0, 1, 2)]
    np.testing.assert_allclose(dq, (qs[3] - qs[1]) / (2 * h), rtol=1e-6)
    np.testing.assert_allclose(ddq, (qs[3] - 2 * qs[2] + qs[1]) / h**2, rtol=1e-4, atol=1e-6)
    jerk = (qs[4] - 2 * qs[3] + 2 * qs[1] - qs[0]) / (2 * h**3)
    np.testing.assert_allclose(dddq, jerk, rtol=1e-2, atol=1e-3)


def test_urdf_parses_and_finalizes_without_warnings(caplog):
    """Parsing and Finalize stay silent (the joint-limit notice is explained and filtered)."""
    import logging

    from drake_crane.model.plant import make_plant

    with caplog.at_level(logging.INFO, logger="drake"):
        make_plant()
    assert [r.getMessage() for r in caplog.records if r.name == "drake"] == []
