"""The compiled kernels equal the float models at random states (to 1e-12).

* The actuation kernel (valves, chambers, kinematics, cylinder force; code
  generated from the symbolic model) against the model functions called on
  floats, for both valve set-ups, with a supply-pressure drop, opening limits
  (a stuck valve), the make-up and relief holds and the end stops engaged.
* The compiled controller steps (``control.compiled``, numba) against the
  controllers' Python systems, for both set-ups and both split policies, with
  adaptation, saturation and a measured supply pressure below the split's
  bound.
"""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_crane.config import CraneConfig, run_config
from drake_crane.control import compiled
from drake_crane.control.controller import IdealVdcController, SampledVdcController
from drake_crane.loop.build import build_diagram
from drake_crane.model import actuation, codegen, friction
from drake_crane.model.cylinders import end_stop_force
from drake_crane.model.hydraulics import (
    MPA,
    chamber_rates,
    four_way_flows,
    smimo_flows,
    throttling_power,
)
from drake_crane.model.scalar import where

H = CraneConfig().hydraulics
RNG = np.random.default_rng(11)
DROP_TIME, DROP = 0.5, 0.3


def _supply(t):
    return (1.0 - DROP) * H.supply_pressure if t >= DROP_TIME else H.supply_pressure


def _model(valve, linkage, cyl, p0, limits):
    n = 2 if valve == "smimo" else 1
    if valve == "smimo":

        def flows(o, p_a, p_b, ps):
            return smimo_flows(o[0], o[1], p_a, p_b, cyl, H, ps)
    else:

        def flows(o, p_a, p_b, ps):
            return four_way_flows(o[0], p_a, p_b, cyl, H, ps)

    def supply(t):
        return where(t >= DROP_TIME, (1.0 - DROP) * H.supply_pressure, H.supply_pressure)

    model = actuation.actuator_expressions(
        flows, n, supply, cyl, H, linkage, p0, spool=H.spool, opening_limits=limits
    )
    return model, flows


def test_codegen_shares_subexpressions():
    """A repeated subexpression is one assignment; the source reads back every constant."""
    from pydrake import symbolic as sym  # noqa: PLC0415

    x = sym.MakeVectorVariable(2, "x")
    shared = sym.sqrt(x[0] * x[0] + 0.1)
    source = codegen.kernel_source("t", [x], [shared * x[1], shared + 1.0 / 3.0])
    assert source.source.count("math.sqrt") == 1
    assert repr(1.0 / 3.0) in source.source
    kernel = codegen.load_kernel(source)
    out = np.zeros(2)
    kernel(np.array([2.0, 3.0]), out)
    root = math.sqrt(2.0 * 2.0 + 0.1)
    assert out[0] == root * 3.0
    assert out[1] == root + 1.0 / 3.0


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_actuator_kernel_is_the_float_model(geometry, valve):
    n = 2 if valve == "smimo" else 1
    linkage, cyl, k = geometry.tilt, H.tilt, 1
    p0 = (9e6, 4e6)
    model, flows = _model(valve, linkage, cyl, p0, (4.0,) * n)
    block = actuation.ActuatorBlock(model, k, "pair")
    context = block.CreateDefaultContext()
    integrator = block.GetSubsystemByName("state")
    icontext = integrator.GetMyMutableContextFromRoot(context)
    kernel = block.GetSubsystemByName("kernel")
    kcontext = kernel.GetMyMutableContextFromRoot(context)
    w = 2 * math.pi * H.spool.natural_frequency_hz
    stops = holds = 0
    for i in range(40):
        t = RNG.uniform(0.0, 1.0)
        u = RNG.uniform(-8.0, 8.0, n)
        # Piston positions past both end stops and inside the stroke.
        x_target = (-0.004, cyl.stroke + 0.004, *RNG.uniform(0.0, cyl.stroke, 38))[i]
        q = linkage.joint_angle(x_target)
        v = RNG.uniform(-0.3, 0.3)
        plant_state = [0.0, 0.0, 0.0, 0.0]
        plant_state[k], plant_state[2 + k] = q, v
        p = RNG.uniform(0.5e6, 20e6, 2)  # below return to above supply: the holds act
        spool = RNG.uniform(-6.0, 6.0, 2 * n)
        books = RNG.uniform(-1.0, 1.0, 10)
        state = np.concatenate([[RNG.uniform(0, 1)], spool, p / MPA - np.array(p0) / MPA, books])
        context.SetTime(t)
        block.GetInputPort("valve_command").FixValue(context, u)
        block.GetInputPort("plant_state").FixValue(context, plant_state)
        integrator.set_integral_value(icontext, state)

        ps = _supply(t)
        pa, pb = (min(max(r, H.return_pressure), H.supply_pressure) for r in p)
        opening = [min(max(s, -4.0), 4.0) for s in spool[0::2]]
        f = flows(opening, pa, pb, ps)
        x, J, _ = linkage.piston(q)
        xdot = J * v
        f_p = cyl.area_a * pa - cyl.area_b * pb
        f_f = friction.friction_force(xdot, cyl.friction)
        f_e = end_stop_force(x, xdot, cyl.stroke, H)
        stops += f_e != 0.0
        expected = {
            "pressures": [pa, pb],
            "supply_pressure": [ps],
            "pressure_force": [f_p],
            "flows": f,
            "valve_opening": opening,
            "piston_state": [x, xdot],
            "cylinder_force": [f_p - f_f + f_e],
            "generalized_force": [J * (f_p - f_f + f_e)],
            "friction_force": [f_f],
            "end_stop_force": [f_e],
            "energy": [state[1 + 2 * n + 2] * 1e3, state[1 + 2 * n + 3] * 1e-3],
            "end_stop_work": [state[-2] * 1e3],
            "friction_work": [state[-1] * 1e3],
        }
        for port, values in expected.items():
            got = block.GetOutputPort(port).Eval(context)
            np.testing.assert_allclose(got, values, rtol=1e-12, atol=1e-12, err_msg=port)

        d = kernel.GetOutputPort("evaluation").Eval(kcontext)[: len(model.state)]
        rates = chamber_rates(pa, pb, f[0], f[1], x, xdot, cyl, H.bulk_modulus)
        lo, hi = H.return_pressure, H.supply_pressure
        held = []
        for raw, rate in zip(p, rates):
            holds += raw <= lo or raw >= hi
            rate = max(rate, 0.0) if raw <= lo else min(rate, 0.0) if raw >= hi else rate
            held.append(rate / MPA)
        j = 1 + 2 * n
        assert d[0] == pytest.approx((f[2] - f[0] + f[3] - f[1]) * 1e3, rel=1e-12, abs=1e-15)
        for i_v in range(n):
            s, r = spool[2 * i_v], spool[2 * i_v + 1]
            assert d[1 + 2 * i_v] == pytest.approx(w * r, rel=1e-14)
            assert d[2 + 2 * i_v] == pytest.approx(
                w * (u[i_v] - s) - 2 * H.spool.damping * w * r, rel=1e-13, abs=1e-9
            )
        np.testing.assert_allclose(d[j : j + 2], held, rtol=1e-12, atol=1e-12)
        power = pa * max(f[2], 0.0) + pb * max(f[3], 0.0)  # eq. 33
        assert d[j + 2] == pytest.approx(power * 1e-3, rel=1e-12, abs=1e-15)
        lost = throttling_power(pa, pb, f, ps, H.return_pressure)
        np.testing.assert_allclose(d[j + 8 : j + 10], np.array(lost) * 1e-3, rtol=1e-12)
        assert d[j + 10] == pytest.approx(f_e * xdot * 1e-3, rel=1e-12, abs=1e-15)
        assert d[j + 11] == pytest.approx(f_f * xdot * 1e-3, rel=1e-12, abs=1e-15)
    assert stops >= 2 and holds >= 2


def _config(valve, mode, policy, adapting):
    c = run_config(valve, mode, 10.0)
    c.controller.split_policy = policy
    c.controller.adaptation.enabled = adapting
    return c


def _random_inputs(h, config):
    """A plant state near the path, pressures across the range, a supply below nominal."""
    t = RNG.uniform(0.0, 40.0)
    d = np.array(h.path._flat_piston(t)) * RNG.uniform(0.9, 1.1, 8)
    q = [cyl.joint_angle(x) for cyl, x in zip(h.geometry.cylinders, d[:2])]
    s = np.array([q[0] + RNG.normal(0, 0.01), q[1] + RNG.normal(0, 0.01), *RNG.normal(0, 0.2, 2)])
    p = RNG.uniform(1.0e6, 19e6, 4)
    ps = config.hydraulics.supply_pressure * RNG.choice([1.0, 0.75])
    return t, s, p, ps, d


CASES = [
    (valve, policy, adapting)
    for valve in ("smimo", "four_way")
    for policy in ("min_pressure", "eq32")
    for adapting in (False, True)
]


@pytest.mark.parametrize("valve,policy,adapting", CASES)
def test_compiled_sampled_step_is_the_python_controller(valve, policy, adapting):
    config = _config(valve, "realistic", policy, adapting)
    h = build_diagram(config)
    law = h.controller.law
    controller = SampledVdcController(law, config, 40.0)
    context = controller.CreateDefaultContext()
    params = compiled.law_params(law, controller.T, controller.filter)
    fast = compiled.CompiledLaw(params)
    z0 = context.get_discrete_state(0).value().copy()
    _, n_ref, n_log = fast.sizes
    started = n_log + 4 + 2 * n_ref
    saturated = 0
    for _ in range(25):
        t, s, p, ps, d = _random_inputs(h, config)
        z = z0.copy()
        z[: len(z) - 4] = RNG.normal(0.0, 1.0, len(z) - 4) * 1e3
        z[n_log : n_log + 2] = [
            cyl.piston(q)[0] + RNG.normal(0, 1e-4) for cyl, q in zip(h.geometry.cylinders, s)
        ]
        z[started] = 1.0
        z[-4:] = np.array(law.theta0) * RNG.uniform(0.5, 1.5, 4)
        context.SetTime(round(t / controller.T) * controller.T)
        context.SetDiscreteState(0, z)
        for port, value in (
            ("plant_state", s),
            ("lift_pressures", p[:2]),
            ("tilt_pressures", p[2:]),
            ("desired_piston", d),
            ("supply_pressure", [ps]),
        ):
            controller.GetInputPort(port).FixValue(context, value)
        expected = controller.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value()

        # The encoders, as the controller reads them, then the compiled step.
        r = config.sensors.encoder_resolution
        x = [round(cyl.piston(q)[0] / r) * r for cyl, q in zip(h.geometry.cylinders, s)]
        q = [cyl.joint_angle(xk) for cyl, xk in zip(h.geometry.cylinders, x)]
        noise = np.array(controller.noise[round(context.get_time() / controller.T)])
        new = np.empty_like(z)
        args = (z, np.array(x), np.array(q), p, noise, ps, d, new)
        fast.sampled_update(*args)
        np.testing.assert_allclose(new, expected, rtol=1e-12, atol=1e-9)
        python = np.empty_like(z)
        compiled.sampled_update(params, *args[:-1], python)  # the same source, uncompiled
        np.testing.assert_allclose(python, expected, rtol=1e-12, atol=1e-9)
        saturated += np.any(np.abs(new[: fast.sizes[0]]) == law.limit)
    assert saturated >= 1


@pytest.mark.parametrize("valve,policy,adapting", CASES)
def test_compiled_ideal_output_is_the_python_controller(valve, policy, adapting):
    config = _config(valve, "ideal", policy, adapting)
    h = build_diagram(config)
    law = h.controller.law
    controller = IdealVdcController(law)
    context = controller.CreateDefaultContext()
    fast = compiled.CompiledLaw(compiled.law_params(law))
    for _ in range(25):
        t, s, p, ps, d = _random_inputs(h, config)
        theta = np.array(law.theta0) * RNG.uniform(0.5, 1.5, 4)
        if adapting:
            context.SetContinuousState(theta)
        for port, value in (
            ("plant_state", s),
            ("lift_pressures", p[:2]),
            ("tilt_pressures", p[2:]),
            ("desired_piston", d),
            ("supply_pressure", [ps]),
        ):
            controller.GetInputPort(port).FixValue(context, value)
        expected = controller.GetOutputPort("control_log").Eval(context)
        rate = np.zeros(4)
        if adapting:
            fast.ideal_adaptation_rate(s, d, theta, rate)
            np.testing.assert_allclose(
                rate,
                controller.GetOutputPort("adaptation_rate").Eval(context),
                rtol=1e-12,
                atol=1e-12,
            )
        out = np.empty_like(expected)
        fast.ideal_output(s, p, ps, d, theta, rate, out)
        np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-9)


def test_law_constants_round_trip():
    """The constants' flat array rebuilds the same named tuples inside compiled code."""
    config = _config("smimo", "realistic", "eq32", True)
    law = build_diagram(config).controller.law
    params = compiled.law_params(law, 1e-3, 0.5)
    flat = compiled.jit.flatten(params)
    module = compiled.jit.compile_entry_points(params, ())
    rebuilt = module.unpack(flat)
    assert compiled.jit.flatten(rebuilt).tolist() == flat.tolist()
    assert dc.is_dataclass(law.splits[0]) and rebuilt.splits[0].eq32


def test_generated_kernel_block_in_a_diagram(geometry):
    """The block wires into a Diagram: its state lives in the C++ Integrator, starting at 0."""
    model, _ = _model("smimo", geometry.lift, H.lift, (6e6, 3e6), None)
    builder = DiagramBuilder()
    block = builder.AddSystem(actuation.ActuatorBlock(model, 0, "lift_chamber_pair"))
    command = builder.AddSystem(ConstantVectorSource([0.0, 0.0]))
    state = builder.AddSystem(ConstantVectorSource([geometry.lift.joint_angle(0.2), 0, 0, 0]))
    builder.Connect(command.get_output_port(), block.GetInputPort("valve_command"))
    builder.Connect(state.get_output_port(), block.GetInputPort("plant_state"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sub = block.GetMyContextFromRoot(context)
    np.testing.assert_array_equal(block.GetOutputPort("pressures").Eval(sub), [6e6, 3e6])
    assert context.get_continuous_state_vector().size() == len(model.state)
    assert not context.get_continuous_state_vector().CopyToVector().any()
