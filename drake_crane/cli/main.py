"""The ``drake-crane`` command line.

Each subcommand lives in its own module, which provides
``add_arguments(parser)`` and ``run(args) -> int``; the options they share are
defined once in ``options``. Every failure is one line on stderr and an exit
code (README "Exit codes"):

==== =====================================================================
0    done
1    a check failed (verification, robustness), or a sweep lost its workers
2    bad input: a value, a file, an output path, a usage error
3    the run diverged (the line says when and why)
4    the run completed but is unhealthy (``config.health``)
5    an internal error (a bug; ``DRAKE_CRANE_DEBUG=1`` shows the traceback)
130  interrupted (Ctrl-C)
141  the reader of stdout went away (a closed pipe): quiet
==== =====================================================================
"""

import importlib
import importlib.metadata
import os
import sys

from drake_crane.cli.options import Parser, one_line
from drake_crane.config import ConfigError

COMMANDS = {
    "simulate": ("drake_crane.cli.simulate", "run one closed-loop simulation"),
    "robustness": ("drake_crane.cli.robustness", "run the robustness scenarios against nominal"),
    "sweep": ("drake_crane.cli.sweep", "run a grid or Monte-Carlo sweep over configuration fields"),
    "pareto": (
        "drake_crane.cli.pareto",
        "energy against tracking over the SMIMO design: the non-dominated set per t_f",
    ),
    "monte-carlo": (
        "drake_crane.cli.monte_carlo",
        "the tracking and energy distributions under uncertain plant parameters",
    ),
    "reproduce": (
        "drake_crane.cli.reproduce",
        "run the paper's six experiments: Tables II and III",
    ),
    "diagram": ("drake_crane.cli.diagram", "export the block diagram as SVG or DOT"),
    "animate": (
        "drake_crane.cli.animate",
        "record a run as a self-contained Meshcat HTML animation",
    ),
    "verify": ("drake_crane.cli.verify", "check the virtual power flows and the stability bound"),
    "inspect": (
        "drake_crane.cli.inspect",
        "show what is read from the crane model: bodies, kinematics, strokes, workspace",
    ),
    "linearize": (
        "drake_crane.cli.linearize",
        "linearise the crane about a held pose: natural frequencies, eigenvalues, Bode diagram",
    ),
}
INTERRUPTED, BROKEN_PIPE, INTERNAL = 130, 141, 5
DISTRIBUTION = "drake_crane"  # pyproject.toml's project name


def version() -> str:
    """The installed distribution's version, from its package metadata."""
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _parse(argv):
    """The parsed arguments and the chosen command's module (only that one is imported)."""
    parser = Parser(
        prog="drake-crane",
        description="Simulate and verify VDC of a hydraulic crane (SMIMO vs 4-way valves).",
    )
    parser.add_argument("--version", action="version", version=f"drake-crane {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    module = None
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if argv and argv[0] == name:
            module = importlib.import_module(module_name)
            module.add_arguments(p)
    return parser.parse_args(argv), module


def _say(message) -> None:
    """Print ``drake-crane: message`` as one line (``options.one_line``)."""
    print(f"drake-crane: {one_line(message)}", file=sys.stderr)


def _run(argv) -> int:
    try:
        args, module = _parse(argv)
    except SystemExit as e:  # --help (0) or a usage error (2), already printed
        return e.code if isinstance(e.code, int) else 0
    from drake_crane.loop.run import SimulationError  # noqa: PLC0415
    from drake_crane.studies.pool import WorkersLost  # noqa: PLC0415

    try:
        return module.run(args)
    except ConfigError as e:
        _say(f"error: {e}")
        return 2
    except SimulationError as e:
        _say(e)
        return 3
    except WorkersLost as e:
        _say(e)
        return 1
    except (BrokenPipeError, KeyboardInterrupt):
        raise
    except Exception as e:
        if os.environ.get("DRAKE_CRANE_DEBUG"):
            raise
        _say(f"internal error: {type(e).__name__}: {e}")
        return INTERNAL


def _silence_stdout():
    """Point stdout at /dev/null, so that the interpreter's last flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is not a file (a test's capture)
        pass


def main(argv=None) -> int:
    """Run ``drake-crane`` with ``argv`` (default: the process's); return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        code = _run(argv)
        sys.stdout.flush()
        return code
    except KeyboardInterrupt:
        print("drake-crane: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
