"""The one process pool the studies share: local spawn workers or a Dask cluster."""

import concurrent.futures as cf
import contextlib
import multiprocessing
import os

from drake_crane.config import ConfigError

CONNECT_TIMEOUT_S = 10


def resolve_jobs(jobs):
    """``jobs``, or all cores when ``None``; anything but an integer >= 1 is a ConfigError."""
    jobs = (os.cpu_count() or 1) if jobs is None else jobs
    if not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs = {jobs!r}: must be an integer >= 1")
    return jobs


@contextlib.contextmanager
def executor_for(jobs=None, scheduler=None):
    """Local worker processes, or the executor of the Dask cluster at ``scheduler``."""
    if scheduler is None:
        context = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=jobs or os.cpu_count(), mp_context=context) as ex:
            yield ex
        return
    from dask.distributed import Client  # noqa: PLC0415

    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, ValueError) as e:
        raise ConfigError(f"--scheduler {scheduler}: cannot connect ({e})") from None
    with client, client.get_executor() as ex:
        yield ex
