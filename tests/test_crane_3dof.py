"""The 3-DOF HIAB XS 031 (``hiab_xs031_3dof.urdf``: lift, tilt and the telescopic extension
free), parsed by Drake alone and held against the source model's own closed forms
(petrovicrgoran/HydraulicManipulatorVDC: ``WrWD22.m``, ``initializeConstantPositionVectors.m``,
``initializeConstantRotationMatrices.m``, ``initializeInertiaProperties.m``), against hand sums of
its mass table and against the 2-DOF crane ``hiab_xs031.urdf`` with the extension retracted."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from drake_crane.config import CRANES_DIR
from drake_crane.model.plant import check_model_file

URDF_3DOF = CRANES_DIR / "hiab_xs031_3dof.urdf"
URDF_2DOF = CRANES_DIR / "hiab_xs031.urdf"

# The source's joint angles theta from the URDF's q (initializeConstantGeometricData.m):
# q1 = -pi/2 - beta1 - beta2 + theta1, q2 = theta2 - beta3 - beta4.
BETA1, BETA2 = math.atan2(374.261, 935), math.atan2(45.757, 373.313)
BETA3, BETA4 = math.atan2(139.50, 1132.19), math.atan2(88.061, 296.198)
STROKE = 1.1  # [m] extension cylinder T2 (initializeLinearActuatorsData.m)

# WrWD22.m's nine printed coefficients, in the order they first appear there.
WRWD22 = (
    -0.189261,
    1.99949,
    -0.100002,
    -0.00152855,
    0.000928646,
    1.59687,
    0.152638,
    0.85,
    0.154167,
)


def wrwd22(t1, t2, xt2, c=WRWD22):
    """The source's tool point D22 (x forward, y up) in closed form, ``WrWD22.m`` term by term."""
    a, b, d, e, f, g, h, k, m = c
    x = (
        a
        + (b + xt2) * np.cos(t1 + t2)
        + (d + (e - f * xt2) * np.cos(t2)) * np.sin(t1)
        + np.cos(t1) * (g + (e - f * xt2) * np.sin(t2))
        - h * np.sin(t1 + t2)
    )
    y = (
        k
        + np.sin(t1) * (g + (b + xt2) * np.cos(t2) + (-m - f * xt2) * np.sin(t2))
        + np.cos(t1) * (-d + (m + f * xt2) * np.cos(t2) + (b + xt2) * np.sin(t2))
    )
    return np.stack([x, y], axis=-1)


def wrwd22_rounding(t1, t2, xt2):
    """How far ``WrWD22.m`` may be off, per coordinate: each coefficient is printed to six
    significant digits, so it is off by at most half a unit in its sixth digit, and the closed
    form is linear in each (its partial derivative is the change for a unit step)."""
    base = wrwd22(t1, t2, xt2)
    bound = np.zeros_like(base)
    for i, c in enumerate(WRWD22):
        half = 0.5 * 10.0 ** (math.floor(math.log10(abs(c))) - 5)
        stepped = list(WRWD22)
        stepped[i] += 1.0
        bound += half * np.abs(wrwd22(t1, t2, xt2, stepped) - base)
    return bound


def _rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def source_chain(t1, t2, xt2):
    """D22 through the source's 3-D chain of constant vectors and rotations
    (``initializeConstantPositionVectors.m``, ``initializeConstantRotationMatrices.m``,
    ``initializeConstantGeometricData.m``), the tilted and rolled barrel frame P22 included;
    returns its in-plane (x, y)."""
    q1, q2 = -math.pi / 2 - BETA1 - BETA2 + t1, t2 - BETA3 - BETA4
    tc2_rot_p22 = np.array(
        [
            [0.95853460763586, -0.27664713597974, 0.0683942111482],
            [0.28497614981675, 0.93051946315663, -0.23004808784757],
            [0, 0.23999977258511, 0.9707729441837],
        ]
    )
    steps = (  # (vector in the current frame, then the rotation into the next frame)
        ((0.185, -0.085, 0), _rz(1.9515432018109)),  # W -> Bc1, alpha1
        ((1.0071227324212, 0, 0), _rz(q1)),  # Bc1 -> B11, L1
        ((0.37610632101293, 0, 0), np.eye(3)),  # B11 -> Tc1, L11
        ((0.098495302558553, 0.01838181329939, 0), _rz(0.24548563270531)),  # Tc1 -> Bc2, alpha2
        ((1.132185817991, 0, 0), _rz(q2)),  # Bc2 -> B12, L2
        ((0.30901132665325, 0, 0), np.eye(3)),  # B12 -> Tc2, L21
        ((-0.048858374920227, 0.36587359346146, 0.035276938723102), tc2_rot_p22),  # -> P22
        ((0.041, 0, 0), np.eye(3)),  # P22 -> P22'
        ((xt2, 0, 0), np.eye(3)),  # P22' -> B52, the joint
        ((1.2, 0, 0), np.eye(3)),  # B52 -> P32, lc3
        ((0.40499744871392, -0.13130517281345, -0.013385243295654), np.eye(3)),  # P32 -> D22
    )
    p, R = np.zeros(3), np.eye(3)
    for v, turn in steps:
        p, R = p + R @ np.array(v, dtype=float), R @ turn
    return p[:2]


def make(text):
    """A finalized plant of the URDF ``text``, its base welded to the world as
    ``model.plant.add_crane`` does, and a context."""
    plant = MultibodyPlant(0.0)
    (model,) = Parser(plant).AddModelsFromString(text, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    plant.Finalize()
    return plant, plant.CreateDefaultContext()


def pose(plant, context, q1, q2, xt2=None):
    plant.GetJointByName("lift_joint").set_angle(context, q1)
    plant.GetJointByName("tilt_joint").set_angle(context, q2)
    if xt2 is not None:
        plant.GetJointByName("extension_joint").set_translation(context, xt2)


def world(plant, context, frame):
    """The origin of ``frame`` in the world, (x, z): the crane's plane."""
    p = plant.CalcPointsPositions(
        context, plant.GetFrameByName(frame), np.zeros(3), plant.world_frame()
    )[:, 0]
    assert abs(p[1]) < 1e-12  # planar
    return p[[0, 2]]


def com(plant, context, body):
    """``body``'s centre of mass in the world, (x, z)."""
    c = body.CalcCenterOfMassInBodyFrame(context)
    return plant.CalcPointsPositions(context, body.body_frame(), c, plant.world_frame())[[0, 2], 0]


def grid(plant, n=7, m=5):
    """Joint values (q1, q2, xt2) over the URDF's lift and tilt limits and the stroke."""
    lift, tilt = (plant.GetJointByName(n) for n in ("lift_joint", "tilt_joint"))
    lo1, hi1 = lift.position_lower_limits()[0], lift.position_upper_limits()[0]
    lo2, hi2 = tilt.position_lower_limits()[0], tilt.position_upper_limits()[0]
    for q1 in np.linspace(lo1, hi1, n):
        for q2 in np.linspace(lo2, hi2, n):
            for xt2 in np.linspace(0.0, STROKE, m):
                yield q1, q2, xt2


def tool_errors(text):
    """Over the workspace grid: the largest ratio of Drake's tool-point error against
    ``WrWD22.m`` to that closed form's rounding bound, and the largest error [m] against the
    source's exact chain."""
    plant, context = make(text)
    ratio = chain = 0.0
    for q1, q2, xt2 in grid(plant):
        pose(plant, context, q1, q2, xt2)
        t1, t2 = q1 + math.pi / 2 + BETA1 + BETA2, q2 + BETA3 + BETA4
        p = world(plant, context, "tool_point")
        bound = wrwd22_rounding(t1, t2, xt2) + 1e-8  # + the URDF's own 9 printed decimals
        ratio = max(ratio, float(np.max(np.abs(p - wrwd22(t1, t2, xt2)) / bound)))
        chain = max(chain, float(np.max(np.abs(p - source_chain(t1, t2, xt2)))))
    return ratio, chain


def test_model_file_is_physical():
    """The package's own model-file checks (physical inertias, limits lower < upper) pass, and
    the extension's limits are the cylinder's stroke."""
    check_model_file(URDF_3DOF, "crane.urdf")
    plant, _ = make(URDF_3DOF.read_text())
    joint = plant.GetJointByName("extension_joint")
    assert joint.type_name() == "prismatic"
    assert (joint.position_lower_limits()[0], joint.position_upper_limits()[0]) == (0.0, STROKE)


def test_closed_form_has_the_source_chain():
    """The independent references agree with each other: the source's exact chain lies within
    ``WrWD22.m``'s printed-digit rounding everywhere (so that bound, not 1e-6 m, is the
    closed form's own accuracy: the two differ by up to 6e-6 m)."""
    rng = np.random.default_rng(0)
    for t1, t2, xt2 in rng.uniform([-0.6, -2.4, 0.0], [1.8, 0.7, STROKE], (200, 3)):
        err = np.abs(source_chain(t1, t2, xt2) - wrwd22(t1, t2, xt2))
        assert np.all(err <= wrwd22_rounding(t1, t2, xt2))
    assert wrwd22_rounding(0.3, -0.5, STROKE).max() < 2e-5  # far below a 1 cm mistake


def test_tool_point_is_the_source_closed_form():
    """Drake's tool point over the workspace (lift and tilt over their limits, the
    extension over its stroke) is ``WrWD22.m`` within that closed form's rounding, and the
    source's exact 3-D chain (tilt and roll of the barrel frame) within 1e-6 m."""
    ratio, chain = tool_errors(URDF_3DOF.read_text())
    assert ratio <= 1.0
    assert chain <= 1e-6


def _shift_joint(root, name, dx=0.0, dpitch=0.0):
    origin = root.find(f"joint[@name='{name}']/origin")
    x, y, z = (float(v) for v in origin.get("xyz").split())
    r, p, yaw = (float(v) for v in origin.get("rpy").split())
    origin.set("xyz", f"{x + dx} {y} {z}")
    origin.set("rpy", f"{r} {p + dpitch} {yaw}")


def _tool_without_roll(root):
    """The tool point's offset from P32 taken in the plane as if the barrel frame were not
    rolled: the mistake of rotating (0.405, -0.131) by the tilt alone."""
    frame = root.find("frame[@name='tool_point']")
    frame.set("xyz", "1.604997449 0 -0.13130517281345")


@pytest.mark.parametrize(
    "sabotage",
    [
        lambda r: _shift_joint(r, "extension_joint", dx=0.01),  # 1 cm along {B12} x
        lambda r: _shift_joint(r, "extension_joint", dpitch=1e-3),  # the axis 1 mrad off
        _tool_without_roll,
    ],
    ids=["origin_1cm", "axis_1mrad", "tool_without_roll"],
)
def test_a_wrong_extension_fails_the_tool_check(sabotage):
    """The tool-point check can fail: a modified copy of the file misses both references."""
    root = ET.fromstring(URDF_3DOF.read_text())
    sabotage(root)
    ratio, chain = tool_errors(ET.tostring(root, encoding="unicode"))
    assert ratio > 1.0
    assert chain > 1e-6


def test_retracted_extension_is_the_2dof_crane():
    """With the extension at 0 the 3-DOF crane is the 2-DOF one where the two should agree:

    * the base, lift boom and the lift and tilt pins are the same elements: equal to 1e-12;
    * the tool point: hiab_xs031.urdf prints it to 6 decimals in {B12}, so to 1e-6 m;
    * the tilt boom: hiab_xs031.urdf lumps the retracted extension (barrel P22 and rod B52)
      into it; here they are the links ``extension_cylinder`` (welded) and ``extension``
      (prismatic). Composed about {B12} they give its mass, its COM (x, z) and the planar
      inertia (I_yy, I_xz about the COM) to its printed 6 decimals; I_xx and I_zz differ
      (by 0.015 kg m^2), because the 2-DOF file combined the parts before dropping P22's
      35 mm out-of-plane offset and here each part is flattened first; they do not enter
      planar motion. So Drake's mass matrix and gravity torques of lift and tilt agree, within
      what those printed digits allow;
    * with the extension run out, the tool point moves xt2 away from the retracted one.
    """
    three, c3 = make(URDF_3DOF.read_text())
    two, c2 = make(URDF_2DOF.read_text())
    for name in ("base", "lift_boom"):
        M3 = three.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(c3).CopyToFullMatrix6()
        M2 = two.GetBodyByName(name).CalcSpatialInertiaInBodyFrame(c2).CopyToFullMatrix6()
        assert np.array_equal(M3, M2)
    pins = ("lift_barrel_pin", "lift_rod_pin", "tilt_barrel_pin", "tilt_rod_pin")
    # What the tilt boom's 6 printed decimals there allow (half a unit: dc per COM
    # coordinate, dI in I_yy), its COM at most 2.5 m from the lift pivot.
    m, dc, dI = two.GetBodyByName("tilt_boom").get_mass(c2), 5e-7 * math.sqrt(2), 5e-7
    dM, dtau = dI + 2 * m * 2.5 * dc, m * 9.81 * dc
    for q1, q2, xt2 in grid(three, n=5, m=3):
        pose(three, c3, q1, q2, xt2)
        pose(two, c2, q1, q2)
        for pin in pins:
            assert np.max(np.abs(world(three, c3, pin) - world(two, c2, pin))) < 1e-12
        tool = world(three, c3, "tool_point") - world(two, c2, "tool_point")
        if xt2 == 0.0:
            assert np.max(np.abs(tool)) < 1e-6
            np.testing.assert_allclose(
                three.CalcMassMatrix(c3)[:2, :2], two.CalcMassMatrix(c2), rtol=0, atol=dM
            )
            np.testing.assert_allclose(
                three.CalcGravityGeneralizedForces(c3)[:2],
                two.CalcGravityGeneralizedForces(c2),
                rtol=0,
                atol=dtau,
            )
        else:
            assert np.linalg.norm(tool) == pytest.approx(xt2, abs=1e-6)

    def tilt_side(plant, context, names):
        tilt = plant.GetBodyByName("tilt_boom")
        bodies = [plant.GetBodyByName(n).index() for n in names]
        M = plant.CalcSpatialInertia(context, tilt.body_frame(), bodies)
        I = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        return M.get_mass(), M.get_com()[[0, 2]], I[1, 1], I[0, 2]

    pose(three, c3, -1.0, -1.0, 0.0)
    pose(two, c2, -1.0, -1.0)
    got = tilt_side(three, c3, ["tilt_boom", "extension_cylinder", "extension", "payload"])
    want = tilt_side(two, c2, ["tilt_boom", "payload"])
    assert got[0] == pytest.approx(want[0], abs=1e-8)
    for g, w in zip(got[1:], want[1:]):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-6)


# The source's mass table [kg] (initializeInertiaProperties.m).
MASS = {
    "Bc1": 307.29601379,  # pillar
    "B11": 25.52660174,  # lift link, pivot side
    "Bc2": 54.58702836,  # lift link, tilt side
    "B31": 17.36281648,  # lift barrel
    "B41": 10.34519231,  # lift rod
    "B32": 17.36281648,  # tilt barrel
    "B42": 10.34519231,  # tilt rod
    "B12": 33.92850233,  # tilt link
    "P22": 9.26136143,  # extension barrel
    "B52": 6.73059863,  # extension rod
}


def test_masses_are_the_source_table():
    """Hand sums of the source's table: the crane is every part but the lift barrel B31,
    whose pin is on the fixed base (hiab_xs031.urdf leaves it out too), and the test load
    P32 (the payload, 0 kg in the file); the extension body is the rod B52 alone, its COM
    0.56802906 m along the axis from P22' (the barrel pin + 0.041 m); the barrel P22 rides
    on the tilt boom, its COM 0.62192523 m along the axis from its pin; the rod pin P32 is
    lc3 = 1.2 m beyond P22', so the cylinder's pin-to-pin length is xt2 + 1.241 m (piston
    position xt2, J_x = 1). The axis is WrWD22.m's d/dxt2, not the URDF's."""
    plant, context = make(URDF_3DOF.read_text())
    crane = sum(MASS.values()) - MASS["B31"]
    assert plant.CalcTotalMass(context) == pytest.approx(crane, abs=1e-8)
    two, c2 = make(URDF_2DOF.read_text())
    assert plant.CalcTotalMass(context) == pytest.approx(two.CalcTotalMass(c2), abs=1e-8)
    assert plant.GetBodyByName("tilt_boom").get_mass(context) == pytest.approx(
        MASS["B12"] + MASS["B42"], abs=1e-8
    )
    assert plant.GetBodyByName("payload").get_mass(context) == 0.0
    extension = plant.GetBodyByName("extension")
    cylinder = plant.GetBodyByName("extension_cylinder")
    assert extension.get_mass(context) == MASS["B52"]
    assert cylinder.get_mass(context) == MASS["P22"]
    for q1, q2, xt2 in grid(plant, n=4, m=3):
        pose(plant, context, q1, q2, xt2)
        t1, t2 = q1 + math.pi / 2 + BETA1 + BETA2, q2 + BETA3 + BETA4
        axis = wrwd22(t1, t2, 1.0) - wrwd22(t1, t2, 0.0)  # exact: linear in xt2
        axis /= np.linalg.norm(axis)
        pin = world(plant, context, "extension_barrel_pin")
        np.testing.assert_allclose(
            com(plant, context, extension), pin + (0.041 + xt2 + 0.56802906) * axis, atol=1e-6
        )
        np.testing.assert_allclose(
            com(plant, context, cylinder), pin + 0.62192523 * axis, atol=1e-6
        )
        np.testing.assert_allclose(
            world(plant, context, "extension_rod_pin"), pin + (1.241 + xt2) * axis, atol=1e-6
        )
