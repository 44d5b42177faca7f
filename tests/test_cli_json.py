"""The command line's results: strict JSON from every subcommand, one meaning per shared option,
the configuration file honoured unless a flag overrides it, the health verdict and its exit
code, and a whole run with nothing on stderr."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import all_finite, strict_json

from drake_crane.cli.main import COMMANDS, main
from drake_crane.config import load_config
from drake_crane.loop.metrics import health, saturated_fraction
from drake_crane.loop.run import simulate

ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}


def run_json(argv, capsys, expected=0):
    code = main([*argv, "--json"])
    captured = capsys.readouterr()
    assert code == expected, captured.err
    assert captured.out.count("\n") == 1  # one JSON document, one line
    report = strict_json(captured.out)
    assert all_finite(report)
    return report


@pytest.fixture()
def files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "realistic.yaml").write_text("mode: realistic\nvalve: four_way\n")
    (tmp_path / "payload.yaml").write_text("payload_kg: 100.0\ntrajectory: {t_f: 2.5}\n")
    (tmp_path / "spec.yaml").write_text(
        "set: {simulation.stop_time: 0.02, trajectory.t_f: 2.5}\n"
        "grid: {valve.lift.k_x: [0.005, -1.0]}\n"
    )
    return tmp_path


SHORT = ["--stop-time", "0.03"]
EVERY = {
    "simulate": ["simulate", *SHORT],
    "verify": ["verify", "--mode", "ideal", *SHORT],
    "verify --attribute": ["verify", "--attribute", "--mode", "realistic", *SHORT],
    "reproduce": ["reproduce", "--jobs", "1", *SHORT],
    "robustness": ["robustness", "--jobs", "1", "--only", "noise x2", *SHORT],
    "sweep": ["sweep", "spec.yaml", "--jobs", "1", "--out", "r.csv"],
    "diagram": ["diagram", "--out", "crane.dot"],
    "animate": ["animate", "--out", "run.html", *SHORT],
    "inspect": ["inspect", "--json"],
    "linearize": ["linearize", "--valve", "four_way"],
    "pareto": ["pareto", "--cases", "1", "--out", "pareto", *SHORT],
    "monte-carlo": ["monte-carlo", "--samples", "2", "--out", "mc", *SHORT],
}


def test_every_command_is_covered():
    assert {argv[0] for argv in EVERY.values()} == set(COMMANDS)


@pytest.mark.parametrize("name", EVERY)
def test_json_of_every_command_parses_strictly(name, files, capsys):
    report = run_json(EVERY[name], capsys)
    assert report


def test_robustness_json_has_null_not_nan_for_a_missing_gain(files, capsys):
    """Without the two payload scenarios the adaptation gain is undefined: null."""
    report = run_json(EVERY["robustness"], capsys)
    assert report["adaptation_gain"] is None
    assert [r["scenario"] for r in report["scenarios"]] == ["nominal", "noise x2"]
    assert all(r["healthy"] is True for r in report["scenarios"])


def test_verify_honours_the_mode_of_its_configuration_file(files, capsys):
    """The configuration's mode, as every command: the file's, else the default's."""
    report = run_json(["verify", "--config", "realistic.yaml", *SHORT], capsys, expected=1)
    assert (report["mode"], report["valve"]) == ("realistic", "four_way")
    assert not report["passed"]  # the realistic loop fails the exact balances by design
    report = run_json(["verify", "--config", "payload.yaml", *SHORT], capsys, expected=1)
    assert report["mode"] == "realistic" and report["t_f"] == 2.5
    report = run_json(["verify", "--config", "realistic.yaml", "--mode", "ideal", *SHORT], capsys)
    assert report["mode"] == "ideal" and report["valve"] == "four_way"


@pytest.mark.parametrize("command", ["simulate", "robustness"])
def test_file_values_hold_unless_a_flag_overrides_them(command, files, capsys):
    extra = ["--jobs", "1", "--only", "noise x2"] if command == "robustness" else []
    report = run_json([command, "--config", "payload.yaml", *SHORT, *extra], capsys)
    assert (report["t_f"], report["mode"], report["valve"]) == (2.5, "realistic", "smimo")
    report = run_json(
        [command, "--config", "payload.yaml", "--tf", "5", "--mode", "ideal", *SHORT, *extra],
        capsys,
    )
    assert (report["t_f"], report["mode"]) == (5.0, "ideal")


def test_reproduce_takes_the_file_payload_and_the_flag_over_it(files, capsys):
    argv = ["reproduce", "--jobs", "1", "--config", "payload.yaml", *SHORT]
    assert run_json(argv, capsys)["payload_kg"] == 100.0
    assert run_json([*argv, "--payload", "50"], capsys)["payload_kg"] == 50.0


def test_sweep_json_counts_statuses(files, capsys):
    report = run_json(EVERY["sweep"], capsys)
    assert report["cases"] == 2 and report["ran"] == 2
    assert report["statuses"] == {"config_error": 1, "ok": 1}
    assert report["unhealthy"] == 0


ABSURD = "controller: {lift: {lambda_: 1.0e+6}, tilt: {lambda_: 1.0e+6}}\n"


def test_an_unhealthy_run_says_so_and_exits_4(tmp_path, capsys):
    """Absurd gains: the run completes, but loses its path with its valves at the limit."""
    config = tmp_path / "absurd.yaml"
    config.write_text(ABSURD)
    argv = ["simulate", "--tf", "2.5", "--stop-time", "0.5", "--config", str(config)]
    verdict = run_json(argv, capsys, expected=4)["health"]
    assert not verdict["healthy"] and len(verdict["reasons"]) == 2
    assert verdict["max_tracking_error_mm"] > 100 and verdict["saturated_fraction"] > 0.9
    assert main(argv) == 4
    out = capsys.readouterr().out
    assert "health: UNHEALTHY: tracking error" in out and "valve commands saturated" in out
    # The thresholds are configurable: raised above this run, the same run is healthy.
    config.write_text(
        ABSURD + "health: {max_tracking_error_mm: 1000.0, max_saturated_fraction: 1.0}\n"
    )
    assert run_json(argv, capsys)["health"]["healthy"]


def test_saturated_fraction_counts_the_logged_commands_at_the_limit():
    """Independently: the held commands in the control log that sit at +-command_limit."""
    config = load_config(text=ABSURD)
    config.trajectory.t_f, config.simulation.stop_time = 2.5, 0.3
    results = simulate(config)
    n = results.logs["valve"].shape[0]
    commands = results.logs["control"][:n]
    at_limit = np.isclose(np.abs(commands), config.hydraulics.command_limit, rtol=0, atol=1e-12)
    from_log = at_limit.sum() / commands.size
    assert saturated_fraction(results) == pytest.approx(from_log, abs=2 / commands.shape[1])
    assert 0.9 < saturated_fraction(results) <= 1.0
    nominal = load_config()
    nominal.simulation.stop_time = 0.3
    verdict = health(simulate(nominal))
    assert verdict == {
        "healthy": True,
        "reasons": [],
        "max_tracking_error_mm": verdict["max_tracking_error_mm"],
        "saturated_fraction": 0.0,
    }
    assert 0 < verdict["max_tracking_error_mm"] < 1.0


@pytest.mark.parametrize("command", ["verify", "simulate"])
def test_a_whole_cli_run_prints_nothing_on_stderr(command):
    """No warning from Drake (the continuous plant's joint-limit notice) or anyone else."""
    ideal = ["--mode", "ideal"] if command == "verify" else []  # exit 0: the checks pass
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "drake_crane.cli",
            command,
            *ideal,
            "--tf",
            "2.5",
            "--stop-time",
            "0.05",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=ENV,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout
