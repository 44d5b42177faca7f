"""Each link's inertial adaptation (``controller.adaptation.links``): the one law over the
adapting links as Python, compiled and complex step, its projection, what it does to a
wrong model, its checks and its configuration's errors."""

import dataclasses as dc
import json
from pathlib import Path

import numpy as np
import pytest

from drake_crane.cli.main import main
from drake_crane.config import ConfigError, CraneConfig, load_config
from drake_crane.control import compiled, vdc
from drake_crane.control.controller import THETA_FIELDS
from drake_crane.control.controllers.vdc import AdaptationConfig, LinkAdaptation, vdc_models
from drake_crane.loop.build import build_diagram
from drake_crane.loop.metrics import summary
from drake_crane.loop.run import simulate
from drake_crane.verification.checks import format_report, verify

RNG = np.random.default_rng(20261220)
CRANE_3DOF = "hiab_xs031_3dof.urdf"
# The telescope's box: from none of its own 6.7 kg (its centre of mass on its axis, c_z = 0)
# up to beyond the rated 475 kg at the tool point, as the tip's default box.
EXTENSION = LinkAdaptation("extension", [], [2.0, 1.0, -50.0, 1.0], [700.0, 1400.0, 50.0, 3000.0])
CASES = [
    ("hiab_xs031.urdf", []),  # the tip link with the adaptation's own fields, as before
    ("hiab_xs031.urdf", ["lift_boom"]),
    ("hiab_xs031.urdf", ["lift_boom", "tilt_boom"]),
    (CRANE_3DOF, ["extension"]),
    (CRANE_3DOF, ["lift_boom", "extension"]),
    (CRANE_3DOF, ["lift_boom", "tilt_boom", "extension"]),
]


def _entry(name):
    return EXTENSION if name == "extension" else LinkAdaptation(name)


def _config(urdf, links, mode="ideal", **controller):
    c = CraneConfig()
    c.crane.urdf, c.mode = urdf, mode
    c.controller.adaptation.enabled = True
    c.controller.adaptation.links = [_entry(n) for n in links]
    for field, value in controller.items():
        setattr(c.controller, field, value)
    return c


def _law(urdf, links, mode):
    h = build_diagram(_config(urdf, links, mode))
    law = h.controller.law
    params = compiled.law_params(law, law.period, law.filter)._replace(laws=tuple(law.laws))
    python = compiled.CompiledLaw(params)
    assert law.steps.compiled and not python.compiled
    return h, law, python


def _random_state(h, law):
    """A plant state near the path, the desired motion there, and every adapting link's
    parameters inside its box."""
    n = len(law.names)
    d = np.array(h.path.flat_piston(RNG.uniform(0.0, 10.0)))
    q = [cyl.joint_angle(x) for cyl, x in zip(h.geometry.cylinders, d[:n])]
    s = np.array([*(qk + RNG.normal(0, 0.01) for qk in q), *RNG.normal(0, 0.1, n)])
    theta = np.concatenate(
        [RNG.uniform(np.array(a.theta_min), np.array(a.theta_max)) for a in law.adapting]
    )
    return s, d, theta


def _by_link(law, theta):
    return {a.index: tuple(theta[4 * j : 4 * j + 4]) for j, a in enumerate(law.adapting)}


@pytest.mark.parametrize("urdf,links", CASES)
def test_the_law_is_one_in_python_compiled_and_through_vdc(urdf, links):
    """The ideal controller's adaptation rates, compiled and as Python, equal ``vdc``'s
    ``adaptation_rate`` on ``vdc.required``'s chain, at random states and parameters, for
    1, 2 and 3 adapting links; the parameters live where ``theta_fields`` names them."""
    h, law, python = _law(urdf, links, "ideal")
    names = [a.name for a in law.adapting]
    assert names == (links or [h.geometry.joints[-1].child])
    model = law.model
    n = len(law.names)
    for _ in range(10):
        s, d, theta = _random_state(h, law)
        adapted = _by_link(law, theta)
        req = vdc.required(
            model, s[:n], s[n:], d[:n], d[n : 2 * n], d[2 * n : 3 * n], adapted=adapted
        )
        rates = vdc.adaptation_rate(req.chain, adapted, law.adapting)
        expected = np.array([v for a in law.adapting for v in rates[a.index]])
        # inside the box every parameter moves but the lift boom's mass: its origin is the
        # fixed lift pivot, so its twist has no linear part and its mass gets no power
        fixed = [a.index == 0 and i == 0 for a in law.adapting for i in range(4)]
        assert np.all((expected == 0.0) == fixed)
        for steps in (law.steps, python):
            out = np.empty(len(theta))
            steps.ideal_adaptation_rate(s, d[: 3 * n], theta, out)
            np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("urdf,links", CASES)
def test_the_rates_are_the_power_of_each_links_parameter_error(urdf, links):
    """Inside the box ``dtheta/dt = rho s`` with ``s = Y^T (V_r - V)``: for any change
    ``delta`` of one link's parameters, ``(dtheta/rho) . delta`` is the power
    ``(V_r - V) . (F*(theta + delta) - F*(theta))`` of that link's required net force,
    which the chain gives (``Y theta`` is linear in ``theta``); the other links' forces do
    not change."""
    h, law, _ = _law(urdf, links, "ideal")
    model, n = law.model, len(law.names)
    s, d, theta = _random_state(h, law)
    adapted = _by_link(law, theta)
    args = (model, s[:n], s[n:], d[:n], d[n : 2 * n], d[2 * n : 3 * n])
    base = vdc.required(*args, adapted=adapted).chain
    rates = vdc.adaptation_rate(base, adapted, law.adapting)
    for a in law.adapting:
        delta = RNG.normal(0.0, 1.0, 4)
        moved = {**adapted, a.index: tuple(np.add(adapted[a.index], delta))}
        chain = vdc.required(*args, adapted=moved).chain
        k = a.index
        power = np.dot(
            np.subtract(base.V_r[k], base.V[k]), np.subtract(chain.F_star[k], base.F_star[k])
        )
        assert np.dot(np.divide(rates[k], a.rho), delta) == pytest.approx(
            power, rel=1e-9, abs=1e-12
        )
        for other in range(n):
            if other != k:
                np.testing.assert_array_equal(chain.F_star[other], base.F_star[other])


@pytest.mark.parametrize("urdf,links", CASES[1:3] + CASES[5:])
def test_the_sampled_step_compiled_is_the_python_step(urdf, links):
    """One sampled step from random states moves every adapting link's parameters alike,
    compiled and as Python, by ``T`` times the rates the ideal law gives there (the first
    sample estimates the booms at rest)."""
    h, law, python = _law(urdf, links, "realistic")
    controller, n = h.controller, len(law.names)
    at = law.state_layout.theta
    fields = controller.fields[at:]
    assert fields == tuple(f"{a}_{f}" for a in law.adapting_names for f in THETA_FIELDS)
    for _ in range(5):
        s, d, theta = _random_state(h, law)
        z = np.zeros(len(controller.fields))
        z[at:] = theta
        x_m = np.array([cyl.piston(q)[0] for cyl, q in zip(h.geometry.cylinders, s[:n])])
        ps = law.model.supply_pressure
        p = RNG.uniform(2e6, 15e6, 2 * n)
        results = []
        for steps in (law.steps, python):
            new, u, raw = np.empty(len(z)), np.empty(law.num_commands), np.empty(law.num_commands)
            steps.sampled_update(z, x_m, s[:n], p, ps, law.available(ps), d, new, u, raw)
            results.append(new)
        np.testing.assert_allclose(results[0], results[1], rtol=1e-13, atol=1e-12)
        rate = np.empty(len(theta))
        law.steps.ideal_adaptation_rate(np.array([*s[:n], *[0.0] * n]), d, theta, rate)
        np.testing.assert_allclose(results[0][at:], theta + law.period * rate, rtol=1e-12)
        assert np.sum(results[0][at:] != theta) >= len(theta) - 1  # all but the lift's mass


def test_the_projection_holds_each_link_at_its_bounds():
    """On ``theta_min`` no rate is negative, on ``theta_max`` none is positive, link by link,
    at random states; inside, the same states move the parameters both ways."""
    h, law, _ = _law(CRANE_3DOF, ["lift_boom", "tilt_boom", "extension"], "ideal")
    signs = set()
    for _ in range(20):
        s, d, theta = _random_state(h, law)
        for bound, sign in (("theta_min", 1.0), ("theta_max", -1.0)):
            at = np.concatenate([getattr(a, bound) for a in law.adapting])
            out = np.empty(len(at))
            law.steps.ideal_adaptation_rate(s, d, at, out)
            assert np.all(sign * out >= 0.0)
        out = np.empty(len(theta))
        law.steps.ideal_adaptation_rate(s, d, theta, out)
        signs |= set(np.sign(out))
    assert {-1.0, 1.0} <= signs


def _run(config):
    h = build_diagram(config)
    results = simulate(config, h)
    return h, results, {c["name"]: c["indicator_s"] for c in summary(results)["cylinders"]}


def _adaptive_run(links, mass_scale, stop_time=5.0):
    c = _config("hiab_xs031.urdf", links, "realistic", model_mass_scale=mass_scale)
    c.controller.adaptation.enabled = bool(links)
    c.trajectory.t_f, c.simulation.stop_time = 2.5, stop_time
    return _run(c)


def test_adapting_the_lift_boom_reduces_its_mass_error():
    """The controller's masses at half the plant's: the lift's tracking indicator, on the
    first 5 s of the 2.5 s rectangle (realistic loop), doubles; adapting the lift boom
    brings it below the exact model's. Measured: 0.00305 s exact, 0.00667 s at half the
    masses, 0.00129 s with the lift boom adapting."""
    exact = _adaptive_run([], 1.0)[2]["lift"]
    wrong = _adaptive_run([], 0.5)[2]["lift"]
    adapted = _adaptive_run(["lift_boom"], 0.5)[2]["lift"]
    assert wrong > 2.0 * exact
    assert adapted < 0.25 * wrong
    assert adapted < exact


def test_the_sampled_projection_never_moves_a_parameter_out_of_its_box():
    """Both booms adapting at the tip's gains drift in the sampled loop to the box's
    ``I_o`` bound within 5 s (measured: both at 3000 kg m^2 by 4 s). The projection acts on
    the parameters of the sample before: an Euler step may cross a bound, once, and from on
    or beyond it no sample moves a parameter further out."""
    h, results, _ = _adaptive_run(["lift_boom", "tilt_boom"], 1.0)
    law = h.controller.law
    at = law.state_layout.theta
    theta = results.logs["controller_state"][at : at + len(law.theta0)]
    low = np.concatenate([a.theta_min for a in law.adapting])[:, None]
    high = np.concatenate([a.theta_max for a in law.adapting])[:, None]
    step = np.diff(theta, axis=1)
    assert np.all(step[theta[:, :-1] >= high] <= 0.0)
    assert np.all(step[theta[:, :-1] <= low] >= 0.0)
    over = np.maximum(theta - high, low - theta)
    assert np.any(over >= 0.0)  # the drift did reach a bound
    assert np.max(over) <= np.max(np.abs(step))  # by one step at most


def _verify(links, monkeypatch=None, flipped=None):
    c = _config("hiab_xs031.urdf", links, "ideal", model_mass_scale=0.8)
    c.trajectory.t_f, c.simulation.stop_time = 2.5, 0.3
    if flipped is not None:  # the law's sign of one link's rates reversed, not its checks'
        own = AdaptationConfig.adapting

        def adapting(self, names, bodies):
            return tuple(
                a._replace(rho=tuple(-r for r in a.rho)) if a.name == flipped else a
                for a in own(self, names, bodies)
            )

        monkeypatch.setattr(AdaptationConfig, "adapting", adapting)
    return verify(c).report


def test_verify_passes_with_both_booms_adapting(capsys):
    """The docs' command, both booms adapting (each boom's accompanying function with its own
    parameter-error term): ``drake-crane verify --mode ideal --config
    docs/adaptation/two_links.yaml`` passes every check (shortened to 0.3 s)."""
    path = Path(__file__).resolve().parents[1] / "docs/adaptation/two_links.yaml"
    code = main(["verify", "--mode", "ideal", "--config", str(path), "--stop-time", "0.3"])
    out = capsys.readouterr().out
    assert code == 0 and "smimo / ideal / t_f = 5 s: PASSED" in out, out


@pytest.mark.parametrize("flipped", [None, "lift_boom", "tilt_boom"])
def test_a_wrong_sign_in_one_links_law_fails_its_body(monkeypatch, flipped):
    """The controller's masses at 80 % of the plant's, both booms adapting: each boom's
    balance holds (its parameter error's power is its accompanying term's rate); with one
    link's parameters moved against its law (``-rho``), that body's balance fails and the
    other's holds. (The cylinders' checks fail on a wrong model with or without it.)"""
    report = _verify(["lift_boom", "tilt_boom"], monkeypatch, flipped)
    bodies = {"lift_boom": "O1", "tilt_boom": "O2"}
    for link, body in bodies.items():
        assert report.check(f"subsystem:{body}").passed == (link != flipped), format_report(report)
    assert report.check("pairwise").passed


BAD = [
    (
        "links: [{link: jib}]",
        "controller.adaptation.links[0].link = 'jib': must be a link of this crane "
        "(lift_boom, tilt_boom)",
    ),
    (
        "links: [{link: lift_boom}, {link: lift_boom}]",
        "controller.adaptation.links[1].link = 'lift_boom': must be named once in links",
    ),
    (
        "links: [{link: lift_boom, rho: [1.0, 2.0, 3.0]}]",
        "controller.adaptation.links[0].rho = [1.0, 2.0, 3.0]: must be four adaptation gains > 0",
    ),
    (
        "links: [{link: tilt_boom, theta_max: [700.0, 1400.0, 550.0]}]",
        "controller.adaptation.links[0].theta_max = [700.0, 1400.0, 550.0]: must be four numbers",
    ),
    (
        "links: [{link: lift_boom, theta_min: [30.0, 15.0, 600.0, 20.0]}]",
        "controller.adaptation.links[0].theta_min[2] = 600.0: must be < "
        "controller.adaptation.links[0].theta_max[2] = 550.0",
    ),
    (
        "links: [{link: lift_boom, theta_max: [100.0, 1400.0, 550.0, 3000.0]}]",
        "controller.adaptation.links[0].theta_max[0] = 100.0: must be >= the controller's "
        "nominal m [kg] of lift_boom = 107.822",
    ),
    ("links: [{name: lift_boom}]", "controller.adaptation.links[0].name: unknown key"),
]


@pytest.mark.parametrize("yaml,message", BAD)
def test_bad_adaptation_settings_are_one_line_errors(tmp_path, capsys, yaml, message):
    """Exit 2, one line naming the field, nothing on stdout, nothing written."""
    path = tmp_path / "bad.yaml"
    path.write_text(f"controller:\n  adaptation:\n    enabled: true\n    {yaml}\n")
    before = sorted(tmp_path.iterdir())
    code = main(
        ["simulate", "--config", str(path), "--stop-time", "0.01", "--out", str(tmp_path / "o")]
    )
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"drake-crane: error: {message}")
    assert sorted(tmp_path.iterdir()) == before


def test_the_3dof_tip_needs_its_own_box():
    """The tip-only default box (the 2-DOF tilt boom's) does not hold the telescope's own
    6.7 kg: the 3-DOF crane's tip adaptation is refused until its box does."""
    c = _config(CRANE_3DOF, [])
    with pytest.raises(ConfigError, match=r"theta_min\[0\] = 30.0: must be <= the controller's"):
        build_diagram(c)
    c.controller.adaptation.links = [EXTENSION]
    assert build_diagram(c).controller.law.adapting[0].index == 2


def test_the_old_fields_mean_what_they_did():
    """``enabled: true`` alone adapts the tip link with ``rho``, ``theta_min`` and
    ``theta_max``; a link listed with empty fields takes those."""
    c = load_config(text="controller: {adaptation: {enabled: true}}\n")
    a = c.controller.adaptation
    assert a.entries(("lift_boom", "tilt_boom")) == (
        ("controller.adaptation", 1, a.rho, a.theta_min, a.theta_max),
    )
    listed = dc.replace(a, links=[LinkAdaptation("tilt_boom")])
    assert listed.entries(("lift_boom", "tilt_boom"))[0][1:] == (1, a.rho, a.theta_min, a.theta_max)


TELESCOPE = Path(__file__).resolve().parents[1] / "docs/adaptation/telescope.yaml"


@pytest.mark.parametrize("payload", [0.0, 475.0])
def test_the_telescopes_box_holds_the_empty_rod_and_the_rated_load(payload):
    """docs/adaptation/telescope.yaml: the extension's box holds Drake's own composite of the
    6.7 kg rod, empty and with the rated 475 kg at the tool point, inside every bound."""
    c = load_config(TELESCOPE)
    c.payload_kg = payload
    c.controller.adaptation.enabled = True
    h = build_diagram(c)
    (link,) = c.controller.adaptation.links
    theta = vdc_models(c, h.station).plant_model.lean.thetas[2]
    assert all(lo < t < hi for lo, t, hi in zip(link.theta_min, theta, link.theta_max)), theta


@pytest.mark.slow
def test_the_telescope_adapting_cuts_the_unknown_payloads_indicator(capsys):
    """The README's 3-DOF robustness pair: an unknown 475 kg on the telescope, with and without
    its adaptation (measured: the worst indicator from 151 to 18 ms, 88.1 %; final error from
    11.9 to 0.002 mm)."""
    argv = ["robustness", "--config", str(TELESCOPE), "--tf", "2.5", "--jobs", "2", "--json"]
    code = main([*argv, "--only", "payload 475 kg", "payload 475 kg, adaptive"])
    report = json.loads(capsys.readouterr().out)
    rows = {r["scenario"]: r for r in report["scenarios"]}
    plain, adaptive = rows["payload 475 kg"], rows["payload 475 kg, adaptive"]
    assert code in (0, 1)  # 1: the adaptive row is past the 2-DOF crane's expected 8x
    assert report["adaptation_gain"] > 0.85

    def final(row):
        return max(v for k, v in row.items() if k.endswith("_final_abs_error_m"))

    assert final(adaptive) < 1e-4 < 1e-3 < final(plain)
