"""Robustness scenarios: what each one does to the built loop (against the nominal one), a
short run of two, and the full table."""

import dataclasses as dc
import json

import numpy as np
import pytest
from conftest import fix_readings, readings
from pydrake.systems.analysis import Simulator

from drake_crane.cli.main import main
from drake_crane.config import dump_config, load_config
from drake_crane.control.controller import THETA_FIELDS
from drake_crane.control.controllers.vdc import vdc_models
from drake_crane.loop.build import build_diagram
from drake_crane.studies.case import FUSED
from drake_crane.studies.robustness import (
    NAMES,
    SCENARIOS,
    adaptation_gain,
    format_table,
    run_scenarios,
)
from drake_crane.studies.sweep import configure

BY_NAME = {s.name: s for s in SCENARIOS}


@pytest.fixture(scope="module")
def base():
    config = load_config()
    config.trajectory.t_f = 2.5
    return config


def _scenario_config(base, name):
    return configure(dump_config(base), BY_NAME[name].overrides(base))


def test_every_scenario_is_a_valid_configuration(base):
    """Each scenario loads, and each but nominal changes the configuration it is given."""
    assert NAMES[0] == "nominal" and len(set(NAMES)) == len(NAMES)
    nominal = dump_config(_scenario_config(base, "nominal"))
    # a study's case differs from its base only in running its pairs fused (``case.FUSED``)
    studied = dc.replace(base, simulation=dc.replace(base.simulation, fuse_pairs=FUSED))
    assert nominal == dump_config(studied)
    for name in NAMES[1:]:
        assert dump_config(_scenario_config(base, name)) != nominal, name


def _built(base, name, **simulation):
    config = _scenario_config(base, name)
    config.simulation = dc.replace(config.simulation, **simulation)
    return build_diagram(config)


def _first_sample(h, ahead=(0.0, 0.0), x=None, then=None):
    """The controller's state after its first sample, by name: the booms at rest with the
    pistons at ``x`` (the path's start, on the encoder's grid), as the station's sensors read
    them; the desired pistons ``ahead`` of them; ``then``: after a second sample, with the
    desired pistons that far ahead."""
    c, cylinders = h.controller, h.geometry.cylinders
    config = h.station.config
    if x is None:
        r = config.sensors.encoder_resolution
        x = [round(xk / r) * r for xk in h.path.flat_piston(0.0)[:2]]
    state = [*(cyl.joint_angle(xk) for cyl, xk in zip(cylinders, x)), 0.0, 0.0]
    ctx = c.CreateDefaultContext()
    period = config.controller.sample_period
    for k, offset in enumerate([ahead] if then is None else [ahead, then]):
        ctx.SetTime(k * period)
        measured = readings(h, k * period, state, [8e6, 4e6] * 2)
        desired = [*np.add(x, offset), *[0.0] * 6]
        fix_readings(c, ctx, h, measured, config.hydraulics.supply_pressure, desired)
        ctx.SetDiscreteState(0, c.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0).value())
    return c.State(ctx.get_discrete_state(0).value().copy())


def _models(h):
    return vdc_models(h.station.config, h.station)


def _pressure_change(h, dt=1e-4):
    """How far each chamber pressure moves in ``dt`` in the built plant's own chamber systems,
    valves shut and booms swinging at 0.1 rad/s: the oil's stiffness at work."""
    changes = []
    for pair in h.station.chambers:
        ctx = pair.CreateDefaultContext()
        pair.GetInputPort("valve_command").FixValue(ctx, np.zeros(h.setup.commands_per_cylinder))
        pair.GetInputPort("plant_state").FixValue(ctx, [*h.q0, 0.1, -0.1])
        pair.GetInputPort("supply_pressure").FixValue(ctx, [_models(h).plant_model.supply_pressure])
        before = pair.GetOutputPort("pressures").Eval(ctx).copy()
        Simulator(pair, ctx).AdvanceTo(dt)
        changes += list(pair.GetOutputPort("pressures").Eval(ctx) - before)
    return np.array(changes)


def test_bulk_modulus_changes_the_plant_only(base):
    """A softer or stiffer oil: the plant's chamber pressures move that much slower or
    faster; the controller, not told, computes exactly what it computes nominally."""
    nominal = _built(base, "nominal", fuse_pairs=False)
    moving = {"ahead": (0.0, 0.0), "then": (1e-4, -1e-4)}  # the references move: eqs. 18-19
    moved, held = _pressure_change(nominal), _first_sample(nominal, **moving)
    assert np.all(np.abs(moved) > 1e3)  # [Pa] in 0.1 ms: the oil does work
    for scale in (0.5, 2.0):
        h = _built(base, f"bulk x{scale:g}", fuse_pairs=False)
        np.testing.assert_allclose(_pressure_change(h), scale * moved, rtol=1e-3)
        np.testing.assert_array_equal(_first_sample(h, **moving)[:], held[:])


def test_model_mass_scales_the_controllers_static_load(base):
    """The controller's model masses off by -20 % / +20 %: the force it requires to hold the
    booms at rest scales so, the plant is the nominal one."""
    nominal = _built(base, "nominal")
    f = _first_sample(nominal)
    for name, scale in (("mass -20%", 0.8), ("mass +20%", 1.2)):
        h = _built(base, name)
        s = _first_sample(h)
        np.testing.assert_allclose(
            [s.lift_f_cr, s.tilt_f_cr], scale * np.array([f.lift_f_cr, f.tilt_f_cr]), rtol=1e-12
        )
        assert (
            _models(h).plant_model.bodies[0].theta == _models(nominal).plant_model.bodies[0].theta
        )


def test_valve_coefficients_scale_the_commands(base):
    """The controller's valve coefficients off by -20 % / +20 %: the same required flows ask
    for commands 1/0.8 and 1/1.2 times the nominal ones (eqs. 20-21)."""
    u = _first_sample(_built(base, "nominal"))
    names = ["lift_u_a", "lift_u_b", "tilt_u_a", "tilt_u_b"]
    for name, scale in (("flow -20%", 0.8), ("flow +20%", 1.2)):
        s = _first_sample(_built(base, name))
        for n in names:
            assert getattr(s, n) == pytest.approx(getattr(u, n) / scale, rel=1e-12), n
    assert max(abs(getattr(u, n)) for n in names) < 5.0  # none at the limit


def test_unknown_payload_is_in_the_plant_not_in_the_model(base):
    """The rated payload in the plant: the plant's tilt boom is heavier by it, the controller
    requires the nominal forces; with adaptation on, O2's parameters move at once."""
    nominal = _built(base, "nominal")
    h = _built(base, "payload 475 kg")
    added = _models(h).plant_model.bodies[1].mass - _models(nominal).plant_model.bodies[1].mass
    assert added == pytest.approx(base.crane.rated_payload_kg)
    assert _models(h).controller_model.bodies[1].mass == _models(nominal).plant_model.bodies[1].mass
    ahead = (2e-3, -2e-3)
    s, f = _first_sample(h, ahead), _first_sample(nominal, ahead)
    assert (s.lift_f_cr, s.tilt_f_cr) == (f.lift_f_cr, f.tilt_f_cr)
    adaptive = _built(base, "payload 475 kg, adaptive")
    theta0 = list(adaptive.controller.law.theta0)
    assert theta0 == list(_models(nominal).plant_model.bodies[1].theta)  # the tilt boom's own
    moved = _first_sample(adaptive, ahead)
    assert [getattr(moved, f"tilt_boom_{f}") for f in THETA_FIELDS] != theta0


def test_supply_drops_at_the_middle_of_the_built_path(base):
    """The built supply holds its pressure until half the built path's time, then 30 % less."""
    h = _built(base, "supply -30%")
    ps, mid = _models(h).plant_model.supply_pressure, h.path.duration / 2
    supply = h.station.supply
    ctx = supply.CreateDefaultContext()
    pressures = []
    for t in (0.0, np.nextafter(mid, 0.0), mid, h.path.duration):
        ctx.SetTime(t)
        pressures.append(supply.GetOutputPort("supply_pressure").Eval(ctx)[0])
    assert pressures == [ps, ps, pytest.approx(0.7 * ps), pytest.approx(0.7 * ps)]


def test_noisier_sensors_read_coarser_and_noisier(base):
    """Twice the noise: the pressure noise table is the nominal one doubled (same seed), and an
    encoder reading an odd count of the nominal resolution reads the next even one."""
    nominal, h = _built(base, "nominal"), _built(base, "noise x2")
    noise = [b.station.GetSubsystemByName("sensors").noise for b in (nominal, h)]
    np.testing.assert_array_equal(noise[1], 2 * noise[0])
    assert np.std(noise[0]) > 0
    r = base.sensors.encoder_resolution
    x = [(2 * round(xk / (2 * r)) + 1.25) * r for xk in h.path.flat_piston(0.0)[:2]]
    fine, coarse = _first_sample(nominal, x=x), _first_sample(h, x=x)
    for name, xk in zip(("lift_x", "tilt_x"), x):
        assert getattr(fine, name) == pytest.approx(xk - 0.25 * r, abs=1e-12)
        assert getattr(coarse, name) == pytest.approx(xk + 0.75 * r, abs=1e-12)


def test_short_run_of_two_scenarios_through_the_cli(capsys):
    """0.3 s of the first edge: a softer plant and noisier sensors barely change tracking.

    (Short horizons exaggerate the ratios of the other scenarios: the
    indicator divides by the desired peak speed, still small at 0.3 s.)
    """
    argv = ["robustness", "--tf", "2.5", "--stop-time", "0.3", "--jobs", "2", "--json"]
    code = main([*argv, "--only", "bulk x0.5", "noise x2"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    assert report["t_f"] == 2.5 and report["duration_s"] == 0.3
    rows = {r["scenario"]: r for r in report["scenarios"]}
    assert list(rows) == ["nominal", "bulk x0.5", "noise x2"]
    assert rows["nominal"]["indicator_ratio"] == 1.0
    for name in ("bulk x0.5", "noise x2"):
        assert rows[name]["outcome"] == "stable"
        assert rows[name]["indicator_ratio"] != 1.0  # the scenario did change the run
        assert 0.8 < rows[name]["indicator_ratio"] < 1.25
        assert 0.9 < rows[name]["energy_ratio"] < 1.1
        assert 0 < rows[name]["lift_final_abs_error_m"] < 1e-3


@pytest.mark.slow
def test_full_table_is_stable_and_adaptation_helps(base):
    table = run_scenarios(base)
    bad = [(r["scenario"], r["outcome"], r.get("indicator_ratio")) for r in table]
    assert all(r["outcome"] == "stable" for r in table), bad
    # Measured: 97 % (the indicator from 135x to 3.9x nominal at t_f = 2.5 s).
    assert adaptation_gain(table) > 0.9


def test_another_controller_runs_the_scenarios_it_has():
    """The baseline has no model of the plant to get wrong: VDC's model-error scenarios are
    not run, with the reason; the plant's run, unverified (``verify`` checks VDC alone)."""
    config = load_config()
    config.controller, config.trajectory.t_f, config.simulation.stop_time = "baseline", 2.5, 0.2
    table = {r["scenario"]: r for r in run_scenarios(config, ("mass -20%", "bulk x0.5"), jobs=2)}
    assert table["mass -20%"]["outcome"] == "not run"
    assert "controller = 'baseline' has no such model error" in table["mass -20%"]["message"]
    bulk = table["bulk x0.5"]
    assert bulk["status"] == "ok" and "residual" not in bulk
    assert bulk["lift_indicator_s"] > 0


def _row(scenario, indicators, energy):
    row = {"scenario": scenario, "status": "ok", "sim_time_s": 1.0, "max_ratio": 1.5}
    row.update(indicator_ratio=1.0, energy_ratio=1.0, outcome="stable", healthy=True)
    for name, value in indicators.items():
        row[f"{name}_indicator_s"] = value
        row[f"{name}_final_abs_error_m"] = 1e-4
        row[f"{name}_energy_kJ"] = energy
    return row


def test_the_table_has_a_column_per_cylinder_of_the_crane():
    """The 3-DOF crane's table shows the telescope's indicator; a cylinder its path holds
    still (no indicator) prints ``-``; the 2-DOF crane's header is the two columns."""
    config = load_config(text="crane: {urdf: hiab_xs031_3dof.urdf}")
    rows = [_row("nominal", {"lift": 2e-3, "tilt": 3e-3, "extension": None}, 1.0)]
    rows.append(_row("bulk x0.5", {"lift": 2e-3, "tilt": 3e-3, "extension": 4.5e-3}, 2.0))
    lines = format_table(rows, config).splitlines()
    head = lines[1].split()
    assert head[1:9] == ["lift", "ind.", "[ms]", "tilt", "ind.", "[ms]", "extension", "ind."]
    assert lines[2].split()[1:4] == ["2.000", "3.000", "-"]
    assert lines[3].split()[4] == "4.500"  # after "bulk x0.5", lift and tilt
    two = format_table([_row("nominal", {"lift": 2e-3, "tilt": 3e-3}, 1.0)], load_config())
    assert two.splitlines()[1].startswith(
        f"{'scenario':<26} {'lift ind. [ms]':>14} {'tilt ind. [ms]':>14} {'x nominal':>9}"
    )
