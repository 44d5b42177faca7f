"""One step of the sampled controller, through Drake, against physics and closed forms.

Each test fixes the controller's input ports, runs its periodic update
(``EvalUniquePeriodicDiscreteUpdate``) and reads the new state by name
(``SampledVdcController.State``). The expected values come from elsewhere:
Drake's own inverse dynamics for the static load, the plant's valve and
chamber model for what the commands do to the pressures, the closed form of
a first-order filter, the ideal controller's adaptation-rate port, and the
step itself run at pressures shifted by the noise.
"""

import math

import numpy as np
import pytest
from conftest import fix_readings, readings
from pydrake.multibody.tree import MultibodyForces

from drake_crane.config import run_config
from drake_crane.control.controller import THETA_FIELDS
from drake_crane.loop.build import build_diagram
from drake_crane.model.hydraulics import chamber_rates, four_way_flows, smimo_flows
from drake_crane.model.plant import set_payload

VALVES = ["smimo", "four_way"]


class Rig:
    """A realistic loop's sampled controller with its inputs fixed by hand."""

    def __init__(self, valve, configure=None):
        self.config = config = run_config(valve, "realistic", 10.0)
        if configure is not None:
            configure(config)
        self.handles = build_diagram(config)
        self.controller = self.handles.controller
        self.cylinders = self.handles.geometry.cylinders
        self.period = config.controller.sample_period
        self.ps = config.hydraulics.supply_pressure
        # the path's start, on the encoder's grid
        r = config.sensors.encoder_resolution
        self.grid = [round(x / r) * r for x in self.handles.path.flat_piston(0.0)[:2]]
        self.resolution = r
        self.sensors = self.handles.station.GetSubsystemByName("sensors")

    def plant_state(self, x, v=(0.0, 0.0)):
        """Joint angles and rates that put the pistons at ``x`` (a quarter count above)."""
        r = self.resolution
        return [*(c.joint_angle(xk + 0.25 * r) for c, xk in zip(self.cylinders, x)), *v]

    def step(self, z=None, k=0, state=None, pressures=(8e6, 4e6, 8e6, 4e6), desired=None):
        """The discrete state after the update at ``t = k T`` from state ``z`` (the initial
        one if ``None``): the controller's state, then each cylinder's held commands."""
        c = self.controller
        ctx = c.CreateDefaultContext()
        ctx.SetTime(k * self.period)
        if z is not None:
            ctx.SetDiscreteState(0, z)
        desired = [*self.grid, *[0.0] * 6] if desired is None else desired
        state = state or self.plant_state(self.grid)
        measured = readings(self.handles, k * self.period, state, pressures)
        fix_readings(c, ctx, self.handles, measured, self.ps, desired)
        values = c.EvalUniquePeriodicDiscreteUpdate(ctx)
        return [values.get_vector(i).value().copy() for i in range(values.num_groups())]

    def named(self, z):
        return self.controller.State(z)


def _static_piston_forces(rig, x):
    """Drake's inverse dynamics at rest: the cylinder forces that hold the booms at the joint
    angles of piston positions ``x`` (``tau_k = J_k f_k``)."""
    plant = rig.handles.plant
    ctx = plant.CreateDefaultContext()
    set_payload(plant, ctx, rig.config.payload_kg)
    q = [c.joint_angle(xk) for c, xk in zip(rig.cylinders, x)]
    plant.SetPositions(ctx, q)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(ctx, forces)  # gravity
    tau = plant.CalcInverseDynamics(ctx, np.zeros(2), forces)
    return [tau[k] / c.piston(q[k])[1] for k, c in enumerate(rig.cylinders)]


@pytest.mark.parametrize("valve", VALVES)
def test_first_sample_at_rest_holds_the_static_load(valve):
    """Booms at rest on the path's start: the encoders read the grid, nothing moves, and the
    required force is the static load that Drake's inverse dynamics gives."""
    rig = Rig(valve)
    s = rig.named(rig.step()[0])
    assert (s.lift_x, s.tilt_x) == tuple(rig.grid)  # a quarter count is rounded away
    assert (s.lift_xdot, s.tilt_xdot) == (0.0, 0.0)
    load = _static_piston_forces(rig, rig.grid)
    for name, f in zip(("lift", "tilt"), load):
        assert getattr(s, f"{name}_xdot_r") == pytest.approx(0.0, abs=1e-12)
        assert getattr(s, f"{name}_f_cr") == pytest.approx(f, rel=1e-12)
        assert getattr(s, f"{name}_f_pr") == pytest.approx(f, rel=1e-10)  # no friction at rest
    assert load[0] > 1e3 and load[1] > 1e2  # the booms do weigh on the cylinders
    assert s.started == 1.0 and s.saturations == 0.0
    assert rig.controller.law.theta0 == ()  # no link adapts: no parameters in the state
    assert not any("theta" in f for f in rig.controller.fields)


@pytest.mark.parametrize("valve", VALVES)
def test_commands_restore_the_pressures_at_the_designed_rate(valve):
    """At rest with the chambers off their references by a known error, the commands, fed to
    the plant's own valve and chamber model, give the error dynamics the law is designed for:
    SMIMO ``dp/dt = beta k_f (p_r - p)`` per chamber (eqs. 18-21), the 4-way valve
    ``df_p/dt = beta k_f (f_pr - f_p)`` for the load-pressure force."""
    rig = Rig(valve)
    rig.sensors.noise[:] = 0.0
    first = rig.step()[0]
    refs = rig.named(first)
    h = rig.config.hydraulics
    beta, cyls, gains = (
        h.bulk_modulus,
        (h.lift, h.tilt),
        rig.handles.setup.cylinder_gains(rig.config),
    )
    if valve == "smimo":
        errors = [0.4e6, -0.3e6, -0.25e6, 0.5e6]  # p_r - p per chamber
        p_r = [refs.lift_p_ar_prev, refs.lift_p_br_prev, refs.tilt_p_ar_prev, refs.tilt_p_br_prev]
        p = [r - e for r, e in zip(p_r, errors)]
    else:
        errors = [2e3, -1.5e3]  # f_pr - f_p per cylinder
        p = []
        for cyl, f_pr, e in zip(cyls, (refs.lift_f_pr_prev, refs.tilt_f_pr_prev), errors):
            p_b = 4e6
            p += [(f_pr - e + cyl.area_b * p_b) / cyl.area_a, p_b]
    _, lift_u, tilt_u = rig.step(first, k=1, pressures=p)
    for k, (cyl, u, g) in enumerate(zip(cyls, (lift_u, tilt_u), gains)):
        p_a, p_b = p[2 * k], p[2 * k + 1]
        if valve == "smimo":
            q = smimo_flows(u[0], u[1], p_a, p_b, cyl, h, rig.ps)
        else:
            q = four_way_flows(u[0], p_a, p_b, cyl, h, rig.ps)
        dp_a, dp_b = chamber_rates(p_a, p_b, q[0], q[1], rig.grid[k], 0.0, cyl, beta)
        if valve == "smimo":
            expected = [beta * g.k_fa * errors[2 * k], beta * g.k_fb * errors[2 * k + 1]]
            np.testing.assert_allclose([dp_a, dp_b], expected, rtol=1e-6)
        else:
            df_p = cyl.area_a * dp_a - cyl.area_b * dp_b
            assert df_p == pytest.approx(beta * g.k_f * errors[k], rel=1e-6)


def test_velocity_filter_follows_a_ramp_as_its_closed_form():
    """Pistons moving ``m`` encoder counts per sample from the first sample on: the filtered
    velocity after ``j`` more samples is ``v (1 - (1 - a)^j)``, ``a = 1 - exp(-2 pi f_c T)``;
    a reference rate pushed off zero decays as ``(1 - a)^j`` while nothing moves."""
    rig = Rig("smimo")
    c, T, r = rig.config.controller, rig.period, rig.resolution
    a = 1.0 - math.exp(-2 * math.pi * c.rate_filter_hz * c.sample_period)
    counts = (50, -30)
    v = [m * r / T for m in counts]
    z = None
    for j in range(8):
        x = [xk + j * m * r for xk, m in zip(rig.grid, counts)]
        z = rig.step(z, k=j, state=rig.plant_state(x))[0]
        s = rig.named(z)
        assert (s.lift_x, s.tilt_x) == pytest.approx(x, abs=1e-12)
        expected = [vk * (1 - (1 - a) ** j) for vk in v]
        np.testing.assert_allclose([s.lift_xdot, s.tilt_xdot], expected, rtol=1e-9, atol=1e-12)
    z = rig.step()[0]
    s = rig.named(z)
    s.lift_p_ar_rate, s.tilt_p_br_rate = 1e6, -2e5
    for j in range(1, 6):
        z = rig.step(z, k=j)[0]
        s = rig.named(z)
        got = [s.lift_p_ar_rate, s.tilt_p_br_rate, s.lift_p_br_rate]
        np.testing.assert_allclose(got, [1e6 * (1 - a) ** j, -2e5 * (1 - a) ** j, 0.0], atol=1e-6)


@pytest.mark.parametrize("valve", VALVES)
def test_pressure_noise_is_the_reading_of_shifted_pressures(valve):
    """Row ``k`` of the noise table at ``t = k T`` is the same as the pressures shifted by it,
    bit for bit, for the commands and the on-demand supply's setpoint; other samples do not
    see it, and past the table's end its last row holds."""
    rig = Rig(valve, lambda c: setattr(c, "supply", "on_demand"))
    noise = rig.sensors.noise
    noise[:] = 0.0
    delta = np.array([0.3e6, -0.2e6, 0.15e6, 0.1e6])
    p = np.array([2.0e6, 2.5e6, 2.2e6, 2.4e6])  # below the references: the valves meter in
    first = rig.step()[0]
    k, last = 7, len(noise) - 1
    clean = rig.step(first, k=k, pressures=p)
    clean_next = rig.step(first, k=k + 1, pressures=p)
    shifted_beyond = rig.step(first, k=last + 5, pressures=p + delta)
    shifted = rig.step(first, k=k, pressures=p + delta)
    noise[k] = delta
    for got, want in zip(rig.step(first, k=k, pressures=p), shifted):
        np.testing.assert_array_equal(got, want)
    for got, want in zip(rig.step(first, k=k + 1, pressures=p), clean_next):
        np.testing.assert_array_equal(got, want)
    assert not np.array_equal(clean[1], shifted[1])  # the noise does reach the commands
    demands = [rig.named(z[0]).supply_pressure_demand for z in (clean, shifted)]
    assert demands[0] != demands[1] and min(demands) > 0.0  # and the supply's setpoint
    noise[k] = 0.0
    noise[last] = delta
    for got, want in zip(rig.step(first, k=last + 5, pressures=p), shifted_beyond):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("valve", VALVES)
def test_saturated_commands_are_held_at_the_limit_and_counted(valve):
    """The path 50 mm ahead: every command at the limit, each counted once per sample, and the
    held commands of each cylinder's state group are the logged ones."""
    rig = Rig(valve)
    limit = rig.config.hydraulics.command_limit
    names = rig.handles.setup.command_names
    desired = [rig.grid[0] + 0.05, rig.grid[1] - 0.05, 0.3, -0.3, 0.0, 0.0, 0.0, 0.0]
    z = None
    for j in range(3):
        z, lift_u, tilt_u = rig.step(z, k=j, desired=desired)
        s = rig.named(z)
        for cyl, held in (("lift", lift_u), ("tilt", tilt_u)):
            logged = [getattr(s, f"{cyl}_{n}") for n in names]
            np.testing.assert_array_equal(held, logged)
            np.testing.assert_array_equal(np.abs(held), limit)
        assert s.saturations == (j + 1) * 2 * len(names)


def _adaptive(config):
    config.controller.adaptation.enabled = True


def test_adaptation_steps_by_the_ideal_controllers_rate():
    """O2's parameters after one sample: ``theta + T dtheta/dt``, with the rate that the ideal
    controller's ``adaptation_rate`` port gives at the same state and desired motion."""
    rig = Rig("smimo", _adaptive)
    desired = [rig.grid[0] + 2e-3, rig.grid[1] - 2e-3, 0.02, -0.01, 0.1, 0.0, 0.0, 0.0]
    s = rig.named(rig.step(desired=desired)[0])
    config = run_config("smimo", "ideal", 10.0)
    _adaptive(config)
    ideal = build_diagram(config).controller
    ctx = ideal.CreateDefaultContext()  # O2's parameters at their initial values
    q = [c.joint_angle(x) for c, x in zip(rig.cylinders, (s.lift_x, s.tilt_x))]
    ideal.GetInputPort("joint_state").FixValue(ctx, [*q, 0.0, 0.0])
    for name, p in (("lift", [8e6, 4e6]), ("tilt", [8e6, 4e6])):
        ideal.GetInputPort(f"{name}_pressures").FixValue(ctx, p)
    ideal.GetInputPort("desired_piston").FixValue(ctx, desired)
    ideal.GetInputPort("supply_pressure_measured").FixValue(ctx, [rig.ps])
    rate = ideal.GetOutputPort("adaptation_rate").Eval(ctx)
    theta0 = np.array(rig.controller.law.theta0)
    theta = [getattr(s, f"tilt_boom_{f}") for f in THETA_FIELDS]
    np.testing.assert_allclose(theta, theta0 + rig.period * rate, rtol=1e-12)
    assert np.all(np.abs(theta - theta0) > 1e-9 * np.abs(theta0))  # it did adapt
