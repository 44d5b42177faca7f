"""What ``verify`` does to the loop so that its checks test the whole run.

From exact initial conditions the ideal loop tracks exactly and every virtual
power flow stays at round-off, so that no check could fail. A 1 mm start
offset alone decays to 4e-5 of its energy within 0.2 s. So the loop is
excited through the run (``verification`` in the configuration):

* at ``t = 0`` each piston starts ``piston_offset`` ahead of its path (the
  plant's initial state);
* at each pulse time (by default each corner of the path after the start,
  where the tool sets off from rest) ``ToolForcePulse`` pushes on the tool
  point with ``F sin^2(pi (t - t_k) / T)`` for ``T = pulse_duration`` (a Hann
  pulse: its force and rate are continuous, so the integrator follows it),
  through the plant's spatial-force input. The world acts on the free end G
  of the decomposition (paper Fig. 4): its virtual power flow ``p_G`` is no
  longer zero and enters the last body's balance and eq. 31.

Each excitation starts a segment; the checks scale every residual by its own
segment's flows (``verification.checks``).
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from drake_crane.config import CraneConfig, VerificationConfig

# A corner: a local minimum of the tool's speed below this fraction of its largest.
CORNER_SPEED = 1e-3


@dc.dataclass(frozen=True)
class Excitation:
    """One excitation of the loop: when, what, and how large."""

    t: float
    kind: str  # "piston offset" or "tool force pulse"
    what: str
    duration: float = 0.0  # how long it acts [s]

    def to_dict(self):
        return dc.asdict(self)


def corner_times(path, duration: float, period: float) -> list:
    """The instants after ``t = 0`` where the tool sets off from rest: each local minimum
    of its speed (sampled every ``period``) below ``CORNER_SPEED`` of the largest, the last
    such sample of a dwell."""
    n = int(math.floor(duration / period + 1e-9))
    times = np.arange(n + 1) * period
    speed = np.array([math.hypot(*path.tool(float(t))[1]) for t in times])
    top = float(speed.max(initial=0.0))
    if top == 0.0:
        return []
    low = speed <= CORNER_SPEED * top
    starts = low[1:-1] & (speed[1:-1] <= speed[:-2]) & (speed[1:-1] < speed[2:])
    return [float(t) for t in times[1:-1][starts]]


def pulse_times(config: CraneConfig, path) -> list:
    """The configured pulse times, or the path's corners; only those inside the run."""
    v, duration = config.verification, config.duration()
    times = list(v.pulse_times) or corner_times(path, duration, config.simulation.log_period)
    return [t for t in times if t < duration]


def piston_offsets(v: VerificationConfig, n: int) -> tuple:
    """Each of the ``n`` pistons' start offset: ``piston_offset`` per cylinder, base to tip;
    the pistons beyond the list take its last number (the default's 1 mm is every piston's),
    an empty list none, and numbers beyond the ``n`` cylinders are not used."""
    given = v.piston_offset
    return tuple(given[min(k, len(given) - 1)] if given else 0.0 for k in range(n))


def excitations(config: CraneConfig, path) -> list:
    """Every excitation of a verified run, in time order (the report lists them)."""
    v = config.verification
    out = []
    if any(v.piston_offset):
        offsets = piston_offsets(v, len(config.cylinders()))
        mm = ", ".join(f"{1e3 * x:g}" for x in offsets)
        out.append(Excitation(0.0, "piston offset", f"pistons ({mm}) mm ahead of the path"))
    if any(v.pulse_force):
        force = ", ".join(f"{f:g}" for f in v.pulse_force)
        what = f"({force}) N on the tool point, {1e3 * v.pulse_duration:g} ms Hann pulse"
        out += [
            Excitation(t, "tool force pulse", what, v.pulse_duration)
            for t in pulse_times(config, path)
        ]
    return out


class ToolForcePulse(LeafSystem):
    """A force on the tool point: ``F sin^2(pi (t - t_k) / T)`` from each ``t_k`` for ``T``.

    Outputs: ``tool_force`` (world ``(f_x, f_z)`` [N], for the recorder) and
    ``spatial_forces`` (the same force as an ``ExternallyAppliedSpatialForce`` on the
    tool point's body, for the plant's ``applied_spatial_force`` input).
    """

    def __init__(self, plant, force, duration: float, times):
        super().__init__()
        self.set_name("tool_force_pulse")
        frame = plant.GetFrameByName("tool_point")
        self.body_index = frame.body().index()
        self.p_BoBq_B = frame.GetFixedPoseInBodyFrame().translation()
        self.force, self.duration = (float(force[0]), float(force[1])), float(duration)
        self.times = tuple(float(t) for t in times)
        self.DeclareVectorOutputPort("tool_force", 2, self._calc_force)
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial,
        )

    def force_at(self, t: float):
        """The world force ``(f_x, f_z)`` at time ``t``."""
        for t_k in self.times:
            if t_k <= t < t_k + self.duration:
                s = math.sin(math.pi * (t - t_k) / self.duration) ** 2
                return (s * self.force[0], s * self.force[1])
        return (0.0, 0.0)

    def _calc_force(self, context, out):
        out.SetFromVector(self.force_at(context.get_time()))

    def _calc_spatial(self, context, out):
        f_x, f_z = self.force_at(context.get_time())
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self.body_index
        applied.p_BoBq_B = self.p_BoBq_B
        applied.F_Bq_W = SpatialForce(np.zeros(3), np.array([f_x, 0.0, f_z]))
        out.set_value([applied])
