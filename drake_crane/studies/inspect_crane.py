"""What the package reads from a crane model (``drake-crane inspect``).

Someone adding their own crane (``crane.urdf``) sees here what the plant, the
closed-form kinematics and the controller's model took from the file: each
boom's rigid body (everything welded to it, the payload at zero), the pivots
and arms, each cylinder's levers and the joint range its stroke allows, the
tool point's workspace over the usable strokes (what the pins allow of the
stroke, less ``trajectory.stroke_margin`` at each end, as a path is checked),
and whether the configured path fits.
"""

import numpy as np

from drake_crane.config import ConfigError, CraneConfig, crane_file, validate
from drake_crane.control.references import make_path
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.plant import boom_params, make_plant

GRID = 41  # piston positions per cylinder when the workspace is sampled


def _floats(values):
    """``values`` as a list of Python floats (JSON-ready)."""
    return [float(v) for v in values]


def inspect_crane(config: CraneConfig) -> dict:
    """The crane of ``config`` as the package reads it (JSON-ready, SI units)."""
    validate(config)
    plant = make_plant(urdf=config.crane.urdf)[0]
    g = crane_geometry(plant, config)
    ctx = plant.CreateDefaultContext()  # the payload's mass is 0 until a run sets it
    bodies = {}
    for boom in ("lift_boom", "tilt_boom"):
        b = boom_params(plant, ctx, boom)
        bodies[boom] = {"mass_kg": b.mass, "com_m": _floats(b.com), "inertia_kg_m2": b.inertia}
    margin = config.trajectory.stroke_margin
    cylinders, ranges = {}, []
    for link in g.cylinders:
        usable = link.usable_range(margin)  # as a path is checked (``ToolPath.check_point``)
        ranges.append([link.joint_angle(x) for x in np.linspace(*usable, GRID)])
        cylinders[link.name] = {
            "barrel_lever_m": link.barrel_length,
            "rod_lever_m": link.rod_length,
            "dead_length_m": link.dead_length,
            "stroke_m": link.stroke,
            "usable_stroke_m": _floats(usable),
            "joint_range_rad": _floats(sorted((ranges[-1][0], ranges[-1][-1]))),  # usable
        }
    tool = np.array([g.tool_position(q1, q2) for q1 in ranges[0] for q2 in ranges[1]])
    try:
        make_path(g, config.trajectory)
        fits, why = True, None
    except ConfigError as e:
        fits, why = False, str(e)
    return {
        "file": str(crane_file(config.crane.urdf).resolve()),
        "rated_payload_kg": config.crane.rated_payload_kg,
        "bodies": bodies,
        "lift_pivot_m": _floats(g.lift_pivot),
        "arms_m": {"lift_boom": g.arms[0], "tilt_boom": g.arms[1]},
        "cylinders": cylinders,
        "workspace_box_m": {
            "stroke_margin_m": margin,
            "x": _floats((tool[:, 0].min(), tool[:, 0].max())),
            "z": _floats((tool[:, 1].min(), tool[:, 1].max())),
        },
        "path": {"kind": config.trajectory.name, "fits": fits, "message": why},
    }


def format_inspection(r: dict) -> str:
    """``inspect_crane``'s result as lines of text."""
    b, a, w = r["bodies"], r["arms_m"], r["workspace_box_m"]
    lines = [
        f"crane: {r['file']} (rated payload {r['rated_payload_kg']:g} kg)",
        f"lift boom: {b['lift_boom']['mass_kg']:.1f} kg with what is welded to it, pivot "
        f"({r['lift_pivot_m'][0]:.3f}, {r['lift_pivot_m'][1]:.3f}) m, "
        f"{a['lift_boom']:.3f} m to the tilt pivot",
        f"tilt boom: {b['tilt_boom']['mass_kg']:.1f} kg with what is welded to it (no payload), "
        f"{a['tilt_boom']:.3f} m to the tool point",
    ]
    for name, c in r["cylinders"].items():
        lo, hi = c["joint_range_rad"]
        lines.append(
            f"{name} cylinder: levers {c['barrel_lever_m']:.3f} and {c['rod_lever_m']:.3f} m, "
            f"dead length {c['dead_length_m']:.3f} m, stroke {c['stroke_m']:.3f} m "
            f"(usable {c['usable_stroke_m'][0]:.4f} to {c['usable_stroke_m'][1]:.4f} m): "
            f"{name} joint {lo:.3f} to {hi:.3f} rad"
        )
    lines.append(
        f"tool point bounding box over the usable strokes (margin {w['stroke_margin_m']:g} m): "
        f"x {w['x'][0]:.3f} to {w['x'][1]:.3f} m, z {w['z'][0]:.3f} to {w['z'][1]:.3f} m"
    )
    p = r["path"]
    lines.append(
        f"path ({p['kind']}): " + ("fits" if p["fits"] else f"does not fit: {p['message']}")
    )
    return "\n".join(lines)
