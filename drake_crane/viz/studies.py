"""Figures of the design studies: the energy-tracking fronts and the Monte Carlo histograms."""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter

from drake_crane.viz.style import COLOURS, DPI, REFERENCE


def pareto_figure(report, points) -> Figure:
    """One panel per ``t_f``: every healthy case (grey), the non-dominated set (red) and the
    paper's tuning (black star), eq. 33 energy against the worst cylinder's indicator."""
    panels = report["t_f"]
    fig = Figure(figsize=(4.2 * len(panels), 3.8), dpi=DPI, layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, entry in zip(axes, panels):
        cloud = points[entry["t_f"]]
        ax.scatter(cloud[:, 1] * 1e3, cloud[:, 0], s=6, color="0.7", label="healthy cases")
        front = entry["front"]
        if front:
            front = sorted(front, key=lambda f: f["indicator_s"])
            ind = [f["indicator_s"] * 1e3 for f in front]
            energy = [f["energy_kJ"] for f in front]
            ax.step(ind, energy, where="post", color=COLOURS[0], lw=1)
            ax.plot(ind, energy, "o", ms=3.5, color=COLOURS[0], label="non-dominated")
        paper = entry["paper"]
        verdict = "on the front" if paper["on_front"] else f"eps = {paper['epsilon']:.3f}"
        ax.plot(
            paper["indicator_s"] * 1e3,
            paper["energy_kJ"],
            "*",
            ms=12,
            color=REFERENCE,
            label=f"paper's tuning ({verdict})",
        )
        ax.set_xscale("log")  # the front spans a few ms, the detuned cases tens
        ax.xaxis.set_major_formatter(LogFormatter(labelOnlyBase=False))
        ax.xaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(1, 0.5)))
        ax.set_xlabel("worst indicator |dx_max|/|v_max| [ms]")
        ax.set_ylabel("eq. 33 energy [kJ]")
        ax.set_title(
            f"t_f = {entry['t_f']:g} s: {entry['healthy']} healthy of {entry['cases']}",
            fontsize=9,
        )
        ax.legend(fontsize=7)
    fig.suptitle(f"Energy against tracking, SMIMO ({report['engine']} engine)", fontsize=10)
    return fig


def monte_carlo_figure(report, indicator_s, energy_kJ) -> Figure:
    """Histograms of the worst cylinder's indicator and of the eq. 33 energy over the healthy
    runs, with the nominal run (black) and the 5th, 50th and 95th percentiles (dashed)."""
    fig = Figure(figsize=(9.0, 3.6), dpi=DPI, layout="constrained")
    axes = fig.subplots(1, 2)
    nominal = report["nominal"]
    for ax, values, key, label, colour in (
        (axes[0], np.asarray(indicator_s) * 1e3, "indicator_s", "worst indicator [ms]", COLOURS[0]),
        (axes[1], np.asarray(energy_kJ), "energy_kJ", "eq. 33 energy [kJ]", COLOURS[1]),
    ):
        scale = 1e3 if key == "indicator_s" else 1.0
        if len(values):
            ax.hist(values, bins=min(40, max(5, len(values) // 10)), color=colour, alpha=0.7)
        for q, v in report["percentiles"][key].items():
            ax.axvline(v * scale, color="0.3", ls="--", lw=0.8)
            ax.annotate(q, (v * scale, 1), xycoords=("data", "axes fraction"), fontsize=7)
        ax.axvline(nominal[key] * scale, color=REFERENCE, lw=1.5, label="nominal")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.legend(fontsize=7)
    fig.suptitle(
        f"Monte Carlo, {report['cases']} runs: {100 * report['healthy_share']:.1f} % healthy "
        f"({report['engine']} engine)",
        fontsize=10,
    )
    return fig
