"""Scale-out on Dask (``dask.distributed``): long liquid sequences, large worlds, batch variations.

An optional extra (``pip install "smartshapes[dask]"``): importing this package does not import
Dask; the functions that need it raise :class:`DaskNotInstalled` with the install command.

* :func:`dask_client` connects to a running cluster (``tcp://HOST:PORT``) or starts a
  LocalCluster of N worker processes on 127.0.0.1 (:mod:`.cluster`);
* :func:`extract_features_distributed`: fluids detection + segmentation per frame as tasks that
  read frames from storage, aggregation on the client; bit-identical to the local path (:mod:`.fluids`);
* :func:`tiled_paste`: Worldbrush paste of a large zone in tiles with halos, four checkerboard
  phases so that concurrent tiles never share an influence zone; deterministic under a seed
  whatever the worker count, and the same function runs the tiles in-process (:mod:`.worldbrush`);
* :func:`vary_many`: parts variations over many input pairs as tasks, deduplicated on the client (:mod:`.parts`).

Example
-------
>>> from smartshapes.distributed import dask_client, extract_features_distributed     # doctest: +SKIP
>>> with dask_client("tcp://10.0.0.5:8786") as client:                                  # doctest: +SKIP
...     fs = extract_features_distributed("/shared/splash", client=client)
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
    run_tasks,
)

__all__ = [
    "INSTALL_HINT",
    "DaskError",
    "DaskNotInstalled",
    "dask_available",
    "require_distributed",
    "dask_client",
    "run_tasks",
    "add_cluster_options",
    "client_from_args",
    "extract_features_distributed",
    "tiled_paste",
    "vary_many",
]


def __getattr__(name):  # the tool modules load on first use
    if name == "extract_features_distributed":
        from smartshapes.distributed.fluids import extract_features_distributed

        return extract_features_distributed
    if name == "tiled_paste":
        from smartshapes.distributed.worldbrush import tiled_paste

        return tiled_paste
    if name == "vary_many":
        from smartshapes.distributed.parts import vary_many

        return vary_many
    raise AttributeError(f"module 'smartshapes.distributed' has no attribute {name!r}")
