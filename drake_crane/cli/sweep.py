"""``drake-crane sweep``: a grid or Monte-Carlo sweep, resumable."""

import sys
from pathlib import Path

from drake_crane.config import ConfigError
from drake_crane.studies.pool import executor_for
from drake_crane.studies.sweep import load_spec, read_results, run_sweep


def add_arguments(parser):
    parser.add_argument("spec", type=Path, help="sweep spec (YAML): base, set, grid | monte_carlo")
    parser.add_argument("--out", type=Path, default=None, help="results CSV (default: SPEC.csv)")
    parser.add_argument("--jobs", type=int, default=None, help="local worker processes")
    parser.add_argument(
        "--scheduler", default=None, help="run on the Dask cluster at tcp://HOST:PORT"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    spec = load_spec(args.spec)
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs = {args.jobs}: must be >= 1")
    out = args.out or args.spec.with_suffix(".csv")
    try:
        with executor_for(args.jobs, args.scheduler) as executor:
            ran = run_sweep(spec, out, executor, progress=not args.quiet and sys.stderr.isatty())
    except KeyboardInterrupt:
        print(f"drake-crane sweep: interrupted; rerun to resume from {out}", file=sys.stderr)
        return 130
    rows = read_results(out)
    counts = {s: sum(r["status"] == s for r in rows) for s in sorted({r["status"] for r in rows})}
    status = ", ".join(f"{n} {s}" for s, n in counts.items())
    print(f"{len(rows)} cases in {out} ({ran} run now, {len(rows) - ran} resumed): {status}")
    return 0
