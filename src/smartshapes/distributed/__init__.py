"""Dask (``dask.distributed``) as an execution backend of the tools: a cluster seen as an executor.

An optional extra (``pip install "smartshapes[dask]"``): importing this package does not import
Dask; the functions that need it raise :class:`DaskNotInstalled` with the install command.

The tools whose work splits into independent tasks take an ``executor=`` (any
``concurrent.futures.Executor``, :mod:`smartshapes.core.executor`) and know nothing of Dask:

* :func:`smartshapes.worldbrush.tiling.tiled_paste`: a large zone painted in tiles with halos;
* :func:`smartshapes.fluids.extract_features`: detection and segmentation per group of frames;
* :func:`smartshapes.parts.batch.vary_many`: variations of many pairs, one task per pair.

This package gives them a cluster to run on, and never imports them:

* :func:`get_executor` connects to a running cluster (``tcp://HOST:PORT``) or starts a
  LocalCluster of N worker processes on 127.0.0.1 and yields a :class:`DaskExecutor`
  (:mod:`.executor`); :func:`dask_client` is the plain ``distributed.Client`` (:mod:`.cluster`);
* :func:`run_tasks` runs one task per item on a client, yielding results as they complete;
* :func:`add_cluster_options` and :func:`executor_from_args` are the CLI's ``--scheduler`` /
  ``--workers``.

Example
-------
>>> from smartshapes.distributed import get_executor                          # doctest: +SKIP
>>> from smartshapes.fluids import extract_features                           # doctest: +SKIP
>>> with get_executor("tcp://10.0.0.5:8786") as ex:                            # doctest: +SKIP
...     fs = extract_features("/shared/splash", executor=ex)
"""

from smartshapes.distributed.cluster import (
    INSTALL_HINT,
    DaskError,
    DaskNotInstalled,
    add_cluster_options,
    client_from_args,
    dask_available,
    dask_client,
    require_distributed,
)
from smartshapes.core.lazy import lazy_package

# the executor loads on first use: a tool's CLI imports this package to add --scheduler / --workers
__getattr__, __dir__ = lazy_package(
    __name__, {"DaskExecutor": "executor", "executor_from_args": "executor", "get_executor": "executor", "run_tasks": "executor"}, globals()
)

__all__ = [
    "INSTALL_HINT",
    "DaskError",
    "DaskNotInstalled",
    "dask_available",
    "require_distributed",
    "dask_client",
    "DaskExecutor",
    "get_executor",
    "executor_from_args",
    "run_tasks",
    "add_cluster_options",
    "client_from_args",
]
