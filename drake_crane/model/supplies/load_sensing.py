"""A load-sensing (LS) pump: the compensator holds a margin above the highest load pressure.

Shuttle network (Hopsan's lossless ``HydraulicShuttleValve``): the LS signal
is the highest pressure among the chambers whose spool is open to supply by
more than ``min_opening`` (the spool's LS drilling reaches its work port);
with none open the LS line vents to the tank (0). For SMIMO these are the
meter-in chambers, for a 4-way valve its load port on the supply side. An
open spool signals whether its load-holding check passes flow or not: a
section opened against a load above the line raises the pump to it. The LS
line lags the signal (``tau_LS``), and ``p_set = min(p_LS + margin,
p_cutoff)`` with the cut-off at ``hydraulics.supply_pressure``.
"""

import dataclasses as dc

from drake_crane.config import cited, non_negative, positive
from drake_crane.model.scalar import maximum, minimum, where
from drake_crane.model.supplies.pump import (
    MPA,
    CompensatedPump,
    CompensatedSettings,
    LoadFollowingPump,
    check_margin,
)
from drake_crane.model.supplies.registry import register_supply


@dc.dataclass
class LoadSensingConfig:
    """The LS network: shuttles pick the highest work-port pressure among the
    sections open to supply; the LS line lags it; the pump holds ``margin`` above it.

    ``tau dp_LS/dt = p_LS,raw - p_LS`` with ``tau = V / (beta K_c)``: Hopsan's
    "Load Sensing System" example (0.1 L through ``K_c = 1e-11`` at 1 GPa) gives
    10 ms. Margin: 20 bar, the middle of published LS settings (14-30 bar:
    Goodheart-Willcox, Hydraulic Systems for Mobile Equipment; Oilgear XD5).
    A section signals while its spool is open to supply by more than
    ``min_opening`` (0.1 % of the +-10 V stroke: the servo valves are
    critically lapped; at the 20 bar margin the lift's meter-in valve then
    passes 0.055 L/min), whether its load-holding check passes flow or not;
    ``sense_all`` puts a shuttle on every chamber instead, open or not, so
    that the pump never falls below a loaded chamber.
    """

    margin: float = positive(2.0e6, "[S] 20 bar; published LS settings 14-30 bar")
    line_time_constant: float = positive(
        0.01,
        "[H] Hopsan's LS example: 0.1 L through K_c = 1e-11 at 1 GPa",
    )
    min_opening: float = non_negative(
        0.01,
        "[D] a section signals while its spool is open to supply > 0.01 V",
    )
    sense_all: bool = cited(False, "[D] true: shuttles on every chamber, open or not")


def load_signal(openings, pressures, min_opening):
    """``p_LS,raw``: the highest pressure of the chambers open to supply by more than
    ``min_opening``."""
    signal = 0.0
    for s, p in zip(openings, pressures):
        signal = maximum(signal, where(s > min_opening, p, 0.0))
    return signal


class LoadSensingSupply(CompensatedPump):
    """States besides the pump's: the LS line pressure ``p_LS`` [MPa].

    Extra output ``load_sensing``: ``[p_LS, p_set]`` [Pa].
    """

    INPUTS = ("supply_flows", "chamber_pressures", "supply_openings")
    STATES = (*CompensatedPump.STATES, ("p_ls", MPA))
    SIGNALS = (("load_sensing", 2),)

    def initial_setpoint_states(self) -> dict:
        return {"p_ls": 0.0}

    def setpoint(self, x):
        ls = self.params.load_sensing
        return minimum(x["p_ls"] + ls.margin, self.h.supply_pressure)

    def setpoint_rates(self, x, inputs) -> dict:
        ls = self.params.load_sensing
        pressures = inputs["chamber_pressures"]
        if ls.sense_all:
            raw = load_signal([1.0] * len(pressures), pressures, 0.0)
        else:
            raw = load_signal(inputs["supply_openings"], pressures, ls.min_opening)
        return {"p_ls": (raw - x["p_ls"]) / ls.line_time_constant}

    def setpoint_rate(self, x, rates):
        below = x["p_ls"] + self.params.load_sensing.margin < self.h.supply_pressure
        return where(below, rates["p_ls"], 0.0)

    def signals(self, x) -> list:
        return [x["p_ls"], self.setpoint(x)]


@dc.dataclass
class LoadSensing(CompensatedSettings):
    """A load-sensing pump: the compensated pump and its LS network, ``load_sensing``
    (``supply: !LoadSensing {load_sensing: {margin: 3.0e+6}}``)."""

    name = "load_sensing"
    load_sensing: LoadSensingConfig = dc.field(default_factory=LoadSensingConfig)

    def validate(self, config):
        check_margin("supply.load_sensing.margin", self.load_sensing.margin, config.hydraulics)


@register_supply
class LoadSensingPlugin(LoadFollowingPump):
    settings = LoadSensing
    SYSTEM = LoadSensingSupply
