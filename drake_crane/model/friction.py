"""Cylinder friction, linear in its parameters: ``f_f = Y_f(xdot) theta_f`` (eq. 5).

The structure is Zhu & Piedboeuf's (2005) model as parametrised in the
reference Simulink model (``initializeFrictionData.m``): Coulomb and Stribeck
levels and viscous slopes, separately for each direction of motion, with a
smooth sign ``s(v) = tanh(delta1 v)``. The reference's presliding stiffness
``k0`` is zero, so the presliding state drops out.
"""

from drake_crane.config import FrictionConfig
from drake_crane.model.scalar import exp, tanh


def friction_force(v, fc: FrictionConfig):
    """``Y_f(v) theta_f``: the force the seals take from the pressure force.

    The regressor's six terms are ``w_+ s, w_- s`` (Coulomb),
    ``w_+ s e, w_- s e`` (Stribeck, ``e = exp(-phi_v v s)``, ``v s`` being a
    smooth ``|v|``) and ``w_+ v, w_- v`` (viscous), with ``w_+- = (1 +- s) / 2``.
    Their sum is evaluated regrouped by ``s(v)``:
    ``s (C + dC s) + s e (S + dS s) + v (B + dB s)``, ``C, S, B`` the means of
    the +/- levels and ``dC, dS, dB`` half their differences. Symmetric
    parameters then need ``s`` once, which keeps the compiled expression small.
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
