"""The Pareto study: the non-dominated set, the design, a tiny real run, bad input, resuming."""

import concurrent.futures as cf
import json

import numpy as np
import pytest

from drake_crane.cli import cluster_study
from drake_crane.cli.main import main
from drake_crane.studies.pareto import (
    TABLE,
    case_overrides,
    latin_hypercube,
    load_design,
    make_spec,
    non_dominated,
    objectives,
    placement,
    run_pareto,
    sample,
)
from drake_crane.studies.sweep import read_results

SMALL = (
    "set: {valve: smimo, simulation.stop_time: 0.3}\n"
    "t_f: [2.5]\ncases: 3\nseed: 1\n"
    "design: {meter_out_pressure: [2.0e+6, 4.0e+6], k_f_scale: [0.5, 2.0], "
    "lambda_scale: [0.7, 1.4], supply_margin: [5.0e+6, 1.0e+7]}\n"
)


def test_non_dominated_set_of_a_hand_made_set():
    points = [
        (1.0, 5.0),  # 0: best energy
        (2.0, 3.0),  # 1: on the front
        (2.0, 3.0),  # 2: its twin: equal points do not dominate each other
        (3.0, 3.0),  # 3: dominated by 1 (a tie in tracking, more energy)
        (4.0, 1.0),  # 4: best tracking
        (1.0, 6.0),  # 5: dominated by 0 (a tie in energy, worse tracking)
        (5.0, 5.0),  # 6: dominated by all of 0-4
    ]
    assert non_dominated(points).tolist() == [True, True, True, False, True, False, False]
    assert non_dominated([(1.0, 1.0)]).tolist() == [True]


def test_placement_against_a_hand_made_front():
    front = [(1.0, 4.0), (2.0, 2.0), (4.0, 1.0)]
    p = placement((3.0, 3.0), front)
    assert not p["on_front"] and p["dominated_by"] == 1
    assert p["epsilon"] == pytest.approx(2.0 / 3.0)  # (2, 2) is 2/3 of (3, 3) in both
    assert p["energy_saving"] == pytest.approx(1 / 3)  # (2, 2): 2 kJ instead of 3
    assert p["tracking_gain"] == pytest.approx(1 / 3)
    on = placement((1.0, 4.0), front)
    assert on["on_front"] and on["dominated_by"] == 0 and on["epsilon"] == pytest.approx(1.0)
    assert on["energy_saving"] == 0.0 and on["tracking_gain"] == 0.0


def test_latin_hypercube_has_one_point_per_stratum():
    u = latin_hypercube(50, 4, np.random.default_rng(0))
    assert u.shape == (50, 4) and np.all((u >= 0) & (u < 1))
    for column in u.T:
        assert sorted(np.floor(column * 50).astype(int)) == list(range(50))


def test_default_design_and_its_cases():
    design = load_design()
    assert design.t_fs == [2.5, 5.0, 10.0] and design.cases * len(design.t_fs) >= 2000
    points = sample(design)
    assert sample(design) == points  # seeded
    for name, (lo, hi) in design.bounds.items():
        values = [p[name] for p in points]
        assert lo <= min(values) and max(values) <= hi
    spec = make_spec(load_design(text=SMALL), {2.5: {"peak_pressure": 9.0e6}})
    assert len(spec.cases) == 3 and all(set(c) == set(spec.fields) for c in spec.cases)
    # A point's fields from Table I's gains and the measured peak pressure.
    point = {"meter_out_pressure": 2.5e6, "k_f_scale": 2.0, "lambda_scale": 0.5}
    point["supply_margin"] = 3.0e6
    c = case_overrides(design, point, 5.0, 9.0e6)
    assert c["valve.lift.k_fa"] == pytest.approx(1.0e-7)  # 2 x Table I's 5e-8
    assert c["valve.tilt.k_fb"] == pytest.approx(1.4e-7)  # 2 x Table I's 7e-8
    assert c["controller.tilt.lambda_"] == pytest.approx(7.5)  # 0.5 x Table I's 15
    assert c["hydraulics.supply_pressure"] == pytest.approx(1.2e7)
    assert c["trajectory.t_f"] == 5.0


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--cases", "-1"], "--cases: '-1': must be an integer >= 1"),
        (["--jobs", "0"], "--jobs: '0': must be an integer >= 1"),
        (["--design", "DESIGN"], "pareto design cases = -4: must be an integer >= 1"),
    ],
)
def test_bad_input_is_one_line_before_any_run(argv, words, tmp_path, capsys, monkeypatch):
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster started")

    monkeypatch.setattr(cluster_study, "dask_executor", no_cluster)
    (tmp_path / "d.yaml").write_text(SMALL.replace("cases: 3", "cases: -4"))
    out = tmp_path / "out"
    argv = [a.replace("DESIGN", str(tmp_path / "d.yaml")) for a in argv]
    assert main(["pareto", *argv, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and words in captured.err, captured.err
    assert captured.err.startswith("drake-crane: error: ")
    assert not out.exists()


@pytest.mark.parametrize(
    "change, words",
    [
        (
            ("valve: smimo", "valve: smimo, valve.nonsense: 1"),
            "valve.nonsense: not a configuration",
        ),
        (("k_f_scale: [0.5, 2.0]", "k_f_scale: [2.0, 0.5]"), "design.k_f_scale = [2.0, 0.5]"),
        (("valve: smimo", "valve: four_way"), "valve = four_way: has no meter_out_pressure"),
        (("t_f: [2.5]", "t_f: [-1.0]"), "trajectory.t_f"),
        (("seed: 1", "seed: 1\nmargin: 3"), "pareto design: unknown key margin"),
    ],
)
def test_bad_design_names_its_field(change, words, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster_study, "dask_executor", None)  # never reached
    (tmp_path / "d.yaml").write_text(SMALL.replace(*change))
    out = tmp_path / "out"
    assert main(["pareto", "--design", str(tmp_path / "d.yaml"), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert words in captured.err, captured.err
    assert not out.exists()


def test_unwritable_out_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster_study, "dask_executor", None)
    (tmp_path / "file").write_text("")
    assert main(["pareto", "--cases", "1", "--out", str(tmp_path / "file" / "out")]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "--out" in captured.err and captured.err.count("\n") == 1


def _check_front(summary, rows):
    """Each front point is dominated by no healthy row, and every other healthy row is
    dominated by a front point (the definition, row by row)."""
    for entry in summary["t_f"]:
        healthy = [
            objectives(r)
            for r in rows
            if float(r["trajectory.t_f"]) == entry["t_f"] and r["healthy"] == "True"
        ]
        front = [(f["energy_kJ"], f["indicator_s"]) for f in entry["front"]]
        assert front
        for f in front:
            assert not any(h[0] <= f[0] and h[1] <= f[1] and h != f for h in healthy)
        for h in healthy:
            if h not in front:
                assert any(f[0] <= h[0] and f[1] <= h[1] for f in front)


def test_tiny_run_on_two_dask_workers(tmp_path, capsys):
    """Three design points at t_f = 2.5 s, 0.3 s each, on the local two-worker cluster."""
    (tmp_path / "d.yaml").write_text(SMALL)
    out = tmp_path / "out"
    argv = ["pareto", "--design", str(tmp_path / "d.yaml"), "--out", str(out), "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == ["pareto.csv", "pareto.json", "pareto.png"]
    assert json.loads((out / "pareto.json").read_text())["t_f"] == report["t_f"]
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = read_results(out / TABLE)
    assert len(rows) == 3 and report["ran"] == 3 and report["workers"] == 2
    assert all(r["status"] == "ok" and float(r["sim_time_s"]) == pytest.approx(0.3) for r in rows)
    (entry,) = report["t_f"]
    for r in rows:  # the supply is the measured peak plus a margin inside its bounds
        margin = float(r["hydraulics.supply_pressure"]) - entry["peak_pressure"]
        assert 5.0e6 <= margin <= 1.0e7
    assert 1.0e6 < entry["peak_pressure"] < 1.9e7
    assert entry["cpu_s_per_case"] > 0 and entry["sim_s_per_case"] == pytest.approx(0.3)
    _check_front(report, rows)
    assert entry["paper"]["on_front"] == (entry["paper"]["dominated_by"] == 0)


def test_the_engine_flag_runs_every_case_on_that_engine(tmp_path, capsys):
    """``--engine compiled`` replaces the design's engine for every case: the report and each
    row name it, and the paper's tuning still ran (its peak pressure measured)."""
    (tmp_path / "d.yaml").write_text(SMALL)
    out = tmp_path / "out"
    argv = ["pareto", "--design", str(tmp_path / "d.yaml"), "--out", str(out), "--json"]
    assert main([*argv, "--engine", "compiled"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["engine"] == "compiled"
    rows = read_results(out / TABLE)
    assert len(rows) == 3 and {r["engine"] for r in rows} == {"compiled"}
    assert 1.0e6 < report["t_f"][0]["peak_pressure"] < 1.9e7


def test_interrupted_run_resumes(tmp_path):
    """A table cut after its first row: the rerun runs only the two missing cases."""
    design = load_design(text=SMALL)
    with cf.ThreadPoolExecutor(1) as ex:
        _, _, ran = run_pareto(design, tmp_path, ex)
        assert ran == 3
        table = tmp_path / TABLE
        before = read_results(table)
        lines = table.read_text().splitlines(keepends=True)
        table.write_text("".join(lines[:2]) + lines[2][:40])  # a row cut short by a kill
        _, _, ran = run_pareto(design, tmp_path, ex)
    assert ran == 2
    after = read_results(table)
    key = lambda r: r["case"]  # noqa: E731
    drop = ("wall_time_s",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in sorted(after, key=key)] == [
        {k: v for k, v in r.items() if k not in drop} for r in sorted(before, key=key)
    ]
