"""The closed loop: the crane station, a controller plug-in and the reference path.

``build_diagram(config)`` makes the station (``model.station.CraneStation``:
plant, cylinders, chamber pairs, supply, sensors), prepares the configured
controller (``control.controllers``) on its plant, finalizes the station
with the controller's rest pressures, adds the reference and connects them
by port names alone; then the loggers, on station and controller ports.
``validate(config)`` checks the fields and the plug-in choices (valve
set-up, controller, supply, path) before anything is built.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, VectorLogSink

from drake_crane import config as config_module
from drake_crane.config import ConfigError, CraneConfig
from drake_crane.control.controllers import controller_for
from drake_crane.control.references import (
    PathSource,
    SampledPathSource,
    ToolPath,
    make_path,
)
from drake_crane.control.setups import setup_for
from drake_crane.model.cylinders import CYLINDER_SIGNALS
from drake_crane.model.station import CraneStation
from drake_crane.model.supplies import make_supply


def validate(config: CraneConfig) -> None:
    """Every check that can run before building: fields, then the plug-in choices."""
    config_module.validate(config)
    setup_for(config.valve).validate(config)
    plugin = controller_for(config.controller)
    make_supply(config).validate()
    if config.simulation.engine == "compiled":
        check_compiled(config, plugin)


def check_compiled(config: CraneConfig, plugin) -> None:
    """What the compiled engine runs (``compiled_engine``), checked before building: the
    realistic loop, a controller plug-in with a compiled law, the constant supply."""
    field = "simulation.engine = 'compiled'"
    if config.mode != "realistic":
        raise ConfigError(
            f"{field}: runs realistic mode only (mode = {config.mode!r}); use "
            "simulation.engine: drake"
        )
    if not plugin.compiled_law:
        raise ConfigError(
            f"{field}: needs a sampled controller with a compiled law (vdc); controller = "
            f"{config.controller.name!r} has none"
        )
    if config.supply.name != "constant":
        raise ConfigError(
            f"{field}: runs the constant supply only (supply = {config.supply.name!r})"
        )


@dc.dataclass
class Handles:
    """The built closed loop: the diagram, its three parts, the path and the loggers.

    ``station`` (a ``CraneStation``: its ``plant``, ``geometry`` and ``setup``),
    ``controller`` (the controller plug-in's system) and ``trajectory`` (the
    reference) are the diagram's subsystems; ``q0`` the joint angles it
    starts at, at rest.
    """

    diagram: Diagram | None
    station: CraneStation
    controller: System
    trajectory: PathSource | SampledPathSource
    path: ToolPath
    loggers: dict  # name -> LoggedRows (or a VectorLogSink an ``extend`` hook added)
    q0: tuple

    @property
    def plant(self):
        return self.station.plant

    @property
    def geometry(self):
        return self.station.geometry

    @property
    def setup(self):
        return self.station.setup


def _add_reference(builder, config: CraneConfig, path: ToolPath):
    """The reference: exact at any time (ideal mode), or held between samples (realistic)."""
    if config.mode == "ideal":
        return builder.AddSystem(PathSource(path))
    period = config.controller.sample_period
    return builder.AddSystem(SampledPathSource(path, period, config.duration()))


def _connect_controller(builder, config, station, controller, trajectory):
    """Every controller input from the station or reference output of its name; each
    cylinder's commands and the supply's setpoint back into the station."""
    sources = {}
    for system in (station, trajectory):
        for i in range(system.num_output_ports()):
            sources.setdefault(system.get_output_port(i).get_name(), system.get_output_port(i))
    name = config.controller.name
    for i in range(controller.num_input_ports()):
        port = controller.get_input_port(i)
        if port.get_name() not in sources:
            raise ConfigError(
                f"controller = {name!r}: input {port.get_name()!r} is no station or reference "
                "output"
            )
        builder.Connect(sources[port.get_name()], port)
    wanted = [f"{c}_valve_command" for c in station.cylinder_names]
    if station.HasInputPort("supply_pressure_setpoint"):
        wanted.append("supply_pressure_demand")
    for output in wanted:
        if not controller.HasOutputPort(output):
            raise ConfigError(f"controller = {name!r}: has no output {output!r}")
    for c in station.cylinder_names:
        builder.Connect(
            controller.GetOutputPort(f"{c}_valve_command"),
            station.GetInputPort(f"{c}_valve_command"),
        )
    if station.HasInputPort("supply_pressure_setpoint"):
        builder.Connect(
            controller.GetOutputPort("supply_pressure_demand"),
            station.GetInputPort("supply_pressure_setpoint"),
        )


class LoggedRows:
    """The rows of one signal in the loop's log; ``FindLog`` as a logger's.

    ``FindLog(root_context)`` gives an object with ``sample_times()`` and
    ``data()`` (those rows), as a ``VectorLogSink``'s log does. ``rows`` is a
    slice or an index array of the log's rows.
    """

    def __init__(self, sink: VectorLogSink, rows):
        self.sink, self.rows = sink, rows

    def FindLog(self, context):
        return _Rows(self.sink.FindLog(context), self.rows)


class _Rows:
    def __init__(self, log, rows):
        self.log, self.rows = log, rows

    def sample_times(self):
        return self.log.sample_times()

    def data(self):
        return self.log.data()[self.rows]


class LoggedSignals(Diagram):
    """Every logged port gathered into one vector: an input port per logged port, by name.

    ``rows`` gives each input's rows of the ``signals`` output.
    """

    def __init__(self, sizes: dict):
        super().__init__()
        builder = DiagramBuilder()
        gather = builder.AddSystem(Multiplexer(list(sizes.values())))
        gather.set_name("signals")
        self.rows, start = {}, 0
        for i, (name, size) in enumerate(sizes.items()):
            builder.ExportInput(gather.get_input_port(i), name)
            self.rows[name] = (start, start + size)
            start += size
        builder.ExportOutput(gather.get_output_port(), "signals")
        builder.BuildInto(self)
        self.set_name("logged_signals")


class _LogPlan:
    """The ports to log, and each signal's rows in them: ``(port key, start, stop)`` parts.

    A compiled block of the station (a chamber pair, a pump) is logged
    through its kernel's one or two exported vectors (``CraneStation.block_rows``),
    not port by port: each logged port costs a lookup at every sample, and
    the vectors hold every output.
    """

    def __init__(self, station):
        self.station = station
        self.ports, self.signals = {}, {}

    def port(self, name, port):
        self.ports[name] = port
        self.signals[name] = [(name, 0, port.size())]

    def parts(self, name, parts):
        self.signals[name] = parts

    def block_output(self, label, output, rows=None):
        """``(port key, start, stop)`` of ``output`` of the station's compiled block
        ``label`` (a cylinder's name or ``supply``; ``rows``: a sub-range of it),
        registering its kernel port."""
        key, start, stop = self.station.block_rows(label, output)
        self.ports.setdefault(key, self.station.GetOutputPort(key))
        if rows is not None:
            start, stop = start + rows[0], start + rows[1]
        return (key, start, stop)

    def rows(self, spans: dict, name):
        """The log rows of signal ``name``: a slice where they are contiguous."""
        index = [spans[key][0] + i for key, a, b in self.signals[name] for i in range(a, b)]
        if index == list(range(index[0], index[-1] + 1)):
            return slice(index[0], index[-1] + 1)
        return np.array(index)


# each chamber-pair output and its log name (<cylinder>_<name>)
PAIR_LOGS = {
    "pressures": "pressures",
    "flows": "flows",
    "energy": "energy",
    "valve_opening": "valve",
    "held_time": "held",
    "throttling_loss": "throttling",
    "return_volume": "return_volume",
}


def log_plan(config: CraneConfig, h: Handles) -> _LogPlan:
    """Every signal of interest, from station, controller and reference ports: the ports to
    log and each signal's rows in them (``_LogPlan``).

    The commands as applied (``<cylinder>_command``) are logged for every
    controller: the summary counts the saturations of a controller that does
    not count its own (``command_saturations``) from them.
    """
    station, controller = h.station, h.controller
    plan = _LogPlan(station)
    names = station.cylinder_names
    plan.port("plant_state", station.GetOutputPort("joint_state"))
    plan.port("desired", h.trajectory.GetOutputPort("desired_piston"))
    plan.port("tool_desired", h.trajectory.GetOutputPort("desired_tool"))
    held_state = controller.HasOutputPort("controller_state")  # the log row leads the state
    if held_state:
        plan.port("controller_state", controller.GetOutputPort("controller_state"))
    elif controller.HasOutputPort("control_log"):
        plan.port("control", controller.GetOutputPort("control_log"))
    if not held_state and controller.HasOutputPort("adapted_parameters"):
        plan.port("adapted_parameters", controller.GetOutputPort("adapted_parameters"))
    for c in names:  # the commands as the valves got them, whatever the controller
        plan.port(f"{c}_command", station.GetOutputPort(f"{c}_valve_command_applied"))
    # The force application's signals, from each pair's ``cylinder`` rows (CYLINDER_SIGNALS).
    signal = {name: i for i, name in enumerate(CYLINDER_SIGNALS)}
    for name in ("cylinder_force", "friction_force", "friction_work", "end_stop_work"):
        i = signal[name]
        plan.parts(name, [plan.block_output(c, "cylinder", (i, i + 1)) for c in names])
    for c in names:
        plan.parts(f"{c}_piston", [plan.block_output(c, "cylinder", (0, 2))])
        for output, log_name in PAIR_LOGS.items():
            plan.parts(f"{c}_{log_name}", [plan.block_output(c, output)])
    for output in station.supply_outputs():
        label = output if output == "supply_pressure" else f"supply_{output}"
        if station.block_rows("supply", output) is not None:  # through its kernel's vectors
            plan.parts(label, [plan.block_output("supply", output)])
        else:
            plan.port(label, station.GetOutputPort(label))
    return plan


def log_rows(config: CraneConfig, h: Handles, plan: _LogPlan, spans: dict) -> dict:
    """Each log name's rows (a slice or an index array) in the gathered signal vector whose
    port ``key`` occupies ``spans[key] = (start, stop)``. A controller that holds its state
    (``controller_state``) is logged as ``control``, the state's leading log row, and as
    ``controller_state`` itself when it adapts."""
    rows = {name: plan.rows(spans, name) for name in plan.signals}
    if "controller_state" in rows:
        state = rows.pop("controller_state")
        size = h.controller.GetOutputPort("control_log").size()
        rows["control"] = slice(state.start, state.start + size)
        if config.controller.adaptation.enabled:
            rows["controller_state"] = state
    return rows


def _add_loggers(builder, config: CraneConfig, h: Handles) -> dict:
    """The ``log_plan``'s signals on the mode's log period (``CraneConfig.log_period``).

    One ``VectorLogSink`` (``log_signals``) records them all, gathered by
    ``LoggedSignals``: one publish event per sample; each name maps to its rows.
    """
    plan = log_plan(config, h)
    gather = builder.AddSystem(
        LoggedSignals({name: port.size() for name, port in plan.ports.items()})
    )
    for name, port in plan.ports.items():
        builder.Connect(port, gather.GetInputPort(name))
    sink = LogVectorOutput(gather.GetOutputPort("signals"), builder, config.log_period())
    sink.set_name("log_signals")
    return {
        name: LoggedRows(sink, rows)
        for name, rows in log_rows(config, h, plan, gather.rows).items()
    }


def build_diagram(config: CraneConfig, meshcat=None, extend=None) -> Handles:
    """Build the closed loop for ``config``: station + controller + reference.

    The controller plug-in is prepared on the station's plant, then the
    station is finalized with the controller's rest pressures; every
    connection is between exported ports. ``meshcat`` adds a visualizer.
    ``extend(builder, handles)`` may add systems and loggers (into
    ``handles.loggers``) before the diagram is built; ``handles.diagram`` is
    ``None`` while it runs.
    """
    validate(config)
    station = CraneStation(config, setup_for(config.valve), meshcat)
    path = make_path(station.geometry, config.trajectory)
    q0 = path.start_joints()  # at rest at the path's start, holding the load
    prepared = controller_for(config.controller).prepare(config, station, q0)
    controller = prepared.system
    # A controller that holds its commands cannot close a loop through the pairs: they may
    # then compute every output in one call per stage.
    station.Finalize(prepared.initial_pressures, controller.HasAnyDirectFeedthrough())
    builder = DiagramBuilder()
    builder.AddSystem(station)
    builder.AddSystem(controller)
    trajectory = _add_reference(builder, config, path)
    _connect_controller(builder, config, station, controller, trajectory)
    handles = Handles(
        diagram=None,
        station=station,
        controller=controller,
        trajectory=trajectory,
        path=path,
        loggers={},
        q0=q0,
    )
    handles.loggers = _add_loggers(builder, config, handles)
    if extend is not None:
        extend(builder, handles)
    handles.diagram = builder.Build()
    handles.diagram.set_name("crane_closed_loop")
    return handles
