"""A system of symbolic dynamics and outputs, compiled: ``SymbolicVectorSystem``'s role.

The models are evaluated once on Drake symbolic variables (``scalar``); a
``CompiledSystem`` turns the expressions into numba code (``codegen``, with
common subexpressions) and runs them as a small Diagram: ``kernel``, a
Python system that calls the compiled code once per integrator stage, and
``state``, a C++ ``Integrator`` holding the continuous state, so that no
other Python runs at a stage. Its named input and output ports are the
block's. The kernel has two output ports, split by C++ demultiplexers:
``evaluation`` (the state derivatives and the outputs that read an input)
and ``state_signals`` (the outputs of the state alone). The latter have no
direct feedthrough, so they may feed back into the inputs without an
algebraic loop, as a ``SymbolicVectorSystem``'s state-only outputs may.
"""

import numpy as np
from pydrake import symbolic as sym
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, Integrator, Multiplexer

from drake_crane.model import codegen


def _variables(expressions, bindings):
    """The ids of the free variables of ``expressions``, through the bindings."""
    bound = {v.get_id(): e for variables, exprs in bindings for v, e in zip(variables, exprs)}
    found, todo = set(), list(expressions)
    while todo:
        e = todo.pop()
        if isinstance(e, sym.Variable):
            e = sym.Expression(e)
        if not isinstance(e, sym.Expression):
            continue
        for v in e.GetVariables():
            key = v.get_id()
            if key in bound:
                todo.append(bound.pop(key))
            else:
                found.add(key)
    return found


class CompiledKernel(LeafSystem):
    """Calls the compiled code; two output ports, each from one input port.

    Inputs ``arguments`` (the state, then the block's inputs, gathered by a
    C++ multiplexer so that a call reads one port) and ``state``. Outputs
    ``evaluation``: the derivatives, then the input-dependent outputs in
    order; ``state_signals``: the state-only outputs in order.
    """

    def __init__(self, label, state, inputs, dynamics, outputs, state_only, bindings):
        super().__init__()
        self.set_name("kernel")
        signals = [e for name, exprs in outputs if name not in state_only for e in exprs]
        held = [e for name, exprs in outputs if name in state_only for e in exprs]
        allowed = {v.get_id() for v in state}
        if not _variables(held, bindings) <= allowed:
            raise ValueError(f"{label}: outputs {sorted(state_only)} must read the state alone")
        arguments = [*state, *(v for _, variables in inputs for v in variables)]
        self._evaluate = codegen.compile_kernel(label, [arguments], [*dynamics, *signals], bindings)
        self._state_only = codegen.compile_kernel(
            f"{label} (state signals)", [state], held, bindings
        )
        self._arguments = self.DeclareVectorInputPort("arguments", len(arguments))
        self._x = self.DeclareVectorInputPort("state", len(state))
        self.DeclareVectorOutputPort("evaluation", len(dynamics) + len(signals), self._calc)
        self.DeclareVectorOutputPort(
            "state_signals",
            max(len(held), 1),
            self._calc_state,
            prerequisites_of_calc={self._x.ticket()},
        )

    def _calc(self, context, out):
        self._evaluate(self._arguments.Eval(context), out.get_mutable_value())

    def _calc_state(self, context, out):
        self._state_only(self._x.Eval(context), out.get_mutable_value())


class CompiledSystem(Diagram):
    """``dx/dt = dynamics(x, inputs)`` with named outputs, compiled; state starts at 0.

    ``state``: the state variables; ``inputs``: ``(port name, variables)``;
    ``dynamics``: one expression per state; ``outputs``: ``(port name,
    expressions)``, those named in ``state_only`` reading the state alone;
    ``bindings``: ``(variables, expressions)`` that chain subsystems (see
    ``codegen.kernel_source``).
    """

    def __init__(self, name, state, inputs, dynamics, outputs, state_only=(), bindings=()):
        super().__init__()
        state_only = set(state_only)
        builder = DiagramBuilder()
        kernel = builder.AddSystem(
            CompiledKernel(name, list(state), inputs, list(dynamics), outputs, state_only, bindings)
        )
        integrator = builder.AddSystem(Integrator(len(state)))
        integrator.set_name("state")
        signals = [(n, e) for n, e in outputs if n not in state_only]
        held = [(n, e) for n, e in outputs if n in state_only]
        split = builder.AddSystem(Demultiplexer([len(dynamics)] + [len(e) for _, e in signals]))
        split.set_name("evaluation")
        builder.Connect(kernel.GetOutputPort("evaluation"), split.get_input_port())
        builder.Connect(split.get_output_port(0), integrator.get_input_port())
        builder.Connect(integrator.get_output_port(), kernel.GetInputPort("state"))
        gather = builder.AddSystem(Multiplexer([len(state)] + [len(v) for _, v in inputs]))
        gather.set_name("arguments")
        builder.Connect(integrator.get_output_port(), gather.get_input_port(0))
        builder.Connect(gather.get_output_port(), kernel.GetInputPort("arguments"))
        for i, (port, _) in enumerate(inputs):
            builder.ExportInput(gather.get_input_port(1 + i), port)
        for i, (port, _) in enumerate(signals):
            builder.ExportOutput(split.get_output_port(1 + i), port)
        if held:
            split_state = builder.AddSystem(Demultiplexer([len(e) for _, e in held]))
            split_state.set_name("state_signals")
            builder.Connect(kernel.GetOutputPort("state_signals"), split_state.get_input_port())
            for i, (port, _) in enumerate(held):
                builder.ExportOutput(split_state.get_output_port(i), port)
        builder.BuildInto(self)
        self.set_name(name)

    def set_state(self, root_context, value):
        """Set this block's state in the root context of the diagram it is in."""
        integrator = self.GetSubsystemByName("state")
        integrator.set_integral_value(integrator.GetMyMutableContextFromRoot(root_context), value)

    def derivatives(self, root_context) -> np.ndarray:
        """This block's state derivatives, in the root context of the diagram it is in."""
        return self.EvalTimeDerivatives(self.GetMyContextFromRoot(root_context)).CopyToVector()
