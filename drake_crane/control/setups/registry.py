"""The valve set-ups by the config's ``valve`` name.

The only place that maps a valve name to its set-up: everything else asks
``setup_for(config.valve)``.
"""

from drake_crane.config import ConfigError

SETUPS = {}


def register_setup(cls):
    """Class decorator: make ``cls`` available as ``valve: <cls.name>``."""
    SETUPS[cls.name] = cls
    return cls


def setup_for(valve: str):
    """The set-up called ``valve``; a ``ConfigError`` naming the choices otherwise."""
    try:
        return SETUPS[valve]()
    except (KeyError, TypeError):
        raise ConfigError(f"valve = {valve!r}: must be one of {tuple(SETUPS)}") from None
