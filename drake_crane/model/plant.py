"""The crane's MultibodyPlant, parsed from its model file (``crane.urdf``; by default
``urdf/hiab_xs031.urdf``).

The plant is a continuous-time tree (base welded to the world, lift and tilt
revolute joints). Cylinders are massless two-force members, applied as the
generalized forces ``tau = J_x(q)^T f_c`` (see ``cylinders.py``).
"""

import dataclasses as dc
import logging
import math

from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig

from drake_crane.config import ConfigError, CraneModelConfig, crane_file

# What a crane model must name: the kinematics (``geometry.crane_geometry``), the
# controller's rigid bodies (``loop.build``) and the payload are read by these names.
CRANE_NAMES = {  # (singular, plural): names
    ("body", "bodies"): ("base", "lift_boom", "tilt_boom", "payload"),
    ("joint", "joints"): ("lift_joint", "tilt_joint"),
    ("frame", "frames"): (
        "lift_barrel_pin",
        "lift_rod_pin",
        "tilt_barrel_pin",
        "tilt_rod_pin",
        "tool_point",
    ),
}
# Each revolute joint: (parent, child, the bodies its barrel pin and rod pin sit on).
CRANE_JOINTS = {
    "lift_joint": ("base", "lift_boom", "lift_barrel_pin", "lift_rod_pin"),
    "tilt_joint": ("lift_boom", "tilt_boom", "tilt_barrel_pin", "tilt_rod_pin"),
}
DEFAULT_CRANE = CraneModelConfig().urdf  # the HIAB XS 031
PLANE_AXIS = (0.0, -1.0, 0.0)  # joint axes: angles about -y turn x towards z (geometry.py)


def add_crane(plant: MultibodyPlant, urdf: str = DEFAULT_CRANE):
    """Parse the crane model ``urdf`` (``crane.urdf``) into ``plant``, weld its base to the
    world and check that it is a crane this package can control; ``ConfigError`` says what
    is missing or wrong, naming the field."""
    field = f"crane.urdf = {urdf!r}"
    try:
        models = Parser(plant).AddModels(str(crane_file(urdf)))
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ConfigError(f"{field}: Drake cannot parse it: {first}") from None
    if len(models) != 1:
        raise ConfigError(f"{field}: must hold one model, holds {len(models)}")
    (model,) = models
    has = {"body": plant.HasBodyNamed, "joint": plant.HasJointNamed, "frame": plant.HasFrameNamed}
    for (kind, kinds), names in CRANE_NAMES.items():
        missing = [n for n in names if not has[kind](n, model)]
        if missing:
            raise ConfigError(
                f"{field}: no {kind} named {', '.join(missing)} "
                f"(a crane model names the {kinds} {', '.join(names)})"
            )
    _check_chain(plant, model, field)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    return model


def _check_chain(plant, model, field):
    """Two revolute joints about -y in series (base, lift boom, tilt boom), the pins on the
    bodies each cylinder joins, the tool point and the welded payload on the tilt boom."""
    for name, (parent, child, barrel, rod) in CRANE_JOINTS.items():
        joint = plant.GetJointByName(name, model)
        if joint.type_name() != "revolute":
            raise ConfigError(f"{field}: {name} is {joint.type_name()}, must be revolute")
        bodies = (joint.parent_body().name(), joint.child_body().name())
        if bodies != (parent, child):
            raise ConfigError(f"{field}: {name} joins {bodies}, must join ({parent}, {child})")
        if max(abs(a - b) for a, b in zip(joint.revolute_axis(), PLANE_AXIS)) > 1e-12:
            raise ConfigError(
                f"{field}: {name} axis {tuple(joint.revolute_axis())}: must be (0, -1, 0), "
                "the crane moves in the x-z plane"
            )
        lo, hi = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ConfigError(
                f"{field}: {name} limits [{lo:g}, {hi:g}]: must be finite with lower < upper "
                "(they pick the cylinder's operating branch)"
            )
        R = joint.frame_on_parent().GetFixedPoseInBodyFrame().rotation().matrix()
        if abs(R[1, 1] - 1.0) > 1e-12:
            raise ConfigError(f"{field}: {name} origin rpy: only a pitch (about y) is allowed")
        for pin, body in ((barrel, parent), (rod, child)):
            on = plant.GetFrameByName(pin, model).body().name()
            if on != body:
                raise ConfigError(f"{field}: {pin} is on {on}, must be on {body}")
    on = plant.GetFrameByName("tool_point", model).body().name()
    if on != "tilt_boom":
        raise ConfigError(f"{field}: tool_point is on {on}, must be on tilt_boom")
    for index in plant.GetJointIndices(model):
        joint = plant.get_joint(index)
        if joint.child_body().name() == "base":
            raise ConfigError(f"{field}: {joint.name()} holds base; base is welded to the world")
        if joint.name() not in CRANE_JOINTS and joint.type_name() != "weld":
            raise ConfigError(
                f"{field}: {joint.name()} is {joint.type_name()}; besides lift_joint and "
                "tilt_joint every joint must be fixed (the crane has two degrees of freedom)"
            )
    welded = {b.name() for b in plant.GetBodiesWeldedTo(plant.GetBodyByName("tilt_boom", model))}
    if "payload" not in welded:
        raise ConfigError(f"{field}: payload must be welded (a fixed joint) to tilt_boom")


def set_payload(plant: MultibodyPlant, context, mass_kg: float):
    """Give the payload body a point mass at the tool point (a context parameter)."""
    plant.GetBodyByName("payload").SetMass(context, mass_kg)


class _JointLimitNotice(logging.Filter):
    """Drops Drake's notice that a continuous plant ignores this crane's joint limits.

    The URDF's limits only document the joints' range and pick the closed-form
    kinematics' branch; the cylinders' end stops bound the motion. Drake
    prepares the notice in ``Finalize`` and logs it the first time a
    computation would have needed the limits (the reaction forces that the
    power-flow recorder reads), so the filter stays on Drake's logger; it
    drops only the notice that names these two joints.
    """

    def filter(self, record):
        message = record.getMessage()
        return not (
            "does not handle joint limits" in message
            and message.endswith("'lift_joint', 'tilt_joint'")
        )


_NOTICE = _JointLimitNotice()


def make_plant(builder=None, scene_graph=False, urdf=DEFAULT_CRANE):
    """A finalized continuous-time plant of the crane model ``urdf`` (``crane.urdf``; alone,
    or added to ``builder``).

    ``scene_graph``: also add a ``SceneGraph`` with the crane's geometry (for
    a visualizer). The crane has no collision geometry, so the dynamics do
    not need one, and leaving it out spares every integrator stage its
    cache invalidation (about 0.5 us of the 5 us a stage's state change costs).
    """
    if builder is None or not scene_graph:
        plant = MultibodyPlant(time_step=0.0)
        scene_graph = None
        if builder is not None:
            builder.AddSystem(plant)
    else:
        plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
    plant.set_name("crane_plant")
    add_crane(plant, urdf)
    logging.getLogger("drake").addFilter(_NOTICE)  # once: a logger holds a filter once
    plant.Finalize()
    return plant, scene_graph


@dc.dataclass(frozen=True)
class BodyParams:
    """Planar rigid-body parameters in the body frame (x, z, about -y).

    ``mass``, ``com`` (x, z) and ``inertia`` about the frame origin.
    """

    mass: float
    com: tuple
    inertia: float

    def scaled(self, s: float) -> "BodyParams":
        return BodyParams(self.mass * s, self.com, self.inertia * s)

    @property
    def theta(self):
        """The inertial parameters ``(m, m c_x, m c_z, I_o)``, in which dynamics is linear."""
        return (self.mass, self.mass * self.com[0], self.mass * self.com[1], self.inertia)


def boom_params(plant: MultibodyPlant, context, boom: str) -> BodyParams:
    """The composite planar inertia of ``boom`` and every body welded to it (the payload, and
    whatever else a crane model welds on: a rotator, hoses, an extension), about the boom's
    origin: the rigid body the controller's model moves."""
    body = plant.GetBodyByName(boom)
    welded = sorted(b.index() for b in plant.GetBodiesWeldedTo(body) if b.index() != body.index())
    M = plant.CalcSpatialInertia(context, body.body_frame(), [body.index(), *welded])
    com = M.get_com()
    # Rotational inertia about the frame origin, about the y axis.
    Iyy = M.CalcRotationalInertia().get_moments()[1]
    return BodyParams(M.get_mass(), (float(com[0]), float(com[2])), float(Iyy))
