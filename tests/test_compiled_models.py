"""The compiled systems equal the float models they are generated from, state by state.

The chamber pairs and the cylinders are ``CompiledSystem`` s generated from
the same functions the hand-computed tests check on floats. Here random
states and inputs go through both: the compiled derivatives and outputs, and
the float functions called directly. Their code also equals Drake's own
symbolic evaluator, bit for bit (``test_kernels``).
"""

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from drake_crane.config import CraneConfig
from drake_crane.model import friction
from drake_crane.model.cylinders import (
    CYLINDER_SIGNALS,
    CylinderForceApplication,
    CylinderMechanics,
    end_stop_force,
)
from drake_crane.model.hydraulics import (
    MPA,
    FourWayCylinder,
    SmimoChamberPair,
    chamber_rates,
    four_way_flows,
    smimo_flows,
    throttling_power,
)
from drake_crane.model.supplies.constant import ConstantPressureSource

H = CraneConfig().hydraulics
RNG = np.random.default_rng(7)


@pytest.mark.parametrize("kind", [SmimoChamberPair, FourWayCylinder], ids=["smimo", "four_way"])
def test_chamber_pair_derivatives_are_the_float_model(kind):
    supply = ConstantPressureSource(H.supply_pressure, drop_time=0.5, drop_fraction=0.3)
    supply_context = supply.CreateDefaultContext()
    n, p0 = kind.NUM_COMMANDS, (9e6, 4e6)
    pair = kind("pair", H.tilt, H, p0, spool=H.spool, opening_limits=(4.0,) * n)
    context = pair.CreateDefaultContext()
    for _ in range(20):
        t = RNG.uniform(0.0, 1.0)
        u = RNG.uniform(-8.0, 8.0, n)
        x, xdot = RNG.uniform(0.05, 0.55), RNG.uniform(-0.1, 0.1)
        # Pressures from below return to above supply: the holds must act too.
        p = RNG.uniform(0.5e6, 20e6, 2)
        spool = RNG.uniform(-6.0, 6.0, 2 * n)
        context.SetTime(t)
        supply_context.SetTime(t)
        ps = H.supply_pressure * (0.7 if t >= 0.5 else 1.0)
        assert supply.GetOutputPort("supply_pressure").Eval(supply_context)[0] == ps
        pair.GetInputPort("supply_pressure").FixValue(context, [ps])
        pair.GetInputPort("valve_command").FixValue(context, u)
        pair.GetInputPort("piston_state").FixValue(context, [x, xdot])
        z = np.zeros(10)
        z[:2] = p / MPA - np.array(p0) / MPA
        pair.set_state(context, [0.0, *spool, *z])
        derivatives = pair.derivatives(context)
        dv, d = derivatives[: 1 + 2 * n], derivatives[1 + 2 * n :]

        pa, pb = (min(max(v, H.return_pressure), H.supply_pressure) for v in p)
        opening = [min(max(s, -4.0), 4.0) for s in spool[0::2]]
        if kind is SmimoChamberPair:
            flows = smimo_flows(*opening, pa, pb, H.tilt, H, ps)
        else:
            flows = four_way_flows(opening[0], pa, pb, H.tilt, H, ps)
        np.testing.assert_allclose(pair.GetOutputPort("flows").Eval(context), flows, rtol=1e-13)
        np.testing.assert_allclose(
            pair.GetOutputPort("pressures").Eval(context), [pa, pb], rtol=1e-15
        )

        rates = chamber_rates(pa, pb, flows[0], flows[1], x, xdot, H.tilt, H.bulk_modulus)
        held = []
        for raw, rate in zip(p, rates):
            if raw <= H.return_pressure:
                rate = max(rate, 0.0)
            elif raw >= H.supply_pressure:
                rate = min(rate, 0.0)
            held.append(rate / MPA)
        np.testing.assert_allclose(d[:2], held, rtol=1e-12, atol=1e-12)
        power = pa * max(flows[2], 0.0) + pb * max(flows[3], 0.0)  # eq. 33
        assert d[2] == pytest.approx(power * 1e-3, rel=1e-12, abs=1e-15)
        lost = throttling_power(pa, pb, flows, ps, H.return_pressure)
        np.testing.assert_allclose(d[8:10], np.array(lost) * 1e-3, rtol=1e-12, atol=1e-15)
        w = 2 * math.pi * H.spool.natural_frequency_hz
        for i in range(n):
            s, r = spool[2 * i], spool[2 * i + 1]
            assert dv[1 + 2 * i] == pytest.approx(w * r, rel=1e-14)
            expected = w * (u[i] - s) - 2 * H.spool.damping * w * r
            assert dv[2 + 2 * i] == pytest.approx(expected, rel=1e-13, abs=1e-9)


def _pairs_with_forces(geometry):
    """Both cylinders' pairs with their mechanics, and the force application, in one diagram."""
    builder = DiagramBuilder()
    forces = builder.AddSystem(CylinderForceApplication(geometry))
    pairs = []
    for k, (cyl, link) in enumerate(zip((H.lift, H.tilt), geometry.cylinders)):
        mechanics = CylinderMechanics(link, k, cyl.friction, H, 2)
        pair = builder.AddSystem(SmimoChamberPair(link.name, cyl, H, P0, mechanics=mechanics))
        joint = forces.GetInputPort(f"{link.name}_generalized_force")
        builder.Connect(pair.GetOutputPort("generalized_force"), joint)
        for port in ("valve_command", "plant_state", "supply_pressure"):
            builder.ExportInput(pair.GetInputPort(port), f"{link.name}_{port}")
        pairs.append(pair)
    return builder.Build(), forces, pairs


P0 = (6e6, 3e6)


def test_cylinder_forces_are_the_float_model(geometry):
    """Generalized forces ``J_x f_c`` with friction and end stops, against the float functions;
    the pairs integrate the end-stop and friction work."""
    diagram, forces, pairs = _pairs_with_forces(geometry)
    context = diagram.CreateDefaultContext()
    fc_context = forces.GetMyContextFromRoot(context)
    frictions = (H.lift.friction, H.tilt.friction)
    stops = 0
    # Piston positions 5 mm past each end stop (where the pins reach) and inside the stroke.
    targets = [
        [-0.005, cyl.stroke + 0.005, *RNG.uniform(0.0, cyl.stroke, 20)]
        for cyl in geometry.cylinders
    ]
    for xs in zip(*targets):
        q = []
        for cyl, x in zip(geometry.cylinders, xs):
            try:
                q.append(cyl.joint_angle(x))
            except ValueError:  # beyond the pins' reach
                q.append(cyl.joint_angle(cyl.stroke / 2))
        v = RNG.uniform(-0.3, 0.3, 2)
        p = RNG.uniform(2e6, 18e6, 4)
        for k, (cyl, pair) in enumerate(zip(geometry.cylinders, pairs)):
            diagram.GetInputPort(f"{cyl.name}_plant_state").FixValue(context, [*q, *v])
            diagram.GetInputPort(f"{cyl.name}_valve_command").FixValue(context, [0.0, 0.0])
            diagram.GetInputPort(f"{cyl.name}_supply_pressure").FixValue(context, [19e6])
            z = np.zeros(1 + 10 + 2)
            z[1:3] = (p[2 * k : 2 * k + 2] - np.array(P0)) / MPA
            pair.set_state(context, z)
        tau = forces.GetOutputPort("generalized_force").Eval(fc_context)
        for k, (cyl, c) in enumerate(zip(geometry.cylinders, (H.lift, H.tilt))):
            x, J, _ = cyl.piston(q[k])
            xdot = J * v[k]
            signals = dict(
                zip(
                    CYLINDER_SIGNALS,
                    pairs[k].GetOutputPort("cylinder").Eval(pairs[k].GetMyContextFromRoot(context)),
                )
            )
            np.testing.assert_allclose([signals["x"], signals["xdot"]], [x, xdot], rtol=1e-14)
            f_f = friction.friction_force(xdot, frictions[k])
            f_e = end_stop_force(x, xdot, cyl.stroke, H)
            stops += f_e != 0.0
            f_p = c.area_a * p[2 * k] - c.area_b * p[2 * k + 1]  # eq. 6
            f_c = f_p - f_f + f_e  # eq. 5
            assert tau[k] == pytest.approx(J * f_c, rel=1e-12)
            assert signals["generalized_force"] == tau[k]
            assert signals["cylinder_force"] == pytest.approx(f_c, rel=1e-12)
            assert signals["friction_force"] == pytest.approx(f_f, rel=1e-13, abs=1e-9)
            works = pairs[k].derivatives(context)[-2:]
            assert works[0] == pytest.approx(f_e * xdot * 1e-3, rel=1e-12, abs=1e-15)
            assert works[1] == pytest.approx(f_f * xdot * 1e-3, rel=1e-12, abs=1e-15)
    assert stops >= 2  # the end stops were in play
