"""Figures in the paper's layout and colours (cylinder 1 red, 2 blue, references black)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from drake_crane.config import CYLINDERS  # noqa: E402
from drake_crane.loop.metrics import tracking_error  # noqa: E402
from drake_crane.loop.run import Results  # noqa: E402

COLOURS = ("tab:red", "tab:blue")


def plot_run(results: Results, path):
    """Piston errors, velocities and valve commands (Figs. 5-7), and pressures (Figs. 8-10)."""
    t = results.times
    logs = results.logs
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for k, name in enumerate(CYLINDERS):
        c = COLOURS[k]
        axes[0].plot(
            t, tracking_error(results, k) * 1e3, color=c, label=f"cylinder {k + 1} ({name})"
        )
        axes[1].plot(t, logs[f"{name}_piston"][1], color=c, label=f"cylinder {k + 1}")
        axes[1].plot(t, logs["desired"][2 + k], "k--", lw=0.8)
        valve = logs["valve"]
        per = valve.shape[0] // 2
        for j in range(per):
            style = "-" if j == 0 else ":"
            label = f"cyl {k + 1} valve {'ab'[j]}" if per == 2 else f"cyl {k + 1}"
            axes[2].plot(t, valve[per * k + j], color=c, ls=style, label=label)
        p = logs[f"{name}_pressures"] / 1e6
        axes[3].plot(t, p[0], color=c, label=f"cyl {k + 1} p_a")
        axes[3].plot(t, p[1], color=c, ls=":", label=f"cyl {k + 1} p_b")
        if results.config.valve == "smimo":
            ctrl = logs["control"]
            base = (4 if per == 2 else 2) + 8 * k
            axes[3].plot(t, ctrl[base + 4] / 1e6, "k-", lw=0.6)
            axes[3].plot(t, ctrl[base + 5] / 1e6, "k:", lw=0.6)
    axes[0].set_ylabel("position error [mm]")
    axes[1].set_ylabel("piston velocity [m/s]")
    axes[2].set_ylabel("valve command [V]")
    axes[3].set_ylabel("chamber pressure [MPa]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    c = results.config
    fig.suptitle(f"{c.valve} VDC, {c.mode} mode, t_f = {c.trajectory.t_f:g} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
