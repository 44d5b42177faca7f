"""``drake-crane robustness``: off-nominal scenarios against the nominal run.

Each scenario changes the plant or the controller's model away from the
configuration (the controller is never told about a plant fault) and reports
its tracking indicator (Table II's ``|dx_max| / |v_max|``), its energy
(eq. 33), its final error and, where ``drake_crane.verification.checks`` exists, its
verification residual, beside the nominal run's. The scenarios run in
parallel processes.

Every run follows the whole rectangle and then holds its last corner for
``t_f`` more (``simulation.settle_time``), so that stability is measured, not
assumed: a scenario is *stable* when both pistons come back within
``SETTLED_M`` of the path by the end. ``Scenario.max_ratio`` states the
expected degradation: the worst cylinder's indicator at most that many times
the nominal one (bounds set from the table measured at ``t_f`` = 2.5 s, with
a margin; README "Robustness").
"""

import dataclasses as dc
import functools
import math
from collections.abc import Callable

from drake_crane.config import ConfigError, CraneConfig, dump_config
from drake_crane.control.controllers import controller_for
from drake_crane.studies.case import run_case
from drake_crane.studies.pool import local_pool

SETTLED_M = 1e-3  # m: largest final error of a stable run, after t_f of holding


@dc.dataclass(frozen=True)
class Scenario:
    """One off-nominal case: dotted-path overrides of the base configuration.

    ``overrides(config)`` gets the base configuration, so that relative
    changes (twice the noise, a drop at mid-run) follow it. The expectation:
    the worst cylinder's tracking indicator is at most ``max_ratio`` times the
    nominal one, and after holding the last corner both pistons are within
    ``max_final_m`` of the path.
    """

    name: str
    what: str
    overrides: Callable[[CraneConfig], dict]
    max_ratio: float
    max_final_m: float = SETTLED_M
    model_error: bool = False  # an error of the controller's model alone (VDC's ``model_*``)


def _mid_run(c: CraneConfig) -> float:
    """The middle of the path (the rectangle's ``2 t_f``, the start of its third edge), or of
    a short horizon."""
    stop = c.simulation.stop_time
    return 0.5 * stop if stop > 0 else 0.5 * c.trajectory.duration()


def _unknown_payload(adapt: bool):
    def overrides(c):
        return {
            "payload_kg": c.crane.rated_payload_kg,
            "controller.model_payload_kg": c.payload_kg,
            "controller.adaptation.enabled": adapt,
        }

    return overrides


def _scaled(factor: float, *fields: str):
    """Overrides that scale each dotted ``fields`` entry of the configuration by ``factor``."""

    def overrides(c):
        return {f: factor * functools.reduce(getattr, f.split("."), c) for f in fields}

    return overrides


def _bulk(scale: float):
    def overrides(c):
        beta = c.hydraulics.bulk_modulus
        return {"hydraulics.bulk_modulus": scale * beta, "controller.model_bulk_modulus": beta}

    return overrides


# Bounds: the table measured at t_f = 2.5 s (smimo, realistic), with a margin.
SCENARIOS = (
    Scenario("nominal", "the configuration as given", lambda c: {}, 1.0),
    Scenario(
        "mass -20%",
        "controller model masses x0.8",
        _scaled(0.8, "controller.model_mass_scale"),
        2.0,
        model_error=True,
    ),
    Scenario(
        "mass +20%",
        "controller model masses x1.2",
        _scaled(1.2, "controller.model_mass_scale"),
        2.0,
        model_error=True,
    ),
    Scenario(
        "payload 475 kg",
        "unknown 475 kg payload, no adaptation",
        _unknown_payload(False),
        200.0,
        15e-3,  # no integral action: the tilt boom sags under the unmodelled load
    ),
    Scenario(
        "payload 475 kg, adaptive",
        "unknown 475 kg payload, inertial adaptation (P-function)",
        _unknown_payload(True),
        8.0,
        model_error=True,
    ),
    Scenario(
        "flow -20%",
        "controller valve coefficients x0.8",
        _scaled(0.8, "controller.model_flow_scale"),
        15.0,
        model_error=True,
    ),
    Scenario(
        "flow +20%",
        "controller valve coefficients x1.2",
        _scaled(1.2, "controller.model_flow_scale"),
        15.0,
        model_error=True,
    ),
    Scenario("bulk x0.5", "plant bulk modulus x0.5, controller nominal", _bulk(0.5), 1.5),
    Scenario("bulk x2", "plant bulk modulus x2, controller nominal", _bulk(2.0), 1.5),
    Scenario(
        "noise x2",
        "encoder resolution and pressure noise x2",
        _scaled(2.0, "sensors.encoder_resolution", "sensors.pressure_noise_std"),
        1.5,
    ),
    Scenario(
        "supply -30%",
        "supply pressure drops by 30 % at mid-run",
        lambda c: {"faults.supply_drop_time": _mid_run(c), "faults.supply_drop_fraction": 0.3},
        30.0,
    ),
    Scenario(
        "stuck valve",
        "valve 0 (lift, chamber a) saturates at 3 V",
        lambda c: {"faults.stuck_valve": "0", "faults.stuck_valve_limit": 3.0},
        60.0,
    ),
)
NAMES = tuple(s.name for s in SCENARIOS)
OUTCOMES = {"simulation_error": "diverged", "config_error": "not run", "error": "failed"}


def run_scenario(base_text: str, overrides: dict, verified=True) -> dict:
    """One scenario's metrics, with its verification residual where the controller is one
    ``verify`` checks (a process-pool worker)."""
    return run_case(base_text, overrides, verified=verified)


def _settings_of(config: CraneConfig, s: Scenario):
    """``(overrides, None)`` of scenario ``s`` on ``config``, or ``(None, why)``.

    A controller without a field the scenario sets (VDC's ``model_*``) has no such model
    to get wrong: a scenario that is about that model (``model_error``) is not run, and
    another drops the field (the controller stays as it is, nominal)."""
    try:
        overrides = s.overrides(config)
    except AttributeError:  # a scaled field the controller has not
        overrides = None
    kept = {}
    for dotted, value in (overrides or {}).items():
        try:
            functools.reduce(getattr, dotted.split("."), config)
        except AttributeError:
            if s.model_error:
                overrides = None
                break
            continue
        kept[dotted] = value
    if overrides is None:
        return None, f"controller = {config.controller.name!r} has no such model error"
    return kept, None


def _each(row, field):
    """A row's ``<cylinder>_<field>`` values, one per cylinder."""
    return [v for k, v in row.items() if k.endswith(f"_{field}") and k != field and v is not None]


def _worst_indicator(row):
    return max(_each(row, "indicator_s"))


def _final_error(row):
    return max(_each(row, "final_abs_error_m"))


def _energy(row):
    return sum(_each(row, "energy_kJ"))


def run_scenarios(config: CraneConfig, names=NAMES, jobs=None) -> list:
    """Run the nominal case and the named scenarios in parallel; one dict per scenario.

    ``outcome`` is ``stable`` (within both bounds of its expectation),
    ``degraded`` (back on its path, but a larger indicator than expected),
    ``lost tracking`` (a piston ends more than ``max_final_m`` off its path), ``diverged`` (stopped
    by the runtime guard), ``not run`` (a value the scenario sets is
    invalid) or ``failed`` (any other error, in its message). A short horizon
    (``stop_time``) ends mid-path: it is not held and not judged on settling.
    Each completed row also carries the run's health verdict (``healthy``,
    ``saturated_fraction``; ``drake_crane.loop.metrics.health``).
    """
    short = config.simulation.stop_time > 0
    # held a quarter of the path at its end (the rectangle's t_f)
    hold = {} if short else {"simulation.settle_time": 0.25 * config.trajectory.duration()}
    base_text = dump_config(config)
    chosen = [s for s in SCENARIOS if s.name == "nominal" or s.name in names]
    verified = controller_for(config.controller).certified
    settings = [_settings_of(config, s) for s in chosen]
    with local_pool(jobs) as executor:
        futures = [
            None if why else executor.submit(run_scenario, base_text, {**hold, **o}, verified)
            for o, why in settings
        ]
        rows = [
            {"status": "config_error", "message": why} if f is None else f.result()
            for f, (_, why) in zip(futures, settings)
        ]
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
            if not short and _final_error(row) > s.max_final_m:
                entry["outcome"] = "lost tracking"
            else:
                entry["outcome"] = "stable" if ratio <= s.max_ratio else "degraded"
        else:
            entry["outcome"] = OUTCOMES[row["status"]]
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
    has_residual = any("residual" in r for r in table)
    names = [name for name, _ in config.cylinders()]
    columns = [(f"{name} ind. [ms]", f"{name}_indicator_s") for name in names]
    widths = [max(14, len(title)) for title, _ in columns]
    head = (
        f"{'scenario':<26} "
        + "".join(f"{title:>{w}} " for (title, _), w in zip(columns, widths))
        + f"{'x nominal':>9} {'expected':>9} {'final [mm]':>10} "
        + f"{'energy [kJ]':>11} {'x nominal':>9}"
    )
    lines = [
        f"{config.valve} / {config.mode} / {config.trajectory.label()}, "
        f"{table[0]['sim_time_s']:g} s simulated per scenario",
        head + (f" {'residual':>9} {'checks':>6}" if has_residual else "") + "  outcome",
    ]
    for r in table:
        if r["status"] != "ok":
            lines.append(f"{r['scenario']:<26} {r['outcome']}: {r['message']}")
            continue
        cells = "".join(
            f"{'-' if r.get(key) is None else format(r[key] * 1e3, '.3f'):>{w}} "
            for (_, key), w in zip(columns, widths)
        )
        line = (
            f"{r['scenario']:<26} {cells}{r['indicator_ratio']:>9.2f} "
            f"{'<= ' + format(r['max_ratio'], 'g'):>9} {_final_error(r) * 1e3:>10.4f} "
            f"{_energy(r):>11.2f} {r['energy_ratio']:>9.2f}"
        )
        if has_residual:
            line += f" {r['residual']:>9.2e} {r['checks_passed']:>6}"
        lines.append(f"{line}  {r['outcome']}" + ("" if r["healthy"] else ", unhealthy"))
    gain = adaptation_gain(table)
    if not math.isnan(gain):
        lines.append(f"adaptation reduces the unknown-payload indicator by {100 * gain:.1f} %")
    return "\n".join(lines)
