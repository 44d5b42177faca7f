"""The supplies by the config's ``supply``: the one place that maps a choice to its class."""

from drake_crane.config import ConfigError, register_plugin

SUPPLIES = {}


# Class decorator: ``cls`` (its ``settings`` a ``Settings`` dataclass) as a ``supply`` choice.
register_supply = register_plugin("supply", SUPPLIES, key="kind")


def make_supply(config):
    """The configured supply; a ``ConfigError`` naming the choices otherwise."""
    try:
        cls = SUPPLIES[config.supply.name]
    except (AttributeError, KeyError):
        raise ConfigError(
            f"supply = {str(config.supply)!r}: must be one of {tuple(SUPPLIES)}"
        ) from None
    return cls(config)
