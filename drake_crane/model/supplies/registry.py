"""The supplies by the config's ``supply.kind``: the one place that maps a kind to its class."""

from drake_crane.config import ConfigError

SUPPLIES = {}


def register_supply(cls):
    """Class decorator: make ``cls`` available as ``supply: {kind: <cls.kind>}``."""
    SUPPLIES[cls.kind] = cls
    return cls


def make_supply(config):
    """The configured supply; a ``ConfigError`` naming the choices for an unknown kind."""
    kind = config.supply.kind
    try:
        cls = SUPPLIES[kind]
    except (KeyError, TypeError):
        raise ConfigError(f"supply.kind = {kind!r}: must be one of {tuple(SUPPLIES)}") from None
    return cls(config)
