"""The shared pump supply: pump losses, relief valve, supply-line node, compensator, books.

Every law is written once over any scalar type (``scalar``) and compiled into
one block per supply (``CompiledSystem``), as the chamber pairs are. The
supply pressure ``p_s`` is a state of the line node

    (V_s / beta) dp_s/dt = Q_out - sum Q_S,i - Q_relief                (1)

(Hopsan's ``HydraulicVolume``), so ``supply_pressure`` depends on the state
alone and the loop has no algebraic loop. ``Q_S,i`` are the four chambers'
flows drawn from supply (signed: a chamber above ``p_s`` flows back).

Pump (McCandlish & Dorey, as in OpenHydraulics ``PCLSPump`` and
``MechanicalPumpLosses``, with ``D_r = D / 2 pi`` per radian), suction at the
tank (0):

    Q_out = eps D_r w - C_s D_r p / mu - (p / B)(V_r + (1 + eps) / 2) D_r w
    T     = (eps + C_f) D_r p + C_v mu D_r w,        P_shaft = T w

Books, each an exact integral (a state) in kJ:

    E_shaft = E_delivered + E_relief + E_volumetric + E_mechanical + E_stored

with ``E_delivered = int p_s sum Q_S,i`` (to the valves), ``E_relief =
int p_s Q_relief``, ``E_volumetric = int p_s (eps D_r w - Q_out)`` (slip and
compression), ``E_mechanical = int (T - eps D_r p_s) w`` (friction and drag)
and ``E_stored = V_s / (2 beta) (p_s^2 - p_s(0)^2)``, which follows from
(1) alone; the identity holds term by term, so a book that does not close
means the node and the flows it is fed disagree.
"""

import dataclasses as dc
import math

from pydrake import symbolic as sym

from drake_crane.config import (
    HydraulicsConfig,
    Range,
    Settings,
    cited,
    positive,
    ranged,
    require,
    section,
)
from drake_crane.model.compiled_system import CompiledSystem
from drake_crane.model.hydraulics import held_rate
from drake_crane.model.scalar import clamp, maximum, minimum, sqrt
from drake_crane.model.supplies.base import Supply, sections

MPA, LPS, KJ = 1e6, 1e-3, 1e3  # state scales: MPa, L/s, kJ (Drake's error control is absolute)
ENERGY_TERMS = ("shaft", "delivered", "relief", "volumetric", "mechanical", "stored")
PUMP_SIGNALS = ("displacement", "outlet_flow", "relief_flow", "shaft_power")
MIN_PRESSURE = 1.0e5  # [Pa] floor of p in the regulator inductance's sqrt(p_nom / p) (Hopsan: 1 Pa)


@dc.dataclass
class PumpConfig:
    """A swash-plate axial-piston pump at a set shaft speed, with its losses.

    Size: 100 cm^3/rev at 1500 rpm is 150 L/min, about the crane's peak demand
    of both cylinders at once plus a third (Rexroth A10VSO series 31 size-100
    class, n_max 2000 rpm). Losses: McCandlish & Dorey's model with the
    coefficients of OpenHydraulics' ``PCLSPump`` (``C_s``, ``V_r``, ``C_v``,
    ``C_f``) and its ``GenericOilSimple`` oil (``mu``, ``B``).
    """

    displacement: float = positive(
        100.0e-6,
        "[S] 100 cm^3/rev: 150 L/min at 1500 rpm (peak crane demand 114 L/min)",
    )
    speed_rpm: float = positive(1500.0, "[D] four-pole electric motor at 50 Hz")
    slip_coefficient: float = positive(1.8e-9, "[H] McCandlish-Dorey C_s (OpenHydraulics PCLSPump)")
    volume_ratio: float = positive(0.54, "[H] V_r")
    viscous_coefficient: float = positive(6.0e4, "[H] C_v")
    friction_coefficient: float = positive(
        0.007, "[H] C_f: Coulomb torque, a fraction of the full-stroke torque"
    )
    viscosity: float = positive(0.036, "[H] mu [Pa s] (OpenHydraulics GenericOilSimple)")
    loss_bulk_modulus: float = positive(1.74e9, "[H] B, the oil's, for the compression loss")


@dc.dataclass
class ReliefConfig:
    """A relief valve with a linear override characteristic and a lagged opening.

    ``Q = Q_rated min(y, s)`` with the static characteristic
    ``s = max(0, (p - p_cr) / dp_override)`` and the opening
    ``tau dy/dt = s - y`` (OpenHydraulics ``ReliefValve``: tau = 10 ms; Hopsan
    ``HydraulicPressureReliefValve``: tau = 10 ms): the opening lags, the
    flow never exceeds the characteristic, so it is zero below cracking. The
    fixed pump's relief cracks at ``hydraulics.supply_pressure`` and passes
    the pump's whole flow at 10 bar override; a variable pump's safety relief
    cracks ``safety_ratio`` above its setting (10 % above the compensator, the
    usual rule in Parker PV pump manuals). The valve sections' port reliefs
    on a pump supply are set ``port_ratio`` above this relief's cracking
    pressure (port and cross-port reliefs 10-20 % above the main relief:
    Eaton Vickers Industrial Hydraulics Manual's setting order).
    """

    override_pressure: float = positive(1.0e6, "[D] 10 bar from cracking to rated flow")
    rated_flow: float = positive(2.5e-3, "[D] the pump's 150 L/min")
    time_constant: float = positive(0.01, "[H] 10 ms (OpenHydraulics and Hopsan defaults)")
    safety_ratio: float = ranged(
        1.1,
        Range(1, low_open=True),
        "[S] variable pumps: relief 10 % above the compensator (Parker PV)",
    )
    port_ratio: float = ranged(
        1.1,
        Range(1, low_open=True),
        "[S] port reliefs 10 % above this relief (Eaton Vickers: 10-20 %)",
    )


@dc.dataclass
class CompensatorConfig:
    """Displacement control of a pressure-controlled pump (Hopsan's
    ``HydraulicPressureControlledPump``, P. Krus).

    ``Q_p / e = (1 + s/w_1) / ((L_p s + R_p)(1 + tau_v s))`` with
    ``e = p_set - p_s``: ``R_p = band / Q_max`` (the static droop from zero to
    full flow), ``L_p = tau R_p sqrt(p_nom / p_s)``. Hopsan's defaults
    (``q_max = 1.25e-3``, ``R_p = 1e9``, ``L_p = 7e7``, ``omega_p1 = 200``,
    ``tao_v = 1e-3``, ``t_p = 0.15``, ``t_m = 0.12``, ``p_nom = 7e6``) give the
    band of 12.5 bar and the 70 ms time constant used here. The stroke rate is
    limited to ``Q_max sqrt(p_s / p_nom) / t`` going up (``t_p``) and down
    (``t_m``).
    """

    band: float = positive(1.25e6, "[H] R_p q_max: 12.5 bar droop from zero to full flow")
    time_constant: float = positive(0.07, "[H] L_p / R_p at p_nom")
    nominal_pressure: float = positive(7.0e6, "[H] p_nom")
    lead_frequency: float = positive(200.0, "[H] omega_p1 [rad/s]")
    valve_time_constant: float = positive(1.0e-3, "[H] tao_v")
    stroke_up_time: float = positive(0.15, "[H] t_p")
    stroke_down_time: float = positive(0.12, "[H] t_m")


@dc.dataclass
class PumpSupplySettings(Settings):
    """What every pump supply has: a pump feeding a supply line of ``line_volume`` (2 L of
    hose and manifold, 1-5 L typical) at ``hydraulics.bulk_modulus``, its relief, and valve
    sections with ``load_holding_checks``: a load-holding check in each P port, so that no
    chamber flows back into the line. ``hydraulics.supply_pressure`` stays the setting: the
    fixed pump's relief cracking pressure, the compensator's setpoint, the LS and on-demand
    cut-off."""

    line_volume: float = positive(
        2.0e-3,
        "[D] 2 L of hose and manifold between pump and valves (1-5 L typical)",
    )
    load_holding_checks: bool = cited(
        True,
        "[S] pumps: a load-holding check in each section's P port (JCB, Caterpillar)",
    )
    pump: PumpConfig = section(
        PumpConfig,
        "[S] swash-plate pump, Rexroth A10VSO s31 size-100 class",
    )
    relief: ReliefConfig = section(
        ReliefConfig,
        "[H] linear override, lagged opening (OpenHydraulics ReliefValve, Hopsan)",
    )


@dc.dataclass
class CompensatedSettings(PumpSupplySettings):
    """A pressure-controlled variable pump: the pump supply and its ``compensator``."""

    compensator: CompensatorConfig = section(
        CompensatorConfig,
        "[H] Hopsan HydraulicPressureControlledPump (P. Krus) defaults",
    )


def check_margin(field: str, margin: float, hydraulics) -> None:
    """A pump that follows the load holds ``margin`` above it, below its cut-off."""
    cutoff = hydraulics.supply_pressure
    require(
        margin < cutoff,
        field,
        margin,
        f"< hydraulics.supply_pressure = {cutoff:g} Pa (the cut-off)",
    )


def shaft_speed(pump: PumpConfig) -> float:
    """``w`` [rad/s] of the configured shaft speed."""
    return 2 * math.pi * pump.speed_rpm / 60.0


def max_geometric_flow(pump: PumpConfig) -> float:
    """``D_r w`` [m^3/s]: the full-stroke flow without losses."""
    return pump.displacement / (2 * math.pi) * shaft_speed(pump)


def outlet_flow(eps, p, pump: PumpConfig):
    """``Q_out`` [m^3/s] at displacement fraction ``eps`` and pressure rise ``p``."""
    d_r, w = pump.displacement / (2 * math.pi), shaft_speed(pump)
    slip = pump.slip_coefficient * d_r * p / pump.viscosity
    compression = p / pump.loss_bulk_modulus * (pump.volume_ratio + (1 + eps) / 2) * d_r * w
    return eps * d_r * w - slip - compression


def shaft_torque(eps, p, pump: PumpConfig):
    """``T`` [N m]: the ideal ``eps D_r p``, Coulomb ``C_f D_r p`` and viscous ``C_v mu D_r w``."""
    d_r, w = pump.displacement / (2 * math.pi), shaft_speed(pump)
    return (eps + pump.friction_coefficient) * d_r * p + pump.viscous_coefficient * (
        pump.viscosity * d_r * w
    )


def relief_target(p, cracking, relief: ReliefConfig):
    """The relief's steady opening ``max(0, (p - p_cr) / dp_override)`` (1 at rated flow)."""
    return maximum((p - cracking) / relief.override_pressure, 0.0)


def relief_flow(opening, p, cracking, relief: ReliefConfig):
    """``Q_relief = Q_rated min(y, max(0, (p - p_cr) / dp_override))`` [m^3/s].

    The static characteristic (zero below cracking, linear in the pressure
    above it, rated flow at the override: OpenHydraulics ``ReliefValve``'s
    steady position, Hopsan ``HydraulicPressureReliefValve``'s ``k_cs``) is
    reached no faster than the lagged opening ``y`` allows (their 10 ms
    first-order lag). Above the characteristic the flow follows it at once:
    a lag on closing too would let the relief drain the line below its
    cracking pressure, where the valve passes nothing (the fixed pump's 2 L
    line, its demand stepping from none to 130 L/min, would fall to 134 bar).
    """
    return relief.rated_flow * minimum(opening, relief_target(p, cracking, relief))


def compensator_rates(q, r, p_set, dp_set, p, dp, q_max, c: CompensatorConfig):
    """``dQ/dt, dr/dt`` of the pressure-controlled displacement (Hopsan, P. Krus).

    ``Q`` is the geometric flow ``eps D_r w`` and ``r = tau_v dQ/dt`` the
    control valve's state. With ``e = p_set - p``:
    ``L tau_v Q'' + (L + R tau_v) Q' + R Q = e + e' / w_1``; ``Q`` stays in
    ``[0, Q_max]``. Its rate is limited by the stroke times: destroking, by
    Hopsan's ``Q_max sqrt(p / p_nom) / t_m`` (the control piston works on pump
    pressure); stroking up, by ``Q_max / t_p`` at any pressure, since a spring
    swivels the pump to full displacement (Rexroth A10VSO: basic position
    ``V_g max`` when depressurised).
    """
    resistance = c.band / q_max
    inductance = c.time_constant * resistance * sqrt(c.nominal_pressure / maximum(p, MIN_PRESSURE))
    tau = c.valve_time_constant
    e, de = p_set - p, dp_set - dp
    dr = (
        e + de / c.lead_frequency - resistance * q - (inductance + resistance * tau) * r / tau
    ) / (inductance)
    down = q_max * sqrt(maximum(p, 0.0) / c.nominal_pressure) / c.stroke_down_time
    rate = clamp(r / tau, -down, q_max / c.stroke_up_time)
    return held_rate(q, rate, 0.0, q_max), dr


def bisect(f, lo, hi, iterations=200):
    """The root of the increasing or decreasing ``f`` on ``[lo, hi]`` (a sign change)."""
    f_lo = f(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if (f(mid) > 0) == (f_lo > 0):
            lo, f_lo = mid, f(mid)
        else:
            hi = mid
    return 0.5 * (lo + hi)


def compensated_pressure(p_set, demand, pump: PumpConfig, c: CompensatorConfig):
    """Steady ``p_s`` of a compensated pump delivering ``demand``: ``Q = (p_set - p) / R``
    and ``Q_out(Q / Q_max, p) = demand``."""
    q_max = max_geometric_flow(pump)
    resistance = c.band / q_max

    def excess(p):
        q = (p_set - p) / resistance
        return outlet_flow(q / q_max, p, pump) - demand

    return bisect(excess, 0.0, p_set)


class PumpSupply(CompiledSystem):
    """A pump feeding the supply line (1), with its relief valve and its books.

    Subclasses give the relief's cracking pressure (``relief_cracking``) and
    the displacement law: ``INPUTS`` (its input ports' names: every chamber's value, or
    ``pressure_setpoint``'s one), the extra
    ``STATES`` (name, scale), ``initial()`` (physical initial values of
    ``p_s``, ``relief`` and the extra states), ``displacement(x)`` and
    ``rates(x, dp_s, inputs)``, and ``signals(x)`` for an extra output port.

    Output ports, all functions of the state: ``supply_pressure`` [Pa],
    ``pump`` ``PUMP_SIGNALS`` (displacement fraction, outlet and relief flow
    [m^3/s], shaft power [W]) and ``energy`` ``ENERGY_TERMS`` [J].
    """

    INPUTS = ("supply_flows",)
    STATES = ()
    SIGNALS = ()  # (port name, size) of the subclass's extra output, if any

    def __init__(self, hydraulics: HydraulicsConfig, params: PumpSupplySettings, chambers=4):
        """``chambers``: how many chambers it feeds (two per cylinder)."""
        self.h, self.params = hydraulics, params
        self.cracking = self.relief_cracking(hydraulics, params)
        self.capacitance = params.line_volume / hydraulics.bulk_modulus
        self.q_max = max_geometric_flow(params.pump)
        self.x0 = self.initial()
        names = ("p_s", "relief", *(n for n, _ in self.STATES))
        scales = {"p_s": MPA, "relief": 1.0, **dict(self.STATES)}
        z = sym.MakeVectorVariable(len(names) + len(ENERGY_TERMS) - 1, "z")
        sizes = {port: 1 if port == "pressure_setpoint" else chambers for port in self.INPUTS}
        inputs = {port: list(sym.MakeVectorVariable(n, port)) for port, n in sizes.items()}
        x = {n: self.x0[n] + scales[n] * z[k] for k, n in enumerate(names)}
        rates, outputs = self._laws(x, inputs)
        rates = [rates[n] / scales[n] for n in names] + [e / KJ for e in rates["energy"]]
        energies = [z[len(names) + k] * KJ for k in range(len(ENERGY_TERMS) - 1)]
        p_s, p0 = x["p_s"], self.x0["p_s"]
        energies.append(0.5 * self.capacitance * (p_s * p_s - p0 * p0))  # E_stored, from (1)
        ports = [("supply_pressure", [p_s]), ("pump", outputs), ("energy", energies)]
        ports += [(name, self.signals(x)) for name, _ in self.SIGNALS]
        super().__init__(
            "supply",
            list(z),
            list(inputs.items()),
            rates,
            ports,
            state_only=[name for name, _ in ports],  # every output reads the state alone
            # p_s = p_s(0) + MPA z_0: the pairs read it at every stage, through C++
            affine_outputs=["supply_pressure"],
        )

    def _laws(self, x, inputs):
        pump, relief = self.params.pump, self.params.relief
        w = shaft_speed(pump)
        p_s = x["p_s"]
        eps = self.displacement(x)
        q_out = outlet_flow(eps, p_s, pump)
        q_relief = relief_flow(x["relief"], p_s, self.cracking, relief)
        demand = sum(inputs["supply_flows"])
        dp_s = (q_out - demand - q_relief) / self.capacitance  # (1)
        torque = shaft_torque(eps, p_s, pump)
        rates = {
            "p_s": dp_s,
            "relief": (relief_target(p_s, self.cracking, relief) - x["relief"])
            / relief.time_constant,
            **self.rates(x, dp_s, inputs),
        }
        rates["energy"] = [
            torque * w,
            p_s * demand,
            p_s * q_relief,
            p_s * (eps * self.q_max - q_out),
            (torque - eps * pump.displacement / (2 * math.pi) * p_s) * w,
        ]
        return rates, [eps, q_out, q_relief, torque * w]

    @staticmethod
    def relief_cracking(hydraulics: HydraulicsConfig, params: PumpSupplySettings) -> float:
        """The line relief's cracking pressure [Pa]."""
        raise NotImplementedError

    def initial(self) -> dict:
        raise NotImplementedError

    def displacement(self, x):
        raise NotImplementedError

    def rates(self, x, dp_s, inputs) -> dict:
        return {}

    def signals(self, x) -> list:
        return []


class CompensatedPump(PumpSupply):
    """A variable pump whose compensator holds ``p_s`` at a setpoint ``p_set(x)``.

    States: the geometric flow ``Q`` and the control valve's ``r`` (both
    L/s), besides the subclass's own. Its safety relief cracks
    ``relief.safety_ratio`` above ``hydraulics.supply_pressure``.
    """

    STATES = (("flow", LPS), ("valve", LPS))

    @staticmethod
    def relief_cracking(hydraulics: HydraulicsConfig, params: PumpSupplySettings) -> float:
        return params.relief.safety_ratio * hydraulics.supply_pressure

    def initial(self) -> dict:
        """At rest: no demand, the setpoint at its initial value, the relief shut."""
        x0 = self.initial_setpoint_states()
        p_set = self.setpoint(x0)
        p_s = compensated_pressure(p_set, 0.0, self.params.pump, self.params.compensator)
        flow = (p_set - p_s) / (self.params.compensator.band / self.q_max)
        return {"p_s": p_s, "relief": 0.0, "flow": flow, "valve": 0.0, **x0}

    def displacement(self, x):
        return x["flow"] / self.q_max

    def rates(self, x, dp_s, inputs) -> dict:
        own = self.setpoint_rates(x, inputs)
        p_set, dp_set = self.setpoint(x), self.setpoint_rate(x, own)
        c = self.params.compensator
        dq, dr = compensator_rates(
            x["flow"], x["valve"], p_set, dp_set, x["p_s"], dp_s, self.q_max, c
        )
        return {"flow": dq, "valve": dr, **own}

    def initial_setpoint_states(self) -> dict:
        return {}

    def setpoint(self, x):
        """``p_set`` from the state ``x`` (physical units)."""
        raise NotImplementedError

    def setpoint_rate(self, x, rates):
        """``dp_set/dt``, given the setpoint states' ``rates``."""
        return 0.0

    def setpoint_rates(self, x, inputs) -> dict:
        """Rates of the subclass's own setpoint states."""
        return {}


class Pump(Supply):
    """A pump supply plug-in: the ``SYSTEM`` (a ``PumpSupply``) built from the configuration.

    Its valve sections are those of a load-sensing or pressure-compensated
    sectional valve: a load-holding check in each P port
    (``load_holding_checks``) and port reliefs ``relief.port_ratio``
    above the line relief's cracking pressure, so that they never crack
    while the line relief holds the line.
    """

    SYSTEM = PumpSupply

    def system(self):
        chambers = 2 * len(self.config.cylinders())
        return self.SYSTEM(self.config.hydraulics, self.config.supply, chambers)  # its settings

    def valve_sections(self) -> dict:
        h, s = self.config.hydraulics, self.config.supply
        port = s.relief.port_ratio * self.SYSTEM.relief_cracking(h, s)
        return sections(s.load_holding_checks, h, port)


class LoadFollowingPump(Pump):
    """A pump whose pressure rises on demand (load sensing, on demand): the controller may
    plan its required pressures for the cut-off, not for the reading."""

    def available_pressure(self, measured):
        return self.config.hydraulics.supply_pressure  # the cut-off
