"""``drake-crane simulate``: one run, its summary, its logs and its figure."""

import json
from pathlib import Path

import numpy as np

from drake_crane.cli.options import add_common_arguments, config_from_args
from drake_crane.loop.metrics import summary
from drake_crane.loop.run import simulate
from drake_crane.loop.supply_books import supply_summary
from drake_crane.studies.progress import progress_bar
from drake_crane.viz.style import DPI


def add_arguments(parser):
    add_common_arguments(parser)
    parser.add_argument("--out", type=Path, default=None, help="write logs (.npz) and a PNG here")


def run(args) -> int:
    config = config_from_args(args)
    with progress_bar(config, quiet=args.json) as bar:
        results = simulate(config, progress=bar)
    report = summary(results)
    report["supply"] = supply_summary(results)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        stem = f"{config.valve}_{config.mode}_tf{config.trajectory.t_f:g}"
        np.savez_compressed(args.out / f"{stem}.npz", times=results.times, **results.logs)
        from drake_crane.viz.figures import run_figure  # noqa: PLC0415

        run_figure(results).savefig(args.out / f"{stem}.png", dpi=DPI)
        report["outputs"] = [str(args.out / f"{stem}.npz"), str(args.out / f"{stem}.png")]
    if args.json:
        print(json.dumps(report))
    else:
        print(format_summary(report))
    return 0


def format_summary(report) -> str:
    lines = [
        f"{report['valve']} / {report['mode']} / t_f = {report['t_f']:g} s: "
        f"{report['sim_time_s']:.1f} s simulated in {report['wall_time_s']:.1f} s "
        f"({report['realtime_factor']:.2f}x real time)",
        f"{'cylinder':<8} {'max |e| [mm]':>12} {'v_max [m/s]':>11} {'indicator [s]':>13} "
        f"{'energy [kJ]':>11}",
    ]
    for c in report["cylinders"]:
        lines.append(
            f"{c['name']:<8} {c['max_abs_error_m'] * 1e3:>12.3f} {c['max_abs_velocity_m_s']:>11.3f}"
            f" {c['indicator_s']:>13.5f} {c['energy_kJ']:>11.2f}"
        )
    lines.append(
        f"pressure clips: {report['pressure_clips']}, "
        f"command saturations: {report['command_saturations']}"
    )
    s = report["supply"]
    lines.append(
        f"supply {s['kind']}: shaft {s['shaft_energy_kJ']:.1f} kJ, p_s "
        f"{s['min_pressure_Pa'] / 1e5:.1f}-{s['max_pressure_Pa'] / 1e5:.1f} bar, relief "
        f"{s['relief_time_s']:.2f} s, saturated {s['saturation_time_s']:.2f} s"
    )
    return "\n".join(lines)
