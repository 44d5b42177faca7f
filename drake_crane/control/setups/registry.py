"""The valve set-ups by the config's ``valve``.

The only place that maps a valve name to its set-up: everything else asks
``setup_for(config.valve)``.
"""

from drake_crane.config import plugin_for, register_plugin

SETUPS = {}


# Class decorator: ``cls`` (its ``settings`` a ``Settings`` dataclass) as a ``valve`` choice.
register_setup = register_plugin("valve", SETUPS)


def setup_for(valve):
    """The set-up of ``valve`` (its settings or its name); a ``ConfigError`` naming the
    choices otherwise."""
    return plugin_for("valve", SETUPS, valve)
