"""The crane's MultibodyPlant, parsed from its model file (``crane.urdf``; by default
``urdf/hiab_xs031.urdf``).

The plant is a continuous-time tree (base welded to the world, lift and tilt
revolute joints). Cylinders are massless two-force members, applied as the
generalized forces ``tau = J_x(q)^T f_c`` (see ``cylinders.py``).
"""

import dataclasses as dc
import logging
import math
import re
from pathlib import Path
from xml.parsers import expat

import numpy as np
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import RotationalInertia

from drake_crane.config import (
    MAX_MAGNITUDE,
    ConfigError,
    CraneModelConfig,
    crane_cylinders,
    crane_file,
    input_file,
    xml_tree,
)

# What a crane model must name: the kinematics (``geometry.crane_geometry``), the
# controller's rigid bodies and the payload are read by these names. Each moving joint is
# ``<c>_joint``, driven by the cylinder ``hydraulics.<c>`` between the frames
# ``<c>_barrel_pin`` (on the joint's parent body) and ``<c>_rod_pin`` (on its child).
CRANE_NAMES = {  # (singular, plural): names
    ("body", "bodies"): ("base", "payload"),
    ("frame", "frames"): ("tool_point",),
}
DEFAULT_CRANE = CraneModelConfig().urdf  # the HIAB XS 031
PLANE_AXIS = (0.0, -1.0, 0.0)  # joint axes: angles about -y turn x towards z (geometry.py)


def add_crane(plant: MultibodyPlant, urdf: str = DEFAULT_CRANE):
    """Parse the crane model ``urdf`` (``crane.urdf``) into ``plant``, weld its base to the
    world and check that it is a crane this package can control; ``ConfigError`` says what
    is missing or wrong, naming the field."""
    field = f"crane.urdf = {urdf!r}"
    path = crane_file(urdf)
    check_model_file(path, field)
    try:
        models = Parser(plant).AddModels(str(path))
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ConfigError(f"{field}: Drake cannot parse it: {first}") from None
    if len(models) != 1:
        raise ConfigError(f"{field}: must hold one model, holds {len(models)}")
    (model,) = models
    has = {"body": plant.HasBodyNamed, "frame": plant.HasFrameNamed}
    for (kind, kinds), names in CRANE_NAMES.items():
        missing = [n for n in names if not has[kind](n, model)]
        if missing:
            raise ConfigError(
                f"{field}: no {kind} named {', '.join(missing)} "
                f"(a crane model names the {kinds} {', '.join(names)})"
            )
    _check_chain(plant, model, field, urdf)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    return model


# [D] The smallest mass > 0 [kg]: Drake keeps a body's inertia per unit mass, which stays
# finite (at most MAX_MAGNITUDE^2) for inertias of at most MAX_MAGNITUDE.
MIN_MASS = 1.0 / MAX_MAGNITUDE
INERTIA_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")  # Drake's RotationalInertia order
PHYSICAL = "positive definite and satisfying the triangle inequality"


def check_model_file(path: Path, field: str) -> None:
    """What Drake would warn about and go on (an unphysical inertia), abort the process on
    (inverted limits) or ignore without a scene graph (a missing mesh), checked in the URDF
    file itself before Drake parses it. A file that is not well-formed XML is left to Drake's
    parser, which says where."""
    data, _ = input_file(path, field)
    try:
        root = xml_tree(data)
    except expat.ExpatError:
        return
    for link in root.findall("link"):
        if link.get("name") != "world":  # Drake's name for the world body
            _check_inertial(link, f"{field}: link {link.get('name')!r}")
            for mesh in link.findall("visual/geometry/mesh") + link.findall(
                "collision/geometry/mesh"
            ):
                _check_mesh(
                    mesh.get("filename", ""), path.parent, f"{field}: link {link.get('name')!r}"
                )
    for joint in root.findall("joint"):
        _check_limits(joint, f"{field}: joint {joint.get('name')!r}")


def _finite(text):
    """``text`` as a finite number of at most ``MAX_MAGNITUDE`` in magnitude (the bound of every
    configuration number), else ``None``."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) and abs(value) <= MAX_MAGNITUDE else None


def _number(element, key, where, unit):
    """``element``'s attribute ``key`` as a ``_finite`` number (URDF's default 0 if absent)."""
    text = element.get(key, "0")
    value = _finite(text)
    if value is None:
        raise ConfigError(
            f"{where} {key} = {text}: must be a finite number (at most {MAX_MAGNITUDE:g} in "
            f"magnitude) [{unit}]"
        )
    return value


def _check_inertial(link, where):
    """A mass > 0 and a rotational inertia about the centre of mass that is positive definite
    and satisfies the triangle inequality (each principal moment at most the sum of the other
    two: Drake's ``CouldBePhysicallyValid``). The payload is a point mass whose mass
    ``payload_kg`` sets at run time: mass >= 0, and no rotational inertia if it is 0."""
    payload = link.get("name") == "payload"
    inertial = link.find("inertial")
    if inertial is None:
        if payload:
            return
        raise ConfigError(
            f"{where}: no <inertial>: must have a mass > 0 kg and a rotational inertia {PHYSICAL}"
        )
    mass_element = inertial.find("mass")
    mass = 0.0 if mass_element is None else _number(mass_element, "value", f"{where}: mass", "kg")
    element = inertial.find("inertia")
    moments = (
        [0.0] * 6
        if element is None
        else [_number(element, k, f"{where}: inertia", "kg m^2") for k in INERTIA_KEYS]
    )
    if payload:
        if not (mass == 0 or mass >= MIN_MASS):
            raise ConfigError(
                f"{where}: mass {mass:g} kg: must be 0 or >= {MIN_MASS:g} (payload_kg sets it "
                "at run time)"
            )
        if not any(moments):
            return  # a point mass
        if mass == 0:
            raise ConfigError(
                f"{where}: mass 0 kg with a rotational inertia: a massless payload "
                "must have none (a point mass; payload_kg sets its mass at run time)"
            )
    elif not mass >= MIN_MASS:
        raise ConfigError(f"{where}: mass {mass:g} kg: must be > 0 (at least {MIN_MASS:g})")
    ixx, iyy, izz, ixy, ixz, iyz = moments
    principal = np.linalg.eigvalsh([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    said = ", ".join(f"{m:.6g}" for m in principal)
    if not principal[0] > 0:
        raise ConfigError(
            f"{where}: rotational inertia: principal moments {said} kg m^2: must "
            "be positive definite (every moment > 0)"
        )
    if not RotationalInertia(*moments).CouldBePhysicallyValid():
        raise ConfigError(
            f"{where}: rotational inertia: principal moments {said} kg m^2: must "
            "satisfy the triangle inequality (each at most the sum of the other two)"
        )


def _check_limits(joint, where):
    """Limits Drake would abort on, and the crane joints' range: where a ``<limit>`` is given,
    velocity and effort are finite and >= 0, and on a revolute or prismatic joint lower and
    upper are finite with lower < upper; the chain's joints (``<c>_joint``) must give them
    (they pick the cylinder's operating branch)."""
    kind = joint.get("type")
    limit = joint.find("limit")
    if limit is None:
        if joint.get("name", "").endswith("_joint"):
            raise ConfigError(
                f"{where}: no <limit>: must have finite limits lower < upper [rad] "
                "(they pick its cylinder's operating branch)"
            )
        return
    for key in ("velocity", "effort"):
        text = limit.get(key, "0")
        value = _finite(text)
        if value is None or value < 0:
            raise ConfigError(f"{where}: {key} limit {text}: must be a finite number >= 0")
    if kind not in ("revolute", "prismatic"):
        return
    texts = [limit.get(key) for key in ("lower", "upper")]
    lo, hi = (_finite(t) for t in texts)
    if lo is None or hi is None or not lo < hi:
        unit = "rad" if kind == "revolute" else "m"
        given = ", ".join("(none)" if t is None else t for t in texts)
        raise ConfigError(
            f"{where}: limits [{given}] {unit}: must be finite with lower < upper "
            "(they pick its cylinder's operating branch)"
        )


def _check_mesh(filename, directory: Path, where):
    """A mesh file that exists: relative to the URDF file, absolute, ``file://`` or in Drake's
    own ``package://drake/``; Drake checks these only when a scene graph takes the geometry."""
    what = f"{where}: mesh {filename!r}"
    scheme, sep, rest = filename.partition("://")
    if not sep:
        path = directory / filename
    elif scheme == "file":
        path = Path(rest)
    elif scheme == "package" and rest.startswith("drake/"):
        path = Path(PackageMap().GetPath("drake")) / rest.removeprefix("drake/")
    else:
        raise ConfigError(
            f"{what}: must be a file path (relative to the URDF file, absolute or "
            "file://) or in package://drake/"
        )
    input_file(path, what if str(path) == filename else f"{what} ({path})", limit=None, read=False)


def _xyz(v):
    return "(" + ", ".join(f"{float(c):g}" for c in v) + ")"


def _check_joint(plant, model, field, joint, parent):
    """One joint of the chain: ``<c>_joint`` on ``parent``, revolute about -y or prismatic in
    the x-z plane, its frame turned about y only, and its cylinder's pins on its two bodies."""
    name, kind = joint.name(), joint.type_name()
    if not name.endswith("_joint"):
        raise ConfigError(
            f"{field}: {kind} joint {name!r}: a moving joint is named <cylinder>_joint, "
            "driven by the cylinder hydraulics.<cylinder>"
        )
    if kind not in ("revolute", "prismatic"):
        raise ConfigError(
            f"{field}: {name} is {kind}: a crane joint is revolute (a cylinder across it) "
            "or prismatic (a cylinder along it)"
        )
    if joint.parent_body().name() != parent:
        raise ConfigError(
            f"{field}: {name} hangs on {joint.parent_body().name()}, must hang on {parent} "
            "(the joints form one serial chain from base)"
        )
    if kind == "revolute":
        if max(abs(a - b) for a, b in zip(joint.revolute_axis(), PLANE_AXIS)) > 1e-12:
            raise ConfigError(
                f"{field}: {name} axis {_xyz(joint.revolute_axis())}: must be (0, -1, 0), "
                "the crane moves in the x-z plane"
            )
    elif abs(joint.translation_axis()[1]) > 1e-12:
        raise ConfigError(
            f"{field}: {name} (prismatic) axis {_xyz(joint.translation_axis())}: must lie in "
            "the x-z plane (y = 0), the crane moves in it"
        )
    R = joint.frame_on_parent().GetFixedPoseInBodyFrame().rotation().matrix()
    if abs(R[1, 1] - 1.0) > 1e-12:
        raise ConfigError(f"{field}: {name} origin rpy: only a pitch (about y) is allowed")
    c = name.removesuffix("_joint")
    pins = ((f"{c}_barrel_pin", parent), (f"{c}_rod_pin", joint.child_body().name()))
    missing = [pin for pin, _ in pins if not plant.HasFrameNamed(pin, model)]
    if missing:
        raise ConfigError(
            f"{field}: {kind} joint {name} has no cylinder: it needs the frames {c}_barrel_pin "
            f"on {parent} and {c}_rod_pin on {joint.child_body().name()} (no {missing[0]})"
        )
    for pin, body in pins:
        on = plant.GetFrameByName(pin, model).body().name()
        if on != body:
            raise ConfigError(f"{field}: {pin} is on {on}, must be on {body}")


def _check_chain(plant, model, field, urdf):
    """One serial chain of revolute and prismatic joints from the base, each driven by its
    cylinder between pins on its two bodies; the tool point and the welded payload on the
    last body; every other joint fixed, and every body hanging from the crane."""
    moving = [
        plant.get_joint(i)
        for i in plant.GetJointIndices(model)
        if plant.get_joint(i).type_name() != "weld"
    ]
    for joint in moving:
        if not joint.name().endswith("_joint"):
            _check_joint(plant, model, field, joint, joint.parent_body().name())
    by_name = {j.name(): j for j in moving}
    chain = [by_name.get(f"{c}_joint") for c in crane_cylinders(urdf)]
    if not moving or None in chain or len(chain) != len(moving):
        raise ConfigError(
            f"{field}: its moving joints ({', '.join(sorted(by_name)) or 'none'}) must form one "
            "serial chain from base"
        )
    parent = "base"
    for joint in chain:
        _check_joint(plant, model, field, joint, parent)
        parent = joint.child_body().name()
    on = plant.GetFrameByName("tool_point", model).body().name()
    if on != parent:
        raise ConfigError(f"{field}: tool_point is on {on}, must be on {parent} (the chain's tip)")
    for index in plant.GetJointIndices(model):
        joint = plant.get_joint(index)
        if joint.child_body().name() == "base":
            raise ConfigError(f"{field}: {joint.name()} holds base; base is welded to the world")
    welded = {b.name() for b in plant.GetBodiesWeldedTo(plant.GetBodyByName(parent, model))}
    if "payload" not in welded:
        raise ConfigError(f"{field}: payload must be welded (a fixed joint) to {parent}")
    holds = {
        plant.get_joint(i).child_body().name(): plant.get_joint(i)
        for i in plant.GetJointIndices(model)
    }
    for name in (plant.get_body(i).name() for i in plant.GetBodyIndices(model)):
        joint = holds.get(name)
        if name == "base":
            continue
        if joint is None:
            raise ConfigError(
                f"{field}: link {name!r} hangs on no joint (it would float free): every link "
                "but base hangs from the crane by a joint (fixed, or one of the chain's)"
            )
        if joint.parent_body().index() == plant.world_body().index():
            raise ConfigError(
                f"{field}: joint {joint.name()!r} hangs {name!r} on the world: every link but "
                "base hangs from the crane (base is welded to the world here)"
            )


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
    drops only the notice that names a crane's chain joints (``<c>_joint``) alone.
    """

    def filter(self, record):
        message = record.getMessage()
        if "does not handle joint limits" not in message:
            return True
        named = re.findall(r"'([^']*)'", message.rsplit(":", 1)[-1])
        return not (named and all(n.endswith("_joint") for n in named))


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
