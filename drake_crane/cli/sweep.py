"""``drake-crane sweep``: a grid or Monte-Carlo sweep, resumable."""

import sys
from pathlib import Path

from drake_crane.cli.options import Output, add_options, check_out, dumps, positive_int, quiet
from drake_crane.studies.case import configure
from drake_crane.studies.pool import WorkersLost, executor_for
from drake_crane.studies.sweep import MAX_CASES, load_spec, read_results, run_sweep

OUT = Output("file", "results CSV (default: SPEC.csv)")


def add_arguments(parser):
    parser.add_argument("spec", type=Path, help="sweep spec (YAML): base, set, grid | monte_carlo")
    add_options(parser, "engine", "jobs", "json", "quiet", out=OUT)
    parser.add_argument(
        "--scheduler", default=None, help="run on the Dask cluster at tcp://HOST:PORT"
    )
    parser.add_argument(
        "--max-cases",
        type=positive_int,
        default=MAX_CASES,
        metavar="N",
        help=f"refuse a spec of more than N cases (default {MAX_CASES})",
    )


def run(args) -> int:
    spec = load_spec(args.spec, max_cases=args.max_cases)
    if args.engine is not None:  # every case on that engine (a fixed override, in its key)
        spec.fixed["simulation.engine"] = args.engine
        configure(spec.base_text, spec.fixed)
    if args.out is None:
        args.out = args.spec.with_suffix(".csv")
    check_out(args)
    out = args.out
    try:
        with executor_for(args.jobs, args.scheduler) as executor:
            show = not quiet(args) and sys.stderr.isatty()
            ran = run_sweep(spec, out, executor, progress=show)
    except KeyboardInterrupt:
        print(f"drake-crane: sweep interrupted; rerun to resume from {out}", file=sys.stderr)
        return 130
    except WorkersLost as e:
        lost = f"lost the Dask scheduler {args.scheduler}" if args.scheduler else "a worker died"
        raise WorkersLost(f"sweep stopped, {lost} ({e}); rerun to resume from {out}") from None
    rows = read_results(out)
    counts = {s: sum(r["status"] == s for r in rows) for s in sorted({r["status"] for r in rows})}
    unhealthy = sum(r["healthy"] == "False" for r in rows)
    if args.json:
        report = {"out": str(out), "cases": len(rows), "ran": ran, "statuses": counts}
        print(dumps({**report, "unhealthy": unhealthy}))
        return 0
    status = ", ".join(f"{n} {s}" for s, n in counts.items())
    status += f", {unhealthy} unhealthy" if unhealthy else ""
    print(f"{len(rows)} cases in {out} ({ran} run now, {len(rows) - ran} resumed): {status}")
    return 0
