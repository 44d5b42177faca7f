"""``simulation.engine: compiled``: the whole realistic closed loop as one numba program.

``CompiledLoop(config)`` builds the Drake diagram (``build_diagram``) and takes from it
everything it runs, so that the model has one source:

* the continuous dynamics as one generated kernel (``codegen``): every hydraulic block's
  own symbolic definition (``CompiledSystem.definition``: chamber pairs, spools, cylinders'
  kinematics, friction and end stops), their inputs bound to the plant state, the held
  commands and the supply pressure, and the plant's ``M(q)``, ``C(q, v) v`` and
  ``tau_g(q)`` evaluated by Drake's own ``MultibodyPlant`` of the same crane file on
  symbolic ``q, v`` (``ToSymbolic``), with the payload the run sets;
* the logged block outputs as a second kernel of the same definitions, so that every log
  (``log_plan``, ``log_rows``) comes out in the Drake engine's rows;
* the sensors' compiled readings (``model.sensors.measure``, with the same noise table
  and encoder resolution) and the controller's compiled step (``CompiledLaw``'s
  ``sampled_update``, on its ``StateLayout``), at every ``controller.sample_period`` with
  the commands held between samples;
* the reference sampled at the controller's instants by the same path object
  (``sampled_desired``, as ``SampledPathSource`` samples it).

The stepping (``compiled_loop``) is Drake's RK3 with its error control and its events.
Where it differs from the Drake engine: the joint accelerations solve ``M vdot = tau +
tau_g - C v`` by Cholesky where ``MultibodyPlant`` runs its articulated-body algorithm
(the same dynamics, rounded differently: about 1e-14 relative), so runs agree to the
parity tests' tolerances, not to the bit. Only the configured ``runge_kutta3`` scheme in
realistic mode with the constant supply is compiled; anything else is refused in one line.
"""

import dataclasses as dc
import gc
import math
import time
from pathlib import Path

import numpy as np
from pydrake import symbolic as sym

from drake_crane.config import ConfigError, CraneConfig
from drake_crane.control.references.base import sampled_desired
from drake_crane.loop import compiled_loop
from drake_crane.loop.build import Handles, build_diagram, log_plan, log_rows
from drake_crane.loop.run import (
    MONITOR_PERIOD,
    Results,
    SimulationError,
    held_episodes,
    integration_scheme,
    sample_count,
)
from drake_crane.model import codegen, jit
from drake_crane.model.plant import set_payload
from drake_crane.model.sensors import measure, pressure_noise
from drake_crane.model.supplies.constant import ConstantPressureSource

FIELD = "simulation.engine"
# ``prm``'s entries, in ``compiled_loop``'s order
PARAMS = (
    "joints commands dynamics period log_period accuracy max_step initial_step supply "
    "drop_time drop_fraction flow_error flow_error_time sensor_error resolution"
).split()
CLOCK = 8  # ``compiled_loop``'s clock entries


def refuse(what: str):
    raise ConfigError(f"{FIELD} = 'compiled': {what}")


def check_supported(config: CraneConfig, handles: Handles) -> None:
    """What this engine compiles; a ``ConfigError`` naming the first thing it does not."""
    if config.mode != "realistic":
        refuse(f"runs realistic mode only (mode = {config.mode!r}); use simulation.engine: drake")
    law = getattr(handles.controller, "law", None)
    steps = getattr(law, "steps", None)
    if (
        steps is None
        or not steps.compiled
        or not handles.controller.HasOutputPort("controller_state")
    ):
        refuse(
            f"needs a sampled controller with a compiled law (vdc); controller = "
            f"{config.controller.name!r} has none"
        )
    if law.demands or not isinstance(handles.station.supply, ConstantPressureSource):
        refuse(f"runs the constant supply only (supply = {config.supply.name!r})")
    scheme = integration_scheme(config, handles, _plant_context(config, handles))
    if scheme != "runge_kutta3":
        refuse(f"steps with runge_kutta3 only (this run's scheme is {scheme!r})")
    if not config.simulation.simulator.use_error_control:
        refuse("steps with error control only (simulation.simulator.use_error_control: true)")


def _plant_context(config, handles):
    plant = handles.plant
    context = plant.CreateDefaultContext()
    set_payload(plant, context, config.payload_kg)
    plant.SetPositions(context, handles.q0)
    return context


def plant_terms(plant, payload_kg: float, s):
    """``(M, C v, tau_g)`` of Drake's ``MultibodyPlant`` on symbolic ``s = [q, v]``, with the
    payload's mass as the run sets it (``set_payload``)."""
    symbolic = plant.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    set_payload(symbolic, context, payload_kg)
    symbolic.SetPositionsAndVelocities(context, s)
    return (
        symbolic.CalcMassMatrix(context),
        symbolic.CalcBiasTerm(context),
        symbolic.CalcGravityGeneralizedForces(context),
    )


def _blocks(station):
    """The station's compiled hydraulic blocks (a chamber pair, or the fused pairs), once
    each, in order."""
    blocks = []
    for chamber in station.chambers:
        block = getattr(chamber, "fused", chamber)
        if all(block is not b for b in blocks):
            blocks.append(block)
    return blocks


def kernel_vectors(block) -> dict:
    """A compiled block's two kernel vectors as expressions, as ``CompiledKernel`` outputs
    them: ``evaluation`` (its state rates, then the outputs that are not ``state_only``) and
    ``state_signals`` (the ``state_only`` ones, if any)."""
    d = block.definition
    vectors = {
        "evaluation": [
            *d.dynamics,
            *(e for name, exprs in d.outputs if name not in d.state_only for e in exprs),
        ]
    }
    held = [e for name, exprs in d.outputs if name in d.state_only for e in exprs]
    if held:
        vectors["state_signals"] = held
    return vectors


@dc.dataclass
class Model:
    """The loop's continuous model, as symbolic expressions ready for ``codegen``."""

    state: list  # [q, v] then every block's state, in block order
    inputs: list  # every cylinder's applied commands, then the supply pressure
    stage: list  # block rates, M (row-major), C v, tau_g, each joint's cylinder torque
    logged: list  # every block's kernel vectors, in order
    log_keys: dict  # "<block>_<vector>" -> (start, stop) in ``logged``
    bindings: list
    dynamics: int  # how many block rates


def continuous_model(config: CraneConfig, handles: Handles) -> Model:
    """The blocks' definitions bound to the plant state, the commands and the supply, and
    Drake's plant terms; each cylinder's torque on its joint is its pair's
    ``generalized_force`` (``CylinderForceApplication`` stacks them in joint order)."""
    station, plant = handles.station, handles.plant
    n = plant.num_positions()
    per = station.setup.commands_per_cylinder
    s = sym.MakeVectorVariable(2 * n, "engine_s")
    u = sym.MakeVectorVariable(n * per, "engine_u")
    ps = sym.Variable("engine_ps")
    sources = {"plant_state": list(s), "supply_pressure": [ps]}
    torques = {}
    for k, chamber in enumerate(station.chambers):
        port = chamber.GetInputPort("valve_command").get_name()
        block = getattr(chamber, "fused", chamber)
        sources[(id(block), port)] = list(u[k * per : (k + 1) * per])
        prefix = getattr(chamber, "prefix", None)
        torques[k] = "generalized_force" if prefix is None else f"{prefix}_generalized_force"
    state, dynamics, bindings, stage_torques = list(s), [], [], [None] * n
    logged, keys = [], {}
    for block in _blocks(station):
        d = block.definition
        state += d.state
        dynamics += d.dynamics
        bindings += d.bindings
        for port, variables in d.inputs:
            source = sources.get((id(block), port), sources.get(port))
            if source is None:
                refuse(f"cannot feed the input {port!r} of {block.get_name()}")
            bindings.append((variables, [sym.Expression(v) for v in source]))
        outputs = dict(d.outputs)
        for k, chamber in enumerate(station.chambers):
            if getattr(chamber, "fused", chamber) is block:
                stage_torques[k] = outputs[torques[k]][0]
        for vector, exprs in kernel_vectors(block).items():
            keys[f"{block.get_name()}_{vector}"] = (len(logged), len(logged) + len(exprs))
            logged += exprs
    M, Cv, g = plant_terms(plant, config.payload_kg, s)
    stage = [*dynamics, *M.flatten(), *Cv, *g, *stage_torques]
    return Model(state, [*u, ps], stage, logged, keys, bindings, len(dynamics))


def _kernel(name, model: Model, outputs):
    source = codegen.kernel_source(name, [model.state, model.inputs], outputs, model.bindings)
    return codegen.load_kernel(source)


def program(stage, log, control, sensors):
    """The generated program: ``compiled_loop``'s text with these dispatchers imported as its
    kernels (``stage_kernel``, ``log_kernel``, ``control_step``, ``sense``)."""
    text = Path(compiled_loop.__file__).read_text()
    start, end = text.index("# KERNELS"), text.index("# END KERNELS")
    imports = [
        f"from {f.py_func.__module__} import {f.py_func.__name__} as {alias}"
        for alias, f in (
            ("stage_kernel", stage),
            ("log_kernel", log),
            ("control_step", control),
            ("sense", sensors),
        )
    ]
    text = text[:start] + "\n".join(imports) + "\n" + text[end + len("# END KERNELS\n") :]
    return codegen.load_module(text, "engine")


class CompiledLoop:
    """One configuration's compiled closed loop: kernels, program, initial state and the
    log plan; ``run()`` gives the ``Results`` the Drake engine's ``simulate`` gives."""

    def __init__(self, config: CraneConfig, handles: Handles = None):
        if handles is None:
            handles = build_diagram(config)
        check_supported(config, handles)
        self.config, self.handles = config, handles
        station, controller = handles.station, handles.controller
        n = handles.plant.num_positions()
        self.model = model = continuous_model(config, handles)
        stage, self.k_stage = _kernel("compiled engine stage", model, model.stage)
        log, self.k_log = _kernel("compiled engine log", model, model.logged)
        self.sizes = np.array([len(model.stage), len(model.logged)], dtype=np.int64)
        law = controller.law
        control = law.steps.sampled_update
        links = tuple(jit.LinkageParams.of(c) for c in handles.geometry.cylinders)
        sensors = jit.compile_entry_points(links, (measure,))
        self.k_law, self.k_links = control.args[0], jit.flatten(links)
        self.program = program(stage, log, control.func, sensors.measure)
        h = config.simulation.simulator
        period = config.controller.sample_period
        f = config.faults
        duration = config.duration()
        values = {
            "joints": n,
            "commands": n * station.setup.commands_per_cylinder,
            "dynamics": model.dynamics,
            "period": period,
            "log_period": config.log_period(),
            "accuracy": min(h.accuracy, 0.1),  # RK3's loosest (DoInitialize)
            "max_step": h.max_step_size,
            "initial_step": 0.1 * h.max_step_size,  # RK3's first step target
            "supply": station.supply.p_s,
            "drop_time": station.supply.drop_time,
            "drop_fraction": station.supply.drop_fraction,
            "flow_error": f.valve_flow_error,
            "flow_error_time": f.valve_flow_error_time,
            "sensor_error": f.supply_sensor_error,
            "resolution": config.sensors.encoder_resolution,
        }
        self.prm = np.array([float(values[name]) for name in PARAMS])
        self.noise = pressure_noise(config.sensors, period, duration, n)
        count = int(np.ceil(duration / period)) + 2
        self.sample_times = np.arange(count) * period  # as SampledPathSource samples
        self.desired = np.ascontiguousarray(
            sampled_desired(handles.path, self.sample_times.tolist()).T
        )
        self._initial_state(handles)
        self._plan_logs(config, handles)
        start = time.perf_counter()
        self._advance(self.y0.copy(), self.z0.copy(), self.held0.copy(), np.zeros(CLOCK), 1e-9)
        self.compile_s = time.perf_counter() - start  # numba's (or its cache's) at first call

    def _initial_state(self, handles):
        """``y0``, ``z0`` and the held commands from the diagram's context as ``simulate``
        sets it (payload, joint angles at the path's start)."""
        diagram, plant = handles.diagram, handles.plant
        context = diagram.CreateDefaultContext()
        set_payload(plant, plant.GetMyMutableContextFromRoot(context), self.config.payload_kg)
        plant.SetPositions(plant.GetMyMutableContextFromRoot(context), handles.q0)
        parts = [plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(context))]
        for block in _blocks(handles.station):
            integrator = block.GetSubsystemByName("state")
            parts.append(
                integrator.GetMyContextFromRoot(context)
                .get_continuous_state_vector()
                .CopyToVector()
            )
        self.y0 = np.concatenate(parts)
        self.root_context = context
        controller = handles.controller.GetMyContextFromRoot(context)
        self.z0 = controller.get_discrete_state(0).value().copy()
        groups = controller.num_discrete_state_groups()
        self.held0 = np.concatenate(
            [controller.get_discrete_state(i).value() for i in range(1, groups)]
        )

    def _plan_logs(self, config, handles):
        """The Drake engine's log plan (``log_plan``), each port's rows filled from the frame
        ``[y, z, inputs, reference, log kernel]`` that ``compiled_loop.frame_of`` builds."""
        plan = log_plan(config, handles)
        n = handles.plant.num_positions()
        ny, nz, nu = len(self.y0), len(self.z0), len(self.held0)
        at_z, at_u = ny, ny + nz
        at_d = at_u + nu + 1
        at_log = at_d + self.desired.shape[1]
        per = handles.station.setup.commands_per_cylinder
        sources = {
            "plant_state": range(0, 2 * n),
            "desired": range(at_d, at_d + 4 * n),
            "tool_desired": range(at_d + 4 * n, at_d + 4 * n + 4),
            "controller_state": range(at_z, at_z + nz),
            "supply_pressure": range(at_u + nu, at_u + nu + 1),
        }
        for k, c in enumerate(handles.station.cylinder_names):
            sources[f"{c}_command"] = range(at_u + k * per, at_u + (k + 1) * per)
        for key, (a, b) in self.model.log_keys.items():
            sources[key] = range(at_log + a, at_log + b)
        spans, pick = {}, []
        for key, port in plan.ports.items():
            if key not in sources or len(sources[key]) != port.size():
                refuse(f"cannot log {key!r}")
            spans[key] = (len(pick), len(pick) + port.size())
            pick += list(sources[key])
        self.pick = np.array(pick, dtype=np.int64)
        self.rows = log_rows(config, handles, plan, spans)
        pressures = []
        for c in handles.station.cylinder_names:
            key, a, _ = handles.station.block_rows(c, "pressures")
            pressures += [sources[key][a], sources[key][a + 1]]
        self.reading_rows = np.array([*pressures, at_u + nu], dtype=np.int64)

    def run(self, progress=None) -> Results:
        """Run the loop for ``config.duration()`` in chunks of ``MONITOR_PERIOD``, checking
        the state between chunks as the Drake engine's monitor does."""
        config = self.config
        duration = config.duration()
        y, z, held = self.y0.copy(), self.z0.copy(), self.held0.copy()
        clock = np.zeros(CLOCK)
        clock[compiled_loop.H_IDEAL] = math.nan
        logs = int(math.floor(duration / config.log_period() + 1e-9)) + 2
        times = np.empty(logs)
        record = np.empty((len(self.pick), logs))
        chunks = max(1, int(round(duration / MONITOR_PERIOD)))
        collecting = gc.isenabled()
        gc.disable()
        start = time.perf_counter()
        try:
            for i in range(1, chunks + 1):
                self._advance(y, z, held, clock, duration * i / chunks, times, record)
                self._check(clock, y)
                if progress is not None:
                    progress(clock[compiled_loop.T])
        finally:
            if collecting:
                gc.enable()
        wall = time.perf_counter() - start
        return self._results(clock, z, times, record, wall)

    def _advance(self, y, z, held, clock, t_stop, times=None, record=None):
        """``compiled_loop.advance`` to ``t_stop`` (without logs: a log of one sample)."""
        if times is None:
            clock[compiled_loop.H_IDEAL] = math.nan
            times, record = np.empty(1), np.empty((len(self.pick), 1))
        self.program.advance(
            self.prm, self.k_stage, self.k_log, self.k_law, self.k_links, self.noise,
            self.desired, self.sample_times, self.pick, self.reading_rows,
            y, z, held, clock, t_stop, times, record, self.sizes,
        )  # fmt: skip

    def _check(self, clock, y):
        """The Drake engine's stops: an encoder out of reach, error control below its
        minimum step, a state that went bad or a runaway joint (``run._monitor``)."""
        t = clock[compiled_loop.T]
        status = int(clock[compiled_loop.STATUS])
        where = f"simulation stopped at t = {t:.4f} s"
        if status == compiled_loop.ENCODER_OUT_OF_REACH:
            link = self.handles.geometry.cylinders[int(clock[compiled_loop.DETAIL])]
            try:
                link.joint_angle(link.piston(y[int(clock[compiled_loop.DETAIL])])[0])
            except ConfigError as e:
                raise SimulationError(f"{where}: {e}") from None
            raise SimulationError(f"{where}: an encoder reads out of its pins' reach")
        if status == compiled_loop.MINIMUM_STEP:
            raise SimulationError(
                f"{where}: error control wants a step below the minimum; try a smaller "
                "simulation.simulator.max_step_size"
            )
        if status != compiled_loop.OK:
            raise SimulationError(f"{where}: the log is full")
        bad = np.flatnonzero(~np.isfinite(y))
        if bad.size:
            raise SimulationError(
                f"{where}: continuous state {bad[0]} of the compiled loop became {y[bad[0]]}; "
                "try a smaller simulation.simulator.max_step_size"
            )
        n = self.handles.plant.num_positions()
        speed = max(abs(y[n]), abs(y[n + 1]))
        if speed > 20.0:
            raise SimulationError(
                f"{where}: joint speed {speed:.1f} rad/s exceeds 20 rad/s; the loop is "
                "unstable (check gains and valve coefficients)"
            )

    def _results(self, clock, z, times, record, wall) -> Results:
        config = self.config
        count = int(clock[compiled_loop.LOGGED])
        record = record[:, :count]
        logs = {name: record[rows].copy() for name, rows in self.rows.items()}
        names = [name for name, _ in config.cylinders()]
        logs["valve"] = np.vstack([logs[f"{name}_valve"] for name in names])
        at = self.handles.controller.law.state_layout
        t_end = clock[compiled_loop.T]
        return Results(
            config=config,
            times=times[:count].copy(),
            logs=logs,
            wall_time_s=wall,
            sim_time_s=t_end,
            pressure_clips={name: held_episodes(logs[f"{name}_held"]) for name in names},
            command_saturations=int(z[at.saturations]),
            commands_checked=sample_count(config.controller.sample_period, t_end)
            * logs["valve"].shape[0],
            steps=int(clock[compiled_loop.STEPS]),
            derivative_evaluations=int(clock[compiled_loop.EVALUATIONS]),
            integration_scheme="runge_kutta3",
        )


def simulate_compiled(config: CraneConfig, handles: Handles = None, progress=None) -> Results:
    """``run.simulate``'s results from the compiled engine."""
    return CompiledLoop(config, handles).run(progress)
