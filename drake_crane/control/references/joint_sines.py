"""The source model's joint-space test (mode 1): each joint's velocity a sine.

The source (petrovicrgoran/HydraulicManipulatorVDC, ``initializeControlModes.m``) drives
the 3-DOF crane's joints with the velocity references ``dtheta1 = 10 deg/s sin(0.15 2 pi t)``,
``dtheta2 = 15 deg/s sin(0.25 2 pi t)``, ``dxt2 = 0.1 m/s sin(0.20 2 pi t)`` from its initial
pose. Here joint ``k`` (the URDF's ``q_k``, base to tip: ``q1 = theta1 - pi/2 - beta1 - beta2``
and ``q2 = theta2 - beta3 - beta4`` differ from the source's angles by constants, so their
rates are the same) follows ``dq_k = A_k sin(w_k t)``, ``w_k = 2 pi f_k``, integrated exactly:

    q_k = q0_k + A_k / w_k (1 - cos w_k t),   ddq_k = A_k w_k cos w_k t,
    dddq_k = -A_k w_k^2 sin w_k t,

over ``[0, time]``, and rests at its ends outside. The velocity starts at rest; the
acceleration starts at ``A_k w_k``, as the source's. The default ``time`` is the sines'
common period, 20 s (3, 5 and 4 cycles): the crane ends at its start pose, at rest, its
jerk zero.
"""

import dataclasses as dc
import math

import numpy as np

from drake_crane.config import crane_cylinders, positive, require, section
from drake_crane.control.references.base import JointPath, PathSettings
from drake_crane.control.references.registry import register_path
from drake_crane.model.geometry import CraneGeometry

CHECK_SAMPLES = 1001  # per period of each joint: its every position is checked in its stroke


def _source_start():
    # [R] initializeInitialValuesInSimulation.m: theta1 = 45 deg, theta2 = -90 deg,
    # xt2 = 0.5 m, as the URDF's q (initializeConstantGeometricData.m's beta1 ... beta4)
    beta1, beta2 = math.atan2(374.261, 935), math.atan2(45.757, 373.313)
    beta3, beta4 = math.atan2(139.50, 1132.19), math.atan2(88.061, 296.198)
    return [
        math.radians(45.0) - math.pi / 2 - beta1 - beta2,
        math.radians(-90.0) - beta3 - beta4,
        0.5,
    ]


def _amplitudes():
    # [R] initializeControlModes.m, mode 1: 10 deg/s, 15 deg/s, 0.1 m/s
    return [math.radians(10.0), math.radians(15.0), 0.1]


def _frequencies():
    # [R] initializeControlModes.m, mode 1 [Hz]
    return [0.15, 0.25, 0.20]


@dc.dataclass
class JointSines(PathSettings):
    """Each joint's velocity ``amplitudes[k] sin(2 pi frequencies[k] t)`` [rad/s or m/s, Hz]
    from the pose ``start`` [rad or m], base to tip, for ``time`` [s]."""

    name = "joint_sines"
    time: float = positive(20.0, "[D] s: the sines' common period, back at the start at rest")
    amplitudes: list[float] = section(
        _amplitudes, "[R] rad/s, rad/s, m/s: 10 deg/s, 15 deg/s, 0.1 m/s (mode 1)"
    )
    frequencies: list[float] = section(_frequencies, "[R] Hz (mode 1)")
    start: list[float] = section(
        _source_start, "[R] rad, rad, m: the source's initial theta1, theta2, xt2 as q"
    )

    def duration(self) -> float:
        return self.time

    def label(self) -> str:
        return f"joint sines, {self.time:g} s"

    def validate(self, config):
        names = crane_cylinders(config.crane.urdf)
        for field in ("amplitudes", "frequencies", "start"):
            value = getattr(self, field)
            require(
                len(value) == len(names),
                f"trajectory.{field}",
                value,
                f"{len(names)} values, one per joint of {config.crane.urdf} "
                f"({', '.join(names)}), base to tip",
            )
        for k, f in enumerate(self.frequencies):
            require(f > 0, f"trajectory.frequencies[{k}]", f, "a finite number > 0 [Hz]")


@register_path
class JointSinesPath(JointPath):
    """The joints' sines and their exact integral and derivatives."""

    settings = JointSines

    def __init__(self, geometry: CraneGeometry, config: JointSines):
        super().__init__(geometry)
        n = len(geometry.joints)
        for field in ("amplitudes", "frequencies", "start"):
            value = getattr(config, field)
            require(len(value) == n, f"trajectory.{field}", value, f"{n} values, one per joint")
        self.q0 = [float(v) for v in config.start]
        self.a = [float(v) for v in config.amplitudes]
        self.w = [2 * math.pi * float(f) for f in config.frequencies]
        self.duration = config.duration()
        self.check_joints(self.q0, "trajectory.start", config.stroke_margin)
        # each joint moves with its own period: every position it takes is on that period
        for k, w in enumerate(self.w):
            for t in np.linspace(0.0, min(self.duration, 2 * math.pi / w), CHECK_SAMPLES):
                q = list(self.q0)
                q[k] = self._sine(k, float(t))[0]
                self.check_joints(
                    q, f"trajectory.amplitudes[{k}]", config.stroke_margin, f"at t = {t:.3f} s "
                )

    def _sine(self, k, t):
        """``q_k, dq_k, ddq_k, dddq_k`` at ``t`` in ``[0, duration]``."""
        a, w = self.a[k], self.w[k]
        c, s = math.cos(w * t), math.sin(w * t)
        return self.q0[k] + a / w * (1.0 - c), a * s, a * w * c, -a * w * w * s

    def joints(self, t):
        n = len(self.w)
        if t < 0.0 or t > self.duration:  # at rest at the nearest end
            q = [self._sine(k, min(max(t, 0.0), self.duration))[0] for k in range(n)]
            return q, [0.0] * n, [0.0] * n, [0.0] * n
        return tuple(list(v) for v in zip(*(self._sine(k, t) for k in range(n))))
