"""``drake-crane inspect``: what the package reads from the crane model (``crane.urdf``)."""

from drake_crane.cli import options
from drake_crane.studies.inspect_crane import format_inspection, inspect_crane


def add_arguments(parser):
    options.add_options(parser, "config", "crane", "json")


def run(args) -> int:
    report = inspect_crane(options.config_from_args(args))
    print(options.dumps(report) if args.json else format_inspection(report))
    return 0
