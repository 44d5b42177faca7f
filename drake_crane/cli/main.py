"""The ``drake-crane`` command line.

Each subcommand lives in its own module, which provides
``add_arguments(parser)`` and ``run(args) -> int``. Bad input exits with code
2 and one line that names the field and its allowed range; a run that
diverges exits with code 3 and says when and why.
"""

import argparse
import importlib
import sys

from drake_crane.config import ConfigError

COMMANDS = {
    "simulate": ("drake_crane.cli.simulate", "run one closed-loop simulation"),
    "robustness": ("drake_crane.cli.robustness", "run the robustness scenarios against nominal"),
    "sweep": ("drake_crane.cli.sweep", "run a grid or Monte-Carlo sweep over configuration fields"),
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
}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(
        prog="drake-crane",
        description="Simulate and verify VDC of a hydraulic crane (SMIMO vs 4-way valves).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    module = None
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if argv and argv[0] == name:  # import only the chosen command's module
            module = importlib.import_module(module_name)
            module.add_arguments(p)
    args = parser.parse_args(argv)
    from drake_crane.loop.run import SimulationError  # noqa: PLC0415

    try:
        return module.run(args)
    except ConfigError as e:
        print(f"drake-crane: error: {e}", file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"drake-crane: {e}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
