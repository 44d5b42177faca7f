"""``drake-crane diagram``: the closed loop's block diagram as SVG or DOT."""

import json
import sys
from pathlib import Path

from drake_crane.cli.options import add_common_arguments, config_from_args
from drake_crane.config import ConfigError
from drake_crane.viz.block_diagram import INSTALL_HINT, build_full, export, find_system


def add_arguments(parser):
    add_common_arguments(parser, tf_required=False)
    parser.add_argument("--out", type=Path, required=True, help="FILE.svg or FILE.dot")
    parser.add_argument(
        "--max-depth",
        type=int,
        default=1,
        help="expand nested diagrams this deep (default 1: the closed loop's blocks; "
        "2 shows the C++ systems inside the cylinders and chambers)",
    )
    parser.add_argument("--system", default=None, help="export only this named subsystem")


def run(args) -> int:
    if args.max_depth is not None and args.max_depth < 0:
        raise ConfigError(f"--max-depth {args.max_depth}: must be >= 0")
    diagram = build_full(config_from_args(args)).diagram
    system = diagram if args.system is None else find_system(diagram, args.system)
    written = export(system, args.out, args.max_depth)
    if written.suffix != args.out.suffix.lower():
        print(
            f"drake-crane: Graphviz `dot` not found, wrote {written}; {INSTALL_HINT}",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps({"output": str(written), "format": written.suffix[1:]}))
    else:
        print(f"wrote {written}")
    return 0
