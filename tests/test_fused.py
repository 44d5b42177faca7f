"""Fused chamber pairs (``simulation.fuse_pairs``): one compiled block, the same run to the bit."""

import numpy as np
import pytest
from pydrake.systems.primitives import AffineSystem

from drake_crane.config import CYLINDERS, CraneConfig, run_config
from drake_crane.loop.build import build_diagram
from drake_crane.loop.run import simulate
from drake_crane.model.compiled_system import FusedSystem
from drake_crane.model.cylinders import CylinderMechanics
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.hydraulics import FourWayCylinder, SmimoChamberPair
from drake_crane.model.plant import make_plant
from drake_crane.model.station import SHARED_PAIR_INPUTS
from drake_crane.model.supplies.load_sensing import LoadSensing, LoadSensingSupply


def _kernels(diagram):
    """The names of the compiled kernels' parent blocks in ``diagram``."""
    return sorted(
        system.get_name()
        for system in diagram.GetSystems()
        if system.HasOutputPort("evaluation") and system.HasInputPort("plant_state")
    )


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
@pytest.mark.parametrize("mode", ["realistic", "ideal"])
def test_fused_pairs_run_bit_identically(valve, mode):
    """Every logged sample, the step and evaluation counts: the same with one block as with
    one block per pair, with a stuck valve engaging the opening limits."""
    config = run_config(valve, mode, 2.5, 1.5)
    config.faults.stuck_valve = "1"
    config.faults.stuck_valve_limit = 0.5
    fused = run_config(valve, mode, 2.5, 1.5)
    fused.faults = config.faults
    fused.simulation.fuse_pairs = True
    a, b = simulate(config), simulate(fused)
    assert (a.steps, a.derivative_evaluations) == (b.steps, b.derivative_evaluations)
    assert a.logs.keys() == b.logs.keys()
    for name in a.logs:
        np.testing.assert_array_equal(a.logs[name], b.logs[name], err_msg=name)
    assert a.pressure_clips == b.pressure_clips


def test_fused_diagram_has_one_block_for_both_pairs():
    config = run_config("smimo", "realistic", 2.5, 0.1)
    separate = build_diagram(config)
    assert _kernels(separate.station) == ["lift_chamber_pair", "tilt_chamber_pair"]
    config.simulation.fuse_pairs = True
    fused = build_diagram(config)
    assert _kernels(fused.station) == ["hydraulics"]
    block = fused.station.GetSubsystemByName("hydraulics")
    assert isinstance(block, FusedSystem)
    # each member answers with its own port names, on the fused block's ports
    lift, tilt = fused.station.chambers
    assert lift.GetOutputPort("pressures").get_name() == "lift_pressures"
    assert tilt.GetInputPort("valve_command").get_name() == "tilt_valve_command"
    # the shared inputs are one port
    assert lift.GetInputPort("supply_pressure").get_name() == "supply_pressure"
    assert tilt.GetInputPort("plant_state").get_name() == "plant_state"
    # the state is both pairs' state, in order
    separate_sizes = [
        separate.station.GetSubsystemByName(n).num_continuous_states()
        for n in ("lift_chamber_pair", "tilt_chamber_pair")
    ]
    assert block.num_continuous_states() == sum(separate_sizes)


@pytest.mark.parametrize("kind", ["load_sensing", "on_demand"])
def test_fused_pairs_feed_a_pump_bit_identically(kind):
    """A pump that reads the pairs' flows and pressures (and the controller's demand)."""
    runs = []
    for fuse in (False, True):
        config = run_config("smimo", "realistic", 2.5, 1.0)
        config.supply = kind
        config.simulation.fuse_pairs = fuse
        runs.append(simulate(config))
    a, b = runs
    assert a.steps == b.steps
    for name in a.logs:
        np.testing.assert_array_equal(a.logs[name], b.logs[name], err_msg=name)


@pytest.mark.parametrize("kind", [SmimoChamberPair, FourWayCylinder], ids=["smimo", "four_way"])
@pytest.mark.parametrize("held", [False, True], ids=["one_call", "held_outputs"])
def test_fused_block_equals_its_members_at_random_states(kind, held):
    """Derivatives and every output of the fused block, against each member alone, bit for
    bit, at random states, commands, plant states and supply pressures."""
    h = CraneConfig().hydraulics
    geometry = crane_geometry(make_plant()[0], CraneConfig())
    rng = np.random.default_rng(11)
    n = kind.NUM_COMMANDS

    def pair(k, cyl, p0):
        mechanics = CylinderMechanics(geometry.cylinders[k], k, cyl.friction, h, 2)
        return kind(f"pair{k}", cyl, h, p0, h.spool, (3.0,) * n, mechanics, held)

    members = {"lift": pair(0, h.lift, (8e6, 5e6)), "tilt": pair(1, h.tilt, (6e6, 7e6))}
    alone = {name: (s, s.CreateDefaultContext()) for name, s in members.items()}
    fused = FusedSystem("both", dict(members), SHARED_PAIR_INPUTS)
    context = fused.CreateDefaultContext()
    sizes = [s.num_continuous_states() for s in members.values()]
    for _ in range(10):
        q = [cyl.joint_angle(rng.uniform(0.05, cyl.stroke - 0.05)) for cyl in geometry.cylinders]
        plant_state = [*q, *rng.uniform(-0.3, 0.3, 2)]
        ps = rng.uniform(12e6, 19e6)
        states = [rng.uniform(-3.0, 3.0, size) for size in sizes]
        fused.GetInputPort("plant_state").FixValue(context, plant_state)
        fused.GetInputPort("supply_pressure").FixValue(context, [ps])
        fused.set_state(context, np.concatenate(states))
        for (name, (system, own)), z in zip(alone.items(), states):
            u = rng.uniform(-8.0, 8.0, n)
            fused.GetInputPort(f"{name}_valve_command").FixValue(context, u)
            system.GetInputPort("valve_command").FixValue(own, u)
            system.GetInputPort("plant_state").FixValue(own, plant_state)
            system.GetInputPort("supply_pressure").FixValue(own, [ps])
            system.set_state(own, z)
        derivatives = fused.derivatives(context)
        start = 0
        for (name, (system, own)), size in zip(alone.items(), sizes):
            np.testing.assert_array_equal(
                derivatives[start : start + size], system.derivatives(own)
            )
            start += size
            for port, _ in system.definition.outputs:
                np.testing.assert_array_equal(
                    fused.GetOutputPort(f"{name}_{port}").Eval(context),
                    system.GetOutputPort(port).Eval(own),
                    err_msg=f"{name} {port}",
                )


def test_fused_diagram_takes_a_pump_into_its_block():
    """A compiled pump joins the fused block: no supply system and no gathering multiplexers
    of its own, its state in the block's, its ports under ``supply_``."""
    config = run_config("smimo", "realistic", 2.5, 0.1)
    config.supply = "load_sensing"
    separate = build_diagram(config)
    config.simulation.fuse_pairs = True
    fused = build_diagram(config)
    names = {s.get_name() for s in fused.station.GetSystems()}
    assert {"supply", "supply_flows", "chamber_pressures"} & names == set()
    assert {"supply", "supply_flows", "chamber_pressures"} <= {
        s.get_name() for s in separate.station.GetSystems()
    }
    # alone, the pump's pressure reaches the pairs through a C++ map of its state
    pressure = separate.station.GetSubsystemByName("supply").GetSubsystemByName("supply_pressure")
    assert isinstance(pressure, AffineSystem)
    block = fused.station.GetSubsystemByName("hydraulics")
    sizes = [
        separate.station.GetSubsystemByName(n).num_continuous_states()
        for n in ("lift_chamber_pair", "tilt_chamber_pair", "supply")
    ]
    assert block.num_continuous_states() == sum(sizes)
    assert (
        fused.station.supply.GetOutputPort("supply_pressure").get_name() == "supply_supply_pressure"
    )
    assert not block.HasInputPort("supply_pressure")  # bound inside the block


def _pump_links(flow_rows=(2, 4)):
    links = {(n, "supply_pressure"): [("supply", "supply_pressure", 0, 1)] for n in CYLINDERS}
    links[("supply", "supply_flows")] = [(n, "flows", *flow_rows) for n in CYLINDERS]
    links[("supply", "chamber_pressures")] = [(n, "pressures", 0, 2) for n in CYLINDERS]
    links[("supply", "supply_openings")] = [(n, "supply_opening", 0, 2) for n in CYLINDERS]
    return links


def _fused_pump_mismatch(links):
    """The largest difference, over random states, between a block fusing both pairs and a
    load-sensing pump through ``links`` and the three systems alone, wired as the loop
    wires them (each pair reads the pump's pressure, the pump their flows and pressures)."""
    config = CraneConfig()
    h = config.hydraulics
    geometry = crane_geometry(make_plant()[0], config)
    rng = np.random.default_rng(5)
    members = {}
    for k, (name, cyl) in enumerate(zip(CYLINDERS, (h.lift, h.tilt))):
        mechanics = CylinderMechanics(geometry.cylinders[k], k, cyl.friction, h, 2)
        members[name] = SmimoChamberPair(name, cyl, h, (7e6, 6e6), h.spool, None, mechanics, False)
    members["supply"] = LoadSensingSupply(h, LoadSensing())
    alone = {name: (s, s.CreateDefaultContext()) for name, s in members.items()}
    fused = FusedSystem("all", dict(members), ("plant_state",), links)
    context = fused.CreateDefaultContext()
    sizes = [s.num_continuous_states() for s in members.values()]
    worst = 0.0
    for _ in range(10):
        q = [cyl.joint_angle(rng.uniform(0.05, cyl.stroke - 0.05)) for cyl in geometry.cylinders]
        plant_state = [*q, *rng.uniform(-0.3, 0.3, 2)]
        states = [rng.uniform(-2.0, 2.0, size) for size in sizes]
        fused.GetInputPort("plant_state").FixValue(context, plant_state)
        fused.set_state(context, np.concatenate(states))
        supply, own = alone["supply"]
        supply.set_state(own, states[-1])
        ps = supply.GetOutputPort("supply_pressure").Eval(own)
        flows, pressures, openings = [], [], []
        for name, z in zip(CYLINDERS, states):
            system, pair = alone[name]
            u = rng.uniform(-8.0, 8.0, 2)
            fused.GetInputPort(f"{name}_valve_command").FixValue(context, u)
            system.GetInputPort("valve_command").FixValue(pair, u)
            system.GetInputPort("plant_state").FixValue(pair, plant_state)
            system.GetInputPort("supply_pressure").FixValue(pair, ps)
            system.set_state(pair, z)
            flows += list(system.GetOutputPort("flows").Eval(pair)[2:4])
            pressures += list(system.GetOutputPort("pressures").Eval(pair))
            openings += list(system.GetOutputPort("supply_opening").Eval(pair))
        supply.GetInputPort("supply_flows").FixValue(own, flows)
        supply.GetInputPort("chamber_pressures").FixValue(own, pressures)
        supply.GetInputPort("supply_openings").FixValue(own, openings)
        derivatives, start = fused.derivatives(context), 0
        for (name, (system, own)), size in zip(alone.items(), sizes):
            got, want = derivatives[start : start + size], system.derivatives(own)
            worst = max(worst, np.max(np.abs(got - want)))
            start += size
            for port in system.output_names():
                got = fused.GetOutputPort(f"{name}_{port}").Eval(context)
                worst = max(worst, np.max(np.abs(got - system.GetOutputPort(port).Eval(own))))
    return worst


def test_fused_pump_equals_the_wired_systems_at_random_states():
    """Bit for bit; linking the pump to the chambers' total flows [Q_a, Q_b] instead of the
    flows drawn from supply [Q_sa, Q_sb] is caught."""
    assert _fused_pump_mismatch(_pump_links()) == 0.0
    assert _fused_pump_mismatch(_pump_links(flow_rows=(0, 2))) > 0.0
