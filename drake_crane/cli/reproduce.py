"""``drake-crane reproduce``: the paper's six experiments, Tables II and III."""

import json
from pathlib import Path

from drake_crane.cli.options import add_common_arguments, config_from_args
from drake_crane.config import SPLIT_POLICIES, validate
from drake_crane.model.supplies import SUPPLIES
from drake_crane.studies.reproduce import (
    format_policy_study,
    format_pump_shaft,
    format_supply,
    format_table_ii,
    format_table_iii,
    format_timing,
    reproduce,
    reproduce_supplies,
    tf_key,
)


def add_arguments(parser):
    add_common_arguments(parser, one_run=False)
    parser.add_argument(
        "--policy", choices=SPLIT_POLICIES, default=None, help="SMIMO pressure split policy"
    )
    parser.add_argument(
        "--policy-study",
        action="store_true",
        help="also run SMIMO under each split policy and compare (adds policy_study to --json)",
    )
    parser.add_argument(
        "--supply",
        choices=(*SUPPLIES, "all"),
        default=None,
        help="run with this supply (or each) and add Table III at the pump shaft",
    )
    parser.add_argument("--out", type=Path, default=None, help="write figures and JSON here")
    parser.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")


def run(args) -> int:
    config = config_from_args(args)
    if args.policy:
        config.controller.split_policy = args.policy
    validate(config)
    policies = SPLIT_POLICIES if args.policy_study else None
    if args.supply is not None:
        return _run_supplies(args, config, policies)
    rep = reproduce(config, jobs=args.jobs, quiet=args.json, policies=policies)
    report = rep.to_json()
    if args.policy_study:
        report["policy_study"] = {
            p: {tf_key(t): rep.savings(t, p)[2] for t in rep.t_fs} for p in SPLIT_POLICIES
        }
    if args.out is not None:
        from drake_crane.viz.figures import write_figures  # noqa: PLC0415

        args.out.mkdir(parents=True, exist_ok=True)
        paths = write_figures(rep, args.out)
        (args.out / "reproduce.json").write_text(json.dumps(report, indent=1))
        paths.append(args.out / "reproduce.json")
    if args.json:
        print(json.dumps(report))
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


def _run_supplies(args, config, policies) -> int:
    """``--supply KIND|all``: Tables II and III with that supply (one kind) and Table III at
    the pump shaft; ``--json`` adds ``supply``, ``pump_energy_kJ`` and
    ``pump_saving_total_percent`` (``all``: one such object per kind under ``supplies``)."""
    kinds = tuple(SUPPLIES) if args.supply == "all" else (args.supply,)
    reps = reproduce_supplies(config, kinds, jobs=args.jobs, quiet=args.json, policies=policies)
    if args.supply == "all":
        report = {"supply": "all", "supplies": {k: r.to_json() for k, r in reps.items()}}
    else:
        report = reps[args.supply].to_json()
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / f"reproduce_supply_{args.supply}.json").write_text(json.dumps(report, indent=1))
    if args.json:
        print(json.dumps(report))
        return 0
    parts = []
    if args.supply != "all":
        rep = reps[args.supply]
        parts += [format_table_ii(rep), format_table_iii(rep)]
    rep = next(iter(reps.values()))
    runs = sum(len(r.cases) for r in reps.values())
    parts += [
        format_pump_shaft(reps),
        f"{runs} runs ({rep.mode} mode, payload {rep.payload_kg:g} kg) in "
        f"{rep.wall_time_s:.0f} s wall on {rep.jobs} processes",
    ]
    print("\n\n".join(parts))
    return 0
