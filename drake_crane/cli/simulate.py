"""``drake-crane simulate``: one run, its summary, its health, its logs and its figure.

``--out DIR`` writes the logs as ``.npz``, each signal with the names and SI
units of its rows (``studies.log_labels``), and the run's figure; ``--csv``
adds one CSV per signal. All are written atomically, together.
"""

from drake_crane.cli import options
from drake_crane.config import ConfigError
from drake_crane.loop.build import build_diagram
from drake_crane.loop.metrics import summary
from drake_crane.loop.run import simulate
from drake_crane.studies import log_labels
from drake_crane.studies.outputs import placed, staged
from drake_crane.viz.style import DPI

OUT = options.Output("dir", "write the logs (.npz, each signal with its names and units) and a PNG")
UNHEALTHY = 4  # the exit code of a run that completed but lost its path or saturated


def add_arguments(parser):
    options.add_options(parser, *options.RUN, "engine", "json", "quiet", out=OUT)
    parser.add_argument(
        "--csv",
        action="store_true",
        help="with --out: also one CSV per logged signal, header 'name [unit]', time first",
    )


def stem(config) -> str:
    return f"{config.valve}_{config.mode}_{config.trajectory.stem()}"


def run(args) -> int:
    if args.csv and args.out is None:
        raise ConfigError("--csv: needs --out DIR (the CSV files go there)")
    config = options.config_from_args(args)
    name = stem(config)
    npz, png = f"{name}.npz", f"{name}.png"
    handles = build_diagram(config)
    # the logged signals: the loggers' and the valve openings that ``simulate`` stacks
    csvs = [log_labels.csv_name(name, s) for s in (*handles.loggers, "valve")] if args.csv else []
    options.check_out(args, [npz, png, *csvs])
    with options.holding_out(args):
        with options.progress(config, args) as bar:
            results = simulate(config, handles, progress=bar)
        report = summary(results)
        if args.out is not None:
            from drake_crane.viz.figures import run_figure  # noqa: PLC0415

            with staged(args.out) as stage:
                log_labels.write_npz(stage / npz, results, handles.plant)
                run_figure(results).savefig(stage / png, dpi=DPI)
                written = [npz, png]
                if args.csv:
                    written += log_labels.write_csv(stage, name, results, handles.plant)
            report["outputs"] = [str(p) for p in placed(args.out, written)]
    print(options.dumps(report) if args.json else format_summary(report))
    return 0 if report["health"]["healthy"] else UNHEALTHY


def format_health(health) -> str:
    """The verdict as one line of the summary."""
    if health["healthy"]:
        return "health: ok"
    return "health: UNHEALTHY: " + "; ".join(health["reasons"])


def format_summary(report) -> str:
    lines = [
        f"{report['valve']} / {report['mode']} / {report['path']}: "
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
        files = [p for p in report["outputs"] if not p.endswith(".csv")]
        tables = len(report["outputs"]) - len(files)
        lines.append(
            "wrote "
            + ", ".join(files)
            + (f" and {tables} CSV files beside them (one per signal)" if tables else "")
        )
    return "\n".join(lines)
