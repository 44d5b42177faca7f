"""The crane's MultibodyPlant, parsed from ``urdf/hiab_xs031.urdf``.

The plant is a continuous-time tree (base welded to the world, lift and tilt
revolute joints). Cylinders are massless two-force members, applied as the
generalized forces ``tau = J_x(q)^T f_c`` (see ``cylinders.py``).
"""

import dataclasses as dc
import logging
from pathlib import Path

from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig

# ``drake_crane/urdf`` links to the repository's ``urdf/``; wheels ship a copy.
URDF = Path(__file__).resolve().parent / "urdf" / "hiab_xs031.urdf"


def add_crane(plant: MultibodyPlant):
    """Parse the crane into ``plant`` and weld its base to the world."""
    (model,) = Parser(plant).AddModels(str(URDF))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    return model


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


def make_plant(builder=None, scene_graph=False):
    """A finalized continuous-time crane plant (alone, or added to ``builder``).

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
    add_crane(plant)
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


def body_params(plant: MultibodyPlant, context, body_names) -> BodyParams:
    """The composite planar inertia of welded bodies, about the first body's origin."""
    frame = plant.GetBodyByName(body_names[0]).body_frame()
    M = plant.CalcSpatialInertia(
        context, frame, [plant.GetBodyByName(n).index() for n in body_names]
    )
    com = M.get_com()
    # Rotational inertia about the frame origin, about the y axis.
    Iyy = M.CalcRotationalInertia().get_moments()[1]
    return BodyParams(M.get_mass(), (float(com[0]), float(com[2])), float(Iyy))
