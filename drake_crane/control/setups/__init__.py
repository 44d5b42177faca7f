"""Valve set-ups as plug-ins (SMIMO, 4-way).

Add one: a module with a ``ValveSetup`` subclass decorated with
``@register_setup``, imported below (or anywhere before the config is built).
"""

from drake_crane.control.setups import smimo  # noqa: F401, I001  (registers "smimo" first)
from drake_crane.control.setups import four_way  # noqa: F401  (registers "four_way")
from drake_crane.control.setups.base import COMMON_LOG_FIELDS, CylinderLaw, ValveSetup
from drake_crane.control.setups.registry import SETUPS, register_setup, setup_for

__all__ = [
    "COMMON_LOG_FIELDS",
    "SETUPS",
    "CylinderLaw",
    "ValveSetup",
    "register_setup",
    "setup_for",
]
