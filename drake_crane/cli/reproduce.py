"""``drake-crane reproduce``: the paper's six experiments, Tables II and III; with
``--controller NAME`` those of that controller, and VDC's beside them."""

from drake_crane.cli import options
from drake_crane.config import ConfigError
from drake_crane.control.setups.smimo import SPLIT_POLICIES
from drake_crane.loop.build import validate
from drake_crane.model.supplies import SUPPLIES
from drake_crane.studies.outputs import placed, staged
from drake_crane.studies.reproduce import (
    CANDIDATE,
    format_paper_omitted,
    format_policy_study,
    format_pump_shaft,
    format_supply,
    format_table_ii,
    format_table_iii,
    format_timing,
    format_versus,
    reproduce,
    reproduce_supplies,
    settings_for,
    tf_key,
    versus_vdc,
)

OUT = options.Output("dir", "write the figures and reproduce.json here")


def add_arguments(parser):
    options.add_options(
        parser,
        "config",
        "controller",
        "mode",
        "path",
        "payload",
        "crane",
        "stop_time",
        "engine",
        "jobs",
        "json",
        "quiet",
        out=OUT,
    )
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


def run(args) -> int:
    config = options.config_from_args(args)
    validate(config)
    # the tables' SMIMO policy first: --policy, else the configuration's
    own = args.policy or settings_for(config, CANDIDATE).split_policy
    policies = (own, *[p for p in SPLIT_POLICIES if p != own]) if args.policy_study else (own,)
    if config.controller.name != "vdc":
        if args.supply is not None or args.policy_study:
            flag = "--supply" if args.supply is not None else "--policy-study"
            raise ConfigError(f"{flag}: runs VDC alone (controller = {config.controller.name!r})")
        return _run_versus(args, config)
    if args.supply is not None:
        return _run_supplies(args, config, policies)
    options.check_out(args, ["reproduce.json"])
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
    if rep.paper_omitted:
        parts.insert(0, format_paper_omitted(rep))
    parts.append(format_supply(rep, config.hydraulics.supply_pressure))
    if args.policy_study:
        parts.append(format_policy_study(rep))
    parts.append(format_timing(rep))
    if args.out is not None:
        parts.append("wrote " + ", ".join(str(p) for p in paths))
    print("\n\n".join(parts))
    return 0


def _run_versus(args, config) -> int:
    """``--controller NAME``: Tables II and III of that controller, and VDC beside it
    (``format_versus``); ``--json``: both reproductions' objects by controller name."""
    name = f"reproduce_{config.controller.name}.json"
    options.check_out(args, [name])
    with options.holding_out(args):
        reps = versus_vdc(config, jobs=args.jobs, quiet=options.quiet(args))
        report = {"controllers": {n: r.to_json() for n, r in reps.items()}}
        if args.out is not None:
            with staged(args.out) as stage:
                (stage / name).write_text(options.dumps(report, indent=1))
            paths = placed(args.out, [name])
    if args.json:
        print(options.dumps(report))
        return 0
    own = reps[config.controller.name]
    parts = [format_paper_omitted(own), format_table_ii(own), format_table_iii(own)]
    vdc = reps["vdc"]
    runs = sum(len(r.cases) for r in reps.values())
    parts += [
        format_versus(reps),
        f"{runs} runs ({vdc.mode} mode, payload {vdc.payload_kg:g} kg) in "
        f"{vdc.wall_time_s:.0f} s wall on {vdc.jobs} processes",
    ]
    if args.out is not None:
        parts.append("wrote " + ", ".join(str(p) for p in paths))
    print("\n\n".join(parts))
    return 0


def _run_supplies(args, config, policies) -> int:
    """``--supply KIND|all``: Tables II and III with that supply (one kind) and Table III at
    the pump shaft; ``--json`` adds ``supply``, ``pump_energy_kJ`` and
    ``pump_saving_total_percent`` (``all``: one such object per kind under ``supplies``)."""
    name = f"reproduce_supply_{args.supply}.json"
    options.check_out(args, [name])
    kinds = tuple(SUPPLIES) if args.supply == "all" else (args.supply,)
    with options.holding_out(args):
        reps = reproduce_supplies(
            config, kinds, jobs=args.jobs, quiet=options.quiet(args), policies=policies
        )
        if args.supply == "all":
            report = {"supply": "all", "supplies": {k: r.to_json() for k, r in reps.items()}}
        else:
            report = reps[args.supply].to_json()
        if args.out is not None:
            with staged(args.out) as stage:
                (stage / name).write_text(options.dumps(report, indent=1))
            placed(args.out, [name])
    if args.json:
        print(options.dumps(report))
        return 0
    parts = []
    if args.supply != "all":
        one = reps[args.supply]
        parts += [format_paper_omitted(one)] if one.paper_omitted else []
        parts += [format_table_ii(one), format_table_iii(one)]
    rep = next(iter(reps.values()))
    runs = sum(len(r.cases) for r in reps.values())
    parts += [
        format_pump_shaft(reps),
        f"{runs} runs ({rep.mode} mode, payload {rep.payload_kg:g} kg) in "
        f"{rep.wall_time_s:.0f} s wall on {rep.jobs} processes",
    ]
    print("\n\n".join(parts))
    return 0
