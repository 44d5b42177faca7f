"""``drake-crane inspect``: what is read from a crane model, against the URDF's own numbers and
Drake's kinematics."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import strict_json
from test_crane_plugin import CORNERS, EXTENSION_KG, OUT_M, extended_crane

from drake_crane.cli.main import main
from drake_crane.config import CRANES_DIR, CraneConfig
from drake_crane.model.plant import make_plant
from drake_crane.studies.inspect_crane import inspect_crane

URDF = ET.parse(CRANES_DIR / "hiab_xs031.urdf").getroot()


def _urdf(path, key="xyz"):
    return [float(v) for v in URDF.find(path).get(key).split()]


@pytest.fixture(scope="module")
def shipped():
    return inspect_crane(CraneConfig())


def test_bodies_and_arms_are_the_files_numbers(shipped):
    tilt_pivot = _urdf("joint[@name='tilt_joint']/origin")
    tool = _urdf("frame[@name='tool_point']")
    assert shipped["arms_m"]["lift_boom"] == pytest.approx(math.hypot(tilt_pivot[0], tilt_pivot[2]))
    assert shipped["arms_m"]["tilt_boom"] == pytest.approx(math.hypot(tool[0], tool[2]))
    for boom in ("lift_boom", "tilt_boom"):
        (mass,) = _urdf(f"link[@name='{boom}']/inertial/mass", "value")
        assert shipped["bodies"][boom]["mass_kg"] == pytest.approx(mass, rel=1e-12)


def test_joint_ranges_put_the_pistons_at_the_usable_stroke_ends(shipped, config):
    """At each end of a joint range Drake's own pin positions are the usable stroke's end apart,
    plus the dead length."""
    plant = make_plant()[0]
    ctx = plant.CreateDefaultContext()
    world = plant.world_frame()
    for k, name in enumerate(("lift", "tilt")):
        c = shipped["cylinders"][name]
        ends = []
        for q in c["joint_range_rad"]:
            qs = [-1.2, -1.0]
            qs[k] = q
            plant.SetPositions(ctx, qs)
            barrel, rod = (
                plant.CalcPointsPositions(ctx, plant.GetFrameByName(f), np.zeros(3), world)[:, 0]
                for f in (f"{name}_barrel_pin", f"{name}_rod_pin")
            )
            ends.append(np.linalg.norm(rod - barrel) - c["dead_length_m"])
        np.testing.assert_allclose(sorted(ends), c["usable_stroke_m"], atol=1e-12)
        margin = config.trajectory.stroke_margin
        assert c["usable_stroke_m"][0] == margin and c["usable_stroke_m"][1] < c["stroke_m"]


def test_the_box_holds_the_path_and_the_path_fits(shipped):
    box = shipped["workspace_box_m"]
    for x, z in CraneConfig().trajectory.corners:
        assert box["x"][0] < x < box["x"][1] and box["z"][0] < z < box["z"][1]
    assert shipped["path"] == {"kind": "rectangle", "fits": True, "message": None}


def test_another_crane_and_a_path_that_does_not_fit(tmp_path, shipped):
    extended_crane(tmp_path / "ext.urdf")
    config = CraneConfig()
    config.crane.urdf = str(tmp_path / "ext.urdf")
    ext = inspect_crane(config)
    assert ext["arms_m"]["tilt_boom"] - shipped["arms_m"]["tilt_boom"] == pytest.approx(OUT_M)
    extra = ext["bodies"]["tilt_boom"]["mass_kg"] - shipped["bodies"]["tilt_boom"]["mass_kg"]
    assert extra == pytest.approx(EXTENSION_KG)
    assert ext["workspace_box_m"]["x"][1] > shipped["workspace_box_m"]["x"][1] + 0.4
    config = CraneConfig()
    config.trajectory.corners = CORNERS
    path = inspect_crane(config)["path"]
    assert not path["fits"] and "outside the usable stroke" in path["message"]


def test_the_command_prints_text_and_strict_json(tmp_path, capsys):
    assert main(["inspect"]) == 0
    text = capsys.readouterr().out
    assert "path (rectangle): fits" in text and "hiab_xs031.urdf" in text
    assert main(["inspect", "--json"]) == 0
    report = strict_json(capsys.readouterr().out)
    assert set(report) >= {"bodies", "arms_m", "cylinders", "workspace_box_m", "path"}
    assert main(["inspect", "--crane", str(tmp_path / "absent.urdf")]) == 2
    assert "crane.urdf" in capsys.readouterr().err


def test_the_public_api_names_resolve():
    import drake_crane  # noqa: PLC0415

    assert "inspect_crane" in drake_crane.__all__
    for name in drake_crane.__all__:
        assert getattr(drake_crane, name).__name__ == name
