"""``drake-crane pareto``: energy against tracking over the SMIMO design, and the paper's tuning.

Four design variables (``pareto.yaml``), drawn by a seeded Latin hypercube, the same sample
at each ``t_f``:

* ``meter_out_pressure``: the SMIMO pressure floor of the meter-out chamber
  (``valve.meter_out_pressure``, the ``min_pressure`` split of eq. 17);
* ``k_f_scale``: a factor on every cylinder's pressure-error gains ``k_fa``, ``k_fb``
  (eqs. 18-19, Table I);
* ``lambda_scale``: a factor on every cylinder's ``lambda`` (the required velocity,
  eq. 16, Table I);
* ``supply_margin``: the constant supply's pressure above the largest chamber pressure the
  plan needs, ``hydraulics.supply_pressure = p_L(t_f) + margin``. The configuration has no
  margin of its own for the constant supply: ``p_L(t_f)`` is measured on the paper's tuning
  (the configuration as given) at that ``t_f``, the peak of its chamber pressures. The
  margin is what the valves have to drive flow into the meter-in chamber (eq. 9): too small
  and they saturate; the supply pressure is also what a constant-pressure pump spends per
  unit of flow, although eq. 33 counts the chamber's pressure.

Each case runs through ``drake_crane.studies.sweep`` (a resumable table, any executor) with
the design's ``set`` section fixed for every case: that is where the engine is chosen
(``simulation.engine``), as in any sweep spec. The objectives, both minimised: the eq. 33
energy of all cylinders together (Table III's sum) and the worst cylinder's Table II
tracking indicator ``|dx_max| / |v_max|``. Only healthy completed runs
(``loop.metrics.health``) compete; the non-dominated set is taken per ``t_f``.
"""

import dataclasses as dc
import math
import time
from pathlib import Path

import numpy as np
import yaml

from drake_crane.config import ConfigError, parse_yaml, read_text
from drake_crane.loop.run import SimulationError, simulate
from drake_crane.studies.case import configure, flat_metrics
from drake_crane.studies.sweep import MAX_CASES, Spec, load_spec, read_results, run_sweep

DESIGN_YAML = Path(__file__).with_name("pareto.yaml")
VARIABLES = ("meter_out_pressure", "k_f_scale", "lambda_scale", "supply_margin")
LOG_UNIFORM = ("k_f_scale", "lambda_scale")
KEYS = ("base", "set", "t_f", "cases", "seed", "design")
TABLE, SUMMARY, FIGURE = "pareto.csv", "pareto.json", "pareto.png"


@dc.dataclass
class Design:
    """A checked design: the base configuration, the fixed settings and the sample's extent."""

    base_text: str
    fixed: dict
    t_fs: list
    cases: int
    seed: int
    bounds: dict

    def nominal(self, t_f) -> dict:
        """The overrides of the paper's tuning (the configuration as given) at ``t_f``."""
        return {**self.fixed, "trajectory.t_f": t_f}


def _integer(raw, key, low, value=None):
    value = raw.get(key) if value is None else value
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f"pareto design {key} = {value!r}: must be an integer >= {low}")
    return value


def _bounds(raw) -> dict:
    design = raw.get("design")
    if not isinstance(design, dict) or set(design) != set(VARIABLES):
        raise ConfigError(
            f"pareto design design: must give [low, high] of each of {', '.join(VARIABLES)}"
        )
    bounds = {}
    for name in VARIABLES:
        pair = design[name]
        if (
            not isinstance(pair, list)
            or len(pair) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair)
            or not all(math.isfinite(v) and v > 0 for v in pair)
            or pair[0] > pair[1]
        ):
            raise ConfigError(
                f"pareto design design.{name} = {pair!r}: must be [low, high], 0 < low <= high"
            )
        bounds[name] = (float(pair[0]), float(pair[1]))
    return bounds


def load_design(path=None, text=None, cases=None, extra=None) -> Design:
    """Read and check a design (``pareto.yaml`` by default); every error is a ``ConfigError``
    naming its key. ``cases`` (per ``t_f``) replaces the design's; ``extra`` fields join its
    ``set`` section (``--stop-time``). The ``set`` section and
    the ``t_f`` values are checked as a sweep spec's, and the paper's tuning is configured at
    each ``t_f``, before anything runs."""
    if text is None:
        path = DESIGN_YAML if path is None else Path(path)
        text = read_text(path, "pareto design")
    raw = parse_yaml(text, "pareto design")
    if not isinstance(raw, dict):
        raise ConfigError("pareto design: must be a mapping of keys")
    unknown = sorted(set(raw) - set(KEYS))
    if unknown:
        raise ConfigError(f"pareto design: unknown key {unknown[0]} (allowed: {', '.join(KEYS)})")
    t_fs = raw.get("t_f")
    if (
        not isinstance(t_fs, list)
        or not t_fs
        or not all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in t_fs)
    ):
        raise ConfigError(f"pareto design t_f = {t_fs!r}: must be a non-empty list of seconds")
    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        raise ConfigError(f"pareto design set = {fixed!r}: must be a mapping of fields")
    fixed = {**fixed, **(extra or {})}
    sweep = {"grid": {"trajectory.t_f": t_fs}, **({"set": fixed} if fixed else {})}
    if "base" in raw:
        base = Path(str(raw["base"]))
        sweep["base"] = str(
            base if base.is_absolute() or path is None else Path(path).parent / base
        )
    spec = load_spec(text=yaml.safe_dump(sweep))  # the sweep's own checks of set and t_f
    design = Design(
        base_text=spec.base_text,
        fixed=spec.fixed,
        t_fs=[float(t) for t in t_fs],
        cases=_integer(raw, "cases", 1, cases),
        seed=_integer(raw, "seed", 0),
        bounds=_bounds(raw),
    )
    if design.cases * len(design.t_fs) > MAX_CASES:
        raise ConfigError(
            f"pareto design cases = {design.cases}: at most {MAX_CASES // len(design.t_fs)} "
            f"per t_f ({MAX_CASES} in all)"
        )
    config = configure(design.base_text, design.nominal(design.t_fs[0]))
    if not hasattr(config.valve, "meter_out_pressure"):
        raise ConfigError(
            f"valve = {config.valve.name}: has no meter_out_pressure; the floor and k_f are "
            "SMIMO's (valve: smimo)"
        )
    varied = set(fixed) & set(_fields(design))
    if varied:
        raise ConfigError(f"pareto design set.{sorted(varied)[0]}: the design varies it")
    for t_f in design.t_fs:
        configure(design.base_text, design.nominal(t_f))
    return design


def _cylinders(design):
    return [name for name, _ in configure(design.base_text, design.fixed).cylinders()]


def _fields(design):
    """The configuration fields a case sets, in table order."""
    names = _cylinders(design)
    return [
        "trajectory.t_f",
        "valve.meter_out_pressure",
        *[f"valve.{n}.{k}" for n in names for k in ("k_fa", "k_fb")],
        *[f"controller.{n}.lambda_" for n in names],
        "hydraulics.supply_pressure",
    ]


def latin_hypercube(n, d, rng) -> np.ndarray:
    """``n`` points in ``[0, 1)^d``, one in each of the ``n`` strata of every axis (McKay,
    Beckman & Conover 1979): each column a random permutation of the strata, jittered."""
    strata = np.argsort(rng.random((n, d)), axis=0)
    return (strata + rng.random((n, d))) / n


def sample(design) -> list:
    """The design's points: one dict of the four variables per case, the same at every t_f."""
    rng = np.random.default_rng(design.seed)
    unit = latin_hypercube(design.cases, len(VARIABLES), rng)
    points = []
    for u in unit:
        point = {}
        for name, x in zip(VARIABLES, u):
            lo, hi = design.bounds[name]
            if name in LOG_UNIFORM:
                point[name] = float(lo * (hi / lo) ** x)
            else:
                point[name] = float(lo + (hi - lo) * x)
        points.append(point)
    return points


def case_overrides(design, point, t_f, peak_pressure, base=None) -> dict:
    """The configuration fields of one design point at ``t_f``, from the base's values
    (``base``: the design's base configured at ``t_f``, if already at hand)."""
    if base is None:
        base = configure(design.base_text, design.nominal(t_f))
    overrides = {
        "trajectory.t_f": t_f,
        "valve.meter_out_pressure": point["meter_out_pressure"],
    }
    for name, _ in base.cylinders():
        gains = getattr(base.valve, name)
        overrides[f"valve.{name}.k_fa"] = point["k_f_scale"] * gains.k_fa
        overrides[f"valve.{name}.k_fb"] = point["k_f_scale"] * gains.k_fb
    for name, _ in base.cylinders():
        lam = getattr(base.controller, name).lambda_
        overrides[f"controller.{name}.lambda_"] = point["lambda_scale"] * lam
    overrides["hydraulics.supply_pressure"] = peak_pressure + point["supply_margin"]
    return overrides


def reference_run(base_text, overrides) -> dict:
    """The paper's tuning at one ``t_f`` (a worker's task): its table row, the peak of its
    chamber pressures, ``p_L``, from which the supply margin is measured, and the worker's
    CPU time for the case (``cpu_s``: configuring, building and simulating it), the cost of
    a case on one core whatever else the machine runs."""
    start = time.process_time()
    results = simulate(configure(base_text, overrides))
    peak = max(float(np.max(results.logs[f"{n}_pressures"])) for n in results.names)
    row = flat_metrics(results)
    return {"status": "ok", "peak_pressure": peak, "cpu_s": time.process_time() - start, **row}


def reference_runs(design, executor) -> dict:
    """``{t_f: reference_run}`` of the paper's tuning, run on ``executor``."""
    futures = {
        t_f: executor.submit(reference_run, design.base_text, design.nominal(t_f))
        for t_f in design.t_fs
    }
    refs = {}
    for t_f, future in futures.items():
        try:
            refs[t_f] = future.result()
        except SimulationError as e:
            raise ConfigError(f"the paper's tuning at t_f = {t_f:g} s did not run: {e}") from None
    return refs


def make_spec(design, refs) -> Spec:
    """The sweep of the whole design: every point at every ``t_f``."""
    points = sample(design)
    bases = {t_f: configure(design.base_text, design.nominal(t_f)) for t_f in design.t_fs}
    cases = [
        case_overrides(design, p, t_f, refs[t_f]["peak_pressure"], bases[t_f])
        for t_f in design.t_fs
        for p in points
    ]
    return Spec(base_text=design.base_text, fixed=design.fixed, fields=_fields(design), cases=cases)


def engine_name(base_text, fixed) -> str:
    """The engine the cases run on: ``simulation.engine`` where the configuration has one."""
    return str(getattr(configure(base_text, fixed).simulation, "engine", "drake"))


def objectives(row) -> tuple:
    """``(energy_kJ, indicator_s)`` of a row: eq. 33 summed over the cylinders, and the worst
    cylinder's Table II indicator."""
    energy = [float(v) for k, v in row.items() if k.endswith("_energy_kJ") and v not in ("", None)]
    ind = [float(v) for k, v in row.items() if k.endswith("_indicator_s") and v not in ("", None)]
    return sum(energy), max(ind)


def non_dominated(points) -> np.ndarray:
    """A boolean mask of the points (rows of ``(f_1, f_2, ...)``, all minimised) that no other
    point dominates: none is at most as large in every objective and smaller in one. Equal
    points do not dominate each other, so all of them stay."""
    p = np.asarray(points, dtype=float).reshape(len(points), -1)
    le = np.all(p[:, None, :] <= p[None, :, :], axis=2)  # le[j, i]: j at most i everywhere
    lt = np.any(p[:, None, :] < p[None, :, :], axis=2)
    return ~np.any(le & lt, axis=0)


def placement(point, front) -> dict:
    """Where ``point`` (``(energy, indicator)``) sits against the non-dominated ``front``.

    ``epsilon``: the smallest factor by which one front point's objectives are all at most
    ``point``'s (``max_k f_k / point_k``, minimised over the front; below 1 the point is
    dominated and both objectives can be cut to that share at once). ``energy_saving``: the
    largest relative cut of the energy with tracking no worse; ``tracking_gain``: of the
    indicator with energy no higher (0 when nothing beats the point there)."""
    e, i = point
    f = np.asarray(front, dtype=float).reshape(-1, 2)
    if not len(f):
        return {"on_front": True, "dominated_by": 0, "epsilon": None}
    dominated_by = int(np.sum((f[:, 0] <= e) & (f[:, 1] <= i) & ((f[:, 0] < e) | (f[:, 1] < i))))
    eps = float(np.min(np.maximum(f[:, 0] / e, f[:, 1] / i)))
    better_tracking = f[f[:, 1] <= i]
    cheaper = f[f[:, 0] <= e]
    return {
        "on_front": dominated_by == 0,
        "dominated_by": dominated_by,
        "epsilon": eps,
        "energy_saving": float(1 - min(better_tracking[:, 0].min() / e, 1.0))
        if len(better_tracking)
        else 0.0,
        "tracking_gain": float(1 - min(cheaper[:, 1].min() / i, 1.0)) if len(cheaper) else 0.0,
    }


def _variables(design, row, t_f, peak) -> dict:
    """The design variables of a table row, recovered from its configuration fields."""
    base = configure(design.base_text, design.nominal(t_f))
    name = base.cylinders()[0][0]
    return {
        "meter_out_pressure": float(row["valve.meter_out_pressure"]),
        "k_f_scale": float(row[f"valve.{name}.k_fa"]) / getattr(base.valve, name).k_fa,
        "lambda_scale": float(row[f"controller.{name}.lambda_"])
        / getattr(base.controller, name).lambda_,
        "supply_margin": float(row["hydraulics.supply_pressure"]) - peak,
    }


def summarise(design, spec, refs, table) -> dict:
    """Per ``t_f``: the counts, the non-dominated set and where the paper's tuning sits; the
    rows of ``table`` that are not this design's cases are left out."""
    keys = {key for key, _ in spec.keyed_cases()}
    rows = [r for r in read_results(table) if r["case"] in keys]
    report = {
        "engine": engine_name(design.base_text, design.fixed),
        "cases": len(rows),
        "cases_per_t_f": design.cases,
        "seed": design.seed,
        "bounds": {k: list(v) for k, v in design.bounds.items()},
        "objectives": ["eq. 33 energy of all cylinders [kJ]", "worst cylinder's indicator [s]"],
        "t_f": [],
    }
    for t_f in design.t_fs:
        ref = refs[t_f]
        mine = [r for r in rows if float(r["trajectory.t_f"]) == t_f]
        healthy = [r for r in mine if r["status"] == "ok" and r["healthy"] == "True"]
        points = [objectives(r) for r in healthy]
        mask = non_dominated(points) if points else np.zeros(0, bool)
        front = sorted(
            (
                {
                    "case": r["case"],
                    "energy_kJ": p[0],
                    "indicator_s": p[1],
                    **_variables(design, r, t_f, ref["peak_pressure"]),
                }
                for r, p, m in zip(healthy, points, mask)
                if m
            ),
            key=lambda f: (f["energy_kJ"], f["indicator_s"]),
        )
        paper = objectives(ref)
        walls = [float(r["wall_time_s"]) for r in mine if r["status"] == "ok"]
        report["t_f"].append(
            {
                "t_f": t_f,
                "cases": len(mine),
                "ok": sum(r["status"] == "ok" for r in mine),
                "healthy": len(healthy),
                "peak_pressure": ref["peak_pressure"],
                "wall_s_per_case": float(np.median(walls)) if walls else None,
                "sim_s_per_case": float(ref["sim_time_s"]),
                "cpu_s_per_case": ref["cpu_s"],
                "paper": {
                    "energy_kJ": paper[0],
                    "indicator_s": paper[1],
                    "healthy": bool(ref["healthy"]),
                    **placement(paper, [(f["energy_kJ"], f["indicator_s"]) for f in front]),
                },
                "front": front,
            }
        )
    return report


def healthy_points(design, spec, table) -> dict:
    """``{t_f: array of (energy_kJ, indicator_s)}`` of the healthy cases (for the figure)."""
    keys = {key for key, _ in spec.keyed_cases()}
    rows = [r for r in read_results(table) if r["case"] in keys]
    return {
        t_f: np.array(
            [
                objectives(r)
                for r in rows
                if float(r["trajectory.t_f"]) == t_f
                and r["status"] == "ok"
                and r["healthy"] == "True"
            ]
        ).reshape(-1, 2)
        for t_f in design.t_fs
    }


def run_pareto(design, out: Path, executor, progress=False):
    """Run the paper's tuning, then every case not yet in ``out/pareto.csv``; return
    ``(spec, refs, ran)``. The table resumes as a sweep's does."""
    refs = reference_runs(design, executor)
    spec = make_spec(design, refs)
    ran = run_sweep(spec, Path(out) / TABLE, executor, progress=progress)
    return spec, refs, ran
