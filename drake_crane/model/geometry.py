"""Closed-form planar kinematics of the crane, read from the parsed plant.

The URDF is the one source of truth: pivots, pin frames and the tool point
are read from the plant's frames once, and then every query is closed form.
Planar vectors are (x, z) in the x-z plane; angles are about -y, so they turn
x towards z, as the URDF joint axes do.

Cylinder k runs between a barrel pin on the joint's parent body and a rod pin
on its child body. With ``gamma = q + psi_r - psi_b`` the law of cosines gives
the pin-to-pin length ``l(q)^2 = L_b^2 + L_r^2 - 2 L_b L_r cos(gamma)`` (the
reference's ``sqrt(L1^2 + L11^2 + 2 L1 L11 cos q1)``), and the piston position
is ``x = l - l0``. ``J_x = dx/dq`` and its derivatives are exact.

All functions accept real, complex or symbolic arguments (``scalar``): the
ideal-mode controller differentiates them by complex step, and the cylinder
systems compile them to C++.
"""

import dataclasses as dc
import functools
import math

from drake_crane.config import ConfigError
from drake_crane.model.scalar import cos, sin, sqrt


def rot(phi, v):
    """Rotate the planar vector ``v`` by ``phi``."""
    c, s = cos(phi), sin(phi)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def perp(v):
    """``J v``: ``v`` turned by +90 degrees."""
    return (-v[1], v[0])


def cross(a, b):
    """The planar cross product, the moment of ``b`` at lever ``a`` about -y."""
    return a[0] * b[1] - a[1] * b[0]


def planar(xyz):
    return (float(xyz[0]), float(xyz[2]))


def angle_of(rotation_matrix):
    """The angle about -y of a rotation that keeps the x-z plane."""
    R = rotation_matrix.matrix()
    return math.atan2(R[2, 0], R[0, 0])


@dc.dataclass(frozen=True)
class CylinderLinkage:
    """Pin-to-pin geometry of one cylinder about its joint (in the joint frame)."""

    name: str
    barrel_length: float  # L_b: pivot to barrel pin
    rod_length: float  # L_r: pivot to rod pin
    offset: float  # psi_r - psi_b
    dead_length: float  # l0: pin-to-pin length at x = 0
    stroke: float
    branch: float  # sign of sin(gamma) on the operating branch
    barrel_pin_parent: tuple  # barrel pin in the parent body frame
    rod_pin_child: tuple  # rod pin in the child body frame

    def length_derivatives(self, q):
        """``l, dl/dq, d2l/dq2, d3l/dq3`` at joint angle ``q``."""
        ab2 = 2.0 * self.barrel_length * self.rod_length
        g = q + self.offset
        cg, sg = cos(g), sin(g)
        s = self.barrel_length**2 + self.rod_length**2 - ab2 * cg
        s1, s2, s3 = ab2 * sg, ab2 * cg, -ab2 * sg
        ell = sqrt(s)
        l1 = s1 / (2 * ell)
        l2 = (s2 - 2 * l1 * l1) / (2 * ell)
        l3 = (s3 - 6 * l1 * l2) / (2 * ell)
        return ell, l1, l2, l3

    def piston(self, q):
        """``x, J_x, dJ_x/dq`` at joint angle ``q``."""
        ell, l1, l2, _ = self.length_derivatives(q)
        return ell - self.dead_length, l1, l2

    def joint_angle(self, x):
        """Closed-form inverse: the joint angle that gives piston position ``x``."""
        c = self.joint_cosine(x)
        if not -1.0 <= c <= 1.0:
            ell = x + self.dead_length
            raise ValueError(f"{self.name}: pin-to-pin length {ell:.4f} m is not reachable")
        return self.angle_of_cosine(c)

    def joint_cosine(self, x):
        """``cos(gamma)`` at piston position ``x`` (law of cosines); in [-1, 1] if reachable."""
        ell = x + self.dead_length
        a, b = self.barrel_length, self.rod_length
        return (a * a + b * b - ell * ell) / (2 * a * b)

    def angle_of_cosine(self, c):
        """The joint angle on the operating branch where ``cos(gamma) = c``."""
        return wrap_angle(self.branch * math.acos(c) - self.offset)

    @property
    def geometric_range(self):
        """The piston positions the pin geometry allows, within the stroke."""
        lo = abs(self.barrel_length - self.rod_length) - self.dead_length
        hi = self.barrel_length + self.rod_length - self.dead_length
        return max(lo, 0.0), min(hi, self.stroke)

    def usable_range(self, margin):
        """``geometric_range`` less ``margin`` at each end: where a path may take the piston
        (``trajectory.stroke_margin``)."""
        lo, hi = self.geometric_range
        return lo + margin, hi - margin


@dc.dataclass(frozen=True)
class CraneGeometry:
    """Everything the closed-form kinematics needs, from the plant's frames."""

    lift_pivot: tuple  # lift joint origin, world
    lift_angle: float  # alpha1: lift joint frame orientation, world
    tilt_pivot: tuple  # tilt joint origin, lift-boom frame
    tilt_angle: float  # alpha2: tilt joint frame orientation, lift-boom frame
    tool_point: tuple  # tool point, tilt-boom frame
    lift: CylinderLinkage
    tilt: CylinderLinkage

    @property
    def cylinders(self):
        return (self.lift, self.tilt)

    def body_angles(self, q1, q2):
        """World orientation of the lift boom and of the tilt boom."""
        return body_angles(self, q1, q2)

    def tool_position(self, q1, q2):
        """Forward kinematics of the tool point in world (x, z)."""
        phi1, phi2 = self.body_angles(q1, q2)
        a = rot(phi1, self.tilt_pivot)
        b = rot(phi2, self.tool_point)
        return (
            self.lift_pivot[0] + a[0] + b[0],
            self.lift_pivot[1] + a[1] + b[1],
        )

    def pins_world(self, q1, q2):
        """World positions of the barrel and rod pins of both cylinders."""
        phi1, phi2 = self.body_angles(q1, q2)
        o1 = self.lift_pivot
        o2 = vector_sum(o1, rot(phi1, self.tilt_pivot))
        return {
            "lift_barrel": self.lift.barrel_pin_parent,
            "lift_rod": vector_sum(o1, rot(phi1, self.lift.rod_pin_child)),
            "tilt_barrel": vector_sum(o1, rot(phi1, self.tilt.barrel_pin_parent)),
            "tilt_rod": vector_sum(o2, rot(phi2, self.tilt.rod_pin_child)),
        }

    @functools.cached_property
    def arms(self):
        """``|p|, |t|``: the lengths of the tilt pivot's and the tool point's arms."""
        return math.hypot(*self.tilt_pivot), math.hypot(*self.tool_point)

    def joint_angles(self, point):
        """Closed-form inverse kinematics of the tool point (elbow branch of the crane)."""
        q = tool_joint_angles(self, point)
        if math.isnan(q[0]):
            raise ValueError(f"tool point {point} is out of reach")
        return q

    def tool_derivatives_to_joint(self, q, dp, ddp, dddp):
        """Joint rates from tool-point rates (1st to 3rd derivative), exactly
        (``tool_rates_to_joint``)."""
        return tool_rates_to_joint(self, q, dp, ddp, dddp)


# The crane's kinematics as functions of a geometry ``g``: a ``CraneGeometry`` in Python, its
# stand-in ``jit.GeometryParams`` in compiled code (the reference's samples), one source.
# Powers are written as products: numba multiplies where Python calls ``pow``, which can
# differ in the last bit; with products both give the same floats.


def body_angles(g, q1, q2):
    """World orientation of the lift boom and of the tilt boom."""
    phi1 = g.lift_angle + q1
    return phi1, phi1 + g.tilt_angle + q2


def tool_joint_angles(g, point):
    """``CraneGeometry.joint_angles``, with NaNs for a point out of reach."""
    d = vector_difference(point, g.lift_pivot)
    d = rot(-g.lift_angle, d)
    p, t = g.tilt_pivot, g.tool_point
    lp, lt = g.arms
    c = (d[0] * d[0] + d[1] * d[1] - lp * lp - lt * lt) / (2 * lp * lt)
    if not -1.0 <= c <= 1.0:
        return math.nan, math.nan
    # |p + R(alpha2 + q2) t|: the angle between p and R(...) t is
    # alpha2 + q2 + psi_t - psi_p; the crane folds its tilt boom down.
    rel = -math.acos(c)
    q2 = rel - g.tilt_angle - math.atan2(t[1], t[0]) + math.atan2(p[1], p[0])
    v = vector_sum(p, rot(g.tilt_angle + q2, t))
    q1 = math.atan2(d[1], d[0]) - math.atan2(v[1], v[0])
    return wrap_angle(q1), wrap_angle(q2)


def solve_rates(JA, JB, det, r):
    """``[J A, J B] w = r`` for ``w = (w1, w12)``."""
    w1 = (r[0] * JB[1] - JB[0] * r[1]) / det
    w12 = (JA[0] * r[1] - r[0] * JA[1]) / det
    return w1, w12


def tool_rates_to_joint(g, q, dp, ddp, dddp):
    """Joint rates from tool-point rates (1st to 3rd derivative), exactly.

    With ``A = R(phi1) p`` and ``B = R(phi2) t`` the tool point is
    ``o + A + B``; differentiating three times gives linear equations in
    the highest joint derivative with the matrix ``[J A, J B]``.
    """
    phi1, phi2 = body_angles(g, q[0], q[1])
    A = rot(phi1, g.tilt_pivot)
    B = rot(phi2, g.tool_point)
    JA, JB = perp(A), perp(B)
    det = JA[0] * JB[1] - JB[0] * JA[1]
    w1, w12 = solve_rates(JA, JB, det, dp)
    r2 = (
        ddp[0] + A[0] * (w1 * w1) + B[0] * (w12 * w12),
        ddp[1] + A[1] * (w1 * w1) + B[1] * (w12 * w12),
    )
    a1, a12 = solve_rates(JA, JB, det, r2)
    c1, c12 = w1 * w1 * w1, w12 * w12 * w12
    r3 = (
        dddp[0] + 3 * (A[0] * w1 * a1 + B[0] * w12 * a12) + (JA[0] * c1 + JB[0] * c12),
        dddp[1] + 3 * (A[1] * w1 * a1 + B[1] * w12 * a12) + (JA[1] * c1 + JB[1] * c12),
    )
    j1, j12 = solve_rates(JA, JB, det, r3)
    return (w1, w12 - w1), (a1, a12 - a1), (j1, j12 - j1)


def vector_sum(a, b):
    """``a + b`` of planar vectors."""
    return (a[0] + b[0], a[1] + b[1])


def vector_difference(a, b):
    """``a - b`` of planar vectors."""
    return (a[0] - b[0], a[1] - b[1])


def wrap_angle(a):
    """``a`` wrapped into ``(-pi, pi]``."""
    return math.atan2(math.sin(a), math.cos(a))


def _linkage(plant, name, joint_name, barrel_frame, rod_frame, cylinder):
    joint = plant.GetJointByName(joint_name)
    X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
    X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
    b_P = plant.GetFrameByName(barrel_frame).GetFixedPoseInBodyFrame().translation()
    r_C = plant.GetFrameByName(rod_frame).GetFixedPoseInBodyFrame().translation()
    b_F = planar(X_PF.inverse().multiply(b_P))
    r_M = planar(X_CM.inverse().multiply(r_C))
    offset = math.atan2(r_M[1], r_M[0]) - math.atan2(b_F[1], b_F[0])
    q_mid = 0.5 * (joint.position_lower_limits()[0] + joint.position_upper_limits()[0])
    branch = 1.0 if math.sin(q_mid + offset) >= 0 else -1.0
    return CylinderLinkage(
        name=name,
        barrel_length=math.hypot(*b_F),
        rod_length=math.hypot(*r_M),
        offset=offset,
        dead_length=cylinder.dead_length,
        stroke=cylinder.stroke,
        branch=branch,
        barrel_pin_parent=planar(b_P),
        rod_pin_child=planar(r_C),
    )


def crane_geometry(plant, hydraulics) -> CraneGeometry:
    """Read the closed-form geometry from a finalized crane plant."""
    lift_joint = plant.GetJointByName("lift_joint")
    tilt_joint = plant.GetJointByName("tilt_joint")
    for j in (lift_joint, tilt_joint):
        for f in (j.frame_on_child(),):
            if not f.GetFixedPoseInBodyFrame().IsExactlyIdentity():
                raise ConfigError(f"{j.name()}: the child frame must be the body frame")
    X1 = lift_joint.frame_on_parent().GetFixedPoseInBodyFrame()
    X2 = tilt_joint.frame_on_parent().GetFixedPoseInBodyFrame()
    tool = plant.GetFrameByName("tool_point").GetFixedPoseInBodyFrame().translation()
    return CraneGeometry(
        lift_pivot=planar(X1.translation()),
        lift_angle=angle_of(X1.rotation()),
        tilt_pivot=planar(X2.translation()),
        tilt_angle=angle_of(X2.rotation()),
        tool_point=planar(tool),
        lift=_linkage(
            plant, "lift", "lift_joint", "lift_barrel_pin", "lift_rod_pin", hydraulics.lift
        ),
        tilt=_linkage(
            plant, "tilt", "tilt_joint", "tilt_barrel_pin", "tilt_rod_pin", hydraulics.tilt
        ),
    )
