"""The supply's side of a run: shaft energy, its books, and ``simulate --json``'s ``supply``.

A pump supply integrates its books exactly as states (``supply_energy``,
``drake_crane.model.supplies.pump``). Here they are carried on to the
cylinders: what the pump delivered to the valves, ``int p_s sum Q_S,i``,
splits into eq. 33's ``int p_i Q_S,i`` (Table III, exact in each chamber
pair) and the meter-in valves' share, ``int (p_s - p_i) Q_S,i`` (the margin
that an LS or on-demand pump keeps, the whole excess of a constant
pressure), from the logs. So

    shaft = eq. 33 + meter-in valves + relief + pump losses + stored + residual

and ``residual`` is what the books fail to explain (quadrature of the
meter-in term, backflow into the line at ``p_i > p_s`` included there).

The ideal ``constant`` source has no shaft: its figure is the least any
constant-pressure pump spends, ``int p_s sum Q_S,i`` (delivering exactly the
demand; Sec. VII's "constant pressure" of ``drake_crane.loop.energy``).
"""

import numpy as np

from drake_crane.config import CYLINDERS
from drake_crane.loop.run import Results

ACTIVE_FLOW = 1.0e-6  # [m^3/s] a relief passing more than 0.06 L/min is open
FULL_STROKE = 0.999  # displacement fraction at which a pump has no flow left to give


def _chamber_logs(results: Results):
    """``p_s`` and each chamber's pressure and flow drawn from supply, ``[4 x samples]``."""
    logs = results.logs
    p = np.vstack([logs[f"{c}_pressures"] for c in CYLINDERS])
    q = np.vstack([logs[f"{c}_flows"][2:4] for c in CYLINDERS])
    return logs["supply_pressure"][0], p, q


def is_pump(results: Results) -> bool:
    return "supply_energy" in results.logs


def books(results: Results) -> dict:
    """Where the shaft energy went, in J (see the module docstring)."""
    t = results.times
    p_s, p, q = _chamber_logs(results)
    eq33 = sum(float(results.logs[f"{c}_energy"][0, -1]) for c in CYLINDERS)
    valves = float(np.trapezoid(((p_s - p) * q + p * np.minimum(q, 0.0)).sum(axis=0), t))
    if not is_pump(results):
        shaft = float(np.trapezoid(p_s * q.sum(axis=0), t))
        out = {"shaft": shaft, "eq33": eq33, "meter_in_valves": valves}
        out["residual"] = shaft - eq33 - valves
        return out
    e = results.logs["supply_energy"][:, -1]
    out = {
        "shaft": float(e[0]),
        "eq33": eq33,
        "meter_in_valves": valves,
        "relief": float(e[2]),
        "pump_volumetric": float(e[3]),
        "pump_mechanical": float(e[4]),
        "stored": float(e[5]),
    }
    out["residual"] = out["shaft"] - sum(v for k, v in out.items() if k != "shaft")
    return out


def shaft_energy_kJ(results: Results) -> float:
    """The shaft energy of the run's supply, in kJ."""
    return books(results)["shaft"] / 1e3


def supply_summary(results: Results) -> dict:
    """``simulate --json``'s ``supply`` object.

    ``relief_time_s``: how long the relief passed flow. ``saturation_time_s``:
    how long the pump was at full displacement with its relief shut, i.e. gave
    all it had (the supply pressure then falls wherever the demand exceeds it).
    """
    t = results.times
    p_s = results.logs["supply_pressure"][0]
    dt = np.diff(t, append=t[-1])
    relief = saturated = 0.0
    if is_pump(results):
        eps, _, q_relief, _ = results.logs["supply_pump"]
        open_ = q_relief > ACTIVE_FLOW
        relief = float(dt[open_].sum())
        saturated = float(dt[(eps >= FULL_STROKE) & ~open_].sum())
    return {
        "kind": results.config.supply.kind,
        "shaft_energy_kJ": shaft_energy_kJ(results),
        "min_pressure_Pa": float(p_s.min()),
        "max_pressure_Pa": float(p_s.max()),
        "relief_time_s": relief,
        "saturation_time_s": saturated,
        "books_kJ": {k: v / 1e3 for k, v in books(results).items()},
    }
