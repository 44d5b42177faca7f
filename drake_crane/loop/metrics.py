"""Performance and energy figures of a run (paper Sec. VII).

* Tracking indicator (Table II): ``|dx_max| / |v_max|``, the largest piston
  position error over the largest desired piston speed.
* Energy (Table III, eq. 33): ``E = integral p_in Q_in dt``, the chamber
  pressure times the flow drawn from supply into that chamber, integrated
  exactly as a state of each chamber-pair system.
"""

import numpy as np

from drake_crane.config import CYLINDERS
from drake_crane.loop.run import Results


def tracking_error(results: Results, k: int) -> np.ndarray:
    """``x_d - x`` of cylinder ``k`` at the log samples."""
    return results.logs["desired"][k] - results.logs[f"{CYLINDERS[k]}_piston"][0]


def indicator(results: Results, k: int) -> float:
    """Table II's ``|dx_max| / |v_max|`` in s, with ``v_max`` the desired peak speed."""
    v_max = np.max(np.abs(results.logs["desired"][2 + k]))
    return float(np.max(np.abs(tracking_error(results, k))) / v_max)


def energy_kJ(results: Results, k: int) -> float:
    """Eq. 33 for cylinder ``k`` over the whole run, in kJ."""
    return float(results.logs[f"{CYLINDERS[k]}_energy"][0, -1] / 1e3)


def summary(results: Results) -> dict:
    """The run summary printed by ``drake-crane simulate --json``."""
    c = results.config
    cylinders = []
    for k, name in enumerate(CYLINDERS):
        cylinders.append(
            {
                "name": name,
                "max_abs_error_m": float(np.max(np.abs(tracking_error(results, k)))),
                "max_abs_velocity_m_s": float(np.max(np.abs(results.logs["desired"][2 + k]))),
                "indicator_s": indicator(results, k),
                "energy_kJ": energy_kJ(results, k),
            }
        )
    return {
        "valve": c.valve,
        "mode": c.mode,
        "t_f": c.trajectory.t_f,
        "sim_time_s": results.sim_time_s,
        "wall_time_s": results.wall_time_s,
        "realtime_factor": results.sim_time_s / results.wall_time_s,
        "pressure_clips": sum(sum(v.values()) for v in results.pressure_clips.values()),
        "pressure_clips_by_chamber": results.pressure_clips,
        "command_saturations": results.command_saturations,
        "cylinders": cylinders,
    }
