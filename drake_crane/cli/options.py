"""The options the subcommands share, each defined once and meaning the same everywhere.

* ``--config FILE``: the YAML configuration; every flag below overrides the
  value the file gives, and a value the file gives is kept otherwise.
* ``--valve``, ``--controller``, ``--mode``, ``--tf``, ``--payload``, ``--crane``,
  ``--stop-time``, ``--engine``: the configuration fields ``valve``, ``controller``,
  ``mode``, ``trajectory.t_f``, ``payload_kg``, ``crane.urdf``, ``simulation.stop_time``
  and ``simulation.engine``.
* ``--out``: where the command writes its results (a directory or a file, as
  the command says), checked before any work, locked for the run and written
  atomically (``drake_crane.studies.outputs``).
* ``--jobs N``: worker processes; ``--json``: one JSON object on stdout and no
  progress bar; ``--quiet``: no progress bar.

Usage errors are one line, ``drake-crane: error: ...``, exit code 2, like a
bad configuration value.
"""

import argparse
import contextlib
import dataclasses as dc
import functools
import json
import math
from pathlib import Path

import numpy as np

from drake_crane.config import ENGINES, MODES, ConfigError, load_config, read_text
from drake_crane.control.controllers import CONTROLLERS
from drake_crane.control.references import PATHS, make_path
from drake_crane.control.setups import SETUPS
from drake_crane.loop.build import validate
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.plant import make_plant
from drake_crane.studies import outputs
from drake_crane.studies.progress import progress_bar


def one_line(text) -> str:
    """``text`` with its control characters escaped (``\\n``, ``\\x1e``): a message that
    quotes the user's input stays one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


class Parser(argparse.ArgumentParser):
    """``argparse`` whose usage errors are one line and exit 2; usage shows only with ``--help``."""

    def error(self, message):
        self.exit(2, f"drake-crane: error: {one_line(message.removeprefix('argument '))}\n")


def positive_int(text):
    """An integer >= 1 (for ``--jobs``, ``--max-cases``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return value


# name: (flag, the configuration field it sets or None, add_argument keywords)
OPTIONS = {
    "config": (
        "--config",
        None,
        dict(type=Path, metavar="FILE", help="YAML configuration; the flags override its values"),
    ),
    "valve": ("--valve", "valve", dict(choices=SETUPS, help="valve set-up")),
    "controller": (
        "--controller",
        "controller",
        dict(choices=CONTROLLERS, help="controller plug-in (default: the configuration's, vdc)"),
    ),
    "mode": ("--mode", "mode", dict(choices=MODES, help="ideal or realistic (sampled) loop")),
    "path": (
        "--path",
        "trajectory",
        dict(choices=PATHS, help="reference path plug-in, at its defaults (default: rectangle)"),
    ),
    "tf": ("--tf", "trajectory.t_f", dict(type=float, metavar="S", help="segment time t_f [s]")),
    "payload": ("--payload", "payload_kg", dict(type=float, metavar="KG", help="payload [kg]")),
    "crane": (
        "--crane",
        "crane.urdf",
        dict(metavar="FILE", help="the crane's URDF model file (default: the HIAB XS 031)"),
    ),
    "stop_time": (
        "--stop-time",
        "simulation.stop_time",
        dict(type=float, metavar="S", help="simulate only the first S seconds (0: the whole run)"),
    ),
    "engine": (
        "--engine",
        "simulation.engine",
        dict(choices=ENGINES, help="drake (the diagram, default) or compiled (one numba program)"),
    ),
    "jobs": (
        "--jobs",
        None,
        dict(type=positive_int, metavar="N", help="worker processes (default: all cores)"),
    ),
    "json": ("--json", None, dict(action="store_true", help="print one JSON object, no progress")),
    "quiet": ("--quiet", None, dict(action="store_true", help="no progress bar")),
}
# what selects one run
RUN = ("config", "valve", "controller", "mode", "path", "tf", "payload", "crane", "stop_time")


@dc.dataclass(frozen=True)
class Output:
    """What ``--out`` names for a command: a ``dir`` or a ``file`` (of ``suffixes``)."""

    kind: str
    help: str
    suffixes: tuple = ()
    required: bool = False


def add_options(parser, *names, out: Output = None):
    """Add the shared options ``names`` (keys of ``OPTIONS``) and, with ``out``, ``--out``."""
    for name in names:
        flag, _, keywords = OPTIONS[name]
        parser.add_argument(flag, **keywords)
    if out is not None:
        metavar = "DIR" if out.kind == "dir" else "FILE"
        parser.add_argument(
            "--out", type=Path, required=out.required, metavar=metavar, help=out.help
        )
        parser.set_defaults(out_kind=out)


def _set(config, dotted, value, flag):
    """Set the field ``dotted``; a field the configured plug-in has not (``--tf`` for a path
    other than the rectangle) is a ``ConfigError`` naming the flag."""
    *parents, leaf = dotted.split(".")
    node = functools.reduce(getattr, parents, config)
    if not hasattr(node, leaf):
        raise ConfigError(f"{flag}: sets {dotted}, which {'.'.join(parents)} = {node} has not")
    setattr(node, leaf, value)


def config_from_args(args, preflight=True):
    """The configuration file (or the default), with the values of the flags given, checked
    with the files it names (``check_inputs``, unless ``preflight`` is false)."""
    path = getattr(args, "config", None)
    config = load_config(text=read_text(path) if path is not None else None)
    for name, (flag, field, _) in OPTIONS.items():
        value = getattr(args, name, None)
        if field is not None and value is not None:
            _set(config, field, value, flag)
    validate(config)
    if preflight:
        check_inputs(config)
    return config


def check_inputs(config) -> None:
    """Parse and check every file a run reads (the crane model, the meshes it names, the
    reference path and its duty cycle) as the run will, before any output is touched, a
    worker started or a server opened: every command refuses a bad file alike, at once."""
    plant = make_plant(urdf=config.crane.urdf)[0]
    make_path(crane_geometry(plant, config), config.trajectory)


def check_out(args, names=()):
    """Pre-flight of ``--out`` (and of ``names`` inside a directory), before any work."""
    if getattr(args, "out", None) is None:
        return
    spec = args.out_kind
    outputs.check_output(args.out, spec.kind, spec.suffixes)
    for name in names:
        outputs.check_output(args.out / name, "file")


@contextlib.contextmanager
def holding_out(args):
    """Hold ``--out`` for the block (nothing to hold without it)."""
    if getattr(args, "out", None) is None:
        yield
        return
    with outputs.locked(args.out, args.out_kind.kind):
        yield


def quiet(args) -> bool:
    return bool(getattr(args, "json", False) or getattr(args, "quiet", False))


def progress(config, args, desc=None):
    """The progress bar of one run, unless ``--json`` or ``--quiet``."""
    return progress_bar(config, quiet=quiet(args), desc=desc)


def _strict(obj):
    """``obj`` with NaN and infinities as ``null`` and numpy scalars as Python numbers."""
    if isinstance(obj, dict):
        return {str(k): _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj, **kwargs) -> str:
    """JSON that every strict parser reads: no NaN, no Infinity."""
    return json.dumps(_strict(obj), allow_nan=False, **kwargs)
