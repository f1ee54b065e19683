"""Dask clients for sweeps and the regression: a LocalCluster of processes, one thread each,
on 127.0.0.1, or an existing scheduler by address."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

#: each worker is one process with one thread; numeric libraries must not spawn more
THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


@contextmanager
def dask_client(address: str | None = None, n_workers: int = 2, threads_per_worker: int = 1,
                host: str = "127.0.0.1", dashboard_address: str | None = None,
                env: dict[str, str] | None = None) -> Iterator["object"]:
    import logging

    from distributed import Client, LocalCluster

    # the scheduler's and nannies' chatter is not the user's business at INFO level
    for name in ("distributed", "bokeh", "tornado"):
        logging.getLogger(name).setLevel(logging.WARNING)
    if address:
        client = Client(address)
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker,
                           processes=True, host=host, dashboard_address=dashboard_address,
                           env=dict(env or THREAD_ENV))
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
