"""The source model's Cartesian test (mode 0): the tool point round a diamond.

The source (petrovicrgoran/HydraulicManipulatorVDC, ``initializeControlModes.m``, after
Zhu's VDC book, Sec. 3.3.6) drives the tool point 0-A-B-C-D-A-0 through
``A = (2.5, 1.0)``, ``B = (3.0, 1.5)``, ``C = (3.5, 1.0)``, ``D = (3.0, 0.5)`` m (its y is
up: our z) with quintic point-to-point segments of 5 s, 0 being its initial pose. Here the
path is the loop A-B-C-D-A, four straight rest-to-rest quintics of ``t_f`` that start and end
at rest at A: the loop starts the crane at rest at its path's first point, so the legs from
and back to the source's initial pose are not part of it. That is the rectangle's path (any
four corners, closed: ``RectanglePath``) through the diamond's corners.

On the 3-DOF crane (the telescope held at ``extension_run_out`` = 0.5 m, ``base.reduced_arm``)
every point of it lies inside the usable strokes; on the 2-DOF crane the corner C is out of
reach, and the path is refused on the edge to it.
"""

import dataclasses as dc

from drake_crane.config import positive, section
from drake_crane.control.references.base import CartesianSettings
from drake_crane.control.references.rectangle import RectanglePath, validate_corners
from drake_crane.control.references.registry import register_path


def _corners():
    # [R] initializeControlModes.m, mode 0: A, B, C, D (x, z) [m]; then back to A
    return [[2.5, 1.0], [3.0, 1.5], [3.5, 1.0], [3.0, 0.5]]


@dc.dataclass
class Diamond(CartesianSettings):
    """The source's diamond ``corners`` A, B, C, D (x, z) [m], visited in order and back to A,
    ``t_f`` [s] per edge."""

    name = "diamond"
    t_f: float = positive(5.0, "[R] point-to-point time (initializeControlModes.m, mode 0)")
    corners: list[list[float]] = section(
        _corners, "[R] A, B, C, D (x, z) [m] (initializeControlModes.m, mode 0)"
    )

    def duration(self) -> float:
        return 4 * self.t_f

    def label(self) -> str:
        return f"diamond, t_f = {self.t_f:g} s"

    def stem(self) -> str:
        return f"diamond_tf{self.t_f:g}"

    def validate(self, config):
        validate_corners(self, config)


@register_path
class DiamondPath(RectanglePath):
    """The diamond loop A-B-C-D-A and its piston-space image."""

    settings = Diamond
