"""Another crane from its model file (``crane.urdf``): the shipped crane with its extension
run out, made here by editing the shipped URDF. Its kinematics, the controller's rigid bodies
and the closed loop follow from the file alone; a file the package cannot control is one line
naming the field and what is wrong."""

import concurrent.futures as cf
import logging
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from drake_crane.cli.main import main
from drake_crane.config import CRANES_DIR, ConfigError, CraneConfig
from drake_crane.loop.metrics import summary
from drake_crane.loop.run import simulate
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.plant import boom_params, make_plant, set_payload
from drake_crane.verification.checks import verify

REPO = Path(__file__).resolve().parents[1]

OUT_M = 0.5  # the extension run out along the tool point's arm [m]
EXTENSION_KG = 16.0  # a welded extension body at the middle of the run-out [kg]
# The rectangle moved out with the reach (the shipped one is x in [2.2, 3.3]).
CORNERS = [[2.6, 0.2], [3.7, 0.2], [3.7, 1.4], [2.6, 1.4]]


def _xyz(element, key="xyz"):
    return np.array([float(v) for v in element.get(key).split()])


def _set_xyz(element, value):
    element.set("xyz", " ".join(f"{v:.17g}" for v in value))


def extended_crane(path, edit=None):
    """Write the shipped crane with its tool point (and payload) ``OUT_M`` further out along
    the tool arm, and an ``EXTENSION_KG`` body welded halfway out; ``edit(root)`` may break
    it further. Returns the tool point and the extension's position in the tilt-boom frame."""
    tree = ET.parse(CRANES_DIR / "hiab_xs031.urdf")
    root = tree.getroot()
    tool_frame = root.find("frame[@name='tool_point']")
    tool = _xyz(tool_frame)
    new_tool = tool * (1 + OUT_M / np.linalg.norm(tool[[0, 2]]))
    _set_xyz(tool_frame, new_tool)
    _set_xyz(root.find("joint[@name='payload_weld']/origin"), new_tool)
    at = 0.5 * (tool + new_tool)
    root.append(
        ET.fromstring(
            f'<link name="extension"><inertial><mass value="{EXTENSION_KG}"/>'
            '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'
            f'<visual><origin rpy="0 {-math.atan2(tool[2], tool[0]):.17g} 0"/>'
            '<geometry><box size="0.5 0.1 0.1"/></geometry></visual></link>'
        )
    )
    joint = ET.fromstring(
        '<joint name="extension_weld" type="fixed"><parent link="tilt_boom"/>'
        '<child link="extension"/><origin xyz="0 0 0"/></joint>'
    )
    _set_xyz(joint.find("origin"), at)
    root.append(joint)
    if edit is not None:
        edit(root)
    tree.write(path)
    return new_tool, at


@pytest.fixture(scope="module")
def crane(tmp_path_factory):
    """``(configure, plant, tool point, extension position)``: ``configure(**fields)`` gives a
    fresh configuration of the extended crane on the moved rectangle."""
    path = tmp_path_factory.mktemp("crane") / "extended.urdf"
    tool, at = extended_crane(path)

    def configure(**fields):
        config = CraneConfig(**fields)
        config.crane.urdf = str(path)
        config.trajectory.corners = CORNERS
        return config

    plant = make_plant(urdf=str(path))[0]
    return configure, plant, tool, at


def test_the_kinematics_are_read_from_the_file(crane):
    """The closed-form tool point of the new crane is where Drake's own kinematics put it, and
    further out than the shipped crane's by the run-out."""
    configure, plant, tool, _ = crane
    config = configure()
    g = crane_geometry(plant, config)
    shipped = crane_geometry(make_plant()[0], CraneConfig())
    assert math.hypot(*g.tool_point) - math.hypot(*shipped.tool_point) == pytest.approx(OUT_M)
    ctx = plant.CreateDefaultContext()
    frame = plant.GetFrameByName("tool_point")
    rng = np.random.default_rng(7)
    for q in rng.uniform([-2.4, -2.6], [-0.5, 0.0], size=(20, 2)):
        plant.SetPositions(ctx, q)
        p = plant.CalcPointsPositions(ctx, frame, np.zeros(3), plant.world_frame())[:, 0]
        np.testing.assert_allclose(g.tool_position(*q), p[[0, 2]], atol=1e-12)


def test_the_controller_rigid_bodies_hold_everything_welded_on(crane):
    """The tilt boom the controller moves carries the extension and the payload: its mass and
    centre of mass are the hand sums over the file's three bodies."""
    _, plant, tool, at = crane
    ctx = plant.CreateDefaultContext()
    set_payload(plant, ctx, 200.0)
    boom = plant.GetBodyByName("tilt_boom")
    m_boom, c_boom = boom.default_mass(), boom.default_com()
    body = boom_params(plant, ctx, "tilt_boom")
    masses = [m_boom, EXTENSION_KG, 200.0]
    com = sum(m * p for m, p in zip(masses, [c_boom, at, tool])) / sum(masses)
    assert body.mass == pytest.approx(sum(masses), rel=1e-14)
    np.testing.assert_allclose(body.com, com[[0, 2]], rtol=1e-13)


@pytest.mark.parametrize("mode", ["ideal", "realistic"])
def test_the_closed_loop_tracks_the_new_crane(crane, mode):
    """The same controller, its model read from the new file, tracks the moved rectangle."""
    config = crane[0](mode=mode)
    config.simulation.stop_time = 3.0
    r = simulate(config)
    s = summary(r)
    errors = [c["max_abs_error_m"] for c in s["cylinders"]]
    assert max(errors) < (1e-6 if mode == "ideal" else 3e-4), errors  # 0.16 um, 0.093 mm here
    assert s["health"]["healthy"]


def test_the_shipped_crane_cannot_follow_that_rectangle(crane):
    """What the new crane tracks is out of the shipped one's stroke: the file decides."""
    config = CraneConfig()
    config.trajectory.corners = CORNERS
    with pytest.raises(ConfigError, match="outside the usable stroke"):
        simulate(config)


def test_the_stability_checks_pass_on_the_new_crane(crane):
    config = crane[0](mode="ideal")
    config.simulation.stop_time = 2.0
    assert verify(config).report.passed


def _drop(name):
    return lambda root: root.remove(root.find(f"*[@name='{name}']"))


def _set(path, key, value):
    return lambda root: root.find(path).set(key, value)


def _unweld_payload(root):
    root.find("joint[@name='payload_weld']").set("type", "revolute")
    root.find("joint[@name='payload_weld']").append(ET.fromstring('<axis xyz="0 1 0"/>'))


def _telescope(name):
    """The payload on a prismatic joint ``name`` along the tilt boom, with no pins."""

    def edit(root):
        joint = root.find("joint[@name='payload_weld']")
        joint.set("type", "prismatic")
        joint.set("name", name)
        joint.append(ET.fromstring('<axis xyz="1 0 0"/>'))
        joint.append(ET.fromstring('<limit lower="0" upper="0.5" effort="1"/>'))

    return edit


BROKEN = {
    "no tool point": (_drop("tool_point"), "no frame named tool_point"),
    "no tilt joint": (_drop("tilt_joint"), "tool_point is on tilt_boom, must be on lift_boom"),
    "a prismatic joint with no cylinder": (
        _set("joint[@name='payload_weld']", "type", "prismatic"),
        "prismatic joint 'payload_weld': a moving joint is named <cylinder>_joint",
    ),
    "a telescope with no pins": (
        _telescope("extension_joint"),
        "prismatic joint extension_joint has no cylinder: it needs the frames "
        "extension_barrel_pin on tilt_boom and extension_rod_pin on payload "
        "(no extension_barrel_pin)",
    ),
    "a telescope with no cylinder": (
        _telescope("telescope_joint"),
        "joint telescope_joint has no cylinder: hydraulics has none named telescope",
    ),
    "a prismatic lift": (
        _set("joint[@name='lift_joint']", "type", "prismatic"),
        "lift_joint (prismatic) axis (0, -1, 0): must lie in the x-z plane",
    ),
    "an axis out of the plane": (
        _set("joint[@name='tilt_joint']/axis", "xyz", "0 0 1"),
        "tilt_joint axis",
    ),
    "a rolled joint frame": (
        _set("joint[@name='lift_joint']/origin", "rpy", "0.1 -1.95 0"),
        "only a pitch",
    ),
    "a rod pin on the wrong body": (
        _set("frame[@name='lift_rod_pin']", "link", "base"),
        "lift_rod_pin is on base, must be on lift_boom",
    ),
    "a payload on nothing": (_drop("payload_weld"), "payload must be welded"),
    "a payload that swings": (_unweld_payload, "revolute joint 'payload_weld': a moving joint"),
    "a base on a joint": (
        lambda root: root.append(
            ET.fromstring(
                '<joint name="to_world" type="fixed"><parent link="world"/>'
                '<child link="base"/></joint>'
            )
        ),
        "to_world holds base",
    ),
    "a joint without limits": (
        lambda root: root.find("joint[@name='tilt_joint']").remove(
            root.find("joint[@name='tilt_joint']/limit")
        ),
        "joint 'tilt_joint': no <limit>: must have finite limits lower < upper",
    ),
}
LIFT_MASS = "link[@name='lift_boom']/inertial/mass"
TILT_INERTIA = "link[@name='tilt_boom']/inertial/inertia"
LIFT_LIMIT = "joint[@name='lift_joint']/limit"
FREE_LINK = (
    '<link name="extra"><inertial><mass value="1"/>'
    '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
)


def _append(*elements):
    return lambda root: [root.append(ET.fromstring(e)) for e in elements]


def _mesh(filename):
    """The payload drawn by a mesh file instead of a box."""

    def edit(root):
        geometry = root.find("link[@name='payload']/visual/geometry")
        geometry.remove(geometry[0])
        geometry.append(ET.fromstring(f'<mesh filename="{filename}"/>'))

    return edit


# Files Drake accepts with a warning, aborts on, or builds into a plant of the wrong size;
# each is refused before Drake parses it (or before the plant is finalized).
UNPHYSICAL = {
    "a boom of negative mass": (
        _set(LIFT_MASS, "value", "-1"),
        "link 'lift_boom': mass -1 kg: must be > 0",
    ),
    "a massless boom": (_set(LIFT_MASS, "value", "0"), "link 'lift_boom': mass 0 kg: must be > 0"),
    "a boom of subnormal mass": (  # Drake cannot take its inertia per unit mass
        _set(LIFT_MASS, "value", "2.2e-311"),
        "link 'lift_boom': mass 2.2e-311 kg: must be > 0 (at least 1e-15)",
    ),
    "a negative mass beside a Drake extension tag": (  # an undeclared drake: prefix, as Drake reads
        lambda root: (
            root.find(LIFT_MASS).set("value", "-1"),
            root.find("link[@name='payload']").append(ET.Element("drake:rotor_inertia", value="0")),
        ),
        "link 'lift_boom': mass -1 kg: must be > 0",
    ),
    "a body without inertia": (
        lambda root: root.find("link[@name='extension']").remove(
            root.find("link[@name='extension']/inertial")
        ),
        "link 'extension': no <inertial>: must have a mass > 0 kg",
    ),
    "an inertia not positive definite": (
        _set(TILT_INERTIA, "ixx", "-3.3"),
        "link 'tilt_boom': rotational inertia: principal moments",
    ),
    "an inertia against the triangle inequality": (
        _set(TILT_INERTIA, "ixx", "100"),
        "must satisfy the triangle inequality",
    ),
    "an infinite inertia": (_set(TILT_INERTIA, "iyy", "1e999"), "link 'tilt_boom': inertia iyy"),
    "a payload with inertia but no mass": (
        _set("link[@name='payload']/inertial/inertia", "ixx", "1"),
        "link 'payload': mass 0 kg with a rotational inertia",
    ),
    "inverted limits": (
        lambda root: root.find(LIFT_LIMIT).attrib.update(lower="-0.3", upper="-2.6"),
        "joint 'lift_joint': limits [-0.3, -2.6] rad: must be finite with lower < upper",
    ),
    "equal limits": (
        lambda root: root.find(LIFT_LIMIT).attrib.update(lower="-1", upper="-1"),
        "joint 'lift_joint': limits [-1, -1] rad: must be finite with lower < upper",
    ),
    "a NaN limit": (_set(LIFT_LIMIT, "lower", "nan"), "joint 'lift_joint': limits [nan, -0.3]"),
    "an infinite limit": (
        _set(LIFT_LIMIT, "upper", "inf"),
        "joint 'lift_joint': limits [-2.6, inf]",
    ),
    "a negative velocity limit": (
        _set(LIFT_LIMIT, "velocity", "-2"),
        "joint 'lift_joint': velocity limit -2: must be a finite number >= 0",
    ),
    "a free-floating link": (
        _append(FREE_LINK),
        "link 'extra' hangs on no joint (it would float free)",
    ),
    "a link welded to the world": (
        _append(
            FREE_LINK,
            '<joint name="extra_weld" type="fixed"><parent link="world"/>'
            '<child link="extra"/></joint>',
        ),
        "joint 'extra_weld' hangs 'extra' on the world",
    ),
    "a missing mesh": (_mesh("nope.obj"), "link 'payload': mesh 'nope.obj'"),
    "a mesh that is a directory": (_mesh("."), "link 'payload': mesh '.'"),
    "a mesh in an unknown package": (
        _mesh("package://nowhere/x.obj"),
        "link 'payload': mesh 'package://nowhere/x.obj'",
    ),
}
BROKEN.update(UNPHYSICAL)


def _drake_said(caplog):
    """What Drake logged (its warnings, Meshcat's INFO line)."""
    return [r.getMessage() for r in caplog.records if r.name == "drake"]


@pytest.mark.parametrize("case", BROKEN, ids=list(BROKEN))
def test_a_crane_this_package_cannot_control_is_one_line(case, tmp_path, capsys, caplog):
    caplog.set_level(logging.INFO, logger="drake")
    edit, words = BROKEN[case]
    path = tmp_path / "broken.urdf"
    extended_crane(path, edit)
    (tmp_path / "c.yaml").write_text(f"crane: {{urdf: {path}}}\n")
    out = tmp_path / "out"
    argv = ["simulate", "--config", str(tmp_path / "c.yaml"), "--stop-time", "0.1"]
    assert main([*argv, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"drake-crane: error: crane.urdf = '{path}': ")
    assert words in err[0], err[0]
    assert captured.out == "" and not out.exists()
    assert _drake_said(caplog) == []  # refused before Drake could warn about it


# Every command that reads a crane file, with the arguments that would make it write.
READERS = {
    "simulate": "simulate --stop-time 0.1 --out {d}/out",
    "verify": "verify --stop-time 0.1 --out {d}/out",
    "animate": "animate --stop-time 0.1 --out {d}/run.html --png {d}/frame.png",
    "robustness": "robustness --tf 2.5 --stop-time 0.1 --jobs 1",
    "reproduce": "reproduce --stop-time 0.1 --jobs 1 --out {d}/out",
    "diagram": "diagram --out {d}/crane.svg",
    "inspect": "inspect --json",
}
SAMPLE = ("a boom of negative mass", "inverted limits", "a free-floating link", "a missing mesh")


@pytest.mark.parametrize("command", READERS)
@pytest.mark.parametrize("case", SAMPLE)
def test_every_command_refuses_the_file_alike(command, case, tmp_path, capsys, caplog):
    """The same line from every command, before anything is written or served: no output,
    no lock file, no Meshcat server (its INFO line), no Drake warning."""
    caplog.set_level(logging.INFO, logger="drake")
    edit, words = UNPHYSICAL[case]
    path = tmp_path / "broken.urdf"
    extended_crane(path, edit)
    before = sorted(tmp_path.rglob("*"))
    argv = [*READERS[command].format(d=tmp_path).split(), "--crane", str(path)]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.splitlines()
    assert line.startswith(f"drake-crane: error: crane.urdf = '{path}': ") and words in line
    assert sorted(tmp_path.rglob("*")) == before
    assert _drake_said(caplog) == []


def test_a_sweep_records_each_broken_file_as_a_config_error(tmp_path):
    from drake_crane.studies.sweep import load_spec, read_results, run_sweep  # noqa: PLC0415

    files = {}
    for k, case in enumerate(SAMPLE):
        files[str(tmp_path / f"broken{k}.urdf")] = UNPHYSICAL[case][1]
        extended_crane(tmp_path / f"broken{k}.urdf", UNPHYSICAL[case][0])
    spec = load_spec(
        text=f"set: {{simulation.stop_time: 0.02}}\ngrid: {{crane.urdf: {list(files)}}}\n"
    )
    with cf.ThreadPoolExecutor(2) as ex:
        assert run_sweep(spec, tmp_path / "r.csv", ex) == len(files)
    rows = read_results(tmp_path / "r.csv")
    assert len(rows) == len(files)
    for row in rows:
        assert row["status"] == "config_error", row
        assert files[row["crane.urdf"]] in row["message"], row["message"]


def test_the_refusal_is_one_line_from_a_fresh_process(tmp_path):
    """Drake's warnings and Meshcat's INFO line would reach stderr in a real process too."""
    edit, words = UNPHYSICAL["a boom of negative mass"]
    extended_crane(tmp_path / "broken.urdf", edit)
    for command in ("simulate", "animate"):
        argv = [*READERS[command].format(d=tmp_path).split(), "--crane", "broken.urdf"]
        proc = subprocess.run(
            [sys.executable, "-m", "drake_crane.cli", *argv],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=tmp_path,
            env={**os.environ, "PYTHONPATH": str(REPO)},
        )
        assert proc.returncode == 2 and proc.stdout == ""
        (line,) = proc.stderr.splitlines()
        assert words in line


@pytest.mark.parametrize(
    "text, name, words",
    [
        ("<robot name='x'><link name='base'\n", "cut.urdf", "Drake cannot parse it"),
        ("", "crane.obj", "must be a .urdf file"),
        (None, "absent.urdf", "No such file or directory"),
    ],
)
def test_an_unreadable_model_file_is_one_line(tmp_path, text, name, words):
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    config = CraneConfig()
    config.crane.urdf = str(path)
    with pytest.raises(ConfigError, match=words):
        simulate(config)


def test_the_payload_rating_is_the_cranes(tmp_path, capsys):
    (tmp_path / "c.yaml").write_text("crane: {rated_payload_kg: 300}\npayload_kg: 350\n")
    assert main(["simulate", "--config", str(tmp_path / "c.yaml"), "--stop-time", "0.1"]) == 2
    assert "payload_kg = 350.0: must be in [0, 300] kg" in capsys.readouterr().err


def test_the_crane_flag_overrides_the_file(crane, tmp_path, capsys):
    """``--crane`` sets ``crane.urdf`` over the configuration file's value, in every command
    that selects a run."""
    config = crane[0]()
    (tmp_path / "c.yaml").write_text(
        f"crane: {{urdf: {config.crane.urdf}}}\ntrajectory: {{corners: {CORNERS}}}\n"
    )
    argv = ["simulate", "--config", str(tmp_path / "c.yaml"), "--stop-time", "0.2", "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main([*argv, "--crane", "hiab_xs031.urdf"]) == 2  # the shipped crane: out of stroke
    assert "outside the usable stroke" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["box.obj", "meshes/box.obj", "file://{d}/box.obj", "{d}/box.obj"])
def test_a_mesh_that_exists_is_drawn(name, tmp_path):
    """A mesh beside the file, under it, absolute or ``file://`` passes the check and is what
    Drake itself resolves when a scene graph takes the geometry."""
    from pydrake.systems.framework import DiagramBuilder  # noqa: PLC0415

    obj = "v 0 0 0\nv 0.3 0 0\nv 0 0.3 0\nf 1 2 3\n"
    for where in (tmp_path / "box.obj", tmp_path / "meshes" / "box.obj"):
        where.parent.mkdir(exist_ok=True)
        where.write_text(obj)
    path = tmp_path / "meshed.urdf"
    extended_crane(path, _mesh(name.format(d=tmp_path)))
    assert make_plant(urdf=str(path))[0].num_velocities() == 2
    plant, scene_graph = make_plant(DiagramBuilder(), scene_graph=True, urdf=str(path))
    assert scene_graph.model_inspector().num_geometries() > 0
