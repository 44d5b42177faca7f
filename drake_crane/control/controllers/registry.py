"""The controllers by the config's ``controller``.

The only place that maps a controller's name to its plug-in: everything else
asks ``controller_for(config.controller)``.
"""

from drake_crane.config import plugin_for, register_plugin

CONTROLLERS = {}


# Class decorator: ``cls`` (its ``settings`` a ``Settings`` dataclass) as a ``controller`` choice.
register_controller = register_plugin("controller", CONTROLLERS)


def controller_for(settings):
    """The plug-in of ``settings`` (its settings or its name); a ``ConfigError`` naming the
    choices otherwise."""
    return plugin_for("controller", CONTROLLERS, settings)
