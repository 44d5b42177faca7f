"""The reference paths by the config's ``trajectory``: its settings choose the path."""

from drake_crane.config import ConfigError, register_plugin

PATHS = {}


# Class decorator: ``cls`` (its ``settings`` a ``Settings`` dataclass) as a ``trajectory`` choice.
register_path = register_plugin("trajectory", PATHS, key="kind")


def make_path(geometry, trajectory):
    """The path of the ``trajectory`` settings (validated); a ``ConfigError`` otherwise."""
    try:
        cls = PATHS[trajectory.name]
    except (AttributeError, KeyError):
        raise ConfigError(
            f"trajectory = {str(trajectory)!r}: must be one of {tuple(PATHS)}"
        ) from None
    return cls(geometry, trajectory)
