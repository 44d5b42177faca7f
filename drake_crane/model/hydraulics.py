"""Valve orifices and chamber pressure dynamics (paper eqs. 6-13), compiled.

The model functions are written once over any scalar type (``scalar``).
``SmimoChamberPair`` (two 3-way valves, eqs. 7-8) and ``FourWayCylinder``
(one 4-way valve) evaluate them once on Drake symbolic variables and run the
expressions as generated numba code (``CompiledSystem``), with their state in
a C++ integrator. Pressure states are in MPa, so that Drake's absolute error
control weighs them like the mechanical states. Each chamber is held inside
``[p_return, p_port_relief]``: below, an anti-cavitation make-up check valve
from the return line holds it; above, a port relief valve (at supply pressure
for the paper's ideal source, above the line's relief on a pump: the
supply's ``valve_sections``). The time each spends acting is integrated,
never silently dropped.

Valve sections on a pump have a load-holding check between the pump gallery
and each spool's P port (``load_holding``): a chamber above the supply line
cannot flow back into it, as a spring-loaded non-return valve across the
pressure feed from the parallel gallery (JCB 217 service manual 9803/3280,
section E, "Load Hold Check Valves"; Caterpillar 308C CR systems operation,
"Check Valve (Load)").
"""

import math

from pydrake import symbolic as sym

from drake_crane.config import CylinderConfig, HydraulicsConfig
from drake_crane.model.compiled_system import CompiledSystem
from drake_crane.model.scalar import clamp, maximum, minimum, sqrt, where

MPA = 1e6


def orifice_root(dp, dp_laminar):
    """The signed square root ``v(dp)`` of eq. 9, with a laminar blend near zero.

    Above ``dp_laminar`` this is exactly ``sign(dp) sqrt(|dp|)``. Below, a
    cubic that matches its value and slope replaces eq. 9's ``v(0) = 0.1``
    patch, so that the flow is C1 and the ODE stays well posed at ``dp = 0``.
    """
    u = dp / dp_laminar
    laminar = math.sqrt(dp_laminar) * (1.25 * u - 0.25 * u * u * u)
    root = sqrt(abs(dp))
    return where(abs(dp) >= dp_laminar, where(dp >= 0, root, -root), laminar)


def checked_root(dp, dp_laminar):
    """``v(dp)`` through a load-holding check in series with the orifice: no reverse flow.

    Above ``dp_laminar`` this is eq. 9's ``sqrt(dp)``; at and below zero the
    check is shut. In between, as the laminar blend of ``orifice_root``, a
    cubic matches value and slope at both ends, ``sqrt(dp_l) u^2 (5 - 3u) / 2``
    with ``u = dp / dp_l`` (zero value and slope at ``u = 0``): the poppet
    lifts over the band, as OpenHydraulics' ``CheckValve`` opens in
    proportion to its pressure difference, and the flow stays C1 for the
    explicit integrator.
    """
    u = dp / dp_laminar
    lifting = math.sqrt(dp_laminar) * (2.5 * u * u - 1.5 * u * u * u)
    return where(dp >= dp_laminar, sqrt(abs(dp)), where(dp > 0, lifting, 0.0))


def smimo_flows(
    u_a, u_b, p_a, p_b, cyl: CylinderConfig, h: HydraulicsConfig, ps=None, load_holding=False
):
    """Chamber inflows ``Q_a, Q_b`` of two 3-way valves (eqs. 7-8).

    Also returns the flows drawn from supply into each chamber. ``ps``
    overrides the configured supply pressure; ``load_holding`` puts a
    load-holding check in each valve's P port (``checked_root``).
    """
    ps = h.supply_pressure if ps is None else ps
    pr, dl, v = h.return_pressure, h.laminar_pressure, cyl.valve
    supply_root = checked_root if load_holding else orifice_root

    def three_way(u, p, c_p, c_n):
        """One chamber's 3-way valve: to supply for ``u >= 0``, to return below."""
        q = where(u >= 0, c_p * supply_root(ps - p, dl) * u, c_n * orifice_root(p - pr, dl) * u)
        return q, where(u >= 0, q, 0.0)

    q_a, qs_a = three_way(u_a, p_a, v.c_pa, v.c_na)  # eq. 7
    q_b, qs_b = three_way(u_b, p_b, v.c_pb, v.c_nb)  # eq. 8
    return q_a, q_b, qs_a, qs_b


def four_way_flows(
    u, p_a, p_b, cyl: CylinderConfig, h: HydraulicsConfig, ps=None, load_holding=False
):
    """Chamber inflows of one 4-way valve: ``u > 0`` is P->A, B->T; ``u < 0`` P->B, A->T.

    ``load_holding``: the section's load-holding check in its P port.
    """
    ps = h.supply_pressure if ps is None else ps
    pr, dl, v = h.return_pressure, h.laminar_pressure, cyl.valve
    supply_root = checked_root if load_holding else orifice_root
    extend = u >= 0
    q_a = where(
        extend, v.c_pa * supply_root(ps - p_a, dl) * u, v.c_na * orifice_root(p_a - pr, dl) * u
    )
    q_b = where(
        extend, -v.c_nb * orifice_root(p_b - pr, dl) * u, -v.c_pb * supply_root(ps - p_b, dl) * u
    )
    return q_a, q_b, where(extend, q_a, 0.0), where(extend, 0.0, q_b)


def chamber_volumes(x, cyl: CylinderConfig):
    """``V_a = V0a + A_a x`` and ``V_b = V0b + A_b (l - x)``."""
    return (
        cyl.dead_volume_a + cyl.area_a * x,
        cyl.dead_volume_b + cyl.area_b * (cyl.stroke - x),
    )


def chamber_rates(p_a, p_b, q_a, q_b, x, xdot, cyl: CylinderConfig, beta):
    """``dp_a/dt, dp_b/dt`` of eqs. 10-11, with dead volumes and cross-piston leakage."""
    v_a, v_b = chamber_volumes(x, cyl)
    q_leak = cyl.leakage * (p_a - p_b)
    dp_a = beta * (q_a - q_leak - cyl.area_a * xdot) / v_a
    dp_b = beta * (q_b + q_leak + cyl.area_b * xdot) / v_b
    return dp_a, dp_b


def throttling_power(p_a, p_b, flows, ps, pr):
    """Power lost across the valve orifices [W], ``>= 0``: ``sum (p_src - p) Q``.

    Each chamber's inflow splits into its part from supply (source ``ps``)
    and its part from, or to, return (source ``pr``).
    """
    q_a, q_b, qs_a, qs_b = flows
    return (
        (ps - p_a) * qs_a + (pr - p_a) * (q_a - qs_a),
        (ps - p_b) * qs_b + (pr - p_b) * (q_b - qs_b),
    )


def held_rate(raw, rate, lo, hi):
    """A chamber's pressure rate with the make-up (at ``lo``) and relief (at ``hi``) valves."""
    return where(raw <= lo, maximum(rate, 0.0), where(raw >= hi, minimum(rate, 0.0), rate))


def add_named(builder, system, name):
    """``builder.AddSystem(system)`` under ``name``."""
    system.set_name(name)
    return builder.AddSystem(system)


class ChamberPair(CompiledSystem):
    """Shared valve and chamber dynamics; subclasses supply the valve flows (``flows``).

    The base of every topology's plant system: a new valve set-up subclasses it
    with its own ``NUM_COMMANDS`` and orifice flows.

    Inputs: ``valve_command`` [V], ``piston_state`` ``[x, xdot]`` and
    ``supply_pressure`` [Pa] (from the supply system, ``drake_crane.model.supplies``).
    With ``mechanics`` (a ``cylinders.CylinderMechanics``) the block also
    computes its cylinder's kinematics and force on the joint: it reads
    ``plant_state`` instead of ``piston_state``, outputs ``piston_state``,
    ``cylinder`` (``cylinders.CYLINDER_SIGNALS``) and ``generalized_force``
    (``J_x f_c``, for the force application), and integrates the end-stop
    and friction work.
    Outputs: ``pressures`` [Pa], ``pressure_force``
    (eq. 6) [N], ``energy`` ``[E (eq. 33) J, supply volume m^3]``,
    ``held_time`` (seconds at ``[a return, a relief, b return, b relief]``),
    ``throttling_loss`` (energy lost across chamber a's and b's valve
    orifices) [J], ``flows`` ``[Q_a, Q_b, Q_sa, Q_sb]``, ``valve_opening`` [V],
    ``supply_opening`` (how far each chamber's spool is open to supply, for
    the LS shuttles, which sense the work port of an open spool whether its
    check passes flow or not) [V] and ``return_volume`` (passed to the
    return line) [m^3]. With
    ``held_outputs`` the outputs of the state (and supply pressure) alone,
    the pressures, force and books and, with a spool model, the flows and
    openings, have no direct feedthrough from the command or the piston
    (for a controller that feeds its command through); without, every
    output comes from the one call per stage.

    One compiled block (``CompiledSystem``) of the two systems the hardware
    divides into, wired inside it: ``valves``, the orifice flows from the
    openings and the pressures (eqs. 7-9), and ``chamber``, eqs. 10-11 from
    the flows and the piston motion; one pass, common subexpressions computed
    once. The state: the return volume
    [L]; with ``spool``, each valve's spool position ``s`` and scaled rate
    ``r = s'/w``: ``s' = w r``, ``r' = w (u - s) - 2 zeta w r`` (both in V,
    so that error control sees them on one scale; without ``spool`` the
    opening follows the command at once: ideal valves); ``p_a, p_b`` as MPa
    offsets from ``p0``, ``E`` [kJ], the supply volume [L], the four held
    times [s] and the two throttling losses [kJ]. ``opening_limits`` caps
    each valve's opening magnitude (a stuck-valve fault). ``load_holding``
    puts a load-holding check in each valve's P port and ``port_relief`` [Pa]
    sets the port reliefs (default ``hydraulics.supply_pressure``): what the
    supply's valve sections have (``Supply.valve_sections``).
    """

    NUM_COMMANDS = 0

    def __init__(
        self,
        name,
        cyl: CylinderConfig,
        h: HydraulicsConfig,
        p0,
        spool=None,
        opening_limits=None,
        mechanics=None,
        held_outputs=True,
        load_holding=False,
        port_relief=None,
    ):
        self.cyl, self.h, self.load_holding = cyl, h, load_holding
        n = self.NUM_COMMANDS
        limits = opening_limits or (math.inf,) * n
        pr = h.return_pressure
        lo, hi = pr / MPA, (h.supply_pressure if port_relief is None else port_relief) / MPA

        # Valves: [u (n), p_a, p_b, ps] -> [Q_a, Q_b, Q_sa, Q_sb, opening (n), V_return].
        v = sym.MakeVectorVariable(n + 3, "v")
        y = sym.MakeVectorVariable(1 + (2 * n if spool else 0), "y")
        u = [sym.Expression(c) for c in v[:n]]
        positions = [sym.Expression(y[1 + 2 * i]) for i in range(n)] if spool else u
        opening = [
            s if math.isinf(lim) else clamp(s, -lim, lim) for s, lim in zip(positions, limits)
        ]
        q_a, q_b, qs_a, qs_b = flows = self.flows(opening, v[n], v[n + 1], v[n + 2])
        valve_rates = [(qs_a - q_a + qs_b - q_b) * 1e3]
        if spool:
            om = 2 * math.pi * spool.natural_frequency_hz
            for i in range(n):
                s, r = y[1 + 2 * i], y[2 + 2 * i]
                valve_rates += [om * r, om * (u[i] - s) - 2 * spool.damping * om * r]
        valve_outputs = [*flows, *opening, y[0] * 1e-3]

        # Chamber: [Q_a, Q_b, Q_sa, Q_sb, x, xdot, p_s] -> pressures and energy books.
        z = sym.MakeVectorVariable(10, "z")
        w = sym.MakeVectorVariable(7, "w")
        q_a, q_b, qs_a, qs_b, x, xdot, ps = w
        raw = [p0[0] / MPA + z[0], p0[1] / MPA + z[1]]
        p_a, p_b = (clamp(r, lo, hi) * MPA for r in raw)
        dp = chamber_rates(p_a, p_b, q_a, q_b, x, xdot, cyl, h.bulk_modulus)
        rates = [held_rate(r, d / MPA, lo, hi) for r, d in zip(raw, dp)]
        power = p_a * maximum(qs_a, 0.0) + p_b * maximum(qs_b, 0.0)  # eq. 33 integrand
        rates += [power * 1e-3, (maximum(qs_a, 0.0) + maximum(qs_b, 0.0)) * 1e3]
        rates += [where(b, 1.0, 0.0) for r in raw for b in (r <= lo, r >= hi)]
        rates += [loss * 1e-3 for loss in throttling_power(p_a, p_b, w[:4], ps, pr)]
        force = cyl.area_a * p_a - cyl.area_b * p_b  # eq. 6

        # The two wired as one block: each evaluated as it would be alone.
        command = sym.MakeVectorVariable(n, "command")
        supply = sym.MakeVectorVariable(1, "supply")
        state, dynamics, extra = [*y, *z], [*valve_rates, *rates], []
        if mechanics is None:
            piston = sym.MakeVectorVariable(2, "piston")
            inputs = [("piston_state", piston)]
            bindings = []
        else:
            plant_state = sym.MakeVectorVariable(2 * mechanics.joints, "plant_state")
            inputs = [("plant_state", plant_state)]
            piston, works, work_rates, signals, bindings = mechanics.expressions(plant_state, force)
            state, dynamics = [*state, *works], [*dynamics, *work_rates]
            # the joint's generalized force also on its own (the same expression, once)
            extra = [
                ("piston_state", piston),
                ("cylinder", signals),
                ("generalized_force", [signals[2]]),
            ]
        bindings += [
            (v, [*command, p_a, p_b, supply[0]]),
            (w, [*(valve_outputs[:4]), piston[0], piston[1], supply[0]]),
        ]
        outputs = [
            ("pressures", [p_a, p_b]),
            ("pressure_force", [force]),
            ("energy", [z[2] * 1e3, z[3] * 1e-3]),
            ("held_time", list(z[4:8])),
            ("throttling_loss", [z[8] * 1e3, z[9] * 1e3]),
            ("flows", valve_outputs[:4]),
            ("valve_opening", valve_outputs[4 : 4 + n]),
            ("supply_opening", self.supply_openings(opening)),
            ("return_volume", valve_outputs[4 + n :]),
            *extra,
        ]
        state_only, held_inputs = [], ["supply_pressure"]
        if held_outputs:
            state_only = ["pressures", "pressure_force", "energy", "held_time", "throttling_loss"]
            state_only.append("return_volume")
            if spool:  # the openings are spool positions: the flows follow the state and supply
                state_only += ["flows", "valve_opening", "supply_opening"]
            if mechanics is not None:  # the piston and its force follow the joint state
                state_only += [name for name, _ in extra]
                held_inputs.append("plant_state")
        super().__init__(
            name,
            state,
            [("valve_command", command), *inputs, ("supply_pressure", supply)],
            dynamics,
            outputs,
            state_only,
            bindings,
            held_inputs=held_inputs,
        )

    def flows(self, command, p_a, p_b, ps):
        raise NotImplementedError

    def supply_openings(self, opening):
        """``[s_a, s_b]``: how far chamber a's and b's spool is open to supply.

        By default opening ``i`` is chamber ``i``'s own 3-way valve, open to
        supply where positive (eqs. 7-8).
        """
        return [maximum(opening[i], 0.0) if i < len(opening) else 0.0 for i in range(2)]


class SmimoChamberPair(ChamberPair):
    """One cylinder's two chambers, each fed by its own 3-way servo valve.

    Input ``valve_command``: ``[u_a, u_b]`` in V (spool position, eqs. 7-8).
    """

    NUM_COMMANDS = 2

    def flows(self, command, p_a, p_b, ps):
        u_a, u_b = command
        return smimo_flows(u_a, u_b, p_a, p_b, self.cyl, self.h, ps, self.load_holding)


class FourWayCylinder(ChamberPair):
    """One cylinder driven by one 4-way servo valve. Input ``valve_command``: ``[u]`` in V."""

    NUM_COMMANDS = 1

    def flows(self, command, p_a, p_b, ps):
        return four_way_flows(command[0], p_a, p_b, self.cyl, self.h, ps, self.load_holding)

    def supply_openings(self, opening):
        """P->A for ``u > 0``, P->B for ``u < 0``."""
        return [maximum(opening[0], 0.0), maximum(-opening[0], 0.0)]


def held_pressures(f_p, cyl: CylinderConfig, h: HydraulicsConfig):
    """Standstill pressures of a 4-way cylinder that carries pressure force ``f_p``.

    A critically lapped valve at null leaks equally across both lands, so the
    chambers settle where ``p_s - p_a = p_b - p_r`` and ``A_a p_a - A_b p_b = f_p``.
    """
    ps, pr = h.supply_pressure, h.return_pressure
    p_a = (f_p + cyl.area_b * (ps + pr)) / (cyl.area_a + cyl.area_b)
    return p_a, ps + pr - p_a
