"""What a supply is: the system that sets the pressure at the valves' P ports.

A supply's ``system()`` is a Drake system named ``supply`` with the output
port ``supply_pressure`` [Pa] and, only where it needs them, the input ports
``supply_flows`` (2 per cylinder: each chamber's flow drawn from supply,
``[Q_sa, Q_sb]`` of each cylinder base to tip [m^3/s]), ``chamber_pressures``
(``[p_a, p_b]`` of each [Pa]), ``supply_openings`` (how far each chamber's
spool is open to supply [V]) and ``pressure_setpoint`` (1, from the controller's
``supply_pressure_demand``). The loop connects whichever it declares, feeds
``supply_pressure`` to every chamber pair and to the controller's transducer,
and logs every other output port as ``supply_<port>``. A dynamic supply keeps
its pressure as a state, so ``supply_pressure`` has no direct feedthrough.

A supply also says what the valve sections it feeds have (``valve_sections``):
load-holding checks and the port reliefs' setting, which the loop hands to
each chamber pair.
"""

SUPPLY_INPUTS = ("supply_flows", "chamber_pressures", "supply_openings", "pressure_setpoint")


class Supply:
    """A supply plug-in, built from the whole configuration."""

    settings = None  # its ``config.Settings`` dataclass, chosen as ``supply``
    kind = ""  # ``settings.name``, set by ``register_supply``
    takes_setpoint = False  # declares ``pressure_setpoint``: the controller computes its demand

    def __init__(self, config):
        self.config = config

    def system(self):
        raise NotImplementedError

    def valve_sections(self) -> dict:
        """``ChamberPair``'s ``load_holding`` and ``port_relief`` [Pa] on this supply.

        The ideal source feeds the paper's servo valves: no load-holding
        checks, port reliefs at supply pressure (unless
        ``hydraulics.port_relief_pressure`` sets them).
        """
        h = self.config.hydraulics
        return sections(False, h, h.supply_pressure)

    def validate(self) -> None:
        """Kind-specific rules (a ``ConfigError`` naming the field)."""

    def setpoint_margin(self) -> float:
        """What the controller adds to its demand for a supply that ``takes_setpoint`` [Pa]."""
        return 0.0

    def available_pressure(self, measured: float) -> float:
        """The highest supply pressure the controller may plan its required pressures for,
        given the transducer's ``measured`` reading.

        A supply that holds its pressure gives the reading itself (a drop is
        real and caps what the chambers can reach); one whose pressure rises
        on demand (load sensing, on demand) gives its cut-off instead.
        """
        return measured


def sections(load_holding: bool, hydraulics, port_relief: float) -> dict:
    """``valve_sections``' keywords: ``port_relief`` unless the configuration sets its own."""
    configured = hydraulics.port_relief_pressure
    return {
        "load_holding": load_holding,
        "port_relief": port_relief if configured is None else configured,
    }
