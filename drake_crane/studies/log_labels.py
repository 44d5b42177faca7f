"""The name and SI unit of every row of a run's logs, and the files that carry them.

``labels(results, plant)`` gives ``{signal: (names, units)}``, one name and
unit per row of ``results.logs[signal]``. The rows are in the order their
systems output them: the plant's state (``MultibodyPlant.GetStateNames``),
the path source's ``desired_piston`` and ``desired_tool``
(``control.references.base``), the controller's log and state
(``control_log_fields``, ``sampled_state_fields``), each chamber pair's
outputs (``model.hydraulics.ChamberPair``), the cylinders' signals
(``model.cylinders``) and the pump's outputs (``model.supplies.pump``). A
signal this module does not know (a plug-in's) is labelled ``<signal>_<row>``
with the unit ``""`` (unknown).

``write_npz`` stores each signal with ``<signal>_names`` and
``<signal>_units`` beside it (string arrays: ``np.load`` needs no pickle);
``write_csv`` writes one CSV per signal, a header row ``name [unit]`` with
time first.
"""

import csv

import numpy as np

from drake_crane.control.controller import (
    THETA_FIELDS,
    adapting_links,
    sampled_state_fields,
    theta_fields,
)
from drake_crane.control.controllers import controller_for
from drake_crane.control.setups import setup_for
from drake_crane.loop.run import Results
from drake_crane.model.supplies.pump import ENERGY_TERMS, PUMP_SIGNALS

TIME = ("t", "s")
# The units of the controller's per-cylinder log fields (``setups.base.COMMON_LOG_FIELDS`` and
# each set-up's ``extra_log_fields``) and of its state's filters and parameters.
FIELD_UNITS = {
    "xdot_r": "m/s",
    "f_cr": "N",
    "f_pr": "N",
    "p_ar": "Pa",
    "p_br": "Pa",
    "dp_ar": "Pa/s",
    "dp_br": "Pa/s",
    "df_pr": "N/s",
    "x": "m",
    "xdot": "m/s",
    "started": "1",
    "saturations": "1",
    "supply_pressure_demand": "Pa",
}
THETA_UNITS = dict(zip(THETA_FIELDS, ("kg", "kg m", "kg m", "kg m^2")))  # (m, m c_x, m c_z, I_o)
COMMAND_UNIT = "V"  # valve commands and spool openings
# Each chamber pair's logged outputs (``ChamberPair``), by log name: (row name, unit).
PAIR_ROWS = {
    "piston": (("x", "m"), ("xdot", "m/s")),
    "pressures": (("p_a", "Pa"), ("p_b", "Pa")),
    "flows": (("Q_a", "m^3/s"), ("Q_b", "m^3/s"), ("Q_sa", "m^3/s"), ("Q_sb", "m^3/s")),
    "energy": (("E_eq33", "J"), ("V_supply", "m^3")),
    "held": (("a_return", "s"), ("a_supply", "s"), ("b_return", "s"), ("b_supply", "s")),
    "throttling": (("loss_a", "J"), ("loss_b", "J")),
    "return_volume": (("V_return", "m^3"),),
}
# The cylinders' signals (``cylinders.CYLINDER_SIGNALS``), one row per cylinder.
CYLINDER_UNITS = {
    "cylinder_force": "N",
    "friction_force": "N",
    "friction_work": "J",
    "end_stop_work": "J",
}
PUMP_UNITS = dict(zip(PUMP_SIGNALS, ("1", "m^3/s", "m^3/s", "W")))
SUPPLY_ROWS = {
    "supply_pressure": (("p_s", "Pa"),),
    "supply_pump": tuple((n, PUMP_UNITS[n]) for n in PUMP_SIGNALS),
    "supply_energy": tuple((n, "J") for n in ENERGY_TERMS),
    "supply_load_sensing": (("p_LS", "Pa"), ("p_set", "Pa")),  # load_sensing.LoadSensingSupply
    "supply_setpoint": (("p_set", "Pa"),),  # on_demand
}
DESIRED = (("x_d", "m"), ("xdot_d", "m/s"), ("xddot_d", "m/s^2"), ("xdddot_d", "m/s^3"))
TOOL = (("tool_x", "m"), ("tool_z", "m"), ("tool_xdot", "m/s"), ("tool_zdot", "m/s"))


def _field_unit(field: str, commands, names) -> str:
    """The unit of a controller field named ``<cylinder>_<field>`` or a global one."""
    for c in names:
        if field.startswith(f"{c}_"):
            field = field[len(c) + 1 :]
    if field in commands:
        return COMMAND_UNIT
    for suffix, rate in (("_prev", ""), ("_rate", "/s")):
        base = field.removesuffix(suffix)
        if base != field and base in FIELD_UNITS:
            return FIELD_UNITS[base] + rate
    theta = [u for f, u in THETA_UNITS.items() if field.endswith(f"_{f}")]  # <link>_theta_m
    return FIELD_UNITS.get(field) or (theta[0] if theta else "")


def _plant_rows(plant):
    """The plant's state names (Drake's own) and units: revolute joints in rad and rad/s,
    prismatic ones in m and m/s."""
    sliding = [
        plant.get_joint(i).name()
        for i in plant.GetJointIndices()
        if plant.get_joint(i).type_name() == "prismatic"
    ]
    rows = []
    for n in plant.GetStateNames(False):
        unit = "m" if any(f"_{j}_" in f"_{n}" for j in sliding) else "rad"
        rows.append((n, unit if n.endswith("_q") else f"{unit}/s"))
    return rows


def _known(results: Results, plant) -> dict:
    setup = setup_for(results.config.valve)
    commands, cylinders = setup.command_names, results.names

    def fields(names):
        return [(f, _field_unit(f, commands, cylinders)) for f in names]

    plugin = controller_for(results.config.controller)
    adapting = adapting_links(results.config)
    rows = {
        "plant_state": _plant_rows(plant),
        "desired": [(f"{c}_{n}", u) for n, u in DESIRED for c in cylinders],
        "tool_desired": list(TOOL),
        "control": fields(plugin.log_fields(setup, cylinders)),
        "controller_state": fields(sampled_state_fields(setup, cylinders, adapting)),
        "adapted_parameters": fields(theta_fields(adapting)),
        "valve": [(f"{c}_{u}", COMMAND_UNIT) for c in cylinders for u in commands],
        **{k: list(v) for k, v in SUPPLY_ROWS.items()},
    }
    for signal, unit in CYLINDER_UNITS.items():
        rows[signal] = [(c, unit) for c in cylinders]
    for c in cylinders:
        rows[f"{c}_valve"] = [(f"{c}_{u}", COMMAND_UNIT) for u in commands]
        rows[f"{c}_command"] = [(f"{c}_{u}_applied", COMMAND_UNIT) for u in commands]
        for signal, pairs in PAIR_ROWS.items():
            rows[f"{c}_{signal}"] = [(f"{c}_{n}", u) for n, u in pairs]
    return rows


def labels(results: Results, plant) -> dict:
    """``{signal: (names, units)}`` for every log of ``results``; ``plant`` is the run's
    ``MultibodyPlant`` (its state names)."""
    known = _known(results, plant)
    out = {}
    for signal, data in results.logs.items():
        rows = known.get(signal)
        if rows is None or len(rows) != data.shape[0]:
            rows = [(f"{signal}_{i}", "") for i in range(data.shape[0])]
        out[signal] = (tuple(n for n, _ in rows), tuple(u for _, u in rows))
    return out


def write_npz(path, results: Results, plant) -> None:
    """The logs as ``.npz``: ``times``, each signal, its ``_names`` and its ``_units``."""
    arrays = {"times": results.times, "times_names": np.array([TIME[0]])}
    arrays["times_units"] = np.array([TIME[1]])
    for signal, (names, units) in labels(results, plant).items():
        arrays[signal] = results.logs[signal]
        arrays[f"{signal}_names"] = np.array(names)
        arrays[f"{signal}_units"] = np.array(units)
    np.savez_compressed(path, **arrays)


def csv_name(stem: str, signal: str) -> str:
    return f"{stem}_{signal}.csv"


def write_csv(directory, stem: str, results: Results, plant) -> list:
    """One CSV per signal in ``directory``: header ``t [s], name [unit], ...``, one row per
    sample, each value as ``repr`` writes it (it reads back to the same float)."""
    paths = []
    for signal, (names, units) in labels(results, plant).items():
        path = directory / csv_name(stem, signal)
        header = [f"{TIME[0]} [{TIME[1]}]"] + [f"{n} [{u}]" for n, u in zip(names, units)]
        table = np.vstack([results.times, results.logs[signal]]).T
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(header)
            writer.writerows([repr(float(v)) for v in row] for row in table)
        paths.append(path)
    return paths
