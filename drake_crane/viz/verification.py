"""Figures of a verified run: the whole-system bound, the VPFs and the balances."""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from drake_crane.verification.checks import Verification, segments, subsystem_terms, trapezoid
from drake_crane.viz.style import COLOURS, DPI


def _stem(v: Verification):
    c = v.results.config
    return f"{c.valve}_{c.mode}_{c.trajectory.stem()}"


def plot_bound(v: Verification):
    """The whole system's ``v(t)`` (eq. 30) against its bound (eq. 31): from each segment's
    quiet start ``t_0``, ``v(t_0) - int (dissipation - p_BCC1 + p_G)``; shaded: the pulses."""
    log, ok = v.log, v.log.valid
    names = list(log.flows.subsystems)
    total = sum(log.v(n) for n in names)
    drain = sum(log.dissipation(n) for n in names) - log["BCC1.p_driven"] + log["G.p_driving"]
    fig = Figure(figsize=(8, 4), layout="constrained")
    ax = fig.subplots()
    ax.plot(log.times[ok], total[ok], "k-", label="v(t), eq. 30")
    for k, seg in enumerate(segments(log.excitations, float(log.times[-1]))):
        inside = ok & (log.times >= seg.quiet) & (log.times <= seg.end)
        t = log.times[inside]
        if len(t) < 2:
            continue
        spent = np.concatenate([[0.0], np.cumsum(trapezoid(t, drain[inside]))])
        label = "v(t_0) - int (dissipation - p_BCC1 + p_G)" if k == 0 else None
        ax.plot(t, total[inside][0] - spent, "k--", label=label)
        if seg.quiet > seg.start:
            ax.axvspan(seg.start, seg.quiet, color="0.85", lw=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("accompanying function [J]")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.suptitle(f"{_stem(v)}: whole-system bound (eq. 31) per segment")
    return fig


def plot_vpfs(v: Verification):
    """The VPF at each VCP from both sides, each link's in its own colour (the lift's red,
    the tilt's blue, as the paper)."""
    log, ok = v.log, v.log.valid
    vcps = log.flows.vcps
    links = {vcp: (int(vcp[1:]) - 1) // 2 for vcp in vcps[1:-1]}
    colour = {v: COLOURS[k] if k < len(COLOURS) else f"C{k}" for v, k in links.items()}
    t = log.times[ok]
    rows = (len(vcps) + 1) // 2
    fig = Figure(figsize=(10, 2.2 * rows), layout="constrained")
    axes = fig.subplots(rows, 2, sharex=True)
    for ax, vcp in zip(axes.T.flat, vcps):
        ax.plot(t, log[f"{vcp}.p_driving"][ok], color=colour.get(vcp, "k"), label="driving side")
        ax.plot(t, log[f"{vcp}.p_driven"][ok], "k:", lw=1.0, label="driven side")
        ax.set_title(f"{vcp}: {log.flows.label(vcp)}", fontsize=9)
        ax.set_ylabel("p [W]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{_stem(v)}: virtual power flows (eq. 1)")
    return fig


def plot_balances(v: Verification):
    """Each subsystem's ``v(t) - v(0)`` against the integral of eq. 3's right-hand side."""
    log, ok = v.log, v.log.valid
    t, names = log.times[ok], list(log.flows.subsystems)
    fig = Figure(figsize=(8, 2 * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True)
    for ax, name in zip(axes, names):
        vs, diss, net, _ = (x[ok] for x in subsystem_terms(log, name))
        ax.plot(t, vs - vs[0], "k-", label="v(t) - v(0)")
        bound = np.concatenate([[0.0], np.cumsum(trapezoid(t, net - diss))])
        ax.plot(t, bound, "--", color="tab:red", label="int(sum p_driven - sum p_driving - diss)")
        ax.set_title(log.flows.labels[name], fontsize=9)
        ax.set_ylabel("[J]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{_stem(v)}: subsystem balances (eq. 3)")
    return fig


def write_plots(v: Verification, out: Path) -> list:
    """Save the three figures as PNGs in ``out``; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, plot in (("bound", plot_bound), ("vpf", plot_vpfs), ("balance", plot_balances)):
        fig = plot(v)
        paths.append(out / f"{_stem(v)}_{kind}.png")
        fig.savefig(paths[-1], dpi=DPI)
    return paths
