"""Typed parameters of the pump supplies (``supply:`` in the configuration).

Every default is sourced; the sources are named where each field is defined.
All values are SI (m^3, Pa, s, rad/s).
"""

import dataclasses as dc


@dc.dataclass
class PumpConfig:
    """A swash-plate axial-piston pump at a set shaft speed, with its losses.

    Size: 100 cm^3/rev at 1500 rpm is 150 L/min, about the crane's peak demand
    of both cylinders at once plus a third (Rexroth A10VSO series 31 size-100
    class, n_max 2000 rpm). Losses: McCandlish & Dorey's model with the
    coefficients of OpenHydraulics' ``PCLSPump`` (``C_s``, ``V_r``, ``C_v``,
    ``C_f``) and its ``GenericOilSimple`` oil (``mu``, ``B``).
    """

    displacement: float = 100.0e-6  # [m^3/rev]
    speed_rpm: float = 1500.0  # four-pole electric motor at 50 Hz
    slip_coefficient: float = 1.8e-9  # C_s, laminar slip
    volume_ratio: float = 0.54  # V_r, dead volume over displacement (compression loss)
    viscous_coefficient: float = 6.0e4  # C_v, viscous drag torque
    friction_coefficient: float = 0.007  # C_f, Coulomb torque, fraction of full-stroke torque
    viscosity: float = 0.036  # mu [Pa s]
    loss_bulk_modulus: float = 1.74e9  # B [Pa], the oil's, for the compression loss only


@dc.dataclass
class ReliefConfig:
    """A relief valve with a linear override characteristic and a lagged opening.

    ``Q = Q_rated y``, ``tau dy/dt = max(0, (p - p_cr) / dp_override) - y``
    (OpenHydraulics ``ReliefValve``: tau = 10 ms; Hopsan
    ``HydraulicPressureReliefValve``: tau = 10 ms). The fixed pump's relief
    cracks at ``hydraulics.supply_pressure`` and passes the pump's whole flow
    at 10 bar override; a variable pump's safety relief cracks
    ``safety_ratio`` above its setting (10 % above the compensator, the usual
    rule in Parker PV pump manuals).
    """

    override_pressure: float = 1.0e6  # [Pa] pressure rise from cracking to rated flow
    rated_flow: float = 2.5e-3  # [m^3/s] 150 L/min
    time_constant: float = 0.01  # [s]
    safety_ratio: float = 1.1  # cracking / setting, variable-displacement pumps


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

    band: float = 1.25e6  # [Pa] R_p q_max
    time_constant: float = 0.07  # [s] L_p / R_p at p_nom
    nominal_pressure: float = 7.0e6  # [Pa] p_nom
    lead_frequency: float = 200.0  # [rad/s] omega_p1
    valve_time_constant: float = 1.0e-3  # [s] tau_v, the control valve
    stroke_up_time: float = 0.15  # [s] t_p, zero to full displacement
    stroke_down_time: float = 0.12  # [s] t_m, full to zero


@dc.dataclass
class LoadSensingConfig:
    """The LS network: shuttles pick the highest work-port pressure among the
    sections open to supply; the LS line lags it; the pump holds ``margin`` above it.

    ``tau dp_LS/dt = p_LS,raw - p_LS`` with ``tau = V / (beta K_c)``: Hopsan's
    "Load Sensing System" example (0.1 L through ``K_c = 1e-11`` at 1 GPa) gives
    10 ms. Margin: 20 bar, the middle of published LS settings (14-30 bar:
    Goodheart-Willcox, Hydraulic Systems for Mobile Equipment; Oilgear XD5).
    A section signals while it passes more than ``min_flow`` either way (the
    spool past its overlap).
    """

    margin: float = 2.0e6  # [Pa]
    line_time_constant: float = 0.01  # [s]
    min_flow: float = 1.0e-6  # [m^3/s] 0.06 L/min


@dc.dataclass
class OnDemandConfig:
    """An electro-hydraulic pressure control whose setpoint comes from the controller.

    The setpoint (the controller's highest required meter-in pressure plus
    ``margin``) reaches the compensator through a first-order lag: the
    response of Rexroth's ED/ER controls was not found, so 50 ms is assumed,
    the fast end of electro-hydraulic displacement controls (Danfoss MCV111B:
    0.3 s full stroke, 2-3 Hz).
    """

    margin: float = 2.0e6  # [Pa]
    setpoint_time_constant: float = 0.05  # [s]


@dc.dataclass
class SupplyParameters:
    """Everything a pump supply needs besides ``hydraulics``.

    ``line_volume``: the supply line between pump and valves, with
    ``hydraulics.bulk_modulus`` (2 L of hose and manifold; 1-5 L typical).
    """

    line_volume: float = 2.0e-3  # [m^3]
    pump: PumpConfig = dc.field(default_factory=PumpConfig)
    relief: ReliefConfig = dc.field(default_factory=ReliefConfig)
    compensator: CompensatorConfig = dc.field(default_factory=CompensatorConfig)
    load_sensing: LoadSensingConfig = dc.field(default_factory=LoadSensingConfig)
    on_demand: OnDemandConfig = dc.field(default_factory=OnDemandConfig)
