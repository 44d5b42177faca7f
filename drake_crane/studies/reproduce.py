"""``drake-crane reproduce``: the paper's six experiments (Sec. VII) side by side.

Both valve set-ups (4-way, SMIMO) run the rectangle path at ``t_f`` = 2.5, 5
and 10 s, each case in its own process. The command prints Table II (tracking
indicator), Table III (eq. 33 energy, with SMIMO's saving per cylinder and in
total) and the shaft energy of the supply in the loop (``loop.supply_books``),
ours beside the paper's where the runs are the paper's experiment
(``paper_data.not_the_papers``; otherwise ours alone, and why). ``--out``
writes the figures (``drake_crane.viz.figures``) and the JSON summary.
``--policy-study`` also runs SMIMO under every pressure split policy, to
choose the default by measurement.

A worker returns a small dict: the summary numbers and, decimated, the traces
the figures need. The configuration travels as YAML text (Drake's
``SimulatorConfig`` does not pickle).
"""

import concurrent.futures as cf
import dataclasses as dc
import math
import sys
import time

import numpy as np
from tqdm import tqdm

from drake_crane.config import ConfigError, CraneConfig, dump_config, load_config
from drake_crane.control.controllers import CONTROLLERS, controller_for
from drake_crane.control.setups import SETUPS, setup_for
from drake_crane.loop.build import validate
from drake_crane.loop.metrics import energy_kJ, indicator, saturated_fraction, tracking_error
from drake_crane.loop.run import Results, simulate
from drake_crane.loop.supply_books import supply_summary
from drake_crane.studies import paper_data
from drake_crane.studies.case import FUSED
from drake_crane.studies.pool import local_pool, resolve_jobs

# The paper's comparison: the conventional 4-way valve against SMIMO.
BASELINE, CANDIDATE = "four_way", "smimo"
VALVES = (BASELINE, CANDIDATE)
MAX_TRACE_POINTS = 4000  # samples kept per trace for the figures


def tf_key(t_f: float) -> str:
    """``t_f`` as the JSON key: "2.5", "5", "10"."""
    return f"{t_f:g}"


def traces(results: Results, max_points=MAX_TRACE_POINTS) -> dict:
    """The figures' signals, every ``n``-th sample so that at most ``max_points`` remain."""
    logs = results.logs
    step = max(1, math.ceil(results.times.size / max_points))
    setup = setup_for(results.config.valve)
    out = {
        "t": results.times,
        "error_m": np.vstack([tracking_error(results, k) for k in range(len(results.names))]),
        "velocity_m_s": np.vstack([logs[f"{name}_piston"][1] for name in results.names]),
        "velocity_desired_m_s": logs["desired"][2:4],
        "command_V": np.vstack([logs[f"{name}_command"] for name in results.names]),
        "pressures_Pa": np.vstack([logs[f"{name}_pressures"] for name in results.names]),
    }
    fields = controller_for(results.config.controller).log_fields(setup, results.names)
    refs = [f"{c}_{r}" for c in results.names for r in setup.pressure_references]
    if refs and set(refs) <= set(fields):  # the required pressures a controller logs
        control = results.control_log()
        out["pressure_refs_Pa"] = np.vstack([getattr(control, r) for r in refs])
    return {key: np.ascontiguousarray(v[..., ::step]) for key, v in out.items()}


def case_summary(results: Results, keep_traces=True) -> dict:
    """One case's numbers (and traces): what a worker sends back."""
    c = results.config
    case = {
        "valve": c.valve.name,
        "t_f": c.trajectory.t_f,
        "policy": getattr(c.valve, "split_policy", None),
        "cylinders": [
            {
                "name": name,
                "indicator_s": indicator(results, k),
                "energy_kJ": energy_kJ(results, k),
                "max_error_mm": float(np.max(np.abs(tracking_error(results, k))) * 1e3),
            }
            for k, name in enumerate(results.names)
        ],
        "saturated_fraction": saturated_fraction(results),
        "supply": supply_summary(results),
        "wall_time_s": results.wall_time_s,
        "sim_time_s": results.sim_time_s,
        "pressure_clips": sum(sum(v.values()) for v in results.pressure_clips.values()),
        "command_saturations": results.command_saturations,
    }
    if keep_traces:
        case["traces"] = traces(results)
    return case


def run_case(config_yaml: str, keep_traces=True) -> dict:
    """Simulate one case from its YAML configuration (the process-pool worker)."""
    return case_summary(simulate(load_config(text=config_yaml)), keep_traces)


def settings_for(base: CraneConfig, valve):
    """The settings of the set-up ``valve``: ``base``'s if ``base`` runs it, else its defaults."""
    return base.valve if base.valve.name == valve else SETUPS[valve].settings()


def case_config(base: CraneConfig, valve, t_f, policy=None) -> CraneConfig:
    """``base`` with the set-up ``valve`` (its settings in ``base`` if ``base`` runs it, else
    its defaults), ``t_f`` and (optionally) the SMIMO split policy replaced, its chamber
    pairs fused as every study's (``case.FUSED``)."""
    if not hasattr(base.trajectory, "t_f"):
        raise ConfigError(
            f"trajectory: the reproduction runs a rectangle at each t_f, not the "
            f"{base.trajectory.name} path (trajectory: !Rectangle {{...}})"
        )
    settings = settings_for(base, valve)
    if policy is not None:
        settings = dc.replace(settings, split_policy=policy)
    config = dc.replace(
        base,
        valve=settings,
        trajectory=dc.replace(base.trajectory, t_f=t_f),
        simulation=dc.replace(base.simulation, fuse_pairs=FUSED),
    )
    validate(config)
    return config


def run_cases(configs, jobs=None, quiet=False, keep_traces=True) -> list:
    """Run ``configs`` on ``jobs`` processes (default: all cores); results in input order.

    The longest runs start first. ``jobs = 1`` runs in this process; more use
    the studies' pool of "spawn" workers (``pool.local_pool``), so a script that
    calls this needs the ``if __name__ == "__main__":`` guard. A tqdm bar
    counts simulated seconds, on a terminal and unless ``quiet``.
    """
    jobs = resolve_jobs(jobs)
    durations = [c.duration() for c in configs]
    order = sorted(range(len(configs)), key=lambda i: -durations[i])
    texts = [dump_config(c) for c in configs]
    bar = None
    if not quiet and sys.stderr.isatty():
        bar = tqdm(total=sum(durations), desc="reproduce", unit="sim s", file=sys.stderr)
    out = [None] * len(configs)
    try:
        if jobs == 1:
            for i in order:
                out[i] = run_case(texts[i], keep_traces)
                if bar is not None:
                    bar.update(durations[i])
        else:
            with local_pool(jobs) as pool:
                futures = {pool.submit(run_case, texts[i], keep_traces): i for i in order}
                for future in cf.as_completed(futures):
                    i = futures[future]
                    out[i] = future.result()
                    if bar is not None:
                        bar.update(durations[i])
    finally:
        if bar is not None:
            bar.close()
    return out


@dc.dataclass
class Reproduction:
    """The six cases of one reproduction and how long they took."""

    mode: str
    payload_kg: float
    policy: str
    cases: list
    wall_time_s: float = 0.0
    jobs: int = 1
    supply: str = "constant"
    at_pump_shaft: bool = False  # run for ``--supply``: the JSON adds the supply's summaries
    paper_omitted: str = ""  # why these are not the paper's experiment ("" if they are)
    controller: str = "vdc"

    @property
    def t_fs(self):
        return sorted({c["t_f"] for c in self.cases})

    def case(self, valve, t_f, policy=None):
        """The case of ``valve`` at ``t_f`` (and, for a set-up with a split, ``policy``)."""
        for c in self.cases:
            splits = c["policy"] is not None and policy is not None
            if c["valve"] == valve and c["t_f"] == t_f and not (splits and c["policy"] != policy):
                return c
        raise KeyError((valve, t_f, policy))

    def energies(self, valve, t_f, policy=None):
        """``(cylinder 1, cylinder 2)`` eq. 33 energy in kJ."""
        return tuple(c["energy_kJ"] for c in self.case(valve, t_f, policy)["cylinders"])

    def savings(self, t_f, policy=None):
        """SMIMO's eq. 33 saving over 4-way in %: ``(cylinder 1, cylinder 2, total)``."""
        fw, sm = self.energies(BASELINE, t_f), self.energies(CANDIDATE, t_f, policy)
        return (
            *(paper_data.saving_percent(a, b) for a, b in zip(fw, sm)),
            paper_data.saving_percent(sum(fw), sum(sm)),
        )

    def pump_energy(self, valve, t_f, policy=None):
        """Shaft energy of the supply in kJ (both cylinders; ``loop.supply_books``)."""
        return self.case(valve, t_f, policy)["supply"]["shaft_energy_kJ"]

    def pump_saving(self, t_f, policy=None):
        """SMIMO's saving at the pump shaft over 4-way with the same supply, in %."""
        return paper_data.saving_percent(
            self.pump_energy(BASELINE, t_f), self.pump_energy(CANDIDATE, t_f, policy)
        )

    def paper(self) -> dict | None:
        """The paper's Tables II and III at these ``t_f``, keyed as ``to_json``'s; ``None``
        unless the runs are its experiment."""
        if self.paper_omitted:
            return None
        tables = {"indicator_s": paper_data.INDICATOR_S, "energy_kJ": paper_data.ENERGY_KJ}
        out = {
            key: {tf_key(t): {v: list(table[v][t]) for v in VALVES} for t in self.t_fs}
            for key, table in tables.items()
        }
        out["saving_total_percent"] = {tf_key(t): _paper_savings(t)[2] for t in self.t_fs}
        return out

    def to_json(self) -> dict:
        """The ``--json`` object: each case's tracking, eq. 33 energy and the shaft energy of
        the supply in the loop (``pump_energy_kJ``), and the paper's tables (``paper``, or
        ``None`` with the reason in ``paper_omitted``). At the pump shaft (``--supply``)
        also each case's ``supply_summary`` and ``pump_saving_total_percent``."""
        cases = []
        for c in self.cases:
            if c["policy"] != self.policy and c["valve"] != BASELINE:
                continue
            case = {k: c[k] for k in ("valve", "t_f", "cylinders")}
            case["pump_energy_kJ"] = c["supply"]["shaft_energy_kJ"]
            if self.at_pump_shaft:
                case["supply_summary"] = c["supply"]
            cases.append(case)
        out = {"mode": self.mode, "payload_kg": self.payload_kg, "supply": self.supply}
        out["cases"] = cases
        out["saving_total_percent"] = {
            tf_key(t): self.savings(t, self.policy)[2] for t in self.t_fs
        }
        out["paper"] = self.paper()
        out["paper_omitted"] = self.paper_omitted or None
        if self.at_pump_shaft:
            out["pump_saving_total_percent"] = {
                tf_key(t): self.pump_saving(t, self.policy) for t in self.t_fs
            }
        return out


def reproduce(
    config: CraneConfig,
    t_fs=paper_data.T_F,
    jobs=None,
    quiet=False,
    policies=None,
    keep_traces=True,
) -> Reproduction:
    """Run 4-way and SMIMO at each ``t_f`` (SMIMO once per policy in ``policies``).

    ``policies`` defaults to the configured split policy alone; the 4-way
    valve has no split, so it runs once per ``t_f`` whatever the policies.
    """
    kind = config.supply.name
    return reproduce_supplies(config, (kind,), t_fs, jobs, quiet, policies, keep_traces, False)[
        kind
    ]


def reproduce_supplies(
    config: CraneConfig,
    kinds,
    t_fs=paper_data.T_F,
    jobs=None,
    quiet=False,
    policies=None,
    keep_traces=True,
    at_pump_shaft=True,
) -> dict:
    """``reproduce`` once per supply kind, all cases in one process pool: ``{kind: rep}``."""
    validate(config)
    bases = {}
    for kind in kinds:
        # the configured supply's settings if it is this one, else this one's defaults
        bases[kind] = dc.replace(config)
        bases[kind].supply = kind
    return _reproductions(bases, t_fs, policies, jobs, quiet, keep_traces, at_pump_shaft)


def versus_vdc(
    config: CraneConfig, t_fs=paper_data.T_F, jobs=None, quiet=False, keep_traces=True
) -> dict:
    """The reproduction of ``config``'s controller and VDC's beside it, all cases in one
    process pool: ``{controller name: Reproduction}`` (VDC first; the controller's own
    settings, VDC's defaults)."""
    validate(config)
    vdc = dc.replace(config, controller=CONTROLLERS["vdc"].settings())
    bases = {"vdc": vdc, config.controller.name: config}
    return _reproductions(bases, t_fs, None, jobs, quiet, keep_traces, False)


def _reproductions(bases: dict, t_fs, policies, jobs, quiet, keep_traces, at_pump_shaft):
    """The six cases of each configuration in ``bases`` (SMIMO once per policy in
    ``policies``, default: the first's configured one), all in one process pool:
    ``{key: Reproduction}``."""
    first = next(iter(bases.values()))
    policies = policies or (settings_for(first, CANDIDATE).split_policy,)
    configs, owner = [], []
    for key, base in bases.items():
        batch = [case_config(base, BASELINE, t) for t in t_fs]
        batch += [case_config(base, CANDIDATE, t, p) for p in policies for t in t_fs]
        configs += batch
        owner += [key] * len(batch)
    jobs = resolve_jobs(jobs)
    start = time.perf_counter()
    cases = run_cases(configs, jobs, quiet, keep_traces)
    wall = time.perf_counter() - start
    return {
        key: Reproduction(
            mode=base.mode,
            payload_kg=base.payload_kg,
            policy=policies[0],  # the tables' SMIMO policy
            cases=[c for c, k in zip(cases, owner) if k == key],
            wall_time_s=wall,
            jobs=min(jobs, len(configs)),
            supply=base.supply.name,
            at_pump_shaft=at_pump_shaft,
            paper_omitted=paper_data.not_the_papers(base, t_fs),
            controller=base.controller.name,
        )
        for key, base in bases.items()
    }


def _row(cells, widths):
    return "  ".join(
        f"{c:>{w}}" if i else f"{c:<{w}}" for i, (c, w) in enumerate(zip(cells, widths))
    )


def _head(title, last, widths, n):
    """A table's title and its column heads: ``t_f``, each of the ``n`` cylinders of each
    set-up, ``last``."""
    cells = [f"{setup_for(v).label} cyl {k + 1}" for v in VALVES for k in range(n)]
    return [title, _row(("t_f [s]", *cells, last), widths)]


def _cylinders(rep: Reproduction) -> int:
    return len(rep.cases[0]["cylinders"])


def _all(rep: Reproduction) -> str:
    """Every cylinder together, in words."""
    n = _cylinders(rep)
    return "both cylinders" if n == 2 else f"all {n} cylinders"


def _widths(n, cell, last):
    """The columns: ``t_f``, ``n`` cells per set-up, the last."""
    return (7, *(cell,) * (len(VALVES) * n), last)


def _list(values, fmt):
    """``values`` joined by commas, ``-`` for one that has none (a cylinder held still)."""
    return ", ".join("-" if v is None else format(v, fmt) for v in values)


def _paper(rep: Reproduction, table, valve, t_f):
    """The paper's ``(cylinder 1, cylinder 2)`` of ``table``; ``None`` where it has none or
    the runs are not its experiment."""
    return None if rep.paper_omitted else table.get(valve, {}).get(t_f)


def format_paper_omitted(rep: Reproduction) -> str:
    """The one line that says why the tables leave the paper's columns out ("" if they don't)."""
    if not rep.paper_omitted:
        return ""
    why = rep.paper_omitted
    return f"The paper's columns are left out, as these runs are not its experiment: {why}."


def format_table_ii(rep: Reproduction) -> str:
    """Table II: ``|dx_max| / |v_max|`` per cylinder, ours / the paper's, and SMIMO/4-way."""
    beside, n = not rep.paper_omitted, _cylinders(rep)
    widths = _widths(n, 15 if beside else 11, 13)
    title = "Table II: tracking indicator |dx_max|/|v_max| [s], ours"
    lines = _head(title + (" / paper" if beside else ""), "SMIMO/4-way", widths, n)
    for t in rep.t_fs:
        cells, ours = [f"{t:g}"], {}
        for valve in VALVES:
            ours[valve] = [c["indicator_s"] for c in rep.case(valve, t, rep.policy)["cylinders"]]
            paper = _paper(rep, paper_data.INDICATOR_S, valve, t)
            for k in range(n):
                ref = f" / {paper[k]:.4f}" if paper else (" / -" if beside else "")
                cells.append(("-" if ours[valve][k] is None else f"{ours[valve][k]:.4f}") + ref)
        ratio = [
            None if s is None or f is None else s / f
            for s, f in zip(ours[CANDIDATE], ours[BASELINE])
        ]
        cells.append(_list(ratio, ".2f"))
        lines.append(_row(cells, widths))
    return "\n".join(lines)


def _paper_savings(t_f):
    fw, sm = paper_data.ENERGY_KJ[BASELINE].get(t_f), paper_data.ENERGY_KJ[CANDIDATE].get(t_f)
    if fw is None:
        return None
    return (
        *(paper_data.saving_percent(a, b) for a, b in zip(fw, sm)),
        paper_data.saving_percent(sum(fw), sum(sm)),
    )


def overall_savings(rep: Reproduction, policy=None):
    """SMIMO's saving in % summed over all ``t_f``: ``(cylinder 1, cylinder 2, total)``."""
    fw = np.sum([rep.energies(BASELINE, t) for t in rep.t_fs], axis=0)
    sm = np.sum([rep.energies(CANDIDATE, t, policy or rep.policy) for t in rep.t_fs], axis=0)
    return (
        *(paper_data.saving_percent(a, b) for a, b in zip(fw, sm)),
        paper_data.saving_percent(fw.sum(), sm.sum()),
    )


def format_table_iii(rep: Reproduction) -> str:
    """Table III: eq. 33 energy per cylinder in kJ, ours / the paper's, and SMIMO's saving."""
    beside, n = not rep.paper_omitted, _cylinders(rep)
    widths = _widths(n, 13 if beside else 11, 22)
    title = "Table III: energy by eq. 33 [kJ], ours" + (" / paper" if beside else "")
    each = ", ".join(f"cyl {k + 1}" for k in range(n))
    lines = _head(
        title + f"; SMIMO saving {each}, total [%]",
        "saving ours" if beside else "saving",
        widths,
        n,
    )
    if beside:
        lines[-1] += "  saving paper"
    for t in rep.t_fs:
        cells = [f"{t:g}"]
        for valve in VALVES:
            paper = _paper(rep, paper_data.ENERGY_KJ, valve, t)
            for k, e in enumerate(rep.energies(valve, t, rep.policy)):
                ref = f" / {paper[k]:.1f}" if paper else (" / -" if beside else "")
                cells.append(f"{e:.1f}{ref}")
        cells.append(_list(rep.savings(t, rep.policy), ".0f"))
        row = _row(cells, widths)
        if beside:
            paper_saving = _paper_savings(t)
            row += "  {:.0f}, {:.0f}, {:.0f}".format(*paper_saving) if paper_saving else "  -"
        lines.append(row)
    overall = "overall (sum over t_f): ours " + " / ".join(
        f"{v:.0f} %" for v in overall_savings(rep)
    )
    if beside:
        p = paper_data.SAVING_PERCENT
        overall += f"; paper {p['cylinder 1']:.0f} % / {p['cylinder 2']:.0f} % / {p['total']:.0f} %"
    cylinders = " / ".join(f"cylinder {k + 1}" for k in range(n))
    lines.append(overall + f" ({cylinders} / total)")
    return "\n".join(lines)


def supply_label(rep: Reproduction) -> str:
    """What the supply-side column holds: the shaft energy of the supply in the loop."""
    return "constant pressure" if rep.supply == "constant" else f"{rep.supply} shaft"


def format_supply(rep: Reproduction, p_s: float) -> str:
    """The shaft energy of the supply in the loop beside eq. 33, both cylinders together, and
    SMIMO's saving. The constant source at ``p_s`` spends ``integral p_s Q_S dt``: the
    least any constant-pressure pump spends (it delivers just the demand)."""
    widths = (7, 24, 24)
    where = (
        f"constant pressure at p_S = {p_s / 1e5:g} bar"
        if rep.supply == "constant"
        else f"the {rep.supply} pump in the loop, at its shaft"
    )
    lines = [
        f"Supply-side energy, {_all(rep)} [kJ]: 4-way / SMIMO (SMIMO saving %); {where}",
        _row(("t_f [s]", "eq. 33 (Table III)", supply_label(rep)), widths),
    ]
    for t in rep.t_fs:
        pairs = [
            (sum(rep.energies(BASELINE, t)), sum(rep.energies(CANDIDATE, t, rep.policy))),
            (rep.pump_energy(BASELINE, t), rep.pump_energy(CANDIDATE, t, rep.policy)),
        ]
        cells = [f"{t:g}"]
        for a, b in pairs:
            cells.append(f"{a:.1f} / {b:.1f} ({paper_data.saving_percent(a, b):.0f} %)")
        lines.append(_row(cells, widths))
    if rep.supply == "constant":
        lines.append("Pumps in the loop (load sensing and others): --supply KIND or all")
    return "\n".join(lines)


def format_pump_shaft(reps: dict) -> str:
    """Table III at the pump shaft, per supply: eq. 33 and shaft energy of both set-ups
    (both cylinders), SMIMO's saving, the tracking indicators and the supply's extremes."""
    first = next(iter(reps.values()))
    n = _cylinders(first)
    widths = (22, 7, 22, 24, 29 + 16 * (n - 2), 13, 8)
    each = ", ".join(f"cyl {k + 1}" for k in range(n))
    lines = [
        f"Table III at the pump shaft, {_all(first)} [kJ]: 4-way / SMIMO (SMIMO saving); "
        f"tracking indicator [s] {each}",
        _row(
            (
                "supply",
                "t_f [s]",
                "eq. 33",
                "pump shaft",
                "indicator 4-way | SMIMO",
                "p_s [bar]",
                "sats",
            ),
            widths,
        ),
    ]
    for kind, rep in reps.items():
        for t in rep.t_fs:
            fw, sm = rep.case(BASELINE, t), rep.case(CANDIDATE, t, rep.policy)
            e = [sum(rep.energies(v, t, rep.policy)) for v in VALVES]
            shaft = [rep.pump_energy(v, t, rep.policy) for v in VALVES]
            ind = [[c["indicator_s"] for c in x["cylinders"]] for x in (fw, sm)]
            p_lo = min(x["supply"]["min_pressure_Pa"] for x in (fw, sm)) / 1e5
            p_hi = max(x["supply"]["max_pressure_Pa"] for x in (fw, sm)) / 1e5
            cells = (
                kind,
                f"{t:g}",
                f"{e[0]:.1f} / {e[1]:.1f} ({paper_data.saving_percent(*e):.0f} %)",
                f"{shaft[0]:.1f} / {shaft[1]:.1f} ({rep.pump_saving(t, rep.policy):.0f} %)",
                f"{_list(ind[0], '.4f')} | {_list(ind[1], '.4f')}",
                f"{p_lo:.0f}-{p_hi:.0f}",
                str(fw["command_saturations"] + sm["command_saturations"]),
            )
            lines.append(_row(cells, widths))
    return "\n".join(lines)


def format_policy_study(rep: Reproduction) -> str:
    """SMIMO under each split policy: tracking, eq. 33 and supply shaft energy, saving."""
    widths = (13, 7, 17, 17, 11, 10, 10)
    lines = [
        "Split policy study (SMIMO; saving vs 4-way of the same t_f)",
        _row(
            (
                "policy",
                "t_f [s]",
                "indicator [s]",
                "eq. 33 [kJ]",
                "saving [%]",
                "shaft [kJ]",
                "clips",
            ),
            widths,
        ),
    ]
    policies = sorted({c["policy"] for c in rep.cases if c["valve"] == CANDIDATE})
    for policy in policies:
        for t in rep.t_fs:
            case = rep.case(CANDIDATE, t, policy)
            ind = [c["indicator_s"] for c in case["cylinders"]]
            e = rep.energies(CANDIDATE, t, policy)
            lines.append(
                _row(
                    (
                        policy,
                        f"{t:g}",
                        f"{ind[0]:.4f}, {ind[1]:.4f}",
                        f"{e[0]:.1f} + {e[1]:.1f}",
                        f"{rep.savings(t, policy)[2]:.0f}",
                        f"{case['supply']['shaft_energy_kJ']:.1f}",
                        str(case["pressure_clips"]),
                    ),
                    widths,
                )
            )
    return "\n".join(lines)


def format_versus(reps: dict) -> str:
    """VDC beside another controller on the same station, each set-up at each ``t_f``:
    Table II's indicator and the largest error of each cylinder, eq. 33 and shaft energy of
    both cylinders, and the share of saturated commands."""
    names = list(reps)
    labels = [CONTROLLERS[n].label for n in names]
    first = reps[names[0]]
    title = (
        f"What VDC buys: {' against '.join(labels[::-1])} on the same station "
        f"({first.mode} mode, {first.supply} supply); per cylinder 1, 2: Table II's indicator "
        "and the largest error; both cylinders: eq. 33 and shaft energy; saturated commands"
    )
    widths = (7, 6, 12, 16, 16, 11, 10, 8)
    head = (
        "t_f [s]",
        "valve",
        "controller",
        "indicator [s]",
        "max error [mm]",
        "eq. 33 [kJ]",
        "shaft [kJ]",
        "sat. [%]",
    )
    lines = [title, _row(head, widths)]
    for t in first.t_fs:
        for valve in VALVES:
            for name, label in zip(names, labels):
                c = reps[name].case(valve, t, reps[name].policy)
                cyl = c["cylinders"]
                cells = (
                    f"{t:g}",
                    setup_for(valve).label,
                    label,
                    f"{cyl[0]['indicator_s']:.4f}, {cyl[1]['indicator_s']:.4f}",
                    f"{cyl[0]['max_error_mm']:.2f}, {cyl[1]['max_error_mm']:.2f}",
                    f"{cyl[0]['energy_kJ'] + cyl[1]['energy_kJ']:.1f}",
                    f"{c['supply']['shaft_energy_kJ']:.1f}",
                    f"{100 * c['saturated_fraction']:.2f}",
                )
                lines.append(_row(cells, widths))
    return "\n".join(lines)


def format_timing(rep: Reproduction) -> str:
    per_case = ", ".join(
        f"{setup_for(c['valve']).label}"
        + (f" {c['policy']}" if c["valve"] == CANDIDATE else "")
        + f" {c['t_f']:g} s: {c['wall_time_s']:.0f} s"
        for c in rep.cases
    )
    return (
        f"{len(rep.cases)} runs ({rep.mode} mode, payload {rep.payload_kg:g} kg) in "
        f"{rep.wall_time_s:.0f} s wall on {rep.jobs} processes; per case: {per_case}"
    )
