"""A duty cycle through tool-space waypoints (``trajectory: !Waypoints {...}``).

Waypoint ``k`` and ``k + 1`` are joined by a straight rest-to-rest quintic of
``durations[k]`` (as each edge of the paper's rectangle), and the tool rests
``dwell[k]`` at waypoint ``k`` before it moves on (``dwell[0]`` at the start,
the last entry at the end). The path starts at the first waypoint and rests
at the last one after ``duration``. On the 3-DOF crane the telescope is held at
``extension_run_out`` (``base.reduced_arm``). ``Schedule`` is that timing, for
tool points or joint vectors (``joint_waypoints``).
"""

import bisect
import dataclasses as dc

from drake_crane.config import require, section
from drake_crane.control.references.base import CartesianSettings, ToolPath, sample_segment
from drake_crane.control.references.registry import register_path
from drake_crane.control.references.segments import quintic_segment
from drake_crane.model.geometry import CraneGeometry


def validate_schedule(settings, width, many, one):
    """``waypoints`` (each ``width`` values: ``one``; ``many``: at least two of them), one
    positive duration per segment, and no dwell or a non-negative one per waypoint."""
    n = len(settings.waypoints)
    require(n >= 2, "trajectory.waypoints", settings.waypoints, many)
    for k, p in enumerate(settings.waypoints):
        require(len(p) == width, f"trajectory.waypoints[{k}]", p, one)
    require(
        len(settings.durations) == n - 1,
        "trajectory.durations",
        settings.durations,
        f"{n - 1} segment times (one per segment between the {n} waypoints)",
    )
    for k, d in enumerate(settings.durations):
        require(d > 0, f"trajectory.durations[{k}]", d, "a finite number > 0")
    require(
        len(settings.dwell) in (0, n),
        "trajectory.dwell",
        settings.dwell,
        f"empty or {n} dwell times (one per waypoint)",
    )
    for k, d in enumerate(settings.dwell):
        require(d >= 0, f"trajectory.dwell[{k}]", d, "a finite number >= 0")


class Schedule:
    """Segments ``(t_start, T, a, b)``: from ``a`` at ``t_start`` to ``b`` at ``t_start + T``
    (points of any length), resting ``dwell`` at each waypoint."""

    def __init__(self, settings):
        points = [tuple(map(float, p)) for p in settings.waypoints]
        dwell = list(settings.dwell) or [0.0] * len(points)
        self.start, self.end = points[0], points[-1]
        self.rest = ((0.0,) * len(points[0]),) * 3
        self.segments, t = [], dwell[0]
        for k, duration in enumerate(settings.durations):
            self.segments.append((t, float(duration), points[k], points[k + 1]))
            t += duration + dwell[k + 1]
        self.starts = [s[0] for s in self.segments]

    def at(self, t):
        """``[p, dp, ddp, dddp]`` at time ``t``."""
        k = bisect.bisect_right(self.starts, t) - 1
        if k < 0:
            return [self.start, *self.rest]
        t0, T, a, b = self.segments[k]
        if t >= t0 + T:  # dwelling at b (or resting at the end)
            return [b, *self.rest]
        return quintic_segment(a, b, T, (t - t0) / T)


@dc.dataclass
class Waypoints(CartesianSettings):
    """Tool-point ``waypoints`` (x, z) [m] joined by straight quintic segments of
    ``durations`` [s] (one per segment), resting ``dwell`` [s] at each waypoint (optional:
    one per waypoint)."""

    name = "waypoints"
    waypoints: list[list[float]] = section(list, "tool (x, z) [m]")
    durations: list[float] = section(list, "[s], one per segment")
    dwell: list[float] = section(list, "[s] at each waypoint (optional)")

    def duration(self) -> float:
        return sum(self.durations) + sum(self.dwell)

    def label(self) -> str:
        return f"{len(self.waypoints)} waypoints, {self.duration():g} s"

    def validate(self, config):
        validate_schedule(self, 2, "at least two [x, z] points", "an [x, z] point [m]")


@register_path
class WaypointPath(ToolPath):
    """The tool point through the waypoints on its ``Schedule``."""

    settings = Waypoints

    def __init__(self, geometry: CraneGeometry, config: Waypoints):
        super().__init__(geometry, config)
        self.schedule = Schedule(config)
        self.start, self.end = self.schedule.start, self.schedule.end
        self.duration = config.duration()
        for k, (_, _, a, b) in enumerate(self.schedule.segments):
            for p in sample_segment(a, b):
                self.check_point(
                    p,
                    f"trajectory.waypoints[{k}]",
                    config.stroke_margin,
                    f"the segment to {k + 1} ",
                )

    def tool(self, t):
        return self.schedule.at(t)
