"""Drake symbolic expressions -> straight-line Python source -> a numba function.

The models are written once over any scalar type (``scalar``) and evaluated
once on symbolic variables; this module turns those expressions into code, so
that the integrator's stages run compiled arithmetic instead of Drake's tree
walking evaluator (which builds a variable map per call and repeats every
shared subexpression). The generated source has one assignment per distinct
subexpression (common subexpressions, found by their printed form and
confirmed by structural equality, are computed once) and evaluates sums and
products in the order Drake's evaluator does. Branches (``if_then_else``)
become conditional expressions.

Every number of the expressions is read from a constants array ``k``
(``KernelSource.constants``, passed at each call) rather than written into
the source, so the source encodes the model's structure alone: models that
differ only in their numbers (a sweep over bulk modulus, bore or pin
positions) share one compiled kernel, with the same doubles in the same
operations as literals would give. Constant exponents stay literals. The
source is written to a cache directory under the SHA-256 of its text, and
compiled by numba with its own on-disk cache (``cache=True``): a later
process, or the same structure in a worker, imports it without generating
or compiling again. numba needs no C compiler. The directory is ``$DRAKE_CRANE_CACHE`` if set, else
``$XDG_CACHE_HOME/drake_crane`` (``~/.cache/drake_crane``).
"""

import dataclasses as dc
import functools
import hashlib
import importlib.util
import math
import os
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np
from pydrake import symbolic as sym

_E = sym.ExpressionKind
_F = sym.FormulaKind

# Unary functions and their Python (numba) spelling.
_UNARY = {
    _E.Abs: "abs",
    _E.Sqrt: "math.sqrt",
    _E.Exp: "math.exp",
    _E.Log: "math.log",
    _E.Sin: "math.sin",
    _E.Cos: "math.cos",
    _E.Tan: "math.tan",
    _E.Asin: "math.asin",
    _E.Acos: "math.acos",
    _E.Atan: "math.atan",
    _E.Sinh: "math.sinh",
    _E.Cosh: "math.cosh",
    _E.Tanh: "math.tanh",
    _E.Ceil: "math.ceil",
    _E.Floor: "math.floor",
}
_BINARY = {_E.Min: "min", _E.Max: "max", _E.Atan2: "math.atan2"}
_RELATIONS = {_F.Eq: "==", _F.Neq: "!=", _F.Gt: ">", _F.Geq: ">=", _F.Lt: "<", _F.Leq: "<="}


def cache_dir() -> Path:
    """Where generated kernels (and numba's compiled code for them) are kept.

    A user cache that cannot be written falls back to the temporary directory.
    """
    root = os.environ.get("DRAKE_CRANE_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    path = Path(xdg) / "drake_crane"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return Path(tempfile.gettempdir()) / f"drake_crane-{os.getuid()}"
    return path


def _number(value):
    """A float literal that reads back to the same double."""
    value = float(value)
    if math.isinf(value):
        return "math.inf" if value > 0 else "-math.inf"
    if math.isnan(value):
        return "math.nan"
    return repr(value)


class _Writer:
    """Emits one assignment per distinct subexpression; numbers are read from ``k``."""

    def __init__(self, arguments, bindings=()):
        self.lines = []
        self.constants = []  # the value of k[i]
        self.names = {}  # printed form -> [(expression or formula, name)]
        self.variables = {}  # variable id -> name
        self.tree_nodes = {}  # name -> nodes in the (unshared) tree below it
        self.bound = {}  # variable id -> its expression, emitted where first read
        self.bound_nodes = 0
        for variables, expressions in bindings:
            for v, e in zip(variables, expressions):
                self.bound[v.get_id()] = e
        for a, group in enumerate(arguments):
            for i, v in enumerate(group):
                name = f"a{a}_{i}"
                self.variables[v.get_id()] = name
                self.lines.append(f"{name} = arg{a}[{i}]")
                self.tree_nodes[name] = 1

    def variable(self, v):
        """The name of variable ``v``: an argument, or a binding evaluated on first use."""
        key = v.get_id()
        if key not in self.variables:
            name, nodes = self.operand(self.bound.pop(key))
            self.variables[key] = name
            self.bound_nodes += nodes
        return self.variables[key]

    def _bind(self, e, text, nodes):
        name = f"t{len(self.lines)}"
        self.lines.append(f"{name} = {text}")
        self.names.setdefault(e.to_string(), []).append((e, name))
        self.tree_nodes[name] = nodes
        return name

    def _known(self, e):
        """``(temporary, tree nodes)`` already bound to an expression or formula equal to
        ``e`` (common subexpressions), or ``None``."""
        for other, name in self.names.get(e.to_string(), ()):
            if other.EqualTo(e):
                return name, self.tree_nodes[name]
        return None

    def _operands(self, e):
        """``e``'s arguments, their operands and ``e``'s tree size."""
        _, args = e.Unapply()
        parts = [self.operand(a) for a in args]
        return args, [p for p, _ in parts], 1 + sum(n for _, n in parts)

    def constant(self, value):
        """``k[i]``, a slot of the constants array holding ``value``."""
        self.constants.append(float(value))
        return f"k[{len(self.constants) - 1}]"

    def operand(self, e):
        """A Python operand for ``e``: a constant, an argument or a temporary."""
        if isinstance(e, (float, int)):
            return self.constant(e), 1
        if isinstance(e, sym.Variable):
            return self.variable(e), 1
        if isinstance(e, sym.Formula):
            return self.formula(e)
        kind = e.get_kind()
        if kind == _E.Constant:
            return self.constant(e.Evaluate()), 1
        if kind == _E.Var:
            return self.variable(e.Unapply()[1][0]), 1
        known = self._known(e)
        if known is not None:
            return known
        if kind == _E.Pow and e.Unapply()[1][1].get_kind() == _E.Constant:
            # A constant exponent stays a literal, as the compiler may specialise it.
            base, exponent = e.Unapply()[1]
            op, nodes = self.operand(base)
            text = f"{op} ** {_number(exponent.Evaluate())}"
            return self._bind(e, text, nodes + 2), nodes + 2
        args, ops, nodes = self._operands(e)
        if kind == _E.Add:  # constant + term * coefficient + ..., left to right, as Drake does
            terms = [ops[0]] if float(args[0]) != 0.0 else []
            terms += [self.term(a) for a in args[1:]]
            text = " + ".join(terms)
        elif kind == _E.Mul:  # constant * factor * factor ...
            text = " * ".join(ops)
        elif kind == _E.Div:
            text = f"{ops[0]} / {ops[1]}"
        elif kind == _E.Pow:
            text = f"{ops[0]} ** {ops[1]}"
        elif kind in _UNARY:
            text = f"{_UNARY[kind]}({ops[0]})"
        elif kind in _BINARY:
            text = f"{_BINARY[kind]}({ops[0]}, {ops[1]})"
        elif kind == _E.IfThenElse:
            text = f"{ops[1]} if {ops[0]} else {ops[2]}"
        elif kind == _E.NaN:
            text = "math.nan"
        else:
            raise NotImplementedError(f"codegen: expression kind {kind} is not supported")
        return self._bind(e, text, nodes), nodes

    def term(self, e):
        """A term of a sum as Drake's evaluator computes it: ``(factors) * coefficient``.

        A sum keeps each term as a coefficient and a product without constant;
        ``Unapply`` folds them back into one product, which evaluated in its
        own order (constant first) can round differently.
        """
        if isinstance(e, sym.Expression) and e.get_kind() == _E.Mul:
            _, args = e.Unapply()
            coefficient = float(args[0])
            if coefficient != 1.0:
                factors = [self.operand(a)[0] for a in args[1:]]
                return " * ".join([*factors, self.constant(coefficient)])
        return self.operand(e)[0]

    def formula(self, f):
        kind = f.get_kind()
        if kind == _F.True_:
            return "True", 1
        if kind == _F.False_:
            return "False", 1
        known = self._known(f)
        if known is not None:
            return known
        _, ops, nodes = self._operands(f)
        if kind in _RELATIONS:
            text = f"{ops[0]} {_RELATIONS[kind]} {ops[1]}"
        elif kind == _F.And:
            text = " and ".join(f"({o})" for o in ops)
        elif kind == _F.Or:
            text = " or ".join(f"({o})" for o in ops)
        elif kind == _F.Not:
            text = f"not {ops[0]}"
        else:
            raise NotImplementedError(f"codegen: formula kind {kind} is not supported")
        return self._bind(f, text, nodes), nodes


@dc.dataclass(frozen=True)
class KernelSource:
    """Generated source of ``kernel(k, arg0, ..., out)`` and what it costs.

    ``constants``: the values of ``k``; ``tree_nodes``: nodes of the expression
    trees as Drake's evaluator walks them (shared subtrees counted each time);
    ``operations``: the assignments left after common subexpressions, besides
    reading the arguments.
    """

    name: str
    source: str
    constants: tuple
    tree_nodes: int
    operations: int


def kernel_source(name, arguments, outputs, bindings=()) -> KernelSource:
    """Source of a function that writes ``outputs`` of the ``arguments`` into ``out``.

    ``arguments``: a sequence of variable vectors, one array argument each;
    ``outputs``: expressions (or floats) in those variables only.
    ``bindings``: ``(variables, expressions)`` pairs, each variable standing
    for its expression (evaluated once, where first read). They chain
    systems as a Diagram does: one system's inputs bound to another's
    outputs, each evaluated exactly as Drake evaluates it alone.
    """
    writer = _Writer(arguments, bindings)
    results, total = [], 0
    for e in outputs:
        op, nodes = writer.operand(e)
        results.append(op)
        total += nodes
    reads = sum(len(g) for g in arguments)
    params = ", ".join(["k"] + [f"arg{a}" for a in range(len(arguments))] + ["out"])
    signature = ", ".join(["float64[::1]"] * (len(arguments) + 2))  # compiled on import
    body = [*writer.lines, *(f"out[{i}] = {op}" for i, op in enumerate(results))]
    source = "\n".join(
        [
            f'"""Generated by drake_crane.model.codegen from {name}; do not edit."""',
            "",
            "import math",
            "",
            "import numba",
            "",
            "",
            f'@numba.njit("void({signature})", cache=True, error_model="numpy")',
            f"def kernel({params}):",
            *(f"    {line}" for line in body),
            "",
        ]
    )
    return KernelSource(
        name,
        source,
        tuple(writer.constants),
        total + writer.bound_nodes,
        len(writer.lines) - reads,
    )


def _import(path: Path, module_name):
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # numba's cache looks the module up by name
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module


_LOADING = threading.RLock()  # a thread never gets a module another is still importing


def load_module(text, stem):
    """Import the Python source ``text`` from the cache, written there if new.

    The file is named ``stem`` plus the hash of ``text`` and written
    atomically, so that parallel workers that build the same model share it;
    threads load one module at a time (its import compiles it).
    """
    digest = hashlib.sha256(text.encode()).hexdigest()[:24]
    module_name = f"drake_crane_{stem}_{digest}"
    with _LOADING:
        if module_name in sys.modules:
            return sys.modules[module_name]
        directory = cache_dir() / "kernels"
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"{module_name}.py"
        if not path.exists() or path.read_text() != text:
            fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, path)
        return _import(path, module_name)


def load_kernel(source: KernelSource):
    """The compiled ``kernel(k, arg0, ..., out)`` of ``source`` (from the cache, or written and
    compiled now) and its constants ``k``, as a pair: a caller in a hot loop passes ``k``
    itself instead of paying for a bound partial."""
    return load_module(source.source, "kernel").kernel, np.array(source.constants, dtype=float)


def compile_kernel(name, arguments, outputs, bindings=()):
    """``kernel(arg0, ..., out)`` for ``kernel_source(name, arguments, outputs, bindings)``,
    its constants bound."""
    kernel, constants = load_kernel(kernel_source(name, arguments, outputs, bindings))
    return functools.partial(kernel, constants)
