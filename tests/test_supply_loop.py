"""The supplies in the closed loop: books, the controller's supply reading and demand.

Short horizons (the first second of the rectangle at t_f = 2.5 s); the full
matrix of supplies, set-ups and t_f is a slow test.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from drake_crane.config import CraneConfig, run_config
from drake_crane.control.setups import setup_for
from drake_crane.control.vdc import controller_model
from drake_crane.loop.run import simulate
from drake_crane.loop.supply_books import books, oscillation, supply_summary
from drake_crane.model.supplies import SUPPLIES

KINDS = list(SUPPLIES)


def _run(kind, valve="smimo", stop_time=1.0, t_f=2.5, mode="realistic"):
    c = run_config(valve, mode, t_f, stop_time=stop_time)
    c.supply = kind
    return simulate(c)


@pytest.fixture(scope="module", params=KINDS)
def run(request):
    return _run(request.param)


def test_books_close_in_the_loop(run):
    """shaft = eq. 33 + meter-in valves + relief + pump losses + stored, to 0.1 %."""
    b = books(run)
    assert abs(b["residual"]) < 1e-3 * b["shaft"], b
    assert b["eq33"] > 0 and b["meter_in_valves"] > 0
    if run.config.supply.name != "constant":
        assert b["pump_volumetric"] > 0 and b["pump_mechanical"] > 0


def _errors(r):
    return [
        np.max(np.abs(r.logs["desired"][k] - r.logs[f"{n}_piston"][0]))
        for k, n in enumerate(("lift", "tilt"))
    ]


def test_the_loop_tracks_with_every_supply(run):
    """In the first second of the first edge every supply but load sensing tracks as the
    ideal source does, within 25 % (load sensing: the next test)."""
    if run.config.supply.name == "load_sensing":
        return
    for e, ref in zip(_errors(run), _reference()):
        assert e < 1.25 * ref + 2e-5


def test_load_sensing_margin_must_cover_the_servo_valves_drop():
    """At t_f = 2.5 s the tilt's meter-in valve needs more than the 20 bar LS margin (less
    the compensator's droop) to pass its flow: it saturates and the tracking error grows
    tenfold. A 50 bar margin restores the ideal source's tracking."""
    narrow = _run("load_sensing")
    assert narrow.command_saturations > 100
    assert _errors(narrow)[1] > 10 * _reference()[1]
    c = run_config("smimo", "realistic", 2.5, stop_time=1.0)
    c.supply = "load_sensing"
    c.supply.load_sensing.margin = 5.0e6
    wide = simulate(c)
    assert wide.command_saturations == 0
    for e, ref in zip(_errors(wide), _reference()):
        assert e < 1.25 * ref + 2e-5


_CACHE = {}


def _reference():
    if "ref" not in _CACHE:
        _CACHE["ref"] = _errors(_run("constant"))
    return _CACHE["ref"]


def test_constant_supply_summary_is_the_ideal_constant_pressure_pump():
    r = _run("constant", stop_time=0.5)
    s = supply_summary(r)
    assert s["min_pressure_Pa"] == s["max_pressure_Pa"] == 19e6
    q = np.vstack([r.logs[f"{c}_flows"][2:4] for c in ("lift", "tilt")]).sum(axis=0)
    assert s["shaft_energy_kJ"] == pytest.approx(np.trapezoid(19e6 * q, r.times) / 1e3)
    assert s["relief_time_s"] == s["saturation_time_s"] == 0.0


def test_fixed_pump_spends_the_same_for_both_set_ups():
    """Sec. VII: with a fixed pump the relief takes what the valves leave."""
    shaft = [books(_run("fixed_pump", v, stop_time=1.0))["shaft"] for v in ("four_way", "smimo")]
    assert shaft[0] == pytest.approx(shaft[1], rel=0.01)
    s = supply_summary(_run("fixed_pump", stop_time=0.3))
    assert s["relief_time_s"] == pytest.approx(0.3, abs=2e-3)  # the relief never shuts here
    assert s["max_pressure_Pa"] > 19e6  # above cracking: the override


def test_meter_in_pressure_of_each_set_up(geometry):
    """The on-demand setpoint's per-cylinder term, written out from eqs. 6-9."""
    config = CraneConfig()
    from drake_crane.model.plant import boom_params, make_plant

    plant = make_plant()[0]
    ctx = plant.CreateDefaultContext()
    model = controller_model(
        config,
        geometry,
        [boom_params(plant, ctx, "lift_boom"), boom_params(plant, ctx, "tilt_boom")],
        setup_for("smimo").cylinder_gains(config),
    )
    cyl = model.lean.cylinders[0]
    ps, p_a, p_b, u_plan = 19e6, 6e6, 3e6, 7.0
    smimo = setup_for("smimo").laws(config, (1e4, 1e4))[0]
    need = smimo.meter_in_pressure(cyl, p_a, p_b, (6.2e6, 3.0e6), (2.0, -1.0), ps, u_plan)
    assert need == pytest.approx(6.2e6 + (2.0 * math.sqrt(ps - p_a) / u_plan) ** 2)
    assert smimo.meter_in_pressure(cyl, p_a, p_b, (6.2e6, 3e6), (-1.0, -1.0), ps, u_plan) is None
    four = setup_for("four_way").laws(config, (1e4,))[0]
    f_pr = 2.0e4
    need = four.meter_in_pressure(cyl, p_a, p_b, (f_pr,), (-3.0,), ps, u_plan)
    p_br = (cyl.area_a * p_a - f_pr) / cyl.area_b  # retracting: b meters in
    assert need == pytest.approx(p_br + (3.0 * math.sqrt(ps - p_b) / u_plan) ** 2)


def test_on_demand_demand_is_the_highest_meter_in_need_plus_the_margin():
    """Ideal mode: ``supply_pressure_demand`` against the logged commands, references and
    pressures: ``max (p_r + (u sqrt(p_s - p) / 7 V)^2) + 12.5 bar`` over meter-in chambers."""
    from pydrake.systems.primitives import LogVectorOutput

    from drake_crane.control.controller import control_log_view
    from drake_crane.loop.build import build_diagram

    c = run_config("smimo", "ideal", 2.5, stop_time=0.5)
    c.supply = "on_demand"
    c.simulation.ideal_log_period = c.simulation.log_period  # the loop's log beside its own

    def extend(builder, handles):
        port = handles.controller.GetOutputPort("supply_pressure_demand")
        handles.loggers["demand"] = LogVectorOutput(port, builder, c.simulation.log_period)

    r = simulate(c, build_diagram(c, extend=extend))
    row = control_log_view(setup_for("smimo"), r.names)(r.logs["control"])
    p_s = r.logs["supply_pressure"][0]
    need = np.zeros_like(p_s)
    for cyl in ("lift", "tilt"):
        p = r.logs[f"{cyl}_pressures"]
        for i, ch in enumerate(("a", "b")):
            u, p_r = getattr(row, f"{cyl}_u_{ch}"), getattr(row, f"{cyl}_p_{ch}r")
            drop = (u * np.sqrt(np.maximum(p_s - p[i], 0.0)) / 7.0) ** 2
            need = np.maximum(need, np.where(u >= 0, p_r + drop, 0.0))
    ok = p_s > np.vstack([r.logs[f"{c}_pressures"] for c in ("lift", "tilt")]).max(axis=0) + 1e5
    assert ok.sum() > 100
    np.testing.assert_allclose(r.logs["demand"][0][ok], (need + 1.25e6)[ok], rtol=1e-9)


@pytest.mark.parametrize("zeta, f", [(0.15, 12.0), (0.05, 8.0)])
def test_oscillation_measures_a_damped_sinusoid(zeta, f):
    """A 10 bar ringing at ``f`` with damping ``zeta`` on top of a slow ramp."""
    t = np.arange(0.0, 2.0, 1e-3)
    wn = 2 * np.pi * f / math.sqrt(1 - zeta**2)
    decay = np.exp(-zeta * wn * (t - 1.0))
    ring = np.where(t > 1.0, 1e6 * decay * np.cos(2 * np.pi * f * (t - 1.0)), 0.0)
    o = oscillation(t, 10e6 + 1e5 * t + ring)
    assert o["frequency_Hz"] == pytest.approx(f, rel=0.05)
    assert o["damping"] == pytest.approx(zeta, abs=0.02)
    assert o["amplitude_Pa"] == pytest.approx(1e6, rel=0.15)


def test_a_well_damped_response_has_no_ringing_to_measure():
    t = np.arange(0.0, 2.0, 1e-3)
    step = np.where(t > 1.0, 1e6 * (1 - np.exp(-(t - 1.0) / 0.02)), 0.0)
    assert oscillation(t, 10e6 + step)["damping"] is None


@pytest.mark.slow
def test_every_supply_runs_both_set_ups_at_every_t_f():
    """The README's table (``drake-crane reproduce --supply all``): books close for every
    case, the fixed and compensated pumps spend the same for both set-ups, and the
    on-demand pump tracks as the ideal source does at every t_f."""
    from drake_crane.config import load_config
    from drake_crane.studies.reproduce import reproduce_supplies

    reps = reproduce_supplies(load_config(), KINDS, keep_traces=False, quiet=True)
    for kind, rep in reps.items():
        for case in rep.cases:
            b = case["supply"]["books_kJ"]
            assert abs(b["residual"]) < 1e-3 * b["shaft"], (kind, case["valve"], case["t_f"])
        for t in rep.t_fs:
            if kind in ("fixed_pump", "pressure_compensated", "constant"):
                assert abs(rep.pump_saving(t)) < 1.0
    ideal, od = reps["constant"], reps["on_demand"]
    for t in od.t_fs:
        for valve in ("four_way", "smimo"):
            got = [c["indicator_s"] for c in od.case(valve, t)["cylinders"]]
            ref = [c["indicator_s"] for c in ideal.case(valve, t)["cylinders"]]
            assert all(g < 2.5 * r for g, r in zip(got, ref)), (valve, t, got, ref)


def test_reproduce_supply_json_on_a_short_horizon(tmp_path, capsys):
    """``--supply KIND``: the issue's keys; ``--supply all``: one such object per kind.

    0.5 s: in its first tens of milliseconds a stand-by pump feeds no chamber at all."""
    import json

    from drake_crane.cli.main import main

    config = tmp_path / "short.yaml"
    config.write_text("simulation:\n  stop_time: 0.5\n")
    args = ["reproduce", "--config", str(config), "--jobs", "2", "--json"]
    assert main([*args, "--supply", "on_demand"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["supply"] == "on_demand"
    assert set(out["pump_saving_total_percent"]) == {"2.5", "5", "10"}
    assert all(c["pump_energy_kJ"] > 0 for c in out["cases"])
    assert all(c["supply_summary"]["kind"] == "on_demand" for c in out["cases"])
    assert main([*args, "--supply", "all"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["supplies"]) == set(KINDS)


@pytest.mark.parametrize(
    "kind, checks, port_relief",
    [
        ("constant", False, 19e6),  # the paper's servo valves on an ideal source
        ("fixed_pump", True, 1.1 * 19e6),  # 10 % above the 190 bar relief: 209 bar
        ("pressure_compensated", True, 1.1 * 1.1 * 19e6),  # above the 209 bar safety relief
        ("load_sensing", True, 1.1 * 1.1 * 19e6),
        ("on_demand", True, 1.1 * 1.1 * 19e6),
    ],
)
def test_each_supply_says_what_its_valve_sections_have(kind, checks, port_relief):
    from drake_crane.model.supplies import make_supply

    c = CraneConfig()
    c.supply = kind
    assert make_supply(c).valve_sections() == {
        "load_holding": checks,
        "port_relief": pytest.approx(port_relief, rel=1e-15),
    }
    c.hydraulics.port_relief_pressure = 25e6
    c.supply.load_holding_checks = False
    assert make_supply(c).valve_sections() == {"load_holding": False, "port_relief": 25e6}


def test_a_port_relief_at_or_below_return_pressure_is_refused(tmp_path, capsys):
    from drake_crane.cli.main import main

    config = tmp_path / "bad.yaml"
    config.write_text("hydraulics:\n  port_relief_pressure: 1.0e+6\n")
    assert main(["simulate", "--config", str(config), "--out", str(tmp_path / "out")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and not (tmp_path / "out").exists()
    assert err.strip() == (
        "drake-crane: error: hydraulics.port_relief_pressure = 1000000.0: must be "
        "> hydraulics.return_pressure = 1e+06 Pa, or null (the supply's)"
    )


NO_CHECKS = Path(__file__).resolve().parents[1] / "docs" / "supplies" / "ls_no_checks.yaml"


@pytest.mark.parametrize("checks", [True, False])
def test_load_holding_checks_stop_the_backflow_of_a_load_sensing_start(checks):
    """The LS pump starts at stand-by (20 bar), below the loaded chambers of SMIMO's
    meter-in valves: without the checks (the README's ``docs/supplies/ls_no_checks.yaml``)
    they flow back into the line as their spools open; with them nothing flows back, and the
    shuttles still raise the pump to those chambers."""
    from drake_crane.config import load_config

    c = load_config(NO_CHECKS) if not checks else CraneConfig()
    c.supply = "load_sensing"
    c.trajectory.t_f, c.simulation.stop_time = 5.0, 0.2
    r = simulate(c)
    q = np.vstack([r.logs[f"{n}_flows"][2:4] for n in ("lift", "tilt")])
    s = supply_summary(r)
    if checks:
        assert q.min() >= 0.0
        assert s["returned_volume_m3"] == s["returned_peak_flow_m3_s"] == 0.0
        assert s["returned_energy_kJ"] == 0.0
        assert r.command_saturations < 100  # the pump rose to the loads
    else:
        assert c.hydraulics.port_relief_pressure == 19e6 and not c.supply.load_holding_checks
        assert q.min() < -1e-4  # 6 L/min and more back into the line
        back = -np.minimum(q, 0.0).sum(axis=0)
        assert s["returned_peak_flow_m3_s"] == back.max() > 1e-4
        # the volume lies between the peak flow over one log period and over the whole run
        assert 1e-3 * back.max() < s["returned_volume_m3"] < 0.2 * back.max()
        assert s["returned_energy_kJ"] > 0.0
