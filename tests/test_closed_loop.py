"""The closed loop end to end: short runs in the default suite, the 12-cell matrix marked slow."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import run_cli

from drake_crane.config import CYLINDERS, DEFAULT_YAML, CraneConfig, default_yaml, load_config
from drake_crane.config import run_config as _config
from drake_crane.loop.build import build_diagram
from drake_crane.loop.metrics import indicator, summary
from drake_crane.loop.run import simulate


def _check_physical(results):
    c = results.config.hydraulics
    for name in CYLINDERS:
        for key in ("piston", "pressures", "flows", "energy"):
            assert np.all(np.isfinite(results.logs[f"{name}_{key}"]))
        p = results.logs[f"{name}_pressures"]
        assert p.min() >= c.return_pressure and p.max() <= c.supply_pressure
    assert np.all(np.isfinite(results.logs["plant_state"]))


def test_default_yaml_is_generated_from_the_dataclass_defaults():
    """One source: the shipped file is ``default_yaml()``, the defaults and their cited
    sources as the dataclasses hold them; write it again with
    ``python -c "from drake_crane.config import default_yaml; print(default_yaml(), end='')"
    > drake_crane/default.yaml``."""
    assert DEFAULT_YAML.read_text() == default_yaml()
    # SimulatorConfig has no __eq__; its repr lists every field.
    assert repr(load_config()) == repr(CraneConfig())
    assert "bulk_modulus: 8.0e+8        # [R] 800 MPa (oil with hoses)" in default_yaml()


@pytest.mark.parametrize("mode,max_error", [("ideal", 1e-6), ("realistic", 2e-3)])
@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_short_run_tracks(valve, mode, max_error):
    """Ideal mode tracks exactly; realistic mode is stable and within 2 mm."""
    results = simulate(_config(valve, mode, 2.5, stop_time=1.5))
    _check_physical(results)
    for k in range(2):
        err = results.logs["desired"][k] - results.logs[f"{CYLINDERS[k]}_piston"][0]
        assert np.max(np.abs(err)) < max_error
    if mode == "ideal":
        assert sum(sum(v.values()) for v in results.pressure_clips.values()) == 0


def test_starts_in_static_equilibrium():
    """At t = 0 the pressures hold the crane: the plant does not move before the path does.

    Logged every 1 ms, which keeps the steps at 1 ms: at ideal mode's natural steps
    (10 ms log) the integrator's own error (accuracy 1e-3) is 5e-7 m/s here.
    """
    c = _config("four_way", "ideal", 5.0, stop_time=0.05)
    c.simulation.ideal_log_period = c.simulation.log_period
    h = build_diagram(c)
    r = simulate(c, h)
    for k, name in enumerate(CYLINDERS):
        sag = r.logs[f"{name}_piston"][1] - r.logs["desired"][2 + k]
        assert np.max(np.abs(sag)) < 1e-7


def test_cli_json_summary():
    out = run_cli(
        *("simulate", "--valve", "four_way", "--tf", "2.5", "--mode", "ideal", "--json"),
        *("--config", "/dev/stdin"),
        stdin="simulation: {stop_time: 0.2}\n",
    )
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert set(report) >= {
        "valve",
        "mode",
        "t_f",
        "sim_time_s",
        "wall_time_s",
        "realtime_factor",
        "pressure_clips",
        "cylinders",
    }
    assert report["valve"] == "four_way" and report["sim_time_s"] == pytest.approx(0.2)
    assert [c["name"] for c in report["cylinders"]] == ["lift", "tilt"]


@pytest.mark.parametrize(
    "yaml_text,field",
    [
        ("hydraulics: {lift: {bore: 0.08}}", "hydraulics.lift.bore"),
        ("hydraulics: {lift: {bore_diameter: -0.08}}", "hydraulics.lift.bore_diameter"),
        ("hydraulics: {tilt: {stroke: 0}}", "hydraulics.tilt.stroke"),
        ("hydraulics: {supply_pressure: 1.0e+6}", "hydraulics.supply_pressure"),
        ("trajectory: {t_f: -1}", "trajectory.t_f"),
        (
            "trajectory: {corners: [[2.2, 0.2], [5.0, 0.2], [3.3, 1.4], [2.2, 1.4]]}",
            "trajectory.corners",
        ),
        (
            "trajectory: {corners: [[1.2, 0.6], [3.3, 0.2], [3.3, 1.4], [2.2, 1.4]]}",
            "trajectory.corners",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(yaml_text, field):
    out = run_cli("simulate", "--tf", "2.5", "--config", "/dev/stdin", stdin=yaml_text + "\n")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in out.stderr


@pytest.mark.slow
@pytest.mark.parametrize("valve", ["smimo", "four_way"])
@pytest.mark.parametrize("t_f", [2.5, 5.0, 10.0])
def test_ideal_acceptance_matrix(valve, t_f):
    """Ideal mode: every indicator at most 0.002 s over the whole path.

    (Realistic mode's cells, no worse than the paper's Table II, are checked on
    the six-case reproduction in test_reproduce.py.)
    """
    results = simulate(_config(valve, "ideal", t_f))
    _check_physical(results)
    report = summary(results)
    print(
        json.dumps({k: report[k] for k in ("valve", "mode", "t_f", "wall_time_s")}),
        [(c["indicator_s"], c["energy_kJ"]) for c in report["cylinders"]],
    )
    for k in range(2):
        assert indicator(results, k) <= 0.002


def test_payload_changes_the_load(config):
    light = simulate(_config("smimo", "ideal", 5.0, stop_time=0.1))
    heavy_cfg = dataclasses.replace(_config("smimo", "ideal", 5.0, stop_time=0.1), payload_kg=475.0)
    heavy = simulate(heavy_cfg)
    assert heavy.logs["cylinder_force"][0, 0] > light.logs["cylinder_force"][0, 0] + 20e3


@pytest.mark.parametrize(
    "command", ["simulate", "verify", "reproduce", "diagram", "animate", "robustness", "sweep"]
)
def test_every_subcommand_has_help(command):
    out = run_cli(command, "--help")
    assert out.returncode == 0 and "usage: drake-crane" in out.stdout and not out.stderr


def test_divergence_guard_names_the_bad_state_and_a_hint():
    """The run monitor stops on a non-finite state (naming it) or a runaway joint speed."""
    from pydrake.systems.framework import EventStatus

    from drake_crane.loop.run import _monitor

    h = build_diagram(_config("smimo", "realistic", 2.5, stop_time=0.1))
    monitor = _monitor(h)
    context = h.diagram.CreateDefaultContext()
    failed = EventStatus.Severity.kFailed
    assert monitor(context).severity() != failed
    chamber = h.station.chambers[1].GetMyMutableContextFromRoot(context)
    chamber.get_mutable_continuous_state_vector().SetAtIndex(1, float("nan"))
    status = monitor(context)
    assert status.severity() == failed
    assert "continuous state 1 of tilt_chamber_pair became nan" in status.message()
    assert "max_step_size" in status.message()
    context = h.diagram.CreateDefaultContext()
    h.plant.SetVelocities(h.plant.GetMyMutableContextFromRoot(context), [0.0, -30.0])
    status = _monitor(h)(context)
    assert status.severity() == failed and "joint speed 30.0 rad/s" in status.message()


def test_a_run_that_runs_away_stops_with_the_time_and_the_cause():
    """``simulate`` checks between chunks: a 1 MN m torque on the tilt boom stops the run."""
    from pydrake.common.value import AbstractValue
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce
    from pydrake.systems.primitives import ConstantValueSource

    from drake_crane.loop.run import MONITOR_PERIOD, SimulationError

    def push(builder, handles):
        force = ExternallyAppliedSpatialForce()
        force.body_index = handles.plant.GetBodyByName("tilt_boom").index()
        force.F_Bq_W = SpatialForce([0.0, 1e6, 0.0], [0.0, 0.0, 0.0])
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make([force])))
        source.set_name("runaway_torque")
        builder.Connect(
            source.get_output_port(), handles.station.GetInputPort("applied_spatial_force")
        )

    config = _config("smimo", "realistic", 2.5, stop_time=1.0)
    with pytest.raises(SimulationError) as stop:
        simulate(config, build_diagram(config, extend=push))
    message = str(stop.value)
    assert "exceeds 20 rad/s" in message and "the loop is unstable" in message
    t = float(message.split("t = ")[1].split(" s")[0])
    assert 0.0 < t <= 3 * MONITOR_PERIOD
