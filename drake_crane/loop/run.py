"""Run a built closed loop: ``simulate(config)`` returns ``Results``.

The run advances in chunks of ``MONITOR_PERIOD`` between which a monitor stops a
diverging run with the time and the cause (``SimulationError``).
"""

import copy
import dataclasses as dc
import gc
import math
import time

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from drake_crane.config import CraneConfig
from drake_crane.control.controllers import controller_for
from drake_crane.control.setups import setup_for
from drake_crane.loop.build import Handles, build_diagram
from drake_crane.model.cylinders import friction_time_constants
from drake_crane.model.plant import set_payload

MONITOR_PERIOD = 0.1  # [s] simulated time between divergence checks


class SimulationError(RuntimeError):
    """The simulation diverged or failed; the message says when and why."""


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
    commands_checked: int  # the commands the saturations were counted among
    steps: int
    derivative_evaluations: int
    integration_scheme: str = ""  # the scheme the run used (``integration_scheme``)

    def series(self, name):
        return self.logs[name]

    @property
    def names(self) -> tuple:
        """The cylinders' names, base to tip."""
        return tuple(name for name, _ in self.config.cylinders())

    def control_log(self):
        """The controller's ``control`` log, its rows by name (its plug-in's ``log_fields``)."""
        plugin, setup = controller_for(self.config.controller), setup_for(self.config.valve)
        fields = plugin.log_fields(setup, self.names)
        return namedview("ControlLog", fields)(self.logs["control"])


def held_episodes(held_time):
    """How many times each make-up or relief valve started to act, from logged held times.

    ``held_time`` is a ``held_time`` log (4 x samples); an episode is a log
    interval in which a held time grows after one in which it did not.
    """
    grows = np.diff(held_time, axis=1, prepend=0.0) > 0.0
    starts = grows & ~np.pad(grows, ((0, 0), (1, 0)))[:, :-1]
    return dict(zip(("a_low", "a_high", "b_low", "b_high"), map(int, starts.sum(axis=1))))


def sample_count(period: float, t: float) -> int:
    """The samples ``t = 0, T, 2T, ...`` of a sampled controller up to time ``t``."""
    return math.floor(t / period + 1e-9) + 1


def _saturations(config: CraneConfig, handles, context, logs):
    """``(saturated, checked)`` commands of the run.

    A controller that counts its own (output ``command_saturations``, one per
    command and sample; VDC's sampled controller) is checked on each of its
    samples ``t = 0, T, 2T, ...``; any other by its applied commands
    (``<cylinder>_command`` logs) at the command limit, sample by sample.
    """
    controller = handles.controller
    if controller.HasOutputPort("command_saturations"):
        port = controller.GetOutputPort("command_saturations")
        count = int(port.Eval(controller.GetMyContextFromRoot(context))[0])
        updates = sample_count(config.controller.sample_period, context.get_time())
        return count, updates * logs["valve"].shape[0]
    applied = np.vstack([logs[f"{c}_command"] for c in handles.station.cylinder_names])
    limit = config.hydraulics.command_limit
    return int(np.count_nonzero(np.abs(applied) >= limit)), int(applied.size)


def _monitor(handles):
    """Check a context between run chunks: a state that went bad, or a runaway joint.

    A failed ``EventStatus`` names the cause and gives a hint.
    """
    diagram, plant = handles.diagram, handles.plant
    station = handles.station
    watched = [plant, *station.chambers, station.supply, handles.controller]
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


def integration_scheme(config: CraneConfig, handles: Handles, plant_context) -> str:
    """The configured scheme, or in realistic mode ``simulation.stiff_integration_scheme``
    where a cylinder's friction time constant at the start (``friction_time_constants``) is
    below ``simulation.stiff_time_constant``: the sampled controller holds its commands, so
    nothing cancels that fast mode and an explicit scheme would step below it. In ideal mode
    the continuous law cancels it (the 3-DOF crane's explicit steps stay near 1 ms)."""
    s = config.simulation
    if config.mode != "realistic":
        return s.simulator.integration_scheme
    cylinders = [cyl for _, cyl in config.cylinders()]
    taus = friction_time_constants(handles.plant, plant_context, handles.geometry, cylinders)
    return (
        s.stiff_integration_scheme
        if min(taus) < s.stiff_time_constant
        else (s.simulator.integration_scheme)
    )


def simulate(config: CraneConfig, handles: Handles = None, progress=None) -> Results:
    """Run the closed loop for ``4 t_f`` (+ settle time) and collect its logs.

    ``progress``, if given, is called with the simulated time as it advances.
    ``simulation.engine: compiled`` runs the same loop as one compiled program
    (``compiled_engine``).
    """
    if config.simulation.engine == "compiled":
        from drake_crane.loop.compiled_engine import simulate_compiled  # noqa: PLC0415

        return simulate_compiled(config, handles, progress)
    if handles is None:
        handles = build_diagram(config)
    diagram, plant = handles.diagram, handles.plant
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    set_payload(plant, plant_context, config.payload_kg)
    plant.SetPositions(plant_context, handles.q0)
    simulator_config = copy.deepcopy(config.simulation.simulator)
    simulator_config.integration_scheme = integration_scheme(config, handles, plant_context)
    ApplySimulatorConfig(simulator_config, simulator)
    monitor = _monitor(handles)
    duration = config.duration()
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
    names = [name for name, _ in config.cylinders()]
    logs["valve"] = np.vstack([logs[f"{name}_valve"] for name in names])
    clips = {name: held_episodes(logs[f"{name}_held"]) for name in names}
    saturations, checked = _saturations(config, handles, context, logs)
    integrator = simulator.get_integrator()
    return Results(
        config=config,
        times=times,
        logs=logs,
        wall_time_s=wall,
        sim_time_s=context.get_time(),
        pressure_clips=clips,
        command_saturations=saturations,
        commands_checked=checked,
        steps=integrator.get_num_steps_taken(),
        derivative_evaluations=integrator.get_num_derivative_evaluations(),
        integration_scheme=simulator_config.integration_scheme,
    )
