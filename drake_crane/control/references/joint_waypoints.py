"""A duty cycle through joint-space waypoints (``trajectory: !JointWaypoints {...}``).

Joint vector ``k`` (base to tip, [rad] for a revolute joint, [m] for a prismatic one) and
``k + 1`` are joined by a straight rest-to-rest quintic in joint space of ``durations[k]``
(``segments.quintic``: every joint starts and stops together, at zero velocity and
acceleration), resting ``dwell[k]`` at waypoint ``k``: the tool-point waypoints' timing
(``waypoints.Schedule``), on any chain.
"""

import dataclasses as dc

from drake_crane.config import crane_cylinders, require, section
from drake_crane.control.references.base import JointPath, PathSettings, sample_segment
from drake_crane.control.references.registry import register_path
from drake_crane.control.references.waypoints import Schedule, validate_schedule
from drake_crane.model.geometry import CraneGeometry


@dc.dataclass
class JointWaypoints(PathSettings):
    """Joint-vector ``waypoints`` (base to tip, [rad] or [m]) joined by straight quintic
    segments of ``durations`` [s] (one per segment), resting ``dwell`` [s] at each waypoint
    (optional: one per waypoint)."""

    name = "joint_waypoints"
    waypoints: list[list[float]] = section(list, "joints base to tip [rad or m]")
    durations: list[float] = section(list, "[s], one per segment")
    dwell: list[float] = section(list, "[s] at each waypoint (optional)")

    def duration(self) -> float:
        return sum(self.durations) + sum(self.dwell)

    def label(self) -> str:
        return f"{len(self.waypoints)} joint waypoints, {self.duration():g} s"

    def validate(self, config):
        names = crane_cylinders(config.crane.urdf)
        validate_schedule(
            self,
            len(names),
            "at least two joint vectors",
            f"a joint vector of {len(names)} values ({', '.join(names)}, base to tip) [rad or m]",
        )


@register_path
class JointWaypointPath(JointPath):
    """The joints through the waypoints on their ``Schedule``."""

    settings = JointWaypoints

    def __init__(self, geometry: CraneGeometry, config: JointWaypoints):
        super().__init__(geometry)
        n = len(geometry.joints)
        for k, p in enumerate(config.waypoints):
            require(len(p) == n, f"trajectory.waypoints[{k}]", p, f"{n} values, one per joint")
        self.schedule = Schedule(config)
        self.duration = config.duration()
        for k, (_, _, a, b) in enumerate(self.schedule.segments):
            for q in sample_segment(a, b):  # the quintic moves along this line
                self.check_joints(
                    q,
                    f"trajectory.waypoints[{k}]",
                    config.stroke_margin,
                    f"on the segment to {k + 1} ",
                )

    def joints(self, t):
        return self.schedule.at(t)
