"""Supply-side energy and the hydraulic energy balance of a run.

Eq. 33 (Table III) counts ``p_in Q_in``: the meter-in chamber's pressure times
the flow it draws from supply. What a pump spends depends on the pressure it
delivers that flow at (paper Sec. VII, last paragraph). Both cylinders share
one pump; with ``Q_S,i`` the supply flow into chamber ``i`` (``i`` over the
four chambers of both cylinders) and ``Q_S = sum_i Q_S,i``:

* **Constant pressure** (a pump holding ``p_S``, with a relief valve that
  spills what the valves do not take; the pump is taken to deliver just the
  demand, which is the least any constant-pressure supply spends):
  ``E_CP = integral p_S Q_S dt``. The throttling ``(p_S - p_in) Q_in`` is
  lost in the valves, so SMIMO's lower chamber pressures save nothing unless
  it draws less flow.
* **Load sensing**: the pump pressure follows the highest pressure among the
  chambers that draw from supply, plus a margin ``dp_LS`` for the valves,
  limited by the relief setting ``p_S``:
  ``p_LS = min(p_S, max_{i: Q_S,i > q_min} p_i + dp_LS)`` and
  ``E_LS = integral p_LS Q_S dt``. It is estimated from the logged flows and
  pressures, i.e. the valves are assumed to open wider for the smaller
  pressure drop (the closed loop asks for the same flows). ``q_min``
  (``LS_MIN_FLOW``) stands for the spool overlap below which a valve section
  does not signal its load pressure.

Both are integrated by the trapezoidal rule over the logged samples.
"""

import numpy as np

from drake_crane.config import CYLINDERS
from drake_crane.loop.run import Results

LS_MARGIN = 2.0e6  # dp_LS = 20 bar, a typical load-sensing margin of mobile valve banks
LS_MIN_FLOW = 1.0e-6  # q_min = 0.06 L/min: below it a section's spool is inside its overlap


def supply_flows(flows) -> np.ndarray:
    """``Q_S,i >= 0`` of every chamber, ``[chambers x samples]``, from the ``*_flows`` logs.

    ``flows`` is one ``[Q_a, Q_b, Q_S,a, Q_S,b]`` log per cylinder.
    """
    return np.maximum(np.vstack([f[2:4] for f in flows]), 0.0)


def load_sensing_pressure(pressures, q_supply, p_s, margin=LS_MARGIN, min_flow=LS_MIN_FLOW):
    """``p_LS(t)``: the highest drawing chamber's pressure plus ``margin``, at most ``p_s``.

    ``pressures`` and ``q_supply`` are ``[chambers x samples]``. With no
    chamber drawing, the pump idles at ``margin`` (its stand-by pressure).
    """
    loads = np.where(q_supply > min_flow, pressures, 0.0)
    return np.minimum(p_s, loads.max(axis=0) + margin)


def pump_energy(times, pressure, flow) -> float:
    """``integral p Q dt`` in J, trapezoidal over the samples."""
    return float(np.trapezoid(pressure * flow, times))


def supply_energy(times, pressures, flows, p_s, margin=LS_MARGIN, min_flow=LS_MIN_FLOW):
    """Pump energy in J of the constant-pressure and the load-sensing supply.

    ``pressures``: one ``[p_a, p_b]`` log per cylinder; ``flows``: one
    ``*_flows`` log per cylinder.
    """
    q = supply_flows(flows)
    p = np.vstack(pressures)
    total = q.sum(axis=0)
    p_ls = load_sensing_pressure(p, q, p_s, margin, min_flow)
    return {
        "constant_pressure": pump_energy(times, np.full_like(total, p_s), total),
        "load_sensing": pump_energy(times, p_ls, total),
    }


def run_supply_energy(results: Results, margin=LS_MARGIN) -> dict:
    """``supply_energy`` of a run at its configured ``p_S``, in J."""
    logs = results.logs
    return supply_energy(
        results.times,
        [logs[f"{name}_pressures"] for name in CYLINDERS],
        [logs[f"{name}_flows"] for name in CYLINDERS],
        results.config.hydraulics.supply_pressure,
        margin,
    )


def _chamber_storage(times, p, x, cyl, beta, chamber):
    """``integral p V(x) / beta dp`` of one chamber: the work stored by compressing its oil."""
    v_a = cyl.dead_volume_a + cyl.area_a * x
    v_b = cyl.dead_volume_b + cyl.area_b * (cyl.stroke - x)
    v = v_a if chamber == 0 else v_b
    integrand = p * v / beta
    return float(np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(p)))


def energy_balance(results: Results) -> dict:
    """Where each cylinder's hydraulic energy went, in J (trapezoidal over the logs).

    Per chamber, ``p_S Q_S - p_R Q_out = (p_S - p) Q_S + (p - p_R) Q_out + p Q``
    (``Q = Q_S - Q_out`` the chamber inflow), and ``sum p Q = f_p xdot``
    plus the compression work and leakage (eqs. 10-11), with
    ``f_p = f_c + f_friction - f_end_stop`` (eq. 5). So, per cylinder:

    ``supply_in = return_out + orifice + friction + end_stops + work + storage + residual``

    * ``supply_in``: ``integral p_S Q_S dt`` at the logged supply pressure ``p_S(t)``,
      hydraulic energy taken from supply;
    * ``return_out``: ``integral p_R Q_out dt``, left in the return line;
    * ``orifice``: throttling in the valves, ``(p_S - p) Q_S + (p - p_R) Q_out >= 0``;
    * ``friction``: ``integral f_friction xdot dt >= 0``;
    * ``end_stops``: ``-integral f_end_stop xdot dt``, taken up by the end stops
      (an exact integral in the cylinder systems);
    * ``work``: ``integral f_c xdot dt``, done on the booms (summed over both
      cylinders it is the change of the crane's mechanical energy);
    * ``storage``: ``integral p V / beta dp``, from the logged pressures alone;
    * ``residual``: what is left (leakage, make-up/relief flows and integration
      error); small when the books balance.
    """
    c = results.config
    h = c.hydraulics
    t = results.times
    logs = results.logs
    p_s = logs["supply_pressure"][0]  # the supply line's pressure, whatever the supply
    out = {}
    for k, (name, cyl, _, _) in enumerate(c.cylinders()):
        q = logs[f"{name}_flows"]
        p = logs[f"{name}_pressures"]
        x, xdot = logs[f"{name}_piston"]
        # Signed: a chamber above a sagging supply flows back into it (Q_S < 0), and
        # a chamber below return pressure draws from it through its valve (Q_R < 0).
        q_s = q[2:4]
        q_out = q_s - q[0:2]  # Q_R: out to the return line
        terms = {
            "supply_in": pump_energy(t, p_s, q_s.sum(axis=0)),
            "return_out": pump_energy(t, h.return_pressure, q_out.sum(axis=0)),
            "orifice": pump_energy(
                t,
                1.0,
                ((p_s - p) * q_s + (p - h.return_pressure) * q_out).sum(axis=0),
            ),
            "friction": pump_energy(t, logs["friction_force"][k], xdot),
            "end_stops": logs["end_stop_work"][k, 0] - logs["end_stop_work"][k, -1],
            "work": pump_energy(t, logs["cylinder_force"][k], xdot),
            "storage": sum(_chamber_storage(t, p[i], x, cyl, h.bulk_modulus, i) for i in range(2)),
        }
        terms["residual"] = terms["supply_in"] - sum(
            v for key, v in terms.items() if key != "supply_in"
        )
        out[name] = terms
    return out
