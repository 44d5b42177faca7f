"""The reproduction: tables from a fake result set, the CLI's JSON, figures, acceptance."""

import json

import numpy as np
import pytest

from drake_crane.cli.main import main
from drake_crane.config import CraneConfig
from drake_crane.studies import paper_data
from drake_crane.studies.reproduce import (
    Reproduction,
    format_supply,
    format_table_ii,
    format_table_iii,
    overall_savings,
    reproduce,
)
from drake_crane.viz.figures import write_figures


def _traces(valve, n=50):
    t = np.linspace(0.0, 1.0, n)
    two = np.vstack([np.sin(t), np.cos(t)])
    out = {
        "t": t,
        "error_m": 1e-4 * two,
        "velocity_m_s": 0.1 * two,
        "velocity_desired_m_s": 0.1 * two,
        "command_V": np.vstack([two, two]) if valve == "smimo" else two,
        "pressures_Pa": 5e6 * np.vstack([two, two]),
    }
    if valve == "smimo":
        out["pressure_refs_Pa"] = out["pressures_Pa"]
    return out


def fake(t_fs=paper_data.T_F):
    """A reproduction whose numbers are the paper's own; supply energies are 2x and 1.5x."""
    cases = []
    for valve in ("four_way", "smimo"):
        for t_f in t_fs:
            e, ind = paper_data.ENERGY_KJ[valve][t_f], paper_data.INDICATOR_S[valve][t_f]
            cases.append(
                {
                    "valve": valve,
                    "t_f": t_f,
                    "policy": "min_pressure",
                    "cylinders": [
                        {"name": n, "indicator_s": ind[k], "energy_kJ": e[k]}
                        for k, n in enumerate(("lift", "tilt"))
                    ],
                    "supply_energy_kJ": {
                        "constant_pressure": 2.0 * sum(e),
                        "load_sensing": 1.5 * sum(e),
                    },
                    "wall_time_s": 1.0,
                    "sim_time_s": 4 * t_f,
                    "pressure_clips": 0,
                    "command_saturations": 0,
                    "traces": _traces(valve),
                }
            )
    return Reproduction("realistic", 0.0, "min_pressure", cases)


def test_savings_of_the_papers_own_numbers():
    rep = fake()
    # Table III at t_f = 2.5 s: 30.0 + 30.2 kJ against 21.4 + 13.9 kJ.
    s1, s2, total = rep.savings(2.5)
    assert s1 == pytest.approx(100 * (1 - 21.4 / 30.0))
    assert s2 == pytest.approx(100 * (1 - 13.9 / 30.2))
    assert total == pytest.approx(100 * (1 - 35.3 / 60.2))
    # Summed over t_f the paper's table gives its quoted 30 %, 55 % and 42 %.
    overall = overall_savings(rep)
    assert overall == pytest.approx((30.0, 55.0, 42.0), abs=0.5)


def test_tables_print_ours_beside_paper():
    rep = fake()
    ii = format_table_ii(rep)
    assert "0.0037 / 0.0037" in ii and "0.0251 / 0.0251" in ii
    assert f"{0.0131 / 0.0049:.2f}" in ii  # SMIMO/4-way ratio of cylinder 2 at 2.5 s
    iii = format_table_iii(rep)
    assert "30.0 / 30.0" in iii and "12.2 / 12.2" in iii
    assert "ours 30 % / 55 % / 42 %; paper 30 % / 55 % / 42 %" in iii
    supply = format_supply(rep, 19e6)
    assert "190 bar" in supply and "20 bar" in supply
    assert f"{2 * 60.2:.1f} / {2 * 35.3:.1f}" in supply


def test_json_has_exactly_the_documented_keys():
    out = fake().to_json()
    assert set(out) == {"mode", "payload_kg", "cases", "saving_total_percent"}
    assert set(out["saving_total_percent"]) == {"2.5", "5", "10"}
    assert out["saving_total_percent"]["5"] == pytest.approx(100 * (1 - 32.3 / 56.4))
    assert len(out["cases"]) == 6
    for case in out["cases"]:
        assert set(case) == {"valve", "t_f", "cylinders", "supply_energy_kJ"}
        assert set(case["supply_energy_kJ"]) == {"constant_pressure", "load_sensing"}
        for c in case["cylinders"]:
            assert set(c) == {"name", "indicator_s", "energy_kJ"}


def test_figures_are_written(tmp_path):
    paths = write_figures(fake(t_fs=(5.0,)), tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["energy.png", "pressures_tf5.png", "tracking_tf5.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_cli_json_on_a_short_horizon(tmp_path, capsys):
    """All six cases on two processes, 50 ms each: the JSON the issue specifies."""
    config = tmp_path / "short.yaml"
    config.write_text("simulation:\n  stop_time: 0.05\n")
    assert main(["reproduce", "--config", str(config), "--jobs", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(c["valve"], c["t_f"]) for c in out["cases"]] == [
        (v, t) for v in ("four_way", "smimo") for t in (2.5, 5.0, 10.0)
    ]
    for case in out["cases"]:
        for c in case["cylinders"]:
            assert np.isfinite(c["indicator_s"]) and c["energy_kJ"] >= 0.0
        s = case["supply_energy_kJ"]
        assert s["constant_pressure"] >= s["load_sensing"] > 0.0


def test_cli_rejects_bad_jobs(capsys):
    assert main(["reproduce", "--jobs", "0", "--json"]) == 2
    assert "--jobs" in capsys.readouterr().err


@pytest.mark.slow
def test_acceptance_full_reproduction():
    """Realistic mode, default payload: SMIMO saves >= 30 % at each t_f, tracks within 2x,
    and every indicator is no worse than the paper's."""
    rep = reproduce(CraneConfig(), quiet=True, keep_traces=False)
    for t_f in paper_data.T_F:
        assert rep.savings(t_f)[2] >= 30.0, (t_f, rep.savings(t_f))
        fw = rep.case("four_way", t_f)["cylinders"]
        sm = rep.case("smimo", t_f)["cylinders"]
        for a, b in zip(fw, sm):
            assert b["indicator_s"] <= 2.0 * a["indicator_s"], (t_f, a, b)
        # The closed-loop acceptance: no cell worse than the paper's measured Table II.
        for valve, cylinders in (("four_way", fw), ("smimo", sm)):
            for k, c in enumerate(cylinders):
                assert c["indicator_s"] <= paper_data.INDICATOR_S[valve][t_f][k], (valve, t_f, c)
