"""Fused chamber pairs (``simulation.fuse_pairs``): one compiled block, the same run to the bit."""

import numpy as np
import pytest

from drake_crane.config import run_config
from drake_crane.loop.build import build_diagram
from drake_crane.loop.run import simulate
from drake_crane.model.compiled_system import FusedSystem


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
    assert _kernels(separate.diagram) == ["lift_chamber_pair", "tilt_chamber_pair"]
    config.simulation.fuse_pairs = True
    fused = build_diagram(config)
    assert _kernels(fused.diagram) == ["hydraulics"]
    block = fused.diagram.GetSubsystemByName("hydraulics")
    assert isinstance(block, FusedSystem)
    # each member answers with its own port names, on the fused block's ports
    lift, tilt = fused.chambers
    assert lift.GetOutputPort("pressures").get_name() == "lift_pressures"
    assert tilt.GetInputPort("valve_command").get_name() == "tilt_valve_command"
    # the shared inputs are one port
    assert lift.GetInputPort("supply_pressure").get_name() == "supply_pressure"
    assert tilt.GetInputPort("plant_state").get_name() == "plant_state"
    # the state is both pairs' state, in order
    separate_sizes = [
        separate.diagram.GetSubsystemByName(n).num_continuous_states()
        for n in ("lift_chamber_pair", "tilt_chamber_pair")
    ]
    assert block.num_continuous_states() == sum(separate_sizes)


@pytest.mark.parametrize("kind", ["load_sensing", "on_demand"])
def test_fused_pairs_feed_a_pump_bit_identically(kind):
    """A pump that reads the pairs' flows and pressures (and the controller's demand)."""
    runs = []
    for fuse in (False, True):
        config = run_config("smimo", "realistic", 2.5, 1.0)
        config.supply.kind = kind
        config.simulation.fuse_pairs = fuse
        runs.append(simulate(config))
    a, b = runs
    assert a.steps == b.steps
    for name in a.logs:
        np.testing.assert_array_equal(a.logs[name], b.logs[name], err_msg=name)
