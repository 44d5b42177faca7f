"""``drake-crane robustness``: the off-nominal scenarios against nominal."""

from drake_crane.cli.options import RUN, add_options, config_from_args, dumps
from drake_crane.studies.robustness import NAMES, adaptation_gain, format_table, run_scenarios


def add_arguments(parser):
    add_options(parser, *RUN, "engine", "jobs", "json", "quiet")
    parser.add_argument(
        "--only",
        nargs="+",
        choices=NAMES,
        default=NAMES,
        metavar="NAME",
        help="run only these scenarios (and the nominal one): "
        + ", ".join(NAMES).replace("%", "%%"),
    )


def run(args) -> int:
    config = config_from_args(args)
    table = run_scenarios(config, args.only, args.jobs)
    if args.json:
        report = {
            "valve": config.valve.name,
            "mode": config.mode,
            "t_f": getattr(config.trajectory, "t_f", None),
            "duration_s": table[0]["sim_time_s"],
            "adaptation_gain": adaptation_gain(table),
            "scenarios": table,
        }
        print(dumps(report))
    else:
        print(format_table(table, config))
    return 0 if all(r["outcome"] == "stable" for r in table) else 1
