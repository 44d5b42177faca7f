"""What a controller plug-in is: a Drake system on the station's ports, and its rest state.

A plug-in's ``prepare(config, station, q0)`` gets the station before it is
finalized (its plant, geometry, valve set-up and cylinder names) and the
joint angles the run starts at, at rest. It returns the controller system
and the chamber pressures the run starts with (``Prepared``).

The system's input ports are named after station outputs (any of them:
``joint_state``, ``<cylinder>_pressures_measured``, ...) or after the
reference's (``desired_piston``, ``desired_tool``); the closed loop connects
each by name. Its outputs: ``<cylinder>_valve_command`` for every cylinder,
``supply_pressure_demand`` where the supply takes a setpoint, and optionally
``command_saturations`` (how many commands it has saturated so far), which
the summary reports; without it, the summary counts the applied commands at
the command limit. Add one: a module with a ``ControllerPlugin`` subclass
decorated with ``@register_controller``.
"""

import dataclasses as dc

from pydrake.systems.framework import System

from drake_crane.config import CraneConfig
from drake_crane.model.plant import set_payload


@dc.dataclass
class Prepared:
    """A controller ready to wire: its ``system`` and each cylinder's ``(p_a, p_b)`` at rest."""

    system: System
    initial_pressures: list


class ControllerPlugin:
    """A controller: its settings (``settings``, a ``config.Settings`` dataclass chosen as
    ``controller``), a ``label`` for tables, and ``prepare``.

    ``certified``: whether ``verify`` can check it (the virtual power flows are
    VDC's stability proof, not any controller's).
    """

    settings = None
    name = ""  # ``settings.name``, set by ``register_controller``
    label = ""
    certified = False
    compiled_law = False  # whether its system runs a compiled law (``simulation.engine``)

    def prepare(self, config: CraneConfig, station, q0) -> Prepared:
        raise NotImplementedError

    def log_fields(self, setup, names) -> tuple:
        """The names of the rows of the system's ``control_log`` output for the cylinders
        ``names``, if it has one (the loop logs it as ``control``); ``()`` for none."""
        return ()


def standstill_forces(config: CraneConfig, station, q0) -> list:
    """Each cylinder's force [N] that holds the crane at rest at ``q0``, with the payload.

    At rest ``J_x,k f_c,k + tau_g,k = 0`` on every joint: Drake's gravity
    generalized forces of the plant, divided by each piston's lever
    ``J_x = dx/dq`` (the cylinder's generalized force is ``J_x f_c``).
    """
    plant = station.plant
    context = plant.CreateDefaultContext()
    set_payload(plant, context, config.payload_kg)
    plant.SetPositions(context, list(q0))
    tau_g = plant.CalcGravityGeneralizedForces(context)
    cylinders = station.geometry.cylinders
    return [-tau_g[k] / cylinders[k].piston(q0[k])[1] for k in range(len(cylinders))]


def rest_pressures(config: CraneConfig, station, q0) -> list:
    """The valve set-up's chamber pressures that carry the standstill forces at ``q0``."""
    setup = station.setup
    forces = standstill_forces(config, station, q0)
    laws = setup.laws(config, forces)
    return [
        setup.initial_pressures(law, f, cyl, config)
        for law, f, (_, cyl) in zip(laws, forces, config.cylinders())
    ]
