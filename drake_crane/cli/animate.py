"""``drake-crane animate``: a run recorded as one self-contained Meshcat HTML file.

The Meshcat server the recording needs listens on localhost only, unless
``--meshcat-host`` opens it (``*``: every interface).
"""

import sys
from pathlib import Path

from drake_crane.cli import options
from drake_crane.cli.simulate import UNHEALTHY, format_health
from drake_crane.config import ConfigError
from drake_crane.loop.metrics import health
from drake_crane.studies.outputs import atomic_path, check_output, write_atomic
from drake_crane.viz.animation import MESHCAT_HOST, check_host, record, screenshot
from drake_crane.viz.chromium import ChromiumError

OUT = options.Output("file", "the HTML file to write", suffixes=(".html", ".htm"), required=True)


def add_arguments(parser):
    options.add_options(parser, *options.RUN, "json", "quiet", out=OUT)
    parser.add_argument("--2d", dest="render_2d", action="store_true", help="2D side view")
    parser.add_argument(
        "--png",
        type=Path,
        default=None,
        help="also save a frame of the recording as a PNG (needs Chromium)",
    )
    parser.add_argument(
        "--png-at",
        type=float,
        default=None,
        metavar="S",
        help="the frame's time in the recording [s] (default: its last frame)",
    )
    parser.add_argument(
        "--meshcat-host",
        default=MESHCAT_HOST,
        metavar="HOST",
        help=f"where Meshcat's web server listens while recording (default {MESHCAT_HOST}: "
        "this machine only; '*' opens every network interface; or an IP address)",
    )


def run(args) -> int:
    config = options.config_from_args(args)
    check_host(args.meshcat_host)
    options.check_out(args)
    if args.png is not None:
        check_output(args.png, "file", (".png",), flag="--png")
    if args.png_at is not None:
        if args.png is None:
            raise ConfigError(f"--png-at {args.png_at:g}: needs --png FRAME.png")
        duration = config.duration()
        if not 0.0 <= args.png_at <= duration:  # NaN fails too
            raise ConfigError(
                f"--png-at {args.png_at:g}: must be in [0, {duration:g}] s (the recorded run)"
            )
    with options.holding_out(args):
        with options.progress(config, args) as bar:
            animation = record(
                config, render_2d=args.render_2d, progress=bar, host=args.meshcat_host
            )
        write_atomic(args.out, animation.html)
        outputs = [str(args.out)]
        if args.png is not None:
            try:
                with atomic_path(args.png) as tmp:
                    screenshot(args.out, tmp, at_s=args.png_at)
                outputs.append(str(args.png))
            except ChromiumError as e:  # no Chromium, or it failed or hung: the page stays
                print(f"drake-crane: no frame saved: {options.one_line(str(e))}", file=sys.stderr)
    r = animation.results
    verdict = health(r)
    if args.json:
        report = {"outputs": outputs, "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s}
        print(options.dumps({**report, "health": verdict}))
    else:
        print(f"{r.sim_time_s:.2f} s recorded in {r.wall_time_s:.1f} s: wrote {', '.join(outputs)}")
        print(format_health(verdict))
    return 0 if verdict["healthy"] else UNHEALTHY
