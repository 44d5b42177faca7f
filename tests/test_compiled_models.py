"""The C++ systems equal the float models they are compiled from, state by state.

The chamber pairs and the cylinders are ``SymbolicVectorSystem`` s built from
the same functions the hand-computed tests check on floats. Here random
states and inputs go through both: the compiled derivatives and outputs, and
the float functions called directly.
"""

import math

import numpy as np
import pytest

from drake_crane.config import CraneConfig
from drake_crane.model import friction
from drake_crane.model.cylinders import CylinderForceApplication, end_stop_force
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
    valves = pair.GetSubsystemByName("valves")
    chamber = pair.GetSubsystemByName("chamber")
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
        vc = valves.GetMyMutableContextFromRoot(context)
        cc = chamber.GetMyMutableContextFromRoot(context)
        vc.SetContinuousState([0.0, *spool])
        z = np.zeros(10)
        z[:2] = p / MPA - np.array(p0) / MPA
        cc.SetContinuousState(z)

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
        d = chamber.EvalTimeDerivatives(cc).CopyToVector()
        np.testing.assert_allclose(d[:2], held, rtol=1e-12, atol=1e-12)
        power = pa * max(flows[2], 0.0) + pb * max(flows[3], 0.0)  # eq. 33
        assert d[2] == pytest.approx(power * 1e-3, rel=1e-12, abs=1e-15)
        lost = throttling_power(pa, pb, flows, ps, H.return_pressure)
        np.testing.assert_allclose(d[8:10], np.array(lost) * 1e-3, rtol=1e-12, atol=1e-15)
        w = 2 * math.pi * H.spool.natural_frequency_hz
        dv = valves.EvalTimeDerivatives(vc).CopyToVector()
        for i in range(n):
            s, r = spool[2 * i], spool[2 * i + 1]
            assert dv[1 + 2 * i] == pytest.approx(w * r, rel=1e-14)
            expected = w * (u[i] - s) - 2 * H.spool.damping * w * r
            assert dv[2 + 2 * i] == pytest.approx(expected, rel=1e-13, abs=1e-9)


def test_cylinder_forces_are_the_float_model(geometry):
    """Generalized forces ``J_x f_c`` with friction and end stops, against the float functions."""
    forces = CylinderForceApplication(geometry, H)
    context = forces.CreateDefaultContext()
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
        f_p = RNG.uniform(-5e4, 8e4, 2)
        forces.GetInputPort("plant_state").FixValue(context, [*q, *v])
        for k, cyl in enumerate(geometry.cylinders):
            forces.GetInputPort(f"{cyl.name}_pressure_force").FixValue(context, [f_p[k]])
        tau = forces.GetOutputPort("generalized_force").Eval(context)
        for k, cyl in enumerate(geometry.cylinders):
            x, J, _ = cyl.piston(q[k])
            xdot = J * v[k]
            np.testing.assert_allclose(
                forces.GetOutputPort(f"{cyl.name}_piston_state").Eval(context),
                [x, xdot],
                rtol=1e-14,
            )
            f_f = friction.friction_force(xdot, frictions[k])
            f_e = end_stop_force(x, xdot, cyl.stroke, H)
            stops += f_e != 0.0
            f_c = f_p[k] - f_f + f_e  # eq. 5
            assert tau[k] == pytest.approx(J * f_c, rel=1e-12)
            assert forces.GetOutputPort("friction_force").Eval(context)[k] == pytest.approx(
                f_f, rel=1e-13, abs=1e-9
            )
    assert stops >= 2  # the end stops were in play
