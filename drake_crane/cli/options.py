"""The options shared by the subcommands, defined once."""

from pathlib import Path

from drake_crane.config import load_config, validate


def add_common_arguments(parser, tf_required=True, one_run=True):
    """The run-selection flags shared by the commands that simulate.

    ``one_run=False`` leaves out ``--valve`` and ``--tf``, for commands that run
    a matrix of them.
    """
    if one_run:
        parser.add_argument("--valve", choices=("smimo", "four_way"), default=None)
        parser.add_argument("--tf", type=float, required=tf_required, help="segment time t_f [s]")
    parser.add_argument("--mode", choices=("ideal", "realistic"), default=None)
    parser.add_argument("--config", type=Path, default=None, help="YAML configuration file")
    parser.add_argument("--payload", type=float, default=None, help="payload mass [kg]")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def config_from_args(args):
    """The configuration file (or the default), overridden by the flags."""
    config = load_config(args.config)
    if getattr(args, "valve", None):
        config.valve = args.valve
    if getattr(args, "mode", None):
        config.mode = args.mode
    if getattr(args, "tf", None) is not None:
        config.trajectory.t_f = args.tf
    if getattr(args, "payload", None) is not None:
        config.payload_kg = args.payload
    validate(config)
    return config
