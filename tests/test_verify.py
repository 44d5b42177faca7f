"""The power-flow checks: they pass on the ideal loop and fail when the model is broken."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from drake_crane.config import CraneConfig
from drake_crane.verification.checks import (
    Attribution,
    Tolerances,
    cubic,
    format_attribution,
    format_report,
    source_configs,
    trapezoid,
    verify,
)
from drake_crane.verification.power_flows import VCPS, RecorderOptions

SHORT = 0.3  # s: the offset start's transient is over by then


def _config(valve="smimo", mode="ideal", t_f=2.5, stop_time=SHORT):
    c = CraneConfig()
    c.valve, c.mode = valve, mode
    c.trajectory.t_f = t_f
    c.simulation.stop_time = stop_time
    return c


@pytest.fixture(scope="module", params=["smimo", "four_way"])
def ideal(request):
    return verify(_config(request.param))


def test_ideal_mode_passes_every_check(ideal):
    assert ideal.report.passed, format_report(ideal.report)
    names = [c.name for c in ideal.report.checks]
    assert names[0] == "pairwise" and "whole_system" in names
    assert {"subsystem:O1", "subsystem:O2", "subsystem:chain2", "subsystem:chain4"} <= set(names)
    assert {"lemma1:lift", "lemma1:tilt"} <= set(names)


def test_power_flows_are_exercised(ideal):
    """The offset start makes the VPFs large enough for a wrong transform to show."""
    log = ideal.log
    for vcp in ("T2", "B3", "T3", "B4", "T4"):
        assert np.max(np.abs(log[f"{vcp}.p_driven"])) > 0.1  # W
    for vcp in ("BCC1", "B1", "G"):  # fixed base, free end
        assert np.max(np.abs(log[f"{vcp}.p_driven"])) == 0.0
    # Pairwise at round-off, well inside its tolerance.
    assert ideal.report.check("pairwise").max_residual < 1e-14


def test_vpfs_cancel_in_the_whole_system_sum(ideal):
    """Eq. 31: the sum over all subsystems of (driven - driving) VPFs is round-off."""
    log = ideal.log
    net = sum(log[f"{v}.p_driven"] - log[f"{v}.p_driving"] for v in VCPS)
    size = max(np.max(np.abs(log[f"{v}.p_driven"])) for v in VCPS)
    assert np.max(np.abs(net)) < 1e-12 * size


def _fails(valve, check, config=None, **options):
    v = verify(config or _config(valve), RecorderOptions(**options))
    return v.report, v.report.check(check)


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_wrong_sign_in_one_transform_fails_pairwise(valve):
    report, check = _fails(valve, "pairwise", flip_transform="B3")
    assert not check.passed and check.worst_at["where"] == "B3"
    assert check.max_residual > 1e3 * check.tolerance


def test_wrong_K_A_fails_the_balances():
    report, check = _fails("smimo", "whole_system", K_A=1000.0)
    assert not check.passed
    assert not report.check("subsystem:O2").passed
    assert report.check("pairwise").passed  # the VPFs themselves are still right


def test_force_from_the_wrong_side_of_a_joint_fails_the_bodies():
    """The tilt joint's reaction taken on the parent: O1 and O2 no longer balance.

    (The lift joint's pin force can never show: its pivot is fixed, so that
    force does no work at any VCP.)
    """
    report, check = _fails("four_way", "subsystem:O2", wrong_side_joint="tilt_joint")
    assert not check.passed
    assert not report.check("subsystem:O1").passed
    assert report.check("pairwise").passed


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
def test_valve_coefficient_mismatch_fails_lemma1(valve):
    c = _config(valve)
    c.controller.model_flow_scale = 1.2
    report = verify(c).report
    assert not report.check("lemma1:lift").passed
    assert not report.check("lemma1:tilt").passed
    assert report.check("pairwise").passed


def test_quadratures_integrate_polynomials():
    t = np.linspace(0.0, 1.0, 11)
    exact = np.diff(t**4) / 4
    np.testing.assert_allclose(cubic(t, t**3), np.diff(t**4) / 4, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(trapezoid(t, 2 * t), np.diff(t**2), rtol=1e-12)
    assert np.max(np.abs(trapezoid(t, t**3) - exact)) > 1e-5


def test_tolerances_follow_the_integrator_accuracy():
    loose, tight = Tolerances.for_accuracy(1e-3), Tolerances.for_accuracy(1e-6)
    assert loose.pairwise == tight.pairwise == 1e-11
    assert loose.balance > tight.balance > 1e-3
    assert loose.whole_system > tight.whole_system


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


def test_realistic_mode_reports_finite_residuals():
    v = verify(_config(mode="realistic", stop_time=0.1))
    assert all(np.isfinite(c.max_residual) for c in v.report.checks)
    # Held required quantities computed at the sampled configuration: p differs by side.
    assert not v.report.check("pairwise").passed
    table = format_attribution([Attribution("quiet", "", v.report, 0, 0)])
    assert "quiet" in table and "pairwise" in table


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "drake_crane.cli.main", "verify", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cli_json_report_and_exit_codes(tmp_path):
    out = _cli(
        "--valve", "four_way", "--tf", "2.5", "--stop-time", "0.2", "--json", "--out", str(tmp_path)
    )
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert set(report) == {"valve", "mode", "t_f", "passed", "checks"}
    assert report["valve"] == "four_way" and report["mode"] == "ideal" and report["passed"]
    for check in report["checks"]:
        assert set(check) == {"name", "max_residual", "tolerance", "worst_at", "passed"}
    assert len(list(tmp_path.glob("*.png"))) == 3
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  model_flow_scale: 1.3\n")
    out = _cli("--valve", "smimo", "--tf", "2.5", "--stop-time", "0.2", "--config", str(bad))
    assert out.returncode == 1, out.stderr
    assert "FAIL" in out.stdout
    out = _cli("--valve", "smimo", "--tf", "-1")
    assert out.returncode == 2 and "trajectory.t_f" in out.stderr


@pytest.mark.slow
@pytest.mark.parametrize("valve", ["smimo", "four_way"])
@pytest.mark.parametrize("t_f", [2.5, 5.0, 10.0])
def test_ideal_matrix_passes(valve, t_f):
    """The paper's six runs, full length (4 t_f), ideal mode: every check passes."""
    start = time.perf_counter()
    v = verify(_config(valve, t_f=t_f, stop_time=0.0))
    print(f"\n{format_report(v.report)}\nwall {time.perf_counter() - start:.0f} s")
    assert v.results.sim_time_s == pytest.approx(4 * t_f)
    assert v.report.passed, format_report(v.report)
