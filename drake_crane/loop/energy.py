"""The hydraulic energy balance of a run, from its logs.

Where each cylinder's hydraulic energy went: supply, return line, valve
throttling, seal friction, end stops, work on the booms and compression of
the oil. The laws are those of ``drake_crane.model.hydraulics`` (the chamber
volumes of eqs. 10-11 and the orifices' throttling power), evaluated on the
logged signals and integrated by the trapezoidal rule; the chamber systems
integrate the same throttling power exactly, so the two are an independent
check of each other. What a supply spends is the supply's own business
(``drake_crane.loop.supply_books``).
"""

import numpy as np

from drake_crane.loop.run import Results
from drake_crane.model.hydraulics import chamber_volumes, throttling_power


def pump_energy(times, pressure, flow) -> float:
    """``integral p Q dt`` in J, trapezoidal over the samples."""
    return float(np.trapezoid(pressure * flow, times))


def _chamber_storage(times, p, x, cyl, beta, chamber):
    """``integral p V(x) / beta dp`` of one chamber: the work stored by compressing its oil."""
    integrand = p * chamber_volumes(x, cyl)[chamber] / beta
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
    * ``orifice``: throttling in the valves, ``(p_S - p) Q_S + (p - p_R) Q_out >= 0``
      (``hydraulics.throttling_power``);
    * ``friction``: ``integral f_friction xdot dt >= 0``;
    * ``end_stops``: ``-integral f_end_stop xdot dt``, taken up by the end stops
      (an exact integral in the cylinder systems);
    * ``work``: ``integral f_c xdot dt``, done on the booms (summed over both
      cylinders it is the change of the crane's mechanical energy);
    * ``storage``: ``integral p V / beta dp``, from the logged pressures and pistons
      (``hydraulics.chamber_volumes``);
    * ``residual``: what is left (leakage, make-up/relief flows and integration
      error); small when the books balance.
    """
    c = results.config
    h = c.hydraulics
    t = results.times
    logs = results.logs
    p_s = logs["supply_pressure"][0]  # the supply line's pressure, whatever the supply
    pr = h.return_pressure
    out = {}
    for k, (name, cyl) in enumerate(c.cylinders()):
        q = logs[f"{name}_flows"]
        p = logs[f"{name}_pressures"]
        x, xdot = logs[f"{name}_piston"]
        # Signed: a chamber above a sagging supply flows back into it (Q_S < 0), and
        # a chamber below return pressure draws from it through its valve (Q_R < 0).
        q_s = q[2:4]
        q_out = q_s - q[0:2]  # Q_R: out to the return line
        terms = {
            "supply_in": pump_energy(t, p_s, q_s.sum(axis=0)),
            "return_out": pump_energy(t, pr, q_out.sum(axis=0)),
            "orifice": pump_energy(t, 1.0, np.add(*throttling_power(p[0], p[1], q, p_s, pr))),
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
