"""The paper's Cartesian rectangle (Sec. VII, Fig. 5).

Four tool-point corners in the x-z plane are joined by straight quintic
point-to-point segments of duration ``t_f`` each (zero velocity and
acceleration at the corners), so the closed path takes ``4 t_f``.
On the 3-DOF crane the telescope is held at ``extension_run_out`` (``base.reduced_arm``).
"""

import dataclasses as dc

from drake_crane.config import positive, require, section
from drake_crane.control.references.base import CartesianSettings, ToolPath, sample_segment
from drake_crane.control.references.registry import register_path
from drake_crane.control.references.segments import quintic_segment
from drake_crane.model.geometry import CraneGeometry


def _corners():
    # [D] tool point (x, z) [m]; the path uses 71 % of the lift and 60 % of the tilt stroke
    return [[2.2, 0.2], [3.3, 0.2], [3.3, 1.4], [2.2, 1.4]]


@dc.dataclass
class Rectangle(CartesianSettings):
    """Four tool-point ``corners`` (x, z) [m], visited in order, ``t_f`` [s] per edge."""

    name = "rectangle"
    t_f: float = positive(5.0, "[P] point-to-point time: 2.5, 5 or 10 s")
    corners: list[list[float]] = section(
        _corners,
        "[D] tool point (x, z) [m]; uses 71 % of the lift and 60 % of the tilt stroke",
    )

    def duration(self) -> float:
        return 4 * self.t_f

    def label(self) -> str:
        return f"t_f = {self.t_f:g} s"

    def stem(self) -> str:
        return f"tf{self.t_f:g}"

    def validate(self, config):
        validate_corners(self, config)


def validate_corners(settings, config):
    """Four distinct consecutive ``corners`` of a closed path of ``t_f`` per edge, and a log
    that samples its edges."""
    c = settings.corners
    four = len(c) == 4 and all(len(p) == 2 for p in c)
    require(four, "trajectory.corners", c, "four [x, z] points")
    for k in range(4):
        after = (k + 1) % 4
        require(
            c[k] != c[after],
            f"trajectory.corners[{k}]",
            c[k],
            f"distinct from corners[{after}] (a segment must move)",
        )
    # The desired speed is zero at the corners only: a log sample inside the first
    # edge makes the indicator's peak speed (Table II) positive.
    require(
        config.simulation.log_period <= settings.t_f / 2,
        "simulation.log_period",
        config.simulation.log_period,
        f"<= trajectory.t_f / 2 = {settings.t_f / 2:g} s (the log must sample the path "
        "between corners)",
    )


@register_path
class RectanglePath(ToolPath):
    """The tool-point rectangle (any four ``corners``, closed) and its piston-space image."""

    settings = Rectangle

    def __init__(self, geometry: CraneGeometry, config: Rectangle):
        super().__init__(geometry, config)
        self.t_f = config.t_f
        self.corners = [tuple(map(float, c)) for c in config.corners]
        self.start = self.corners[0]
        self.duration = config.duration()
        self._check(config.stroke_margin)

    def tool(self, t):
        """Tool point and its first three time derivatives at time ``t``."""
        if t <= 0.0 or t >= self.duration:
            return [self.corners[0], (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
        k = min(int(t // self.t_f), 3)
        a, b = self.corners[k], self.corners[(k + 1) % 4]
        return quintic_segment(a, b, self.t_f, t / self.t_f - k)

    def _check(self, margin):
        """Every point of the path must be reachable and inside both strokes."""
        for k in range(4):
            nxt = (k + 1) % 4
            for p in sample_segment(self.corners[k], self.corners[nxt]):
                self.check_point(
                    p, f"trajectory.corners[{k}]", margin, f"the edge to corner {nxt} "
                )
