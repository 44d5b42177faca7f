"""``drake-crane inspect``: what the package reads from the crane model (``crane.urdf``)."""

from drake_crane.cli import options
from drake_crane.studies.inspect_crane import format_inspection, inspect_crane


def add_arguments(parser):
    options.add_options(parser, "config", "crane", "path", "json")


def run(args) -> int:
    # ``inspect_crane`` reads the crane itself, and reports a path that does not fit.
    report = inspect_crane(options.config_from_args(args, preflight=False))
    print(options.dumps(report) if args.json else format_inspection(report))
    return 0
