"""A load-sensing (LS) pump: the compensator holds a margin above the highest load pressure.

Shuttle network (Hopsan's lossless ``HydraulicShuttleValve``): the LS signal
is the highest pressure among the chambers whose valve is open to supply
(``|Q_S,i| > min_flow``); with none open the LS line vents to the tank (0).
For SMIMO these are the meter-in chambers, for a 4-way valve its load port
on the supply side. The LS line lags it (``tau_LS``), and
``p_set = min(p_LS + margin, p_cutoff)`` with the cut-off at
``hydraulics.supply_pressure``.
"""

from drake_crane.model.scalar import maximum, minimum, where
from drake_crane.model.supplies.base import Supply
from drake_crane.model.supplies.pump import MPA, CompensatedPump
from drake_crane.model.supplies.registry import register_supply


def load_signal(flows, pressures, min_flow):
    """``p_LS,raw``: the highest pressure of the chambers passing more than ``min_flow``."""
    signal = 0.0
    for q, p in zip(flows, pressures):
        signal = maximum(signal, where(abs(q) > min_flow, p, 0.0))
    return signal


class LoadSensingSupply(CompensatedPump):
    """States besides the pump's: the LS line pressure ``p_LS`` [MPa].

    Extra output ``load_sensing``: ``[p_LS, p_set]`` [Pa].
    """

    INPUTS = (("supply_flows", 4), ("chamber_pressures", 4))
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
            raw = load_signal(inputs["supply_flows"], pressures, ls.min_flow)
        return {"p_ls": (raw - x["p_ls"]) / ls.line_time_constant}

    def setpoint_rate(self, x, rates):
        below = x["p_ls"] + self.params.load_sensing.margin < self.h.supply_pressure
        return where(below, rates["p_ls"], 0.0)

    def signals(self, x) -> list:
        return [x["p_ls"], self.setpoint(x)]


@register_supply
class LoadSensing(Supply):
    """``supply: {kind: load_sensing}``"""

    kind = "load_sensing"

    def system(self):
        return LoadSensingSupply(self.config.hydraulics, self.config.supply)

    def available_pressure(self, measured):
        return self.config.hydraulics.supply_pressure  # the cut-off: it rises on demand
