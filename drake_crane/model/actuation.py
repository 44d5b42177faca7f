"""One cylinder's actuation as one compiled block: valves, chambers, kinematics, force.

The physics is the model functions of ``hydraulics`` (eqs. 6-13), ``cylinders``
(end stops), ``friction`` (eq. 5) and ``geometry`` (law of cosines), evaluated
once on Drake symbolic variables here and turned into numba code by
``codegen``. The block is a small Diagram: ``kernel``, a Python system that
calls the compiled code once per integrator stage, and ``state``, a C++
``Integrator`` that holds its continuous state, so that no other Python runs
at a stage. The kernel has two output ports: ``evaluation`` (the state
derivatives and every signal) and ``state_signals`` (the subset that depends
on the state and time alone, such as the pressures), which a controller with
direct feedthrough can read without an algebraic loop.

The state, in the units the error control weighs alike: the return volume
[L]; with a spool model each valve's spool position ``s`` and scaled rate
``r = s'/w`` [V]; ``p_a, p_b`` as MPa offsets from ``p0``; ``E`` (eq. 33)
[kJ]; the supply volume [L]; the four held times [s]; the two throttling
losses [kJ]; the end-stop work and the seals' friction work [kJ]. All start
at zero.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake import symbolic as sym
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, Integrator

from drake_crane.model import codegen, friction
from drake_crane.model.cylinders import end_stop_force
from drake_crane.model.hydraulics import MPA, chamber_rates, held_rate, throttling_power
from drake_crane.model.scalar import clamp, maximum, where

# Output signals, in order, with their sizes; ``n`` is the number of valve commands.
STATE_SIGNALS = (
    ("pressures", 2),
    ("supply_pressure", 1),
    ("pressure_force", 1),
    ("energy", 2),
    ("held_time", 4),
    ("throttling_loss", 2),
    ("return_volume", 1),
    ("friction_work", 1),
    ("end_stop_work", 1),
)


def signals(n):
    """All signals of ``evaluation`` after the derivatives, with their sizes."""
    return (
        *STATE_SIGNALS,
        ("flows", 4),
        ("valve_opening", n),
        ("piston_state", 2),
        ("generalized_force", 1),
        ("cylinder_force", 1),
        ("friction_force", 1),
        ("end_stop_force", 1),
    )


@dc.dataclass(frozen=True)
class ActuatorExpressions:
    """The symbolic model of one cylinder's actuation.

    ``time``, ``state``, ``command`` (valve commands [V]) and ``joint``
    (``[q, qdot]`` of the cylinder's joint) are the variables; ``dynamics`` the
    state derivatives; ``values`` every signal of ``signals(n)``, flattened.
    """

    time: sym.Variable
    state: tuple
    command: tuple
    joint: tuple
    dynamics: tuple
    values: tuple

    @property
    def num_commands(self):
        return len(self.command)

    def state_signal_count(self):
        return sum(size for _, size in STATE_SIGNALS)


def actuator_expressions(
    flows, n, supply_pressure, cyl, h, linkage, p0, spool=None, opening_limits=None
) -> ActuatorExpressions:
    """Assemble one cylinder's actuation from the model functions.

    ``flows(opening, p_a, p_b, ps)``: the valve set-up's ``Q_a, Q_b, Q_sa, Q_sb``
    from its ``n`` valve openings;
    ``supply_pressure(t)``: the plant's supply pressure; ``linkage``: the
    cylinder's ``CylinderLinkage``; ``p0``: the initial chamber pressures [Pa];
    ``spool``: a ``SpoolConfig`` or ``None`` (ideal valves); ``opening_limits``:
    each valve's opening cap (a stuck-valve fault), or ``None``.
    """
    t = sym.Variable("t")
    limits = opening_limits or (math.inf,) * n
    u = sym.MakeVectorVariable(n, "u")
    joint = sym.MakeVectorVariable(2, "joint")
    n_valve = 1 + (2 * n if spool else 0)
    state = sym.MakeVectorVariable(n_valve + 12, "x")
    y, z = state[:n_valve], state[n_valve:]
    pr = h.return_pressure
    lo, hi = pr / MPA, h.supply_pressure / MPA

    # Kinematics: the pin-to-pin length by the law of cosines.
    x, J, _ = linkage.piston(sym.Expression(joint[0]))
    xdot = J * joint[1]

    # Chambers held in [p_return, p_supply] by make-up and relief valves.
    raw = [p0[0] / MPA + z[0], p0[1] / MPA + z[1]]
    p_a, p_b = (clamp(r, lo, hi) * MPA for r in raw)
    ps = supply_pressure(sym.Expression(t))

    # Valves (eqs. 7-9): the spool follows the command as a second-order lag.
    commands = [sym.Expression(c) for c in u]
    positions = [sym.Expression(y[1 + 2 * i]) for i in range(n)] if spool else commands
    opening = [s if math.isinf(lim) else clamp(s, -lim, lim) for s, lim in zip(positions, limits)]
    q_a, q_b, qs_a, qs_b = valve_flows = flows(opening, p_a, p_b, ps)
    rates = [(qs_a - q_a + qs_b - q_b) * 1e3]
    if spool:
        om = 2 * math.pi * spool.natural_frequency_hz
        for i in range(n):
            s, r = y[1 + 2 * i], y[2 + 2 * i]
            rates += [om * r, om * (commands[i] - s) - 2 * spool.damping * om * r]

    # Chambers (eqs. 10-11) and their energy books (eq. 33).
    dp = chamber_rates(p_a, p_b, q_a, q_b, x, xdot, cyl, h.bulk_modulus)
    rates += [held_rate(r, d / MPA, lo, hi) for r, d in zip(raw, dp)]
    power = p_a * maximum(qs_a, 0.0) + p_b * maximum(qs_b, 0.0)  # eq. 33 integrand
    rates += [power * 1e-3, (maximum(qs_a, 0.0) + maximum(qs_b, 0.0)) * 1e3]
    rates += [where(b, 1.0, 0.0) for r in raw for b in (r <= lo, r >= hi)]
    rates += [loss * 1e-3 for loss in throttling_power(p_a, p_b, valve_flows, ps, pr)]

    # The cylinder's force on its joint (eqs. 5-6), end stops and the seals' work.
    f_p = cyl.area_a * p_a - cyl.area_b * p_b  # eq. 6
    f_f = friction.friction_force(xdot, cyl.friction)
    f_e = end_stop_force(x, xdot, cyl.stroke, h)
    f_c = f_p - f_f + f_e  # eq. 5
    rates += [f_e * xdot * 1e-3, f_f * xdot * 1e-3]

    values = [
        *(p_a, p_b, ps, f_p, z[2] * 1e3, z[3] * 1e-3, *z[4:8], z[8] * 1e3, z[9] * 1e3),
        y[0] * 1e-3,
        z[11] * 1e3,
        z[10] * 1e3,
        *valve_flows,
        *opening,
        x,
        xdot,
        J * f_c,
        f_c,
        f_f,
        f_e,
    ]
    return ActuatorExpressions(t, tuple(state), tuple(u), tuple(joint), tuple(rates), tuple(values))


class ActuatorKernel(LeafSystem):
    """Calls the compiled actuation code: one Python call per integrator stage.

    Inputs ``state`` (from the Integrator), ``valve_command`` and
    ``plant_state`` ``[q1, q2, v1, v2]`` (the joint ``joint_index`` is
    picked). Outputs ``evaluation`` (derivatives, then ``signals(n)``) and
    ``state_signals`` (``STATE_SIGNALS``, from state and time alone).
    """

    def __init__(self, model: ActuatorExpressions, joint_index, name="kernel"):
        super().__init__()
        self.set_name(name)
        k = joint_index
        plant_state = sym.MakeVectorVariable(4, "plant_state")
        joint = {model.joint[0]: plant_state[k], model.joint[1]: plant_state[2 + k]}

        def on_plant(e):
            if isinstance(e, sym.Variable):
                e = sym.Expression(e)
            return e.Substitute(joint) if isinstance(e, sym.Expression) else e

        arguments = ([model.time], model.state, model.command, plant_state)
        everything = [on_plant(e) for e in (*model.dynamics, *model.values)]
        label = f"actuator {name}"
        self._evaluate = codegen.compile_kernel(label, arguments, everything)
        n_state = model.state_signal_count()
        self._state_only = codegen.compile_kernel(
            f"{label} (state signals)", ([model.time], model.state), model.values[:n_state]
        )
        self._time = np.zeros(1)
        n = len(model.state)
        self._x = self.DeclareVectorInputPort("state", n)
        self._u = self.DeclareVectorInputPort("valve_command", len(model.command))
        self._q = self.DeclareVectorInputPort("plant_state", 4)
        self.DeclareVectorOutputPort("evaluation", len(everything), self._calc)
        self.DeclareVectorOutputPort(
            "state_signals",
            n_state,
            self._calc_state,
            prerequisites_of_calc={self.time_ticket(), self._x.ticket()},
        )

    def _calc(self, context, out):
        t = self._time
        t[0] = context.get_time()
        self._evaluate(
            t,
            self._x.Eval(context),
            self._u.Eval(context),
            self._q.Eval(context),
            out.get_mutable_value(),
        )

    def _calc_state(self, context, out):
        t = self._time
        t[0] = context.get_time()
        self._state_only(t, self._x.Eval(context), out.get_mutable_value())


class ActuatorBlock(Diagram):
    """``ActuatorKernel`` with its state in a C++ ``Integrator``, signals on named ports.

    Inputs ``valve_command`` [V] and ``plant_state``; outputs every name of
    ``signals(n)``: those of ``STATE_SIGNALS`` come from the kernel's
    ``state_signals`` port, so they have no direct feedthrough.
    """

    def __init__(self, model: ActuatorExpressions, joint_index, name):
        super().__init__()
        n = model.num_commands
        builder = DiagramBuilder()
        kernel = builder.AddSystem(ActuatorKernel(model, joint_index))
        state = builder.AddSystem(Integrator(len(model.state)))
        state.set_name("state")
        split = builder.AddSystem(
            Demultiplexer([len(model.dynamics)] + [size for _, size in signals(n)])
        )
        split.set_name("evaluation")
        split_state = builder.AddSystem(Demultiplexer([size for _, size in STATE_SIGNALS]))
        split_state.set_name("state_signals")
        builder.Connect(kernel.GetOutputPort("evaluation"), split.get_input_port())
        builder.Connect(kernel.GetOutputPort("state_signals"), split_state.get_input_port())
        builder.Connect(split.get_output_port(0), state.get_input_port())
        builder.Connect(state.get_output_port(), kernel.GetInputPort("state"))
        builder.ExportInput(kernel.GetInputPort("valve_command"), "valve_command")
        builder.ExportInput(kernel.GetInputPort("plant_state"), "plant_state")
        for i, (signal, _) in enumerate(STATE_SIGNALS):
            builder.ExportOutput(split_state.get_output_port(i), signal)
        for i, (signal, _) in enumerate(signals(n)):
            if i >= len(STATE_SIGNALS):
                builder.ExportOutput(split.get_output_port(1 + i), signal)
        builder.BuildInto(self)
        self.set_name(name)
