"""The VDC controller as Drake systems, for both valve set-ups and both modes.

* ``IdealVdcController``: continuous time, exact state and exact model. The
  time derivatives of the required pressures (eqs. 18-19) or of ``f_pr``
  (4-way) are directional derivatives along the state derivative, computed by
  complex step through the whole VDC chain, with the joint accelerations from
  the model's own forward dynamics. Lemma 1 then holds to round-off.
* ``SampledVdcController``: a 1 kHz controller with zero-order hold. It sees
  quantized piston positions and noisy pressures, estimates velocities and
  ``dp_r/dt`` by filtered backward differences, and saturates its commands.

Both output ``valve_command`` (SMIMO: ``[u_1a, u_1b, u_2a, u_2b]``; 4-way:
``[u_1, u_2]``, in V) and ``control_log`` (``LOG_FIELDS`` per cylinder).
"""

import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_crane.config import CraneConfig
from drake_crane.control import vdc

LOG_FIELDS = ("xdot_r", "f_cr", "f_pr", "df_pr", "p_ar", "p_br", "dp_ar", "dp_br")


class VdcLaw:
    """Eqs. 16-21 and the 4-way law, given the required quantities."""

    def __init__(self, config: CraneConfig, model: vdc.ControllerModel, splits):
        self.valve = config.valve
        self.model = model
        self.splits = splits
        self.limit = config.hydraulics.command_limit
        self.num_commands = 4 if self.valve == "smimo" else 2
        self.adaptation = config.controller.adaptation
        self.theta0 = model.tilt_body.theta

    def pressure_references(self, k, f_pr, xdot_r, ps):
        """``(p_ar, p_br)`` of the split policy (eq. 17, reconstructed eq. 32)."""
        return self.splits[k].split(f_pr, xdot_r, self.model.lean.cylinders[k], ps)

    def commands(self, x, xdot, xdot_r, f_cr, f_pr, pressures, refs, rates, ps):
        """Unsaturated valve commands and the log row.

        ``refs``/``rates``: per cylinder ``(p_ar, p_br)`` and their rates for
        SMIMO, or ``f_pr`` and its rate for 4-way.
        """
        u, log = [], []
        smimo = self.valve == "smimo"
        for k, cyl in enumerate(self.model.lean.cylinders):
            p_a, p_b = pressures[k]
            if smimo:
                (p_ar, p_br), (dp_ar, dp_br) = refs[k], rates[k]
                u1, u2, _, _ = cyl.smimo(
                    x[k], xdot[k], xdot_r[k], p_a, p_b, p_ar, p_br, dp_ar, dp_br, ps
                )
                u += (u1, u2)
                log += (xdot_r[k], f_cr[k], f_pr[k], 0.0, p_ar, p_br, dp_ar, dp_br)
            else:
                u1, _ = cyl.four_way(x[k], xdot[k], xdot_r[k], p_a, p_b, refs[k], rates[k], ps)
                u.append(u1)
                log += (xdot_r[k], f_cr[k], refs[k], rates[k], 0.0, 0.0, 0.0, 0.0)
        return u, log

    def references(self, f_pr, xdot_r, ps):
        """Per cylinder: ``(p_ar, p_br)`` (SMIMO) or ``f_pr`` (4-way), under supply ``ps``."""
        if self.valve == "smimo":
            return [self.pressure_references(k, f_pr[k], xdot_r[k], ps) for k in (0, 1)]
        return list(f_pr)

    def saturate(self, u):
        lim = self.limit
        return [-lim if v < -lim else lim if v > lim else v for v in u]


def _inputs(system):
    system._state = system.DeclareVectorInputPort("plant_state", 4)
    system._pressures = [
        system.DeclareVectorInputPort(f"{name}_pressures", 2) for name in ("lift", "tilt")
    ]
    system._desired = system.DeclareVectorInputPort("desired_piston", 8)
    # A supply-line pressure transducer: the inversions and the split use it.
    system._supply = system.DeclareVectorInputPort("supply_pressure", 1)


def _command_outputs(system, law, log_port, per_cylinder=True):
    """``valve_command`` (all valves) and, unless the system declares its own, one port
    per cylinder: slices of the log row."""
    n, per = law.num_commands, law.num_commands // 2
    ticket = {log_port.cache_entry().ticket()}
    system.DeclareVectorOutputPort(
        "valve_command",
        n,
        lambda c, o: o.SetFromVector(log_port.Eval(c)[:n]),
        prerequisites_of_calc=ticket,
    )
    for k, name in enumerate(("lift", "tilt") if per_cylinder else ()):
        system.DeclareVectorOutputPort(
            f"{name}_valve_command",
            per,
            lambda c, o, k=k: o.SetFromVector(log_port.Eval(c)[k * per : (k + 1) * per]),
            prerequisites_of_calc=ticket,
        )


def _read_pressures(system, context):
    return [p.Eval(context).tolist() for p in system._pressures]


class IdealVdcController(LeafSystem):
    """Continuous-time VDC with exact state, exact model and exact derivatives."""

    def __init__(self, law: VdcLaw):
        super().__init__()
        self.set_name("vdc_controller")
        self.law = law
        _inputs(self)
        n = law.num_commands
        everything = {self.all_input_ports_ticket(), self.time_ticket()}
        self.adapting = law.adaptation.enabled
        if self.adapting:
            # O2's estimated inertial parameters are continuous states.
            self.DeclareContinuousState(BasicVector(list(law.theta0)))
            everything.add(self.xc_ticket())
            self._rate = self.DeclareVectorOutputPort(
                "adaptation_rate", 4, self._calc_rate, prerequisites_of_calc=everything
            )
            self.DeclareVectorOutputPort(
                "adapted_parameters",
                4,
                lambda c, o: o.SetFromVector(c.get_continuous_state_vector().CopyToVector()),
                prerequisites_of_calc={self.xc_ticket()},
            )
        self._log = self.DeclareVectorOutputPort(
            "control_log", n + 2 * len(LOG_FIELDS), self._calc, prerequisites_of_calc=everything
        )
        _command_outputs(self, law, self._log)

    def _theta(self, context):
        if not self.adapting:
            return None
        return tuple(context.get_continuous_state_vector().CopyToVector())

    def _calc_rate(self, context, out):
        s = self._state.Eval(context)
        d = self._desired.Eval(context)
        theta = self._theta(context)
        req = vdc.required(self.law.model, s[:2], s[2:], d[0:2], d[2:4], d[4:6], theta2=theta)
        out.SetFromVector(vdc.adaptation_rate(req.chain, theta, self.law.adaptation))

    def DoCalcTimeDerivatives(self, context, derivatives):
        if self.adapting:
            derivatives.get_mutable_vector().SetFromVector(self._rate.Eval(context))

    def _calc(self, context, out):
        q1, q2, w1, w2 = self._state.Eval(context).tolist()
        q, qd = (q1, q2), (w1, w2)
        p = _read_pressures(self, context)
        ps = self._supply.Eval(context).item()
        d = self._desired.Eval(context).tolist()
        law = self.law
        model = law.model
        theta = self._theta(context)
        dtheta = self._rate.Eval(context).tolist() if self.adapting else None
        c1, c2 = model.lean.cylinders
        xdot = (c1.piston(q1)[1] * w1, c2.piston(q2)[1] * w2)
        qdd = vdc.forward_dynamics(model, q, qd, vdc.model_cylinder_forces(model, p, xdot))

        def along(eps):
            x, xdot, xdot_r, _, chain, f_pr = vdc.required_along_fields(
                model, eps, q, qd, qdd, d, theta, dtheta
            )
            refs = law.references(f_pr, xdot_r, ps)
            flat = (*refs[0], *refs[1]) if law.valve == "smimo" else tuple(refs)
            return (*flat, *x, *xdot, *xdot_r, *chain[4], *f_pr)

        value, rate = vdc.complex_step(along)
        m = 4 if law.valve == "smimo" else 2
        if m == 4:
            refs = [value[0:2], value[2:4]]
            rates = [rate[0:2], rate[2:4]]
        else:
            refs, rates = list(value[0:2]), list(rate[0:2])
        kin = [value[m + 2 * i : m + 2 * i + 2] for i in range(5)]  # x, xdot, xdot_r, f_cr, f_pr
        u, log = law.commands(*kin, p, refs, rates, ps)
        out.SetFromVector(law.saturate(u) + log)


class SampledVdcController(LeafSystem):
    """The VDC law on a fixed sample period with zero-order hold (realistic mode).

    Sensors: piston positions quantized to the encoder resolution, pressures
    with Gaussian noise from a table drawn once with a fixed seed (so that runs
    are bit-reproducible). Velocities and reference rates are first-order
    filtered backward differences.
    """

    def __init__(self, law: VdcLaw, config: CraneConfig, duration: float):
        super().__init__()
        self.set_name("vdc_controller")
        self.law = law
        c = config.controller
        self.T = c.sample_period
        self.resolution = config.sensors.encoder_resolution
        self.filter = 1.0 - math.exp(-2 * math.pi * c.rate_filter_hz * self.T)
        steps = int(math.ceil(duration / self.T)) + 2
        rng = np.random.default_rng(config.sensors.seed)
        noise = rng.normal(0.0, config.sensors.pressure_noise_std, size=(steps, 4))
        self.noise = [tuple(row) for row in noise.tolist()]
        _inputs(self)
        n = law.num_commands
        self.n_log = n + 2 * len(LOG_FIELDS)
        self.n_ref = 4 if law.valve == "smimo" else 2
        # [log row, commands first | x_prev xdot_f | ref_prev | rate_f | started, saturations
        #  | theta_hat (O2's adapted inertial parameters)]
        self._layout = np.cumsum([self.n_log, 2, 2, self.n_ref, self.n_ref, 1, 1, 4])
        self._offsets = [int(i) for i in self._layout]
        z0 = np.zeros(int(self._layout[-1]))
        z0[-4:] = law.theta0
        self._xd = self.DeclareDiscreteState(BasicVector(z0))
        # Each cylinder's held commands also get a state group of their own, so
        # that the chambers read them through C++ state ports at every stage.
        self.per = n // 2
        for name in ("lift", "tilt"):
            group = self.DeclareDiscreteState(self.per)
            self.DeclareStateOutputPort(f"{name}_valve_command", group)
        self.DeclarePeriodicDiscreteUpdateEvent(self.T, 0.0, self._update)
        self.DeclareStateOutputPort("controller_state", self._xd)
        log = self.DeclareVectorOutputPort(
            "control_log",
            self.n_log,
            lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[: self.n_log]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        _command_outputs(self, law, log, per_cylinder=False)

    def saturation_count(self, context):
        return int(context.get_discrete_state(0).value()[self._layout[5]])

    def _update(self, context, discrete_state):
        z = context.get_discrete_state(0).value().tolist()
        L0, L1, L2, L3, L4, L5, L6, _ = self._offsets
        law = self.law
        lean = law.model.lean
        T, a = self.T, self.filter
        # Encoders: piston position quantized; joint angle by the closed-form inverse.
        c1, c2 = lean.cylinders
        s1, s2, _, _ = self._state.Eval(context).tolist()
        x = [c1.piston(s1)[0], c2.piston(s2)[0]]
        r = self.resolution
        if r > 0:
            x = [round(x[0] / r) * r, round(x[1] / r) * r]
        links = law.model.geometry.cylinders
        q = (links[0].joint_angle(x[0]), links[1].joint_angle(x[1]))
        started = z[L4] > 0
        x_prev = z[L0:L1] if started else x
        v1, v2 = z[L1], z[L1 + 1]
        xdot = [v1 + a * ((x[0] - x_prev[0]) / T - v1), v2 + a * ((x[1] - x_prev[1]) / T - v2)]
        kin = (c1.piston(q[0]), c2.piston(q[1]))
        qd = (xdot[0] / kin[0][1], xdot[1] / kin[1][1])
        n = self.noise[min(round(context.get_time() / T), len(self.noise) - 1)]
        (pa1, pb1), (pa2, pb2) = _read_pressures(self, context)
        p = [(pa1 + n[0], pb1 + n[1]), (pa2 + n[2], pb2 + n[3])]
        ps = self._supply.Eval(context).item()
        d = self._desired.Eval(context).tolist()
        adapting = law.adaptation.enabled
        theta = z[L6:]
        x_m, xdot_m, xdot_r, _, chain, f_pr = vdc.required_fields(
            lean, math, kin, q, qd, d, True, theta if adapting else None
        )
        if adapting:
            dtheta = vdc.adaptation_rate(vdc.ChainResult(*chain), theta, law.adaptation)
            theta = [t + T * v for t, v in zip(theta, dtheta)]
        refs = law.references(f_pr, xdot_r, ps)
        flat = [*refs[0], *refs[1]] if law.valve == "smimo" else refs
        prev = z[L2:L3] if started else flat
        rate = [f + a * ((v - w) / T - f) for f, v, w in zip(z[L3:L4], flat, prev)]
        rates = [rate[0:2], rate[2:4]] if law.valve == "smimo" else rate
        u, log = law.commands(x_m, xdot_m, xdot_r, chain[4], f_pr, p, refs, rates, ps)
        us = law.saturate(u)
        sat = z[L5] + sum([v != w for v, w in zip(u, us)])
        new = us + log + x + xdot + flat + rate + [1.0, sat] + theta
        discrete_state.get_mutable_vector(0).SetFromVector(new)
        discrete_state.get_mutable_vector(1).SetFromVector(us[: self.per])
        discrete_state.get_mutable_vector(2).SetFromVector(us[self.per :])
        return EventStatus.Succeeded()
