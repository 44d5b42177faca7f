"""The Monte Carlo study: its spec, the rank correlation, a tiny real run, bad input, resuming."""

import concurrent.futures as cf
import json

import numpy as np
import pytest

from drake_crane.cli import cluster_study
from drake_crane.cli.main import main
from drake_crane.config import load_config
from drake_crane.studies.case import configure
from drake_crane.studies.monte_carlo import (
    TABLE,
    load_study,
    run_monte_carlo,
    spearman,
)
from drake_crane.studies.pareto import objectives
from drake_crane.studies.sweep import read_results

SMALL = (
    "set: {trajectory.t_f: 2.5, simulation.stop_time: 0.3, controller.model_bulk_modulus: 8.0e+8}\n"
    "monte_carlo:\n  samples: 4\n  seed: 2\n  fields:\n"
    "    hydraulics.bulk_modulus: {uniform: [6.0e+8, 1.0e+9]}\n"
    "    payload_kg: {uniform: [0.0, 100.0]}\n"
)


def test_spearman_against_hand_computed_values():
    # d = (0, -1, 1, 0): 1 - 6 * 2 / (4 * 15)
    assert spearman([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(0.8)
    # ties take their mean rank (1.5, 1.5, 3): 1.5 / sqrt(1.5 * 2)
    assert spearman([1, 1, 2], [1, 2, 3]) == pytest.approx(1.5 / np.sqrt(3.0))
    assert spearman([3, 2, 1], [1, 5, 9]) == pytest.approx(-1.0)
    assert spearman([1, 1, 1], [1, 2, 3]) is None and spearman([1, 2], [1, 2]) is None


def test_default_spec_draws_the_plant_and_keeps_the_controller_nominal():
    spec, distributions = load_study()
    assert len(spec.cases) == 1000
    prefixes = {f.split(".")[0] for f in spec.fields}
    assert prefixes == {"hydraulics", "faults", "payload_kg"}, prefixes
    for word in ("bulk_modulus", "friction", "dead_volume", "valve_flow_error", "payload_kg"):
        assert any(word in f for f in spec.fields), word
    assert set(distributions) == set(spec.fields)
    default = load_config()
    nominal = configure(spec.base_text, spec.fixed)
    # the controller believes the default plant, whatever is drawn
    assert nominal.controller.model_bulk_modulus == default.hydraulics.bulk_modulus
    assert nominal.controller.model_payload_kg == 0.0
    assert nominal.controller.model_friction_lift == default.hydraulics.lift.friction
    for case in spec.cases[:20]:  # every draw inside its stated range
        for field, dist in distributions.items():
            lo, hi = dist["uniform"]
            assert lo <= case[field] <= hi


@pytest.mark.parametrize(
    "argv, text, words",
    [
        (["--samples", "0"], SMALL, "--samples: '0': must be an integer >= 1"),
        ([], SMALL.replace("samples: 4", "samples: -3"), "monte_carlo.samples = -3: must be an"),
        ([], SMALL.replace("payload_kg:", "hydraulics.nonsense:"), "hydraulics.nonsense: not a"),
        ([], SMALL.replace("[0.0, 100.0]", "[100.0, 0.0]"), "payload_kg.uniform = [100.0, 0.0]"),
        ([], "set: {trajectory.t_f: 2.5}\n", "must be a sweep spec with a monte_carlo section"),
        (["--stop-time", "-1"], SMALL, "simulation.stop_time"),
    ],
)
def test_bad_input_is_one_line_before_any_run(argv, text, words, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster_study, "dask_executor", None)  # never reached
    (tmp_path / "s.yaml").write_text(text)
    out = tmp_path / "out"
    code = main(["monte-carlo", "--spec", str(tmp_path / "s.yaml"), *argv, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    assert captured.err.startswith("drake-crane: error: ") and captured.err.count("\n") == 1
    assert words in captured.err, captured.err
    assert not out.exists()


def test_unwritable_out_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster_study, "dask_executor", None)
    (tmp_path / "file").write_text("")
    assert main(["monte-carlo", "--samples", "1", "--out", str(tmp_path / "file" / "x")]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "--out" in captured.err and captured.err.count("\n") == 1


def test_tiny_run_on_two_dask_workers(tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(SMALL)
    out = tmp_path / "out"
    argv = ["monte-carlo", "--spec", str(tmp_path / "s.yaml"), "--out", str(out), "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    names = ["monte_carlo.csv", "monte_carlo.json", "monte_carlo.png"]
    assert sorted(p.name for p in out.iterdir()) == names
    assert json.loads((out / "monte_carlo.json").read_text())["cases"] == 4
    assert (out / "monte_carlo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = read_results(out / TABLE)
    assert len(rows) == 4 and report["ran"] == 4 and report["workers"] == 2
    healthy = sum(r["healthy"] == "True" for r in rows)
    assert report["healthy"] == healthy and report["healthy_share"] == healthy / 4
    worst = sorted(objectives(r)[1] for r in rows)
    assert report["range"]["indicator_s"] == [worst[0], worst[-1]]
    assert report["percentiles"]["indicator_s"]["p50"] == pytest.approx(np.median(worst))
    assert worst[0] <= report["percentiles"]["indicator_s"]["p5"] <= worst[1]
    # the nominal run is the set alone: 800 MPa, no payload
    assert report["nominal"]["healthy"] and report["nominal"]["indicator_s"] > 0
    assert report["cpu_s_per_case"] > 0 and report["sim_s_per_case"] == pytest.approx(0.3)


def test_interrupted_run_resumes(tmp_path):
    spec_file = tmp_path / "s.yaml"
    spec_file.write_text(SMALL)
    spec, _ = load_study(spec_file)
    with cf.ThreadPoolExecutor(1) as ex:
        _, ran = run_monte_carlo(spec, tmp_path, ex)
        assert ran == 4
        table = tmp_path / TABLE
        lines = table.read_text().splitlines(keepends=True)
        table.write_text("".join(lines[:3]))  # interrupted after two cases
        _, ran = run_monte_carlo(spec, tmp_path, ex)
    assert ran == 2
    assert len(read_results(table)) == 4
