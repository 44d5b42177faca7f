"""``drake-crane sweep``: a grid or Monte-Carlo sample over configuration fields.

A sweep spec is YAML. Fields are named by their dotted paths in the
configuration (``controller.lift.k_x``, ``hydraulics.supply_pressure``)::

    base: tuned.yaml              # optional, relative to the spec; the default otherwise
    set:                          # optional, the same for every case
      trajectory.t_f: 2.5
    grid:                         # every combination of these values ...
      controller.lift.k_x: [0.005, 0.01, 0.02]
      valve: [smimo, four_way]
    monte_carlo:                  # ... or a seeded random sample (one of the two)
      samples: 50
      seed: 1
      fields:
        controller.model_mass_scale: {uniform: [0.8, 1.2]}
        payload_kg: {normal: [200.0, 50.0]}
        valve: {choice: [smimo, four_way]}

Each case is keyed by a hash of its base configuration and overrides. Results
go to one CSV table, a row as soon as its case finishes, so that an
interrupted sweep resumes where it stopped: cases already in the table are
skipped. Cases run through any ``concurrent.futures.Executor``: local
processes by default, or a Dask cluster's ``Client.get_executor()``.
"""

import concurrent.futures as cf
import csv
import dataclasses as dc
import hashlib
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from drake_crane.config import DEFAULT_YAML, ConfigError, CraneConfig
from drake_crane.studies.case import METRIC_COLUMNS, configure, run_case

DISTRIBUTIONS = ("uniform", "normal", "choice")


def check_field(path: str) -> None:
    """A ``ConfigError`` unless ``path`` names a configuration field."""
    node = CraneConfig()
    for key in path.split("."):
        if not dc.is_dataclass(node) or key not in {f.name for f in dc.fields(node)}:
            raise ConfigError(f"sweep field {path}: not a configuration field")
        node = getattr(node, key)


def case_key(base_text: str, overrides: dict) -> str:
    """A stable 16-hex-digit hash of everything that defines a case."""
    blob = json.dumps({"base": base_text, "overrides": overrides}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dc.dataclass
class Spec:
    """A loaded sweep: the base configuration, the fixed overrides and the cases."""

    base_text: str
    fixed: dict
    fields: list
    cases: list

    @property
    def columns(self):
        return ["case", *self.fields, "status", *METRIC_COLUMNS, "message"]

    def keyed_cases(self):
        """``(key, swept overrides)`` per case, in spec order."""
        return [(case_key(self.base_text, {**self.fixed, **c}), c) for c in self.cases]


def _mapping(value, where):
    if not isinstance(value, dict) or not value:
        raise ConfigError(f"{where}: expected a non-empty mapping, got {value!r}")
    for key in value:
        if not isinstance(key, str):
            raise ConfigError(f"{where}: keys must be strings, got {key!r}")
    return value


def _integer(value, where, low):
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f"{where} = {value!r}: must be an integer >= {low}")
    return value


def _draw(rng, field, dist):
    """One sample of ``{uniform: [lo, hi]}``, ``{normal: [mean, std]}`` or ``{choice: [...]}``."""
    where = f"monte_carlo.fields.{field}"
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
        raise ConfigError(f"{where} = {dist!r}: must be one of {{{', '.join(DISTRIBUTIONS)}: ...}}")
    ((kind, args),) = dist.items()
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ConfigError(f"{where}.choice = {args!r}: must be a non-empty list")
        return args[int(rng.integers(len(args)))]
    if (
        not isinstance(args, list)
        or len(args) != 2
        or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)
        or not np.all(np.isfinite(args))
    ):
        raise ConfigError(f"{where}.{kind} = {args!r}: must be two finite numbers")
    if kind == "uniform":
        if args[0] > args[1]:
            raise ConfigError(f"{where}.uniform = {args!r}: must be [low, high], low <= high")
        return float(rng.uniform(*args))
    if args[1] < 0:
        raise ConfigError(f"{where}.normal = {args!r}: must be [mean, std], std >= 0")
    return float(rng.normal(*args))


def load_spec(path=None, text=None) -> Spec:
    """Read and check a sweep spec; every error is a ``ConfigError`` naming the key."""
    if path is not None:
        try:
            text = Path(path).read_text()
        except OSError as e:
            raise ConfigError(f"sweep spec {path}: {e.strerror}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"sweep spec is not valid YAML: {str(e).splitlines()[0]}") from None
    raw = _mapping(raw, "sweep spec")
    unknown = set(raw) - {"base", "set", "grid", "monte_carlo"}
    if unknown:
        raise ConfigError(
            f"sweep spec: unknown key {sorted(unknown)[0]} (allowed: base, set, grid, monte_carlo)"
        )
    if ("grid" in raw) == ("monte_carlo" in raw):
        raise ConfigError("sweep spec: give exactly one of grid and monte_carlo")
    base_text = DEFAULT_YAML.read_text()
    if "base" in raw:
        if not isinstance(raw["base"], str):
            raise ConfigError(f"base = {raw['base']!r}: must be a path to a configuration file")
        base = Path(raw["base"])
        if path is not None and not base.is_absolute():
            base = Path(path).parent / base
        try:
            base_text = base.read_text()
        except OSError as e:
            raise ConfigError(f"base {base}: {e.strerror}") from None
    fixed = _mapping(raw["set"], "set") if "set" in raw else {}
    for field in fixed:
        check_field(field)
    configure(base_text, fixed)
    if "grid" in raw:
        grid = _mapping(raw["grid"], "grid")
        for field, values in grid.items():
            check_field(field)
            if not isinstance(values, list) or not values:
                raise ConfigError(f"grid.{field} = {values!r}: must be a non-empty list")
        fields = list(grid)
        cases = [dict(zip(fields, combo)) for combo in itertools.product(*grid.values())]
    else:
        mc = _mapping(raw["monte_carlo"], "monte_carlo")
        unknown = set(mc) - {"samples", "seed", "fields"}
        if unknown or "fields" not in mc:
            raise ConfigError("monte_carlo: give samples, seed and fields (and nothing else)")
        samples = _integer(mc.get("samples"), "monte_carlo.samples", 1)
        rng = np.random.default_rng(_integer(mc.get("seed"), "monte_carlo.seed", 0))
        dists = _mapping(mc["fields"], "monte_carlo.fields")
        for field in dists:
            check_field(field)
        fields = list(dists)
        cases = [{f: _draw(rng, f, d) for f, d in dists.items()} for _ in range(samples)]
    overlap = set(fixed) & set(fields)
    if overlap:
        raise ConfigError(f"sweep spec: {sorted(overlap)[0]} is both set and swept")
    return Spec(base_text=base_text, fixed=fixed, fields=fields, cases=cases)


def finished_cases(out: Path, columns) -> set:
    """The keys of the cases already in ``out`` (which must have this spec's columns)."""
    if not out.exists() or out.stat().st_size == 0:
        return set()
    with out.open(newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != list(columns):
            raise ConfigError(
                f"--out {out}: its columns {reader.fieldnames} are not this sweep's {columns}; "
                "use another file"
            )
        return {row["case"] for row in reader}


def run_sweep(spec: Spec, out: Path, executor: cf.Executor, progress=False) -> int:
    """Run the cases not yet in ``out`` through ``executor``, appending a row per case.

    Returns the number of cases run now. On an interruption the pending cases
    are cancelled; the rows written so far stay, and a rerun resumes.
    """
    out = Path(out)
    columns = spec.columns
    done = finished_cases(out, columns)
    keyed = spec.keyed_cases()
    todo = [(key, case) for key, case in keyed if key not in done]
    new_file = not done and not (out.exists() and out.stat().st_size > 0)
    out.parent.mkdir(parents=True, exist_ok=True)
    with (
        out.open("a", newline="") as f,
        tqdm(
            total=len(keyed),
            initial=len(keyed) - len(todo),
            desc="sweep",
            unit="case",
            file=sys.stderr,
            disable=not progress,
        ) as bar,
    ):
        writer = csv.DictWriter(f, columns)
        if new_file:
            writer.writeheader()
        futures = {
            executor.submit(run_case, spec.base_text, {**spec.fixed, **case}): (key, case)
            for key, case in todo
        }
        try:
            for future in cf.as_completed(futures):
                key, case = futures[future]
                writer.writerow({"case": key, **case, **future.result()})
                f.flush()
                bar.update()
        finally:
            for future in futures:
                future.cancel()
    return len(todo)


def read_results(out: Path) -> list:
    """The rows of a results table, as dicts of strings."""
    with Path(out).open(newline="") as f:
        return list(csv.DictReader(f))
