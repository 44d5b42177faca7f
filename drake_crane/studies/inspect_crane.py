"""What the package reads from a crane model (``drake-crane inspect``).

Someone adding their own crane (``crane.urdf``) sees here what the plant, the
closed-form kinematics and the controller's model took from the file: each
boom's rigid body (everything welded to it, the payload at zero), the pivots
and arms, each cylinder's levers and the joint range its stroke allows, the
tool point's workspace over the usable strokes (what the pins allow of the
stroke, less ``trajectory.stroke_margin`` at each end, as a path is checked),
and whether the configured path fits.
"""

import math

import numpy as np

from drake_crane.config import ConfigError, CraneConfig, crane_file, validate
from drake_crane.control.references import make_path
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.plant import boom_params, make_plant

GRID = 41  # positions per joint when the workspace of a 2-joint crane is sampled
GRID_POINTS = 41 * 41  # at most this many poses for a longer chain (15 per joint for 3)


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
    for joint in g.joints:
        b = boom_params(plant, ctx, joint.child)
        bodies[joint.child] = {
            "mass_kg": b.mass,
            "com_m": _floats(b.com),
            "inertia_kg_m2": b.inertia,
        }
    margin = config.trajectory.stroke_margin
    grid = GRID if len(g.joints) <= 2 else max(2, int(round(GRID_POINTS ** (1 / len(g.joints)))))
    cylinders, ranges = {}, []
    for joint in g.joints:
        link = joint.cylinder
        usable = link.usable_range(margin)  # as a path is checked (``ToolPath.check_point``)
        ranges.append([link.joint_angle(x) for x in np.linspace(*usable, grid)])
        cylinders[link.name] = {
            "joint": joint.kind,
            "barrel_lever_m": link.barrel_length,
            "rod_lever_m": link.rod_length,
            "dead_length_m": link.dead_length,
            "stroke_m": link.stroke,
            "usable_stroke_m": _floats(usable),
            "joint_range_rad": _floats(sorted((ranges[-1][0], ranges[-1][-1]))),  # usable
        }
    poses = np.array(np.meshgrid(*ranges, indexing="ij")).reshape(len(ranges), -1).T
    tool = np.array([g.tool_position(*q) for q in poses])
    try:
        make_path(g, config.trajectory)
        fits, why = True, None
    except ConfigError as e:
        fits, why = False, str(e)
    arms = [math.hypot(*j.pivot) for j in g.joints[1:]] + [math.hypot(*g.tool_point)]
    return {
        "file": str(crane_file(config.crane.urdf).resolve()),
        "rated_payload_kg": config.crane.rated_payload_kg,
        "bodies": bodies,
        "lift_pivot_m": _floats(g.joints[0].pivot),
        "joints": [
            {
                "name": f"{j.name}_joint",
                "kind": j.kind,
                "parent": j.parent,
                "child": j.child,
                "origin_m": _floats(j.pivot),
                "angle_rad": j.angle,
                "cylinder": j.name,
            }
            for j in g.joints
        ],
        "arms_m": {j.child: arm for j, arm in zip(g.joints, arms)},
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
    lines = [f"crane: {r['file']} (rated payload {r['rated_payload_kg']:g} kg)"]
    joints = r["joints"]
    for k, j in enumerate(joints):
        child = j["child"]
        last = k == len(joints) - 1
        to = "the tool point" if last else f"the {joints[k + 1]['cylinder']} pivot"
        what = " (no payload)" if last else ""
        where = f", pivot ({j['origin_m'][0]:.3f}, {j['origin_m'][1]:.3f}) m" if k == 0 else ""
        lines.append(
            f"{child.replace('_', ' ')}: {b[child]['mass_kg']:.1f} kg with what is welded to it"
            f"{what}{where}, {a[child]:.3f} m to {to}"
            + ("" if j["kind"] == "revolute" else f" ({j['name']} prismatic)")
        )
    for name, c in r["cylinders"].items():
        lo, hi = c["joint_range_rad"]
        if c["joint"] == "prismatic":
            lines.append(
                f"{name} cylinder: along its joint, pins {c['dead_length_m']:.3f} m apart "
                f"retracted, stroke {c['stroke_m']:.3f} m (usable {c['usable_stroke_m'][0]:.4f}"
                f" to {c['usable_stroke_m'][1]:.4f} m): {name} joint {lo:.3f} to {hi:.3f} m"
            )
            continue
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
