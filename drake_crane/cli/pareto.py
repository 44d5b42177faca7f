"""``drake-crane pareto``: energy against tracking over the SMIMO design, on a Dask cluster."""

import time
from pathlib import Path

from drake_crane.cli.cluster_study import add_cluster_arguments, case_fields, run_on_cluster
from drake_crane.cli.options import (
    Output,
    add_options,
    check_out,
    dumps,
    holding_out,
    positive_int,
)
from drake_crane.studies.outputs import atomic_path, write_atomic
from drake_crane.studies.pareto import (
    DESIGN_YAML,
    FIGURE,
    SUMMARY,
    TABLE,
    healthy_points,
    load_design,
    run_pareto,
    summarise,
)
from drake_crane.viz.studies import pareto_figure

OUT = Output("dir", f"write {TABLE} (resumable), {SUMMARY} and {FIGURE} here (default: ./pareto)")


def add_arguments(parser):
    parser.add_argument(
        "--design",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"the design (YAML; default: the package's {DESIGN_YAML.name})",
    )
    parser.add_argument(
        "--cases", type=positive_int, default=None, metavar="N", help="cases per t_f"
    )
    add_options(parser, "stop_time", "engine", "json", "quiet", out=OUT)
    add_cluster_arguments(parser)


def _line(entry) -> str:
    paper = entry["paper"]
    where = (
        "on the front"
        if paper["on_front"]
        else f"dominated by {paper['dominated_by']} (eps {paper['epsilon']:.3f}: energy "
        f"-{100 * paper['energy_saving']:.1f} % at no worse tracking, indicator "
        f"-{100 * paper['tracking_gain']:.1f} % at no more energy)"
    )
    return (
        f"t_f = {entry['t_f']:g} s: {entry['cases']} cases, {entry['healthy']} healthy, "
        f"{len(entry['front'])} non-dominated; the paper's tuning "
        f"({paper['energy_kJ']:.3f} kJ, {1e3 * paper['indicator_s']:.2f} ms) is {where}"
    )


def run(args) -> int:
    extra = case_fields(args)
    design = load_design(args.design, cases=args.cases, extra=extra)
    if args.out is None:
        args.out = Path("pareto")
    check_out(args, (TABLE, SUMMARY, FIGURE))
    out = args.out
    start = time.perf_counter()
    with holding_out(args):
        done = run_on_cluster(
            args,
            "pareto",
            lambda executor, progress: run_pareto(design, out, executor, progress=progress),
        )
        if done is None:
            return 130
        spec, refs, ran = done
        report = summarise(design, spec, refs, out / TABLE)
        report.update(ran=ran, wall_s=time.perf_counter() - start, workers=args.jobs)
        write_atomic(out / SUMMARY, dumps(report, indent=1) + "\n")
        with atomic_path(out / FIGURE) as tmp:
            pareto_figure(report, healthy_points(design, spec, out / TABLE)).savefig(tmp)
    if args.json:
        print(dumps(report))
        return 0
    print(f"{report['cases']} cases in {out / TABLE} ({ran} run now) in {report['wall_s']:.0f} s")
    for entry in report["t_f"]:
        print(_line(entry))
    return 0
