"""``drake-crane animate``: a run recorded as one self-contained Meshcat HTML file."""

import json
import sys
from pathlib import Path

from drake_crane.cli.options import add_common_arguments, config_from_args
from drake_crane.config import ConfigError
from drake_crane.studies.progress import progress_bar
from drake_crane.viz.animation import record, screenshot


def add_arguments(parser):
    add_common_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="the HTML file to write")
    parser.add_argument(
        "--stop-time", type=float, default=None, help="record only the first S seconds"
    )
    parser.add_argument("--2d", dest="render_2d", action="store_true", help="2D side view")
    parser.add_argument(
        "--png",
        type=Path,
        default=None,
        help="also save the frame ~8 s in, or the last (needs Chromium)",
    )


def run(args) -> int:
    if args.out.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"--out {args.out}: the animation is written as .html")
    config = config_from_args(args)
    if args.stop_time is not None:
        if not args.stop_time > 0:
            raise ConfigError(f"--stop-time {args.stop_time:g}: must be > 0 s")
        config.simulation.stop_time = args.stop_time
    with progress_bar(config, quiet=args.json) as bar:
        animation = record(config, render_2d=args.render_2d, progress=bar)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(animation.html)
    outputs = [str(args.out)]
    if args.png is not None:
        try:
            screenshot(args.out, args.png)
            outputs.append(str(args.png))
        except FileNotFoundError as e:
            print(f"drake-crane: no frame saved: {e}", file=sys.stderr)
    r = animation.results
    if args.json:
        print(
            json.dumps(
                {"outputs": outputs, "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s}
            )
        )
    else:
        print(f"{r.sim_time_s:.2f} s recorded in {r.wall_time_s:.1f} s: wrote {', '.join(outputs)}")
    return 0
