"""Closed-form planar kinematics of the crane, read from the parsed plant.

The URDF is the one source of truth: pivots, pin frames and the tool point
are read from the plant's frames once, and then every query is closed form.
Planar vectors are (x, z) in the x-z plane; angles are about -y, so they turn
x towards z, as the URDF joint axes do.

The crane is a serial chain of joints from its base to its tool point
(``CraneGeometry.joints``), each driven by one cylinder between a barrel pin
on the joint's parent body and a rod pin on its child body. On a revolute
joint the cylinder closes a chain: with ``gamma = q + psi_r - psi_b`` the law
of cosines gives the pin-to-pin length ``l(q)^2 = L_b^2 + L_r^2 - 2 L_b L_r
cos(gamma)`` (the reference's ``sqrt(L1^2 + L11^2 + 2 L1 L11 cos q1)``), and
the piston position is ``x = l - l0``. On a prismatic joint the cylinder lies
along the joint: ``x = q``, ``J_x = 1`` (the telescope). ``J_x = dx/dq`` and
its derivatives are exact.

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
    prismatic: bool = False  # along a prismatic joint: l = l0 + q, x = q

    def length_derivatives(self, q):
        """``l, dl/dq, d2l/dq2, d3l/dq3`` at joint position ``q``."""
        if self.prismatic:
            zero = 0.0 * q  # of q's type (real, complex or symbolic)
            return self.dead_length + q, 1.0 + zero, zero, zero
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
        """``x, J_x, dJ_x/dq`` at joint position ``q``."""
        if self.prismatic:
            zero = 0.0 * q
            return q, 1.0 + zero, zero
        ell, l1, l2, _ = self.length_derivatives(q)
        return ell - self.dead_length, l1, l2

    def joint_angle(self, x):
        """Closed-form inverse: the joint position that gives piston position ``x``."""
        if self.prismatic:
            return x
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
        if self.prismatic:
            return 0.0, self.stroke
        lo = abs(self.barrel_length - self.rod_length) - self.dead_length
        hi = self.barrel_length + self.rod_length - self.dead_length
        return max(lo, 0.0), min(hi, self.stroke)

    def usable_range(self, margin):
        """``geometric_range`` less ``margin`` at each end: where a path may take the piston
        (``trajectory.stroke_margin``)."""
        lo, hi = self.geometric_range
        return lo + margin, hi - margin


@dc.dataclass(frozen=True)
class ChainJoint:
    """One joint of the serial chain, in its parent body's frame, and the cylinder driving it.

    Each body's frame is its joint's child frame, so a revolute joint turns its child about
    the child's origin and a prismatic one slides it along ``axis``.
    """

    name: str  # the cylinder's name; the joint is ``<name>_joint``
    parent: str  # the parent body (the previous joint's child, or the base)
    child: str
    pivot: tuple  # joint frame origin (x, z) in the parent body frame
    angle: float  # joint frame orientation about -y in the parent body frame
    axis: tuple  # prismatic: the unit axis (x, z) in the joint frame; revolute: (0, 0)
    limits: tuple  # the URDF's (lower, upper) [rad or m]
    cylinder: CylinderLinkage

    @property
    def prismatic(self) -> bool:
        return self.cylinder.prismatic

    @property
    def kind(self) -> str:
        return "prismatic" if self.prismatic else "revolute"

    def child_origin(self, q):
        """The child body's origin in the parent body frame at joint position ``q``."""
        if not self.prismatic:
            return self.pivot
        return vector_sum(self.pivot, rot(self.angle, (self.axis[0] * q, self.axis[1] * q)))


@dc.dataclass(frozen=True)
class CraneGeometry:
    """Everything the closed-form kinematics needs, from the plant's frames: the chain's
    joints from the base to the tool point, and the tool point in the last body's frame."""

    joints: tuple  # ChainJoint, base to tip
    tool_point: tuple  # tool point, in the last body's frame

    @property
    def cylinders(self):
        return tuple(j.cylinder for j in self.joints)

    @property
    def names(self):
        """The cylinders' names, base to tip."""
        return tuple(j.name for j in self.joints)

    @property
    def two_link(self) -> bool:
        """Whether the chain is two revolute joints, the crane of the closed-form inverse
        kinematics of a tool point (``joint_angles``) and the Cartesian paths."""
        return len(self.joints) == 2 and not any(j.prismatic for j in self.joints)

    # The two-link crane's names (lift then tilt), which its closed forms read.
    lift_pivot = property(lambda self: self.joints[0].pivot)  # lift joint origin, world
    lift_angle = property(lambda self: self.joints[0].angle)  # alpha1, world
    tilt_pivot = property(lambda self: self.joints[1].pivot)  # tilt joint origin, lift boom
    tilt_angle = property(lambda self: self.joints[1].angle)  # alpha2, lift boom
    lift = property(lambda self: self.joints[0].cylinder)
    tilt = property(lambda self: self.joints[1].cylinder)

    def body_angles(self, *q):
        """World orientation of each body of the chain at joint positions ``q``."""
        phis, phi = [], 0.0
        for joint, qk in zip(self.joints, q):
            phi = phi + joint.angle
            if not joint.prismatic:
                phi = phi + qk
            phis.append(phi)
        return tuple(phis)

    def body_origins(self, *q):
        """World position of each body's origin (its joint) at joint positions ``q``."""
        origins, origin, phi = [], (0.0, 0.0), 0.0
        for joint, qk, phi_k in zip(self.joints, q, self.body_angles(*q)):
            o = joint.child_origin(qk)
            origin = o if not origins else vector_sum(origin, rot(phi, o))
            origins.append(origin)
            phi = phi_k
        return tuple(origins)

    def tool_position(self, *q):
        """Forward kinematics of the tool point in world (x, z)."""
        origin = self.body_origins(*q)[-1]
        b = rot(self.body_angles(*q)[-1], self.tool_point)
        return (origin[0] + b[0], origin[1] + b[1])

    def pins_world(self, *q):
        """World positions of every cylinder's barrel and rod pins."""
        phis, origins = self.body_angles(*q), self.body_origins(*q)
        pins = {}
        for k, joint in enumerate(self.joints):
            c = joint.cylinder
            barrel = c.barrel_pin_parent
            if k > 0:
                barrel = vector_sum(origins[k - 1], rot(phis[k - 1], barrel))
            pins[f"{joint.name}_barrel"] = barrel
            pins[f"{joint.name}_rod"] = vector_sum(origins[k], rot(phis[k], c.rod_pin_child))
        return pins

    @functools.cached_property
    def arms(self):
        """``|p|, |t|``: the lengths of the tilt pivot's and the tool point's arms."""
        return math.hypot(*self.tilt_pivot), math.hypot(*self.tool_point)

    def joint_angles(self, point):
        """Closed-form inverse kinematics of the tool point (elbow branch of the crane)."""
        if not self.two_link:
            raise ValueError(
                "the tool point's closed-form inverse kinematics is that of two revolute "
                f"joints; this crane has {', '.join(j.kind for j in self.joints)} joints"
            )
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


def _revolute_linkage(plant, joint, name, barrel_frame, rod_frame, cylinder):
    """The closed chain of the cylinder ``name`` about the revolute ``joint``."""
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


def _prismatic_linkage(plant, joint, name, barrel_frame, rod_frame, cylinder, field):
    """The cylinder ``name`` along the prismatic ``joint``: its pins on the joint's line, the
    rod pin further along the axis; ``x = q`` and ``l0`` the pins' distance at ``q = 0``."""
    X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
    b_P = planar(plant.GetFrameByName(barrel_frame).GetFixedPoseInBodyFrame().translation())
    r_C = planar(plant.GetFrameByName(rod_frame).GetFixedPoseInBodyFrame().translation())
    angle = angle_of(X_PF.rotation())
    axis = rot(angle, planar(joint.translation_axis()))
    rod = vector_sum(planar(X_PF.translation()), rot(angle, r_C))  # at q = 0, parent frame
    d = vector_difference(rod, b_P)
    length = math.hypot(*d)
    along = d[0] * axis[0] + d[1] * axis[1]
    if not (length > 0 and along > 0 and abs(cross(d, axis)) <= 1e-6 * length):
        raise ConfigError(
            f"{field}: {barrel_frame} and {rod_frame} must lie on {joint.name()}'s axis, the "
            "rod pin further along it (a cylinder along a prismatic joint)"
        )
    return CylinderLinkage(
        name=name,
        barrel_length=0.0,
        rod_length=0.0,
        offset=0.0,
        dead_length=length,
        stroke=cylinder.stroke,
        branch=1.0,
        barrel_pin_parent=b_P,
        rod_pin_child=r_C,
        prismatic=True,
    )


def crane_geometry(plant, config, field="crane.urdf") -> CraneGeometry:
    """Read the closed-form geometry of the chain from a finalized crane plant (``add_crane``
    checked it): the joints ``<c>_joint`` of ``config.cylinders()``, base to tip."""
    joints = []
    for name, cylinder in config.cylinders():
        joint = plant.GetJointByName(f"{name}_joint")
        if not joint.frame_on_child().GetFixedPoseInBodyFrame().IsExactlyIdentity():
            raise ConfigError(f"{joint.name()}: the child frame must be the body frame")
        X = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        pins = (f"{name}_barrel_pin", f"{name}_rod_pin")
        prismatic = joint.type_name() == "prismatic"
        if prismatic:
            linkage = _prismatic_linkage(plant, joint, name, *pins, cylinder, field)
            axis = planar(joint.translation_axis())
        else:
            linkage = _revolute_linkage(plant, joint, name, *pins, cylinder)
            axis = (0.0, 0.0)
        joints.append(
            ChainJoint(
                name=name,
                parent=joint.parent_body().name(),
                child=joint.child_body().name(),
                pivot=planar(X.translation()),
                angle=angle_of(X.rotation()),
                axis=axis,
                limits=tuple(
                    float(v[0])
                    for v in (joint.position_lower_limits(), joint.position_upper_limits())
                ),
                cylinder=linkage,
            )
        )
    tool = plant.GetFrameByName("tool_point").GetFixedPoseInBodyFrame().translation()
    return CraneGeometry(joints=tuple(joints), tool_point=planar(tool))
