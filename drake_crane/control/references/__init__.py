"""Reference paths as plug-ins (``trajectory.kind``): the paper's rectangle by default.

Add one: a module with a ``ToolPath`` subclass decorated with
``@register_path``, imported below.
"""

from drake_crane.control.references import (  # noqa: F401  (each registers its kind)
    csv_path,
    rectangle,
    waypoints,
)
from drake_crane.control.references.base import PathSource, SampledPathSource, ToolPath
from drake_crane.control.references.registry import PATHS, make_path, register_path

__all__ = ["PATHS", "PathSource", "SampledPathSource", "ToolPath", "make_path", "register_path"]
