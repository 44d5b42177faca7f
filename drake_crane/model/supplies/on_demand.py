"""Pressure on demand: an electro-hydraulic pressure control whose setpoint the controller sets.

The controller's ``supply_pressure_demand`` (its highest required meter-in
pressure plus a margin) is held inside ``[0, hydraulics.supply_pressure]``
and reaches the compensator through a first-order lag; the pump is the
compensated pump of the other supplies.
"""

import dataclasses as dc

from drake_crane.config import positive
from drake_crane.model.scalar import clamp
from drake_crane.model.supplies.pump import (
    MPA,
    CompensatedPump,
    CompensatedSettings,
    LoadFollowingPump,
    check_margin,
)
from drake_crane.model.supplies.registry import register_supply


@dc.dataclass
class OnDemandConfig:
    """An electro-hydraulic pressure control whose setpoint comes from the controller.

    The setpoint (the controller's highest required meter-in pressure, plus
    the drop its valve needs for the required flow at 70 % opening, plus
    ``margin``) reaches the compensator through a first-order lag: the
    response of Rexroth's ED/ER controls was not found, so 50 ms is assumed,
    the fast end of electro-hydraulic displacement controls (Danfoss MCV111B:
    0.3 s full stroke, 2-3 Hz). The margin is the compensator's droop at full
    stroke (``compensator.band``), so that the pump delivers at least the
    demand at any flow.
    """

    margin: float = positive(1.25e6, "[D] the compensator's droop at full stroke")
    setpoint_time_constant: float = positive(
        0.05,
        "[D] ED/ER dynamics not found; fast end of EH controls (Danfoss MCV111B)",
    )


class OnDemandSupply(CompensatedPump):
    """States besides the pump's: the lagged setpoint ``p_sp`` [MPa], starting at the margin
    (the demand of a crane at rest with no load). Extra output ``setpoint``: ``[p_set]`` [Pa].
    """

    INPUTS = ("supply_flows", "pressure_setpoint")
    STATES = (*CompensatedPump.STATES, ("p_sp", MPA))
    SIGNALS = (("setpoint", 1),)

    def initial_setpoint_states(self) -> dict:
        return {"p_sp": self.params.on_demand.margin}

    def setpoint(self, x):
        return x["p_sp"]

    def setpoint_rates(self, x, inputs) -> dict:
        od = self.params.on_demand
        target = clamp(inputs["pressure_setpoint"][0], 0.0, self.h.supply_pressure)
        return {"p_sp": (target - x["p_sp"]) / od.setpoint_time_constant}

    def setpoint_rate(self, x, rates):
        return rates["p_sp"]

    def signals(self, x) -> list:
        return [x["p_sp"]]


@dc.dataclass
class OnDemand(CompensatedSettings):
    """The compensated pump with its setpoint from the controller, ``on_demand``
    (``supply: !OnDemand {...}``)."""

    name = "on_demand"
    on_demand: OnDemandConfig = dc.field(default_factory=OnDemandConfig)

    def validate(self, config):
        check_margin("supply.on_demand.margin", self.on_demand.margin, config.hydraulics)


@register_supply
class OnDemandPlugin(LoadFollowingPump):
    """The controller sets its pressure."""

    settings = OnDemand
    SYSTEM = OnDemandSupply
    takes_setpoint = True

    def setpoint_margin(self) -> float:
        return self.config.supply.on_demand.margin
