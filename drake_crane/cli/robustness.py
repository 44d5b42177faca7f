"""``drake-crane robustness``: the off-nominal scenarios against nominal."""

import json
import math

from drake_crane.cli.options import add_common_arguments, config_from_args
from drake_crane.config import ConfigError, validate
from drake_crane.studies.robustness import NAMES, adaptation_gain, format_table, run_scenarios


def add_arguments(parser):
    add_common_arguments(parser, tf_required=False)
    parser.add_argument(
        "--stop-time", type=float, default=None, help="simulate only this long [s] (a short check)"
    )
    parser.add_argument("--jobs", type=int, default=None, help="parallel processes")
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
    if args.stop_time is not None:
        config.simulation.stop_time = args.stop_time
        validate(config)
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs = {args.jobs}: must be >= 1")
    table = run_scenarios(config, args.only, args.jobs)
    if args.json:
        gain = adaptation_gain(table)
        report = {
            "valve": config.valve,
            "mode": config.mode,
            "t_f": config.trajectory.t_f,
            "duration_s": table[0]["sim_time_s"],
            "adaptation_gain": None if math.isnan(gain) else gain,
            "scenarios": table,
        }
        print(json.dumps(report))
    else:
        print(format_table(table, config))
    return 0 if all(r["outcome"] == "stable" for r in table) else 1
