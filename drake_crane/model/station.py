"""The crane as a station: plant, cylinders, hydraulics, supply and sensors in one Diagram.

After Drake's ``ManipulationStation``: ``CraneStation(config, setup)`` makes
the ``MultibodyPlant`` (and, with a Meshcat, the scene graph), so that a
controller can be prepared from the plant and the crane geometry; then
``Finalize(initial_pressures)`` adds the rest and exports every port a
controller may use or command, named per cylinder from the crane
description (``<cylinder>_...``), and a crane with more cylinders needs no
change here.

Inputs: ``<cylinder>_valve_command`` (the valve set-up's commands [V]),
``supply_pressure_setpoint`` [Pa] where the supply takes one, and
``applied_spatial_force`` (the plant's, for disturbances).

Outputs, true: ``joint_state`` ``[q, v]``, ``<cylinder>_piston_state``
``[x, xdot]``, ``<cylinder>_pressures`` ``[p_a, p_b]``, ``supply_pressure``;
the books: every other output of each chamber pair as
``<cylinder>_<output>`` (eq. 33's ``energy``, ``flows``,
``valve_opening``, ``held_time``, ``throttling_loss``, ``return_volume``,
``cylinder``, ...), the valve commands as applied
(``<cylinder>_valve_command_applied``) and every supply output as
``supply_<output>``; for verification ``reaction_forces`` and
``generalized_acceleration`` (the plant's). Outputs, measured (the sensors
of Sec. VI, ``sensors``): ``<cylinder>_piston_position_measured``,
``joint_position_measured``, ``<cylinder>_pressures_measured`` and
``supply_pressure_measured``.

Direct feedthrough is declared exactly: with ``exact_feedthrough`` (the
default) no output reads a valve command at the same instant except the
flows and openings of valves without a spool model, so a continuous
controller may read any other output. A controller that holds its commands
(no direct feedthrough of its own) may pass ``False``: each pair then
computes every output in one call per stage, as the same values.
"""

import math

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Demultiplexer,
    Gain,
    Multiplexer,
    PassThrough,
    TrajectoryLinearSystem,
)
from pydrake.trajectories import PiecewisePolynomial

from drake_crane.config import ConfigError, CraneConfig
from drake_crane.model.compiled_system import CompiledSystem, FusedSystem
from drake_crane.model.cylinders import CylinderForceApplication, CylinderMechanics
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.plant import make_plant
from drake_crane.model.sensors import CraneSensors
from drake_crane.model.supplies import SUPPLY_INPUTS, make_supply

# The inputs every chamber pair reads from the same source: one port when fused.
SHARED_PAIR_INPUTS = ("plant_state", "supply_pressure")

# What feeds each supply input the pairs can feed: a pair output and its rows, per cylinder.
SUPPLY_FEEDS = {
    "supply_flows": ("flows", 2, 4),  # [Q_sa, Q_sb] of [Q_a, Q_b, Q_sa, Q_sb]
    "chamber_pressures": ("pressures", 0, 2),
    "supply_openings": ("supply_opening", 0, 2),
}

# The chamber-pair outputs the station exports under ``<cylinder>_<output>``, beside
# ``pressures`` and ``piston_state``; ``generalized_force`` stays inside (the plant's).
PAIR_INTERNAL = ("generalized_force",)


class CraneStation(Diagram):
    """The crane's hardware as one named Diagram (``crane_station``); see the module.

    ``setup``: the valve set-up (``ValveSetup``: its ``chamber_pair`` and
    command count); ``meshcat``: also draw the crane there.
    """

    def __init__(self, config: CraneConfig, setup, meshcat=None):
        super().__init__()
        self.config, self.setup = config, setup
        self._builder = DiagramBuilder()
        self.plant, self.scene_graph = make_plant(
            self._builder, scene_graph=meshcat is not None, urdf=config.crane.urdf
        )
        self.geometry = crane_geometry(self.plant, config)
        self.cylinder_names = tuple(name for name, _ in config.cylinders())
        self.meshcat = meshcat
        self.chambers, self.supply = [], None

    def Finalize(self, initial_pressures, exact_feedthrough=True):
        """Add the hydraulics, supply and sensors and export the ports.

        ``initial_pressures``: each cylinder's ``(p_a, p_b)`` at rest [Pa] (the
        controller's choice: a SMIMO law picks its meter-out floor).
        """
        builder, config, plant = self._builder, self.config, self.plant
        forces = builder.AddSystem(CylinderForceApplication(self.geometry))
        builder.Connect(
            forces.GetOutputPort("generalized_force"),
            plant.get_applied_generalized_force_input_port(),
        )
        supply = make_supply(config).system()
        self.chambers, fused_supply = self._add_hydraulics(
            initial_pressures, exact_feedthrough, forces, supply
        )
        self.supply = fused_supply or self._add_supply(supply)
        self._export(builder)
        if self.meshcat is not None:
            from pydrake.geometry import MeshcatVisualizer  # noqa: PLC0415

            MeshcatVisualizer.AddToBuilder(builder, self.scene_graph, self.meshcat)
        builder.BuildInto(self)
        self.set_name("crane_station")
        self._builder = None

    def _add_hydraulics(self, p_init, exact, forces, supply):
        """One chamber-pair system per cylinder, with its cylinder's kinematics and force.

        With ``simulation.fuse_pairs`` the pairs run as one compiled block
        (``FusedSystem``, named ``hydraulics``) that a compiled supply (a pump)
        joins; the returned members stand in for the pairs (and that supply).
        """
        builder, config, setup, plant = self._builder, self.config, self.setup, self.plant
        per = setup.commands_per_cylinder
        limits = [math.inf] * setup.num_commands(len(self.cylinder_names))
        if config.faults.stuck_valve != "":
            limits[int(config.faults.stuck_valve)] = config.faults.stuck_valve_limit
        spool = config.hydraulics.spool if config.mode == "realistic" else None
        sections = make_supply(config).valve_sections()  # load-holding checks, port reliefs
        pairs, pairs_of = {}, config.cylinders()
        for k, (name, cyl) in enumerate(pairs_of):
            mechanics = CylinderMechanics(
                self.geometry.cylinders[k], k, cyl.friction, config.hydraulics, len(pairs_of)
            )
            pairs[name] = setup.chamber_pair(
                name,
                cyl,
                config,
                p_init[k],
                spool=spool,
                opening_limits=limits[k * per : (k + 1) * per],
                mechanics=mechanics,
                held_outputs=exact,
                **sections,
            )
        fused_supply = None
        if config.simulation.fuse_pairs:
            members, links = dict(pairs), {}
            if isinstance(supply, CompiledSystem):
                members["supply"], links = supply, self._supply_links(supply, pairs)
            fused = builder.AddSystem(FusedSystem("hydraulics", members, SHARED_PAIR_INPUTS, links))
            fused.compile()
            builder.Connect(plant.get_state_output_port(), fused.GetInputPort("plant_state"))
            chambers = [fused.members[name] for name in pairs]
            fused_supply = fused.members.get("supply")
        else:
            chambers = [builder.AddSystem(system) for system in pairs.values()]
            for system in chambers:
                system.compile()
                builder.Connect(plant.get_state_output_port(), system.GetInputPort("plant_state"))
        for name, system in zip(self.cylinder_names, chambers):
            builder.Connect(
                system.GetOutputPort("generalized_force"),
                forces.GetInputPort(f"{name}_generalized_force"),
            )
        return chambers, fused_supply

    def _supply_inputs(self, supply) -> set:
        """The input ports ``supply`` declares (a ``ConfigError`` for one the station cannot
        feed)."""
        wanted = {supply.get_input_port(i).get_name() for i in range(supply.num_input_ports())}
        unknown = wanted - set(SUPPLY_INPUTS)
        if unknown:
            raise ConfigError(f"supply = {self.config.supply.name!r}: unknown inputs {unknown}")
        return wanted

    def _supply_links(self, supply, pairs) -> dict:
        """``FusedSystem`` links of a compiled supply fused with the pairs: the
        ``SUPPLY_FEEDS`` that ``_add_supply`` wires through multiplexers, bound inside."""
        links = {(name, "supply_pressure"): [("supply", "supply_pressure", 0, 1)] for name in pairs}
        wanted = self._supply_inputs(supply)
        for port, (output, start, stop) in SUPPLY_FEEDS.items():
            if port in wanted:
                links[("supply", port)] = [(name, output, start, stop) for name in pairs]
        return links

    def _add_supply(self, supply):
        """The configured supply, fed with what it declares it needs."""
        builder = self._builder
        supply = builder.AddSystem(supply)
        if isinstance(supply, CompiledSystem):
            supply.compile()
        wanted = self._supply_inputs(supply)
        for port, (output, start, stop) in SUPPLY_FEEDS.items():
            if port in wanted:
                sources = [c.GetOutputPort(output) for c in self.chambers]
                builder.Connect(
                    _gather(builder, port, sources, start, stop), supply.GetInputPort(port)
                )
        inputs = {}  # fused pairs share one supply-pressure input
        for chamber in self.chambers:
            port = chamber.GetInputPort("supply_pressure")
            inputs[(port.get_system().get_name(), int(port.get_index()))] = port
        for port in inputs.values():
            builder.Connect(supply.GetOutputPort("supply_pressure"), port)
        return supply

    def _valve_flow_fault(self, name, n):
        """Worn valves: from ``faults.valve_flow_error_time`` on, the command times
        ``1 + error`` (eqs. 7-9 are linear in the opening), as a C++ time-varying gain."""
        f = self.config.faults
        worn = (1.0 + f.valve_flow_error) * np.eye(n)
        if f.valve_flow_error_time > 0:
            end = max(self.config.duration(), f.valve_flow_error_time) + 1.0
            gain = PiecewisePolynomial.ZeroOrderHold(
                [0.0, f.valve_flow_error_time, end], [np.eye(n), worn, worn]
            )
        else:
            gain = PiecewisePolynomial(worn)
        none = PiecewisePolynomial(np.zeros((0, 0)))
        fault = self._builder.AddSystem(
            TrajectoryLinearSystem(
                none,
                PiecewisePolynomial(np.zeros((0, n))),
                PiecewisePolynomial(np.zeros((n, 0))),
                gain,
            )
        )
        fault.set_name(f"{name}_valve_flow_fault")
        return fault

    def _export(self, builder):
        """Export the inputs, the true and the measured outputs (see the module)."""
        config, plant, names = self.config, self.plant, self.cylinder_names
        per = self.setup.commands_per_cylinder
        for name, system in zip(names, self.chambers):
            if config.faults.valve_flow_error != 0:
                entry = self._valve_flow_fault(name, per)
            else:
                entry = builder.AddSystem(PassThrough(per))
                entry.set_name(f"{name}_valve_command")
            builder.ExportInput(entry.get_input_port(), f"{name}_valve_command")
            builder.Connect(entry.get_output_port(), system.GetInputPort("valve_command"))
            builder.ExportOutput(entry.get_output_port(), f"{name}_valve_command_applied")
        if self.supply.HasInputPort("pressure_setpoint"):
            builder.ExportInput(
                self.supply.GetInputPort("pressure_setpoint"), "supply_pressure_setpoint"
            )
        builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")
        builder.ExportOutput(plant.get_state_output_port(), "joint_state")
        builder.ExportOutput(plant.get_reaction_forces_output_port(), "reaction_forces")
        builder.ExportOutput(
            plant.get_generalized_acceleration_output_port(), "generalized_acceleration"
        )
        for name, system in zip(names, self.chambers):
            for output in system.output_names():
                if output not in PAIR_INTERNAL:
                    builder.ExportOutput(system.GetOutputPort(output), f"{name}_{output}")
        # The compiled blocks' kernel vectors, which carry every output of a block in one or
        # two ports, so that a logger reads a block's outputs in one or two lookups.
        exported = set()
        for system in (*self.chambers, self.supply):
            if not hasattr(system, "output_rows"):
                continue
            for output in system.output_names():
                kernel, _, _ = system.output_rows(output)
                key = f"{system.get_name()}_{kernel}"  # fused members share their block's
                if key not in exported:
                    exported.add(key)
                    builder.ExportOutput(system.GetOutputPort(kernel), key)
        for port in output_names(self.supply):
            label = port if port == "supply_pressure" else f"supply_{port}"
            builder.ExportOutput(self.supply.GetOutputPort(port), label)
        reading = self.supply.GetOutputPort("supply_pressure")
        error = config.faults.supply_sensor_error
        if error != 0:  # a miscalibrated supply-pressure transducer
            transducer = builder.AddSystem(Gain(1.0 + error, 1))
            transducer.set_name("supply_pressure_transducer")
            builder.Connect(reading, transducer.get_input_port())
            reading = transducer.get_output_port()
        builder.ExportOutput(reading, "supply_pressure_measured")
        self._export_sensors(builder)

    def _export_sensors(self, builder):
        config, names = self.config, self.cylinder_names
        n = len(names)
        sensors = builder.AddSystem(
            CraneSensors(
                self.geometry, config.sensors, config.controller.sample_period, config.duration()
            )
        )
        builder.Connect(self.plant.get_state_output_port(), sensors.GetInputPort("joint_state"))
        for name, system in zip(names, self.chambers):
            builder.Connect(
                system.GetOutputPort("pressures"), sensors.GetInputPort(f"{name}_pressures")
            )
        split = builder.AddSystem(Demultiplexer([1] * n + [n] + [2] * n))
        split.set_name("readings")
        builder.Connect(sensors.get_output_port(), split.get_input_port())
        for k, name in enumerate(names):
            builder.ExportOutput(split.get_output_port(k), f"{name}_piston_position_measured")
            builder.ExportOutput(split.get_output_port(n + 1 + k), f"{name}_pressures_measured")
        builder.ExportOutput(split.get_output_port(n), "joint_position_measured")

    def block_rows(self, label: str, output: str):
        """``(station port, start, stop)``: where output ``output`` of the block behind
        ``label`` (a cylinder's name, or ``supply``) lies in an exported kernel vector; ``None``
        for a block that is not compiled (a C++ supply)."""
        system = (
            self.supply if label == "supply" else self.chambers[self.cylinder_names.index(label)]
        )
        if not hasattr(system, "output_rows"):
            return None
        kernel, start, stop = system.output_rows(output)
        return f"{system.get_name()}_{kernel}", start, stop

    def supply_outputs(self) -> list:
        """The supply's output names (exported as ``supply_<name>``, or ``supply_pressure``)."""
        return output_names(self.supply)


def output_names(system) -> list:
    """A block's output names: a compiled block's own (not its kernel vectors), else its
    ports'."""
    if hasattr(system, "output_names"):
        return list(system.output_names())
    return [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]


def _gather(builder, name, ports, start, stop):
    """A multiplexer named ``name`` over rows ``start:stop`` of each of ``ports``."""
    mux = builder.AddSystem(Multiplexer([stop - start] * len(ports)))
    mux.set_name(name)
    for i, port in enumerate(ports):
        if (start, stop) != (0, port.size()):
            parts = [n for n in (start, stop - start, port.size() - stop) if n > 0]
            split = builder.AddSystem(Demultiplexer(parts))
            split.set_name(f"{name}_{i}")
            builder.Connect(port, split.get_input_port())
            port = split.get_output_port(1 if start > 0 else 0)
        builder.Connect(port, mux.get_input_port(i))
    return mux.get_output_port()
