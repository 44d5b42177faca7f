"""The paper's Cartesian rectangle, as piston-space references.

Four tool-point corners in the x-z plane are joined by straight quintic
point-to-point segments of duration ``t_f`` each (zero velocity and
acceleration at the corners), so the closed path takes ``4 t_f``. The
references are mapped to piston space by the closed-form inverse kinematics,
with exact first to third time derivatives (the ideal controller needs the
third to differentiate the required acceleration).
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_crane.config import ConfigError, TrajectoryConfig
from drake_crane.model.geometry import CraneGeometry


def quintic(tau):
    """``s, s', s'', s'''`` of the rest-to-rest quintic ``10 t^3 - 15 t^4 + 6 t^5``."""
    t2 = tau * tau
    return (
        t2 * tau * (10 - 15 * tau + 6 * t2),
        30 * t2 * (1 - 2 * tau + t2),
        60 * tau * (1 - 3 * tau + 2 * t2),
        60 * (1 - 6 * tau + 6 * t2),
    )


class RectanglePath:
    """The tool-point path and its piston-space image."""

    def __init__(self, geometry: CraneGeometry, config: TrajectoryConfig):
        self.geometry = geometry
        self.t_f = config.t_f
        self.corners = [tuple(map(float, c)) for c in config.corners]
        self.duration = 4 * self.t_f
        self._scales = (self.t_f**1, self.t_f**2, self.t_f**3)
        self._check(config.stroke_margin)

    def tool(self, t):
        """Tool point and its first three time derivatives at time ``t``."""
        if t <= 0.0 or t >= self.duration:
            return [self.corners[0], (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
        k = min(int(t // self.t_f), 3)
        a, b = self.corners[k], self.corners[(k + 1) % 4]
        s0, s1, s2, s3 = quintic(t / self.t_f - k)
        dx, dz = b[0] - a[0], b[1] - a[1]
        t1, t2, t3 = self._scales
        return [
            (a[0] + s0 * dx, a[1] + s0 * dz),
            (s1 / t1 * dx, s1 / t1 * dz),
            (s2 / t2 * dx, s2 / t2 * dz),
            (s3 / t3 * dx, s3 / t3 * dz),
        ]

    def _flat_piston(self, t):
        """``piston(t)`` as one list ``[x_d, xdot_d, xddot_d, xdddot_d]`` of 8 values."""
        p, dp, ddp, dddp = self.tool(t)
        g = self.geometry
        q = g.joint_angles(p)
        dq, ddq, dddq = g.tool_derivatives_to_joint(q, dp, ddp, dddp)
        out = [0.0] * 8
        for k, cyl in enumerate(g.cylinders):
            ell, l1, l2, l3 = cyl.length_derivatives(q[k])
            w, a, j = dq[k], ddq[k], dddq[k]
            out[k] = ell - cyl.dead_length
            out[2 + k] = l1 * w
            out[4 + k] = l2 * w * w + l1 * a
            out[6 + k] = l3 * w**3 + 3 * l2 * w * a + l1 * j
        return out

    def piston(self, t):
        """``(x_d, xdot_d, xddot_d, xdddot_d)``, each a pair over the two cylinders."""
        d = self._flat_piston(t)
        return d[0:2], d[2:4], d[4:6], d[6:8]

    def _check(self, margin):
        """Every point of the path must be reachable and inside both strokes."""
        for k in range(4):
            a, b = self.corners[k], self.corners[(k + 1) % 4]
            for s in np.linspace(0.0, 1.0, 101):
                p = (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
                try:
                    q = self.geometry.joint_angles(p)
                except ValueError:
                    raise ConfigError(
                        f"trajectory.corners[{k}]: the edge to corner {(k + 1) % 4} leaves "
                        f"the workspace at ({p[0]:.3f}, {p[1]:.3f}) m"
                    ) from None
                for cyl, qk in zip(self.geometry.cylinders, q):
                    x = cyl.piston(qk)[0]
                    lo, hi = cyl.geometric_range
                    lo, hi = lo + margin, hi - margin
                    if not lo <= x <= hi:
                        raise ConfigError(
                            f"trajectory.corners[{k}]: at ({p[0]:.3f}, {p[1]:.3f}) m the "
                            f"{cyl.name} piston is at {x:.4f} m, outside the usable stroke "
                            f"[{lo:.4f}, {hi:.4f}] m"
                        )


class RectangleTrajectory(LeafSystem):
    """Source of the desired piston motion.

    Outputs ``desired_piston`` [x_d, xdot_d, xddot_d, xdddot_d] (8: each for
    lift then tilt) and ``desired_tool`` [x, z, xdot, zdot].
    """

    def __init__(self, path: RectanglePath):
        super().__init__()
        self.set_name("rectangle_trajectory")
        self.path = path
        time = {self.time_ticket()}
        self.DeclareVectorOutputPort(
            "desired_piston",
            8,
            lambda c, o: o.SetFromVector(path._flat_piston(c.get_time())),
            prerequisites_of_calc=time,
        )
        self.DeclareVectorOutputPort("desired_tool", 4, self._calc_tool, prerequisites_of_calc=time)

    def _calc_tool(self, context, out):
        (x, z), (xdot, zdot) = self.path.tool(context.get_time())[:2]
        out.SetFromVector((x, z, xdot, zdot))
