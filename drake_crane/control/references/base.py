"""What a reference path is: a motion of the crane, given by its tool point in the x-z plane
or by its joints, and its piston image.

A tool-point path (``ToolPath``) gives ``tool(t)``: the tool point and its
first three time derivatives (the ideal controller needs the third to
differentiate the required acceleration), mapped to the joints through the
closed-form inverse kinematics of the two-link crane (``reduced_arm``: on a
crane with a telescope the run-out is held) and on to the pistons. A
joint-space path (``JointPath``) gives ``joints(t)``; its pistons follow by
the chain rule and its tool point by the forward kinematics (``chain``).

What the loop reads: ``desired_piston``, derivative-major over the ``n``
cylinders base to tip, ``[x_d (n), xdot_d (n), xddot_d (n), xdddot_d (n)]``,
and ``desired_tool`` ``[x, z, xdot, zdot]``. ``PathSource`` serves them at any
time (the ideal controller reads them at every integrator stage);
``SampledPathSource`` holds them between the sampled controller's samples, in
C++.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.math import BsplineBasis
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, TrajectorySource
from pydrake.trajectories import BsplineTrajectory

from drake_crane.config import ConfigError, Settings, cited, non_negative, require
from drake_crane.control.references.chain import piston_of_joint, pistons_of_joints, tool_rates
from drake_crane.model import jit
from drake_crane.model.geometry import (
    CraneGeometry,
    rot,
    tool_joint_angles,
    tool_rates_to_joint,
    vector_sum,
    wrap_angle,
)


@dc.dataclass
class PathSettings(Settings):
    """What every path's settings hold, and what a path says about itself before it is built:
    its own time (the run's length, ``duration``), a label, and the files it reads."""

    stroke_margin: float = non_negative(
        0.02,
        "[D] every path point stays 20 mm inside the usable stroke",
    )

    def duration(self) -> float:
        """The path's own time [s], from its settings: the built path ends then."""
        raise NotImplementedError

    def label(self) -> str:
        """The path in a title or a progress bar."""
        return f"{self.name} path"

    def stem(self) -> str:
        """The path in a file name."""
        return self.name

    def files(self) -> list:
        """The files the path reads (a sweep keys its cases by their content)."""
        return []


@dc.dataclass
class CartesianSettings(PathSettings):
    """A tool-point path's settings: also the run-out at which a crane with a telescope (a
    prismatic tip joint) holds it (``reduced_arm``); unused on the two-link crane."""

    # checked against the telescope's usable stroke where there is one (``reduced_arm``)
    extension_run_out: float = cited(
        0.5, "[R] m, the telescope's run-out held (3-DOF crane only): the source's initial xt2"
    )


def reduced_arm(geometry: CraneGeometry, run_out: float, margin: float):
    """The two-link crane that a tool-point path drives, and the held joints' positions.

    The two-revolute crane is its own arm, nothing held. On lift, tilt and a telescope
    along the tilt boom (a prismatic tip joint) the planar tool point (two coordinates)
    leaves one joint free. The redundancy is resolved at the position level: the telescope
    is held at ``run_out`` (``trajectory.extension_run_out``) and lift and tilt are the
    closed-form inverse kinematics of the two-link crane whose tilt boom reaches to the tool
    point at that run-out. This is the augmented task of configuration control (Seraji,
    IEEE Trans. Robot. Autom. 5(4), 1989; the augmented Jacobian of Sciavicco & Siciliano,
    IEEE J. Robot. Autom. 4(4), 1988): the run-out is a third task coordinate, the augmented
    Jacobian is square, and the joints are a closed-form function of the tool point. It is
    the limit of resolved-rate control with the weighted pseudo-inverse (Whitney, IEEE Trans.
    Man-Mach. Syst. 10(2), 1969) and a null-space term that pulls the run-out to a preferred
    value (Nakamura, *Advanced Robotics: Redundancy and Optimization*, 1991), for a crane
    starting at that run-out, as the telescope's weight grows; chosen over that rule because
    the rule's rates must be integrated (they drift off the tool point, and their derivatives
    are the integrator's), while here the joints and their first three derivatives are exact
    derivatives of each other (``tool_rates_to_joint`` differentiates the closed form) and as
    continuous as the tool point's. A chain of any other kind has no tool-point paths.
    """
    if geometry.two_link:
        return geometry, ()
    kinds = [j.kind for j in geometry.joints]
    if kinds != ["revolute", "revolute", "prismatic"]:
        raise ConfigError(
            "trajectory: a tool-point path drives two revolute joints (and a prismatic tip "
            f"joint held at its run-out); this crane has {', '.join(kinds)} joints: give its "
            "path in joint space (joint_sines, joint_waypoints)"
        )
    tip = geometry.joints[2]
    lo, hi = tip.cylinder.usable_range(margin)
    require(
        lo <= run_out <= hi,
        "trajectory.extension_run_out",
        run_out,
        f"in the {tip.name} cylinder's usable stroke [{lo:g}, {hi:g}] m "
        "(trajectory.stroke_margin inside its ends)",
    )
    # The tool point in the tilt boom's frame: the telescope's origin at run_out, its body
    # turned by the joint frame's angle (``CraneGeometry.body_angles``).
    reach = vector_sum(tip.child_origin(run_out), rot(tip.angle, geometry.tool_point))
    return dc.replace(geometry, joints=geometry.joints[:2], tool_point=reach), (run_out,)


class ToolPath:
    """A reference path over ``[0, duration]``, at rest before and after: by default a
    tool-point path, mapped to the joints through ``reduced_arm``.

    Subclasses set ``start``, implement ``tool(t)``, name their ``settings``
    (``CartesianSettings``, or ``PathSettings`` where the run-out takes its default), whose
    ``duration()`` is the path's ``duration``, and pass the geometry and their settings to
    ``__init__``. ``JointPath`` is the joint-space kind.
    """

    kind = ""
    duration = 0.0
    start = (0.0, 0.0)

    def __init__(self, geometry: CraneGeometry, settings: PathSettings | None = None):
        self.geometry = geometry
        run_out = getattr(settings, "extension_run_out", CartesianSettings.extension_run_out)
        margin = getattr(settings, "stroke_margin", PathSettings.stroke_margin)
        self.arm, self.held = reduced_arm(geometry, run_out, margin)
        # the held joints' pistons, at rest: one column (x, xdot, xddot, xdddot) each
        arm = len(self.arm.joints)
        self._held = np.array(
            [
                piston_of_joint(j.cylinder, q, 0.0, 0.0, 0.0)
                for j, q in zip(geometry.joints[arm:], self.held)
            ]
        ).T.reshape(4, -1)

    def tool(self, t):
        """``[p, dp, ddp, dddp]`` at time ``t``, each an ``(x, z)`` pair."""
        raise NotImplementedError

    def joints(self, t):
        """``(q, dq, ddq, dddq)`` at time ``t``, each over the joints base to tip: the arm's
        closed-form inverse kinematics of ``tool(t)``, the held joints at rest."""
        p, dp, ddp, dddp = self.tool(t)
        q = tool_joint_angles(self.arm, p)
        if math.isnan(q[0]):
            _raise_out_of_reach(self.arm, p)
        rest = (0.0,) * len(self.held)
        rates = tool_rates_to_joint(self.arm, q, dp, ddp, dddp)
        return ((*q, *self.held), *((*r, *rest) for r in rates))

    def start_joints(self):
        """Where the crane rests at ``t = 0``: the joints at ``start``, base to tip."""
        return (*self.arm.joint_angles(self.start), *self.held)

    def flat_piston(self, t):
        """``desired_piston`` at ``t``: ``[x_d (n), xdot_d (n), xddot_d (n), xdddot_d (n)]``."""
        p, dp, ddp, dddp = self.tool(t)
        out = [0.0] * 8
        piston_of_tool(self.arm, p, dp, ddp, dddp, out)
        if math.isnan(out[0]):
            _raise_out_of_reach(self.arm, p)
        return self._widen(np.array([out]))[0].tolist() if self.held else out

    def piston(self, t):
        """``(x_d, xdot_d, xddot_d, xdddot_d)``, each a list over the cylinders."""
        d, n = self.flat_piston(t), len(self.geometry.joints)
        return tuple(d[i * n : (i + 1) * n] for i in range(4))

    def piston_source(self):
        """``flat_piston`` as a function of time for a source that reads it at every step:
        one compiled call of its own source (the same floats)."""
        sample = jit.geometry_entry(self.arm, sample_pistons)
        tools, pistons = np.empty((1, 8)), np.empty((1, 8))

        def piston(t):
            tools[0] = _tool_row(self.tool(t))
            sample(tools, pistons)
            if math.isnan(pistons[0, 0]):
                _raise_out_of_reach(self.arm, tools[0])
            return self._widen(pistons)[0]

        return piston

    def desired(self, times) -> np.ndarray:
        """``desired_piston`` then ``desired_tool`` at each of ``times``, ``(4 n + 4) x
        len(times)``.

        ``tool(t)`` runs as Python (a path is any plug-in); the inverse kinematics
        of all samples is one compiled call of the same source (``piston_of_tool``).
        """
        tools = np.array([_tool_row(self.tool(t)) for t in times])
        out = np.empty((len(times), 8))
        jit.geometry_entry(self.arm, sample_pistons)(tools, out)
        bad = np.flatnonzero(np.isnan(out[:, 0]))
        if bad.size:
            _raise_out_of_reach(self.arm, tools[bad[0]])
        return np.hstack([self._widen(out), tools[:, :4]]).T

    def _widen(self, rows):
        """The arm's pistons ``rows`` (``[x (2), xdot (2), xddot (2), xdddot (2)]`` each) with
        the held joints' columns: ``desired_piston`` over all cylinders."""
        if not self.held:
            return rows
        held = np.broadcast_to(self._held, (len(rows), *self._held.shape))
        return np.concatenate([rows.reshape(-1, 4, 2), held], axis=2).reshape(len(rows), -1)

    def check_point(self, p, field, margin, along=""):
        """A ``ConfigError`` naming ``field`` unless tool point ``p`` is reachable with both
        of the arm's pistons at least ``margin`` inside their strokes (``along``: what leaves,
        e.g. an edge)."""
        try:
            q = self.arm.joint_angles(p)
        except ValueError:
            raise ConfigError(
                f"{field}: {along}leaves the workspace at ({p[0]:.3f}, {p[1]:.3f}) m"
            ) from None
        for cyl, qk in zip(self.arm.cylinders, q):
            x = cyl.piston(qk)[0]
            lo, hi = cyl.usable_range(margin)
            if not lo <= x <= hi:
                raise ConfigError(
                    f"{field}: at ({p[0]:.3f}, {p[1]:.3f}) m the {cyl.name} piston is at "
                    f"{x:.4f} m, outside the usable stroke [{lo:.4f}, {hi:.4f}] m"
                )


class JointPath(ToolPath):
    """A path given in joint space, ``joints(t)`` over the joints base to tip (any chain):
    the pistons by the chain rule through each cylinder (``chain.pistons_of_joints``), the
    tool point by the forward kinematics (``chain.tool_rates``).

    Subclasses set ``duration``, implement ``joints(t)`` and name their ``settings``.
    """

    def __init__(self, geometry: CraneGeometry):  # no arm: every joint is given
        self.geometry = geometry

    def joints(self, t):
        """``(q, dq, ddq, dddq)`` at time ``t``, each over the joints base to tip."""
        raise NotImplementedError

    def tool(self, t):
        return [(float(x), float(z)) for x, z in tool_rates(self.geometry, *self.joints(t))]

    def start_joints(self):
        return tuple(self.joints(0.0)[0])

    @property
    def start(self):
        """The tool point at ``t = 0``."""
        return self.tool(0.0)[0]

    def flat_piston(self, t):
        return pistons_of_joints(self.geometry, *self.joints(t))

    def check_joints(self, q, field, margin, when=""):
        """A ``ConfigError`` naming ``field`` unless every joint of ``q`` (base to tip) puts
        its piston at least ``margin`` inside its usable stroke, on its linkage's operating
        branch (the joint angle that piston position gives: ``CylinderLinkage.joint_angle``);
        ``when``: where on the path, e.g. a time."""
        for joint, qk in zip(self.geometry.joints, q):
            cyl = joint.cylinder
            lo, hi = cyl.usable_range(margin)
            x = cyl.piston(qk)[0]
            inside = lo <= x <= hi
            if inside and not joint.prismatic:
                inside = abs(wrap_angle(cyl.joint_angle(x) - qk)) < 1e-6
            if not inside:
                unit, pistons = "m", ""
                if not joint.prismatic:
                    unit, pistons = "rad", f" (its piston in [{lo:.4f}, {hi:.4f}] m)"
                a, b = sorted((cyl.joint_angle(lo), cyl.joint_angle(hi)))
                raise ConfigError(
                    f"{field}: {when}the {joint.name} joint is at {qk:.4f} {unit}, outside its "
                    f"usable range [{a:.4f}, {b:.4f}] {unit}{pistons}, "
                    "trajectory.stroke_margin inside its stroke"
                )

    def piston_source(self):
        return self.flat_piston

    def desired(self, times) -> np.ndarray:
        motion = np.array([self.joints(t) for t in times]).reshape(len(times), 4, -1)
        (x, z), (xdot, zdot) = tool_rates(self.geometry, *motion.transpose(1, 2, 0))[:2]
        pistons = np.array([pistons_of_joints(self.geometry, *m) for m in motion])
        return np.vstack([pistons.T, x, z, xdot, zdot])


def piston_of_tool(g, p, dp, ddp, dddp, out):
    """The pistons' ``[x_d (2), xdot_d (2), xddot_d (2), xdddot_d (2)]`` into ``out`` from the
    tool point and its rates, for the two-link geometry ``g`` (NaNs out of reach); Python and
    compiled code (``sample_pistons``)."""
    q = tool_joint_angles(g, p)
    dq, ddq, dddq = tool_rates_to_joint(g, q, dp, ddp, dddp)
    for k, cyl in enumerate((g.lift, g.tilt)):
        x, v, a, j = piston_of_joint(cyl, q[k], dq[k], ddq[k], dddq[k])
        out[k], out[2 + k], out[4 + k], out[6 + k] = x, v, a, j


def sample_pistons(g, tools, out):
    """``piston_of_tool`` of each row ``[p, dp, ddp, dddp]`` (8 values) of ``tools``."""
    for i in range(tools.shape[0]):
        r = tools[i]
        piston_of_tool(g, (r[0], r[1]), (r[2], r[3]), (r[4], r[5]), (r[6], r[7]), out[i])


jit.register_jitable(piston_of_tool)
jit.register_jitable(sample_pistons)


def _tool_row(tool):
    """``tool(t)``'s value as one row ``[p, dp, ddp, dddp]`` of 8 values (``sample_pistons``)."""
    return [c for pair in tool for c in pair]


def _raise_out_of_reach(geometry: CraneGeometry, point):
    """The geometry's own error for a tool point where the kinematics gave NaN: it names it."""
    geometry.joint_angles((float(point[0]), float(point[1])))


def sampled_desired(path: ToolPath, times) -> np.ndarray:
    """``desired_piston`` then ``desired_tool`` at each of ``times``, ``(4 n + 4) x
    len(times)`` (``ToolPath.desired``)."""
    return path.desired(times)


class PathSource(LeafSystem):
    """Source of the desired motion of a ``ToolPath``.

    Outputs ``desired_piston`` ``[x_d (n), xdot_d (n), xddot_d (n), xdddot_d (n)]`` (``4 n``:
    each over the ``n`` cylinders base to tip) and ``desired_tool`` ``[x, z, xdot, zdot]``.
    """

    def __init__(self, path: ToolPath):
        super().__init__()
        self.set_name(f"{path.kind}_trajectory")
        self.path = path
        time = {self.time_ticket()}
        n = len(path.geometry.joints)
        self.DeclareVectorOutputPort(
            "desired_piston", 4 * n, self._calc_piston, prerequisites_of_calc=time
        )
        self.DeclareVectorOutputPort("desired_tool", 4, self._calc_tool, prerequisites_of_calc=time)
        self._piston = path.piston_source()

    def _calc_piston(self, context, out):
        out.SetFromVector(self._piston(context.get_time()))

    def _calc_tool(self, context, out):
        (x, z), (xdot, zdot) = self.path.tool(context.get_time())[:2]
        out.SetFromVector((x, z, xdot, zdot))


class SampledPathSource(Diagram):
    """``PathSource``'s outputs held between samples ``t_k = k period``: exact at each.

    A C++ ``TrajectorySource`` of a zero-order hold over ``[0, duration]``,
    right-continuous, so that at ``t_k`` (a sampled controller's update, or a
    log sample on the same period) it gives the path's value at ``t_k``
    exactly; the samples are ``k period`` as Drake computes its periodic
    event times. Between samples it holds the last one. The hold is an
    order-1 B-spline (its basis functions are the indicators of
    ``[t_k, t_k+1)``, so its value is the sample itself): the same values as
    ``PiecewisePolynomial.ZeroOrderHold``, built in a quarter of the time
    (0.03 s instead of 0.12 s for a 40 s run).
    """

    def __init__(self, path: ToolPath, period: float, duration: float):
        super().__init__()
        self.path = path
        count = int(np.ceil(duration / period)) + 2
        times = np.arange(count) * period  # k * period, as the periodic events' times
        values = sampled_desired(path, times.tolist())
        builder = DiagramBuilder()
        knots = [*times, times[-1] + period]
        hold = BsplineTrajectory(BsplineBasis(1, knots), [v.reshape(-1, 1) for v in values.T])
        source = builder.AddSystem(TrajectorySource(hold))
        source.set_name("samples")
        split = builder.AddSystem(Demultiplexer([len(values) - 4, 4]))
        split.set_name("desired")
        builder.Connect(source.get_output_port(), split.get_input_port())
        builder.ExportOutput(split.get_output_port(0), "desired_piston")
        builder.ExportOutput(split.get_output_port(1), "desired_tool")
        builder.BuildInto(self)
        self.set_name(f"{path.kind}_trajectory")


def sample_segment(a, b, samples=101):
    """Points of the straight segment from ``a`` to ``b`` (validation samples; tool points or
    joint vectors)."""
    return [tuple(ak + s * (bk - ak) for ak, bk in zip(a, b)) for s in np.linspace(0, 1, samples)]
