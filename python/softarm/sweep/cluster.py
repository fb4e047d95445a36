"""Where tasks run: a LocalCluster on this machine, or a running Dask scheduler.

``connect(None)`` starts a LocalCluster of worker *processes* with one thread each (the rod
solver holds the GIL only briefly, but BLAS pools and the GIL would make threads fight), and
BLAS / OpenMP single-threaded in every worker (environment set before the worker starts, and
threadpoolctl around each task in :func:`softarm.sweep.task.execute`). A scheduler address
(``tcp://host:port``) given as argument or in ``SOFTARM_DASK_SCHEDULER`` connects to a real
cluster instead; its workers need softarm installed (tasks carry only an import path and
parameters).
"""

from __future__ import annotations

import logging
import os

#: Environment variable naming the scheduler of a running cluster.
SCHEDULER_ENV = "SOFTARM_DASK_SCHEDULER"

#: Set in each LocalCluster worker before it starts, so BLAS pools are single-threaded.
BLAS_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
            "BLIS_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}


def _require_distributed():
    try:
        import distributed  # noqa: F401
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(
            "softarm.sweep needs Dask distributed and pyarrow: pip install 'softarm[sweeps]'"
        ) from exc


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The address to connect to: ``scheduler`` if given, else $SOFTARM_DASK_SCHEDULER, else None."""
    address = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if address is not None and "://" not in address:
        raise ValueError(f"scheduler must look like tcp://host:port, got {address!r}")
    return address


def connect(scheduler: str | None = None, workers: int | None = None):
    """Return ``(client, cluster)``; ``cluster`` is None when connected to an external scheduler.

    Parameters
    ----------
    scheduler : ``tcp://host:port`` of a running scheduler; None: $SOFTARM_DASK_SCHEDULER or a
        new LocalCluster.
    workers : LocalCluster worker processes (default: ``os.cpu_count()``).
    """
    _require_distributed()
    from distributed import Client, LocalCluster

    address = scheduler_address(scheduler)
    if address is not None:
        return Client(address, timeout="20s"), None
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {n}")
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR, env=dict(BLAS_ENV))
    return Client(cluster), cluster
