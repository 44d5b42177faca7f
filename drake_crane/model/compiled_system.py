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
Both kernel vectors are exported as well, under the same names, so that a
logger can record every output through one or two ports (``output_rows``
says where each output lies in them).
"""

import dataclasses as dc

import numpy as np
from pydrake import symbolic as sym
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import AffineSystem, Demultiplexer, Integrator, Multiplexer

from drake_crane.model import codegen


def _variables(expressions, bindings):
    """The ids of the free variables of ``expressions``, through the bindings."""
    bound = {v.get_id(): e for variables, exprs in bindings for v, e in zip(variables, exprs)}
    found, expanded, todo = set(), set(), list(expressions)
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
                expanded.add(key)
            elif key not in expanded:
                found.add(key)
    return found


def _expression(e):
    """``e`` (an expression, a variable or a float) as an ``Expression``."""
    return e if isinstance(e, sym.Expression) else sym.Expression(e)


@dc.dataclass(frozen=True)
class Definition:
    """What a ``CompiledSystem`` was built from (its constructor's arguments, by name)."""

    state: list
    inputs: list
    dynamics: list
    outputs: list
    state_only: list
    bindings: list
    held_inputs: list
    affine_outputs: list


def _affine_map(label, port, exprs, state):
    """``(D, y0)`` with ``exprs = D x + y0`` in the state ``x``: each expression a constant
    plus at most one scaled state variable, so that a C++ affine map adds exactly what Drake's
    evaluator (and the generated code) adds; else a ``ValueError``."""
    exprs = [_expression(e) for e in exprs]
    ids = {v.get_id() for v in state}
    if any(v.get_id() not in ids for e in exprs for v in e.GetVariables()):
        raise ValueError(f"{label}: affine output {port!r} must read the state alone")
    try:
        D, y0 = sym.DecomposeAffineExpressions(exprs, list(state))
    except RuntimeError:
        raise ValueError(f"{label}: output {port!r} is not affine in the state") from None
    for row, c, e in zip(D, y0, exprs):
        terms = np.flatnonzero(row)
        rebuilt = sym.Expression(c)
        if terms.size:
            rebuilt = rebuilt + row[terms[0]] * state[terms[0]]
        if terms.size > 1 or not rebuilt.EqualTo(e):
            raise ValueError(f"{label}: output {port!r} must be c + k x_i row by row, not {e}")
    return D, y0


class CompiledKernel(LeafSystem):
    """Calls the compiled code; two output ports, each from one input port.

    Inputs (each gathered by a C++ multiplexer, so that a call reads one
    port): ``arguments``, the state and then the block's inputs, and, if any
    output is ``state_only``, ``held_arguments``, the state and then the
    ``held_inputs``. Outputs ``evaluation``: the derivatives, then the other
    outputs in order; ``state_signals``: the ``state_only`` outputs in
    order, which read the held arguments alone.
    """

    def __init__(self, label, state, inputs, dynamics, outputs, state_only, held_inputs, bindings):
        super().__init__()
        self.set_name("kernel")
        signals = [e for name, exprs in outputs if name not in state_only for e in exprs]
        held = [e for name, exprs in outputs if name in state_only for e in exprs]
        reads = [*state, *(v for name, vs in inputs if name in held_inputs for v in vs)]
        if not _variables(held, bindings) <= {v.get_id() for v in reads}:
            raise ValueError(
                f"{label}: outputs {sorted(state_only)} must read the state and "
                f"{sorted(held_inputs)} alone"
            )
        arguments = [*state, *(v for _, variables in inputs for v in variables)]
        # Compiled on first use (or ``compile``): a block that is fused into a larger one
        # (``FusedSystem``) never generates code of its own.
        self._sources = {
            "evaluation": (label, [arguments], [*dynamics, *signals], bindings),
            "state_signals": (f"{label} (state signals)", [reads], held, bindings),
        }
        self._kernels = {}
        port = self.DeclareVectorInputPort("arguments", len(arguments))
        self.DeclareVectorOutputPort(
            "evaluation", len(dynamics) + len(signals), self._calc("evaluation", port)
        )
        if held:
            held_port = self.DeclareVectorInputPort("held_arguments", len(reads))
            self.DeclareVectorOutputPort(
                "state_signals",
                len(held),
                self._calc("state_signals", held_port),
                prerequisites_of_calc={held_port.ticket()},
            )

    def _calc(self, which, port):
        kernels = self._kernels

        def calc(context, out):
            compiled = kernels.get(which)
            if compiled is None:
                compiled = self._compile(which)
            kernel, constants = compiled
            kernel(constants, port.Eval(context), out.get_mutable_value())

        return calc

    def _compile(self, which):
        self._kernels[which] = codegen.load_kernel(codegen.kernel_source(*self._sources[which]))
        return self._kernels[which]

    def compile(self):
        """Generate (or load from the cache) the compiled code now, not at the first call."""
        for which in ("evaluation", "state_signals"):
            if which not in self._kernels and self.HasOutputPort(which):
                self._compile(which)


class CompiledSystem(Diagram):
    """``dx/dt = dynamics(x, inputs)`` with named outputs, compiled; state starts at 0.

    ``state``: the state variables; ``inputs``: ``(port name, variables)``;
    ``dynamics``: one expression per state; ``outputs``: ``(port name,
    expressions)``, those named in ``state_only`` reading the state and the
    inputs named in ``held_inputs`` alone (inputs that must not depend on
    the block's other outputs); ``bindings``: ``(variables, expressions)``
    that chain subsystems (see ``codegen.kernel_source``). ``affine_outputs``:
    ``state_only`` outputs that are each a constant plus a scaled state
    (``c + k x_i``), computed by a C++ ``AffineSystem`` on the state instead
    of the kernel, so that a consumer at every stage (the pairs reading a
    pump's pressure) costs no Python call; the kernel's ``state_signals``
    still carry them, with the same values.
    """

    def __init__(
        self,
        name,
        state,
        inputs,
        dynamics,
        outputs,
        state_only=(),
        bindings=(),
        held_inputs=(),
        affine_outputs=(),
    ):
        super().__init__()
        self.definition = Definition(
            list(state),
            list(inputs),
            list(dynamics),
            list(outputs),
            list(state_only),
            list(bindings),
            list(held_inputs),
            list(affine_outputs),
        )
        # the held inputs in the inputs' order, as the kernel reads them
        state_only = set(state_only)
        held_inputs = [port for port, _ in inputs if port in set(held_inputs)]
        if not set(affine_outputs) <= state_only:
            raise ValueError(f"{name}: affine outputs {list(affine_outputs)} must be state_only")
        builder = DiagramBuilder()
        kernel = builder.AddSystem(
            CompiledKernel(
                name,
                list(state),
                inputs,
                list(dynamics),
                outputs,
                state_only,
                held_inputs,
                bindings,
            )
        )
        integrator = builder.AddSystem(Integrator(len(state)))
        integrator.set_name("state")
        signals = [(n, e) for n, e in outputs if n not in state_only]
        held = [(n, e) for n, e in outputs if n in state_only]
        split = builder.AddSystem(Demultiplexer([len(dynamics)] + [len(e) for _, e in signals]))
        split.set_name("evaluation")
        builder.Connect(kernel.GetOutputPort("evaluation"), split.get_input_port())
        builder.ExportOutput(kernel.GetOutputPort("evaluation"), "evaluation")
        self._rows, start = {}, len(dynamics)
        for port, exprs in signals:
            self._rows[port] = ("evaluation", start, start + len(exprs))
            start += len(exprs)
        builder.Connect(split.get_output_port(0), integrator.get_input_port())
        gather = builder.AddSystem(Multiplexer([len(state)] + [len(v) for _, v in inputs]))
        gather.set_name("arguments")
        builder.Connect(integrator.get_output_port(), gather.get_input_port(0))
        builder.Connect(gather.get_output_port(), kernel.GetInputPort("arguments"))
        for i, (port, _) in enumerate(inputs):
            builder.ExportInput(gather.get_input_port(1 + i), port)
        for i, (port, _) in enumerate(signals):
            builder.ExportOutput(split.get_output_port(1 + i), port)
        if held:
            sizes = {port: len(v) for port, v in inputs}
            held_gather = builder.AddSystem(
                Multiplexer([len(state)] + [sizes[port] for port in held_inputs])
            )
            held_gather.set_name("held_arguments")
            builder.Connect(integrator.get_output_port(), held_gather.get_input_port(0))
            builder.Connect(held_gather.get_output_port(), kernel.GetInputPort("held_arguments"))
            for i, port in enumerate(held_inputs):
                builder.ConnectInput(port, held_gather.get_input_port(1 + i))
            split_state = builder.AddSystem(Demultiplexer([len(e) for _, e in held]))
            split_state.set_name("state_signals")
            builder.Connect(kernel.GetOutputPort("state_signals"), split_state.get_input_port())
            builder.ExportOutput(kernel.GetOutputPort("state_signals"), "state_signals")
            start = 0
            for port, exprs in held:
                self._rows[port] = ("state_signals", start, start + len(exprs))
                start += len(exprs)
            for i, (port, exprs) in enumerate(held):
                if port not in affine_outputs:
                    builder.ExportOutput(split_state.get_output_port(i), port)
                    continue
                D, y0 = _affine_map(name, port, exprs, list(state))
                m, n = D.shape
                stateless = np.zeros((0, 0)), np.zeros((0, n)), np.zeros(0), np.zeros((m, 0))
                affine = builder.AddSystem(AffineSystem(*stateless, D, y0))
                affine.set_name(port)
                builder.Connect(integrator.get_output_port(), affine.get_input_port())
                builder.ExportOutput(affine.get_output_port(), port)
        builder.BuildInto(self)
        self.set_name(name)

    def compile(self):
        """Generate (or load) this block's compiled code now (else at its first call)."""
        self.GetSubsystemByName("kernel").compile()

    def output_names(self):
        """The names of this block's outputs (besides the kernel vectors), in order."""
        return [name for name, _ in self.definition.outputs]

    def output_rows(self, name):
        """``(kernel port, start, stop)``: the rows of output ``name`` in the exported
        ``evaluation`` or ``state_signals`` vector, which carry the same values."""
        return self._rows[name]

    def set_state(self, root_context, value):
        """Set this block's state in the root context of the diagram it is in."""
        integrator = self.GetSubsystemByName("state")
        integrator.set_integral_value(integrator.GetMyMutableContextFromRoot(root_context), value)

    def derivatives(self, root_context) -> np.ndarray:
        """This block's state derivatives, in the root context of the diagram it is in."""
        return self.EvalTimeDerivatives(self.GetMyContextFromRoot(root_context)).CopyToVector()


class FusedSystem(CompiledSystem):
    """Several compiled blocks as one: a single kernel call per integrator stage for all.

    ``members`` maps a prefix to a ``CompiledSystem`` (not added to any
    diagram); their definitions are concatenated, each port renamed
    ``<prefix>_<port>`` except the ``shared`` inputs, which every member reads
    from one port (bound by ``bindings``, so that each member's expressions
    are unchanged). ``links`` wires members to each other inside the block,
    as the Diagram would: ``{(prefix, input port): [(prefix, output port,
    start, stop), ...]}`` binds that input to those rows of other members'
    outputs, which must not read it back (a linked input is no port of the
    block). The code is generated from the members' own expressions, so that
    every output is computed as the member computes it.
    ``self.members[prefix]`` then stands in for that member when wiring
    (``FusedMember``).
    """

    def __init__(self, name, members: dict, shared=(), links=None):
        links = links or {}
        state, inputs, dynamics, outputs, state_only, bindings, held = [], [], [], [], [], [], []
        first = {}
        for prefix, member in members.items():
            d = member.definition
            state += d.state
            dynamics += d.dynamics
            bindings += d.bindings
            for port, variables in d.inputs:
                if (prefix, port) in links:
                    rows = [
                        e
                        for source, output, start, stop in links[(prefix, port)]
                        for e in dict(members[source].definition.outputs)[output][start:stop]
                    ]
                    bindings.append((variables, [_expression(e) for e in rows]))
                elif port not in shared:
                    inputs.append((f"{prefix}_{port}", variables))
                elif port in first:
                    bindings.append((variables, [sym.Expression(v) for v in first[port]]))
                else:
                    first[port] = variables
                    inputs.append((port, variables))
            outputs += [(f"{prefix}_{port}", exprs) for port, exprs in d.outputs]
            state_only += [f"{prefix}_{port}" for port in d.state_only]
            for port in d.held_inputs:
                if (prefix, port) in links:
                    continue
                port = port if port in shared else f"{prefix}_{port}"
                if port not in held:
                    held.append(port)
        super().__init__(name, state, inputs, dynamics, outputs, state_only, bindings, held)
        self.shared = tuple(shared)
        self.member_outputs = {p: m.output_names() for p, m in members.items()}
        self.members = {prefix: FusedMember(self, prefix) for prefix in members}


class FusedMember:
    """One member of a ``FusedSystem``, by its own port names (for wiring and logging)."""

    KERNEL_PORTS = ("evaluation", "state_signals")

    def __init__(self, fused: FusedSystem, prefix: str):
        self.fused, self.prefix = fused, prefix

    def _port(self, name, shared):
        return name if name in shared else f"{self.prefix}_{name}"

    def GetInputPort(self, name):
        return self.fused.GetInputPort(self._port(name, self.fused.shared))

    def HasInputPort(self, name):
        return self.fused.HasInputPort(self._port(name, self.fused.shared))

    def output_names(self):
        return self.fused.member_outputs[self.prefix]

    def GetOutputPort(self, name):
        return self.fused.GetOutputPort(self._port(name, self.KERNEL_PORTS))

    def output_rows(self, name):
        return self.fused.output_rows(self._port(name, ()))

    def GetMyContextFromRoot(self, root_context):
        return self.fused.GetMyContextFromRoot(root_context)

    def get_name(self):
        return self.fused.get_name()
