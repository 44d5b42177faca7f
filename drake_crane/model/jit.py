"""numba support for the model functions, so that compiled code calls the same source.

The model functions stay plain Python over any scalar type (``scalar``).
Here they are registered with numba: the elementary functions of ``scalar``
pick ``math`` or ``cmath`` by the argument's numba type (floats for the
controllers, complex numbers for the ideal controller's complex step), and
the model functions that the controller's law calls (friction, orifice root,
chamber volumes, the pin-to-pin law of cosines) compile from their own
source. ``LinkageParams`` stands in for ``CylinderLinkage`` in compiled code:
a named tuple with the same fields and the same methods.

``njit_cached`` compiles with numba's on-disk cache, kept under
``codegen.cache_dir()`` in a folder named by the hash of the package's model
and control sources, because numba's own cache only notices changes to the
file that defines the compiled function, not to the functions it calls.
"""

import cmath
import collections
import contextlib
import hashlib
import math
from pathlib import Path

import numba
from numba import types
from numba.core import config as numba_config
from numba.extending import overload, overload_method, register_jitable

from drake_crane.model import codegen, friction, hydraulics, scalar
from drake_crane.model.geometry import CylinderLinkage


def _elementary(real, cplx):
    def typer(z):
        if isinstance(z, types.Complex):
            return lambda z: cplx(z)
        return lambda z: real(z)

    return typer


for _f, _real, _cplx in (
    (scalar.cos, math.cos, cmath.cos),
    (scalar.sin, math.sin, cmath.sin),
    (scalar.sqrt, math.sqrt, cmath.sqrt),
    (scalar.tanh, math.tanh, cmath.tanh),
    (scalar.exp, math.exp, cmath.exp),
):
    overload(_f)(_elementary(_real, _cplx))


@overload(scalar.where)
def _where(condition, if_true, if_false):
    return lambda condition, if_true, if_false: if_true if condition else if_false


@overload(scalar.minimum)
def _minimum(a, b):
    return lambda a, b: min(a, b)


@overload(scalar.maximum)
def _maximum(a, b):
    return lambda a, b: max(a, b)


for _f in (scalar.clamp, friction.friction_force, hydraulics.orifice_root):
    register_jitable(_f)
register_jitable(hydraulics.chamber_volumes)


class LinkageParams(
    collections.namedtuple("LinkageParams", "barrel_length rod_length offset dead_length")
):
    """``CylinderLinkage``'s fields that its kinematics reads, with the same methods."""

    __slots__ = ()
    length_derivatives = CylinderLinkage.length_derivatives
    piston = CylinderLinkage.piston

    @classmethod
    def of(cls, linkage: CylinderLinkage):
        return cls(linkage.barrel_length, linkage.rod_length, linkage.offset, linkage.dead_length)


def _linkage_method(function):
    def typer(self, q):
        if self.instance_class is LinkageParams:
            return function

    return typer


overload_method(types.BaseNamedTuple, "length_derivatives")(
    _linkage_method(CylinderLinkage.length_derivatives)
)
overload_method(types.BaseNamedTuple, "piston")(_linkage_method(CylinderLinkage.piston))


def _source_digest():
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(numba.__version__.encode())
    for path in sorted([*root.glob("model/*.py"), *root.glob("control/*.py")]):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@contextlib.contextmanager
def _cache_under(directory: Path):
    saved = numba_config.CACHE_DIR
    numba_config.CACHE_DIR = str(directory)
    try:
        yield
    finally:
        numba_config.CACHE_DIR = saved


def njit_cached(function):
    """``numba.njit(function, cache=True)``, cached per version of the model and control sources."""
    with _cache_under(codegen.cache_dir() / "numba" / _source_digest()):
        return numba.njit(cache=True, error_model="numpy")(function)
