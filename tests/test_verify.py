"""The power-flow checks: they pass on the ideal loop and fail when the model is broken."""

import contextlib
import dataclasses as dc
import io
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drake_crane.config import ConfigError, CraneConfig, load_config, validate
from drake_crane.loop.run import simulate
from drake_crane.verification.checks import (
    REALISTIC_NOTE,
    Attribution,
    Segment,
    Tolerances,
    cubic,
    format_attribution,
    format_report,
    quadrature_error,
    run_checks,
    segments,
    source_configs,
    trapezoid,
    verify,
)
from drake_crane.verification.power_flows import RecorderOptions

SHORT = 0.3  # s: the offset start's transient is over by then
README = Path(__file__).resolve().parents[1] / "README.md"


def _config(valve="smimo", mode="ideal", t_f=2.5, stop_time=SHORT):
    c = CraneConfig()
    c.valve, c.mode = valve, mode
    c.trajectory.t_f = t_f
    c.simulation.stop_time = stop_time
    return c


def _ratio(check):
    """A check's worst residual over its tolerance (at the same interval)."""
    return check.max_residual / check.tolerance


@pytest.fixture(scope="module", params=["smimo", "four_way"])
def ideal(request):
    return verify(_config(request.param))


def test_ideal_mode_passes_every_check(ideal):
    assert ideal.report.passed, format_report(ideal.report)
    names = [c.name for c in ideal.report.checks]
    assert names[:2] == ["pairwise", "joint_forces"] and "whole_system" in names
    assert {"subsystem:O1", "subsystem:O2", "subsystem:chain2", "subsystem:chain4"} <= set(names)
    assert {"lemma1:lift", "lemma1:tilt"} <= set(names)
    assert ideal.report.note is None
    # The text names what each subsystem is; the JSON keeps the bare names.
    assert "chain2 (lift cylinder)" in format_report(ideal.report)
    rows = {c["name"]: c for c in ideal.report.to_dict()["checks"]}
    assert rows["subsystem:chain2"]["worst_at"]["where"] == "chain2"


def test_power_flows_are_exercised(ideal):
    """The offset start makes the VPFs large enough for a wrong transform to show."""
    log = ideal.log
    for vcp in ("T2", "B3", "T3", "B4", "T4"):
        assert np.max(np.abs(log[f"{vcp}.p_driven"])) > 0.1  # W
    for vcp in ("BCC1", "B1", "G"):  # fixed base, free end (no pulse within 0.3 s)
        assert np.max(np.abs(log[f"{vcp}.p_driven"])) == 0.0
    # Pairwise and the joint forces at round-off, well inside their tolerance.
    assert ideal.report.check("pairwise").max_residual < 1e-14
    assert ideal.report.check("joint_forces").max_residual < 1e-14


def test_vpfs_cancel_in_the_whole_system_sum(ideal):
    """Eq. 31: the sum over all subsystems of (driven - driving) VPFs is round-off."""
    log = ideal.log
    net = sum(log[f"{v}.p_driven"] - log[f"{v}.p_driving"] for v in log.flows.vcps)
    size = max(np.max(np.abs(log[f"{v}.p_driven"])) for v in log.flows.vcps)
    assert np.max(np.abs(net)) < 1e-12 * size


def _fails(valve, check, config=None, **options):
    v = verify(config or _config(valve), RecorderOptions(**options))
    return v.report, v.report.check(check)


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_wrong_sign_in_one_transform_fails_pairwise(valve):
    report, check = _fails(valve, "pairwise", flip_transform="B3")
    assert not check.passed and check.worst_at["where"] == "B3"
    assert check.max_residual > 1e3 * check.tolerance
    assert report.check("joint_forces").passed  # the forces themselves are right


def test_wrong_K_A_fails_the_balances():
    report, check = _fails("smimo", "whole_system", K_A=1000.0)
    assert not check.passed
    assert not report.check("subsystem:O2").passed
    assert report.check("pairwise").passed  # the VPFs themselves are still right


@pytest.mark.parametrize("joint", ["lift_joint", "tilt_joint"])
def test_force_from_the_wrong_side_of_a_joint_fails_newton_euler(joint):
    """A joint's reaction taken on its parent: the child body's Newton-Euler equations no
    longer hold. (At the lift joint no balance could show it: the pivot is fixed, so that
    force does no work at any VCP.)"""
    report, check = _fails("four_way", "joint_forces", wrong_side_joint=joint)
    assert not check.passed and check.worst_at["where"] == joint
    assert check.max_residual > 1e3 * check.tolerance
    assert report.check("pairwise").passed


@pytest.mark.parametrize("joint", ["lift_joint", "tilt_joint"])
def test_uncorrected_reaction_fails_the_joint_forces_and_not_pairwise(joint):
    """The reaction as the plant reports it (a motor's moment, no cylinder push): both sides
    of every VCP are built from the same wrong force, so pairwise agreement cannot see it;
    the Newton-Euler row does."""
    report, check = _fails("smimo", "joint_forces", uncorrected_joint=joint)
    assert not check.passed and check.worst_at["where"] == joint
    assert report.check("pairwise").passed


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_valve_coefficient_mismatch_fails_lemma1(valve):
    c = _config(valve)
    c.controller.model_flow_scale = 1.2
    report = verify(c).report
    assert not report.check("lemma1:lift").passed
    assert not report.check("lemma1:tilt").passed
    assert report.check("pairwise").passed


# The 3-DOF crane: lift and tilt revolute, the telescope prismatic along the tilt boom (held at
# its run-out by the rectangle), every piston 1 mm off its path at the start.
CRANE3 = "hiab_xs031_3dof.urdf"
TELESCOPE_VCPS = ("B5", "T5", "B6", "T6")


def _config3(valve="smimo", stop_time=SHORT):
    c = _config(valve, stop_time=stop_time)
    c.crane.urdf = CRANE3
    return c


@pytest.fixture(scope="module", params=["smimo", "four_way"])
def ideal3(request):
    return verify(_config3(request.param))


def test_the_3dof_chain_passes_every_check_at_every_cutting_point(ideal3):
    report, log = ideal3.report, ideal3.log
    assert report.passed, format_report(report)
    assert log.flows.vcps == ("BCC1", *(f"{e}{i}" for i in range(1, 7) for e in "BT"), "G")
    names = [c.name for c in report.checks]
    chain = [f"subsystem:{n}" for n in ("O0", "chain1", "chain2", "O1", "chain3", "chain4")]
    chain += [f"subsystem:{n}" for n in ("O2", "chain5", "chain6", "O3")]
    assert names == ["pairwise", "joint_forces", *chain, "whole_system"] + [
        f"lemma1:{c}" for c in ("lift", "tilt", "extension")
    ]
    assert report.check("pairwise").max_residual < 1e-14
    assert report.check("joint_forces").max_residual < 1e-14
    for vcp in TELESCOPE_VCPS:  # the telescope's flows are exercised (watts)
        assert np.max(np.abs(log[f"{vcp}.p_driven"])) > 0.5, vcp
    assert np.max(log["chain6.v"]) > 0.0 and np.max(log["O3.v"]) > 0.0
    net = sum(log[f"{v}.p_driven"] - log[f"{v}.p_driving"] for v in log.flows.vcps)
    size = max(np.max(np.abs(log[f"{v}.p_driven"])) for v in log.flows.vcps)
    assert np.max(np.abs(net)) < 1e-12 * size
    # Every piston 1 mm off: no command reaches its limit in these 0.3 s (measured); from the
    # telescope on its path SMIMO's b valve (k_x = 3e-4) touched it at two log samples, 52 and
    # 65 ms after the excitation, every check passing: as many are allowed
    assert ideal3.results.command_saturations <= 2
    assert "T6 (extension cylinder -> extension boom)" in format_report(
        dc.replace(
            report,
            checks=[dc.replace(report.check("pairwise"), worst_at={"t": 0.0, "where": "T6"})],
        )
    )


@pytest.mark.parametrize(
    "options,check,where",
    [
        ({"flip_transform": "B5"}, "pairwise", "B5"),
        ({"flip_transform": "T6"}, "pairwise", "T6"),
        ({"wrong_side_joint": "extension_joint"}, "joint_forces", "extension_joint"),
        ({"uncorrected_joint": "extension_joint"}, "joint_forces", "extension_joint"),
    ],
)
def test_faults_at_the_telescope_fail_their_check(options, check, where):
    """A wrong transform at the telescope's joint or cylinder, and its joint's reaction taken
    from the wrong side or left with its cylinder's axial force: the matching check fails
    there by orders of magnitude; a force error leaves pairwise agreement intact."""
    report, c = _fails("smimo", check, _config3(), **options)
    assert not c.passed and c.worst_at["where"] == where, format_report(report)
    assert c.max_residual > 1e3 * c.tolerance
    if check == "joint_forces":
        assert report.check("pairwise").passed
    else:
        assert report.check("joint_forces").passed


def test_a_wrong_K_A_fails_the_3dof_balances():
    report, check = _fails("four_way", "whole_system", _config3("four_way"), K_A=1000.0)
    assert not check.passed, format_report(report)
    assert not report.check("subsystem:O3").passed
    assert report.check("pairwise").passed


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_a_valve_coefficient_mismatch_fails_the_3dof_chain(valve):
    """The controller's valve coefficients 20 % high: eq. 31 fails by two orders of magnitude,
    and Lemma 1 per interval. The faulty loop takes up to 44 integrator steps per 1 ms log
    interval at any accuracy (16-31 on average, the nominal loop 2-3), so Lemma 1's bound,
    one step's floor times the steps, needs the accuracy at 1e-4 to see it on the 4-way
    valve (SMIMO's fails at 1e-3 too)."""
    c = _config3(valve)
    c.controller.model_flow_scale = 1.2
    c.simulation.simulator.accuracy = 1e-4
    v = verify(c)
    report = v.report
    assert np.max(v.log.steps) > 20
    assert _ratio(report.check("whole_system")) > 100, format_report(report)
    assert not report.check("lemma1:lift").passed and not report.check("lemma1:tilt").passed
    assert report.check("pairwise").passed and report.check("joint_forces").passed


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_cli_verifies_the_3dof_crane(valve, tmp_path):
    """``drake-crane verify --crane hiab_xs031_3dof.urdf --valve V --mode ideal``, shortened:
    exit 0, every check of the chain's 16 passed, the telescope's named, the three plots."""
    args = ["--crane", CRANE3, "--valve", valve, "--mode", "ideal", "--stop-time", "0.3"]
    out = _cli(*args, "--json", "--out", str(tmp_path))
    assert out.returncode == 0, out.stdout + out.stderr
    assert len(list(tmp_path.glob("*.png"))) == 3
    report = json.loads(out.stdout)
    checks = {c["name"]: c for c in report["checks"]}
    assert len(checks) == 16 and all(c["passed"] for c in checks.values())
    assert {"subsystem:chain5", "subsystem:chain6", "subsystem:O3", "lemma1:extension"} <= set(
        checks
    )
    assert report["excitations"][0]["what"] == "pistons (1, 1, 1) mm ahead of the path"


@pytest.mark.slow
@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_the_3dof_chain_passes_over_its_whole_path(valve):
    """The rectangle at t_f = 2.5 s on the 3-DOF crane, full length (25 s each), from the
    offset start without the corner pulses: a knock on the tool point saturates the
    telescope's valve, where the proof's assumption fails and eq. 31 shows it (README)."""
    c = _config3(valve, stop_time=0.0)
    c.verification.pulse_force = [0.0, 0.0]
    start = time.perf_counter()
    v = verify(c)
    print(f"\n{format_report(v.report)}\nwall {time.perf_counter() - start:.0f} s")
    assert v.results.sim_time_s == pytest.approx(10.0)
    assert v.report.passed, format_report(v.report)


def _readme_block(section, language):
    """The first ``language`` code block of the README after ``section``."""
    text = README.read_text()
    block = text[text.index(section) :]
    return block.split(f"```{language}\n", 1)[1].split("```", 1)[0]


@pytest.fixture(scope="module")
def excited():
    """SMIMO at t_f = 2.5 s for 6 s, pulses at 2.5 and 5 s: nominal, and with the README's
    fault: the plant's valves pass 1 % less than commanded from 5 s on (to the controller, a
    valve-coefficient model 1 % high)."""
    worn = _config(stop_time=6.0)
    worn.faults = load_config(text=_readme_block("## Verification", "yaml")).faults
    assert (worn.faults.valve_flow_error, worn.faults.valve_flow_error_time) == (-0.01, 5.0)
    return {"nominal": verify(_config(stop_time=6.0)), "worn": verify(worn)}


def test_the_corners_are_excited_and_listed(excited):
    report = excited["nominal"].report
    kinds = [(e.t, e.kind) for e in report.excitations]
    assert kinds == [(0.0, "piston offset"), (2.5, "tool force pulse"), (5.0, "tool force pulse")]
    text = format_report(report)
    assert "excited at t = 5.000 s: tool force pulse, (0, -1000) N" in text
    # The pulse is the world's force at G: its VPF flows only while the pulse acts.
    log = excited["nominal"].log
    p_G, t = np.abs(log["G.p_driving"]), log.times
    pulsing = (t > 2.5) & (t < 2.7) | (t > 5.0) & (t < 5.2)
    assert np.max(p_G[pulsing]) > 1.0 and np.max(p_G[~pulsing]) == 0.0
    # The start offset alone is spent within 0.2 s; each pulse puts 80 to 100 times its
    # energy into the error dynamics: the run is tested throughout.
    v = sum(log.v(n) for n in ("O1", "O2", "chain2", "chain4"))
    start = np.max(v[t < 0.2])
    assert v[np.searchsorted(t, 0.2 - 1e-9)] < 1e-4 * start
    for t_k in (2.5, 5.0):
        assert np.max(v[(t > t_k) & (t < t_k + 0.5)]) > 80 * start


def test_measured_residuals_sit_well_inside_the_derived_tolerances(excited):
    report = excited["nominal"].report
    assert report.passed, format_report(report)
    for c in report.checks:
        assert c.max_residual <= 0.7 * c.tolerance, c


def test_a_valve_error_switched_on_at_5_s_fails(excited):
    """The same run with the valves 1 % off from 5 s: eq. 31 breaks by over an order of
    magnitude in the segment that starts there, and Lemma 1 breaks per interval; nothing
    before 5 s changes."""
    report = excited["worn"].report
    whole = report.check("whole_system")
    assert _ratio(whole) > 10 and whole.worst_at["t"] > 5.0
    lemma1 = [report.check(f"lemma1:{c}") for c in ("lift", "tilt")]
    assert any(not c.passed for c in lemma1) and all(c.worst_at["t"] > 5.0 for c in lemma1)
    before = [s for s in segments(report.excitations, 6.0) if s.end <= 5.0]
    tolerances = Tolerances.for_accuracy(CraneConfig().simulation.simulator.accuracy)
    assert all(c.passed for c in run_checks(excited["worn"].log, tolerances, cubic, 0, before))


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_a_1_percent_valve_model_error_fails(valve):
    """The controller's valve coefficients 1 % high over the whole run (3 s: the offset
    start and one pulse)."""
    c = _config(valve, stop_time=3.0)
    c.controller.model_flow_scale = 1.01
    report = verify(c).report
    assert _ratio(report.check("whole_system")) > 5, format_report(report)


def test_segments_start_at_each_excitation():
    class E:
        def __init__(self, t, duration):
            self.t, self.duration = t, duration

    parts = segments([E(0.0, 0.0), E(2.5, 0.2), E(5.0, 0.2)], 6.0)
    assert parts == [Segment(0.0, 2.5, 0.0), Segment(2.5, 5.0, 2.7), Segment(5.0, 6.0, 5.2)]
    assert segments([], 3.0) == [Segment(0.0, 3.0, 0.0)]
    assert segments([E(2.5, 0.2)], 6.0, since=3.0) == [Segment(3.0, 6.0, 3.0)]


def test_quadratures_integrate_polynomials():
    t = np.linspace(0.0, 1.0, 11)
    exact = np.diff(t**4) / 4
    np.testing.assert_allclose(cubic(t, t**3), np.diff(t**4) / 4, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(trapezoid(t, 2 * t), np.diff(t**2), rtol=1e-12)
    assert np.max(np.abs(trapezoid(t, t**3) - exact)) > 1e-5


def test_quadrature_error_estimates_are_the_rules_errors():
    """Where the derivative is constant the estimate is each rule's exact error: the
    trapezoid's ``h^3/12 g''`` on ``t^2``, the cubic's ``11/720 h^5 g''''`` on ``t^4``."""
    t = np.linspace(0.0, 1.0, 21)
    error = np.abs(trapezoid(t, t**2) - np.diff(t**3) / 3)
    np.testing.assert_allclose(quadrature_error(t, t**2, trapezoid), error, rtol=1e-9)
    error = np.abs(cubic(t, t**4) - np.diff(t**5) / 5)
    np.testing.assert_allclose(quadrature_error(t, t**4, cubic)[1:-1], error[1:-1], rtol=1e-6)


def test_tolerances_follow_the_integrator_accuracy():
    """Tighter accuracy, tighter tolerances: the same run at 1e-5 is held 100x closer."""
    loose = verify(_config(stop_time=0.1))
    c = _config(stop_time=0.1)
    c.simulation.simulator.accuracy = 1e-5
    tight = verify(c)
    for name in ("lemma1:lift", "lemma1:tilt", "whole_system"):
        a, b = loose.report.check(name), tight.report.check(name)
        assert b.tolerance < 0.05 * a.tolerance, (a, b)
        assert b.passed and b.max_residual < 0.05 * a.tolerance


def test_source_configs_switch_one_source_each():
    base = _config(mode="realistic")
    runs = source_configs(base)
    quiet = runs["sampling+hold, dp_r/dt by differences"]
    assert quiet.sensors.pressure_noise_std == 0.0 and quiet.sensors.encoder_resolution == 0.0
    assert runs["spool dynamics"].hydraulics.spool == base.hydraulics.spool
    assert runs["sensor noise + quantization"].sensors == base.sensors
    assert runs["command saturation"].hydraulics.command_limit == base.hydraulics.command_limit
    assert quiet.hydraulics.command_limit > base.hydraulics.command_limit
    assert runs["sampling at 10 kHz"].controller.sample_period == pytest.approx(1e-4)
    assert all(c.mode == "realistic" for c in runs.values())


def test_realistic_mode_says_why_it_fails():
    v = verify(_config(mode="realistic", stop_time=0.1))
    assert all(np.isfinite(c.max_residual) for c in v.report.checks)
    # Held required quantities computed at the sampled configuration: p differs by side.
    assert not v.report.passed and not v.report.check("pairwise").passed
    text = format_report(v.report)
    assert "FAILED" in text and REALISTIC_NOTE in text and "--attribute" in REALISTIC_NOTE
    assert v.report.to_dict()["note"] == REALISTIC_NOTE
    table = format_attribution([Attribution("quiet", "", v.report, 0, 0)])
    assert "quiet" in table and "pairwise" in table


@pytest.mark.parametrize(
    "field,value,message",
    [
        ("pulse_times", [2.5, 2.6], "verification.pulse_times[1] = 2.6: must be >= the previous"),
        ("pulse_times", [-1.0], "verification.pulse_times[0] = -1.0: must be >= 0 s"),
        ("piston_offset", [0.1, 0.0], "verification.piston_offset[0] = 0.1: must be at most"),
        ("pulse_force", [1.0], "verification.pulse_force = [1.0]: must be two numbers"),
    ],
)
def test_bad_excitations_are_config_errors(field, value, message):
    c = CraneConfig()
    setattr(c.verification, field, value)
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate(c)


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "drake_crane.cli.main", "verify", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cli_json_report_and_exit_codes(tmp_path):
    short = ["--tf", "2.5", "--stop-time", "0.2"]
    out = _cli("--valve", "four_way", "--mode", "ideal", *short, "--json", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert set(report) == {"valve", "mode", "t_f", "passed", "note", "excitations", "checks"}
    assert report["valve"] == "four_way" and report["mode"] == "ideal" and report["passed"]
    assert report["note"] is None and report["excitations"][0]["kind"] == "piston offset"
    for check in report["checks"]:
        assert set(check) == {"name", "max_residual", "tolerance", "worst_at", "passed"}
    assert len(list(tmp_path.glob("*.png"))) == 3
    bad = tmp_path / "bad.yaml"
    bad.write_text("mode: ideal\ncontroller:\n  model_flow_scale: 1.3\n")
    out = _cli("--valve", "smimo", *short, "--config", str(bad))
    assert out.returncode == 1, out.stderr
    assert "FAIL" in out.stdout
    out = _cli("--valve", "smimo", "--tf", "-1")
    assert out.returncode == 2 and "trajectory.t_f" in out.stderr
    bad.write_text("verification: {pulse_times: [3.0, 1.0]}\n")
    out = _cli("--config", str(bad), "--out", str(tmp_path / "never"))
    assert out.returncode == 2 and out.stdout == "" and not (tmp_path / "never").exists()
    assert out.stderr.strip().startswith("drake-crane: error: verification.pulse_times[1]")


def test_cli_verifies_the_configurations_mode_and_says_what_realistic_means():
    out = _cli("--tf", "2.5", "--stop-time", "0.05")  # default.yaml: realistic
    assert out.returncode == 1, out.stderr
    assert "smimo / realistic" in out.stdout and "--attribute" in out.stdout


def test_the_readme_python_snippet_prints_what_the_readme_says(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my.yaml").write_text("trajectory: {t_f: 2.5}\nsimulation: {stop_time: 0.2}\n")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_readme_block("From Python:", "python"), "README.md", "exec"), {})
    lines = out.getvalue().strip().splitlines()
    assert lines[-1] == "True"
    assert load_config("my.yaml").mode == "realistic"  # the snippet asks for ideal itself


@pytest.mark.slow
@pytest.mark.parametrize("valve", ["smimo", "four_way"])
@pytest.mark.parametrize("t_f", [2.5, 5.0, 10.0])
def test_ideal_matrix_passes(valve, t_f):
    """The paper's six runs, full length (4 t_f), ideal mode, excited at every corner:
    every check passes."""
    start = time.perf_counter()
    v = verify(_config(valve, t_f=t_f, stop_time=0.0))
    print(f"\n{format_report(v.report)}\nwall {time.perf_counter() - start:.0f} s")
    assert v.results.sim_time_s == pytest.approx(4 * t_f)
    assert [e.t for e in v.report.excitations] == pytest.approx([0.0, t_f, 2 * t_f, 3 * t_f])
    assert v.report.passed, format_report(v.report)


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_worn_valves_open_by_the_error_from_its_time_on(valve):
    """``faults.valve_flow_error``: each valve's opening is its command times ``1 + error``
    from ``valve_flow_error_time`` on (eqs. 7-9 are linear in it), the command before."""
    c = _config(valve, stop_time=0.1)
    c.faults.valve_flow_error, c.faults.valve_flow_error_time = -0.25, 0.05
    r = simulate(c)
    t, log = r.times, r.control_log()
    for name in ("lift", "tilt"):
        commands = [getattr(log, f) for f in log._fields if f.startswith(f"{name}_u")]
        opening = r.logs[f"{name}_valve"]
        for command, o in zip(commands, opening):
            np.testing.assert_allclose(o[t < 0.05], command[t < 0.05], rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(o[t >= 0.05], 0.75 * command[t >= 0.05], rtol=1e-12)
            assert np.max(np.abs(command)) > 0.01


@pytest.mark.slow
def test_the_readme_attribution():
    """``drake-crane verify --attribute --valve smimo --tf 2.5 --stop-time 3`` (the README's
    figures): the spool lag dominates Lemma 1, and sampling's share of the pairwise gap
    scales with the sample period."""
    out = _cli("--attribute", "--valve", "smimo", "--tf", "2.5", "--stop-time", "3", "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["source"]: {c["name"]: c for c in r["checks"]} for r in json.loads(out.stdout)}

    def ratio(source, check):
        c = rows[source][check]
        return c["max_residual"] / c["tolerance"]

    lemma1 = {s: max(ratio(s, f"lemma1:{c}") for c in ("lift", "tilt")) for s in rows}
    assert lemma1["spool dynamics"] > 10 and lemma1["none (ideal)"] < 1
    others = [
        v for s, v in lemma1.items() if s not in ("spool dynamics", "all (realistic default)")
    ]
    assert lemma1["spool dynamics"] > 5 * max(others)
    slow, fast = (
        ratio("sampling+hold, dp_r/dt by differences", "pairwise"),
        ratio("sampling at 10 kHz", "pairwise"),
    )
    assert 5 < slow / fast < 20
