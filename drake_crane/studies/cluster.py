"""The executor the design studies run on: a Dask cluster, local or at an address.

``pareto`` and ``monte-carlo`` run their cases through ``drake_crane.studies.sweep``
on the executor of a Dask ``Client``: by default a ``LocalCluster`` of ``workers``
worker processes with one thread each (Drake and numba hold the GIL; one case per
core), its scheduler, workers and HTTP server on the loopback interface at free ports,
so that nothing listens beyond this machine; or the cluster at ``scheduler`` (``tcp://HOST:PORT``).
"""

import contextlib
import logging

from drake_crane.config import ConfigError
from drake_crane.studies.pool import executor_for, resolve_jobs

DEFAULT_WORKERS = 2  # [D] this machine's two cores


def _quiet_distributed():
    """distributed logs every worker start and lost connection to stderr: the CLI speaks once."""
    for name in ["distributed", *logging.root.manager.loggerDict]:
        if name.startswith("distributed"):
            logging.getLogger(name).setLevel(logging.CRITICAL)


@contextlib.contextmanager
def dask_executor(workers=DEFAULT_WORKERS, scheduler=None):
    """A ``concurrent.futures`` executor of a Dask cluster for the block.

    ``scheduler`` is an existing cluster's address (``pool.executor_for``); without one a
    ``LocalCluster(n_workers=workers, threads_per_worker=1, processes=True)`` starts here
    and stops with the block."""
    if scheduler is not None:
        with executor_for(scheduler=scheduler) as ex:
            yield ex
        return
    workers = resolve_jobs(workers)
    try:
        from dask.distributed import Client, LocalCluster  # noqa: PLC0415
    except ImportError as e:  # a runtime dependency: only a broken install lacks it
        raise ConfigError(f"dask[distributed] is not installed ({e})") from None

    _quiet_distributed()
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",  # its HTTP server on loopback, any free port
            silence_logs=logging.CRITICAL,
        ) as cluster,
        Client(cluster) as client,
        client.get_executor() as ex,
    ):
        yield ex
