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

from drake_crane.loop.run import Results

ACTIVE_FLOW = 1.0e-6  # [m^3/s] a relief passing more than 0.06 L/min is open
FULL_STROKE = 0.999  # displacement fraction at which a pump has no flow left to give
SLOW_WINDOW = 0.1  # [s] the moving average that is the supply pressure's slow part
START = 0.5  # [s] the supply's start from its initial state, left out of the oscillation


def _chamber_logs(results: Results):
    """``p_s`` and each chamber's pressure and flow drawn from supply, ``[4 x samples]``."""
    logs = results.logs
    p = np.vstack([logs[f"{c}_pressures"] for c in results.names])
    q = np.vstack([logs[f"{c}_flows"][2:4] for c in results.names])
    return logs["supply_pressure"][0], p, q


def is_pump(results: Results) -> bool:
    return "supply_energy" in results.logs


def books(results: Results) -> dict:
    """Where the shaft energy went, in J (see the module docstring)."""
    t = results.times
    p_s, p, q = _chamber_logs(results)
    eq33 = sum(float(results.logs[f"{c}_energy"][0, -1]) for c in results.names)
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


def _extrema(x):
    """Indices of the strict local extrema of ``x``."""
    d = np.sign(np.diff(x))
    return np.where(d[1:] * d[:-1] < 0)[0] + 1


def oscillation(times, p, window=SLOW_WINDOW) -> dict:
    """The supply pressure's oscillation: its largest excursion from its moving average
    over ``window``, and the frequency and damping ratio of the ringing that follows it.

    Damping from the response: the extrema after the largest excursion, half a
    period apart while they stay above a tenth of it, decay as ``exp(-sigma t)``;
    a least-squares line through ``ln |x_i|`` gives ``sigma``, their spacing
    ``w = pi / dt``, and ``zeta = sigma / sqrt(sigma^2 + w^2)``. With fewer
    than three such extrema the ringing has died within a period: ``damping``
    is ``None`` (well damped, zeta above about 0.5).
    """
    dt = float(times[1] - times[0])
    n = max(3, int(round(window / dt)) | 1)
    slow = np.convolve(np.pad(p, n // 2, mode="edge"), np.ones(n) / n, mode="valid")
    x = p - slow
    k0 = int(np.argmax(np.abs(x)))
    out = {"amplitude_Pa": float(abs(x[k0])), "frequency_Hz": None, "damping": None}
    peaks = [k0]
    for k in _extrema(x):
        if k <= peaks[-1]:
            continue
        if np.sign(x[k]) == np.sign(x[peaks[-1]]) or abs(x[k]) < 0.1 * abs(x[k0]):
            break
        peaks.append(int(k))
    if len(peaks) < 3:
        return out
    tk, ln = times[peaks], np.log(np.abs(x[peaks]))
    sigma = -float(np.polyfit(tk, ln, 1)[0])
    w = np.pi / float(np.mean(np.diff(tk)))
    out["frequency_Hz"] = w / (2 * np.pi)
    out["damping"] = sigma / float(np.hypot(sigma, w))
    return out


def returned(results: Results) -> dict:
    """What the chambers passed back into the supply line (``Q_S,i < 0``: a chamber above
    the line with its valve open to supply and no load-holding check): volume [m^3], the
    largest total flow [m^3/s] and ``int p_s sum max(-Q_S,i, 0)`` [kJ]."""
    t = results.times
    p_s, _, q = _chamber_logs(results)
    back = np.maximum(-q, 0.0).sum(axis=0)
    return {
        "returned_volume_m3": float(np.trapezoid(back, t)),
        "returned_peak_flow_m3_s": float(back.max()),
        "returned_energy_kJ": float(np.trapezoid(p_s * back, t)) / 1e3,
    }


def supply_summary(results: Results) -> dict:
    """``simulate --json``'s ``supply`` object.

    ``relief_time_s``: how long the relief passed flow. ``saturation_time_s``:
    how long the pump was at full displacement with its relief shut, i.e. gave
    all it had (the supply pressure then falls wherever the demand exceeds it).
    ``returned_*``: ``returned``. ``oscillation``: ``oscillation`` after the
    first ``START`` seconds.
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
        "kind": results.config.supply.name,
        "shaft_energy_kJ": shaft_energy_kJ(results),
        "min_pressure_Pa": float(p_s.min()),
        "max_pressure_Pa": float(p_s.max()),
        "relief_time_s": relief,
        "saturation_time_s": saturated,
        **returned(results),
        "books_kJ": {k: v / 1e3 for k, v in books(results).items()},
        "oscillation": oscillation(t[t >= START], p_s[t >= START]) if t[-1] > 2 * START else None,
    }
