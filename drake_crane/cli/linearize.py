"""``drake-crane linearize``: the station linearised about a held pose.

Valve commands in, piston positions and velocities out: each cylinder's
hydraulic natural frequency and damping ratio (the other joint held), the
whole system's eigenvalues and, with ``--out``, the Bode diagram of each
valve command to its piston's velocity.
"""

import argparse
import math

from drake_crane.cli import options
from drake_crane.studies.linearize import format_report, linearize, report
from drake_crane.studies.outputs import atomic_path
from drake_crane.viz.bode import bode_figure
from drake_crane.viz.style import DPI

OUT = options.Output("file", "the Bode diagram, FILE.png", suffixes=(".png",))


def pair(what):
    """An argparse type: two finite numbers ``A,B`` (``what`` names them)."""

    def parse(text):
        parts = text.split(",")
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            values = ()
        if len(values) != 2 or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"{text!r}: must be two finite numbers {what}")
        return values

    return parse


def add_arguments(parser):
    options.add_options(parser, "config", "valve", "mode", "payload", "crane", "json", out=OUT)
    pose = parser.add_mutually_exclusive_group()
    pose.add_argument(
        "--pose",
        type=pair("Q1,Q2 [rad]"),
        metavar="Q1,Q2",
        help="the joint angles to hold [rad] (default: where the configured path starts); "
        "negative angles with '=': --pose=-1.46,-2.07",
    )
    pose.add_argument(
        "--pose-tool",
        type=pair("X,Z [m]"),
        metavar="X,Z",
        help="the tool point to hold [m]",
    )


def run(args) -> int:
    config = options.config_from_args(args)
    options.check_out(args)
    with options.holding_out(args):
        lin = linearize(config, args.pose, args.pose_tool, fields=("--pose", "--pose-tool"))
        if args.out is not None:
            with atomic_path(args.out) as tmp:
                bode_figure(lin).savefig(tmp, dpi=DPI, format="png")
    if args.json:
        print(options.dumps(report(lin)))
    else:
        print(format_report(lin))
        if args.out is not None:
            print(f"wrote {args.out}")
    return 0
