"""The compiled kernels equal the float models at random states (to 1e-12).

* The generated code of the model's expressions (valves, chambers,
  kinematics, friction, end stops) against Drake's symbolic evaluator, bit
  for bit; ``test_compiled_models`` checks the compiled blocks against the
  float models, with faults, limits and holds engaged.
* The controllers' compiled steps (``control.compiled`` through numba)
  against the same functions run as Python, for both set-ups and both split
  policies, with adaptation, saturation and a measured supply pressure below
  the split's bound; the ideal output also against its derivation from
  ``vdc``'s public functions (the sampled step's physics:
  ``test_sampled_step``).
"""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake import symbolic as sym

from drake_crane.config import run_config
from drake_crane.control import compiled, vdc
from drake_crane.control.controllers.vdc import vdc_models
from drake_crane.loop.build import build_diagram
from drake_crane.model import codegen, friction, jit
from drake_crane.model.compiled_system import CompiledSystem
from drake_crane.model.cylinders import end_stop_force
from drake_crane.model.hydraulics import (
    chamber_rates,
    four_way_flows,
    smimo_flows,
    throttling_power,
)
from drake_crane.model.scalar import clamp

RNG = np.random.default_rng(11)


def test_codegen_shares_subexpressions():
    """A repeated subexpression is one assignment; every constant is read back exactly from
    the constants array."""
    x = sym.MakeVectorVariable(2, "x")
    shared = sym.sqrt(x[0] * x[0] + 0.1)
    source = codegen.kernel_source("t", [x], [shared * x[1], shared + 1.0 / 3.0])
    assert source.source.count("math.sqrt") == 1
    assert repr(1.0 / 3.0) not in source.source and 1.0 / 3.0 in source.constants
    kernel, constants = codegen.load_kernel(source)
    out = np.zeros(2)
    kernel(constants, np.array([2.0, 3.0]), out)
    root = math.sqrt(2.0 * 2.0 + 0.1)
    assert out[0] == root * 3.0
    assert out[1] == root + 1.0 / 3.0


def test_models_that_differ_in_their_numbers_share_one_kernel(config, geometry):
    """Another bulk modulus, bore or pin position changes the constants, not the source: a
    sweep compiles once. Each set of numbers still gives Drake's values bit for bit."""
    s = sym.MakeVectorVariable(4, "s")  # p_a, p_b, q, v
    sources, numbers = [], []
    for scale in (1.0, 1.0123):
        h = dc.replace(config.hydraulics, bulk_modulus=config.hydraulics.bulk_modulus * scale)
        cyl = dc.replace(h.tilt, bore_diameter=h.tilt.bore_diameter * scale)
        link = dc.replace(geometry.tilt, rod_length=geometry.tilt.rod_length * scale)
        x, J, _ = link.piston(sym.Expression(s[2]))
        outputs = [*chamber_rates(s[0], s[1], 1e-4, -1e-4, x, J * s[3], cyl, h.bulk_modulus)]
        source = codegen.kernel_source("t", [s], outputs)
        sources.append(source.source)
        numbers.append(source.constants)
        kernel = codegen.compile_kernel("t", [s], outputs)
        sv = np.array([10e6, 5e6, link.joint_angle(0.3), 0.1])
        out = np.zeros(len(outputs))
        kernel(sv, out)
        assert out.tolist() == [e.Evaluate(dict(zip(s, sv))) for e in outputs]
    assert sources[0] == sources[1] and numbers[0] != numbers[1]


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_generated_code_is_drakes_evaluator_bit_for_bit(config, geometry, valve):
    """The valve flows, chamber rates, friction, end stops and kinematics, as expressions:
    the generated code gives exactly what ``Expression.Evaluate`` gives, so the compiled
    blocks reproduce the ``SymbolicVectorSystem`` s they replace to the last bit."""
    u = sym.MakeVectorVariable(2, "u")
    s = sym.MakeVectorVariable(6, "s")  # p_a, p_b, ps, q, v, spare
    h = config.hydraulics
    cyl, link = h.tilt, geometry.tilt
    p_a, p_b, ps = (clamp(e, h.return_pressure, h.supply_pressure) for e in s[:3])
    if valve == "smimo":
        flows = smimo_flows(u[0], u[1], p_a, p_b, cyl, h, ps)
    else:
        flows = four_way_flows(u[0], p_a, p_b, cyl, h, ps)
    x, J, _ = link.piston(sym.Expression(s[3]))
    xdot = J * s[4]
    rates = chamber_rates(p_a, p_b, flows[0], flows[1], x, xdot, cyl, h.bulk_modulus)
    f_f = friction.friction_force(xdot, cyl.friction)
    outputs = [
        *flows,
        *rates,
        *throttling_power(p_a, p_b, flows, ps, h.return_pressure),
        f_f,
        end_stop_force(x, xdot, cyl.stroke, h),
        J * (cyl.area_a * p_a - cyl.area_b * p_b - f_f),
    ]
    kernel = codegen.compile_kernel("test", [u, s], outputs)
    out = np.zeros(len(outputs))
    for _ in range(200):
        uv = RNG.uniform(-10.0, 10.0, 2)
        q = link.joint_angle(RNG.uniform(-0.01, cyl.stroke + 0.01))
        sv = np.array([*RNG.uniform(0.5e6, 20e6, 3), q, RNG.uniform(-0.3, 0.3), 0.0])
        kernel(uv, sv, out)
        env = dict(zip([*u, *s], [*uv, *sv]))
        assert out.tolist() == [e.Evaluate(env) for e in outputs]


def _config(valve, mode, policy, adapting):
    c = run_config(valve, mode, 10.0)
    if policy is not None:
        c.valve.split_policy = policy
    c.controller.adaptation.enabled = adapting
    return c


def _random_inputs(h, config):
    """A plant state near the path, pressures across the range, a supply below nominal."""
    t = RNG.uniform(0.0, 40.0)
    d = np.array(h.path.flat_piston(t)) * RNG.uniform(0.9, 1.1, 8)
    q = [cyl.joint_angle(x) for cyl, x in zip(h.geometry.cylinders, d[:2])]
    s = np.array([q[0] + RNG.normal(0, 0.01), q[1] + RNG.normal(0, 0.01), *RNG.normal(0, 0.2, 2)])
    p = RNG.uniform(1.0e6, 19e6, 4)
    ps = config.hydraulics.supply_pressure * RNG.choice([1.0, 0.75])
    return s, p, ps, d


def _commands(law, x, xdot, xdot_r, f_cr, f_pr, p, refs, rates, ps):
    """The valve laws and the log row, from the set-up's ``CylinderLaw`` methods."""
    u, log = [], []
    for k, (cyl_law, cyl) in enumerate(zip(law.laws, law.model.lean.cylinders)):
        u += cyl_law.command(cyl, x[k], xdot[k], xdot_r[k], *p[k], refs[k], rates[k], ps)
        log += (xdot_r[k], f_cr[k], f_pr[k], *cyl_law.log_values(refs[k], rates[k]))
    lim = law.limit
    return [min(max(v, -lim), lim) for v in u], [v != min(max(v, -lim), lim) for v in u], log


def _ideal_reference(law, s, p, ps, d, theta, dtheta):
    """The ideal controller's output written with ``vdc``'s public functions."""
    model = law.model
    q, qd = tuple(s[:2]), tuple(s[2:])
    pressures = [tuple(p[:2]), tuple(p[2:])]
    xdot = [cyl.piston(qk)[1] * w for cyl, qk, w in zip(model.geometry.cylinders, q, qd)]
    qdd = vdc.forward_dynamics(model, q, qd, vdc.model_cylinder_forces(model, pressures, xdot))
    if not law.adapting:
        theta = dtheta = None

    def along(eps):
        r = vdc.required_along(model, eps, q, qd, qdd, d, theta, dtheta)
        refs = law.references(r.f_pr, r.xdot_r, ps)
        return (*(v for ref in refs for v in ref), *r.x, *r.xdot, *r.xdot_r, *r.chain.f_c, *r.f_pr)

    value, rate = vdc.complex_step(along)
    m = 2 * len(law.setup.reference_names)
    refs = [value[: m // 2], value[m // 2 : m]]
    rates = [rate[: m // 2], rate[m // 2 : m]]
    kin = [value[m + 2 * i : m + 2 * i + 2] for i in range(5)]
    us, _, log = _commands(law, *kin, pressures, refs, rates, ps)
    return np.array([*us, *log])


CASES = [
    (valve, policy, adapting)
    for valve, policies in (("smimo", ("min_pressure", "eq32")), ("four_way", (None,)))
    for policy in policies
    for adapting in (False, True)
]


def _loop(valve, mode, policy, adapting):
    """The configured loop, its law, and the law's per-step functions run as Python
    (through the laws' methods) beside its compiled ones."""
    config = _config(valve, mode, policy, adapting)
    h = build_diagram(config)
    law = h.controller.law
    params = compiled.law_params(law, law.period, law.filter)._replace(laws=tuple(law.laws))
    python = compiled.CompiledLaw(params)
    assert law.steps.compiled and not python.compiled
    return config, h, law, python


@pytest.mark.parametrize("valve,policy,adapting", CASES)
def test_compiled_sampled_step_is_the_python_step(valve, policy, adapting):
    """The compiled step gives the floats of the same functions run as Python, at random
    states (by name), readings and supplies, with saturation; what the step
    computes is checked against physics in ``test_sampled_step``."""
    config, h, law, python = _loop(valve, "realistic", policy, adapting)
    n = law.num_commands
    controller = h.controller
    saturated = 0
    for _ in range(25):
        s, p, ps, d = _random_inputs(h, config)
        z = RNG.normal(0.0, 1.0, len(controller.fields)) * 1e3
        named = controller.State(z)
        named.lift_x, named.tilt_x = (
            cyl.piston(q)[0] + RNG.normal(0, 1e-4) for cyl, q in zip(h.geometry.cylinders, s)
        )
        named.started = RNG.choice([0.0, 1.0])  # started, or the first sample
        at = law.state_layout.theta
        z[at : at + len(law.theta0)] = np.array(law.theta0) * RNG.uniform(0.5, 1.5, len(law.theta0))
        # the encoders' readings: the pistons at the joint angles, and the angles
        x_m = np.array([cyl.piston(q)[0] for cyl, q in zip(h.geometry.cylinders, s)])
        q_m, plan = np.array(s[:2]), law.available(ps)
        results = []
        for steps in (law.steps, python):
            new, u, raw = np.empty(len(z)), np.empty(n), np.empty(n)
            steps.sampled_update(z, x_m, q_m, p, ps, plan, d, new, u, raw)
            results.append([new, u, raw])
        for compiled_values, python_values in zip(*results):
            np.testing.assert_allclose(compiled_values, python_values, rtol=1e-13, atol=1e-12)
        saturated += np.any(np.abs(results[0][0][:n]) == law.limit)
    assert saturated >= 1


@pytest.mark.parametrize("valve,policy,adapting", CASES)
def test_compiled_ideal_output_is_the_float_model(valve, policy, adapting):
    config, h, law, python = _loop(valve, "ideal", policy, adapting)
    n, _, n_log = law.steps.sizes
    for _ in range(25):
        s, p, ps, d = _random_inputs(h, config)
        theta = np.array(law.theta0) * RNG.uniform(0.5, 1.5, len(law.theta0))
        model = vdc_models(config, h.station).controller_model
        adapted = {a.index: theta[4 * j : 4 * j + 4] for j, a in enumerate(law.adapting)}
        req = vdc.required(model, s[:2], s[2:], d[0:2], d[2:4], d[4:6], adapted=adapted)
        rates = vdc.adaptation_rate(req.chain, adapted, law.adapting)
        dtheta = np.array([v for a in law.adapting for v in rates[a.index]])
        expected = _ideal_reference(law, s, p, ps, d, adapted, rates)
        for steps in (law.steps, python):
            rate = np.empty(len(theta))
            steps.ideal_adaptation_rate(s, d, theta, rate)
            np.testing.assert_allclose(rate, dtheta, rtol=1e-12, atol=1e-12)
            out = np.empty(n_log)
            steps.ideal_output(s, p, ps, law.available(ps), d, theta, dtheta, out)
            np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-9)


def test_law_constants_round_trip():
    """The constants' flat array rebuilds the same named tuples inside compiled code."""
    law = build_diagram(_config("smimo", "realistic", "eq32", True)).controller.law
    params = compiled.law_params(law, law.period, law.filter)
    module = jit.compile_entry_points(params, ())
    rebuilt = module.unpack(jit.flatten(params))
    assert jit.flatten(rebuilt).tolist() == jit.flatten(params).tolist()
    assert rebuilt.laws[0].split.eq32 and type(rebuilt.laws[0]) is type(params.laws[0])


def _affine_block(outputs, affine):
    z = sym.MakeVectorVariable(3, "z")
    u = sym.MakeVectorVariable(1, "u")
    exprs = outputs(z)
    return CompiledSystem(
        "block",
        list(z),
        [("u", list(u))],
        [u[0] * z[1], -z[0], z[2] * z[2]],
        [("y", exprs), ("w", [z[2] * z[0]])],
        state_only=["y", "w"],
        affine_outputs=affine,
    )


def test_affine_outputs_are_the_kernels_values_in_cpp():
    """An affine state-only output from a C++ ``AffineSystem`` gives the kernel's floats, bit
    for bit; one that is not ``c + k x_i`` row by row is refused."""
    block = _affine_block(lambda z: [19975961.579901107 + 1e6 * z[0], -2.5 * z[2], 7.0], ["y"])
    assert block.GetSubsystemByName("y").num_input_ports() == 1  # the C++ map on the state
    context = block.CreateDefaultContext()
    block.GetInputPort("u").FixValue(context, [0.5])
    port, start, stop = block.output_rows("y")
    for x in RNG.uniform(-1e3, 1e3, (200, 3)):
        block.set_state(context, x)
        got = block.GetOutputPort("y").Eval(context)
        np.testing.assert_array_equal(got, block.GetOutputPort(port).Eval(context)[start:stop])
    for outputs, affine in [
        (lambda z: [z[0] * z[1]], ["y"]),  # not affine
        (lambda z: [2.0 * (1.0 + z[0])], ["y"]),  # affine, but evaluated in another order
        (lambda z: [z[0] + z[1]], ["y"]),  # two terms: the C++ sum's order is not Drake's
    ]:
        with pytest.raises(ValueError, match="output 'y'"):
            _affine_block(outputs, affine)
