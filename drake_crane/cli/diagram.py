"""``drake-crane diagram``: the closed loop's block diagram as SVG or DOT.

It draws what ``simulate`` runs; ``--verify`` draws what ``verify`` runs: the
power-flow recorder added, in the configured mode, for VDC alone (as ``verify``).
"""

import sys

from drake_crane.cli import options
from drake_crane.config import ConfigError
from drake_crane.studies.outputs import check_output
from drake_crane.verification.checks import require_certified
from drake_crane.viz.block_diagram import INSTALL_HINT, build_full, export, find_system

OUT = options.Output("file", "FILE.svg or FILE.dot", suffixes=(".svg", ".dot"), required=True)


def add_arguments(parser):
    options.add_options(
        parser,
        "config",
        "valve",
        "controller",
        "mode",
        "path",
        "tf",
        "payload",
        "crane",
        "json",
        out=OUT,
    )
    parser.add_argument(
        "--max-depth",
        type=int,
        default=2,
        help="expand nested diagrams this deep (default 2: the station's blocks beside the "
        "controller and the reference; 1: the closed loop's three parts; 3 shows the systems "
        "inside the chamber pairs)",
    )
    parser.add_argument("--system", default=None, help="export only this named subsystem")
    parser.add_argument(
        "--loggers", action="store_true", help="also draw the loggers (one per logged signal)"
    )
    parser.add_argument(
        "--verify",
        action="store_true",
        help="draw what verify runs: with the power-flow recorder, in the configured mode",
    )


def run(args) -> int:
    if args.max_depth < 0:
        raise ConfigError(f"--max-depth {args.max_depth}: must be >= 0")
    config = options.config_from_args(args)
    if args.verify:
        require_certified(config)
    options.check_out(args)
    check_output(args.out.with_suffix(".dot"))  # written instead when Graphviz is missing
    with options.holding_out(args):
        diagram = build_full(config, verify=args.verify).diagram
        system = diagram if args.system is None else find_system(diagram, args.system)
        written = export(system, args.out, args.max_depth, loggers=args.loggers)
    if written.suffix != args.out.suffix.lower():
        print(
            f"drake-crane: Graphviz `dot` not found, wrote {written}; {INSTALL_HINT}",
            file=sys.stderr,
        )
    if args.json:
        print(options.dumps({"output": str(written), "format": written.suffix[1:]}))
    else:
        print(f"wrote {written}")
    return 0
