"""``drake-crane monte-carlo``: tracking and energy under uncertain plant parameters, on Dask."""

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
from drake_crane.studies.monte_carlo import (
    FIGURE,
    SPEC_YAML,
    SUMMARY,
    TABLE,
    completed,
    load_study,
    run_monte_carlo,
    study_rows,
    summarise,
)
from drake_crane.studies.outputs import atomic_path, write_atomic
from drake_crane.viz.studies import monte_carlo_figure

OUT = Output(
    "dir", f"write {TABLE} (resumable), {SUMMARY} and {FIGURE} here (default: ./monte_carlo)"
)


def add_arguments(parser):
    parser.add_argument(
        "--spec",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"the study's sweep spec (default: the package's {SPEC_YAML.name})",
    )
    parser.add_argument(
        "--samples", type=positive_int, default=None, metavar="N", help="runs (default 1000)"
    )
    add_options(parser, "stop_time", "engine", "json", "quiet", out=OUT)
    add_cluster_arguments(parser)


def run(args) -> int:
    extra = case_fields(args)
    spec, distributions = load_study(args.spec, samples=args.samples, extra=extra)
    if args.out is None:
        args.out = Path("monte_carlo")
    check_out(args, (TABLE, SUMMARY, FIGURE))
    out = args.out
    start = time.perf_counter()
    with holding_out(args):
        done = run_on_cluster(
            args,
            "monte-carlo",
            lambda executor, progress: run_monte_carlo(spec, out, executor, progress=progress),
        )
        if done is None:
            return 130
        nominal, ran = done
        report = summarise(spec, distributions, nominal, out / TABLE)
        report.update(ran=ran, wall_s=time.perf_counter() - start, workers=args.jobs)
        write_atomic(out / SUMMARY, dumps(report, indent=1) + "\n")
        _, indicator_s, energy_kJ = completed(study_rows(spec, out / TABLE))
        with atomic_path(out / FIGURE) as tmp:
            monte_carlo_figure(report, indicator_s, energy_kJ).savefig(tmp)
    if args.json:
        print(dumps(report))
        return 0
    p_i, p_e, nom = (
        report["percentiles"]["indicator_s"],
        report["percentiles"]["energy_kJ"],
        report["nominal"],
    )
    print(
        f"{report['cases']} runs in {out / TABLE} ({ran} run now) in {report['wall_s']:.0f} s: "
        f"{report['healthy']} healthy ({100 * report['healthy_share']:.1f} %), "
        f"{report['completed']} completed"
    )
    if p_i:
        print(
            "worst indicator [ms]: "
            + ", ".join(f"{k} {1e3 * v:.3f}" for k, v in p_i.items())
            + f" (nominal {1e3 * nom['indicator_s']:.3f})"
        )
        print(
            "eq. 33 energy [kJ]: "
            + ", ".join(f"{k} {v:.3f}" for k, v in p_e.items())
            + f" (nominal {nom['energy_kJ']:.3f})"
        )
    return 0
