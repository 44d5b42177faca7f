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
and ``control_log``, whose fields ``control_log_fields(setup)`` names (a
``namedview`` reads it by name).
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_crane.config import CYLINDERS, CraneConfig
from drake_crane.control import vdc
from drake_crane.control.setups import ValveSetup
from drake_crane.model.supplies import make_supply

THETA_FIELDS = ("theta_m", "theta_mx", "theta_mz", "theta_I")  # O2's inertial parameters


def control_log_fields(setup: ValveSetup) -> tuple:
    """The ``control_log`` fields: every command, then each cylinder's log fields."""
    commands = [f"{c}_{u}" for c in CYLINDERS for u in setup.command_names]
    return (*commands, *(f"{c}_{f}" for c in CYLINDERS for f in setup.log_fields()))


def control_log_view(setup: ValveSetup):
    """A ``namedview`` class over a ``control_log`` vector or its ``fields x samples`` log."""
    return namedview(f"{type(setup).__name__}ControlLog", control_log_fields(setup))


class VdcLaw:
    """Eqs. 16-23 (``vdc``) with the set-up's per-cylinder laws on top."""

    def __init__(self, config: CraneConfig, model: vdc.ControllerModel, setup: ValveSetup, laws):
        self.setup = setup
        self.model = model
        self.laws = laws
        self.limit = config.hydraulics.command_limit
        self.num_commands = setup.num_commands(len(laws))
        self.adaptation = config.controller.adaptation
        self.theta0 = model.tilt_body.theta
        supply = make_supply(config)
        self.available = supply.available_pressure
        self.demands = supply.takes_setpoint  # the sampled controller computes its demand
        self.demand_margin = config.supply.on_demand.margin
        # meter-in valves plan for the same share of full opening as the split's meter-out
        self.u_plan = vdc.OUTFLOW_HEADROOM * self.limit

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
        plus ``supply.on_demand.margin``; the margin alone if no chamber meters in.
        """
        per = self.setup.commands_per_cylinder
        need = 0.0
        for k, (law, cyl) in enumerate(zip(self.laws, self.model.lean.cylinders)):
            u_k = u[k * per : (k + 1) * per]
            p = law.meter_in_pressure(cyl, *pressures[k], refs[k], u_k, ps, self.u_plan)
            if p is not None and p.real > need:
                need = p.real
        return need + self.demand_margin

    def commands(self, x, xdot, xdot_r, f_cr, f_pr, pressures, refs, rates, ps):
        """Unsaturated valve commands and the log row (``control_log_fields`` after the
        commands)."""
        u, log = [], []
        for k, (law, cyl) in enumerate(zip(self.laws, self.model.lean.cylinders)):
            p_a, p_b = pressures[k]
            u += law.command(cyl, x[k], xdot[k], xdot_r[k], p_a, p_b, refs[k], rates[k], ps)
            log += (xdot_r[k], f_cr[k], f_pr[k], *law.log_values(refs[k], rates[k]))
        return u, log

    def saturate(self, u):
        lim = self.limit
        return [-lim if v < -lim else lim if v > lim else v for v in u]


def _split(flat, sizes):
    """``flat`` cut into consecutive tuples of ``sizes``."""
    out, i = [], 0
    for n in sizes:
        out.append(tuple(flat[i : i + n]))
        i += n
    return out


class _Inputs:
    """The controller's named input ports (the sensors it reads)."""

    def __init__(self, system):
        self.state = system.DeclareVectorInputPort("plant_state", 4)
        self.pressures = [system.DeclareVectorInputPort(f"{c}_pressures", 2) for c in CYLINDERS]
        self.desired = system.DeclareVectorInputPort("desired_piston", 8)
        # A supply-line pressure transducer: the inversions and the split use it.
        self.supply = system.DeclareVectorInputPort("supply_pressure", 1)

    def pressures_of(self, context):
        return [p.Eval(context).tolist() for p in self.pressures]


def _command_outputs(system, law, log_port, per_cylinder=True):
    """``valve_command`` (all valves) and, unless the system declares its own, one port
    per cylinder: slices of the log row."""
    n, per = law.num_commands, law.setup.commands_per_cylinder
    ticket = {log_port.cache_entry().ticket()}
    system.DeclareVectorOutputPort(
        "valve_command",
        n,
        lambda c, o: o.SetFromVector(log_port.Eval(c)[:n]),
        prerequisites_of_calc=ticket,
    )
    for k, name in enumerate(CYLINDERS if per_cylinder else ()):
        system.DeclareVectorOutputPort(
            f"{name}_valve_command",
            per,
            lambda c, o, k=k: o.SetFromVector(log_port.Eval(c)[k * per : (k + 1) * per]),
            prerequisites_of_calc=ticket,
        )


class IdealVdcController(LeafSystem):
    """Continuous-time VDC with exact state, exact model and exact derivatives."""

    def __init__(self, law: VdcLaw):
        super().__init__()
        self.set_name("vdc_controller")
        self.law = law
        self.inputs = _Inputs(self)
        everything = {self.all_input_ports_ticket(), self.time_ticket()}
        self.adapting = law.adaptation.enabled
        if self.adapting:
            # O2's estimated inertial parameters are continuous states.
            self.DeclareContinuousState(BasicVector(list(law.theta0)))
            everything.add(self.xc_ticket())
            self.rate_port = self.DeclareVectorOutputPort(
                "adaptation_rate", 4, self._calc_rate, prerequisites_of_calc=everything
            )
            self.DeclareVectorOutputPort(
                "adapted_parameters",
                4,
                lambda c, o: o.SetFromVector(c.get_continuous_state_vector().CopyToVector()),
                prerequisites_of_calc={self.xc_ticket()},
            )
        self.log_port = self.DeclareVectorOutputPort(
            "control_log",
            len(control_log_fields(law.setup)),
            self._calc,
            prerequisites_of_calc=everything,
        )
        _command_outputs(self, law, self.log_port)
        self.ref_sizes = [len(law.setup.reference_names)] * len(law.laws)
        self.LogView = control_log_view(law.setup)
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
        refs = [tuple(getattr(row, f"{c}_{r}") for r in setup.reference_names) for c in CYLINDERS]
        u = [getattr(row, f"{c}_{v}") for c in CYLINDERS for v in setup.command_names]
        ps = self.inputs.supply.Eval(context).item()
        p = self.inputs.pressures_of(context)
        out.SetFromVector([self.law.supply_demand(p, refs, u, ps)])

    def _theta(self, context):
        if not self.adapting:
            return None
        return tuple(context.get_continuous_state_vector().CopyToVector())

    def _calc_rate(self, context, out):
        s = self.inputs.state.Eval(context)
        d = self.inputs.desired.Eval(context)
        theta = self._theta(context)
        req = vdc.required(self.law.model, s[:2], s[2:], d[0:2], d[2:4], d[4:6], theta2=theta)
        out.SetFromVector(vdc.adaptation_rate(req.chain, theta, self.law.adaptation))

    def DoCalcTimeDerivatives(self, context, derivatives):
        if self.adapting:
            derivatives.get_mutable_vector().SetFromVector(self.rate_port.Eval(context))

    def _calc(self, context, out):
        q1, q2, w1, w2 = self.inputs.state.Eval(context).tolist()
        q, qd = (q1, q2), (w1, w2)
        p = self.inputs.pressures_of(context)
        ps = self.inputs.supply.Eval(context).item()
        d = self.inputs.desired.Eval(context).tolist()
        law = self.law
        model = law.model
        theta = self._theta(context)
        dtheta = self.rate_port.Eval(context).tolist() if self.adapting else None
        c1, c2 = model.lean.cylinders
        xdot = (c1.piston(q1)[1] * w1, c2.piston(q2)[1] * w2)
        qdd = vdc.forward_dynamics(model, q, qd, vdc.model_cylinder_forces(model, p, xdot))

        def along(eps):
            x, xdot, xdot_r, _, chain, f_pr = vdc.required_along_fields(
                model, eps, q, qd, qdd, d, theta, dtheta
            )
            refs = law.references(f_pr, xdot_r, ps)
            return (*(r for ref in refs for r in ref), *x, *xdot, *xdot_r, *chain[4], *f_pr)

        value, rate = vdc.complex_step(along)
        m = sum(self.ref_sizes)
        refs, rates = _split(value[:m], self.ref_sizes), _split(rate[:m], self.ref_sizes)
        kin = [value[m + 2 * i : m + 2 * i + 2] for i in range(5)]  # x, xdot, xdot_r, f_cr, f_pr
        u, log = law.commands(*kin, p, refs, rates, ps)
        out.SetFromVector(law.saturate(u) + log)


@dc.dataclass
class Held:
    """What a sampled controller holds after its last sample, by name.

    ``rows``: per cylinder ``{field: value}`` over ``setup.log_fields()``;
    ``x``/``xdot``: the measured piston positions and filtered velocities;
    ``theta``: O2's adapted parameters (``None`` without adaptation).
    """

    started: bool
    x: tuple
    xdot: tuple
    theta: tuple | None
    rows: list
    saturations: int


def sampled_state_fields(setup: ValveSetup) -> tuple:
    """The sampled controller's discrete state, by name: the log row, then the filters."""
    refs = [f"{c}_{r}" for c in CYLINDERS for r in setup.reference_names]
    return (
        *control_log_fields(setup),
        *(f"{c}_x" for c in CYLINDERS),
        *(f"{c}_xdot" for c in CYLINDERS),
        *(f"{r}_prev" for r in refs),
        *(f"{r}_rate" for r in refs),
        "started",
        "saturations",
        "supply_pressure_demand",
        *THETA_FIELDS,
    )


class SampledVdcController(LeafSystem):
    """The VDC law on a fixed sample period with zero-order hold (realistic mode).

    Sensors: piston positions quantized to the encoder resolution, pressures
    with Gaussian noise from a table drawn once with a fixed seed (so that runs
    are bit-reproducible). Velocities and reference rates are first-order
    filtered backward differences. The discrete state is named by
    ``sampled_state_fields`` (output ``controller_state``; ``held`` reads it).
    """

    def __init__(self, law: VdcLaw, config: CraneConfig, duration: float):
        super().__init__()
        self.set_name("vdc_controller")
        self.law = law
        setup = law.setup
        c = config.controller
        self.T = c.sample_period
        self.resolution = config.sensors.encoder_resolution
        self.filter = 1.0 - math.exp(-2 * math.pi * c.rate_filter_hz * self.T)
        steps = int(math.ceil(duration / self.T)) + 2
        rng = np.random.default_rng(config.sensors.seed)
        noise = rng.normal(0.0, config.sensors.pressure_noise_std, size=(steps, 4))
        self.noise = [tuple(row) for row in noise.tolist()]
        self.inputs = _Inputs(self)
        self.fields = sampled_state_fields(setup)
        self.State = namedview("SampledControllerState", self.fields)
        at = {name: i for i, name in enumerate(self.fields)}
        self.n_log = len(control_log_fields(setup))
        self.ref_sizes = [len(setup.reference_names)] * len(law.laws)
        # Offsets of the state groups, used only inside this class's update.
        c0 = CYLINDERS[0]
        n_ref = sum(self.ref_sizes)
        self._x, self._xdot = at[f"{c0}_x"], at[f"{c0}_xdot"]
        self._prev = at["started"] - 2 * n_ref
        self._rate = at["started"] - n_ref
        self._started, self._theta = at["started"], at[THETA_FIELDS[0]]
        z0 = np.zeros(len(self.fields))
        z0[self._theta :] = law.theta0
        self.state_group = self.DeclareDiscreteState(BasicVector(z0))
        # Each cylinder's held commands also get a state group of their own, so
        # that the chambers read them through C++ state ports at every stage.
        self.per = setup.commands_per_cylinder
        for name in CYLINDERS:
            group = self.DeclareDiscreteState(self.per)
            self.DeclareStateOutputPort(f"{name}_valve_command", group)
        self.DeclarePeriodicDiscreteUpdateEvent(self.T, 0.0, self._update)
        self.DeclareStateOutputPort("controller_state", self.state_group)
        demand = at["supply_pressure_demand"]
        self.DeclareVectorOutputPort(
            "supply_pressure_demand",
            1,
            lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[demand : demand + 1]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        log = self.DeclareVectorOutputPort(
            "control_log",
            self.n_log,
            lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[: self.n_log]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        _command_outputs(self, law, log, per_cylinder=False)

    def held(self, z) -> Held:
        """The named contents of a ``controller_state`` vector ``z``."""
        s = self.State(z)
        fields = self.law.setup.log_fields()
        rows = [{f: getattr(s, f"{c}_{f}") for f in fields} for c in CYLINDERS]
        adapting = self.law.adaptation.enabled
        return Held(
            started=s.started > 0.5,
            x=tuple(getattr(s, f"{c}_x") for c in CYLINDERS),
            xdot=tuple(getattr(s, f"{c}_xdot") for c in CYLINDERS),
            theta=tuple(getattr(s, f) for f in THETA_FIELDS) if adapting else None,
            rows=rows,
            saturations=int(s.saturations),
        )

    def saturation_count(self, context):
        return self.held(context.get_discrete_state(0).value()).saturations

    def _update(self, context, discrete_state):
        z = context.get_discrete_state(0).value().tolist()
        law = self.law
        lean = law.model.lean
        T, a = self.T, self.filter
        X, XD, PREV, RATE, S, TH = (
            self._x,
            self._xdot,
            self._prev,
            self._rate,
            self._started,
            self._theta,
        )
        # Encoders: piston position quantized; joint angle by the closed-form inverse.
        c1, c2 = lean.cylinders
        s1, s2, _, _ = self.inputs.state.Eval(context).tolist()
        x = [c1.piston(s1)[0], c2.piston(s2)[0]]
        r = self.resolution
        if r > 0:
            x = [round(x[0] / r) * r, round(x[1] / r) * r]
        links = law.model.geometry.cylinders
        q = (links[0].joint_angle(x[0]), links[1].joint_angle(x[1]))
        started = z[S] > 0
        x_prev = z[X : X + 2] if started else x
        v1, v2 = z[XD], z[XD + 1]
        xdot = [v1 + a * ((x[0] - x_prev[0]) / T - v1), v2 + a * ((x[1] - x_prev[1]) / T - v2)]
        kin = (c1.piston(q[0]), c2.piston(q[1]))
        qd = (xdot[0] / kin[0][1], xdot[1] / kin[1][1])
        n = self.noise[min(round(context.get_time() / T), len(self.noise) - 1)]
        (pa1, pb1), (pa2, pb2) = self.inputs.pressures_of(context)
        p = [(pa1 + n[0], pb1 + n[1]), (pa2 + n[2], pb2 + n[3])]
        ps = self.inputs.supply.Eval(context).item()
        d = self.inputs.desired.Eval(context).tolist()
        adapting = law.adaptation.enabled
        theta = z[TH:]
        x_m, xdot_m, xdot_r, _, chain, f_pr = vdc.required_fields(
            lean, math, kin, q, qd, d, True, theta if adapting else None
        )
        if adapting:
            dtheta = vdc.adaptation_rate(vdc.ChainResult(*chain), theta, law.adaptation)
            theta = [t + T * v for t, v in zip(theta, dtheta)]
        refs = law.references(f_pr, xdot_r, ps)
        flat = [r for ref in refs for r in ref]
        prev = z[PREV:RATE] if started else flat
        rate = [f + a * ((v - w) / T - f) for f, v, w in zip(z[RATE:S], flat, prev)]
        u, log = law.commands(
            x_m, xdot_m, xdot_r, chain[4], f_pr, p, refs, _split(rate, self.ref_sizes), ps
        )
        us = law.saturate(u)
        sat = z[S + 1] + sum([v != w for v, w in zip(u, us)])
        demand = law.supply_demand(p, refs, u, ps) if law.demands else 0.0
        new = us + log + x + xdot + flat + rate + [1.0, sat, demand] + theta
        discrete_state.get_mutable_vector(0).SetFromVector(new)
        discrete_state.get_mutable_vector(1).SetFromVector(us[: self.per])
        discrete_state.get_mutable_vector(2).SetFromVector(us[self.per :])
        return EventStatus.Succeeded()
