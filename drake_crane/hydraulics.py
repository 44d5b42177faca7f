"""Valve orifices and chamber pressure dynamics (paper eqs. 6-13).

Two plant systems share the chamber model: ``SmimoChamberPair`` (two 3-way
valves, eqs. 7-8) and ``FourWayCylinder`` (one 4-way valve). Pressures are
states in MPa, so that Drake's error control weighs them like the mechanical
states. Each chamber is kept inside ``[p_return, p_supply]``: below, an
anti-cavitation make-up check valve from the return line holds it; above, a
port relief valve set at supply pressure. Every time either acts it is
counted, never silently.
"""

import math

from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_crane.config import CylinderConfig, HydraulicsConfig

MPA = 1e6


def orifice_root(dp, dp_laminar):
    """The signed square root ``v(dp)`` of eq. 9, with a laminar blend near zero.

    Above ``dp_laminar`` this is exactly ``sign(dp) sqrt(|dp|)``. Below, a
    cubic that matches its value and slope replaces eq. 9's ``v(0) = 0.1``
    patch, so that the flow is C1 and the ODE stays well posed at ``dp = 0``.
    """
    if abs(dp) >= dp_laminar:
        return math.copysign(math.sqrt(abs(dp)), dp)
    u = dp / dp_laminar
    return math.sqrt(dp_laminar) * (1.25 * u - 0.25 * u * u * u)


def smimo_flows(u_a, u_b, p_a, p_b, cyl: CylinderConfig, h: HydraulicsConfig, ps=None):
    """Chamber inflows ``Q_a, Q_b`` of two 3-way valves (eqs. 7-8).

    Also returns the flows drawn from supply into each chamber. ``ps``
    overrides the configured supply pressure.
    """
    ps = h.supply_pressure if ps is None else ps
    pr, dl, v = h.return_pressure, h.laminar_pressure, cyl.valve

    def three_way(u, p, c_p, c_n):
        """One chamber's 3-way valve: to supply for ``u >= 0``, to return below."""
        if u >= 0:
            q = c_p * orifice_root(ps - p, dl) * u
            return q, q
        return c_n * orifice_root(p - pr, dl) * u, 0.0

    q_a, qs_a = three_way(u_a, p_a, v.c_pa, v.c_na)  # eq. 7
    q_b, qs_b = three_way(u_b, p_b, v.c_pb, v.c_nb)  # eq. 8
    return q_a, q_b, qs_a, qs_b


def four_way_flows(u, p_a, p_b, cyl: CylinderConfig, h: HydraulicsConfig, ps=None):
    """Chamber inflows of one 4-way valve: ``u > 0`` is P->A, B->T; ``u < 0`` P->B, A->T."""
    ps = h.supply_pressure if ps is None else ps
    pr, dl, v = h.return_pressure, h.laminar_pressure, cyl.valve
    if u >= 0:
        q_a = v.c_pa * orifice_root(ps - p_a, dl) * u
        q_b = -v.c_nb * orifice_root(p_b - pr, dl) * u
        return q_a, q_b, q_a, 0.0
    q_a = v.c_na * orifice_root(p_a - pr, dl) * u
    q_b = -v.c_pb * orifice_root(ps - p_b, dl) * u
    return q_a, q_b, 0.0, q_b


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


class _ChamberPair(LeafSystem):
    """Shared valve and chamber dynamics; subclasses supply the valve flows.

    State: ``p_a, p_b`` [MPa], ``E`` [kJ] (eq. 33: ``p_in Q_in``), ``V_s`` [L]
    (volume drawn from supply), then, with ``spool``, each valve's spool
    position and rate: ``u_s'' = w^2 (u - u_s) - 2 zeta w u_s'``. Without
    ``spool`` the opening follows the command at once (ideal valves).
    ``opening_limits`` caps each valve's opening magnitude (a stuck-valve
    fault). Discrete state: clip flags and counters ``[low_a, high_a, low_b,
    high_b]`` each.
    """

    NUM_COMMANDS = 0

    def __init__(
        self,
        name,
        cyl: CylinderConfig,
        h: HydraulicsConfig,
        p0,
        faults=None,
        spool=None,
        opening_limits=None,
    ):
        super().__init__()
        self.set_name(name)
        self.cyl, self.h = cyl, h
        self.drop_time, self.drop = -1.0, 0.0
        if faults is not None and faults.supply_drop_time >= 0:
            self.drop_time, self.drop = faults.supply_drop_time, faults.supply_drop_fraction
        self.lo, self.hi = h.return_pressure / MPA, h.supply_pressure / MPA
        n = self.NUM_COMMANDS
        self.limits = opening_limits or (math.inf,) * n
        self.spool = None
        if spool is not None:
            w = 2 * math.pi * spool.natural_frequency_hz
            self.spool = (w * w, 2 * spool.damping * w)
        self._cmd = self.DeclareVectorInputPort("valve_command", n)
        self._piston = self.DeclareVectorInputPort("piston_state", 2)
        x0 = [p0[0] / MPA, p0[1] / MPA, 0.0, 0.0] + [0.0] * (2 * n if spool else 0)
        self.DeclareContinuousState(BasicVector(x0))
        self.DeclareDiscreteState(8)
        self._opening = self.DeclareVectorOutputPort(
            "valve_opening",
            n,
            self._calc_opening,
            prerequisites_of_calc={self.xc_ticket(), self._cmd.ticket()},
        )
        self.DeclareVectorOutputPort(
            "pressures", 2, self._calc_pressures, prerequisites_of_calc={self.xc_ticket()}
        )
        self.DeclareVectorOutputPort(
            "pressure_force", 1, self._calc_force, prerequisites_of_calc={self.xc_ticket()}
        )
        self.DeclareVectorOutputPort(
            "flows",
            4,
            self._calc_flows,
            prerequisites_of_calc={
                self._opening.cache_entry().ticket(),
                self.xc_ticket(),
                self.time_ticket(),
            },
        )
        self.DeclareVectorOutputPort(
            "energy", 2, self._calc_energy, prerequisites_of_calc={self.xc_ticket()}
        )
        self.DeclareVectorOutputPort(
            "supply_pressure",
            1,
            lambda c, o: o.SetAtIndex(0, self.supply_pressure(c.get_time())),
            prerequisites_of_calc={self.time_ticket()},
        )
        self.DeclareVectorOutputPort(
            "clip_counts", 4, self._calc_counts, prerequisites_of_calc={self.xd_ticket()}
        )
        self.DeclarePerStepUnrestrictedUpdateEvent(self._project)

    def flows(self, command, p_a, p_b, ps):
        raise NotImplementedError

    def supply_pressure(self, t):
        """The plant's supply pressure, with the configured drop fault."""
        if 0 <= self.drop_time <= t:
            return (1.0 - self.drop) * self.h.supply_pressure
        return self.h.supply_pressure

    def _pressures(self, context):
        x = context.get_continuous_state_vector()
        return (
            min(max(x[0], self.lo), self.hi) * MPA,
            min(max(x[1], self.lo), self.hi) * MPA,
        )

    def _calc_opening(self, context, out):
        """Spool positions (or commands), each within its opening limit."""
        if self.spool is None:
            u = self._cmd.Eval(context)
        else:
            u = context.get_continuous_state_vector().CopyToVector()[4::2]
        out.SetFromVector([min(max(v, -lim), lim) for v, lim in zip(u, self.limits)])

    def _calc_pressures(self, context, out):
        out.SetFromVector(self._pressures(context))

    def _calc_force(self, context, out):
        p_a, p_b = self._pressures(context)
        out.SetAtIndex(0, self.cyl.area_a * p_a - self.cyl.area_b * p_b)  # eq. 6

    def _calc_flows(self, context, out):
        p_a, p_b = self._pressures(context)
        ps = self.supply_pressure(context.get_time())
        out.SetFromVector(self.flows(self._opening.Eval(context), p_a, p_b, ps))

    def _calc_energy(self, context, out):
        x = context.get_continuous_state_vector()
        out.SetFromVector([x[2] * 1e3, x[3] * 1e-3])

    def _calc_counts(self, context, out):
        out.SetFromVector(context.get_discrete_state_vector().value()[4:])

    def DoCalcTimeDerivatives(self, context, derivatives):
        p_a, p_b = self._pressures(context)
        x, xdot = self._piston.Eval(context)
        ps = self.supply_pressure(context.get_time())
        q_a, q_b, qs_a, qs_b = self.flows(self._opening.Eval(context), p_a, p_b, ps)
        dp_a, dp_b = chamber_rates(p_a, p_b, q_a, q_b, x, xdot, self.cyl, self.h.bulk_modulus)
        raw = context.get_continuous_state_vector()
        # The make-up and relief valves hold a chamber at its bound.
        if (raw[0] <= self.lo and dp_a < 0) or (raw[0] >= self.hi and dp_a > 0):
            dp_a = 0.0
        if (raw[1] <= self.lo and dp_b < 0) or (raw[1] >= self.hi and dp_b > 0):
            dp_b = 0.0
        power = p_a * max(qs_a, 0.0) + p_b * max(qs_b, 0.0)  # eq. 33 integrand
        supply = max(qs_a, 0.0) + max(qs_b, 0.0)
        rates = [dp_a / MPA, dp_b / MPA, power * 1e-3, supply * 1e3]
        if self.spool is not None:
            w2, c = self.spool
            for i, u in enumerate(self._cmd.Eval(context)):
                pos, vel = raw[4 + 2 * i], raw[5 + 2 * i]
                rates += [vel, w2 * (u - pos) - c * vel]
        derivatives.get_mutable_vector().SetFromVector(rates)

    def _project(self, context, state):
        """Hold each pressure inside its bounds and count each new clip."""
        xc = state.get_mutable_continuous_state().get_mutable_vector()
        flags = state.get_mutable_discrete_state().get_mutable_vector(0)
        f = flags.get_value().copy()
        for i, k in ((0, 0), (1, 2)):
            p = xc.GetAtIndex(i)
            low, high = p <= self.lo, p >= self.hi
            if low and not f[k]:
                f[k + 4] += 1
            if high and not f[k + 1]:
                f[k + 5] += 1
            f[k], f[k + 1] = float(low), float(high)
            if low or high:
                xc.SetAtIndex(i, min(max(p, self.lo), self.hi))
        flags.set_value(f)
        return EventStatus.Succeeded()


class SmimoChamberPair(_ChamberPair):
    """One cylinder's two chambers, each fed by its own 3-way servo valve.

    Input ``valve_command``: ``[u_a, u_b]`` in V (spool position, eqs. 7-8).
    """

    NUM_COMMANDS = 2

    def flows(self, command, p_a, p_b, ps):
        return smimo_flows(command[0], command[1], p_a, p_b, self.cyl, self.h, ps)


class FourWayCylinder(_ChamberPair):
    """One cylinder driven by one 4-way servo valve. Input ``valve_command``: ``[u]`` in V."""

    NUM_COMMANDS = 1

    def flows(self, command, p_a, p_b, ps):
        return four_way_flows(command[0], p_a, p_b, self.cyl, self.h, ps)


def held_pressures(f_p, cyl: CylinderConfig, h: HydraulicsConfig):
    """Standstill pressures of a 4-way cylinder that carries pressure force ``f_p``.

    A critically lapped valve at null leaks equally across both lands, so the
    chambers settle where ``p_s - p_a = p_b - p_r`` and ``A_a p_a - A_b p_b = f_p``.
    """
    ps, pr = h.supply_pressure, h.return_pressure
    p_a = (f_p + cyl.area_b * (ps + pr)) / (cyl.area_a + cyl.area_b)
    return p_a, ps + pr - p_a
