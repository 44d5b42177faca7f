"""The block-diagram export: meaningful names everywhere, SVG through Graphviz, DOT without it,
the loggers left out unless asked for, the power-flow recorder only with ``--verify``."""

import re
import shutil

import pydot
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, PassThrough

from drake_crane.cli.main import main
from drake_crane.config import load_config
from drake_crane.loop.build import build_diagram
from drake_crane.model.compiled_system import CompiledSystem
from drake_crane.verification.power_flows import recorder_extension
from drake_crane.viz import block_diagram as diagram_export
from drake_crane.viz.block_diagram import (
    DEFAULT_SYSTEM_NAME,
    build_full,
    default_names,
    graph_names,
    hide_loggers,
)

# The blocks the acceptance names: the station (with its plant, both chamber pairs, the supply
# and the sensors), the controller and the trajectory source beside it, and the logger (one of
# every signal, gathered by name).
REQUIRED = (
    "crane_station",
    "crane_plant",
    "sensors",
    "vdc_controller",
    "rectangle_trajectory",
    "supply",
    "log_signals",
)
CHAMBERS = {
    "smimo": ("lift_chamber_pair", "tilt_chamber_pair"),
    "four_way": ("lift_four_way_cylinder", "tilt_four_way_cylinder"),
}


def setups():
    params = []
    for valve in ("smimo", "four_way"):
        for mode in ("ideal", "realistic"):
            config = load_config()
            config.valve, config.mode = valve, mode
            params.append(pytest.param(config, id=f"{valve}-{mode}"))
    return params


@pytest.mark.parametrize("config", setups())
def test_every_system_has_a_meaningful_name(config):
    names = graph_names(build_full(config, verify=True).diagram.GetGraphvizString())
    assert set(REQUIRED + CHAMBERS[config.valve.name]) <= set(names)
    # Drake's defaults ("drake/systems/Demultiplexer@0000558f...") show as unnamed blocks.
    assert [n for n in names if DEFAULT_SYSTEM_NAME.search(n)] == []


@pytest.mark.parametrize("config", setups())
def test_every_port_has_a_meaningful_name(config):
    """Every block of the closed loop and of the station names its ports; inside the
    compiled blocks only Drake's own primitives keep their positional names."""
    handles = build_full(config, verify=True)
    diagram = handles.diagram
    assert default_names(diagram.GetGraphvizString(max_depth=1)) == []
    # One level down (in the station, the controller, the logger), Drake's C++ primitives
    # (a pass-through, a demultiplexer) are named blocks with Drake's port names; every
    # other block names its ports.
    primitive = {
        s.get_name()
        for block in diagram.GetSystems()
        if hasattr(block, "GetSystems")
        for s in block.GetSystems()
        if type(s).__name__
        in ("PassThrough", "Demultiplexer", "Multiplexer", "Gain", "TrajectorySource")
    }
    unnamed = default_names(diagram.GetGraphvizString(max_depth=2))
    assert [n for n in unnamed if n.split(".")[0] not in primitive] == []
    compiled = [s for s in diagram_export.walk(diagram) if isinstance(s, CompiledSystem)]
    inner = {type(s).__name__ for block in compiled for s in block.GetSystems()}
    primitives = {
        "CompiledKernel",  # a compiled block's Python kernel; its own ports are named
        "Integrator",
        "Multiplexer",
        "Demultiplexer",
        "MatrixGain",
        "TrajectorySource",
        "ConstantVectorSource",
    }
    assert len(compiled) >= 2 and "CompiledKernel" in inner and inner <= primitives


def test_the_station_is_one_block_beside_the_controller_and_the_reference():
    """At the top: the station, the controller, the reference and the loggers; inside the
    station one chamber-pair block per cylinder, and its ports exported by name."""
    handles = build_diagram(load_config())
    top = {s.get_name() for s in handles.diagram.GetSystems()}
    assert {"crane_station", "vdc_controller", "rectangle_trajectory"} <= top
    assert top - {"crane_station", "vdc_controller", "rectangle_trajectory"} <= {
        "log_signals",
        "logged_signals",
    }
    station = handles.station
    inside = {s.get_name() for s in station.GetSystems()}
    assert set(CHAMBERS["smimo"]) <= inside and "crane_plant" in inside
    for c in ("lift", "tilt"):
        assert station.GetInputPort(f"{c}_valve_command").size() == 2
        for port in ("piston_state", "pressures", "pressures_measured", "energy"):
            assert station.HasOutputPort(f"{c}_{port}")


def test_default_names_are_found():
    """The checker flags unnamed systems and positional port names, and only those."""
    builder = DiagramBuilder()
    builder.AddSystem(Demultiplexer([1, 1]))
    named = builder.AddSystem(PassThrough(2))
    named.set_name("named_pass")
    bad = default_names(builder.Build().GetGraphvizString())
    assert "<unnamed Demultiplexer>" in bad and "<unnamed Diagram>" in bad
    assert sorted(n.split(".")[-1] for n in bad if "." in n) == ["u", "u0", "y", "y0", "y1"]
    assert "named_pass.u" in bad


def _edges(dot_text):
    """``(from node, to node)`` of every edge in a Graphviz string."""
    return re.findall(r"^(s\d+)\S* -> (s\d+)", dot_text, re.M)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pyparsing, inside pydot
@pytest.mark.parametrize("depth", [1, 2])
def test_hiding_the_loggers_keeps_every_other_block_and_edge(depth):
    dot = build_full(load_config(), verify=True).diagram.GetGraphvizString(max_depth=depth)
    hidden = hide_loggers(dot)
    names, kept = graph_names(dot), graph_names(hidden)
    loggers = {n for n in names if n.startswith("log_")}
    assert "log_signals" in loggers and "log_power_flows" in loggers
    assert set(kept) == set(names) - loggers
    # Every edge that ends at a kept block is still there; the others are gone.
    ids = dict(re.findall(r"^(s\d+) \[shape=none.*?name=([^<\n]+)", dot, re.M | re.S))
    expected = [e for e in _edges(dot) if not ids.get(e[1], "").startswith("log_")]
    assert _edges(hidden) == expected and len(expected) < len(_edges(dot))
    (graph,) = pydot.graph_from_dot_data(hidden)  # still a graph Graphviz reads
    assert graph.get_name() == pydot.graph_from_dot_data(dot)[0].get_name()


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz dot is not installed")
def test_cli_writes_an_svg_with_every_block_named(tmp_path, capsys):
    out = tmp_path / "crane.svg"
    assert main(["diagram", "--out", str(out)]) == 0
    svg = out.read_text()
    assert svg.lstrip().startswith("<?xml") and "</svg>" in svg
    for name in REQUIRED[:-1] + CHAMBERS["smimo"]:
        assert f"name={name}" in svg, name
    assert "power_flow_recorder" not in svg and "name=log_" not in svg
    assert str(out) in capsys.readouterr().out
    assert main(["diagram", "--loggers", "--out", str(out)]) == 0
    svg = out.read_text()
    assert "name=log_signals" in svg and "log_power_flows" not in svg
    assert main(["diagram", "--verify", "--loggers", "--out", str(out)]) == 0
    svg = out.read_text()
    assert "name=log_signals" in svg and "name=log_power_flows" in svg


def _systems(dot_text):
    return set(graph_names(dot_text))


def test_the_diagram_is_what_simulate_runs_and_verify_adds_the_recorder(tmp_path):
    """Default: exactly the systems of ``build_diagram`` (simulate's loop); ``--verify``:
    verify's, in the configured mode as verify's, the recorder added and nothing else."""
    plain, ideal, checked = (tmp_path / f"{n}.dot" for n in ("plain", "ideal", "verify"))
    assert main(["diagram", "--loggers", "--out", str(plain)]) == 0
    simulated = build_diagram(load_config()).diagram
    assert _systems(plain.read_text()) == _systems(simulated.GetGraphvizString(max_depth=2))
    assert "power_flow_recorder" not in _systems(plain.read_text())
    assert main(["diagram", "--verify", "--mode", "ideal", "--loggers", "--out", str(checked)]) == 0
    config = load_config()
    config.mode = "ideal"
    verified = build_diagram(config, extend=recorder_extension(config)).diagram
    assert _systems(checked.read_text()) == _systems(verified.GetGraphvizString(max_depth=2))
    assert main(["diagram", "--mode", "ideal", "--loggers", "--out", str(ideal)]) == 0
    added = _systems(checked.read_text()) - _systems(ideal.read_text())
    assert added == {"power_flow_recorder", "log_power_flows"}


def test_the_3dof_station_has_a_chamber_pair_block_per_cylinder():
    """The telescope's crane: three chamber-pair blocks (lift, tilt, extension) in the
    station, each with its named ports."""
    config = load_config()
    config.crane.urdf, config.trajectory = "hiab_xs031_3dof.urdf", "diamond"
    station = build_diagram(config).station
    inside = {s.get_name() for s in station.GetSystems()}
    for c in ("lift", "tilt", "extension"):
        assert f"{c}_chamber_pair" in inside
        assert station.GetInputPort(f"{c}_valve_command").size() == 2
        assert station.HasOutputPort(f"{c}_pressures_measured")
    assert station.GetOutputPort("joint_state").size() == 6
