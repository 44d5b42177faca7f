"""The VDC controller as Drake systems, for any valve set-up and both modes.

* ``IdealVdcController``: continuous time, exact state and exact model. The
  time derivatives of the set-up's references (SMIMO: the required pressures
  of eqs. 18-19; 4-way: ``f_pr``) are directional derivatives along the state
  derivative, computed by complex step through the whole VDC chain, with the
  joint accelerations from the model's own forward dynamics. Lemma 1 then
  holds to round-off.
* ``SampledVdcController``: a 1 kHz controller with zero-order hold. It sees
  quantized piston positions and noisy pressures, estimates velocities and
  reference rates by filtered backward differences, and saturates its commands.

Both output ``valve_command`` (the set-up's commands of both cylinders, in V)
and ``control_log``, whose fields ``control_log_fields(setup, names)`` names (a
``namedview`` reads it by name).
"""

import math

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_crane.config import CraneConfig, crane_links
from drake_crane.control import compiled, vdc
from drake_crane.control.setups import ValveSetup
from drake_crane.model.supplies import make_supply

THETA_FIELDS = ("theta_m", "theta_mx", "theta_mz", "theta_I")  # a link's (m, m c_x, m c_z, I_o)


def theta_fields(adapting) -> tuple:
    """The adapting links' parameters by name, ``<link>_theta_m`` etc., four per link in
    turn; ``adapting``: the links' names, base to tip."""
    return tuple(f"{link}_{f}" for link in adapting for f in THETA_FIELDS)


def adapting_links(config: CraneConfig) -> tuple:
    """The names of the links whose parameters adapt, base to tip (``VdcLaw.adapting``);
    none for a controller without adaptation."""
    a = getattr(config.controller, "adaptation", None)
    if a is None or not a.enabled:
        return ()
    links = crane_links(config.crane.urdf)
    return tuple(links[entry[1]] for entry in a.entries(links))


def control_log_fields(setup: ValveSetup, names) -> tuple:
    """The ``control_log`` fields of the cylinders ``names``: every command, then each
    cylinder's log fields."""
    commands = [f"{c}_{u}" for c in names for u in setup.command_names]
    return (*commands, *(f"{c}_{f}" for c in names for f in setup.log_fields()))


def control_log_view(setup: ValveSetup, names):
    """A ``namedview`` class over a ``control_log`` vector or its ``fields x samples`` log."""
    return namedview(f"{type(setup).__name__}ControlLog", control_log_fields(setup, names))


_SUCCEEDED = EventStatus.Succeeded()  # returned by value: one object serves every update


class VdcLaw:
    """Eqs. 16-23 (``vdc``) with the set-up's per-cylinder laws on top.

    ``steps`` are the controllers' per-step functions (``control.compiled``)
    on this law's constants, compiled where the set-up's laws are.
    """

    def __init__(self, config: CraneConfig, model: vdc.ControllerModel, setup: ValveSetup, laws):
        self.setup = setup
        self.model = model
        self.laws = laws
        self.names = tuple(name for name, _ in config.cylinders())
        self.limit = config.hydraulics.command_limit
        self.num_commands = setup.num_commands(len(laws))
        # the links that adapt (``AdaptationConfig.adapting``), from the model's initial values
        self.adapting = config.controller.adaptation.adapting(
            tuple(j.child for j in model.geometry.joints), model.bodies
        )
        self.theta0 = tuple(v for a in self.adapting for v in model.bodies[a.index].theta)
        self.adapting_names = tuple(a.name for a in self.adapting)
        supply = make_supply(config)
        self.available = supply.available_pressure
        self.demands = supply.takes_setpoint  # the sampled controller computes its demand
        self.demand_margin = supply.setpoint_margin()
        # meter-in valves plan for the same share of full opening as the split's meter-out
        self.u_plan = vdc.OUTFLOW_HEADROOM * self.limit
        c = config.controller
        self.period = c.sample_period
        self.filter = 1.0 - math.exp(-2 * math.pi * c.rate_filter_hz * c.sample_period)
        # where the sampled steps keep what
        self.state_layout = sampled_state_layout(setup, self.names, self.adapting_names)
        self.steps = compiled.CompiledLaw(compiled.law_params(self, self.period, self.filter))

    def references(self, f_pr, xdot_r, ps):
        """Per cylinder, the set-up's reference tuple under the supply pressure ``ps`` the
        transducer reads (capped at what the supply can give, ``Supply.available_pressure``)."""
        cyls = self.model.lean.cylinders
        ps = self.available(ps)
        return [law.references(cyls[k], f_pr[k], xdot_r[k], ps) for k, law in enumerate(self.laws)]

    def supply_demand(self, pressures, refs, u, ps):
        """The supply pressure this instant needs (the on-demand pump's setpoint).

        The highest required meter-in pressure plus the drop its valve needs
        for the required flow at ``u_plan`` (``CylinderLaw.meter_in_pressure``),
        plus the supply's ``setpoint_margin``; the margin alone if no chamber meters in.
        """
        per = self.setup.commands_per_cylinder
        need = 0.0
        for k, (law, cyl) in enumerate(zip(self.laws, self.model.lean.cylinders)):
            u_k = u[k * per : (k + 1) * per]
            p = law.meter_in_pressure(cyl, *pressures[k], refs[k], u_k, ps, self.u_plan)
            if p is not None and p.real > need:
                need = p.real
        return need + self.demand_margin


class _Inputs:
    """The controller's named input ports: station outputs and the reference.

    Ideal: the true ``joint_state`` and ``<cylinder>_pressures``; realistic: the
    readings, ``joint_position_measured``, ``<cylinder>_piston_position_measured``
    and ``<cylinder>_pressures_measured``. Both read ``supply_pressure_measured``
    (the inversions and the split use it) and ``desired_piston``.
    """

    def __init__(self, system, names, measured: bool):
        n = len(names)
        if measured:
            self.joints = system.DeclareVectorInputPort("joint_position_measured", n)
            self.pistons = [
                system.DeclareVectorInputPort(f"{c}_piston_position_measured", 1) for c in names
            ]
            suffix = "_measured"
        else:
            self.state = system.DeclareVectorInputPort("joint_state", 2 * n)
            suffix = ""
        self.pressures = [system.DeclareVectorInputPort(f"{c}_pressures{suffix}", 2) for c in names]
        self.desired = system.DeclareVectorInputPort("desired_piston", 4 * n)
        self.supply = system.DeclareVectorInputPort("supply_pressure_measured", 1)
        self.p = np.empty(2 * n)  # every cylinder's pressures, gathered

    def pressures_of(self, context):
        return [p.Eval(context).tolist() for p in self.pressures]

    def gather_pressures(self, context):
        """Every cylinder's ``[p_a, p_b]`` in turn, as one array."""
        p = self.p
        for k, port in enumerate(self.pressures):
            p[2 * k : 2 * k + 2] = port.Eval(context)
        return p


def _command_output(system, law, log_port):
    """``valve_command``: every valve's command, the lead of the log row."""
    n = law.num_commands
    system.DeclareVectorOutputPort(
        "valve_command",
        n,
        lambda c, o: o.SetFromVector(log_port.Eval(c)[:n]),
        prerequisites_of_calc={log_port.cache_entry().ticket()},
    )


class IdealVdcController(LeafSystem):
    """Continuous-time VDC with exact state, exact model and exact derivatives."""

    def __init__(self, law: VdcLaw):
        super().__init__()
        self.set_name("vdc_controller")
        self.law = law
        self.inputs = _Inputs(self, law.names, measured=False)
        everything = {self.all_input_ports_ticket(), self.time_ticket()}
        self.adapting = bool(law.adapting)
        size = len(law.theta0)
        if self.adapting:
            # The adapting links' estimated inertial parameters are continuous states.
            self.DeclareContinuousState(BasicVector(list(law.theta0)))
            everything.add(self.xc_ticket())
            self.rate_port = self.DeclareVectorOutputPort(
                "adaptation_rate", size, self._calc_rate, prerequisites_of_calc=everything
            )
            self.DeclareVectorOutputPort(
                "adapted_parameters",
                size,
                lambda c, o: o.SetFromVector(c.get_continuous_state_vector().CopyToVector()),
                prerequisites_of_calc={self.xc_ticket()},
            )
        self.log_port = self.DeclareVectorOutputPort(
            "control_log",
            len(control_log_fields(law.setup, law.names)),
            self._calc,
            prerequisites_of_calc=everything,
        )
        _command_output(self, law, self.log_port)
        self.no_theta = np.zeros(0)
        self.LogView = control_log_view(law.setup, law.names)
        self.DeclareVectorOutputPort(
            "supply_pressure_demand",
            1,
            self._calc_demand,
            prerequisites_of_calc={self.log_port.cache_entry().ticket(), *everything},
        )

    def _calc_demand(self, context, out):
        """``VdcLaw.supply_demand`` from this instant's log row (references and commands)."""
        row = self.LogView(self.log_port.Eval(context))
        setup = self.law.setup
        names = self.law.names
        refs = [tuple(getattr(row, f"{c}_{r}") for r in setup.reference_names) for c in names]
        u = [getattr(row, f"{c}_{v}") for c in names for v in setup.command_names]
        ps = self.inputs.supply.Eval(context).item()
        p = self.inputs.pressures_of(context)
        out.SetFromVector([self.law.supply_demand(p, refs, u, ps)])

    def _theta(self, context):
        if not self.adapting:
            return self.no_theta
        return context.get_continuous_state_vector().CopyToVector()

    def _calc_rate(self, context, out):
        self.law.steps.ideal_adaptation_rate(
            self.inputs.state.Eval(context),
            self.inputs.desired.Eval(context),
            self._theta(context),
            out.get_mutable_value(),
        )

    def DoCalcTimeDerivatives(self, context, derivatives):
        if self.adapting:
            derivatives.get_mutable_vector().SetFromVector(self.rate_port.Eval(context))

    def _calc(self, context, out):
        inputs = self.inputs
        ps = inputs.supply.Eval(context)[0]
        self.law.steps.ideal_output(
            inputs.state.Eval(context),
            inputs.gather_pressures(context),
            ps,
            self.law.available(ps),
            inputs.desired.Eval(context),
            self._theta(context),
            self.rate_port.Eval(context) if self.adapting else self.no_theta,
            out.get_mutable_value(),
        )


def sampled_state_slices(setup: ValveSetup, names, adapting=()) -> tuple:
    """The sampled controller's discrete state as named slices ``(slice, fields)``, in order:
    the log row, the measured positions and filtered velocities, the references' previous
    values and filtered rates, the counters and the adapting links' parameters
    (``theta_fields``, empty when none adapts). The one layout: the names
    (``sampled_state_fields``) and the offsets (``sampled_state_layout``) follow. ``names``:
    the cylinders'; ``adapting``: the adapting links' (``adapting_links``)."""
    refs = [f"{c}_{r}" for c in names for r in setup.reference_names]
    return (
        ("log", control_log_fields(setup, names)),
        ("x", tuple(f"{c}_x" for c in names)),
        ("xdot", tuple(f"{c}_xdot" for c in names)),
        ("prev", tuple(f"{r}_prev" for r in refs)),
        ("rate", tuple(f"{r}_rate" for r in refs)),
        ("started", ("started",)),
        ("saturations", ("saturations",)),
        ("demand", ("supply_pressure_demand",)),
        ("theta", theta_fields(adapting)),
    )


def sampled_state_fields(setup: ValveSetup, names, adapting=()) -> tuple:
    """The sampled controller's discrete state, by name (``sampled_state_slices``)."""
    return tuple(f for _, fields in sampled_state_slices(setup, names, adapting) for f in fields)


def sampled_state_layout(setup: ValveSetup, names, adapting=()) -> compiled.StateLayout:
    """Where each slice of ``sampled_state_slices`` starts, for the compiled steps."""
    slices = sampled_state_slices(setup, names, adapting)
    return compiled.state_layout((s, len(fields)) for s, fields in slices)


class SampledVdcController(LeafSystem):
    """The VDC law on a fixed sample period with zero-order hold (realistic mode).

    It reads the station's sensors (``model.sensors``: the encoders'
    quantized piston positions, the noisy pressures) at each sample.
    Velocities and reference rates are first-order filtered backward
    differences. The discrete state is named by
    ``sampled_state_fields`` (output ``controller_state``; ``held`` reads it).
    """

    def __init__(self, law: VdcLaw):
        super().__init__()
        self.set_name("vdc_controller")
        self.law = law
        setup = law.setup
        self.T = law.period
        names = law.names
        self.inputs = _Inputs(self, names, measured=True)
        self.fields = sampled_state_fields(setup, names, law.adapting_names)
        self.State = namedview("SampledControllerState", self.fields)
        at = law.state_layout
        log = slice(at.log, at.log + len(control_log_fields(setup, names)))
        z0 = np.zeros(len(self.fields))
        z0[at.theta : at.theta + len(law.theta0)] = law.theta0
        self.raw_commands = np.zeros(law.num_commands)  # before saturation, for the demand
        self.x_m = np.zeros(len(names))  # the encoders' readings, gathered
        self.held = np.zeros(law.num_commands)  # the held commands, each cylinder's in turn
        self.state_group = self.DeclareDiscreteState(BasicVector(z0))
        # Each cylinder's held commands also get a state group of their own, so
        # that the chambers read them through C++ state ports at every stage.
        self.per = setup.commands_per_cylinder
        for name in names:
            group = self.DeclareDiscreteState(self.per)
            self.DeclareStateOutputPort(f"{name}_valve_command", group)
        self.DeclarePeriodicDiscreteUpdateEvent(self.T, 0.0, self._update)
        self.DeclareStateOutputPort("controller_state", self.state_group)
        demand, saturations = at.demand, at.saturations
        self.DeclareVectorOutputPort(
            "command_saturations",
            1,
            lambda ctx, o: o.SetFromVector(
                ctx.get_discrete_state(0).value()[saturations : saturations + 1]
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclareVectorOutputPort(
            "supply_pressure_demand",
            1,
            lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[demand : demand + 1]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        log_port = self.DeclareVectorOutputPort(
            "control_log",
            log.stop - log.start,
            lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[log]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        _command_output(self, law, log_port)
        self._declare_required_outputs(setup, at)

    def _declare_required_outputs(self, setup, at):
        """What the power-flow recorder reads, by port: ``required`` (per cylinder
        ``[xdot_r, f_cr, f_pr, *references]`` as held), ``held_motion`` (the measured piston
        positions and filtered velocities), ``sample_time`` (the time of the sample those
        come from, -1 before the first) and, when adapting, ``adapted_parameters``."""
        names = self.law.names
        fields = control_log_fields(setup, names)
        wanted = ("xdot_r", "f_cr", "f_pr", *setup.reference_names)
        rows = [at.log + fields.index(f"{c}_{f}") for c in names for f in wanted]
        ticket = {self.xd_ticket()}
        n = len(names)
        self.DeclareVectorOutputPort(
            "required",
            len(rows),
            lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[rows]),
            prerequisites_of_calc=ticket,
        )
        motion = [*range(at.x, at.x + n), *range(at.xdot, at.xdot + n)]
        self.DeclareVectorOutputPort(
            "held_motion",
            2 * n,
            lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[motion]),
            prerequisites_of_calc=ticket,
        )
        self.DeclareVectorOutputPort(
            "sample_time",
            1,
            self._calc_sample_time,
            prerequisites_of_calc={self.xd_ticket(), self.time_ticket()},
        )
        if self.law.adapting:
            theta = slice(at.theta, at.theta + len(self.law.theta0))
            self.DeclareVectorOutputPort(
                "adapted_parameters",
                len(self.law.theta0),
                lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[theta]),
                prerequisites_of_calc=ticket,
            )

    def _calc_sample_time(self, context, out):
        # A publish at a sample instant sees the state before that sample's update.
        started = context.get_discrete_state(0).value()[self.law.state_layout.started] > 0.5
        T = self.T
        t_k = max(0.0, T * (math.ceil(context.get_time() / T - 1e-6) - 1))
        out.SetAtIndex(0, t_k if started else -1.0)

    def _update(self, context, discrete_state):
        inputs, law = self.inputs, self.law
        x_m = self.x_m
        for k, port in enumerate(inputs.pistons):
            x_m[k] = port.Eval(context)[0]
        p = inputs.gather_pressures(context)
        ps = inputs.supply.Eval(context)[0]
        new = discrete_state.get_mutable_value(0)  # one binding call per group, not two
        held, per = self.held, self.per
        law.steps.sampled_update(
            context.get_discrete_state().value(0),
            x_m,
            inputs.joints.Eval(context),
            p,
            ps,
            law.available(ps),
            inputs.desired.Eval(context),
            new,
            held,
            self.raw_commands,
        )
        for k in range(len(x_m)):  # each cylinder's held commands, in its own group
            discrete_state.get_mutable_value(1 + k)[:] = held[k * per : (k + 1) * per]
        if law.demands:  # the on-demand supply's setpoint, from this sample's law
            n = len(x_m)
            pairs = [p[2 * k : 2 * k + 2].tolist() for k in range(n)]
            m, at = len(law.setup.reference_names), law.state_layout
            refs = [tuple(new[at.prev + k * m : at.prev + (k + 1) * m]) for k in range(n)]
            new[at.demand] = law.supply_demand(pairs, refs, list(self.raw_commands), ps)
        return _SUCCEEDED
