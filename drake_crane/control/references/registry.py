"""The reference paths by the config's ``trajectory.kind``."""

from drake_crane.config import ConfigError

PATHS = {}


def register_path(cls):
    """Class decorator: make ``cls`` available as ``trajectory: {kind: <cls.kind>}``."""
    PATHS[cls.kind] = cls
    return cls


def make_path(geometry, trajectory):
    """The configured path (validated); a ``ConfigError`` naming the choices otherwise."""
    try:
        cls = PATHS[trajectory.kind]
    except (KeyError, TypeError):
        raise ConfigError(
            f"trajectory.kind = {trajectory.kind!r}: must be one of {tuple(PATHS)}"
        ) from None
    return cls(geometry, trajectory)
