"""``drake-crane verify``: the power-flow checks of one run."""

import functools
import json
from pathlib import Path

from drake_crane.config import validate
from drake_crane.studies.progress import progress_bar
from drake_crane.verification.checks import attribute, format_attribution, format_report, verify
from drake_crane.viz.verification import write_plots


def add_arguments(parser):
    from drake_crane.cli.simulate import add_common_arguments  # noqa: PLC0415

    add_common_arguments(parser)
    parser.add_argument("--out", type=Path, default=None, help="write the plots here")
    parser.add_argument(
        "--stop-time", type=float, default=None, help="stop after this many seconds [s]"
    )
    parser.add_argument(
        "--attribute",
        action="store_true",
        help="realistic mode: switch each residual source on alone and tabulate the residuals",
    )


def run(args) -> int:
    from drake_crane.cli.simulate import config_from_args  # noqa: PLC0415

    config = config_from_args(args)
    if args.mode is None:
        config.mode = "ideal"
    if args.stop_time is not None:
        config.simulation.stop_time = args.stop_time
    validate(config)
    if args.attribute:
        rows = attribute(config, progress_bar=functools.partial(progress_bar, quiet=args.json))
        if args.json:
            print(json.dumps([{"source": r.source, **r.report.to_dict()} for r in rows]))
        else:
            print(format_attribution(rows))
        return 0
    with progress_bar(config, quiet=args.json) as bar:
        v = verify(config, progress=bar)
    if args.out is not None:
        write_plots(v, args.out)
    print(json.dumps(v.report.to_dict()) if args.json else format_report(v.report))
    return 0 if v.report.passed else 1
