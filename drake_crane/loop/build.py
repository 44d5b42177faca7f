"""One builder for the closed loop, and one function that runs it.

``build_diagram(config)`` wires the plant, the cylinders' force application,
one chamber-pair system per cylinder (SMIMO) or one 4-way cylinder each, the
spool dynamics (realistic mode), the VDC controller and the rectangle
trajectory, names every system, and logs every signal of interest on the
configured period. ``simulate(config)`` runs it and returns ``Results``.
"""

import dataclasses as dc
import math

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    LogVectorOutput,
)

from drake_crane.config import CYLINDERS, CraneConfig, validate
from drake_crane.control import vdc
from drake_crane.control.controller import IdealVdcController, SampledVdcController, VdcLaw
from drake_crane.control.trajectory import RectanglePath, RectangleTrajectory
from drake_crane.model.cylinders import CylinderForceApplication
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.hydraulics import FourWayCylinder, SmimoChamberPair, held_pressures
from drake_crane.model.plant import body_params, make_plant, set_payload


@dc.dataclass
class Handles:
    """The built diagram and its named subsystems."""

    diagram: object
    plant: object
    scene_graph: object
    geometry: object
    path: object
    trajectory: object
    forces: object
    chambers: list
    controller: object
    plant_model: vdc.ControllerModel
    controller_model: vdc.ControllerModel
    loggers: dict
    q0: tuple


def build_diagram(config: CraneConfig, meshcat=None, extend=None) -> Handles:
    """Build the closed loop for ``config``.

    ``meshcat`` adds a visualizer. ``extend(builder, handles)`` may add
    systems and loggers (into ``handles.loggers``) before the diagram is built;
    ``handles.diagram`` is ``None`` while it runs.
    """
    validate(config)
    builder = DiagramBuilder()
    plant, scene_graph = make_plant(builder)
    h = config.hydraulics
    geometry = crane_geometry(plant, h)
    path = RectanglePath(geometry, config.trajectory)
    trajectory = builder.AddSystem(RectangleTrajectory(path))

    # The plant's own parameters (with the payload) give the exact model; the
    # controller's model carries the configured deliberate errors.
    ctx = plant.CreateDefaultContext()
    lift_body = body_params(plant, ctx, ["lift_boom"])
    set_payload(plant, ctx, config.payload_kg)
    tilt_body = body_params(plant, ctx, ["tilt_boom", "payload"])
    c = config.controller
    if c.model_payload_kg is not None:
        set_payload(plant, ctx, c.model_payload_kg)
    model_tilt_body = body_params(plant, ctx, ["tilt_boom", "payload"])
    exact = dc.replace(
        config,
        controller=dc.replace(
            c,
            model_mass_scale=1.0,
            model_flow_scale=1.0,
            model_payload_kg=None,
            model_bulk_modulus=None,
            model_friction_lift=h.lift.friction,
            model_friction_tilt=h.tilt.friction,
        ),
    )
    plant_model = vdc.controller_model(exact, geometry, lift_body, tilt_body)
    model = vdc.controller_model(config, geometry, lift_body, model_tilt_body)

    # Start at rest at corner 0, holding the load.
    q0 = geometry.joint_angles(path.corners[0])
    f_c0 = vdc.inverse_dynamics(plant_model, q0, (0.0, 0.0), (0.0, 0.0))
    f_model0 = vdc.inverse_dynamics(model, q0, (0.0, 0.0), (0.0, 0.0))
    splits = [vdc.make_split(config, k, f_model0[k]) for k in range(2)]
    law = VdcLaw(config, model, splits)

    forces = builder.AddSystem(CylinderForceApplication(geometry, h))
    builder.Connect(plant.get_state_output_port(), forces.GetInputPort("plant_state"))
    builder.Connect(
        forces.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port()
    )
    chambers = []
    n = 4 if config.valve == "smimo" else 2
    limits = [math.inf] * n
    if config.faults.stuck_valve != "":
        limits[int(config.faults.stuck_valve)] = config.faults.stuck_valve_limit
    spool = h.spool if config.mode == "realistic" else None
    for k, (name, cyl, _, _) in enumerate(config.cylinders()):
        valve = dict(
            faults=config.faults, spool=spool, opening_limits=limits[k * n // 2 : (k + 1) * n // 2]
        )
        if config.valve == "smimo":
            p_init = splits[k].split(f_c0[k], 0.0, cyl)
            system = SmimoChamberPair(f"{name}_chamber_pair", cyl, h, p_init, **valve)
        else:
            p_init = held_pressures(f_c0[k], cyl, h)
            system = FourWayCylinder(f"{name}_four_way_cylinder", cyl, h, p_init, **valve)
        system = builder.AddSystem(system)
        chambers.append(system)
        builder.Connect(
            forces.GetOutputPort(f"{name}_piston_state"), system.GetInputPort("piston_state")
        )
        builder.Connect(
            system.GetOutputPort("pressure_force"), forces.GetInputPort(f"{name}_pressure_force")
        )

    duration = config.simulation.duration(config.trajectory.t_f)
    if config.mode == "ideal":
        controller = builder.AddSystem(IdealVdcController(law))
    else:
        controller = builder.AddSystem(SampledVdcController(law, config, duration))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("plant_state"))
    builder.Connect(
        trajectory.GetOutputPort("desired_piston"), controller.GetInputPort("desired_piston")
    )
    for name, system in zip(CYLINDERS, chambers):
        builder.Connect(
            system.GetOutputPort("pressures"), controller.GetInputPort(f"{name}_pressures")
        )

    for name, system in zip(CYLINDERS, chambers):
        builder.Connect(
            controller.GetOutputPort(f"{name}_valve_command"), system.GetInputPort("valve_command")
        )
    builder.Connect(
        chambers[0].GetOutputPort("supply_pressure"), controller.GetInputPort("supply_pressure")
    )

    period = config.simulation.log_period
    loggers = {}

    def log(name, port):
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger

    log("plant_state", plant.get_state_output_port())
    log("desired", trajectory.GetOutputPort("desired_piston"))
    log("tool_desired", trajectory.GetOutputPort("desired_tool"))
    log("control", controller.GetOutputPort("control_log"))
    log("cylinder_force", forces.GetOutputPort("cylinder_force"))
    if config.controller.adaptation.enabled:
        if config.mode == "ideal":
            log("adapted_parameters", controller.GetOutputPort("adapted_parameters"))
        else:
            log("controller_state", controller.GetOutputPort("controller_state"))
    log("friction_force", forces.GetOutputPort("friction_force"))
    log("friction_work", forces.GetOutputPort("friction_work"))
    log("end_stop_work", forces.GetOutputPort("end_stop_work"))
    for name, system in zip(CYLINDERS, chambers):
        log(f"{name}_piston", forces.GetOutputPort(f"{name}_piston_state"))
        log(f"{name}_pressures", system.GetOutputPort("pressures"))
        log(f"{name}_flows", system.GetOutputPort("flows"))
        log(f"{name}_energy", system.GetOutputPort("energy"))
        log(f"{name}_valve", system.GetOutputPort("valve_opening"))
        log(f"{name}_held", system.GetOutputPort("held_time"))
        log(f"{name}_throttling", system.GetOutputPort("throttling_loss"))
        log(f"{name}_return_volume", system.GetOutputPort("return_volume"))
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer  # noqa: PLC0415

        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)

    handles = Handles(
        diagram=None,
        plant=plant,
        scene_graph=scene_graph,
        geometry=geometry,
        path=path,
        trajectory=trajectory,
        forces=forces,
        chambers=chambers,
        controller=controller,
        plant_model=plant_model,
        controller_model=model,
        loggers=loggers,
        q0=q0,
    )
    if extend is not None:
        extend(builder, handles)
    handles.diagram = builder.Build()
    handles.diagram.set_name("crane_closed_loop")
    return handles
