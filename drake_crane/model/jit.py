"""numba support for the model functions, so that compiled code calls the same source.

The model functions stay plain Python over any scalar type (``scalar``).
Here they are registered with numba: each function of ``scalar`` compiles
its own numeric form (``scalar.NUMERIC``), ``math`` or ``cmath`` by the
argument's numba type (floats for the controllers, complex numbers for the
ideal controller's complex step), and
the model functions that the controller's law calls (friction, orifice root,
chamber volumes, the pin-to-pin law of cosines) compile from their own
source. ``LinkageParams`` stands in for ``CylinderLinkage`` in compiled code:
a named tuple with its fields and its kinematics methods.

``compile_entry_points`` makes compiled entry points that take a model's
constants as one float array (see there).
"""

import collections
import hashlib
import inspect
from pathlib import Path

import numba
import numpy as np
from numba import types
from numba.extending import overload, overload_method, register_jitable

from drake_crane.model import codegen, friction, geometry, hydraulics, scalar
from drake_crane.model.geometry import CylinderLinkage


def _numeric(function, real, cplx):
    """numba's typer of ``function``: its complex form if an argument is complex, else its
    float form (``scalar.NUMERIC``)."""

    def typer(*args):
        return cplx if any(isinstance(a, types.Complex) for a in args) else real

    typer.__signature__ = inspect.signature(function)  # numba checks it against the form's
    return typer


for _f, (_real, _cplx) in scalar.NUMERIC.items():
    overload(_f)(_numeric(_f, _real, _cplx))


for _f in (
    scalar.clamp,
    friction.friction_force,
    hydraulics.orifice_root,
    hydraulics.chamber_volumes,
    geometry.wrap_angle,
    geometry.rot,
    geometry.perp,
    geometry.vector_sum,
    geometry.vector_difference,
    geometry.body_angles,
    geometry.tool_joint_angles,
    geometry.solve_rates,
    geometry.tool_rates_to_joint,
):
    register_jitable(_f)


class LinkageParams(
    collections.namedtuple(
        "LinkageParams", "barrel_length rod_length offset dead_length branch prismatic"
    )
):
    """``CylinderLinkage``'s fields that its kinematics reads, with the same methods."""

    __slots__ = ()
    length_derivatives = CylinderLinkage.length_derivatives
    piston = CylinderLinkage.piston
    joint_cosine = CylinderLinkage.joint_cosine
    angle_of_cosine = CylinderLinkage.angle_of_cosine

    @classmethod
    def of(cls, linkage: CylinderLinkage):
        return cls(*(getattr(linkage, f) for f in cls._fields))


def _linkage_method(method):
    """The numba typer of ``LinkageParams.<method>``: ``CylinderLinkage``'s own source."""

    def typer(self, *args):
        return method if self.instance_class is LinkageParams else None

    typer.__signature__ = inspect.signature(method)  # numba checks it against the method's
    return typer


for _name in ("length_derivatives", "piston", "joint_cosine", "angle_of_cosine"):
    overload_method(types.BaseNamedTuple, _name)(_linkage_method(getattr(CylinderLinkage, _name)))


class GeometryParams(
    collections.namedtuple(
        "GeometryParams", "lift_pivot lift_angle tilt_pivot tilt_angle tool_point lift tilt arms"
    )
):
    """``CraneGeometry``'s fields that the tool-point kinematics reads, for compiled code."""

    __slots__ = ()

    @classmethod
    def of(cls, g: geometry.CraneGeometry):
        return cls(
            *(getattr(g, f) for f in cls._fields[:5]),
            LinkageParams.of(g.lift),
            LinkageParams.of(g.tilt),
            g.arms,
        )


_GEOMETRY_ENTRIES = {}


def geometry_entry(g: geometry.CraneGeometry, function):
    """``function(g, *args)`` (``register_jitable``) compiled, as ``call(*args)`` on ``g``."""
    params = GeometryParams.of(g)
    key = (function.__module__, function.__name__, params)
    if key not in _GEOMETRY_ENTRIES:
        entry = getattr(compile_entry_points(params, (function,)), function.__name__)
        constants = flatten(params)
        _GEOMETRY_ENTRIES[key] = lambda *args: entry(constants, *args)
    return _GEOMETRY_ENTRIES[key]


def _source_digest():
    """The hash of the package's model and control sources: what compiled laws depend on."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(numba.__version__.encode())
    for path in sorted([*root.glob("model/*.py"), *root.glob("control/**/*.py")]):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def flatten(tree):
    """The leaves of nested (named) tuples of numbers and flags, as one float array."""
    leaves = []

    def walk(node):
        if isinstance(node, tuple):
            for child in node:
                walk(child)
        else:
            leaves.append(float(node))

    walk(tree)
    return np.array(leaves)


def _rebuild(node, index, imports):
    """Source that rebuilds ``node``'s structure from ``a[index:]``; and the next index."""
    if isinstance(node, tuple):
        parts = []
        for child in node:
            text, index = _rebuild(child, index, imports)
            parts.append(text)
        if hasattr(node, "_fields"):
            cls = type(node)
            alias = imports.setdefault((cls.__module__, cls.__qualname__), f"T{len(imports)}")
            return f"{alias}({', '.join(parts)})", index
        return f"({', '.join(parts)},)", index
    if isinstance(node, bool):
        return f"a[{index}] != 0.0", index + 1
    if isinstance(node, int):
        return f"int(a[{index}])", index + 1
    return f"a[{index}]", index + 1


def compile_entry_points(template, functions):
    """Compiled entry points ``f(constants, *args)`` for functions ``f(tree, *args)``.

    numba types a nested tuple argument anew at every call (microseconds for a
    model's constants), so the constants travel as one float array
    (``flatten``) and a generated function rebuilds the tree, with
    ``template``'s structure, inside compiled code. ``functions`` must be
    ``register_jitable``. The generated module carries the hash of the model
    and control sources, so that numba's cache of it never outlives them.
    """
    imports = {}
    rebuilt, _ = _rebuild(template, 0, imports)
    header = [
        f"from {module} import {name} as {alias}" for (module, name), alias in imports.items()
    ]
    entries = []
    for i, function in enumerate(functions):
        header.append(f"from {function.__module__} import {function.__name__} as f{i}")
        args = ", ".join(list(inspect.signature(function).parameters)[1:])
        entries += [
            "",
            "",
            _JIT,
            f"def {function.__name__}(constants, {args}):",
            f"    return f{i}(unpack(constants), {args})",
        ]
    text = "\n".join(
        [
            f'"""Generated by drake_crane.model.jit (sources {_source_digest()}); do not edit."""',
            "",
            "import numba",
            "",
            *header,
            "",
            "",
            _JIT,
            "def unpack(a):",
            f"    return {rebuilt}",
            *entries,
            "",
        ]
    )
    return codegen.load_module(text, "entry")


_JIT = '@numba.njit(cache=True, error_model="numpy")'
