"""The baseline controllers' laws against hand-computed flows and the plant's own valves."""

import concurrent.futures as cf
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_crane import simulate, summary
from drake_crane.config import ConfigError, HydraulicsConfig, load_config
from drake_crane.control import baseline_laws as laws
from drake_crane.control.controllers import controller_for
from drake_crane.control.controllers.base import standstill_forces
from drake_crane.control.controllers.baseline import floor_split
from drake_crane.control.references import make_path
from drake_crane.control.setups import setup_for
from drake_crane.model.hydraulics import chamber_rates, four_way_flows, smimo_flows
from drake_crane.model.station import CraneStation
from drake_crane.studies import baseline_tuning as tuning

H = HydraulicsConfig()
PS, PR = H.supply_pressure, H.return_pressure
FLOOR = 3.0e6  # the SMIMO set-up's default meter-out pressure
BAND = 1.0e3


def constants(name):
    return laws.law_constants(getattr(H, name), H)


def steady_pressures(cyl, v, p_in):
    """Chamber pressures at which the plant's 4-way valve passes the piston flows of ``v``.

    Built from the orifice law alone (eq. 7-8 with ``v(dp) = sqrt(dp)``): the meter-in
    chamber at ``p_in`` fixes ``u`` (``A v = c_p u sqrt(p_s - p_in)``), and the meter-out
    chamber's pressure is the one at which the same ``u`` passes its flow."""
    a, b, valve = cyl.area_a, cyl.area_b, cyl.valve
    if v >= 0:  # P->A, B->T
        u = a * v / (valve.c_pa * math.sqrt(PS - p_in))
        return u, p_in, PR + (b * v / (valve.c_nb * u)) ** 2
    u = b * v / (valve.c_pb * math.sqrt(PS - p_in))  # P->B, A->T
    return u, PR + (a * v / (valve.c_na * u)) ** 2, p_in


def test_four_way_command_by_hand():
    # Lift extending at 50 mm/s with p_a = 10 MPa: u = A_a v / (c_pa sqrt(9e6))
    # = 2.51327e-4 / (6.5e-8 * 3000) = 1.288859 V; then chamber b passes A_b v = 1.718058e-4
    # at p_b = 1e6 + (1.718058e-4 / (7.5e-8 * 1.288859))^2 = 1e6 + 1777.344^2 = 4.158951e6 Pa.
    c = constants("lift")
    u = laws.four_way_command(c, 0.05, 10.0e6, 4.158951e6, PS)
    assert u == pytest.approx(1.288859, rel=1e-6)


@pytest.mark.parametrize("name", ["lift", "tilt"])
@pytest.mark.parametrize("v, p_in", [(0.05, 10e6), (0.12, 4e6), (-0.05, 8e6), (-0.1, 3e6)])
def test_four_way_command_passes_the_piston_flows(name, v, p_in):
    """At steady pressures the command gives back, through the plant's valve, the flows of
    eqs. 10-11 at rest: ``Q_a = A_a v``, ``Q_b = -A_b v``."""
    cyl = getattr(H, name)
    u, p_a, p_b = steady_pressures(cyl, v, p_in)
    command = laws.four_way_command(constants(name), v, p_a, p_b, PS)
    assert command == pytest.approx(u, rel=1e-12)
    q_a, q_b, _, _ = four_way_flows(command, p_a, p_b, cyl, H)
    assert q_a == pytest.approx(cyl.area_a * v, rel=1e-12)
    assert q_b == pytest.approx(-cyl.area_b * v, rel=1e-12)


def test_four_way_command_reads_the_pressures_through_the_load_only():
    """The same pressure force, at other chamber pressures, asks the same opening; a higher
    resisting load asks more opening, an overrunning one less."""
    c = constants("lift")
    u = laws.four_way_command(c, 0.05, 8e6, 4e6, PS)
    dp = 1e6  # p_a up by dp and p_b by A_a dp / A_b: f_p unchanged
    assert laws.four_way_command(c, 0.05, 8e6 + dp, 4e6 + c.area_a / c.area_b * dp, PS) == (
        pytest.approx(u, rel=1e-12)
    )
    assert laws.four_way_command(c, 0.05, 12e6, 4e6, PS) > u
    assert abs(laws.four_way_command(c, -0.05, 12e6, 4e6, PS)) < abs(
        laws.four_way_command(c, -0.05, 8e6, 4e6, PS)
    )


@pytest.mark.parametrize("q", [3e-4, -2e-4])
@pytest.mark.parametrize("chamber", ["a", "b"])
def test_three_way_inversion_passes_the_flow_through_the_plant_valve(q, chamber):
    cyl = H.tilt
    c = constants("tilt")
    p = 7e6
    c_p, c_n = (c.c_pa, c.c_na) if chamber == "a" else (c.c_pb, c.c_nb)
    u = laws.three_way_command(q, p, PS, c_p, c_n, PR, H.laminar_pressure)
    assert (u > 0) == (q > 0)  # from supply to fill, to return to empty (eqs. 7-8)
    commands = (u, 0.0) if chamber == "a" else (0.0, u)
    flows = smimo_flows(*commands, p, p, cyl, H)
    assert flows[0 if chamber == "a" else 1] == pytest.approx(q, rel=1e-12)


def test_load_weight_picks_the_loaded_chamber():
    c = constants("lift")
    at_floor = (c.area_a - c.area_b) * FLOOR  # both chambers at the floor
    p_b = FLOOR
    p_a = (at_floor + c.area_b * p_b) / c.area_a
    floors = (FLOOR, FLOOR)
    assert laws.load_weight(c, p_a, p_b, *floors, BAND) == pytest.approx(0.5)
    assert laws.load_weight(c, p_a + BAND / c.area_a, p_b, *floors, BAND) == 1.0
    assert laws.load_weight(c, p_a - BAND / c.area_a, p_b, *floors, BAND) == 0.0
    # C1 at the band's edge: the smoothstep's slope vanishes there
    near = laws.load_weight(c, p_a + 0.999 * BAND / c.area_a, p_b, *floors, BAND)
    assert 1.0 - near < 1e-5


@pytest.mark.parametrize(
    "v, p_a, p_b, signs",
    [
        # lift-like load, chamber a carries it (f_p = 30 kN > (A_a - A_b) floor + band)
        (0.05, 8e6, FLOOR, (1, -1)),  # resistive extension: meter-in P->A, b to return
        (-0.05, 8e6, FLOOR, (-1, 1)),  # overrunning retraction: A->T meters, b filled
        # chamber b carries (f_p < 0): the mirror image
        (-0.05, FLOOR, 8e6, (-1, 1)),  # resistive retraction: meter-in P->B, a to return
        (0.05, FLOOR, 8e6, (1, -1)),  # overrunning extension: B->T meters, a filled
    ],
)
def test_smimo_valves_by_quadrant(v, p_a, p_b, signs):
    """The loaded chamber passes ``A v`` through its own valve; the other, at its floor,
    passes the flow of the piston's motion the other way."""
    c = constants("lift")
    u_a, u_b = laws.smimo_command(c, v, 0.3, p_a, p_b, p_a, p_b, PS, (FLOOR, FLOOR), 20.0, BAND)
    assert (math.copysign(1, u_a), math.copysign(1, u_b)) == signs
    q_a, q_b, _, _ = smimo_flows(u_a, u_b, p_a, p_b, H.lift, H)
    assert q_a == pytest.approx(c.area_a * v, rel=1e-12)
    assert q_b == pytest.approx(-c.area_b * v, rel=1e-12)


def test_meter_out_floor_rises_so_that_its_valve_passes_the_flow():
    """Extending the tilt at 0.25 m/s, chamber b meters out A_b v = 8.5903e-4 m^3/s; at
    70 % of its opening (VDC's planned headroom, 7 V) its orifice passes that at
    p_b - p_r = (8.5903e-4 / (4.5e-8 * 7))^2 = 2727.077^2 Pa: the floor rises to 8.4369 MPa,
    and held there its valve opens 7 V; chamber a, metering in, keeps the 3 MPa floor."""
    config = baseline_config("smimo")
    c = constants("tilt")
    floors = floor_split(config, 1).floors(0.25, c)
    assert floors == pytest.approx((FLOOR, PR + 2727.077**2), rel=1e-6)
    assert floors[1] == pytest.approx(8.4369e6, rel=1e-4)
    p_b = floors[1]
    _, u_b = laws.smimo_command(c, 0.25, 0.3, 12e6, p_b, 12e6, p_b, PS, floors, 20, BAND)
    assert u_b == pytest.approx(-7.0, rel=1e-9)


def _meter_out_transient(k_pp, p_b0, duration, period=1e-3, substeps=50):
    """Chamber b's pressure under the meter-out loop, the piston extending at 50 mm/s.

    The plant is the model's own: eq. 8 (``smimo_flows``) and eq. 11
    (``chamber_rates``), integrated by RK4 between samples, the command held
    (zero-order hold); chamber a at 8 MPa carries the load. Returns ``(t, p_b)`` samples.
    """
    c, cyl = constants("lift"), H.lift
    v, x, p_a, p_b = 0.05, 0.2, 8e6, p_b0
    out, t = [(0.0, p_b)], 0.0
    dt = period / substeps

    def rate(p, x):
        _, q_b, _, _ = smimo_flows(u_a, u_b, p_a, p, cyl, H)
        return chamber_rates(p_a, p, 0.0, q_b, x, v, cyl, H.bulk_modulus)[1]

    while t < duration - 1e-12:
        u_a, u_b = laws.smimo_command(c, v, x, p_a, p_b, p_a, p_b, PS, (FLOOR,) * 2, k_pp, BAND)
        for _ in range(substeps):
            k1 = rate(p_b, x)
            k2 = rate(p_b + 0.5 * dt * k1, x + 0.5 * dt * v)
            k3 = rate(p_b + 0.5 * dt * k2, x + 0.5 * dt * v)
            k4 = rate(p_b + dt * k3, x + dt * v)
            p_b += dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
            x += dt * v
        t += period
        out.append((t, p_b))
    return out


def test_meter_out_loop_drives_its_chamber_to_the_floor():
    """``p_b - floor`` decays as ``exp(-k_pp t)`` (eq. 11 with the loop's flow), from above
    and from below; without the loop (``k_pp = 0``) the chamber keeps its pressure."""
    k = 20.0
    for p0 in (5e6, 2e6):
        samples = dict(_meter_out_transient(k, p0, 0.2))
        for t in (0.05, 0.1, 0.2):
            t_key = min(samples, key=lambda s, t=t: abs(s - t))
            ratio = (samples[t_key] - FLOOR) / (p0 - FLOOR)
            assert ratio == pytest.approx(math.exp(-k * t), rel=0.05)
    held = _meter_out_transient(0.0, 5e6, 0.1)[-1][1]
    assert held == pytest.approx(5e6, rel=1e-3)  # the feedforward alone holds, never corrects


def test_low_pass_steps_are_the_sampled_first_order_filter():
    """After ``n`` samples of a unit step the low-pass is ``1 - exp(-2 pi f n T)`` exactly, so
    the high-pass (value minus low-pass) of a static load decays to zero."""
    g = laws.filter_gain(2.0, 1e-3)
    z = 0.0
    for _ in range(100):
        z = laws.low_pass_step(z, 1.0, g)
    assert z == pytest.approx(1.0 - math.exp(-2 * math.pi * 2.0 * 0.1), rel=1e-12)
    assert 1.0 - z == pytest.approx(math.exp(-0.4 * math.pi), rel=1e-12)


def test_required_velocity_signs():
    """A piston behind its path speeds up; a rising load pressure slows it (the damping
    of load-pressure feedback)."""
    base = laws.required_velocity(0.2, 0.2, 0.05, 0.0, 1.0, 10.0, 1e-9)
    assert base == 0.05
    assert laws.required_velocity(0.199, 0.2, 0.05, 0.0, 1.0, 10.0, 1e-9) == pytest.approx(0.06)
    assert laws.required_velocity(0.2, 0.2, 0.05, 1e6, 1.0, 10.0, 1e-9) == pytest.approx(0.049)


def test_load_pressure_is_the_pressure_force_over_the_piston_area():
    c = constants("lift")
    assert laws.load_pressure(c, 8e6, 3e6) * c.area_a == pytest.approx(
        c.area_a * 8e6 - c.area_b * 3e6, rel=1e-14
    )


# The controller plug-in: its settings, its systems on the station's ports, the loop.


def baseline_config(valve="smimo", mode="realistic", text=""):
    return load_config(text=f"controller: baseline\nvalve: {valve}\nmode: {mode}\n{text}")


@pytest.mark.parametrize(
    "text, words",
    [
        (
            "controller: !Baseline {lift: {smimo: {k_p: -1.0}}}",
            ["controller.lift.smimo.k_p", "> 0"],
        ),
        (
            "controller: !Baseline {tilt: {four_way: {k_pl: -1.0e-9}}}",
            ["tilt.four_way.k_pl", ">= 0"],
        ),
        ("controller: !Baseline {velocity_feedforward: 3.0}", ["velocity_feedforward", "[0, 2]"]),
        ("controller: !Baseline {switch_band: 0.0}", ["controller.switch_band", "> 0"]),
        (
            "controller: !Baseline {lift: {smimo: {pressure_filter_hz: 600.0}}}",
            ["controller.lift.smimo.pressure_filter_hz", "< 1 / (2 controller.sample_period)"],
        ),
        ("controller: !Baseline {lambda_: 3.0}", ["controller.lambda_", "unknown key"]),
        ("controller: baseline\nsupply: on_demand", ["supply", "no pressure setpoint"]),
    ],
)
def test_settings_refuse_bad_values(text, words):
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    assert all(w in str(e.value) for w in words), str(e.value)


def _sampled_once(config, inputs, samples=1):
    """The sampled controller alone, its inputs fixed; its outputs after ``samples``."""
    station = CraneStation(config, setup_for(config.valve))
    system = controller_for(config.controller).prepare(config, station, (0.0, 0.0)).system
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)
    simulator = Simulator(system, context)
    simulator.AdvanceTo((samples - 0.5) * config.controller.sample_period)
    return system, simulator.get_context()


def _inputs(names, x, p, ps, desired):
    values = {"supply_pressure_measured": [ps], "desired_piston": desired}
    for k, c in enumerate(names):
        values[f"{c}_piston_position_measured"] = [x[k]]
        values[f"{c}_pressures_measured"] = list(p[k])
    return values


def test_sampled_controller_reads_each_cylinder_its_own_ports():
    """Its commands are the laws' at the first sample (no high-pass kick: ``p_hp = 0``),
    the desired positions and velocities read per cylinder from ``desired_piston``."""
    config = baseline_config("four_way")
    names = ("lift", "tilt")
    x, p = (0.30, 0.25), ((8e6, 3e6), (4e6, 6e6))
    desired = [0.301, 0.249, 0.02, -0.03, 0.0, 0.0, 0.0, 0.0]  # x_d, xdot_d, xddot_d, xdddot_d
    system, context = _sampled_once(config, _inputs(names, x, p, PS, desired))
    for k, c in enumerate(names):
        gains = getattr(config.controller, c).four_way
        v = desired[2 + k] + gains.k_p * (desired[k] - x[k])
        u = laws.four_way_command(constants(c), v, *p[k], PS)
        assert system.GetOutputPort(f"{c}_valve_command").Eval(context)[0] == pytest.approx(u)
    assert system.GetOutputPort("command_saturations").Eval(context)[0] == 0


def test_sampled_controller_saturates_and_counts():
    """A position error far beyond what the valves pass holds both SMIMO valves of the lift
    at the limit and counts two saturations per sample."""
    config = baseline_config("smimo")
    names = ("lift", "tilt")
    x, p = (0.10, 0.25), ((8e6, 3e6), (4e6, 3e6))
    desired = [0.40, 0.25, 0, 0, 0, 0, 0, 0]  # the lift 0.3 m behind
    system, context = _sampled_once(config, _inputs(names, x, p, PS, desired), samples=3)
    limit = config.hydraulics.command_limit
    u = system.GetOutputPort("lift_valve_command").Eval(context)
    assert (u[0], u[1]) == (limit, -limit)  # P->A and B->T fully open: extending
    assert system.GetOutputPort("command_saturations").Eval(context)[0] == 2 * 3


@pytest.fixture(scope="module", params=["four_way", "smimo"])
def short_run(request):
    config = baseline_config(request.param, text="simulation: {stop_time: 1.5}")
    return simulate(config)


def test_short_run_tracks_and_holds_the_floor(short_run):
    """Over the first 1.5 s the pistons stay on the path (mm), no command saturates; with
    two 3-way valves each cylinder's unloaded chamber sits at the floor while it moves (the
    pressure forces stay clear of the switch band there)."""
    report = summary(short_run)
    assert report["health"]["healthy"]
    assert report["health"]["max_tracking_error_mm"] < 2.0
    assert report["command_saturations"] == 0
    if short_run.config.valve.name == "smimo":
        moving = (short_run.times > 0.5) & (short_run.times < 1.5)
        floor = short_run.config.valve.meter_out_pressure
        for c in ("lift", "tilt"):
            unloaded = np.min(short_run.logs[f"{c}_pressures"], axis=0)[moving]
            assert np.max(np.abs(unloaded - floor)) < 0.2e6  # 2 bar: 10x the noise


def test_rest_pressures_carry_the_standstill_force():
    """With two 3-way valves the run starts with the loaded chamber carrying the plant's
    standstill force (Drake's gravity forces over the lever) and the other at the floor."""
    config = baseline_config("smimo")
    station = CraneStation(config, setup_for(config.valve))
    q0 = station.geometry.joint_angles(make_path(station.geometry, config.trajectory).start)
    prepared = controller_for(config.controller).prepare(config, station, q0)
    floor = config.valve.meter_out_pressure
    for (p_a, p_b), f, (_, cyl) in zip(
        prepared.initial_pressures, standstill_forces(config, station, q0), config.cylinders()
    ):
        assert cyl.area_a * p_a - cyl.area_b * p_b == pytest.approx(f, rel=1e-9)
        assert min(p_a, p_b) == pytest.approx(floor)


class _Landscape:
    """A stand-in for the simulations: a synthetic score of the gains, so that the search
    itself is tested. The lift's indicator falls as ``k_p`` rises, until at
    ``k_p > 15`` the loop rings (twenty times worse); every other gain is indifferent."""

    def submit(self, fn, base_text, overrides):
        k_p = overrides["controller.lift.four_way.k_p"]
        lift = 0.003 - 1e-4 * k_p if k_p <= 15.0 else 0.05
        row = {"status": "ok", "healthy": True, "lift_indicator_s": lift}
        row.update(tilt_indicator_s=0.002, saturated_fraction=0.0)
        future = cf.Future()
        future.set_result(row)
        return future


def test_search_finds_the_edge_and_backs_off_it():
    """The grid picks ``k_p = 10``, the coordinate search climbs to ``10 sqrt(2)`` (just
    below the cliff at 15), and the margin stage steps back to 10, where a sqrt(2)
    change either way costs at most twice the score."""
    tried = []
    search = tuning.Search("four_way", _Landscape(), lambda *row: tried.append(row))
    edge = search.coordinates(search.grid())
    assert edge[("lift", "k_p")] == pytest.approx(10.0 * math.sqrt(2.0))
    winner = search.margin(edge)
    assert winner[("lift", "k_p")] == pytest.approx(10.0)
    assert {stage for _, stage, *_ in tried} >= {"grid", "x2 pass 1", "x1.41 pass 1", "margin"}
    assert tuning.score({"status": "simulation_error"}) == math.inf
    assert tuning.score({"status": "ok", "healthy": False}) == math.inf


@pytest.mark.slow
@pytest.mark.parametrize(
    "valve, indicators", [("four_way", (0.00252, 0.00184)), ("smimo", (0.00368, 0.00108))]
)
def test_defaults_are_the_tuning_winner(valve, indicators):
    """The default gains give the winner's row of ``python -m
    drake_crane.studies.baseline_tuning`` (Table II's indicator at t_f = 5 s, realistic)."""
    report = summary(simulate(baseline_config(valve)))
    assert report["health"]["healthy"] and report["command_saturations"] == 0
    got = tuple(c["indicator_s"] for c in report["cylinders"])
    assert got == pytest.approx(indicators, abs=5e-6)
