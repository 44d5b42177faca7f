"""Virtual power flows at every virtual cutting point, recorded inside the diagram.

The decomposition is the paper's Fig. 4 (docs/design.md) over the crane's serial
chain (``Decomposition``): the world drives the base O0 through BCC1; each body
O_(k-1) drives link k's joint (open chain 2k - 1, B_(2k-1) -> T_(2k-1)) and its
cylinder (open chain 2k, B_(2k) -> T_(2k)); both drive the body O_k; the last
body's free end is G. For the 2-DOF crane: the lift joint and cylinder (chains 1
and 2) drive the lift boom O1, the tilt joint and cylinder (chains 3 and 4) the
tilt boom O2. At every VCP, ``F`` is the force that the driving subsystem exerts
on the driven one, and ``p = (V_r - V)^T (F_r - F)`` (eq. 1).

Vectors are planar, ``(x, z, about -y)``. The crane moves in its plane, so the
out-of-plane components of ``V`` and ``V_r`` are identically zero and add
nothing to any ``p``.

``p`` is computed twice at each VCP, each time with only one side's
quantities, in that side's own frame:

* rigid bodies (O0 .. On) use their body twist from the plant, shifted to
  the VCP, and their required twist from the controller;
* the joint chains use the joint rate and propagate the twist of the body at
  their other end through the joint (``V_T = U^T V_B + z qdot``, ``z = (0, 0, 1)``
  for a revolute joint, ``(axis, 0)`` for a prismatic one). A revolute joint carries
  no moment; a prismatic one carries the moment and the force across its axis, so its
  VPFs use the full planar wrench;
* the cylinders are two-force members: only the axial components carry a
  force, and the axial speed of one pin is that of the other plus ``xdot``
  (a prismatic joint's cylinder lies along it).

Actual forces come from the plant: the joint reaction forces
(``get_reaction_forces_output_port``) and the cylinder forces the plant was
given. The cylinders act through generalized forces, so the reported joint
wrench is a motor-driven joint's: a revolute one carries the cylinder's moment
and lacks its linear push, a prismatic one carries the cylinder's force along
its axis; ``physical_joint_force`` removes the cylinder's rod-pin force,
shifted to the child's origin. Required forces come from the controller's force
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
import functools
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


@dc.dataclass(frozen=True)
class Decomposition:
    """Paper Fig. 4 over a serial chain of ``n`` links, named by its cylinders (base to tip).

    Link ``k = 1..n`` is the body ``O_k``, moved by the joint ``<c_k>_joint`` and driven by
    the cylinder ``c_k``, both between ``O_(k-1)`` (``O_0``: the fixed base, driven by the
    world through ``BCC1``) and ``O_k``: the joint is the open chain ``2k - 1``
    (``B_(2k-1) -> T_(2k-1)``), the cylinder the open chain ``2k`` (``B_(2k) -> T_(2k)``).
    The last body's free end is ``G``. Every name and label is built from the cylinders'.
    """

    cylinders: tuple

    @property
    def n(self) -> int:
        return len(self.cylinders)

    @property
    def joints(self) -> tuple:
        return tuple(f"{c}_joint" for c in self.cylinders)

    @functools.cached_property
    def vcps(self) -> tuple:
        """``BCC1``, then ``B_i, T_i`` for ``i = 1..2n``, then ``G``."""
        chains = (f"{end}{i}" for i in range(1, 2 * self.n + 1) for end in "BT")
        return ("BCC1", *chains, "G")

    @functools.cached_property
    def subsystems(self) -> dict:
        """Subsystem -> (driven VCPs, driving VCPs), base to tip (eq. 31)."""
        out = {"O0": (("BCC1",), ("B1", "B2"))}
        for k in range(1, self.n + 1):
            j, c = 2 * k - 1, 2 * k
            out[f"chain{j}"] = ((f"B{j}",), (f"T{j}",))
            out[f"chain{c}"] = ((f"B{c}",), (f"T{c}",))
            driving = ("G",) if k == self.n else (f"B{c + 1}", f"B{c + 2}")
            out[f"O{k}"] = ((f"T{j}", f"T{c}"), driving)
        return out

    @functools.cached_property
    def storing(self) -> tuple:
        """The subsystems with a non-zero accompanying function: the moving bodies, then the
        cylinders; the base is fixed and the joints are massless."""
        bodies = tuple(f"O{k}" for k in range(1, self.n + 1))
        return bodies + tuple(self.cylinder_chain.values())

    @functools.cached_property
    def cylinder_chain(self) -> dict:
        """Each cylinder's open chain: ``chain<2k>``."""
        return {c: f"chain{2 * k}" for k, c in enumerate(self.cylinders, start=1)}

    @functools.cached_property
    def flippable(self) -> tuple:
        """The VCPs where ``RecorderOptions.flip_transform`` can break a transform: where
        link ``k``'s parent moves, the joint's angles (``B_(2k-1)``, ``T_(2k-1)``) and the
        cylinder's barrel-pin lever on the parent (``B_(2k)``, ``T_(2k)``); on the fixed
        base these carry no velocity error, and ``T_2`` flips the rod-pin lever on the
        child instead."""
        out = []
        for k in range(1, self.n + 1):
            j, c = 2 * k - 1, 2 * k
            out += [f"T{c}"] if k == 1 else [f"B{j}", f"T{j}", f"B{c}", f"T{c}"]
        return tuple(out)

    def body(self, k) -> str:
        """``O_k``'s name: the base, or the boom its cylinder moves."""
        return "base" if k == 0 else f"{self.cylinders[k - 1]} boom"

    @functools.cached_property
    def parts(self) -> dict:
        """What each subsystem is, naming its cylinder: ``lift joint``, ``tilt boom``."""
        out = {}
        for name in self.subsystems:
            if name.startswith("O"):
                out[name] = self.body(int(name[1:]))
            else:
                i = int(name.removeprefix("chain"))
                out[name] = f"{self.cylinders[(i - 1) // 2]} {'joint' if i % 2 else 'cylinder'}"
        return out

    @functools.cached_property
    def labels(self) -> dict:
        """Each subsystem's label for a plot: ``lift joint (chain 1)``, ``lift boom O1``."""
        return {
            name: f"{part} O{name[1:]}"
            if name.startswith("O")
            else f"{part} ({name[:5]} {name[5:]})"
            for name, part in self.parts.items()
        }

    @functools.cached_property
    def vcp_labels(self) -> dict:
        """Each VCP from its driving to its driven subsystem: ``lift cylinder -> lift boom``."""
        out = {"BCC1": "world -> base", "G": f"{self.body(self.n)}'s free end"}
        for k in range(1, self.n + 1):
            for i in (2 * k - 1, 2 * k):
                out[f"B{i}"] = f"{self.body(k - 1)} -> {self.parts[f'chain{i}']}"
                out[f"T{i}"] = f"{self.parts[f'chain{i}']} -> {self.body(k)}"
        return out

    def label(self, where: str) -> str | None:
        """What a VCP or a subsystem is (``None`` for anything else)."""
        return self.vcp_labels.get(where, self.parts.get(where))

    @staticmethod
    def body_side(vcp) -> int:
        """The side whose frame is the rigid body at ``vcp`` (its vectors are the ones
        logged): the driving one at a ``B`` and at ``G``, the driven one at a ``T`` and at
        ``BCC1``."""
        return 1 if vcp[0] == "T" or vcp == "BCC1" else 0


# The paper's 2-DOF crane (cylinders 1 and 2), for logs recorded without their names.
TWO_LINK = Decomposition(CYLINDERS)


@dc.dataclass(frozen=True)
class RecorderOptions:
    """Deliberate recorder faults, for tests that must see a check fail.

    ``K_A``: the dissipation gain the recorder assumes (``None``: the
    controller's). ``flip_transform``: a VCP where one side's transform is
    applied with the wrong sign of its angle or lever arm
    (``Decomposition.flippable``). ``wrong_side_joint``:
    a joint whose reaction is taken as the force on its parent instead of its
    child. ``uncorrected_joint``: a joint whose reaction is used as the plant
    reports it, with the cylinder's moment or axial force and without its pin force
    (``physical_joint_force`` skipped). ``supply_volume_scale``: the supply line's
    volume the supply check assumes, over the configured one.
    """

    K_A: float | None = None
    flip_transform: str = ""
    wrong_side_joint: str = ""
    uncorrected_joint: str = ""
    supply_volume_scale: float = 1.0

    def validate(self, flows: Decomposition = TWO_LINK):
        """A ``ConfigError`` for an option that names no VCP or joint of ``flows``."""
        if self.flip_transform not in ("", *flows.flippable):
            raise ConfigError(
                f"flip_transform = {self.flip_transform!r}: must be '' or one of {flows.flippable}"
            )
        for field in ("wrong_side_joint", "uncorrected_joint"):
            if getattr(self, field) not in ("", *flows.joints):
                raise ConfigError(
                    f"{field} = {getattr(self, field)!r}: must be '' or one of {flows.joints}"
                )
        if self.K_A is not None and not (math.isfinite(self.K_A) and self.K_A > 0):
            raise ConfigError(f"K_A = {self.K_A!r}: must be a finite number > 0")
        scale = self.supply_volume_scale
        if not (math.isfinite(scale) and scale > 0):
            raise ConfigError(f"supply_volume_scale = {scale!r}: must be a finite number > 0")


NO_FAULTS = RecorderOptions()


class Layout:
    """Named slices of the recorder's output vector, for the chain ``flows``."""

    def __init__(self, flows: Decomposition = TWO_LINK):
        self.slices = {}
        self.size = 0
        for vcp in flows.vcps:
            for part in ("V", "V_r", "F", "F_r"):
                self._add(f"{vcp}.{part}", 3)
            for part in ("p_driving", "p_driven", "p_scale"):
                self._add(f"{vcp}.{part}", 1)
        for name in flows.storing:
            self._add(f"{name}.v", 1)
            self._add(f"{name}.dissipation", 1)
        for joint in flows.joints:
            self._add(f"{joint}.F_reaction", 3)  # from the plant's reaction forces
            self._add(f"{joint}.F_newton", 3)  # from the child body's Newton-Euler equations
            self._add(f"{joint}.F_scale", 1)
        for cyl in flows.cylinders:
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
    the run into the segments the checks scale by; ``flows``: the chain's
    ``Decomposition`` (the recorder's; by default the 2-DOF crane's).
    """

    def __init__(self, times, data, step_times=None, excitations=(), flows=TWO_LINK):
        self.times = np.asarray(times)
        self.data = np.asarray(data)
        self.flows = flows
        self.layout = Layout(flows)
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
        if subsystem in self.flows.storing:
            return self[f"{subsystem}.v"]
        return np.zeros_like(self.times)

    def dissipation(self, subsystem):
        if subsystem in self.flows.storing:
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


def _add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def vpf(V, V_r, F, F_r):
    """Eq. 1: ``p = (V_r - V)^T (F_r - F)``."""
    return sum((vr - v) * (fr - f) for v, vr, f, fr in zip(V, V_r, F, F_r))


def _scale(V, V_r, F, F_r):
    """``sum |V_i| + |V_ri|)(|F_i| + |F_ri|)``: the size of the terms summed in ``p``."""
    return sum((abs(a) + abs(b)) * (abs(c) + abs(d)) for a, b, c, d in zip(V, V_r, F, F_r))


def physical_joint_force(F_reported, f_c, n, r_pin):
    """The wrench a joint really carries, on its child, at the child's origin.

    With the cylinder applied as a generalized force ``J_x f_c`` the plant reports the
    joint wrench of a motor-driven joint: a revolute joint's carries the cylinder's moment
    and lacks its linear push; a prismatic joint's carries the cylinder's force along the
    axis (its pins lie on the axis: ``n`` is the axis to the crane file's digits). Both:
    subtract the cylinder's rod-pin force ``f_c n`` at ``r_pin`` (child frame), shifted to
    the child's origin.
    """
    return _sub(F_reported, _pin_force(f_c, n, r_pin))


@dc.dataclass
class Snapshot:
    """Everything both sides of every VCP need at one instant, one entry per link (base to
    tip), each in its body's own frame at its origin (its joint).

    Actual (plant): ``q, qd``; body twists ``V``; joint wrenches ``F_J`` (each on its
    child, ``physical_joint_force``); cylinder forces ``f_c``; piston speeds ``xdot``;
    cylinder axes (barrel to rod) ``n`` (child frame) and ``n_parent`` (parent frame; the
    world for the first). Required (controller): ``V_r, qdot_r, xdot_r, f_cr``, the joint
    wrenches ``f_T`` and the axes ``n_r``, ``n_r_parent``. The world's force on the tool
    point (an excitation pulse) is ``-F_G``: ``F_G`` is the force the last body exerts on
    the world at G (that body's frame).
    """

    q: tuple
    qd: tuple
    V: tuple
    F_J: tuple
    f_c: tuple
    xdot: tuple
    n: tuple
    n_parent: tuple
    V_r: tuple
    qdot_r: tuple
    xdot_r: tuple
    f_cr: tuple
    f_T: tuple
    n_r: tuple
    n_r_parent: tuple
    F_G: tuple = (0.0, 0.0, 0.0)


def cylinder_axes(geometry, q):
    """``(n, n_parent)``: each cylinder's unit axis (barrel to rod) at ``q`` in its child's
    frame and in its parent's (the world for the first cylinder)."""
    pins = geometry.pins_world(*q)
    phis = geometry.body_angles(*q)
    n, n_parent = [], []
    for k, name in enumerate(geometry.names):
        n_W = _unit(_sub(pins[f"{name}_rod"], pins[f"{name}_barrel"]))
        n.append(rot(-phis[k], n_W))
        n_parent.append(n_W if k == 0 else rot(-phis[k - 1], n_W))
    return tuple(n), tuple(n_parent)


def _relative_turn(joint, q):
    """The child's angle in the parent frame (``theta``) and in the joint frame (``rho``)."""
    if joint.prismatic:  # the child slides: its frame keeps the joint's angle
        return joint.angle, 0.0
    return joint.angle + q, q


def vcp_sides(s: Snapshot, geometry, options: RecorderOptions = NO_FAULTS):
    """``{vcp: (driving side, driven side)}``, each side ``(V, V_r, F, F_r)`` in its own frame.

    Per link ``k`` with parent ``P`` (the fixed base for the first) and child ``C``, whose
    origin ``o`` is the joint's (for a prismatic joint: where the child's origin is now):

    * ``B_(2k-1)``: ``P`` at ``o`` drives the joint; the joint's side (in its frame on
      the parent) propagates ``C``'s twist back through the joint: ``V_B = U (V_T - z
      qdot)``, ``z = (0, 0, 1)`` revolute, ``(axis, 0)`` prismatic;
    * ``T_(2k-1)``: the joint, ``V_T = U^T V_B + z qdot`` from ``P``'s twist, drives ``C``.
      A revolute joint carries no moment; a prismatic one the full planar wrench;
    * ``B_(2k)``, ``T_(2k)``: the cylinder, a two-force member: its sides are axial,
      ``(x_axial, 0, 0)``, and the axial speed of one pin is that of the other plus
      ``xdot``;

    and ``BCC1`` (the world drives the fixed base: no power) and ``G`` (the last body's free
    end, seen by the world in its own frame).
    """
    zero = (0.0, 0.0, 0.0)

    def sign(vcp):
        return -1.0 if options.flip_transform == vcp else 1.0

    def axial(v, v_r, f, f_r):
        return ((v, 0.0, 0.0), (v_r, 0.0, 0.0), (f, 0.0, 0.0), (f_r, 0.0, 0.0))

    def along(V, n):
        return V[0] * n[0] + V[1] * n[1]

    def pin_force(f, n):
        return (f * n[0], f * n[1], 0.0)

    def at(V, r):
        """A twist moved to the point ``r`` of its body; the fixed base's (``None``) is 0."""
        return zero if V is None else _shift(V, r)

    def cylinder_side(k, V, V_r, r, n, n_r, stroke):
        """Cylinder ``k``'s axial side at an end whose pin moves with ``V`` at ``r``: that
        pin's speed along the axis, plus ``stroke`` (+1 rod, -1 barrel) times ``xdot``."""
        return axial(
            along(at(V, r), n) + stroke * s.xdot[k],
            along(at(V_r, r), n_r) + stroke * s.xdot_r[k],
            s.f_c[k],
            s.f_cr[k],
        )

    def through(joint, X, rate, rho):
        """A spatial vector of the child, ``X - z rate``, in the joint frame."""
        if joint.prismatic:
            a = joint.axis
            return (X[0] - a[0] * rate, X[1] - a[1] * rate, X[2])
        return _rotated(rho, (X[0], X[1], X[2] - rate))

    def onto(joint, X, rate):
        """A spatial vector of the parent in the joint frame, ``X``, plus ``z rate``."""
        if joint.prismatic:
            a = joint.axis
            return (X[0] + a[0] * rate, X[1] + a[1] * rate, X[2])
        return (X[0], X[1], X[2] + rate)

    def in_joint(joint, rho, F):
        """A wrench on the child, in the joint frame (a prismatic child keeps its angle)."""
        return F if joint.prismatic else _rotated(rho, F)

    sides = {"BCC1": None}
    V_P = V_Pr = None  # the parent's twists: the fixed base's first
    phi = 0.0
    for k, joint in enumerate(geometry.joints):
        j, c = f"{2 * k + 1}", f"{2 * k + 2}"
        q, qd, qd_r = s.q[k], s.qd[k], s.qdot_r[k]
        theta, rho = _relative_turn(joint, q)
        o = joint.child_origin(q)
        V, V_r = s.V[k], s.V_r[k]
        F = s.F_J[k]
        F_r = s.f_T[k] if joint.prismatic else (s.f_T[k][0], s.f_T[k][1], 0.0)
        if k == 0:
            # O0 is fixed (V = V_r = 0) and carries what B1 and B2 need: its VPFs vanish.
            lever = _sub(joint.cylinder.barrel_pin_parent, o)
            F_BCC = _add(_rotated(theta, F), _pin_force(s.f_c[0], s.n_parent[0], lever))
            F_BCCr = _add(_rotated(theta, F_r), _pin_force(s.f_cr[0], s.n_r_parent[0], lever))
            sides["BCC1"] = ((zero, zero, F_BCC, F_BCCr), (zero, zero, F_BCC, F_BCCr))
        # B_(2k-1): the parent at o -> the joint (its frame on the parent), whose twist is
        # propagated back from the child: V_B = U (V_T - z qdot).
        a = sign(f"B{j}") * theta
        sides[f"B{j}"] = (
            (at(V_P, o), at(V_Pr, o), _rotated(a, F), _rotated(a, F_r)),
            (
                through(joint, V, qd, rho),
                through(joint, V_r, qd_r, rho),
                in_joint(joint, rho, F),
                in_joint(joint, rho, F_r),
            ),
        )
        # T_(2k-1): the joint (V_T = U^T V_B + z qdot, from the parent) -> the child.
        if V_P is None:
            V_B, V_Br = zero, zero
        else:
            a = -sign(f"T{j}") * joint.angle
            V_B, V_Br = _rotated(a, _shift(V_P, o)), _rotated(a, _shift(V_Pr, o))
        sides[f"T{j}"] = (
            (
                onto(joint, V_B, qd),
                onto(joint, V_Br, qd_r),
                in_joint(joint, rho, F),
                in_joint(joint, rho, F_r),
            ),
            (V, V_r, F, F_r),
        )
        # B_(2k): the parent at the barrel pin -> the cylinder (barrel speed = rod speed -
        # xdot along the axis).
        f, f_r = s.f_c[k], s.f_cr[k]
        n, n_r, n_P, n_Pr = s.n[k], s.n_r[k], s.n_parent[k], s.n_r_parent[k]
        b = tuple(sign(f"B{c}") * x for x in joint.cylinder.barrel_pin_parent)
        sides[f"B{c}"] = (
            (at(V_P, b), at(V_Pr, b), pin_force(f, n_P), pin_force(f_r, n_Pr)),
            cylinder_side(k, V, V_r, joint.cylinder.rod_pin_child, n, n_r, -1.0),
        )
        # T_(2k): the cylinder (rod speed = barrel speed + xdot) -> the child at the rod pin.
        b, r = joint.cylinder.barrel_pin_parent, joint.cylinder.rod_pin_child
        if V_P is None:
            r = tuple(sign(f"T{c}") * x for x in r)
        else:
            b = tuple(sign(f"T{c}") * x for x in b)
        sides[f"T{c}"] = (
            cylinder_side(k, V_P, V_Pr, b, n_P, n_Pr, 1.0),
            (_shift(V, r), _shift(V_r, r), pin_force(f, n), pin_force(f_r, n_r)),
        )
        V_P, V_Pr = V, V_r
        phi = phi + theta
    # G: the free end, where the world pushes only during an excitation pulse (F_r = 0:
    # the controller expects none); the world sees it in its own frame.
    V_G, V_Gr = _shift(V_P, geometry.tool_point), _shift(V_Pr, geometry.tool_point)
    sides["G"] = (
        (V_G, V_Gr, s.F_G, zero),
        (_rotated(phi, V_G), _rotated(phi, V_Gr), _rotated(phi, s.F_G), zero),
    )
    return sides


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


def chain_joint_forces(geometry, bodies, s: Snapshot, motion, names):
    """``{joint: (F_J, newton, scale)}``: each joint's wrench on its child as ``s`` has it,
    and as ``joint_force_from_motion`` gives it from the child's ``motion`` (per body:
    ``(a_o, alpha, omega, gravity)`` in its frame) and every other load on it: its
    cylinder's rod pin; the next link's barrel pin and joint wrench (shifted from the next
    origin), or for the last body the world's force at G; its weight. ``scale``: the size
    of the terms of that sum."""
    joints, out = geometry.joints, {}
    for k, (joint, body, (a_o, alpha, omega, gravity)) in enumerate(zip(joints, bodies, motion)):
        loads = [_pin_force(s.f_c[k], s.n[k], joint.cylinder.rod_pin_child)]
        if k + 1 < len(joints):
            child = joints[k + 1]
            theta, _ = _relative_turn(child, s.q[k + 1])
            F_B = _rotated(theta, s.F_J[k + 1])  # on the next joint, at its child's origin
            o = child.child_origin(s.q[k + 1])
            loads.append(
                _pin_force(-s.f_c[k + 1], s.n_parent[k + 1], child.cylinder.barrel_pin_parent)
            )
            loads.append((-F_B[0], -F_B[1], -F_B[2] - cross(o, F_B[:2])))
        else:
            loads.append(_pin_force(-1.0, s.F_G[:2], geometry.tool_point))
        loads.append(_pin_force(body.mass, gravity, body.com))
        newton = joint_force_from_motion(body, a_o, alpha, omega, loads)
        out[names[k]] = (s.F_J[k], newton, _wrench_size(newton, *loads))
    return out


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
    """Computes every VPF, accompanying function and dissipation term of the crane's chain.

    Inputs: ``plant_state``, ``reaction_forces`` and ``generalized_acceleration``
    (the plant's), ``<c>_cylinder`` for each cylinder ``c`` (its pair's
    ``CYLINDER_SIGNALS``: the force the plant got), ``<c>_pressures``,
    ``desired_piston``, ``supply_pressure`` (what the controller measures), in
    realistic mode what the sampled controller holds (``required``, ``held_motion``,
    ``sample_time``), and with ``tool_force`` the world's force
    on the tool point (``excitation.ToolForcePulse``). Output:
    ``power_flows``, laid out by ``Layout`` over ``flows`` (the chain's
    ``Decomposition``); a logger samples it. ``step_times`` collects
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
        station = handles.station
        self.geometry = station.geometry
        self.flows = Decomposition(self.geometry.names)
        options.validate(self.flows)
        self.set_name("power_flow_recorder")
        self.config, self.options = config, options
        self.plant = station.plant
        self.plant_context = station.plant.CreateDefaultContext()
        self.bodies = [station.plant.GetBodyByName(j.child) for j in self.geometry.joints]
        self.gravity = planar(station.plant.gravity_field().gravity_vector())
        self.joints = [int(station.plant.GetJointByName(n).index()) for n in self.flows.joints]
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
        self.layout = Layout(self.flows)
        self.step_times = []
        self.DeclarePerStepPublishEvent(self._count_step)
        n = self.flows.n
        self._state = self.DeclareVectorInputPort("plant_state", 2 * n)
        self._reaction = self.DeclareAbstractInputPort(
            "reaction_forces", AbstractValue.Make([SpatialForce()])
        )
        self._cylinders = [
            self.DeclareVectorInputPort(f"{c}_cylinder", len(CYLINDER_SIGNALS))
            for c in self.flows.cylinders
        ]
        self._pressures = [
            self.DeclareVectorInputPort(f"{c}_pressures", 2) for c in self.flows.cylinders
        ]
        self._accel = self.DeclareVectorInputPort("generalized_acceleration", n)
        self._tool = self.DeclareVectorInputPort("tool_force", 2) if tool_force else None
        self._desired = self.DeclareVectorInputPort("desired_piston", 4 * n)
        self._supply = self.DeclareVectorInputPort("supply_pressure", 1)
        self._theta = self._required = None
        # the adapting links as configured: ``(field, link index, rho, theta_min, theta_max)``
        a = config.controller.adaptation
        links = tuple(j.child for j in self.geometry.joints)
        self.adapting = a.entries(links) if a.enabled else ()
        if self.adapting:
            size = 4 * len(self.adapting)
            self._theta = self.DeclareVectorInputPort("adapted_parameters", size)
        if config.mode == "realistic":  # what the sampled controller holds, by its ports
            port = handles.controller.GetOutputPort("required")
            self._required = self.DeclareVectorInputPort("required", port.size())
            self._motion = self.DeclareVectorInputPort("held_motion", 2 * n)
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
        references; ``theta_hat``: ``{link index: its adapted parameters}`` (empty without
        adaptation).
        """
        n = self.flows.n
        theta = {}
        if self._theta is not None:
            values = self._theta.Eval(context)
            theta = {e[1]: tuple(values[4 * j : 4 * j + 4]) for j, e in enumerate(self.adapting)}
        if self._required is None:
            d = self._desired.Eval(context)
            req = vdc.required(
                self.model, q, qd, d[0:n], d[n : 2 * n], d[2 * n : 3 * n], adapted=theta
            )
            refs = self.law.references(req.f_pr, req.xdot_r, self._supply.Eval(context)[0])
            rows = [
                (req.xdot_r[k], req.chain.f_c[k], req.f_pr[k], tuple(refs[k])) for k in range(n)
            ]
            return req, rows, theta
        # What the sampled controller holds after its last sample.
        t_k = self._clock.Eval(context)[0]
        if t_k < 0:
            return None
        motion = self._motion.Eval(context)
        x, xdot = motion[:n], motion[n:]
        cyls = self.model.geometry.cylinders
        q_k = [cyls[k].joint_angle(x[k]) for k in range(n)]
        qd_k = [xdot[k] / cyls[k].piston(q_k[k])[1] for k in range(n)]
        d = self.path.piston(t_k)
        req = vdc.required(self.model, q_k, qd_k, *d[:3], friction_at_required=True, adapted=theta)
        held = self._required.Eval(context)
        width = len(held) // n
        rows = [
            (*held[k * width : k * width + 3], tuple(held[k * width + 3 : (k + 1) * width]))
            for k in range(n)
        ]
        return req, rows, theta

    def snapshot(self, context):
        """The ``Snapshot`` and the per-cylinder rows at this instant (``None`` before control)."""
        n = self.flows.n
        state = self._state.Eval(context)
        q = tuple(float(state[k]) for k in range(n))
        qd = tuple(float(state[n + k]) for k in range(n))
        found = self.required_quantities(context, q, qd)
        if found is None:
            return None
        req, rows, theta = found
        g = self.geometry
        self.plant.SetPositionsAndVelocities(self.plant_context, state)
        phis = g.body_angles(*q)
        V = tuple(
            _planar_twist_body(
                self.plant.EvalBodySpatialVelocityInWorld(self.plant_context, b), phi
            )
            for b, phi in zip(self.bodies, phis)
        )
        reactions = self._reaction.Eval(context)
        at = CYLINDER_SIGNALS.index("cylinder_force")
        f_c = tuple(float(port.Eval(context)[at]) for port in self._cylinders)
        axes, axes_parent = cylinder_axes(g, q)
        F_J = []
        for k, (joint, name) in enumerate(zip(g.joints, self.flows.joints)):
            F = _planar_wrench(reactions[self.joints[k]])
            if self.options.uncorrected_joint != name:
                F = physical_joint_force(F, f_c[k], axes[k], joint.cylinder.rod_pin_child)
            if self.options.wrong_side_joint == name:
                F = tuple(-c for c in F)  # the force on the parent, mistaken for the child's
            F_J.append(F)
        xdot = tuple(cyl.piston(q[k])[1] * qd[k] for k, cyl in enumerate(g.cylinders))
        world = (0.0, 0.0) if self._tool is None else tuple(self._tool.Eval(context))
        F_G = (*rot(-phis[-1], (-world[0], -world[1])), 0.0)  # the tip on the world, its frame
        ch = req.chain
        snap = Snapshot(
            q=q,
            qd=qd,
            V=V,
            F_J=tuple(F_J),
            f_c=f_c,
            xdot=xdot,
            n=axes,
            n_parent=axes_parent,
            V_r=tuple(ch.V_r),
            qdot_r=tuple(req.qdot_r),
            xdot_r=tuple(r[0] for r in rows),
            f_cr=tuple(r[1] for r in rows),
            f_T=tuple(tuple(f) for f in ch.f_T),
            n_r=tuple(tuple(a) for a in ch.n),
            n_r_parent=tuple(tuple(a) for a in ch.n_parent),
            F_G=F_G,
        )
        return snap, rows, theta

    def joint_forces(self, context, s: Snapshot):
        """``{joint: (reaction, newton, scale)}``: each joint's wrench on its child, as the
        snapshot has it (the plant's reaction forces, corrected), and as the child body's
        Newton-Euler equations give it from the plant's accelerations and the other loads.

        ``scale`` is the size of the terms of the Newton-Euler sum. Each body carries its
        cylinder's rod pin and gravity; the last one the world's force at G, every other
        one its child's cylinder's barrel pin and its child's joint wrench (that joint's
        reaction, at the child's origin).
        """
        g, plant, ctx = self.geometry, self.plant, self.plant_context
        A = plant.CalcSpatialAccelerationsFromVdot(ctx, self._accel.Eval(context))
        motion = []
        for body, phi in zip(self.bodies, g.body_angles(*s.q)):
            a = A[int(body.index())]
            w = plant.EvalBodySpatialVelocityInWorld(ctx, body).rotational()
            a_o = rot(-phi, (float(a.translational()[0]), float(a.translational()[2])))
            motion.append((a_o, -float(a.rotational()[1]), -float(w[1]), rot(-phi, self.gravity)))
        return chain_joint_forces(g, self.truth.bodies, s, motion, self.flows.joints)

    def _calc(self, context, out):
        found = self.snapshot(context)
        y = np.zeros(self.layout.size)
        if found is None:
            out.SetFromVector(y)
            return
        s, rows, theta = found
        L, flows = self.layout.slices, self.flows
        for vcp, sides in vcp_sides(s, self.geometry, self.options).items():
            body = sides[flows.body_side(vcp)]
            for part, value in zip(("V", "V_r", "F", "F_r"), body):
                y[L[f"{vcp}.{part}"]] = value
            y[L[f"{vcp}.p_driving"]] = vpf(*sides[0])
            y[L[f"{vcp}.p_driven"]] = vpf(*sides[1])
            y[L[f"{vcp}.p_scale"]] = max(_scale(*sides[0]), _scale(*sides[1]))
        for joint, (F, newton, size) in self.joint_forces(context, s).items():
            y[L[f"{joint}.F_reaction"]] = F
            y[L[f"{joint}.F_newton"]] = newton
            y[L[f"{joint}.F_scale"]] = size
        for k, (body, V, V_r) in enumerate(zip(self.truth.bodies, s.V, s.V_r), start=1):
            y[L[f"O{k}.v"]], y[L[f"O{k}.dissipation"]] = rigid_body_terms(body, V, V_r, self.K_A)
        for _, k, rho, _, _ in self.adapting:
            # Zhu's parameter-error term of each adapting link, with its configured gains:
            # 1/2 sum (theta_hat_i - theta_i)^2 / rho_i.
            true = self.truth.bodies[k].theta
            y[L[f"O{k + 1}.v"]] += 0.5 * sum(
                (a - b) ** 2 / r for a, b, r in zip(theta[k], true, rho)
            )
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
            chain = flows.cylinder_chain[name]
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
            offsets = excitation.piston_offsets(v, len(cyls))
            handles.q0 = tuple(
                cyl.joint_angle(cyl.piston(q)[0] + x)
                for cyl, q, x in zip(cyls, handles.q0, offsets)
            )

    return extend
