"""The Bode diagram of a held pose: each valve command to its own piston's velocity."""

import numpy as np
from matplotlib.figure import Figure

from drake_crane.control.setups import setup_for
from drake_crane.studies.linearize import FREQUENCIES_HZ, Linearization
from drake_crane.viz.style import COLOURS

STYLES = ("-", "--")  # a cylinder's first and second command


def bode_figure(lin: Linearization, frequencies_hz=FREQUENCIES_HZ) -> Figure:
    """Magnitude [dB re 1 (m/s)/V] and phase [deg] of ``lin.velocity_response``, with each
    cylinder's hydraulic natural frequency (the other joint held) marked."""
    response = lin.velocity_response(frequencies_hz)
    fig = Figure(figsize=(7.5, 6.0), layout="constrained")
    magnitude, phase = fig.subplots(2, 1, sharex=True)
    per = len(response) // len(lin.modes)
    for j, (name, g) in enumerate(response.items()):
        style = dict(color=COLOURS[(j // per) % len(COLOURS)], linestyle=STYLES[j % per])
        magnitude.semilogx(frequencies_hz, 20 * np.log10(np.abs(g)), label=name, **style)
        phase.semilogx(frequencies_hz, np.degrees(np.unwrap(np.angle(g))), **style)
    for k, mode in enumerate(lin.modes):
        for ax in (magnitude, phase):
            ax.axvline(mode.natural_frequency_hz, color=COLOURS[k % len(COLOURS)], lw=0.8, ls=":")
    c = lin.config
    magnitude.set_title(
        f"valve command to piston velocity: {setup_for(c.valve).label}, {c.mode}, "
        f"payload {c.payload_kg:g} kg\nheld at q = ({lin.q[0]:.3f}, {lin.q[1]:.3f}) rad"
    )
    magnitude.set_ylabel("magnitude [dB re 1 (m/s)/V]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz] (dotted: natural frequencies, the other joint held)")
    magnitude.legend()
    for ax in (magnitude, phase):
        ax.grid(True, which="both", alpha=0.3)
    return fig
