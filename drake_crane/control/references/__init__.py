"""Reference paths as plug-ins (``trajectory``): the paper's rectangle by default.

Add one: a module with a ``ToolPath`` subclass (a tool-point path) or a ``JointPath``
subclass (a joint-space path) and its ``PathSettings`` dataclass, the class decorated with
``@register_path``.
"""

from drake_crane.control.references import rectangle  # noqa: F401, I001  (the default, first)
from drake_crane.control.references import csv_path, waypoints  # noqa: F401, I001
from drake_crane.control.references import diamond, joint_sines, joint_waypoints  # noqa: F401
from drake_crane.control.references.base import (
    CartesianSettings,
    JointPath,
    PathSettings,
    PathSource,
    SampledPathSource,
    ToolPath,
)
from drake_crane.control.references.registry import PATHS, make_path, register_path

__all__ = [
    "PATHS",
    "CartesianSettings",
    "JointPath",
    "PathSettings",
    "PathSource",
    "SampledPathSource",
    "ToolPath",
    "make_path",
    "register_path",
]
