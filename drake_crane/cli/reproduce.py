"""``drake-crane reproduce``: the paper's six experiments, Tables II and III."""

from drake_crane.cli import options
from drake_crane.config import SPLIT_POLICIES
from drake_crane.loop.build import validate
from drake_crane.studies.outputs import placed, staged
from drake_crane.studies.reproduce import (
    format_policy_study,
    format_supply,
    format_table_ii,
    format_table_iii,
    format_timing,
    reproduce,
    tf_key,
)

OUT = options.Output("dir", "write the figures and reproduce.json here")


def add_arguments(parser):
    options.add_options(
        parser, "config", "mode", "payload", "stop_time", "jobs", "json", "quiet", out=OUT
    )
    parser.add_argument(
        "--policy", choices=SPLIT_POLICIES, default=None, help="SMIMO pressure split policy"
    )
    parser.add_argument(
        "--policy-study",
        action="store_true",
        help="also run SMIMO under each split policy and compare (adds policy_study to --json)",
    )


def run(args) -> int:
    config = options.config_from_args(args)
    if args.policy:
        config.controller.split_policy = args.policy
    validate(config)
    options.check_out(args, ["reproduce.json"])
    policies = SPLIT_POLICIES if args.policy_study else None
    with options.holding_out(args):
        rep = reproduce(config, jobs=args.jobs, quiet=options.quiet(args), policies=policies)
        report = rep.to_json()
        if args.policy_study:
            report["policy_study"] = {
                p: {tf_key(t): rep.savings(t, p)[2] for t in rep.t_fs} for p in SPLIT_POLICIES
            }
        if args.out is not None:
            from drake_crane.viz.figures import write_figures  # noqa: PLC0415

            with staged(args.out) as stage:
                names = write_figures(rep, stage)
                (stage / "reproduce.json").write_text(options.dumps(report, indent=1))
            paths = placed(args.out, [*names, "reproduce.json"])
    if args.json:
        print(options.dumps(report))
        return 0
    parts = [format_table_ii(rep), format_table_iii(rep)]
    parts.append(format_supply(rep, config.hydraulics.supply_pressure))
    if args.policy_study:
        parts.append(format_policy_study(rep))
    parts.append(format_timing(rep))
    if args.out is not None:
        parts.append("wrote " + ", ".join(str(p) for p in paths))
    print("\n\n".join(parts))
    return 0
