"""``drake-crane monte-carlo``: tracking and energy under uncertain plant parameters.

The study is a sweep spec (``monte_carlo.yaml``: bulk modulus, valve coefficients, friction,
dead volumes and payload drawn, each distribution with its source there) run through
``drake_crane.studies.sweep`` on any executor, with a resumable table; its ``set`` section
is where the engine is chosen (``simulation.engine``). The summary: the share of healthy
runs (``loop.metrics.health``; a run that failed is not healthy), the percentiles of the
worst cylinder's Table II indicator and of the eq. 33 energy over the completed runs, the
nominal run (the spec's ``set`` alone) beside them, and each drawn field's rank correlation
with both (Spearman's, ties averaged).
"""

import time
from pathlib import Path

import numpy as np
import yaml

from drake_crane.config import ConfigError, parse_yaml, read_text
from drake_crane.studies.case import run_case
from drake_crane.studies.pareto import engine_name, objectives
from drake_crane.studies.sweep import MAX_CASES, load_spec, read_results, run_sweep

SPEC_YAML = Path(__file__).with_name("monte_carlo.yaml")
TABLE, SUMMARY, FIGURE = "monte_carlo.csv", "monte_carlo.json", "monte_carlo.png"
PERCENTILES = (5, 50, 95)


def load_study(path=None, samples=None, extra=None, max_cases=MAX_CASES):
    """The study's sweep ``Spec`` (``monte_carlo.yaml`` by default) and its raw distributions,
    checked as a sweep spec: ``samples`` replaces its ``monte_carlo.samples``, ``extra`` fields
    join its ``set`` (``--stop-time``)."""
    path = SPEC_YAML if path is None else Path(path)
    raw = parse_yaml(read_text(path, "monte-carlo spec"), "monte-carlo spec")
    if not isinstance(raw, dict) or not isinstance(raw.get("monte_carlo"), dict):
        raise ConfigError("monte-carlo spec: must be a sweep spec with a monte_carlo section")
    if samples is not None:
        raw["monte_carlo"] = {**raw["monte_carlo"], "samples": samples}
    if extra:
        fixed = raw.get("set", {})
        if not isinstance(fixed, dict):
            raise ConfigError(f"monte-carlo spec set = {fixed!r}: must be a mapping of fields")
        raw["set"] = {**fixed, **extra}
    if isinstance(raw.get("base"), str) and not Path(raw["base"]).is_absolute():
        raw["base"] = str(path.parent / raw["base"])
    spec = load_spec(text=yaml.safe_dump(raw), max_cases=max_cases)
    return spec, raw["monte_carlo"]["fields"]


def timed_case(base_text, overrides) -> dict:
    """``case.run_case`` with the worker's CPU time for it (``cpu_s``): the cost of a case on
    one core whatever else the machine runs."""
    start = time.process_time()
    row = run_case(base_text, overrides)
    return {**row, "cpu_s": time.process_time() - start}


def nominal_run(spec, executor) -> dict:
    """The spec's ``set`` alone (every drawn field at the base's value), on ``executor``."""
    row = executor.submit(timed_case, spec.base_text, spec.fixed).result()
    if row["status"] != "ok":
        raise ConfigError(f"monte-carlo spec: the nominal run failed: {row['message']}")
    return row


def _ranks(x) -> np.ndarray:
    """Ranks from 1, ties given their mean rank."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="stable")
    ranks = np.empty(len(x))
    ranks[order] = np.arange(1, len(x) + 1)
    for v in np.unique(x):
        tied = x == v
        ranks[tied] = ranks[tied].mean()
    return ranks


def spearman(x, y) -> float | None:
    """Spearman's rank correlation (``None`` below three points or for a constant input)."""
    if len(x) < 3:
        return None
    rx, ry = _ranks(x), _ranks(y)
    if np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return None
    return float(np.corrcoef(rx, ry)[0, 1])


def study_rows(spec, table) -> list:
    """The rows of ``table`` that are this spec's cases."""
    keys = {key for key, _ in spec.keyed_cases()}
    return [r for r in read_results(table) if r["case"] in keys]


def completed(rows):
    """``(rows, indicator_s, energy_kJ)`` of the completed runs."""
    ok = [r for r in rows if r["status"] == "ok"]
    pairs = np.array([objectives(r) for r in ok]).reshape(-1, 2)
    return ok, pairs[:, 1], pairs[:, 0]


def summarise(spec, distributions, nominal, table) -> dict:
    """The share of healthy runs, the percentiles and the correlations (see the module)."""
    rows = study_rows(spec, table)
    ok, indicator_s, energy_kJ = completed(rows)
    healthy = sum(r["healthy"] == "True" for r in ok)
    statuses = {s: sum(r["status"] == s for r in rows) for s in sorted({r["status"] for r in rows})}
    energy, ind = objectives(nominal)
    report = {
        "engine": engine_name(spec.base_text, spec.fixed),
        "cases": len(rows),
        "completed": len(ok),
        "healthy": healthy,
        "healthy_share": healthy / len(rows) if rows else 0.0,
        "statuses": statuses,
        "nominal": {"indicator_s": ind, "energy_kJ": energy, "healthy": bool(nominal["healthy"])},
        "distributions": distributions,
        "wall_s_per_case": float(np.median([float(r["wall_time_s"]) for r in ok])) if ok else None,
        "sim_s_per_case": float(nominal["sim_time_s"]),
        "cpu_s_per_case": nominal["cpu_s"],
    }
    for key, values in (("indicator_s", indicator_s), ("energy_kJ", energy_kJ)):
        report.setdefault("percentiles", {})[key] = (
            {f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES} if len(values) else {}
        )
        report.setdefault("range", {})[key] = (
            [float(values.min()), float(values.max())] if len(values) else []
        )
    report["correlation"] = {
        field: {
            "indicator_s": spearman([float(r[field]) for r in ok], indicator_s),
            "energy_kJ": spearman([float(r[field]) for r in ok], energy_kJ),
        }
        for field in spec.fields
    }
    return report


def run_monte_carlo(spec, out: Path, executor, progress=False):
    """The nominal run, then every case not yet in ``out/monte_carlo.csv``: ``(nominal, ran)``."""
    nominal = nominal_run(spec, executor)
    ran = run_sweep(spec, Path(out) / TABLE, executor, progress=progress)
    return nominal, ran
