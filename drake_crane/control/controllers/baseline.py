"""The baseline controller: decentralised piston position control, as industry runs it.

The laws are ``control.baseline_laws``'s (their sources are cited there):
per cylinder a position loop with velocity feedforward and high-passed
load-pressure feedback, inverted through the 4-way valve's steady-state
flow, or, with two 3-way valves, flow control of the loaded chamber and a
pressure floor in the other. No model of the crane's mechanics: the
comparison with VDC shows what that model buys.

* ``SampledBaseline`` (realistic mode): on ``sample_period`` with zero-order
  hold, from the station's sensors (``<c>_piston_position_measured``,
  ``<c>_pressures_measured``, ``supply_pressure_measured``); commands
  saturated at ``hydraulics.command_limit`` and counted
  (``command_saturations``).
* ``IdealBaseline`` (ideal mode): continuous, from the true piston states
  and pressures; the pressure filters are continuous states.
"""

import dataclasses as dc
import math

from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_crane.config import (
    Range,
    Settings,
    non_negative,
    positive,
    ranged,
    require,
    section,
)
from drake_crane.control import baseline_laws as laws
from drake_crane.control import vdc
from drake_crane.control.controllers.base import (
    ControllerPlugin,
    Prepared,
    rest_pressures,
    standstill_forces,
)
from drake_crane.control.controllers.registry import register_controller
from drake_crane.model.supplies import make_supply

TUNED = "[D] winner of python -m drake_crane.studies.baseline_tuning"


@dc.dataclass
class FourWayBaselineGains:
    """One cylinder's gains with a 4-way valve (the lift's by default)."""

    k_p: float = positive(7.071067811865475, f"{TUNED}: position gain [1/s]")
    k_pl: float = non_negative(7.5e-10, f"{TUNED}: load-pressure feedback [(m/s)/Pa]")
    pressure_filter_hz: float = positive(1.0, f"{TUNED}: the pressures' filter corner [Hz]")


@dc.dataclass
class SmimoBaselineGains:
    """One cylinder's gains with two 3-way valves (the lift's by default); ``k_pp`` is the
    floor loop's rate."""

    k_p: float = positive(28.2842712474619, f"{TUNED}: position gain [1/s]")
    k_pl: float = non_negative(1.0e-8, f"{TUNED}: load-pressure feedback [(m/s)/Pa]")
    pressure_filter_hz: float = positive(1.0, f"{TUNED}: the pressures' filter corner [Hz]")
    k_pp: float = positive(12.5, f"{TUNED}: rate of the floor pressure loop [1/s]")


@dc.dataclass
class BaselineGains:
    """One cylinder's gains, per valve set-up."""

    four_way: FourWayBaselineGains = section(FourWayBaselineGains, "with valve: four_way")
    smimo: SmimoBaselineGains = section(SmimoBaselineGains, "with valve: smimo")


def _tilt_gains():
    # [D] winner of python -m drake_crane.studies.baseline_tuning
    return BaselineGains(
        four_way=FourWayBaselineGains(
            k_p=20.0, k_pl=1.0606601717798212e-09, pressure_filter_hz=2.8284271247461903
        ),
        smimo=SmimoBaselineGains(k_p=80.0, k_pl=2.5e-09, pressure_filter_hz=1.0, k_pp=25.0),
    )


@dc.dataclass
class Baseline(Settings):
    """Decentralised position control per cylinder (``control.baseline_laws``).

    ``velocity_feedforward`` scales the desired piston velocity fed forward;
    ``switch_band`` [N] is the band of pressure force across which two
    3-way valves hand the flow control from one chamber to the other. The
    floor of the unloaded chamber is the SMIMO set-up's
    ``valve.meter_out_pressure``, as VDC's. Each cylinder's gains are per
    valve set-up (``lift.four_way``, ``lift.smimo``, ...); its
    ``pressure_filter_hz`` splits the measured pressures into their
    low-pass, the static load that the valve inversions compensate (so that
    the orifices' own pressure-flow slope still damps the dynamic part), and
    the rest, whose load pressure is fed back (``k_pl``).
    """

    name = "baseline"
    sample_period: float = positive(1e-3, "[P] Sec. VI: 1 ms, as VDC's")
    velocity_feedforward: float = ranged(
        1.0, Range(0.0, 2.0), "[D] the whole desired velocity (Jelali & Kroll 2003)"
    )
    switch_band: float = positive(
        1.0e3, "[D] N: 8x the noise of the pressure force (0.2 bar in each chamber: 122 N)"
    )
    lift: BaselineGains = section(BaselineGains, TUNED)
    tilt: BaselineGains = section(_tilt_gains, TUNED)
    extension: BaselineGains = section(BaselineGains, "[D] the telescope's: the lift's, untuned")

    def validate(self, config):
        kind = config.valve.name
        require(kind in LAWS, "valve", kind, f"one of {tuple(LAWS)} with controller = baseline")
        require(
            not make_supply(config).takes_setpoint,
            "supply",
            config.supply.name,
            "a supply that takes no pressure setpoint with controller = baseline "
            "(it computes no supply_pressure_demand)",
        )
        nyquist = 0.5 / self.sample_period
        for name, _ in config.cylinders():
            corner = getattr(getattr(self, name), kind).pressure_filter_hz
            require(
                corner < nyquist,
                f"controller.{name}.{kind}.pressure_filter_hz",
                corner,
                f"< 1 / (2 controller.sample_period) = {nyquist:g} Hz",
            )


class PositionLoop:
    """One cylinder's required velocity (``baseline_laws.required_velocity``), whatever its
    valves: ``COMMANDS`` and ``commands`` are the set-up's."""

    COMMANDS = 0

    def __init__(self, constants, gains, settings: Baseline, config, k):
        self.c, self.g, self.ff = constants, gains, settings.velocity_feedforward

    def velocity(self, x, x_d, xdot_d, p, slow):
        """``v`` from the measured position and pressures ``p`` and their low-pass ``slow``."""
        c, g = self.c, self.g
        load_hp = laws.load_pressure(c, *p) - laws.load_pressure(c, *slow)
        return laws.required_velocity(x, x_d, xdot_d, load_hp, self.ff, g.k_p, g.k_pl)

    def commands(self, x, x_d, xdot_d, p, slow, ps) -> tuple:
        raise NotImplementedError

    @staticmethod
    def initial_pressures(config, station, q0) -> list:
        """Each cylinder's ``(p_a, p_b)`` at rest at ``q0``: the valve set-up's."""
        return rest_pressures(config, station, q0)


class FourWayLaw(PositionLoop):
    """The 4-way valve's command (``baseline_laws.four_way_command``) at the static load."""

    COMMANDS = 1

    def commands(self, x, x_d, xdot_d, p, slow, ps):
        v = self.velocity(x, x_d, xdot_d, p, slow)
        return (laws.four_way_command(self.c, v, *slow, ps),)


class SmimoLaw(PositionLoop):
    """Two 3-way valves' commands (``baseline_laws.smimo_command``), the unloaded chamber
    at the floors of VDC's ``min_pressure`` split (``floor_split``), capped ``pressure_margin``
    below the measured supply."""

    COMMANDS = 2

    def __init__(self, constants, gains, settings: Baseline, config, k):
        super().__init__(constants, gains, settings, config, k)
        self.split, self.band = floor_split(config, k), settings.switch_band

    def commands(self, x, x_d, xdot_d, p, slow, ps):
        v = self.velocity(x, x_d, xdot_d, p, slow)
        top = self.split.bounds.under(ps)  # no floor above what the supply can hold
        floors = tuple(min(f, top) for f in self.split.floors(v, self.c))
        return laws.smimo_command(self.c, v, x, *p, *slow, ps, floors, self.g.k_pp, self.band)

    @staticmethod
    def initial_pressures(config, station, q0):
        """The loaded chamber carrying the standstill force, the other at the floor (the
        ``min_pressure`` split at rest: the same rule as the law's)."""
        forces = standstill_forces(config, station, q0)
        return [
            floor_split(config, k).split(f, 0.0, cyl)
            for k, (f, (_, cyl)) in enumerate(zip(forces, config.cylinders()))
        ]


def floor_split(config, k):
    """Cylinder ``k``'s ``min_pressure`` split of the SMIMO settings (``vdc.make_split``),
    whatever their ``split_policy``: its floors and its split at rest."""
    return vdc.make_split(config, dc.replace(config.valve, split_policy="min_pressure"), k, 0.0)


LAWS = {"four_way": FourWayLaw, "smimo": SmimoLaw}  # the valve set-up's name -> its law


def cylinder_laws(config, settings: Baseline, names) -> list:
    """The law of each cylinder named in ``names``, for the configured valve set-up."""
    h = config.hydraulics
    kind = config.valve.name
    law = LAWS[kind]
    return [
        law(
            laws.law_constants(getattr(h, name), h),
            getattr(getattr(settings, name), kind),
            settings,
            config,
            k,
        )
        for k, name in enumerate(names)
    ]


_SUCCEEDED = EventStatus.Succeeded()


class _Ports:
    """The named inputs a baseline controller reads, per cylinder and shared."""

    def __init__(self, system, names, position, pressures, supply):
        self.names = names
        self.position = [
            system.DeclareVectorInputPort(f"{c}_{position[0]}", position[1]) for c in names
        ]
        self.pressures = [system.DeclareVectorInputPort(f"{c}_{pressures}", 2) for c in names]
        self.supply = system.DeclareVectorInputPort(supply, 1)
        self.desired = system.DeclareVectorInputPort("desired_piston", 4 * len(names))


class SampledBaseline(LeafSystem):
    """The baseline laws on a fixed sample period with zero-order hold (realistic mode).

    Discrete state (group 0): per cylinder its chamber pressures' low-pass
    (``pressure_filter_hz``, started at the first reading), then ``started``
    and the count of saturated commands; each cylinder's held commands in a
    group of its own, exported as ``<c>_valve_command``.
    """

    def __init__(self, cylinder_laws, names, settings: Baseline, limit):
        super().__init__()
        self.set_name("baseline_controller")
        self.laws, self.limit, self.n = cylinder_laws, limit, len(names)
        period = settings.sample_period
        self.gains = [laws.filter_gain(law.g.pressure_filter_hz, period) for law in cylinder_laws]
        self.ports = _Ports(
            self,
            names,
            ("piston_position_measured", 1),
            "pressures_measured",
            "supply_pressure_measured",
        )
        self.DeclareDiscreteState(BasicVector([0.0] * (2 * self.n + 2)))
        for c, law in zip(names, cylinder_laws):
            group = self.DeclareDiscreteState(law.COMMANDS)
            self.DeclareStateOutputPort(f"{c}_valve_command", group)
        n = self.n
        self.DeclareVectorOutputPort(
            "command_saturations",
            1,
            lambda ctx, out: out.SetFromVector(
                ctx.get_discrete_state(0).value()[2 * n + 1 : 2 * n + 2]
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(settings.sample_period, 0.0, self._update)

    def _update(self, context, state):
        z = context.get_discrete_state(0).value()
        new = state.get_mutable_value(0)
        n, ports = self.n, self.ports
        started = z[2 * n] > 0.5
        ps = ports.supply.Eval(context)[0]
        d = ports.desired.Eval(context)
        saturations = z[2 * n + 1]
        for k, law in enumerate(self.laws):
            x = ports.position[k].Eval(context)[0]
            p = ports.pressures[k].Eval(context)
            g = self.gains[k]
            for i in range(2):
                new[2 * k + i] = laws.low_pass_step(z[2 * k + i], p[i], g) if started else p[i]
            slow = (new[2 * k], new[2 * k + 1])
            u = state.get_mutable_value(k + 1)
            for i, raw in enumerate(law.commands(x, d[k], d[n + k], p, slow, ps)):
                held = min(max(raw, -self.limit), self.limit)
                saturations += held != raw
                u[i] = held
        new[2 * n], new[2 * n + 1] = 1.0, saturations
        return _SUCCEEDED


class IdealBaseline(LeafSystem):
    """The baseline laws in continuous time from the true states (ideal mode).

    Continuous state: per cylinder its chamber pressures' low-pass,
    ``z' = 2 pi f (p - z)``, started at ``p`` (an initialization event).
    """

    def __init__(self, cylinder_laws, names, settings: Baseline, limit):
        super().__init__()
        self.set_name("baseline_controller")
        self.laws, self.limit, self.n = cylinder_laws, limit, len(names)
        self.rates = [2.0 * math.pi * law.g.pressure_filter_hz for law in cylinder_laws]
        self.ports = _Ports(
            self, names, ("piston_state", 2), "pressures", "supply_pressure_measured"
        )
        self.DeclareContinuousState(2 * self.n)
        everything = {self.all_input_ports_ticket(), self.xc_ticket()}
        for k, (c, law) in enumerate(zip(names, cylinder_laws)):
            self.DeclareVectorOutputPort(
                f"{c}_valve_command",
                law.COMMANDS,
                lambda ctx, out, k=k: out.SetFromVector(self._commands(ctx, k)),
                prerequisites_of_calc=everything,
            )
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start)

    def _pressures(self, context):
        return [p for port in self.ports.pressures for p in port.Eval(context)]

    def _start(self, context, state):
        state.get_mutable_continuous_state().SetFromVector(self._pressures(context))
        return _SUCCEEDED

    def DoCalcTimeDerivatives(self, context, derivatives):
        z = context.get_continuous_state_vector().CopyToVector()
        p = self._pressures(context)
        derivatives.get_mutable_vector().SetFromVector(
            [self.rates[i // 2] * (p[i] - z[i]) for i in range(2 * self.n)]
        )

    def _commands(self, context, k):
        ports, n = self.ports, self.n
        x = ports.position[k].Eval(context)[0]
        p = ports.pressures[k].Eval(context)
        z = context.get_continuous_state_vector()
        d = ports.desired.Eval(context)
        ps = ports.supply.Eval(context)[0]
        u = self.laws[k].commands(x, d[k], d[n + k], p, (z[2 * k], z[2 * k + 1]), ps)
        return [min(max(v, -self.limit), self.limit) for v in u]


@register_controller
class BaselinePlugin(ControllerPlugin):
    """The baseline controller (``controller: baseline``): ``Baseline``'s laws, sampled in
    realistic mode, continuous in ideal mode."""

    settings = Baseline
    label = "baseline"

    def prepare(self, config, station, q0):
        names = station.cylinder_names
        settings = config.controller
        system = IdealBaseline if config.mode == "ideal" else SampledBaseline
        return Prepared(
            system(
                cylinder_laws(config, settings, names),
                names,
                settings,
                config.hydraulics.command_limit,
            ),
            LAWS[config.valve.name].initial_pressures(config, station, q0),
        )
