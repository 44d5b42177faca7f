"""Controllers as plug-ins (VDC, the literature baseline).

Add one: a module with a ``ControllerPlugin`` subclass decorated with
``@register_controller``, imported below (or anywhere before the config is built).
"""

from drake_crane.control.controllers import vdc  # noqa: F401, I001  (registers "vdc" first)
from drake_crane.control.controllers import baseline  # noqa: F401, I001  (registers "baseline")
from drake_crane.control.controllers.base import ControllerPlugin, Prepared, rest_pressures
from drake_crane.control.controllers.registry import (
    CONTROLLERS,
    controller_for,
    register_controller,
)

__all__ = [
    "CONTROLLERS",
    "ControllerPlugin",
    "Prepared",
    "controller_for",
    "register_controller",
    "rest_pressures",
]
