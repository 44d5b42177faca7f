"""One builder for the closed loop, and one function that runs it.

``build_diagram(config)`` wires the plant, the cylinders' force application,
one chamber-pair system per cylinder (SMIMO) or one 4-way cylinder each, the
spool dynamics (realistic mode), the VDC controller and the rectangle
trajectory, names every system, and logs every signal of interest on the
configured period. ``simulate(config)`` runs it and returns ``Results``.
"""

import dataclasses as dc
import gc
import math
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import (
    LogVectorOutput,
)

from drake_crane import vdc
from drake_crane.config import CraneConfig, validate
from drake_crane.controller import IdealVdcController, SampledVdcController, VdcLaw
from drake_crane.cylinders import CylinderForceApplication
from drake_crane.geometry import crane_geometry
from drake_crane.hydraulics import FourWayCylinder, SmimoChamberPair, held_pressures
from drake_crane.plant import body_params, make_plant, set_payload
from drake_crane.trajectory import RectanglePath, RectangleTrajectory

CYLINDERS = ("lift", "tilt")
MONITOR_PERIOD = 0.1  # [s] simulated time between divergence checks


class SimulationError(RuntimeError):
    """The simulation diverged or failed; the message says when and why."""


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


@dc.dataclass
class Results:
    """The logs of one run, by logger name, plus the run's counters."""

    config: CraneConfig
    times: np.ndarray
    logs: dict
    wall_time_s: float
    sim_time_s: float
    pressure_clips: dict
    command_saturations: int
    steps: int
    derivative_evaluations: int

    def series(self, name):
        return self.logs[name]


def held_episodes(held_time):
    """How many times each make-up or relief valve started to act, from logged held times.

    ``held_time`` is a ``held_time`` log (4 x samples); an episode is a log
    interval in which a held time grows after one in which it did not.
    """
    grows = np.diff(held_time, axis=1, prepend=0.0) > 0.0
    starts = grows & ~np.pad(grows, ((0, 0), (1, 0)))[:, :-1]
    return dict(zip(("a_low", "a_high", "b_low", "b_high"), map(int, starts.sum(axis=1))))


def _monitor(handles):
    """Check a context between run chunks: a state that went bad, or a runaway joint.

    A failed ``EventStatus`` names the cause and gives a hint.
    """
    diagram, plant = handles.diagram, handles.plant
    watched = [plant, *handles.chambers, handles.controller]
    cache = {}

    def bad_state(context):
        for system in watched:
            sub = system.GetMyContextFromRoot(context).get_continuous_state_vector()
            values = sub.CopyToVector()
            for i, value in enumerate(values):
                if not math.isfinite(value):
                    return f"continuous state {i} of {system.get_name()} became {value}"
        return "a state became NaN or infinite"

    def monitor(context):
        if not math.isfinite(context.get_continuous_state_vector().CopyToVector().sum()):
            return EventStatus.Failed(
                diagram,
                f"{bad_state(context)}; try a smaller simulation.simulator.max_step_size",
            )
        if "plant" not in cache:  # the root context lives as long as the simulator
            cache["plant"] = plant.GetMyContextFromRoot(context)
        v = plant.GetVelocities(cache["plant"])
        speed = max(abs(v[0]), abs(v[1]))
        if speed > 20.0:
            return EventStatus.Failed(
                diagram,
                f"joint speed {speed:.1f} rad/s exceeds 20 rad/s; the loop is unstable "
                "(check gains and valve coefficients)",
            )
        return EventStatus.Succeeded()

    return monitor


def simulate(config: CraneConfig, handles: Handles = None, progress=None) -> Results:
    """Run the closed loop for ``4 t_f`` (+ settle time) and collect its logs.

    ``progress``, if given, is called with the simulated time as it advances.
    """
    if handles is None:
        handles = build_diagram(config)
    diagram, plant = handles.diagram, handles.plant
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.simulation.simulator, simulator)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    set_payload(plant, plant_context, config.payload_kg)
    plant.SetPositions(plant_context, handles.q0)
    monitor = _monitor(handles)
    duration = config.simulation.duration(config.trajectory.t_f)
    start = time.perf_counter()
    simulator.Initialize()
    # The monitor runs between chunks rather than at every step, so that the
    # integrator's steps stay inside C++; garbage collection waits for the
    # end of the run, so that it does not interrupt the controller's callbacks.
    chunks = max(1, int(round(duration / MONITOR_PERIOD)))
    collecting = gc.isenabled()
    gc.disable()
    try:
        for i in range(1, chunks + 1):
            try:
                simulator.AdvanceTo(duration * i / chunks)
            except RuntimeError as e:
                raise SimulationError(
                    f"simulation stopped at t = {context.get_time():.4f} s: {e}"
                ) from None
            status = monitor(context)
            if status.severity() == EventStatus.Severity.kFailed:
                raise SimulationError(
                    f"simulation stopped at t = {context.get_time():.4f} s: {status.message()}"
                )
            if progress is not None:
                progress(context.get_time())
    finally:
        if collecting:
            gc.enable()
    wall = time.perf_counter() - start
    logs = {}
    times = None
    for name, logger in handles.loggers.items():
        log = logger.FindLog(context)
        if times is None:
            times = log.sample_times().copy()
        logs[name] = log.data().copy()
    # All valve openings in the controller's command order.
    logs["valve"] = np.vstack([logs[f"{name}_valve"] for name in CYLINDERS])
    clips = {name: held_episodes(logs[f"{name}_held"]) for name in CYLINDERS}
    saturations = 0
    if isinstance(handles.controller, SampledVdcController):
        saturations = handles.controller.saturation_count(
            handles.controller.GetMyContextFromRoot(context)
        )
    integrator = simulator.get_integrator()
    return Results(
        config=config,
        times=times,
        logs=logs,
        wall_time_s=wall,
        sim_time_s=context.get_time(),
        pressure_clips=clips,
        command_saturations=saturations,
        steps=integrator.get_num_steps_taken(),
        derivative_evaluations=integrator.get_num_derivative_evaluations(),
    )
