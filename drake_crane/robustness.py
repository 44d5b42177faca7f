"""``drake-crane robustness``: off-nominal scenarios against the nominal run.

Each scenario changes the plant or the controller's model away from the
configuration (the controller is never told about a plant fault) and reports
its tracking indicator (Table II's ``|dx_max| / |v_max|``), its energy
(eq. 33) and, where ``drake_crane.verify`` exists, its verification residual,
each beside the nominal run's. ``SCENARIOS`` states what each one is expected
to do: stay stable, with the indicator at most ``max_ratio`` times the
nominal one (the bounds hold measured ratios with a margin; README
"Robustness" gives the measured table). The scenarios run in parallel
processes.
"""

import dataclasses as dc
import importlib.util
import json
import math
from collections.abc import Callable

from pydrake.common.yaml import yaml_dump_typed

from drake_crane.config import MAX_RATED_PAYLOAD_KG, ConfigError, CraneConfig, validate
from drake_crane.simulate_cmd import add_common_arguments, config_from_args
from drake_crane.sweep import executor_for, run_case

CYLINDERS = ("lift", "tilt")


@dc.dataclass(frozen=True)
class Scenario:
    """One off-nominal case: dotted-path overrides of the base configuration.

    ``overrides(config)`` gets the base configuration, so that relative
    changes (twice the noise, a drop at mid-run) follow it. ``max_ratio`` is
    the expectation: the run stays stable and its worst cylinder's tracking
    indicator is at most ``max_ratio`` times the nominal one.
    """

    name: str
    what: str
    overrides: Callable[[CraneConfig], dict]
    max_ratio: float


def _mid_run(c: CraneConfig) -> float:
    return 0.5 * c.simulation.duration(c.trajectory.t_f)


def _unknown_payload(adapt: bool):
    def overrides(c):
        return {
            "payload_kg": MAX_RATED_PAYLOAD_KG,
            "controller.model_payload_kg": c.payload_kg,
            "controller.adaptation.enabled": adapt,
        }

    return overrides


def _bulk(scale: float):
    def overrides(c):
        beta = c.hydraulics.bulk_modulus
        return {"hydraulics.bulk_modulus": scale * beta, "controller.model_bulk_modulus": beta}

    return overrides


SCENARIOS = (
    Scenario("nominal", "the configuration as given", lambda c: {}, 1.0),
    Scenario(
        "mass -20%",
        "controller model masses x0.8",
        lambda c: {"controller.model_mass_scale": 0.8 * c.controller.model_mass_scale},
        2.0,
    ),
    Scenario(
        "mass +20%",
        "controller model masses x1.2",
        lambda c: {"controller.model_mass_scale": 1.2 * c.controller.model_mass_scale},
        2.0,
    ),
    Scenario(
        "payload 475 kg",
        "unknown 475 kg payload, no adaptation",
        _unknown_payload(False),
        8.0,
    ),
    Scenario(
        "payload 475 kg, adaptive",
        "unknown 475 kg payload, inertial adaptation (P-function)",
        _unknown_payload(True),
        8.0,
    ),
    Scenario(
        "flow -20%",
        "controller valve coefficients x0.8",
        lambda c: {"controller.model_flow_scale": 0.8 * c.controller.model_flow_scale},
        2.0,
    ),
    Scenario(
        "flow +20%",
        "controller valve coefficients x1.2",
        lambda c: {"controller.model_flow_scale": 1.2 * c.controller.model_flow_scale},
        2.0,
    ),
    Scenario("bulk x0.5", "plant bulk modulus x0.5, controller nominal", _bulk(0.5), 2.0),
    Scenario("bulk x2", "plant bulk modulus x2, controller nominal", _bulk(2.0), 2.0),
    Scenario(
        "noise x2",
        "encoder resolution and pressure noise x2",
        lambda c: {
            "sensors.encoder_resolution": 2 * c.sensors.encoder_resolution,
            "sensors.pressure_noise_std": 2 * c.sensors.pressure_noise_std,
        },
        2.0,
    ),
    Scenario(
        "supply -30%",
        "supply pressure drops by 30 % at mid-run",
        lambda c: {"faults.supply_drop_time": _mid_run(c), "faults.supply_drop_fraction": 0.3},
        3.0,
    ),
    Scenario(
        "stuck valve",
        "valve 0 (lift, chamber a) saturates at 3 V",
        lambda c: {"faults.stuck_valve": "0", "faults.stuck_valve_limit": 3.0},
        3.0,
    ),
)
NAMES = tuple(s.name for s in SCENARIOS)


def run_scenario(base_text: str, overrides: dict) -> dict:
    """One scenario's metrics, with the verification residual where ``verify`` exists."""
    verified = importlib.util.find_spec("drake_crane.verify") is not None
    return run_case(base_text, overrides, verified=verified)


def _worst_indicator(row):
    return max(row[f"{name}_indicator_s"] for name in CYLINDERS)


def _energy(row):
    return sum(row[f"{name}_energy_kJ"] for name in CYLINDERS)


def run_scenarios(config: CraneConfig, names=NAMES, jobs=None) -> list:
    """Run the nominal case and the named scenarios in parallel; one dict per scenario.

    ``outcome`` is ``stable`` (within the expectation), ``degraded`` (stable
    but worse than ``max_ratio``), ``diverged`` (stopped by the runtime
    guard) or ``not run`` (the configuration lacks a field the scenario needs).
    """
    base_text = yaml_dump_typed(config)
    chosen = [s for s in SCENARIOS if s.name == "nominal" or s.name in names]
    with executor_for(jobs) as executor:
        futures = [executor.submit(run_scenario, base_text, s.overrides(config)) for s in chosen]
        rows = [f.result() for f in futures]
    nominal = rows[0]
    if nominal["status"] != "ok":
        raise ConfigError(f"the nominal run failed: {nominal['message']}")
    table = []
    for s, row in zip(chosen, rows):
        entry = {"scenario": s.name, "what": s.what, "max_ratio": s.max_ratio, **row}
        if row["status"] == "ok":
            ratio = _worst_indicator(row) / _worst_indicator(nominal)
            entry["indicator_ratio"] = ratio
            entry["energy_ratio"] = _energy(row) / _energy(nominal)
            entry["outcome"] = "stable" if ratio <= s.max_ratio else "degraded"
        else:
            entry["outcome"] = {"simulation_error": "diverged", "config_error": "not run"}[
                row["status"]
            ]
        table.append(entry)
    return table


def adaptation_gain(table) -> float:
    """Relative reduction of the worst tracking indicator that adaptation gives (or NaN)."""
    rows = {r["scenario"]: r for r in table if r["status"] == "ok"}
    plain, adaptive = rows.get("payload 475 kg"), rows.get("payload 475 kg, adaptive")
    if plain is None or adaptive is None:
        return math.nan
    return 1.0 - _worst_indicator(adaptive) / _worst_indicator(plain)


def format_table(table, config) -> str:
    """The scenario table as fixed-width text."""
    duration = config.simulation.duration(config.trajectory.t_f)
    has_residual = any("residual" in r for r in table)
    head = (
        f"{'scenario':<26} {'lift ind. [ms]':>14} {'tilt ind. [ms]':>14} {'x nominal':>9} "
        f"{'expected':>9} {'energy [kJ]':>11} {'x nominal':>9}"
    )
    lines = [
        f"{config.valve} / {config.mode} / t_f = {config.trajectory.t_f:g} s, "
        f"{duration:g} s simulated per scenario",
        head + (f" {'residual':>9} {'checks':>6}" if has_residual else "") + "  outcome",
    ]
    for r in table:
        if r["status"] != "ok":
            lines.append(f"{r['scenario']:<26} {r['outcome']}: {r['message']}")
            continue
        line = (
            f"{r['scenario']:<26} {r['lift_indicator_s'] * 1e3:>14.3f} "
            f"{r['tilt_indicator_s'] * 1e3:>14.3f} {r['indicator_ratio']:>9.2f} "
            f"{'<= ' + format(r['max_ratio'], 'g'):>9} {_energy(r):>11.2f} "
            f"{r['energy_ratio']:>9.2f}"
        )
        if has_residual:
            line += f" {r['residual']:>9.2e} {r['checks_passed']:>6}"
        lines.append(f"{line}  {r['outcome']}")
    gain = adaptation_gain(table)
    if not math.isnan(gain):
        lines.append(f"adaptation reduces the unknown-payload indicator by {100 * gain:.1f} %")
    return "\n".join(lines)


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
        help=f"run only these scenarios (and the nominal one): {', '.join(NAMES)}",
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
            "duration_s": config.simulation.duration(config.trajectory.t_f),
            "adaptation_gain": None if math.isnan(gain) else gain,
            "scenarios": table,
        }
        print(json.dumps(report))
    else:
        print(format_table(table, config))
    return 0 if all(r["outcome"] == "stable" for r in table) else 1
