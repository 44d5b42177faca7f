"""Cylinder friction, linear in its parameters: ``f_f = Y_f(xdot) theta_f`` (eq. 5).

The structure is Zhu & Piedboeuf's (2005) model as parametrised in the
reference Simulink model (``initializeFrictionData.m``): Coulomb and Stribeck
levels and viscous slopes, separately for each direction of motion, with a
smooth sign ``s(v) = tanh(delta1 v)``. The reference's presliding stiffness
``k0`` is zero, so the presliding state drops out.
"""

import cmath
import math

from drake_crane.config import FrictionConfig


def _tanh(z):
    return cmath.tanh(z) if isinstance(z, complex) else math.tanh(z)


def _exp(z):
    return cmath.exp(z) if isinstance(z, complex) else math.exp(z)


def regressor(v, fc: FrictionConfig):
    """``Y_f(v)``: the six basis functions of the friction force at velocity ``v``.

    Parameter order: Coulomb +/-, Stribeck +/-, viscous +/-.
    """
    s = _tanh(fc.smoothing * v)
    wp, wn = 0.5 * (1 + s), 0.5 * (1 - s)
    # |v| without a kink: v s(v) is smooth and equals |v| away from zero.
    decay = _exp(-fc.stribeck_decay * v * s)
    return (wp * s, wn * s, wp * s * decay, wn * s * decay, wp * v, wn * v)


def parameters(fc: FrictionConfig):
    """``theta_f`` in the regressor's order."""
    return (
        fc.coulomb_pos,
        fc.coulomb_neg,
        fc.stribeck_pos,
        fc.stribeck_neg,
        fc.viscous_pos,
        fc.viscous_neg,
    )


def friction_force(v, fc: FrictionConfig):
    """``Y_f(v) theta_f``: the force the seals take from the pressure force."""
    return sum(y * t for y, t in zip(regressor(v, fc), parameters(fc)))
