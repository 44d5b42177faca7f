"""Cylinder friction, linear in its parameters: ``f_f = Y_f(xdot) theta_f`` (eq. 5).

The structure is Zhu & Piedboeuf's (2005) model as parametrised in the
reference Simulink model (``initializeFrictionData.m``): Coulomb and Stribeck
levels and viscous slopes, separately for each direction of motion, with a
smooth sign ``s(v) = tanh(delta1 v)``. The reference's presliding stiffness
``k0`` is zero, so the presliding state drops out.
"""

from drake_crane.config import FrictionConfig
from drake_crane.scalar import exp, tanh


def regressor(v, fc: FrictionConfig):
    """``Y_f(v)``: the six basis functions of the friction force at velocity ``v``.

    Parameter order: Coulomb +/-, Stribeck +/-, viscous +/-.
    """
    s = tanh(fc.smoothing * v)
    wp, wn = 0.5 * (1 + s), 0.5 * (1 - s)
    # |v| without a kink: v s(v) is smooth and equals |v| away from zero.
    decay = exp(-fc.stribeck_decay * v * s)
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
    """``Y_f(v) theta_f``: the force the seals take from the pressure force.

    The regressor's sum regrouped by ``s(v)``: with ``w_+- = (1 +- s) / 2``,
    ``Y_f theta_f = s (C + dC s) + s e (S + dS s) + v (B + dB s)``, ``C, S, B``
    the means of the +/- levels and ``dC, dS, dB`` half their differences.
    Symmetric parameters then need ``s`` once, which keeps the compiled
    expression small.
    """
    s = tanh(fc.smoothing * v)

    def level(pos, neg):
        mean, half = 0.5 * (pos + neg), 0.5 * (pos - neg)
        return mean + half * s if half else mean

    force = s * level(fc.coulomb_pos, fc.coulomb_neg) + v * level(fc.viscous_pos, fc.viscous_neg)
    if fc.stribeck_pos or fc.stribeck_neg:
        decay = exp(-fc.stribeck_decay * v * s)
        force = force + s * decay * level(fc.stribeck_pos, fc.stribeck_neg)
    return force
