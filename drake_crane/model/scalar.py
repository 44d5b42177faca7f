"""Elementary functions for every scalar type the models are written over.

One model, three scalar types: floats (checks and tests), complex numbers
(the ideal controller's complex-step derivatives) and Drake symbolic
expressions, from which the plant's hydraulics and cylinder kinematics are
generated as compiled code (``codegen``). Branches go through ``where``,
which becomes ``if_then_else`` for symbolic conditions (``model.jit`` compiles
these functions for numba).
"""

import cmath
import math

from pydrake import symbolic as sym

SYMBOLIC = (sym.Expression, sym.Variable)


def _dispatch(real, cplx, symbolic):
    def f(z):
        if type(z) is float:  # the common case first: the controllers run on floats
            return real(z)
        if isinstance(z, complex):
            return cplx(z)
        if isinstance(z, SYMBOLIC):
            return symbolic(z)
        return real(z)

    f.__doc__ = f"``{real.__name__}`` for float, complex and symbolic arguments."
    return f


cos = _dispatch(math.cos, cmath.cos, sym.cos)
sin = _dispatch(math.sin, cmath.sin, sym.sin)
sqrt = _dispatch(math.sqrt, cmath.sqrt, sym.sqrt)
tanh = _dispatch(math.tanh, cmath.tanh, sym.tanh)
exp = _dispatch(math.exp, cmath.exp, sym.exp)


def where(condition, if_true, if_false):
    """``if_true`` where ``condition`` holds, else ``if_false`` (symbolic: ``if_then_else``)."""
    if isinstance(condition, sym.Formula):
        return sym.if_then_else(condition, if_true, if_false)
    return if_true if condition else if_false


def minimum(a, b):
    return sym.min(a, b) if isinstance(a, SYMBOLIC) or isinstance(b, SYMBOLIC) else min(a, b)


def maximum(a, b):
    return sym.max(a, b) if isinstance(a, SYMBOLIC) or isinstance(b, SYMBOLIC) else max(a, b)


def clamp(z, lo, hi):
    """``z`` held inside ``[lo, hi]``."""
    return minimum(maximum(z, lo), hi)
