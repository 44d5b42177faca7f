"""One builder for the closed loop, as a short sequence of named steps.

``build_diagram(config)`` adds, in order: the plant; the plant's and the
controller's models; the cylinders' force application; the valve set-up's
hydraulics (one chamber-pair system per cylinder); the supply; the VDC
controller; the reference path; the loggers; and, if asked, the
visualizer. Every system and port is named. ``validate(config)`` checks the
fields and the plug-in choices (valve set-up, supply, path) before anything
is built.
"""

import dataclasses as dc
import math

from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import (
    Demultiplexer,
    Gain,
    LogVectorOutput,
    Multiplexer,
    VectorLogSink,
)

from drake_crane import config as config_module
from drake_crane.config import CYLINDERS, ConfigError, CraneConfig
from drake_crane.control import vdc
from drake_crane.control.controller import IdealVdcController, SampledVdcController, VdcLaw
from drake_crane.control.references import PATHS, PathSource, ToolPath, make_path
from drake_crane.control.setups import ValveSetup, setup_for
from drake_crane.model.cylinders import CylinderForceApplication
from drake_crane.model.geometry import CraneGeometry, crane_geometry
from drake_crane.model.plant import body_params, make_plant, set_payload
from drake_crane.model.supplies import SUPPLY_INPUTS, make_supply


def validate(config: CraneConfig) -> None:
    """Every check that can run before building: fields, then the plug-in choices."""
    config_module.validate(config)
    setup_for(config.valve).validate(config)
    make_supply(config).validate()
    if config.trajectory.kind not in PATHS:
        raise ConfigError(
            f"trajectory.kind = {config.trajectory.kind!r}: must be one of {tuple(PATHS)}"
        )


@dc.dataclass
class Handles:
    """The built diagram and its named subsystems."""

    diagram: Diagram | None
    plant: MultibodyPlant
    scene_graph: SceneGraph
    geometry: CraneGeometry
    setup: ValveSetup
    path: ToolPath
    trajectory: PathSource
    forces: CylinderForceApplication
    chambers: list
    supply: System
    controller: IdealVdcController | SampledVdcController
    plant_model: vdc.ControllerModel
    controller_model: vdc.ControllerModel
    loggers: dict[str, VectorLogSink]
    q0: tuple


@dc.dataclass
class _Models:
    plant_model: vdc.ControllerModel  # the plant's own parameters, with the payload
    controller_model: vdc.ControllerModel  # with the configured deliberate errors


def _models(plant, config: CraneConfig, geometry, setup: ValveSetup) -> _Models:
    """The plant's exact model and the controller's (with its configured errors)."""
    ctx = plant.CreateDefaultContext()
    lift_body = body_params(plant, ctx, ["lift_boom"])
    set_payload(plant, ctx, config.payload_kg)
    tilt_body = body_params(plant, ctx, ["tilt_boom", "payload"])
    c, h = config.controller, config.hydraulics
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
    gains = setup.cylinder_gains(config)
    return _Models(
        plant_model=vdc.controller_model(exact, geometry, lift_body, tilt_body, gains),
        controller_model=vdc.controller_model(config, geometry, lift_body, model_tilt_body, gains),
    )


def _law(config: CraneConfig, setup: ValveSetup, models: _Models, q0):
    """The VDC law and each chamber pair's initial pressures, at rest at ``q0``."""
    rest = (0.0, 0.0)
    f_c0 = vdc.inverse_dynamics(models.plant_model, q0, rest, rest)
    f_model0 = vdc.inverse_dynamics(models.controller_model, q0, rest, rest)
    laws = setup.laws(config, f_model0)
    p_init = [
        setup.initial_pressures(law, f_c0[k], cyl, config)
        for k, (law, (_, cyl, _, _)) in enumerate(zip(laws, config.cylinders()))
    ]
    return VdcLaw(config, models.controller_model, setup, laws), p_init


def _add_cylinder_forces(builder, plant, geometry, config: CraneConfig):
    forces = builder.AddSystem(CylinderForceApplication(geometry, config.hydraulics))
    builder.Connect(plant.get_state_output_port(), forces.GetInputPort("plant_state"))
    builder.Connect(
        forces.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port()
    )
    return forces


def _add_hydraulics(builder, config: CraneConfig, setup: ValveSetup, p_init, forces):
    """One chamber-pair system per cylinder, between its piston and its force."""
    per = setup.commands_per_cylinder
    limits = [math.inf] * setup.num_commands(len(CYLINDERS))
    if config.faults.stuck_valve != "":
        limits[int(config.faults.stuck_valve)] = config.faults.stuck_valve_limit
    spool = config.hydraulics.spool if config.mode == "realistic" else None
    chambers = []
    for k, (name, cyl, _, _) in enumerate(config.cylinders()):
        system = setup.chamber_pair(
            name,
            cyl,
            config,
            p_init[k],
            spool=spool,
            opening_limits=limits[k * per : (k + 1) * per],
        )
        system = builder.AddSystem(system)
        builder.Connect(
            forces.GetOutputPort(f"{name}_piston_state"), system.GetInputPort("piston_state")
        )
        builder.Connect(
            system.GetOutputPort("pressure_force"), forces.GetInputPort(f"{name}_pressure_force")
        )
        chambers.append(system)
    return chambers


def _gather(builder, name, ports, selected=None):
    """A multiplexer named ``name`` over ``ports`` (or the ``selected`` slice of each)."""
    mux = builder.AddSystem(Multiplexer([2] * len(ports)))
    mux.set_name(name)
    for i, port in enumerate(ports):
        if selected is not None:
            split = builder.AddSystem(Demultiplexer(port.size(), 2))
            split.set_name(f"{name}_{i}")
            builder.Connect(port, split.get_input_port())
            port = split.get_output_port(selected)
        builder.Connect(port, mux.get_input_port(i))
    return mux.get_output_port()


def _add_supply(builder, config: CraneConfig, chambers):
    """The configured supply, fed with what it declares it needs."""
    supply = builder.AddSystem(make_supply(config).system())
    wanted = {supply.get_input_port(i).get_name() for i in range(supply.num_input_ports())}
    unknown = wanted - set(SUPPLY_INPUTS)
    if unknown:
        raise ConfigError(f"supply.kind = {config.supply.kind!r}: unknown inputs {unknown}")
    if "supply_flows" in wanted:
        flows = _gather(
            builder, "supply_flows", [c.GetOutputPort("flows") for c in chambers], selected=1
        )
        builder.Connect(flows, supply.GetInputPort("supply_flows"))
    if "chamber_pressures" in wanted:
        pressures = _gather(
            builder, "chamber_pressures", [c.GetOutputPort("pressures") for c in chambers]
        )
        builder.Connect(pressures, supply.GetInputPort("chamber_pressures"))
    for chamber in chambers:
        builder.Connect(
            supply.GetOutputPort("supply_pressure"), chamber.GetInputPort("supply_pressure")
        )
    return supply


def _add_controller(builder, config: CraneConfig, law, plant, chambers, supply):
    if config.mode == "ideal":
        controller = builder.AddSystem(IdealVdcController(law))
    else:
        controller = builder.AddSystem(SampledVdcController(law, config, config.duration()))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("plant_state"))
    for name, system in zip(CYLINDERS, chambers):
        builder.Connect(
            system.GetOutputPort("pressures"), controller.GetInputPort(f"{name}_pressures")
        )
        builder.Connect(
            controller.GetOutputPort(f"{name}_valve_command"), system.GetInputPort("valve_command")
        )
    reading = supply.GetOutputPort("supply_pressure")
    error = config.faults.supply_sensor_error
    if error != 0:  # a miscalibrated supply-pressure transducer
        transducer = builder.AddSystem(Gain(1.0 + error, 1))
        transducer.set_name("supply_pressure_transducer")
        builder.Connect(reading, transducer.get_input_port())
        reading = transducer.get_output_port()
    builder.Connect(reading, controller.GetInputPort("supply_pressure"))
    if supply.HasInputPort("pressure_setpoint"):
        builder.Connect(
            controller.GetOutputPort("supply_pressure_demand"),
            supply.GetInputPort("pressure_setpoint"),
        )
    return controller


def _add_reference(builder, path: ToolPath, controller):
    trajectory = builder.AddSystem(PathSource(path))
    builder.Connect(
        trajectory.GetOutputPort("desired_piston"), controller.GetInputPort("desired_piston")
    )
    return trajectory


def _add_loggers(builder, config: CraneConfig, h: Handles) -> dict:
    """Every signal of interest, on ``simulation.log_period``, by name."""
    period = config.simulation.log_period
    loggers = {}

    def log(name, port):
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger

    plant, forces, controller = h.plant, h.forces, h.controller
    log("plant_state", plant.get_state_output_port())
    log("desired", h.trajectory.GetOutputPort("desired_piston"))
    log("tool_desired", h.trajectory.GetOutputPort("desired_tool"))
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
    for name, system in zip(CYLINDERS, h.chambers):
        log(f"{name}_piston", forces.GetOutputPort(f"{name}_piston_state"))
        log(f"{name}_pressures", system.GetOutputPort("pressures"))
        log(f"{name}_flows", system.GetOutputPort("flows"))
        log(f"{name}_energy", system.GetOutputPort("energy"))
        log(f"{name}_valve", system.GetOutputPort("valve_opening"))
        log(f"{name}_held", system.GetOutputPort("held_time"))
        log(f"{name}_throttling", system.GetOutputPort("throttling_loss"))
        log(f"{name}_return_volume", system.GetOutputPort("return_volume"))
    log("supply_pressure", h.supply.GetOutputPort("supply_pressure"))
    for i in range(h.supply.num_output_ports()):
        port = h.supply.get_output_port(i)
        if port.get_name() != "supply_pressure":
            log(f"supply_{port.get_name()}", port)
    return loggers


def build_diagram(config: CraneConfig, meshcat=None, extend=None) -> Handles:
    """Build the closed loop for ``config``.

    ``meshcat`` adds a visualizer. ``extend(builder, handles)`` may add
    systems and loggers (into ``handles.loggers``) before the diagram is built;
    ``handles.diagram`` is ``None`` while it runs.
    """
    validate(config)
    builder = DiagramBuilder()
    plant, scene_graph = make_plant(builder)
    geometry = crane_geometry(plant, config.hydraulics)
    setup = setup_for(config.valve)
    models = _models(plant, config, geometry, setup)
    path = make_path(geometry, config.trajectory)
    q0 = geometry.joint_angles(path.start)  # at rest at the path's start, holding the load
    law, p_init = _law(config, setup, models, q0)
    forces = _add_cylinder_forces(builder, plant, geometry, config)
    chambers = _add_hydraulics(builder, config, setup, p_init, forces)
    supply = _add_supply(builder, config, chambers)
    controller = _add_controller(builder, config, law, plant, chambers, supply)
    trajectory = _add_reference(builder, path, controller)
    handles = Handles(
        diagram=None,
        plant=plant,
        scene_graph=scene_graph,
        geometry=geometry,
        setup=setup,
        path=path,
        trajectory=trajectory,
        forces=forces,
        chambers=chambers,
        supply=supply,
        controller=controller,
        plant_model=models.plant_model,
        controller_model=models.controller_model,
        loggers={},
        q0=q0,
    )
    handles.loggers = _add_loggers(builder, config, handles)
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer  # noqa: PLC0415

        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    if extend is not None:
        extend(builder, handles)
    handles.diagram = builder.Build()
    handles.diagram.set_name("crane_closed_loop")
    return handles
