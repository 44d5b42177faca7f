"""The controllers by the config's ``controller``.

The only place that maps a controller's name to its plug-in: everything else
asks ``controller_for(config.controller)``.
"""

from drake_crane.config import ConfigError, register_settings

CONTROLLERS = {}


def register_controller(cls):
    """Class decorator: make ``cls`` available as ``controller: <name>`` (``--controller``)
    or as its settings' tag (``controller: !<Settings class> {...}``); ``cls.settings`` is
    its ``Settings`` dataclass."""
    register_settings("controller")(cls.settings)
    cls.name = cls.settings.name
    CONTROLLERS[cls.name] = cls
    return cls


def controller_for(settings):
    """The plug-in of ``settings`` (its settings or its name); a ``ConfigError`` naming the
    choices otherwise."""
    try:
        return CONTROLLERS[str(settings)]()
    except (KeyError, TypeError):
        raise ConfigError(
            f"controller = {str(settings)!r}: must be one of {tuple(CONTROLLERS)}"
        ) from None
