"""Reference paths on any serial chain: the 3-DOF crane's (``hiab_xs031_3dof.urdf``: lift, tilt,
telescope) joint solutions against Drake's own forward kinematics, the pistons' derivatives
against finite differences of their positions, the 2-DOF crane's references against its
closed form, the source model's test paths, and bad settings."""

import dataclasses as dc
import math
import subprocess
import sys

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from test_crane_3dof import wrwd22, wrwd22_rounding

from drake_crane.config import ConfigError, CraneConfig, load_config
from drake_crane.control.references import JointPath, make_path
from drake_crane.control.references.base import (
    PathSource,
    SampledPathSource,
    piston_of_tool,
    sampled_desired,
)
from drake_crane.control.references.chain import pistons_of_joints
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.plant import make_plant

URDF_3DOF = "hiab_xs031_3dof.urdf"
ON_3DOF = f"crane: {{urdf: {URDF_3DOF}}}\n"
WAYPOINTS = (
    "trajectory: !Waypoints {waypoints: [[2.5, 0.4], [3.3, 0.6], [3.0, 1.4], [2.5, 0.4]], "
    "durations: [3.0, 2.5, 3.5], dwell: [0.5, 1.0, 0.0, 0.5]}"
)
JOINT_WAYPOINTS = (
    "trajectory: !JointWaypoints {waypoints: [[-1.2, -2.0, 0.3], [-1.0, -1.6, 0.8], "
    "[-1.4, -2.2, 0.1]], durations: [4.0, 3.0], dwell: [0.0, 0.5, 0.0]}"
)
PATHS_3DOF = {
    "rectangle": "trajectory: {t_f: 2.5}",
    "waypoints": WAYPOINTS,
    "csv": "trajectory: !CsvCycle {file: loading_cycle.csv}",
    "diamond": "trajectory: diamond",
    "joint_sines": "trajectory: joint_sines",
    "joint_waypoints": JOINT_WAYPOINTS,
}
PATHS_2DOF = {
    "rectangle": "trajectory: {t_f: 2.5}",
    "waypoints": WAYPOINTS,
    "csv": "trajectory: !CsvCycle {file: loading_cycle.csv}",
}
DIAMOND = [(2.5, 1.0), (3.0, 1.5), (3.5, 1.0), (3.0, 0.5)]  # initializeControlModes.m, mode 0


@pytest.fixture(scope="module")
def plant3():
    return make_plant(urdf=URDF_3DOF)[0]


@pytest.fixture(scope="module")
def geometry3(plant3):
    c = CraneConfig()
    c.crane.urdf = URDF_3DOF
    return crane_geometry(plant3, c)


def _path(geometry, text, crane=""):
    return make_path(geometry, load_config(text=crane + text).trajectory)


def _times(path, count=40, seed=0):
    """Times inside the path, none within 1e-3 s of a multiple of 0.5 s (where the
    quintic segments and dwells start and end, and their jerk jumps)."""
    t = np.random.default_rng(seed).uniform(0.0, path.duration, 4 * count)
    off = np.abs(t / 0.5 - np.round(t / 0.5)) * 0.5
    return [float(v) for v in t[off > 1e-3][:count]]


def drake_tool(plant, geometry, q, dq):
    """Drake's tool point (x, z) and its velocity ``J(q) dq`` at the joints ``q``, ``dq``
    (base to tip, set by joint name): ``CalcRelativeTransform`` and the translational
    Jacobian of the URDF's ``tool_point`` frame."""
    context = plant.CreateDefaultContext()
    positions, rates = np.zeros(plant.num_positions()), np.zeros(plant.num_positions())
    for joint, qk, wk in zip(geometry.joints, q, dq):
        i = plant.GetJointByName(f"{joint.name}_joint").position_start()
        positions[i], rates[i] = qk, wk
    plant.SetPositions(context, positions)
    world, tool = plant.world_frame(), plant.GetFrameByName("tool_point")
    p = plant.CalcRelativeTransform(context, world, tool).translation()
    J = plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kQDot, tool, np.zeros(3), world, world
    )
    return p[[0, 2]], (J @ rates)[[0, 2]]


def tool_errors(plant, path, times):
    """The largest distance [m] between Drake's tool point at the path's joint solution and
    the path's tool point, and the same for their velocities [m/s]."""
    position = velocity = 0.0
    for t in times:
        q, dq, _, _ = path.joints(t)
        p, v = drake_tool(plant, path.geometry, q, dq)
        tool = path.tool(t)
        position = max(position, float(np.max(np.abs(p - tool[0]))))
        velocity = max(velocity, float(np.max(np.abs(v - tool[1]))))
    return position, velocity


@pytest.mark.parametrize("name", list(PATHS_3DOF))
def test_the_joint_solution_is_the_tool_point_in_drake(name, plant3, geometry3):
    """Every path on the 3-DOF crane: Drake's forward kinematics of its joints is its tool
    point to 1e-9 m and Drake's ``J(q) dq`` its tool velocity to 1e-9 m/s; the sampled
    reference's ``desired_tool`` is that tool point and velocity, its ``desired_piston`` 12
    values (4 per cylinder) with the pistons the joints give."""
    path = _path(geometry3, PATHS_3DOF[name], ON_3DOF)
    times = _times(path, count=25)
    position, velocity = tool_errors(plant3, path, times)
    assert position < 1e-9 and velocity < 1e-9
    d = sampled_desired(path, times)
    assert d.shape == (16, len(times))
    for i, t in enumerate(times):
        q = path.joints(t)
        np.testing.assert_allclose(d[12:, i], [*path.tool(t)[0], *path.tool(t)[1]], atol=1e-12)
        x = [cyl.piston(qk)[0] for cyl, qk in zip(geometry3.cylinders, q[0])]
        np.testing.assert_allclose(d[0:3, i], x, rtol=0, atol=1e-12)


def test_a_wrong_telescope_axis_fails_the_drake_check(plant3, geometry3):
    """The check can fail: the tool-point path solved on a geometry whose telescope axis is
    1 mrad off misses Drake's tool point by far more than 1e-9 m."""
    ext = geometry3.joints[2]
    wrong = dc.replace(
        geometry3, joints=(*geometry3.joints[:2], dc.replace(ext, angle=ext.angle + 1e-3))
    )
    path = _path(wrong, PATHS_3DOF["rectangle"], ON_3DOF)
    position, _ = tool_errors(plant3, path, _times(path, count=5))
    assert position > 1e-4


def derivative_errors(path, times, h=1e-4):
    """For ``desired_piston`` (``flat_piston``) and for the tool point: the largest error of
    each derivative (1st to 3rd) against the five-point central difference (error O(h^4)) of
    the one below it, as a fraction of that derivative's largest magnitude over ``times`` (an
    absolute 1e-9 floor for one that is zero throughout, the held telescope's)."""
    n = len(path.geometry.joints)

    def values(t):  # (derivative, signal): the pistons, then the tool point (x, z)
        v = np.concatenate([path.flat_piston(t), np.ravel(path.tool(t))])
        return np.concatenate([v[: 4 * n].reshape(4, n), v[4 * n :].reshape(4, 2)], axis=1)

    def difference(t):
        near, far = values(t + h) - values(t - h), values(t + 2 * h) - values(t - 2 * h)
        return (8 * near - far) / (12 * h)

    at = np.array([values(t) for t in times])
    fd = np.array([difference(t) for t in times])
    scale = np.maximum(np.max(np.abs(at), axis=0), 1e-9)
    return np.max(np.abs(fd[:, :3] - at[:, 1:]) / scale[1:], axis=0)


@pytest.mark.parametrize("name", list(PATHS_3DOF))
def test_piston_and_tool_rates_are_time_derivatives(name, geometry3):
    """Each path's pistons (and tool point) on the 3-DOF crane: velocity, acceleration and
    jerk are the time derivatives of position, velocity and acceleration (five-point central
    differences of 1e-4 s, 8 times inside the path) to 1e-6 of their magnitude."""
    path = _path(geometry3, PATHS_3DOF[name], ON_3DOF)
    errors = derivative_errors(path, _times(path, count=8, seed=1))
    assert errors.max() < 1e-6, errors


def test_a_wrong_rate_fails_the_derivative_check(geometry3):
    """The check can fail: joint sines whose telescope velocity is 1e-4 too large."""
    sines = _path(geometry3, PATHS_3DOF["joint_sines"], ON_3DOF)

    class Off(JointPath):
        duration = sines.duration

        def joints(self, t):
            q, dq, ddq, dddq = sines.joints(t)
            return q, [*dq[:2], dq[2] * (1 + 1e-4)], ddq, dddq

    errors = derivative_errors(Off(geometry3), _times(sines, count=8, seed=1))
    assert errors.max() > 1e-5


@pytest.mark.parametrize("name", list(PATHS_2DOF))
def test_two_link_references_are_the_closed_form(name, geometry):
    """The 2-DOF crane's tool-point paths: ``sampled_desired`` (compiled) is, float for float,
    the closed form ``piston_of_tool`` in Python (8 values, lift then tilt) and the general
    chain rule ``pistons_of_joints`` on the path's joints; the same joints replayed as a
    joint-space path (``JointPath``: the forward kinematics in Taylor arithmetic for the
    tool) give the same pistons and the path's own tool point and velocity."""
    path = _path(geometry, PATHS_2DOF[name])
    times = np.random.default_rng(2).uniform(-0.5, path.duration + 0.5, 200).tolist()
    sampled = sampled_desired(path, times)
    assert sampled.shape == (12, len(times))

    class Replay(JointPath):
        def joints(self, t):
            return path.joints(t)

    replay = sampled_desired(Replay(geometry), times)
    for i, t in enumerate(times):
        out = [0.0] * 8
        piston_of_tool(geometry, *path.tool(t), out)
        assert sampled[:8, i].tolist() == out
        assert pistons_of_joints(geometry, *path.joints(t)) == out
    np.testing.assert_array_equal(replay[:8], sampled[:8])
    np.testing.assert_allclose(replay[8:], sampled[8:], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["diamond", "joint_sines"])
def test_served_and_sampled_references_are_the_path(name, geometry3):
    """``PathSource`` (12 + 4 outputs) serves ``flat_piston`` and ``tool`` at any time, and
    ``SampledPathSource`` holds the sampled values at each sample time, on the 3-DOF crane."""
    path = _path(geometry3, PATHS_3DOF[name], ON_3DOF)
    source, held = PathSource(path), SampledPathSource(path, 1e-3, 0.05)
    c, ch = source.CreateDefaultContext(), held.CreateDefaultContext()
    times = np.arange(50) * 1e-3
    samples = sampled_desired(path, times.tolist())
    for i, t in enumerate(times):
        c.SetTime(t)
        ch.SetTime(t)
        piston = source.GetOutputPort("desired_piston").Eval(c)
        assert piston.tolist() == path.flat_piston(t)
        np.testing.assert_array_equal(piston, samples[:12, i])
        np.testing.assert_allclose(source.GetOutputPort("desired_tool").Eval(c), samples[12:, i])
        np.testing.assert_array_equal(
            held.GetOutputPort("desired_piston").Eval(ch), samples[:12, i]
        )


def test_joint_sines_are_the_source_mode_1(geometry3):
    """The defaults are the source's mode 1 from its initial pose: the tool point at t = 0 is
    ``WrWD22.m`` at theta = (45, -90) deg, xt2 = 0.5 m (within that closed form's printed
    digits); the joint rates are ``10 deg/s sin(0.15 2 pi t)``, ``15 deg/s sin(0.25 2 pi t)``,
    ``0.1 m/s sin(0.20 2 pi t)`` at every time; at 20 s (3, 5 and 4 whole periods) the crane
    is back at its start, at rest, and stays there."""
    path = _path(geometry3, PATHS_3DOF["joint_sines"], ON_3DOF)
    t1, t2 = math.radians(45.0), math.radians(-90.0)
    source = wrwd22(t1, t2, 0.5)
    assert np.all(np.abs(np.array(path.start) - source) <= wrwd22_rounding(t1, t2, 0.5) + 1e-6)
    rates = [(math.radians(10.0), 0.15), (math.radians(15.0), 0.25), (0.1, 0.20)]
    for t in _times(path, count=20):
        dq = path.joints(t)[1]
        for k, (a, f) in enumerate(rates):
            assert dq[k] == pytest.approx(a * math.sin(2 * math.pi * f * t), rel=1e-12, abs=1e-15)
    q0 = path.start_joints()
    for t in (20.0, 21.0):
        q, dq, ddq, dddq = path.joints(t)
        np.testing.assert_allclose(q, q0, rtol=0, atol=1e-12)
        assert t == 20.0 or dq == ddq == dddq == [0.0, 0.0, 0.0]


def test_the_diamond_fits_the_3dof_crane_only(geometry, geometry3):
    """The source's diamond: on the 3-DOF crane (telescope at 0.5 m) it visits A, B, C, D and
    A at rest every t_f = 5 s, every sample of it inside the usable strokes; on the 2-DOF crane
    its corner C = (3.5, 1.0) m is out of reach, and the path is refused in one line naming
    the edge and the first point of it outside the strokes."""
    path = _path(geometry3, "trajectory: diamond", ON_3DOF)
    assert path.duration == 20.0
    for k, corner in enumerate([*DIAMOND, DIAMOND[0]]):
        p, v, a, j = path.tool(5.0 * k)
        assert p == pytest.approx(corner, abs=1e-12) and v == a == (0.0, 0.0)
    d = sampled_desired(path, np.arange(0.0, 20.0, 1e-2).tolist())
    for k, cyl in enumerate(geometry3.cylinders):
        lo, hi = cyl.usable_range(0.02)
        assert lo <= d[k].min() and d[k].max() <= hi
    np.testing.assert_array_equal(d[2], 0.5)  # the telescope held at its run-out
    with pytest.raises(ValueError, match="out of reach"):
        geometry.joint_angles(DIAMOND[2])
    with pytest.raises(ConfigError) as e:
        _path(geometry, "trajectory: diamond")
    message = str(e.value)
    assert "\n" not in message
    assert message.startswith("trajectory.corners[1]: at (3.400, 1.100) m the tilt piston")


def test_the_diamond_on_the_2dof_crane_exits_2_with_one_line(tmp_path):
    config = tmp_path / "diamond.yaml"
    config.write_text("trajectory: diamond\n")
    run = subprocess.run(
        [sys.executable, "-m", "drake_crane.cli", "simulate", "--config", str(config)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2 and not run.stdout
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drake-crane: error: trajectory.corners[1]: ")


BAD = {
    "sines for 3 joints on the 2-DOF crane": (
        "",
        "trajectory: joint_sines",
        "trajectory.amplitudes = ",
    ),
    "sines: a start list too long": (
        ON_3DOF,
        "trajectory: !JointSines {start: [-1.3, -2.0, 0.5, 0.0]}",
        "trajectory.start = ",
    ),
    "sines: a zero frequency": (
        ON_3DOF,
        "trajectory: !JointSines {frequencies: [0.15, 0.0, 0.2]}",
        "trajectory.frequencies[1] = 0.0: must be",
    ),
    "sines: the start outside the telescope's stroke": (
        ON_3DOF,
        "trajectory: !JointSines {start: [-1.3, -2.0, 1.09]}",
        "trajectory.start: the extension joint is at 1.0900 m, outside",
    ),
    "sines: the lift start past its linkage's dead centre": (
        ON_3DOF,
        "trajectory: !JointSines {start: [0.5, -2.0, 0.5]}",
        "trajectory.start: the lift joint is at 0.5000 rad, outside",
    ),
    "sines: the telescope runs out of its stroke": (
        ON_3DOF,
        "trajectory: !JointSines {amplitudes: [0.17, 0.26, 0.5]}",
        "trajectory.amplitudes[2]: at t = ",
    ),
    "joint waypoints: a point of 2 joints": (
        ON_3DOF,
        "trajectory: !JointWaypoints {waypoints: [[-1.2, -2.0], [-1.0, -1.6, 0.8]], "
        "durations: [4.0]}",
        "trajectory.waypoints[0] = [-1.2, -2.0]: must be a joint vector of 3 values",
    ),
    "joint waypoints: the lift beyond its stroke": (
        ON_3DOF,
        "trajectory: !JointWaypoints {waypoints: [[-1.2, -2.0, 0.3], [0.3, -1.6, 0.5]], "
        "durations: [4.0]}",
        "trajectory.waypoints[0]: on the segment to 1 the lift joint",
    ),
    "rectangle: the run-out beyond the stroke": (
        ON_3DOF,
        "trajectory: !Rectangle {extension_run_out: 1.2}",
        "trajectory.extension_run_out = 1.2: must be in the extension cylinder's usable stroke",
    ),
    "waypoints: the run-out negative": (
        ON_3DOF,
        WAYPOINTS.replace("{waypoints", "{extension_run_out: -0.1, waypoints"),
        "trajectory.extension_run_out = -0.1: must be",
    ),
    "rectangle: a corner out of the 3-DOF crane's reach": (
        ON_3DOF,
        "trajectory: !Rectangle {corners: [[2.2, 0.2], [4.3, 0.2], [3.3, 1.4], [2.2, 1.4]]}",
        "trajectory.corners[0]: at (",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_settings_are_refused_in_one_line(case, geometry, geometry3):
    crane, text, start = BAD[case]
    with pytest.raises(ConfigError) as e:
        _path(geometry3 if crane else geometry, text, crane)
    message = str(e.value)
    assert "\n" not in message
    assert message.startswith(start), message
