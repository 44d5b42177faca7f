"""Virtual power flows at every virtual cutting point, recorded inside the diagram.

The decomposition is the paper's Fig. 4 (docs/design.md): the world
drives the base O0 through BCC1; O0 drives the lift joint (open chain 1,
B1 -> T1) and the lift cylinder (open chain 2, B2 -> T2); both drive the lift
boom O1; O1 drives the tilt joint (chain 3, B3 -> T3) and the tilt cylinder
(chain 4, B4 -> T4); both drive the tilt boom O2, whose free end is G. At
every VCP, ``F`` is the force that the driving subsystem exerts on the driven
one, and ``p = (V_r - V)^T (F_r - F)`` (eq. 1).

Vectors are planar, ``(x, z, about -y)``. The crane moves in its plane, so the
out-of-plane components of ``V`` and ``V_r`` are identically zero and add
nothing to any ``p``.

``p`` is computed twice at each VCP, each time with only one side's
quantities, in that side's own frame:

* rigid bodies (O0, O1, O2) use their body twist from the plant, shifted to
  the VCP, and their required twist from the controller;
* the joint chains use the joint rate and propagate the twist of the body at
  their other end through the joint (``V_T = U^T V_B + z qdot``);
* the cylinders are two-force members: only the axial components carry a
  force, and the axial speed of one pin is that of the other plus ``xdot``.

Actual forces come from the plant: the joint reaction forces
(``get_reaction_forces_output_port``) and the cylinder forces the plant was
given. The cylinders act through generalized forces, so the reported joint
wrench carries the cylinder's moment (as if a motor drove the joint) and lacks
its linear push; ``physical_joint_force`` removes the cylinder pin force,
shifted to the pivot. Required forces come from the controller's force
distribution (``vdc.rigid_chain``).

The recorder also logs each subsystem's accompanying function and dissipation:

* rigid bodies: ``1/2 (V_r - V)^T M (V_r - V)`` and ``(V_r - V)^T K_A (V_r - V)``;
* cylinders, SMIMO: eq. 26 divided by ``k_x`` (eq. 28) and
  ``(k_fa (f_ar - f_a)^2 + k_fb (f_br - f_b)^2) / k_x`` (eq. 29);
* cylinders, 4-way: ``(f_pr - f_p)^2 / (2 beta k_x)`` and ``k_f / k_x (f_pr - f_p)^2``,
  the same argument for the load-pressure law;
* massless open chains (joints and cylinder bodies): ``0``;

and for Lemma 1 (eq. 27) ``v_fd`` and its bound.

Required quantities: in ideal mode they are recomputed with ``vdc.required``
from the exact inputs the continuous controller uses (so they are the same
numbers). In realistic mode they are what the sampled controller holds: the
row of its last sample (``xdot_r``, ``f_cr``, ``f_pr``, ``p_ar``, ``p_br``) and
its chain, recomputed from the quantized position and filtered velocity in
its discrete state, and the desired motion at that sample's time.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from drake_crane.config import CYLINDERS, ConfigError, CraneConfig
from drake_crane.control import vdc
from drake_crane.control.controllers.vdc import vdc_law, vdc_models
from drake_crane.control.setups import ValveSetup
from drake_crane.model import friction
from drake_crane.model.cylinders import CYLINDER_SIGNALS
from drake_crane.model.geometry import cross, perp, planar, rot
from drake_crane.verification import excitation

VCPS = ("BCC1", "B1", "T1", "B2", "T2", "B3", "T3", "B4", "T4", "G")

# Subsystem -> (driven VCPs, driving VCPs), paper Fig. 4 and eq. 31.
SUBSYSTEMS = {
    "O0": (("BCC1",), ("B1", "B2")),
    "chain1": (("B1",), ("T1",)),
    "chain2": (("B2",), ("T2",)),
    "O1": (("T1", "T2"), ("B3", "B4")),
    "chain3": (("B3",), ("T3",)),
    "chain4": (("B4",), ("T4",)),
    "O2": (("T3", "T4"), ("G",)),
}
LABELS = {
    "O0": "base O0",
    "chain1": "lift joint (chain 1)",
    "chain2": "lift cylinder (chain 2)",
    "O1": "lift boom O1",
    "chain3": "tilt joint (chain 3)",
    "chain4": "tilt cylinder (chain 4)",
    "O2": "tilt boom O2",
}
# Subsystems with a non-zero accompanying function; the rest are massless or fixed.
STORING = ("O1", "O2", "chain2", "chain4")
CYLINDER_CHAIN = {"lift": "chain2", "tilt": "chain4"}
# VCPs where ``flip_transform`` can break one side's transform (its angle or lever arm);
# at B1, T1 and B2 the side it would touch has no velocity error that the transform carries.
FLIPPABLE = ("T2", "B3", "T3", "B4", "T4")
JOINTS = ("lift_joint", "tilt_joint")


@dc.dataclass(frozen=True)
class RecorderOptions:
    """Deliberate recorder faults, for tests that must see a check fail.

    ``K_A``: the dissipation gain the recorder assumes (``None``: the
    controller's). ``flip_transform``: a VCP where one side's transform is
    applied with the wrong sign of its angle or lever arm. ``wrong_side_joint``:
    a joint whose reaction is taken as the force on its parent instead of its
    child. ``uncorrected_joint``: a joint whose reaction is used as the plant
    reports it, with the cylinder's moment and without its push
    (``physical_joint_force`` skipped). ``supply_volume_scale``: the supply line's
    volume the supply check assumes, over the configured one.
    """

    K_A: float | None = None
    flip_transform: str = ""
    wrong_side_joint: str = ""
    uncorrected_joint: str = ""
    supply_volume_scale: float = 1.0

    def validate(self):
        if self.flip_transform not in ("", *FLIPPABLE):
            raise ConfigError(
                f"flip_transform = {self.flip_transform!r}: must be '' or one of {FLIPPABLE}"
            )
        for field in ("wrong_side_joint", "uncorrected_joint"):
            if getattr(self, field) not in ("", *JOINTS):
                raise ConfigError(
                    f"{field} = {getattr(self, field)!r}: must be '' or one of {JOINTS}"
                )
        if self.K_A is not None and not (math.isfinite(self.K_A) and self.K_A > 0):
            raise ConfigError(f"K_A = {self.K_A!r}: must be a finite number > 0")
        scale = self.supply_volume_scale
        if not (math.isfinite(scale) and scale > 0):
            raise ConfigError(f"supply_volume_scale = {scale!r}: must be a finite number > 0")


NO_FAULTS = RecorderOptions()


class Layout:
    """Named slices of the recorder's output vector."""

    def __init__(self):
        self.slices = {}
        self.size = 0
        for vcp in VCPS:
            for part in ("V", "V_r", "F", "F_r"):
                self._add(f"{vcp}.{part}", 3)
            for part in ("p_driving", "p_driven", "p_scale"):
                self._add(f"{vcp}.{part}", 1)
        for name in STORING:
            self._add(f"{name}.v", 1)
            self._add(f"{name}.dissipation", 1)
        for joint in JOINTS:
            self._add(f"{joint}.F_reaction", 3)  # from the plant's reaction forces
            self._add(f"{joint}.F_newton", 3)  # from the child body's Newton-Euler equations
            self._add(f"{joint}.F_scale", 1)
        for cyl in CYLINDERS:
            self._add(f"{cyl}.v_fd", 1)  # eq. 26 (SMIMO) or its 4-way analogue
            self._add(f"{cyl}.loss", 1)  # eq. 27: dv_fd/dt <= -loss - coupling
            self._add(f"{cyl}.coupling", 1)
            self._add(f"{cyl}.force_errors", 2)  # (f_ar - f_a, f_br - f_b) or (f_pr - f_p, 0)
            # What the checks' integrator bound needs: the chamber pressures, the
            # sensitivities of v_fd and of the cylinder force to them (eq. 6) and to the
            # joint rate (the seals' friction slope, eq. 5, times J_x and the rate's scale
            # max(1, |qd|)), k_x and the piston's velocity error xdot_r - xdot.
            self._add(f"{cyl}.pressures", 2)
            self._add(f"{cyl}.dv_fd_dp", 2)
            self._add(f"{cyl}.dforce_dp", 2)
            self._add(f"{cyl}.dforce_dqd", 1)
            self._add(f"{cyl}.k_x", 1)
            self._add(f"{cyl}.velocity_error", 1)
        self._add("valid", 1)

    def _add(self, name, n):
        self.slices[name] = slice(self.size, self.size + n)
        self.size += n


class PowerFlowLog:
    """The recorded signals of one run, by name: ``log["T2.p_driven"]``.

    ``step_times``: when each integrator step ended (``PowerFlowRecorder.step_times``);
    ``excitations``: what was done to the loop (``excitation.Excitation``), which divides
    the run into the segments the checks scale by.
    """

    def __init__(self, times, data, step_times=None, excitations=()):
        self.times = np.asarray(times)
        self.data = np.asarray(data)
        self.layout = Layout()
        self.step_times = None if step_times is None else np.asarray(step_times)
        self.excitations = list(excitations)

    @property
    def steps(self):
        """The integrator steps that ended in each log interval ``(t_i, t_i+1]`` (one each
        when the step times are unknown)."""
        if self.step_times is None:
            return np.ones(len(self.times) - 1)
        ends = np.searchsorted(self.times, self.step_times, side="left")
        counts = np.bincount(ends, minlength=len(self.times) + 1)[1 : len(self.times)]
        return np.maximum(counts, 1).astype(float)

    def __getitem__(self, name):
        s = self.layout.slices[name]
        rows = self.data[s]
        return rows[0] if s.stop - s.start == 1 else rows

    def v(self, subsystem):
        """The accompanying function of ``subsystem`` (zero for massless or fixed ones)."""
        if subsystem in STORING:
            return self[f"{subsystem}.v"]
        return np.zeros_like(self.times)

    def dissipation(self, subsystem):
        if subsystem in STORING:
            return self[f"{subsystem}.dissipation"]
        return np.zeros_like(self.times)

    @property
    def valid(self):
        return self["valid"] > 0.5


def _planar_wrench(F: SpatialForce):
    """``(f_x, f_z, n about -y)`` of a 3-D spatial force."""
    f, tau = F.translational(), F.rotational()
    return (float(f[0]), float(f[2]), -float(tau[1]))


def _planar_twist_body(V_W, phi):
    """A body's planar twist in its own frame, from its world spatial velocity."""
    v, w = V_W.translational(), V_W.rotational()
    vb = rot(-phi, (float(v[0]), float(v[2])))
    return (vb[0], vb[1], -float(w[1]))


def _shift(V, r):
    """The twist ``V`` of a body moved to the point ``r`` of the same frame: ``v + w J r``."""
    Jr = perp(r)
    return (V[0] + V[2] * Jr[0], V[1] + V[2] * Jr[1], V[2])


def _rotated(angle, X):
    """The planar spatial vector ``X`` expressed in a frame turned by ``-angle``."""
    v = rot(angle, X[:2])
    return (v[0], v[1], X[2])


def _pin_force(f, n, r):
    """A pure force ``f n`` at the point ``r``, as a spatial force at the frame origin."""
    F = (f * n[0], f * n[1])
    return (F[0], F[1], cross(r, F))


def _unit(v):
    norm = math.hypot(v[0], v[1])
    return (v[0] / norm, v[1] / norm)


def _sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def vpf(V, V_r, F, F_r):
    """Eq. 1: ``p = (V_r - V)^T (F_r - F)``."""
    return sum((vr - v) * (fr - f) for v, vr, f, fr in zip(V, V_r, F, F_r))


def _scale(V, V_r, F, F_r):
    """``sum |V_i| + |V_ri|)(|F_i| + |F_ri|)``: the size of the terms summed in ``p``."""
    return sum((abs(a) + abs(b)) * (abs(c) + abs(d)) for a, b, c, d in zip(V, V_r, F, F_r))


def physical_joint_force(F_reported, f_c, n, r_pin):
    """The pin force a revolute joint really carries, on its child, at the pivot.

    With the cylinder applied as generalized forces the plant reports the
    joint wrench of a motor-driven joint: the cylinder's moment included, its
    linear push missing. Subtract the cylinder's rod-pin force ``f_c n`` at
    ``r_pin`` (child frame), shifted to the pivot.
    """
    return _sub(F_reported, _pin_force(f_c, n, r_pin))


@dc.dataclass
class Snapshot:
    """Everything both sides of every VCP need at one instant.

    Actual (plant): ``q, qd``; body twists ``V1`` (O1 frame), ``V2`` (O2
    frame); joint pin forces ``F_J1`` on O1 and ``F_J3`` on O2 (their own
    frames); cylinder forces ``f_c``; piston speeds ``xdot``; cylinder axes
    (barrel to rod) ``n2`` (O1 frame), ``n4_O1`` and ``n4`` (O2 frame) and in the
    world ``n2_W``. Required (controller): ``V1r, V2r, qdot_r, xdot_r, f_cr,
    f_T1`` (O1 frame), ``f_T3`` (O2 frame), and its axes ``n2r, n4r_O1, n4r``.
    The world's force on the tool point (an excitation pulse) is ``-F_G``: ``F_G`` is
    the force O2 exerts on the world at G (O2 frame).
    """

    q: tuple
    qd: tuple
    V1: tuple
    V2: tuple
    F_J1: tuple
    F_J3: tuple
    f_c: tuple
    xdot: tuple
    n2: tuple
    n4_O1: tuple
    n4: tuple
    n2_W: tuple
    V1r: tuple
    V2r: tuple
    qdot_r: tuple
    xdot_r: tuple
    f_cr: tuple
    f_T1: tuple
    f_T3: tuple
    n2r: tuple
    n4r_O1: tuple
    n4r: tuple
    F_G: tuple = (0.0, 0.0, 0.0)


def cylinder_axes(geometry, q):
    """The cylinders' unit axes (barrel to rod) at ``q``, keyed as ``Snapshot`` names them:
    ``n2_W`` in the world, ``n2`` and ``n4_O1`` in O1's frame, ``n4`` in O2's."""
    pins = geometry.pins_world(*q)
    phi1, phi2 = geometry.body_angles(*q)
    n2_W = _unit(_sub(pins["lift_rod"], pins["lift_barrel"]))
    n4_W = _unit(_sub(pins["tilt_rod"], pins["tilt_barrel"]))
    return {"n2": rot(-phi1, n2_W), "n4_O1": rot(-phi1, n4_W), "n4": rot(-phi2, n4_W), "n2_W": n2_W}


def vcp_sides(s: Snapshot, geometry, options: RecorderOptions = NO_FAULTS):
    """``{vcp: (driving side, driven side)}``, each side ``(V, V_r, F, F_r)`` in its own frame.

    Cylinder sides are axial: ``(x_axial, 0, 0)``, because a two-force member
    carries neither a transverse force nor a moment.
    """
    g = geometry
    phi1, _ = g.body_angles(*s.q)
    th2 = g.tilt_angle + s.q[1]
    p2, b4, r2, r4 = (
        g.tilt_pivot,
        g.tilt.barrel_pin_parent,
        g.lift.rod_pin_child,
        g.tilt.rod_pin_child,
    )
    zero = (0.0, 0.0, 0.0)

    def sign(vcp):
        return -1.0 if options.flip_transform == vcp else 1.0

    def axial(v, v_r, f, f_r):
        return ((v, 0.0, 0.0), (v_r, 0.0, 0.0), (f, 0.0, 0.0), (f_r, 0.0, 0.0))

    def along(V, n):
        return V[0] * n[0] + V[1] * n[1]

    def joint_side(q, V, V_r, qd, qd_r, F, F_r):
        """A joint's side in its parent-side frame: the child body's twist less the joint
        rate, and the joint force, turned by ``q``."""
        return (
            _rotated(q, (V[0], V[1], V[2] - qd)),
            _rotated(q, (V_r[0], V_r[1], V_r[2] - qd_r)),
            _rotated(q, F),
            _rotated(q, F_r),
        )

    def pin_force(f, n):
        return (f * n[0], f * n[1], 0.0)

    def cylinder_side(k, V, V_r, r, n, n_r, stroke):
        """Cylinder ``k``'s axial side at an end whose pin moves with ``V`` at ``r``: that
        pin's speed along the axis, plus ``stroke`` (+1 rod, -1 barrel) times ``xdot``."""
        return axial(
            along(_shift(V, r), n) + stroke * s.xdot[k],
            along(_shift(V_r, r), n_r) + stroke * s.xdot_r[k],
            s.f_c[k],
            s.f_cr[k],
        )

    F_T1r = (s.f_T1[0], s.f_T1[1], 0.0)
    F_T3r = (s.f_T3[0], s.f_T3[1], 0.0)
    F_B2 = (s.f_c[0] * s.n2_W[0], s.f_c[0] * s.n2_W[1], 0.0)
    F_B2r = (*(s.f_cr[0] * c for c in rot(phi1, s.n2r)), 0.0)
    sides = {}
    # O0 is fixed (V = V_r = 0) and carries what B1 and B2 need: its VPFs vanish.
    F_B1_W = _rotated(phi1, s.F_J1)
    F_B1r_W = _rotated(phi1, F_T1r)
    lever = (
        g.lift.barrel_pin_parent[0] - g.lift_pivot[0],
        g.lift.barrel_pin_parent[1] - g.lift_pivot[1],
    )
    shifted = _pin_force(s.f_c[0], s.n2_W, lever)
    shifted_r = _pin_force(s.f_cr[0], rot(phi1, s.n2r), lever)
    F_BCC = tuple(a + b for a, b in zip(F_B1_W, shifted))
    F_BCCr = tuple(a + b for a, b in zip(F_B1r_W, shifted_r))
    sides["BCC1"] = ((zero, zero, F_BCC, F_BCCr), (zero, zero, F_BCC, F_BCCr))
    # B1: O0 (world frame) -> lift joint (its parent-side frame, O1 turned by -q1).
    a = sign("B1") * phi1
    sides["B1"] = (
        (zero, zero, _rotated(a, s.F_J1), _rotated(a, F_T1r)),
        joint_side(s.q[0], s.V1, s.V1r, s.qd[0], s.qdot_r[0], s.F_J1, F_T1r),
    )
    # T1: lift joint (V_T1 = U^T V_B1 + z qdot_1 with V_B1 = 0) -> O1.
    a = sign("T1") * s.q[0]
    sides["T1"] = (
        ((0.0, 0.0, s.qd[0]), (0.0, 0.0, s.qdot_r[0]), _rotated(a, s.F_J1), _rotated(a, F_T1r)),
        (s.V1, s.V1r, s.F_J1, F_T1r),
    )
    # B2: O0 (fixed) -> lift cylinder (barrel speed = rod speed - xdot along the axis).
    sides["B2"] = (
        (zero, zero, F_B2, F_B2r),
        cylinder_side(0, s.V1, s.V1r, r2, s.n2, s.n2r, -1.0),
    )
    # T2: lift cylinder (rod speed = barrel speed 0 + xdot) -> O1 at the rod pin.
    r = tuple(sign("T2") * c for c in r2)
    sides["T2"] = (
        axial(s.xdot[0], s.xdot_r[0], s.f_c[0], s.f_cr[0]),
        (_shift(s.V1, r), _shift(s.V1r, r), pin_force(s.f_c[0], s.n2), pin_force(s.f_cr[0], s.n2r)),
    )
    # B3: O1 at the tilt pivot -> tilt joint (parent-side frame, O2 turned by -q2),
    # whose twist is propagated back from O2: V_B3 = U (V_T3 - z qdot_2).
    a = sign("B3") * th2
    sides["B3"] = (
        (_shift(s.V1, p2), _shift(s.V1r, p2), _rotated(a, s.F_J3), _rotated(a, F_T3r)),
        joint_side(s.q[1], s.V2, s.V2r, s.qd[1], s.qdot_r[1], s.F_J3, F_T3r),
    )
    # T3: tilt joint (V_T3 = U^T V_B3 + z qdot_2, from O1) -> O2.
    a = -sign("T3") * g.tilt_angle
    V_B3, V_B3r = _shift(s.V1, p2), _shift(s.V1r, p2)
    sides["T3"] = (
        (
            _rotated(a, (V_B3[0], V_B3[1], V_B3[2] + s.qd[1])),
            _rotated(a, (V_B3r[0], V_B3r[1], V_B3r[2] + s.qdot_r[1])),
            _rotated(s.q[1], s.F_J3),
            _rotated(s.q[1], F_T3r),
        ),
        (s.V2, s.V2r, s.F_J3, F_T3r),
    )
    # B4: O1 at the tilt barrel pin -> tilt cylinder (barrel speed = rod speed - xdot).
    r = tuple(sign("B4") * c for c in b4)
    sides["B4"] = (
        (
            _shift(s.V1, r),
            _shift(s.V1r, r),
            pin_force(s.f_c[1], s.n4_O1),
            pin_force(s.f_cr[1], s.n4r_O1),
        ),
        cylinder_side(1, s.V2, s.V2r, r4, s.n4, s.n4r, -1.0),
    )
    # T4: tilt cylinder (rod speed = barrel speed on O1 + xdot) -> O2 at the rod pin.
    r = tuple(sign("T4") * c for c in b4)
    sides["T4"] = (
        cylinder_side(1, s.V1, s.V1r, r, s.n4_O1, s.n4r_O1, 1.0),
        (
            _shift(s.V2, r4),
            _shift(s.V2r, r4),
            pin_force(s.f_c[1], s.n4),
            pin_force(s.f_cr[1], s.n4r),
        ),
    )
    # G: the free end, where the world pushes only during an excitation pulse (F_r = 0:
    # the controller expects none); the world sees it in its own frame.
    V_G, V_Gr = _shift(s.V2, g.tool_point), _shift(s.V2r, g.tool_point)
    phi2 = phi1 + th2
    sides["G"] = (
        (V_G, V_Gr, s.F_G, zero),
        (_rotated(phi2, V_G), _rotated(phi2, V_Gr), _rotated(phi2, s.F_G), zero),
    )
    return sides


# The side whose frame is the rigid body at the VCP: its vectors are the ones logged.
_BODY_SIDE = {"BCC1": 1, "B1": 0, "T1": 1, "B2": 0, "T2": 1, "B3": 0, "T3": 1, "B4": 0, "T4": 1}


def joint_force_from_motion(body, a_o, alpha, omega, loads):
    """The wrench ``(f_x, f_z, n)`` at a body's origin that its joint must carry, given its
    motion and the other ``loads`` on it (wrenches at the origin, all in the body's frame).

    Newton-Euler for the planar rigid body: ``f = m a_c`` and, about the origin,
    ``n = I_c alpha + c x m a_c`` with ``a_c = a_o + alpha J c - omega^2 c`` the
    acceleration of its centre of mass ``c`` and ``I_c = I_o - m |c|^2``.
    """
    m, c = body.mass, body.com
    Jc = perp(c)
    a_c = (a_o[0] + alpha * Jc[0] - omega**2 * c[0], a_o[1] + alpha * Jc[1] - omega**2 * c[1])
    inertia_c = body.inertia - m * (c[0] ** 2 + c[1] ** 2)
    net = (m * a_c[0], m * a_c[1], inertia_c * alpha + m * cross(c, a_c))
    return tuple(n - sum(w[i] for w in loads) for i, n in enumerate(net))


def _wrench_size(*wrenches):
    """The size of the terms of a wrench sum: ``sum |w_i|`` over its components."""
    return sum(abs(c) for w in wrenches for c in w)


def rigid_body_terms(body, V, V_r, K_A):
    """``1/2 e^T M e`` and ``e^T K_A e`` with ``e = V_r - V`` (planar ``M`` of ``body``)."""
    e = _sub(V_r, V)
    m, c, inertia = body.mass, body.com, body.inertia
    Jc = perp(c)
    # M = [[m I, m J c], [m (J c)^T, I_o]]
    Me = (
        m * e[0] + m * Jc[0] * e[2],
        m * e[1] + m * Jc[1] * e[2],
        m * (Jc[0] * e[0] + Jc[1] * e[1]) + inertia * e[2],
    )
    return 0.5 * sum(a * b for a, b in zip(e, Me)), K_A * sum(a * a for a in e)


@dc.dataclass
class CylinderState:
    """One cylinder's actual and required hydraulic quantities."""

    p: tuple  # (p_a, p_b), plant
    refs: tuple  # the set-up's references (SMIMO: p_ar, p_br; 4-way: f_pr)
    f_pr: float
    f_cr: float
    f_c: float
    xdot: float
    xdot_r: float


def pressure_sensitivity(setup: ValveSetup, c: CylinderState, cyl, gains, beta, step=1e3):
    """``d v_fd / d p_a`` and ``d v_fd / d p_b`` at ``c``: central differences of
    ``cylinder_terms`` over ``step`` [Pa], exact for the set-ups' ``v_fd``, quadratic in the
    pressures. The checks' integrator bound maps the pressures' error floor through it."""
    out = []
    for j in range(2):
        moved = []
        for sign in (1.0, -1.0):
            p = list(c.p)
            p[j] += sign * step
            moved.append(cylinder_terms(setup, dc.replace(c, p=tuple(p)), cyl, gains, beta)[0])
        out.append((moved[0] - moved[1]) / (2 * step))
    return out


def friction_slope(xdot, fc, step=1e-7):
    """``|d f_f / d xdot|`` of the seals' friction (eq. 5) at ``xdot``, by central
    differences over ``step`` [m/s], far below the smoothing's 1 mm/s."""
    rise = friction.friction_force(xdot + step, fc) - friction.friction_force(xdot - step, fc)
    return abs(rise) / (2 * step)


def cylinder_terms(setup: ValveSetup, c: CylinderState, cyl, gains, beta):
    """``(v_fd, loss, coupling, force errors)`` of one cylinder (Lemma 1).

    SMIMO: ``v_fd = A_a^2/(2 beta)(p_ar - p_a)^2 + A_b^2/(2 beta)(p_br - p_b)^2``
    (eq. 26), ``loss = k_fa e_a^2 + k_fb e_b^2`` with ``e_a = f_ar - f_a``,
    ``e_b = f_br - f_b``. 4-way: ``v_fd = e^2 / (2 beta)``, ``loss = k_f e^2`` with
    ``e = f_pr - f_p``. Both: ``coupling = k_x (xdot_r - xdot)(f_cr - f_c)``, and
    eq. 27 reads ``dv_fd/dt <= -loss - coupling``. The cylinder's own function
    is ``v_fd / k_x`` with dissipation ``loss / k_x`` (eqs. 28-29). The force
    errors and the loss are the set-up's (``ValveSetup.force_errors``).
    """
    coupling = gains.k_x * (c.xdot_r - c.xdot) * (c.f_cr - c.f_c)
    e, loss = setup.force_errors(cyl, gains, c.p, c.f_pr, c.refs)
    return (e[0] ** 2 + e[1] ** 2) / (2 * beta), loss, coupling, e


class PowerFlowRecorder(LeafSystem):
    """Computes every VPF, accompanying function and dissipation term of the crane.

    Inputs: ``plant_state``, ``reaction_forces`` and ``generalized_acceleration``
    (the plant's), ``lift_cylinder``
    and ``tilt_cylinder`` (each pair's ``CYLINDER_SIGNALS``: the force the plant
    got), ``lift_pressures``, ``tilt_pressures``,
    ``desired_piston``, ``supply_pressure`` (what the controller measures), in
    realistic mode ``controller_state``, and with ``tool_force`` the world's force
    on the tool point (``excitation.ToolForcePulse``). Output:
    ``power_flows``, laid out by ``Layout``; a logger samples it. ``step_times`` collects
    the end of every integrator step (a per-step publish), which the checks' integrator
    bound counts.
    """

    def __init__(
        self,
        handles,
        config: CraneConfig,
        options: RecorderOptions = NO_FAULTS,
        tool_force=False,
    ):
        super().__init__()
        options.validate()
        self.set_name("power_flow_recorder")
        self.config, self.options = config, options
        station = handles.station
        self.geometry = station.geometry
        self.plant = station.plant
        self.plant_context = station.plant.CreateDefaultContext()
        self.bodies = [station.plant.GetBodyByName(n) for n in ("lift_boom", "tilt_boom")]
        self.gravity = planar(station.plant.gravity_field().gravity_vector())
        self.joints = [int(station.plant.GetJointByName(n).index()) for n in JOINTS]
        # VDC's own models and law, from the configuration: the same source the controller
        # was built from (the recorder reads the controller's signals through its ports)
        models = vdc_models(config, station)
        self.truth = models.plant_model  # the plant's own bodies give M
        self.model = models.controller_model
        self.law = vdc_law(config, station, handles.q0)[0] if config.mode == "ideal" else None
        self.setup = station.setup
        self.gains = station.setup.cylinder_gains(config)
        self.path = handles.path
        self.K_A = config.controller.K_A if options.K_A is None else options.K_A
        self.layout = Layout()
        self.step_times = []
        self.DeclarePerStepPublishEvent(self._count_step)
        self._state = self.DeclareVectorInputPort("plant_state", 4)
        self._reaction = self.DeclareAbstractInputPort(
            "reaction_forces", AbstractValue.Make([SpatialForce()])
        )
        self._cylinders = [
            self.DeclareVectorInputPort(f"{n}_cylinder", len(CYLINDER_SIGNALS)) for n in CYLINDERS
        ]
        self._pressures = [self.DeclareVectorInputPort(f"{n}_pressures", 2) for n in CYLINDERS]
        self._accel = self.DeclareVectorInputPort("generalized_acceleration", 2)
        self._tool = self.DeclareVectorInputPort("tool_force", 2) if tool_force else None
        self._desired = self.DeclareVectorInputPort("desired_piston", 8)
        self._supply = self.DeclareVectorInputPort("supply_pressure", 1)
        self._theta = self._required = None
        if config.controller.adaptation.enabled:
            self._theta = self.DeclareVectorInputPort("adapted_parameters", 4)
        if config.mode == "realistic":  # what the sampled controller holds, by its ports
            port = handles.controller.GetOutputPort("required")
            self._required = self.DeclareVectorInputPort("required", port.size())
            self._motion = self.DeclareVectorInputPort("held_motion", 4)
            self._clock = self.DeclareVectorInputPort("sample_time", 1)
        self.DeclareVectorOutputPort(
            "power_flows",
            self.layout.size,
            self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.time_ticket()},
        )

    def _count_step(self, context):
        self.step_times.append(context.get_time())
        return EventStatus.Succeeded()

    def connect(self, builder, handles):
        """Wire the recorder's inputs to the station's, the reference's and the controller's
        outputs of the same names (``plant_state`` is the station's ``joint_state``)."""
        station, controller = handles.station, handles.controller
        for i in range(self.num_input_ports()):
            port = self.get_input_port(i)
            name = port.get_name()
            if name == "tool_force":
                continue
            if name == "plant_state":
                source = station.GetOutputPort("joint_state")
            elif name == "desired_piston":
                source = handles.trajectory.GetOutputPort(name)
            elif station.HasOutputPort(name):
                source = station.GetOutputPort(name)
            else:
                source = controller.GetOutputPort(name)
            builder.Connect(source, port)

    def required_quantities(self, context, q, qd):
        """The controller's required quantities: ``(Required, rows, theta_hat)`` or ``None``.

        ``rows`` per cylinder: ``(xdot_r, f_cr, f_pr, refs)`` with the set-up's
        references; ``theta_hat``: O2's adapted parameters, or ``None`` without
        adaptation.
        """
        theta = None if self._theta is None else tuple(self._theta.Eval(context))
        if self._required is None:
            d = self._desired.Eval(context)
            req = vdc.required(self.model, q, qd, d[0:2], d[2:4], d[4:6], tip=theta)
            refs = self.law.references(req.f_pr, req.xdot_r, self._supply.Eval(context)[0])
            rows = [
                (req.xdot_r[k], req.chain.f_c[k], req.f_pr[k], tuple(refs[k])) for k in range(2)
            ]
            return req, rows, theta
        # What the sampled controller holds after its last sample.
        t_k = self._clock.Eval(context)[0]
        if t_k < 0:
            return None
        motion = self._motion.Eval(context)
        x, xdot = motion[:2], motion[2:]
        cyls = self.model.geometry.cylinders
        q_k = [cyls[k].joint_angle(x[k]) for k in range(2)]
        qd_k = [xdot[k] / cyls[k].piston(q_k[k])[1] for k in range(2)]
        d = self.path.piston(t_k)
        req = vdc.required(self.model, q_k, qd_k, *d[:3], friction_at_required=True, tip=theta)
        held = self._required.Eval(context)
        width = len(held) // 2
        rows = [
            (*held[k * width : k * width + 3], tuple(held[k * width + 3 : (k + 1) * width]))
            for k in range(2)
        ]
        return req, rows, theta

    def snapshot(self, context):
        """The ``Snapshot`` and the per-cylinder rows at this instant (``None`` before control)."""
        state = self._state.Eval(context)
        q, qd = (float(state[0]), float(state[1])), (float(state[2]), float(state[3]))
        found = self.required_quantities(context, q, qd)
        if found is None:
            return None
        req, rows, theta = found
        g = self.geometry
        self.plant.SetPositionsAndVelocities(self.plant_context, state)
        phis = g.body_angles(*q)
        V1, V2 = (
            _planar_twist_body(
                self.plant.EvalBodySpatialVelocityInWorld(self.plant_context, b), phi
            )
            for b, phi in zip(self.bodies, phis)
        )
        reactions = self._reaction.Eval(context)
        at = CYLINDER_SIGNALS.index("cylinder_force")
        f_c = tuple(float(port.Eval(context)[at]) for port in self._cylinders)
        axes = cylinder_axes(g, q)
        F_J = []
        for k, (f, n, r) in enumerate(
            ((f_c[0], axes["n2"], g.lift.rod_pin_child), (f_c[1], axes["n4"], g.tilt.rod_pin_child))
        ):
            F = _planar_wrench(reactions[self.joints[k]])
            if self.options.uncorrected_joint != JOINTS[k]:
                F = physical_joint_force(F, f, n, r)
            if self.options.wrong_side_joint == JOINTS[k]:
                F = tuple(-c for c in F)  # the force on the parent, mistaken for the child's
            F_J.append(F)
        xdot = tuple(cyl.piston(q[k])[1] * qd[k] for k, cyl in enumerate(g.cylinders))
        world = (0.0, 0.0) if self._tool is None else tuple(self._tool.Eval(context))
        F_G = (*rot(-phis[1], (-world[0], -world[1])), 0.0)  # O2 on the world, O2 frame
        ch = req.chain
        snap = Snapshot(
            q=q,
            qd=qd,
            V1=V1,
            V2=V2,
            F_J1=F_J[0],
            F_J3=F_J[1],
            f_c=f_c,
            xdot=xdot,
            **axes,
            V1r=ch.V_r[0],
            V2r=ch.V_r[1],
            qdot_r=tuple(req.qdot_r),
            xdot_r=tuple(r[0] for r in rows),
            f_cr=tuple(r[1] for r in rows),
            f_T1=tuple(ch.f_T[0][:2]),
            f_T3=tuple(ch.f_T[1][:2]),
            n2r=tuple(ch.n[0]),
            n4r_O1=tuple(ch.n_parent[1]),
            n4r=tuple(ch.n[1]),
            F_G=F_G,
        )
        return snap, rows, theta

    def joint_forces(self, context, s: Snapshot):
        """``{joint: (reaction, newton, scale)}``: each joint's pin force on its child, as the
        snapshot has it (the plant's reaction forces, corrected), and as the child body's
        Newton-Euler equations give it from the plant's accelerations and the other loads.

        ``scale`` is the size of the terms of the Newton-Euler sum. The tilt boom O2 carries
        the tilt cylinder's rod pin, the world's force at G and gravity; the lift boom O1
        the lift cylinder's rod pin, the tilt cylinder's barrel pin, the tilt joint's pin
        force (its reaction) and gravity.
        """
        g, plant, ctx = self.geometry, self.plant, self.plant_context
        A = plant.CalcSpatialAccelerationsFromVdot(ctx, self._accel.Eval(context))
        motion = []
        for body, phi in zip(self.bodies, g.body_angles(*s.q)):
            a = A[int(body.index())]
            w = plant.EvalBodySpatialVelocityInWorld(ctx, body).rotational()
            a_o = rot(-phi, (float(a.translational()[0]), float(a.translational()[2])))
            motion.append((a_o, -float(a.rotational()[1]), -float(w[1]), rot(-phi, self.gravity)))
        O1, O2 = self.truth.bodies[0], self.truth.bodies[1]
        loads2 = (
            _pin_force(s.f_c[1], s.n4, g.tilt.rod_pin_child),
            _pin_force(-1.0, s.F_G[:2], g.tool_point),
            _pin_force(O2.mass, motion[1][3], O2.com),
        )
        F_B3 = _rotated(g.tilt_angle + s.q[1], s.F_J3)  # on the tilt joint, at the tilt pivot
        p2 = g.tilt_pivot
        loads1 = (
            _pin_force(s.f_c[0], s.n2, g.lift.rod_pin_child),
            _pin_force(-s.f_c[1], s.n4_O1, g.tilt.barrel_pin_parent),
            (-F_B3[0], -F_B3[1], -F_B3[2] - cross(p2, F_B3[:2])),
            _pin_force(O1.mass, motion[0][3], O1.com),
        )
        out = {}
        for joint, body, (a_o, alpha, omega, _), loads, F in zip(
            JOINTS, (O1, O2), motion, (loads1, loads2), (s.F_J1, s.F_J3)
        ):
            newton = joint_force_from_motion(body, a_o, alpha, omega, loads)
            out[joint] = (F, newton, _wrench_size(newton, *loads))
        return out

    def _calc(self, context, out):
        found = self.snapshot(context)
        y = np.zeros(self.layout.size)
        if found is None:
            out.SetFromVector(y)
            return
        s, rows, theta = found
        L = self.layout.slices
        for vcp, sides in vcp_sides(s, self.geometry, self.options).items():
            body = sides[_BODY_SIDE.get(vcp, 0)]
            for part, value in zip(("V", "V_r", "F", "F_r"), body):
                y[L[f"{vcp}.{part}"]] = value
            y[L[f"{vcp}.p_driving"]] = vpf(*sides[0])
            y[L[f"{vcp}.p_driven"]] = vpf(*sides[1])
            y[L[f"{vcp}.p_scale"]] = max(_scale(*sides[0]), _scale(*sides[1]))
        for joint, (F, newton, size) in self.joint_forces(context, s).items():
            y[L[f"{joint}.F_reaction"]] = F
            y[L[f"{joint}.F_newton"]] = newton
            y[L[f"{joint}.F_scale"]] = size
        for name, body, V, V_r in (
            ("O1", self.truth.bodies[0], s.V1, s.V1r),
            ("O2", self.truth.bodies[1], s.V2, s.V2r),
        ):
            y[L[f"{name}.v"]], y[L[f"{name}.dissipation"]] = rigid_body_terms(
                body, V, V_r, self.K_A
            )
        if theta is not None:
            # Zhu's parameter-error term: 1/2 sum (theta_hat_i - theta_i)^2 / rho_i.
            rho = self.config.controller.adaptation.rho
            true = self.truth.bodies[1].theta
            y[L["O2.v"]] += 0.5 * sum((a - b) ** 2 / r for a, b, r in zip(theta, true, rho))
        h = self.config.hydraulics
        for k, ((name, cyl), gains) in enumerate(zip(self.config.cylinders(), self.gains)):
            xdot_r, f_cr, f_pr, refs = rows[k]
            c = CylinderState(
                p=tuple(self._pressures[k].Eval(context)),
                refs=refs,
                f_pr=f_pr,
                f_cr=f_cr,
                f_c=s.f_c[k],
                xdot=s.xdot[k],
                xdot_r=xdot_r,
            )
            v_fd, loss, coupling, e = cylinder_terms(self.setup, c, cyl, gains, h.bulk_modulus)
            y[L[f"{name}.v_fd"]] = v_fd
            y[L[f"{name}.loss"]] = loss
            y[L[f"{name}.coupling"]] = coupling
            y[L[f"{name}.force_errors"]] = e
            y[L[f"{name}.dv_fd_dp"]] = pressure_sensitivity(
                self.setup, c, cyl, gains, h.bulk_modulus
            )
            y[L[f"{name}.velocity_error"]] = xdot_r - s.xdot[k]
            y[L[f"{name}.pressures"]] = c.p
            y[L[f"{name}.dforce_dp"]] = (cyl.area_a, -cyl.area_b)  # eq. 6
            # Drake holds a joint rate's local error within accuracy max(1, |qd|) rad/s.
            J = self.geometry.cylinders[k].piston(s.q[k])[1]
            y[L[f"{name}.dforce_dqd"]] = (
                friction_slope(s.xdot[k], cyl.friction) * abs(J) * max(1.0, abs(s.qd[k]))
            )
            y[L[f"{name}.k_x"]] = gains.k_x
            chain = CYLINDER_CHAIN[name]
            y[L[f"{chain}.v"]] = v_fd / gains.k_x  # eq. 28
            y[L[f"{chain}.dissipation"]] = loss / gains.k_x  # eq. 29
        y[L["valid"]] = 1.0
        out.SetFromVector(y)


def recorder_extension(config: CraneConfig, options: RecorderOptions = NO_FAULTS, excite=False):
    """An ``extend`` hook for ``build_diagram`` that adds and logs the recorder.

    With ``excite`` the loop gets the configuration's ``verification``
    excitation (``excitation``): the pistons start ``piston_offset`` off their
    path, and a ``ToolForcePulse`` drives the plant's spatial-force input.
    """

    def extend(builder, handles):
        v = config.verification
        pulsed = excite and any(v.pulse_force)
        pulses = excitation.pulse_times(config, handles.path) if pulsed else []
        recorder = builder.AddSystem(
            PowerFlowRecorder(handles, config, options, tool_force=bool(pulses))
        )
        recorder.connect(builder, handles)
        if pulses:
            pulse = builder.AddSystem(
                excitation.ToolForcePulse(handles.plant, v.pulse_force, v.pulse_duration, pulses)
            )
            builder.Connect(
                pulse.GetOutputPort("spatial_forces"),
                handles.station.GetInputPort("applied_spatial_force"),
            )
            builder.Connect(pulse.GetOutputPort("tool_force"), recorder.GetInputPort("tool_force"))
        period = config.log_period()
        logger = LogVectorOutput(recorder.GetOutputPort("power_flows"), builder, period)
        logger.set_name("log_power_flows")
        handles.loggers["power_flows"] = logger
        if excite and any(v.piston_offset):
            cyls = handles.geometry.cylinders
            handles.q0 = tuple(
                cyls[k].joint_angle(cyls[k].piston(handles.q0[k])[0] + v.piston_offset[k])
                for k in range(2)
            )

    return extend
