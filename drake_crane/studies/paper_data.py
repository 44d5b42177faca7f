"""The paper's measured results, for side-by-side tables.

Koivumaki & Mattila, "An Energy-Efficient High Performance Motion Control of a
Hydraulic Crane Applying Virtual Decomposition Control", Sec. VII: Table II
(tracking indicator ``|dx_max| / |v_max|`` in s) and Table III (eq. 33 energy in
kJ), measured on the real HIAB XS 031 over the rectangle path with
point-to-point times ``t_f`` = 2.5, 5 and 10 s. Keys: valve (this package's
names), then ``t_f``; values: ``(cylinder 1, cylinder 2)``.

They compare with a simulation of the same experiment only (``not_the_papers``):
the rectangle, its corners and ``t_f`` as the paper ran them, the whole path,
the HIAB XS 031 with no payload and the constant supply pressure.
"""

import dataclasses as dc
import math

from drake_crane.config import CraneConfig, CraneModelConfig, crane_file
from drake_crane.control.references.rectangle import Rectangle

T_F = (2.5, 5.0, 10.0)
PAYLOAD_KG = 0.0  # the experiments' payload is not stated; none is the shipped assumption
SUPPLY = "constant"  # Sec. VII: a constant supply pressure p_S, its excess through a relief valve

# Table II, "Comparison of controller performances".
INDICATOR_S = {
    "four_way": {2.5: (0.0037, 0.0049), 5.0: (0.0047, 0.0062), 10.0: (0.0098, 0.0088)},
    "smimo": {2.5: (0.0060, 0.0131), 5.0: (0.0055, 0.0129), 10.0: (0.0114, 0.0251)},
}

# Table III, "Comparison of energy usage".
ENERGY_KJ = {
    "four_way": {2.5: (30.0, 30.2), 5.0: (28.8, 27.6), 10.0: (28.0, 26.7)},
    "smimo": {2.5: (21.4, 13.9), 5.0: (20.0, 12.3), 10.0: (19.4, 12.2)},
}

# Sec. VII text: "approximately 30 %" (cylinder 1), "55 %" (cylinder 2) and "42 %" (total)
# less energy with SMIMO.
SAVING_PERCENT = {"cylinder 1": 30.0, "cylinder 2": 55.0, "total": 42.0}


def saving_percent(four_way_kJ: float, smimo_kJ: float) -> float:
    """SMIMO's saving over 4-way, in percent of the 4-way energy."""
    if four_way_kJ <= 0.0:  # nothing spent to save from (a run cut before any flow): undefined
        return math.nan
    return 100.0 * (1.0 - smimo_kJ / four_way_kJ)


def not_the_papers(config: CraneConfig, t_fs) -> str:
    """Why runs of ``config`` at each of ``t_fs`` are not the paper's experiment ("" if they are).

    The paper's columns are printed beside ours only when this is empty.
    """
    t = config.trajectory
    reasons = []
    if not isinstance(t, Rectangle):
        reasons.append(f"trajectory is the {t.name} path, not the paper's rectangle")
    elif t.corners != Rectangle().corners:
        reasons.append("trajectory.corners are not the paper's rectangle")
    others = [f"{x:g}" for x in t_fs if x not in T_F]
    if others:
        reasons.append(f"t_f = {', '.join(others)} s (the paper's: 2.5, 5 and 10 s)")
    stop, sim = config.simulation.stop_time, config.simulation
    at = {x: dc.replace(t, t_f=x) if isinstance(t, Rectangle) else t for x in t_fs}
    whole = {x: sim.settle_time + at[x].duration() for x in t_fs}
    short = [x for x in t_fs if 0 < stop < whole[x]]
    if short:
        reasons.append(
            f"simulation.stop_time = {stop:g} s ends the runs before their path "
            f"({whole[max(short)]:g} s at t_f = {max(short):g} s)"
        )
    if config.payload_kg != PAYLOAD_KG:
        reasons.append(
            f"payload_kg = {config.payload_kg:g} "
            f"(compared at {PAYLOAD_KG:g}: the paper states none)"
        )
    shipped = crane_file(CraneModelConfig().urdf).resolve()
    if crane_file(config.crane.urdf).resolve() != shipped:
        reasons.append(f"crane.urdf = {config.crane.urdf} is not the paper's 2-DOF HIAB XS 031")
    if config.supply.name != SUPPLY:
        reasons.append(f"supply is {config.supply.name} (the paper's: {SUPPLY} pressure)")
    if config.controller.name != "vdc":
        reasons.append(f"controller is {config.controller.name} (the paper's: vdc)")
    return "; ".join(reasons)
