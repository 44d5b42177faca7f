"""What ``pareto`` and ``monte-carlo`` share: their cluster options, the fields every case
takes from the command line, and a run on the cluster that an interrupt leaves resumable."""

import sys

from drake_crane.cli.options import positive_int, quiet
from drake_crane.studies.cluster import DEFAULT_WORKERS, dask_executor
from drake_crane.studies.pool import WorkersLost


def add_cluster_arguments(parser):
    """``--jobs`` (the local cluster's workers) and ``--scheduler`` (a cluster of one's own)."""
    parser.add_argument(
        "--jobs",
        type=positive_int,
        default=DEFAULT_WORKERS,
        metavar="N",
        help=f"Dask worker processes of the local cluster (default {DEFAULT_WORKERS})",
    )
    parser.add_argument(
        "--scheduler", default=None, help="run on the Dask cluster at tcp://HOST:PORT instead"
    )


def case_fields(args) -> dict:
    """The fields ``--stop-time`` and ``--engine`` set on every case (in place of the
    study file's)."""
    extra = {} if args.stop_time is None else {"simulation.stop_time": args.stop_time}
    if args.engine is not None:
        extra["simulation.engine"] = args.engine
    return extra


def run_on_cluster(args, command, work):
    """``work(executor, progress)`` on the study's Dask cluster, or ``None`` if interrupted
    (the caller exits 130); either way, and when workers are lost, the message says that a
    rerun resumes from ``args.out``."""
    try:
        with dask_executor(args.jobs, args.scheduler) as executor:
            return work(executor, not quiet(args) and sys.stderr.isatty())
    except KeyboardInterrupt:
        print(
            f"drake-crane: {command} interrupted; rerun to resume from {args.out}",
            file=sys.stderr,
        )
        return None
    except WorkersLost as e:
        raise WorkersLost(f"{command} stopped ({e}); rerun to resume from {args.out}") from None
