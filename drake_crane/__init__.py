"""drake_crane: VDC of a hydraulic crane (SMIMO vs 4-way valves) on Drake.

The public API, loaded on first use so that importing one layer does not
import them all::

    from drake_crane import load_config, build_diagram, simulate, summary, verify

    config = load_config()  # the paper's set-up, from default.yaml
    results = simulate(config)
    print(summary(results))
    print(verify(config).report.passed)

The layers, lowest first: ``config``; ``model``; ``control``; ``loop``;
``verification``; ``studies``; ``viz``; ``cli``. Each imports only below
itself (``docs/design.md``).
"""

import importlib

# The built-in plug-ins register their settings (``config.SLOTS``) as they are imported;
# an installed package adds its own through the ``drake_crane.plugins`` entry point group
# (each entry a module that registers its plug-ins), for the command line as for Python.
from importlib.metadata import entry_points  # noqa: E402, I001

from drake_crane.control import controllers, references, setups  # noqa: E402, F401, I001
from drake_crane.model import supplies  # noqa: E402, F401, I001

for _plugin in entry_points(group="drake_crane.plugins"):
    _plugin.load()

_API = {
    "ConfigError": "drake_crane.config",
    "CraneConfig": "drake_crane.config",
    "load_config": "drake_crane.config",
    "validate": "drake_crane.config",
    "build_diagram": "drake_crane.loop.build",
    "Handles": "drake_crane.loop.build",
    "simulate": "drake_crane.loop.run",
    "Results": "drake_crane.loop.run",
    "SimulationError": "drake_crane.loop.run",
    "summary": "drake_crane.loop.metrics",
    "verify": "drake_crane.verification.checks",
    "reproduce": "drake_crane.studies.reproduce",
    "inspect_crane": "drake_crane.studies.inspect_crane",
}
__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'drake_crane' has no attribute {name!r}")


def __dir__():
    return __all__
