"""``drake-crane simulate``: one run, its summary, its health, its logs and its figure."""

import numpy as np

from drake_crane.cli import options
from drake_crane.loop.metrics import summary
from drake_crane.loop.run import simulate
from drake_crane.studies.outputs import placed, staged
from drake_crane.viz.style import DPI

OUT = options.Output("dir", "write the logs (.npz) and a PNG here")
UNHEALTHY = 4  # the exit code of a run that completed but lost its path or saturated


def add_arguments(parser):
    options.add_options(parser, *options.RUN, "json", "quiet", out=OUT)


def stem(config) -> str:
    return f"{config.valve}_{config.mode}_tf{config.trajectory.t_f:g}"


def run(args) -> int:
    config = options.config_from_args(args)
    npz, png = f"{stem(config)}.npz", f"{stem(config)}.png"
    options.check_out(args, [npz, png])
    with options.holding_out(args):
        with options.progress(config, args) as bar:
            results = simulate(config, progress=bar)
        report = summary(results)
        if args.out is not None:
            from drake_crane.viz.figures import run_figure  # noqa: PLC0415

            with staged(args.out) as stage:
                np.savez_compressed(stage / npz, times=results.times, **results.logs)
                run_figure(results).savefig(stage / png, dpi=DPI)
            report["outputs"] = [str(p) for p in placed(args.out, [npz, png])]
    print(options.dumps(report) if args.json else format_summary(report))
    return 0 if report["health"]["healthy"] else UNHEALTHY


def format_health(health) -> str:
    """The verdict as one line of the summary."""
    if health["healthy"]:
        return "health: ok"
    return "health: UNHEALTHY: " + "; ".join(health["reasons"])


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
    lines.append(format_health(report["health"]))
    if "outputs" in report:
        lines.append("wrote " + ", ".join(report["outputs"]))
    return "\n".join(lines)
