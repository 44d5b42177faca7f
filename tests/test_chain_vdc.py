"""VDC as a recursion over any serial chain, on the 3-DOF HIAB (lift, tilt and the
telescope): the required forces against Drake's inverse dynamics, the forward dynamics
against Drake's, the distribution's statics against hand sums, and the closed loop on it."""

import dataclasses

import numpy as np
import pytest
from conftest import drake_tau as _drake_tau

from drake_crane.config import CraneConfig
from drake_crane.control import vdc
from drake_crane.control.controllers.vdc import vdc_models
from drake_crane.control.setups import setup_for
from drake_crane.loop.build import build_diagram
from drake_crane.loop.metrics import summary
from drake_crane.loop.run import integration_scheme, simulate
from drake_crane.model.cylinders import friction_time_constants
from drake_crane.model.plant import set_payload
from drake_crane.model.station import CraneStation

URDF = "hiab_xs031_3dof.urdf"
RNG = np.random.default_rng(21)


def _config(**kw):
    c = CraneConfig(**kw)
    c.crane.urdf = URDF
    c.trajectory = "diamond"
    return c


@pytest.fixture(scope="module", params=[0.0, 475.0], ids=["no_payload", "rated_payload"])
def station(request):
    c = _config()
    c.payload_kg = request.param
    st = CraneStation(c, setup_for(c.valve))
    ctx = st.plant.CreateDefaultContext()
    set_payload(st.plant, ctx, c.payload_kg)
    return st, vdc_models(c, st).plant_model, ctx


def _states(n=6):
    for _ in range(n):
        q = np.array([-1.3, -1.9, 0.5]) + RNG.uniform(-0.3, 0.3, 3) * (1, 1, 0.5)
        yield q, RNG.normal(0, 0.3, 3), RNG.normal(0, 1.0, 3)


def test_the_chain_reproduces_drakes_inverse_dynamics(station):
    """With V = V_r, K = 0 and exact parameters, each cylinder's J_x f_c is Drake's joint
    force: two revolute joints (through their closed chains) and the prismatic telescope."""
    st, model, ctx = station
    for q, qd, qdd in _states():
        tau = _drake_tau(st.plant, ctx, q, qd, qdd)
        f_c = vdc.inverse_dynamics(model, q, qd, qdd)
        J = [c.piston(qk)[1] for c, qk in zip(st.geometry.cylinders, q)]
        np.testing.assert_allclose(np.multiply(J, f_c), tau, rtol=1e-9, atol=1e-6)


def test_the_forward_dynamics_inverts_drakes(station):
    st, model, ctx = station
    for q, qd, qdd in _states():
        tau = _drake_tau(st.plant, ctx, q, qd, qdd)
        J = [c.piston(qk)[1] for c, qk in zip(st.geometry.cylinders, q)]
        # Drake's forces agree to 1e-9 relative; the 475 kg tip amplifies that in qdd
        np.testing.assert_allclose(vdc.forward_dynamics(model, q, qd, tau / J), qdd, atol=1e-6)


def test_a_wrong_telescope_mass_breaks_the_inverse_dynamics(station):
    """The check can fail: 1 % more mass on the telescope's body moves its force off Drake's."""
    st, model, ctx = station
    bodies = list(model.bodies)
    bodies[2] = bodies[2].scaled(1.01)
    wrong = dataclasses.replace(model, bodies=tuple(bodies))
    q, qd, qdd = next(_states(1))
    tau = _drake_tau(st.plant, ctx, q, qd, qdd)
    assert abs(vdc.inverse_dynamics(wrong, q, qd, qdd)[2] - tau[2]) > 1e-3 * abs(tau[2])


def test_the_telescope_joint_carries_what_its_cylinder_does_not(station):
    """At rest the prismatic joint's wrench on the telescope has no force along the axis
    (the cylinder carries it all) and the cylinder holds the telescope's weight along it:
    f_c = m_tip g sin(slope) by hand, the slope the axis' world angle."""
    st, model, _ = station
    q = (-1.3, -1.9, 0.5)
    chain = vdc.rigid_chain(model, q, (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.0)
    n = chain.n[2]
    T = chain.f_T[2]
    assert abs(T[0] * n[0] + T[1] * n[1]) < 1e-9 * np.hypot(T[0], T[1])
    phi = st.geometry.body_angles(*q)[2]  # the telescope's frame: its x axis is the joint's
    mass = model.bodies[2].mass
    # the pins lie on the axis to the file's nine digits: their line is 1e-9 rad off it
    assert chain.f_c[2] == pytest.approx(mass * vdc.GRAVITY * np.sin(phi), rel=1e-8)


def test_the_telescope_is_stiff_and_takes_the_implicit_scheme():
    """The friction time constant 1/(c J^2 (M^-1)_kk) by hand from Drake's mass matrix: the
    telescope's is microseconds, so realistic runs take the stiff scheme; ideal runs and the
    2-DOF crane keep the explicit one, and a telescope with soft friction would too."""
    c = _config()
    c.mode = "realistic"
    h = build_diagram(c)
    ctx = h.plant.CreateDefaultContext()
    h.plant.SetPositions(ctx, h.q0)
    taus = friction_time_constants(h.plant, ctx, h.geometry, [y for _, y in c.cylinders()])
    M_inv = np.linalg.inv(h.plant.CalcMassMatrix(ctx))
    f = c.hydraulics.extension.friction
    assert taus[2] == pytest.approx(
        1 / ((f.smoothing * f.coulomb_pos + f.viscous_pos) * M_inv[2, 2]), rel=1e-12
    )
    assert taus[2] < 1e-5 < 5e-5 < min(taus[:2])
    assert integration_scheme(c, h, ctx) == "radau3"
    # With the rated 475 kg on the hook the telescope's mode slows to 18 us: still stiff.
    set_payload(h.plant, ctx, 475.0)
    loaded = friction_time_constants(h.plant, ctx, h.geometry, [y for _, y in c.cylinders()])
    assert 1e-5 < loaded[2] < c.simulation.stiff_time_constant
    assert integration_scheme(c, h, ctx) == "radau3"
    c.hydraulics.extension.friction.smoothing = 1.0
    assert integration_scheme(c, h, ctx) == "runge_kutta3"
    two = CraneConfig(mode="realistic")
    h2 = build_diagram(two)
    ctx2 = h2.plant.CreateDefaultContext()
    h2.plant.SetPositions(ctx2, h2.q0)
    assert integration_scheme(two, h2, ctx2) == "runge_kutta3"


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
@pytest.mark.parametrize("mode", ["ideal", "realistic"])
def test_the_3dof_crane_tracks_the_diamond(valve, mode):
    """The first 2 s of the diamond (the first edge under way): every cylinder within
    0.1 mm, no saturated command, the telescope held at its run-out."""
    c = _config(valve=valve, mode=mode)
    c.simulation.stop_time = 2.0
    s = summary(simulate(c))
    assert [cyl["name"] for cyl in s["cylinders"]] == ["lift", "tilt", "extension"]
    for cyl in s["cylinders"]:
        assert cyl["max_abs_error_m"] < 1e-4, cyl
    assert s["command_saturations"] == 0
    assert s["cylinders"][2]["indicator_s"] is None  # the path holds the telescope still
    assert s["integration_scheme"] == ("radau3" if mode == "realistic" else "runge_kutta3")


@pytest.mark.slow
@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_the_whole_diamond_at_the_slowest_speed(valve):
    """The acceptance run: the whole diamond at t_f = 10 s (40 s), realistic mode: every
    cylinder within 2 mm and not one saturated command (measured: 0.011 and 0.027 mm)."""
    c = _config(valve=valve)
    c.trajectory.t_f = 10.0
    s = summary(simulate(c))
    for cyl in s["cylinders"]:
        assert cyl["max_abs_error_m"] < 2e-3, cyl
    assert s["command_saturations"] == 0
    assert s["health"]["healthy"]


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_the_telescope_tracks_the_source_joint_sines(valve):
    """The source's joint-space mode moves all three joints, the telescope at 0.1 m/s: its
    velocity loop at 30 Hz (k_x = 3e-4) tracks within 2 mm over the first second (measured
    0.6 and 1.1 mm); the lift's k_x on the 6.7 kg telescope rings at 174 Hz instead, which
    the implicit scheme can only follow in microsecond steps."""
    c = _config(valve=valve)
    c.trajectory = "joint_sines"
    c.simulation.stop_time = 1.0
    r = simulate(c)
    s = summary(r)
    for cyl in s["cylinders"]:
        assert cyl["max_abs_error_m"] < 2e-3, cyl
    assert r.steps < 10_000  # about one per 1 ms sample, not one per microseconds
