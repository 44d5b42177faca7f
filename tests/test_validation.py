"""Every bad input of issue 7's list gets one clear line: the field, its value, the range.

Each case is checked three ways: ``load_config`` on YAML text, ``validate`` on
a configuration changed in Python, and the CLI (exit code 2, one line on
stderr, nothing simulated).
"""

import dataclasses as dc
import functools
import itertools

import pytest
import yaml
from conftest import run_cli

from drake_crane.cli.main import main
from drake_crane.config import ConfigError, CraneConfig, load_config, validate
from drake_crane.model.supplies.load_sensing import LoadSensing
from drake_crane.model.supplies.on_demand import OnDemand

# name: (YAML, the words the message must contain); validate gets the same change in Python
CASES = {
    "rod wider than bore": (
        "hydraulics: {lift: {rod_diameter: 0.09}}",
        ["hydraulics.lift.rod_diameter", "0.09", "< hydraulics.lift.bore_diameter = 0.08"],
    ),
    "rod as wide as bore": (
        "hydraulics: {tilt: {rod_diameter: 0.08}}",
        ["hydraulics.tilt.rod_diameter", "0.08", "< hydraulics.tilt.bore_diameter"],
    ),
    "negative dead volume": (
        "hydraulics: {lift: {dead_volume_b: -1.0e-4}}",
        ["hydraulics.lift.dead_volume_b", "-0.0001", ">= 0"],
    ),
    "cavitation above return": (
        "hydraulics: {cavitation_pressure: 2.0e+6}",
        ["hydraulics.cavitation_pressure", "2000000.0", "< hydraulics.return_pressure = 1e+06"],
    ),
    "return above supply": (
        "hydraulics: {return_pressure: 2.0e+7}",
        ["hydraulics.return_pressure", "20000000.0", "< hydraulics.supply_pressure = 1.9e+07"],
    ),
    "supply below return": (
        "hydraulics: {supply_pressure: 0.5e+6}",
        ["hydraulics.return_pressure", "< hydraulics.supply_pressure = 500000"],
    ),
    "zero position gain": ("valve: {lift: {k_x: 0.0}}", ["valve.lift.k_x", "0.0", "> 0"]),
    "negative lambda": (
        "controller: {tilt: {lambda_: -15.0}}",
        ["controller.tilt.lambda_", "-15.0", "> 0"],
    ),
    "zero K_A": ("controller: {K_A: 0.0}", ["controller.K_A", "0.0", "> 0"]),
    "zero sample period": (
        "controller: {sample_period: 0.0}",
        ["controller.sample_period", "0.0", "> 0"],
    ),
    "sample period above log period": (
        "controller: {sample_period: 2.0e-3}",
        ["controller.sample_period", "0.002", "<= simulation.log_period = 0.001"],
    ),
    "payload above rating": (
        "payload_kg: 500.0",
        ["payload_kg", "500.0", "in [0, 475] kg", "allow_overload"],
    ),
    "negative payload": ("payload_kg: -1.0", ["payload_kg", "-1.0", "in [0, 475] kg"]),
    "controller payload above rating": (
        "controller: {model_payload_kg: 600.0}",
        ["controller.model_payload_kg", "600.0", "in [0, 475] kg"],
    ),
    "string for a number": ("payload_kg: heavy", ["payload_kg", "'heavy'", "a finite number"]),
    "string for a nested number": (
        "hydraulics: {lift: {bore_diameter: 80 mm}}",
        ["hydraulics.lift.bore_diameter", "'80 mm'", "a finite number"],
    ),
    "NaN gain": (
        "controller: {lift: {lambda_: .nan}}",
        ["controller.lift.lambda_", "nan", "a finite number"],
    ),
    "number for a string": ("mode: 4", ["mode", "4", "a string"]),
    "number for a plug-in": ("valve: 4", ["valve = 4", "a name", "!Smimo"]),
    "supply drop below return": (
        "faults: {supply_drop_time: 1.0, supply_drop_fraction: 0.99}",
        ["faults.supply_drop_fraction", "0.99", "above hydraulics.return_pressure"],
    ),
    "unknown integrator": (
        "simulation: {simulator: {integration_scheme: rk45}}",
        ["simulation.simulator.integration_scheme", "'rk45'", "runge_kutta3"],
    ),
}


def _change(config, tree):
    """Set the fields of a parsed YAML ``tree`` on ``config`` in Python, as a script would."""
    for key, value in tree.items():
        if isinstance(value, dict):
            _change(getattr(config, key), value)
        else:
            setattr(config, key, value)


def _cli(tmp_path, yaml_text, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml_text)
    code = main(["simulate", "--tf", "2.5", "--config", str(path), "--json"])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("name", CASES)
def test_load_config_names_field_value_and_range(name):
    text, words = CASES[name]
    with pytest.raises(ConfigError) as err:
        load_config(text=text)
    message = str(err.value)
    assert "\n" not in message
    for w in words:
        assert w in message


@pytest.mark.parametrize("name", CASES)
def test_validate_names_field_value_and_range(name):
    text, words = CASES[name]
    config = CraneConfig()
    _change(config, yaml.safe_load(text))
    with pytest.raises(ConfigError) as err:
        validate(config)
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize("name", CASES)
def test_cli_exits_2_with_one_line(name, tmp_path, capsys):
    text, words = CASES[name]
    code, out, err = _cli(tmp_path, text, capsys)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drake-crane: error: ")
    for w in words:
        assert w in lines[0]


def test_payload_override_allows_more_than_the_rating():
    config = load_config(text="payload_kg: 600.0\nallow_overload: true")
    assert config.payload_kg == 600.0
    with pytest.raises(ConfigError, match="payload_kg = -1.0"):
        load_config(text="payload_kg: -1.0\nallow_overload: true")


@pytest.mark.parametrize(
    "text, words",
    [
        # A shorter lift stroke: the upper edge takes the lift piston past 0.35 - 0.02 m.
        (
            "hydraulics: {lift: {stroke: 0.35}}",
            ["trajectory.corners[2]", "lift piston is at 0.3314 m", "[0.0200, 0.3300]"],
        ),
        # A longer dead length: the pins' largest distance now allows only 0.24 m of
        # tilt stroke, and the first corner needs a negative piston position.
        (
            "hydraulics: {tilt: {dead_length: 1.2}}",
            ["trajectory.corners[0]", "tilt piston is at -0.1782 m", "[0.0200, 0.2212]"],
        ),
        # A corner far beyond the crane's reach: the lift piston runs out of stroke first.
        (
            "trajectory: {corners: [[2.2, 0.2], [9.0, 0.2], [3.3, 1.4], [2.2, 1.4]]}",
            ["trajectory.corners[0]", "lift piston is at -0.0197 m", "[0.0200, 0.5332]"],
        ),
    ],
)
def test_trajectory_inconsistent_with_stroke_or_pins_exits_2(text, words, tmp_path, capsys):
    """Checked when the diagram is built (it needs the pin frames), before any simulation."""
    code, out, err = _cli(tmp_path, text, capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    for w in words:
        assert w in lines[0]


def test_cli_flag_out_of_range_exits_2_in_a_fresh_process():
    """The installed entry point, not only ``main``: exit status 2 and one stderr line."""
    proc = run_cli("simulate", "--tf", "2.5", "--payload", "476", timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [
        "drake-crane: error: payload_kg = 476.0: must be in [0, 475] kg "
        "(crane.rated_payload_kg; allow_overload: true lifts the limit)"
    ]


def test_default_configuration_is_valid():
    validate(CraneConfig())
    validate(load_config())


def ranged_fields(node=None, path=""):
    """``(dotted path, Range, kind)`` of every field that carries a ``Range``."""
    node = CraneConfig() if node is None else node
    for f in dc.fields(node):
        value, where = getattr(node, f.name), f"{path}.{f.name}" if path else f.name
        if dc.is_dataclass(value):
            yield from ranged_fields(value, where)
        elif "range" in f.metadata:
            yield where, f.metadata["range"], int if f.type is int else float


# the default plug-ins' fields, and those of the pumps' settings (the default supply has none)
PLUGINS = [ranged_fields(s, "supply") for s in (LoadSensing(), OnDemand())]
RANGED = {
    where: (allowed, kind) for where, allowed, kind in itertools.chain(ranged_fields(), *PLUGINS)
}
# The fields that validate() checked one by one before the ranges moved beside the
# fields, with the words it used: the walker must say exactly the same.
CYLINDER = ["bore_diameter", "rod_diameter", "stroke", "dead_length"]
VALVE = [f"valve.{c}" for c in ("c_pa", "c_na", "c_pb", "c_nb")]
FRICTION = [f"{p}_{d}" for p in ("coulomb", "stribeck", "viscous") for d in ("pos", "neg")]
SMIMO_GAINS = ["k_x", "k_fa", "k_fb", "alpha"]  # the default set-up's own
OLD_POSITIVE = [
    *(f"hydraulics.{n}" for n in ("bulk_modulus", "supply_pressure", "laminar_pressure")),
    "hydraulics.command_limit",
    "hydraulics.end_stop_stiffness",
    "hydraulics.spool.natural_frequency_hz",
    "hydraulics.spool.damping",
    *(f"hydraulics.{c}.{n}" for c in ("lift", "tilt") for n in CYLINDER + VALVE),
    *(f"hydraulics.{c}.friction.smoothing" for c in ("lift", "tilt")),
    *(f"controller.model_friction_{c}.smoothing" for c in ("lift", "tilt")),
    *(f"controller.{c}.lambda_" for c in ("lift", "tilt")),
    *(f"valve.{c}.{g}" for c in ("lift", "tilt") for g in SMIMO_GAINS),
    *(f"controller.{n}" for n in ("K_A", "sample_period", "rate_filter_hz")),
    *(f"controller.{n}" for n in ("model_mass_scale", "model_flow_scale", "model_bulk_modulus")),
    "trajectory.t_f",
    "simulation.log_period",
]
OLD_NON_NEGATIVE = [
    "hydraulics.cavitation_pressure",
    "hydraulics.end_stop_damping",
    *(f"hydraulics.{c}.{n}" for c in ("lift", "tilt") for n in ("dead_volume_a", "leakage")),
    *(f"hydraulics.{c}.dead_volume_b" for c in ("lift", "tilt")),
    *(
        f"{s}.{n}"
        for s in (
            "hydraulics.lift.friction",
            "hydraulics.tilt.friction",
            "controller.model_friction_lift",
            "controller.model_friction_tilt",
        )
        for n in (*FRICTION, "stribeck_decay")
    ),  # fmt: skip
    "valve.pressure_margin",
    "sensors.encoder_resolution",
    "sensors.pressure_noise_std",
    "trajectory.stroke_margin",
    "simulation.settle_time",
    "faults.stuck_valve_limit",
]


def test_the_ranges_beside_the_fields_say_what_validate_said():
    texts = {where: allowed.text(kind) for where, (allowed, kind) in RANGED.items()}
    for where in [w for w in texts if "extension." in w]:  # the telescope's, as the lift's
        assert texts.pop(where) == texts[where.replace("extension.", "lift.", 1)], where
    for where in OLD_POSITIVE:
        assert texts.pop(where) == "a finite number > 0", where
    for where in OLD_NON_NEGATIVE:
        assert texts.pop(where) == "a finite number >= 0", where
    assert texts == {
        "sensors.seed": "an integer >= 0",
        "faults.supply_drop_fraction": "in [0, 1)",
        "health.max_tracking_error_mm": "a finite number > 0",
        "health.max_saturated_fraction": "in [0, 1]",
        "crane.rated_payload_kg": "a finite number > 0",  # the crane as a plug-in
        "simulation.ideal_log_period": "a finite number > 0",  # ideal mode's log (issue 14)
        # the pump supplies, the CSV smoothing and the transducer fault (issue 12)
        "supply.line_volume": "a finite number > 0",
        "supply.pump.displacement": "a finite number > 0",
        "supply.pump.speed_rpm": "a finite number > 0",
        "supply.pump.slip_coefficient": "a finite number > 0",
        "supply.pump.volume_ratio": "a finite number > 0",
        "supply.pump.viscous_coefficient": "a finite number > 0",
        "supply.pump.friction_coefficient": "a finite number > 0",
        "supply.pump.viscosity": "a finite number > 0",
        "supply.pump.loss_bulk_modulus": "a finite number > 0",
        "supply.relief.override_pressure": "a finite number > 0",
        "supply.relief.rated_flow": "a finite number > 0",
        "supply.relief.time_constant": "a finite number > 0",
        "supply.relief.safety_ratio": "a finite number > 1",
        "supply.relief.port_ratio": "a finite number > 1",
        "hydraulics.port_relief_pressure": "a finite number > 0",
        "supply.compensator.band": "a finite number > 0",
        "supply.compensator.time_constant": "a finite number > 0",
        "supply.compensator.nominal_pressure": "a finite number > 0",
        "supply.compensator.lead_frequency": "a finite number > 0",
        "supply.compensator.valve_time_constant": "a finite number > 0",
        "supply.compensator.stroke_up_time": "a finite number > 0",
        "supply.compensator.stroke_down_time": "a finite number > 0",
        "supply.load_sensing.margin": "a finite number > 0",
        "supply.load_sensing.line_time_constant": "a finite number > 0",
        "supply.load_sensing.min_opening": "a finite number >= 0",
        "supply.on_demand.margin": "a finite number > 0",
        "supply.on_demand.setpoint_time_constant": "a finite number > 0",
        "faults.supply_sensor_error": "in (-1, 1)",
        "faults.valve_flow_error": "in (-1, 1)",  # worn valves from a time on
        "faults.valve_flow_error_time": "a finite number >= 0",
        "verification.pulse_duration": "a finite number > 0",  # verify's excitation
        "simulation.stiff_time_constant": "a finite number > 0",  # the telescope's friction
    }


def _config_with(where):
    """The default configuration, with a pump whose settings have ``where`` for supply fields."""
    config = CraneConfig()
    if where.startswith("supply."):
        config.supply = "on_demand" if ".on_demand." in where else "load_sensing"
    return config


@pytest.mark.parametrize("where", sorted(RANGED))
def test_every_range_is_enforced_at_both_ends(where):
    """Just outside each bound: the one generic walker names the field and the range."""
    allowed, kind = RANGED[where]
    *parents, leaf = where.split(".")
    outside = [allowed.low if allowed.low_open else allowed.low - 1]
    if allowed.high is not None:
        outside.append(allowed.high if allowed.high_open else allowed.high + 1)
    for value in (kind(v) for v in outside):
        config = _config_with(where)
        setattr(functools.reduce(getattr, parents, config), leaf, value)
        with pytest.raises(ConfigError) as err:
            validate(config)
        assert str(err.value) == f"{where} = {value!r}: must be {allowed.text(kind)}"
    # Just inside the lower bound the range holds (a rule relating fields may still object).
    config = _config_with(where)
    inside = kind(allowed.low + (1e-9 if kind is float else 0))
    setattr(functools.reduce(getattr, parents, config), leaf, inside)
    try:
        validate(config)
    except ConfigError as e:
        assert not str(e).startswith(f"{where} = {inside!r}: must be {allowed.text(kind)}")
