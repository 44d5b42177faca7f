"""Planar kinematics of any serial chain (``CraneGeometry.joints``) along a joint trajectory:
the tool point and its first three time derivatives, and the pistons', exactly.

A joint-space path gives each joint's position and its first three time derivatives; the
controller needs the pistons' (``pistons_of_joints``: the chain rule through each cylinder's
``length_derivatives``) and the loop's log the tool point's (``tool_rates``). The tool point
is the forward kinematics of ``CraneGeometry`` (``body_angles``, ``body_origins``,
``tool_position``: each body turned by the revolute joints before it, each prismatic joint
sliding its child along its axis), written in truncated Taylor arithmetic in time
(forward-mode automatic differentiation; Griewank & Walther, *Evaluating Derivatives*, 2nd ed.,
SIAM 2008, ch. 13): a ``Jet`` holds a quantity and its first three time derivatives, sums add,
products follow Leibniz's rule and the planar rotation ``e^{i phi}`` (vectors ``(x, z)`` as
complex numbers ``x + i z``) follows from ``(e^{i phi})' = i phi' e^{i phi}``. So the tool
point's derivatives are those of the forward kinematics, ``p' = J q'``, ``p'' = J q'' + J' q'``,
``p''' = J q''' + 2 J' q'' + J'' q'`` with the tool Jacobian ``J`` and its time derivatives,
with no Jacobian formed. Any number of joints, revolute or prismatic.
"""

import numpy as np

from drake_crane.model import jit
from drake_crane.model.geometry import CraneGeometry


class Jet:
    """A quantity (real or complex) and its first three time derivatives, ``d[0] ... d[3]``;
    each a number, or an array of them (many samples at once)."""

    __slots__ = ("d",)

    def __init__(self, d):
        self.d = tuple(d)

    def __add__(self, other):
        if isinstance(other, Jet):
            return Jet(a + b for a, b in zip(self.d, other.d))
        return Jet((self.d[0] + other, *self.d[1:]))

    __radd__ = __add__

    def __mul__(self, other):
        if not isinstance(other, Jet):
            return Jet(a * other for a in self.d)
        a0, a1, a2, a3 = self.d
        b0, b1, b2, b3 = other.d
        return Jet(  # Leibniz's rule
            (
                a0 * b0,
                a1 * b0 + a0 * b1,
                a2 * b0 + 2 * a1 * b1 + a0 * b2,
                a3 * b0 + 3 * a2 * b1 + 3 * a1 * b2 + a0 * b3,
            )
        )

    __rmul__ = __mul__


def turn(phi: Jet) -> Jet:
    """``e^{i phi}``, the rotation by ``phi``, with its time derivatives:
    ``E' = i phi' E``, ``E'' = (i phi'' - phi'^2) E``, ``E''' = (i phi''' - 3 phi' phi''
    - i phi'^3) E``."""
    w, a, j = phi.d[1:]
    e = np.exp(1j * phi.d[0])
    return Jet((e, 1j * w * e, (1j * a - w * w) * e, (1j * (j - w * w * w) - 3 * w * a) * e))


def tool_jet(g: CraneGeometry, q) -> Jet:
    """The tool point ``x + i z`` along the joint jets ``q`` (base to tip): the forward
    kinematics of ``CraneGeometry.tool_position``, in the same recursion."""
    origin, phi = None, Jet((0.0, 0.0, 0.0, 0.0))
    for joint, qk in zip(g.joints, q):
        o = Jet((complex(*joint.pivot), 0.0, 0.0, 0.0))
        if joint.prismatic:  # child_origin: pivot + R(angle) axis q
            o = o + qk * (np.exp(1j * joint.angle) * complex(*joint.axis))
        origin = o if origin is None else origin + turn(phi) * o
        phi = phi + joint.angle
        if not joint.prismatic:
            phi = phi + qk
    return origin + turn(phi) * complex(*g.tool_point)


def tool_rates(g: CraneGeometry, q, dq, ddq, dddq):
    """``[p, dp, ddp, dddp]`` (``(x, z)`` pairs) of the tool point at joint positions ``q``
    and their first three time derivatives (each base to tip; numbers, or arrays over
    samples)."""
    p = tool_jet(g, [Jet(d) for d in zip(q, dq, ddq, dddq)])
    return [(v.real, v.imag) for v in p.d]


def piston_of_joint(cyl, q, w, a, j):
    """``x, xdot, xddot, xdddot`` of cylinder ``cyl`` at joint position ``q`` and its rates
    ``w, a, j``: the chain rule (Faa di Bruno) through ``x(q) = l(q) - l0`` (``x = q`` on a
    prismatic joint); Python and compiled code."""
    ell, l1, l2, l3 = cyl.length_derivatives(q)
    x = q if cyl.prismatic else ell - cyl.dead_length
    return x, l1 * w, l2 * w * w + l1 * a, l3 * (w * w * w) + 3 * l2 * w * a + l1 * j


jit.register_jitable(piston_of_joint)


def pistons_of_joints(g: CraneGeometry, q, dq, ddq, dddq):
    """``desired_piston``: ``[x_d (n), xdot_d (n), xddot_d (n), xdddot_d (n)]`` of the ``n``
    cylinders of ``g`` at joint positions ``q`` and their rates (each base to tip)."""
    n = len(g.joints)
    out = [0.0] * (4 * n)
    for k, cyl in enumerate(g.cylinders):
        for d, v in enumerate(piston_of_joint(cyl, q[k], dq[k], ddq[k], dddq[k])):
            out[d * n + k] = float(v)
    return out
