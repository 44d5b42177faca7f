"""Performance and energy figures of a run (paper Sec. VII), and its health verdict.

* Tracking indicator (Table II): ``|dx_max| / |v_max|``, the largest piston
  position error over the largest desired piston speed.
* Energy (Table III, eq. 33): ``E = integral p_in Q_in dt``, the chamber
  pressure times the flow drawn from supply into that chamber, integrated
  exactly as a state of each chamber-pair system.
* Health: a run that completes can still have lost its path or held its
  valves at the command limit; ``health`` says so against the configured
  thresholds (``config.health``).
"""

import math

import numpy as np

from drake_crane.loop.run import Results, SimulationError
from drake_crane.loop.supply_books import supply_summary


def tracking_error(results: Results, k: int) -> np.ndarray:
    """``x_d - x`` of cylinder ``k`` at the log samples."""
    return results.logs["desired"][k] - results.logs[f"{results.names[k]}_piston"][0]


def indicator(results: Results, k: int) -> float | None:
    """Table II's ``|dx_max| / |v_max|`` in s, with ``v_max`` the desired peak speed;
    ``None`` for a cylinder the path holds still (a telescope at its run-out), which has
    no such ratio."""
    v_max = np.max(np.abs(results.logs["desired"][len(results.names) + k]))
    if v_max == 0:
        return None
    return float(np.max(np.abs(tracking_error(results, k))) / v_max)


def energy_kJ(results: Results, k: int) -> float:
    """Eq. 33 for cylinder ``k`` over the whole run, in kJ."""
    return float(results.logs[f"{results.names[k]}_energy"][0, -1] / 1e3)


def saturated_fraction(results: Results) -> float:
    """The share of the valve commands that hit the command limit (``Results``' count among
    the commands checked: a sampled controller's per sample, else the applied commands'
    per log sample)."""
    if results.command_saturations == 0:
        return 0.0
    return results.command_saturations / results.commands_checked


def health(results: Results) -> dict:
    """The verdict on a completed run: ``healthy`` unless a threshold of ``config.health`` is
    exceeded; ``reasons`` says which, with the measured values."""
    limits = results.config.health
    n = len(results.names)
    error_mm = max(float(np.max(np.abs(tracking_error(results, k)))) for k in range(n)) * 1e3
    fraction = saturated_fraction(results)
    reasons = []
    if error_mm > limits.max_tracking_error_mm:
        reasons.append(
            f"tracking error {error_mm:.4g} mm > health.max_tracking_error_mm = "
            f"{limits.max_tracking_error_mm:g}"
        )
    if fraction > limits.max_saturated_fraction:
        reasons.append(
            f"{100 * fraction:.3g} % of the valve commands saturated > "
            f"health.max_saturated_fraction = {limits.max_saturated_fraction:g}"
        )
    return {
        "healthy": not reasons,
        "reasons": reasons,
        "max_tracking_error_mm": error_mm,
        "saturated_fraction": fraction,
    }


def _finite(name, value):
    """A metric (``None``: none defined), or a ``SimulationError`` if it is NaN or infinite
    (never printed as such)."""
    if value is not None and not math.isfinite(value):
        raise SimulationError(f"the run's {name} is {value}: the logs hold no valid run")
    return value


def summary(results: Results) -> dict:
    """The run summary printed by ``drake-crane simulate --json``; every number finite."""
    c = results.config
    cylinders = []
    n = len(results.names)
    for k, name in enumerate(results.names):
        metrics = {
            "max_abs_error_m": float(np.max(np.abs(tracking_error(results, k)))),
            "max_abs_velocity_m_s": float(np.max(np.abs(results.logs["desired"][n + k]))),
            "indicator_s": indicator(results, k),
            "energy_kJ": energy_kJ(results, k),
        }
        cylinders.append(
            {"name": name, **{m: _finite(f"{name} {m}", v) for m, v in metrics.items()}}
        )
    wall = max(results.wall_time_s, 1e-9)
    return {
        "valve": c.valve.name,
        "controller": c.controller.name,
        "mode": c.mode,
        "t_f": getattr(c.trajectory, "t_f", None),  # the rectangle's; null for another path
        "path": c.trajectory.label(),
        "sim_time_s": results.sim_time_s,
        "wall_time_s": results.wall_time_s,
        "realtime_factor": results.sim_time_s / wall,
        "pressure_clips": sum(sum(v.values()) for v in results.pressure_clips.values()),
        "pressure_clips_by_chamber": results.pressure_clips,
        "command_saturations": results.command_saturations,
        "integration_scheme": results.integration_scheme,
        "engine": c.simulation.engine,
        "cylinders": cylinders,
        "supply": supply_summary(results),
        "health": health(results),
    }
