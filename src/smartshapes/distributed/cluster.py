"""Connecting to a Dask cluster (``--scheduler``) or starting one on this machine (``--workers``).

Dask (``dask.distributed``) is an optional extra: ``pip install "smartshapes[dask]"``. Nothing
here imports it at module level; :func:`require_distributed` imports it on first use and turns
its absence into a :class:`DaskNotInstalled` error that says how to install it.

:func:`dask_client` is the one way smartshapes gets a ``distributed.Client`` (the tools see it as an
executor, :func:`~smartshapes.distributed.executor.get_executor`):

* ``scheduler="tcp://HOST:PORT"`` (or a scheduler JSON file written by
  ``dask scheduler --scheduler-file F``) connects to a running cluster; its workers must be able to
  import smartshapes (the same version, checked) and to read the input files at the same paths;
* ``scheduler="local"`` or ``workers=N`` starts a ``LocalCluster`` of N worker *processes* (one
  thread each), every socket on 127.0.0.1 (the scheduler's HTTP server on a free port), and
  closes it on exit.

The tasks themselves run through :mod:`smartshapes.distributed.executor` (a
``concurrent.futures.Executor`` on the client).
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from smartshapes.errors import BadInput, SmartShapesError

__all__ = [
    "DaskNotInstalled",
    "DaskError",
    "INSTALL_HINT",
    "dask_available",
    "require_distributed",
    "dask_client",
    "check_workers",
    "worker_count",
    "add_cluster_options",
    "client_from_args",
]

INSTALL_HINT = 'pip install "smartshapes[dask]"  (or: pip install dask distributed)'


class DaskNotInstalled(SmartShapesError):
    """Dask (``dask.distributed``) is needed for this option and is not installed."""


class DaskError(SmartShapesError):
    """The Dask cluster could not be reached or used (address, workers, a worker crash)."""


def dask_available() -> bool:
    """Whether ``dask.distributed`` can be imported (without importing it)."""
    import importlib.util

    return importlib.util.find_spec("distributed") is not None and importlib.util.find_spec("dask") is not None


def require_distributed(what: str = "this option"):
    """``dask.distributed``, or :class:`DaskNotInstalled` naming ``what`` needs it and how to install it."""
    try:
        import distributed
    except ImportError as e:
        raise DaskNotInstalled(f"{what} runs on Dask, which is not installed ({e}); install the extra: {INSTALL_HINT}") from None
    return distributed


def _check_workers_argument(workers) -> int | None:
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise BadInput(f"--workers must be a whole number >= 1 (Dask worker processes), got {workers!r}")
    return int(workers)


def _worker_info() -> dict:
    """Runs on every worker: what it would run smartshapes with."""
    import platform
    import sys

    info: dict[str, Any] = {"python": platform.python_version(), "pid": os.getpid(), "executable": sys.executable}
    try:
        import numpy
        import smartshapes

        info["smartshapes"] = smartshapes.__version__
        info["numpy"] = numpy.__version__
    except Exception as e:  # noqa: BLE001 - reported to the user as a DaskError below
        info["error"] = f"{type(e).__name__}: {e}"
    return info


def check_workers(client, *, timeout: float = 10.0) -> dict[str, dict]:
    """Wait for at least one worker, then check every worker imports this smartshapes version.

    Returns ``{worker address: info}``; raises :class:`DaskError` naming the workers that cannot run
    smartshapes (not installed, another version) with the fix.
    """
    import smartshapes

    try:
        client.wait_for_workers(1, timeout=timeout)
    except Exception as e:  # noqa: BLE001 - distributed raises TimeoutError / OSError variants
        raise DaskError(
            f"the Dask scheduler {client.scheduler.address} has no worker after {timeout:g} s ({type(e).__name__}); "
            "start some with 'dask worker SCHEDULER_ADDRESS'"
        ) from None
    try:
        infos = client.run(_worker_info)
    except Exception as e:  # noqa: BLE001 - a worker that cannot unpickle smartshapes' function fails here
        raise DaskError(
            f"the Dask workers of {client.scheduler.address} cannot run smartshapes ({type(e).__name__}: {e}); install "
            "this smartshapes (with its dependencies) in the workers' environment"
        ) from None
    bad = {w: i for w, i in infos.items() if "error" in i or i.get("smartshapes") != smartshapes.__version__}
    if bad:
        w, i = next(iter(bad.items()))
        why = i.get("error") or f"smartshapes {i.get('smartshapes')} (this client runs {smartshapes.__version__})"
        raise DaskError(
            f"{len(bad)} of {len(infos)} Dask workers cannot run this smartshapes, e.g. {w}: {why}; install the same "
            f"smartshapes in the workers' environment ({i.get('executable')})"
        )
    return infos


@contextlib.contextmanager
def dask_client(
    scheduler: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    *,
    memory_limit: str | float | None = "auto",
    threads_per_worker: int = 1,
    timeout: float = 10.0,
    check: bool = True,
) -> Iterator[Any]:
    """A ``distributed.Client`` for the duration of a ``with`` block.

    Parameters
    ----------
    scheduler : str, optional
        ``"tcp://HOST:PORT"`` (or any address Dask reads, e.g. ``tls://``), a scheduler JSON file,
        or ``"local"`` to start a LocalCluster here.
    workers : int, optional
        Worker processes of the LocalCluster (default: the CPU count); not allowed with a remote
        scheduler, whose workers are its own.
    memory_limit : str or float
        Per local worker ("auto": the machine's memory shared among the workers).
    threads_per_worker : int
        Threads of each local worker (1: the tools' tasks are CPU-bound NumPy / numba code).
    timeout : float
        Seconds to wait for the scheduler and for a first worker.
    check : bool
        Check that every worker runs this smartshapes version (:func:`check_workers`).

    Raises
    ------
    DaskNotInstalled
        Without the dask extra.
    DaskError
        When the scheduler cannot be reached or its workers cannot run smartshapes.
    """
    workers = _check_workers_argument(workers)
    sched = None if scheduler is None else os.fspath(scheduler)
    if sched is None and workers is None:
        raise BadInput("give --scheduler tcp://HOST:PORT (a running Dask cluster) or --workers N (a local one)")
    what = "--workers" if sched is None else "--scheduler local" if sched == "local" else "--scheduler"
    distributed = require_distributed(what)
    if sched is not None and sched != "local" and workers is not None:
        raise BadInput(
            f"--workers {workers} starts a local cluster; with --scheduler {sched} the cluster's own workers are used "
            "(drop --workers, or use --scheduler local --workers N)"
        )
    # Dask logs its life cycle at INFO: show it only when smartshapes itself logs INFO (smartshapes -v)
    dlog = logging.getLogger("distributed")
    old_level = dlog.level
    dlog.setLevel(logging.INFO if logging.getLogger("smartshapes").getEffectiveLevel() <= logging.INFO else logging.WARNING)
    cluster = client = None
    try:
        if sched is None or sched == "local":
            n = workers or (os.cpu_count() or 1)
            import dask

            # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers, which turns off glibc's dynamic mmap
            # threshold: every large NumPy temporary is then mmap'd and unmapped, and frame detection runs 1.5x slower
            env = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items() if k != "MALLOC_TRIM_THRESHOLD_"}
            try:
                # every socket on the loopback interface; the scheduler's HTTP server on a free port (not 8787)
                with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
                    cluster = distributed.LocalCluster(
                        n_workers=n,
                        threads_per_worker=int(threads_per_worker),
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address="127.0.0.1:0",
                        memory_limit=memory_limit,
                        silence_logs=dlog.level,
                    )
            except Exception as e:  # noqa: BLE001 - port clashes, spawn failures
                raise DaskError(f"could not start a local Dask cluster of {n} workers: {type(e).__name__}: {e}") from None
            client = distributed.Client(cluster)
        else:
            if sched.endswith(".json") and not Path(sched).is_file():
                raise BadInput(f"--scheduler {sched}: no such scheduler file (written by 'dask scheduler --scheduler-file {sched}')")
            if not sched.endswith(".json") and "://" not in sched and ":" not in sched:
                raise BadInput(f"--scheduler {sched!r}: expected tcp://HOST:PORT, a scheduler JSON file, or 'local'")
            try:
                if sched.endswith(".json"):
                    client = distributed.Client(scheduler_file=sched, timeout=f"{timeout}s")
                else:
                    client = distributed.Client(sched, timeout=f"{timeout}s")
            except Exception as e:  # noqa: BLE001 - OSError / TimeoutError / ValueError from comm
                raise DaskError(
                    f"cannot reach the Dask scheduler at {sched}: {type(e).__name__}: {e} (start one with 'dask scheduler' "
                    "and workers with 'dask worker ADDRESS', or use --workers N for a local cluster)"
                ) from None
        if check:
            check_workers(client, timeout=timeout)
        yield client
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        dlog.setLevel(old_level)


def worker_count(client) -> int:
    """Number of workers the scheduler currently knows."""
    return len(client.scheduler_info(n_workers=-1)["workers"]) if hasattr(client, "scheduler_info") else 1


# --- CLI glue ------------------------------------------------------------------------------------
def add_cluster_options(p, *, workers: bool = True) -> None:
    """Add ``--scheduler`` (and ``--workers`` unless the verb has its own) to an argparse parser."""
    from smartshapes import cli_types as ct

    g = p.add_argument_group('Dask (optional extra: pip install "smartshapes[dask]")')
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run on a Dask cluster: tcp://HOST:PORT of its scheduler, a scheduler JSON file, or 'local'",
    )
    if workers:
        g.add_argument("--workers", type=ct.workers(), default=None, metavar="N", help="run on a local Dask cluster of N worker processes")


def client_from_args(args, *, workers_mean_dask: bool = True):
    """The ``dask_client`` context for parsed CLI args, or a null context yielding None (local path).

    ``workers_mean_dask``: whether ``--workers`` alone starts a LocalCluster (worldbrush, parts);
    fluids' ``--workers`` keeps meaning process-pool size unless ``--scheduler`` is given.
    """
    sched = getattr(args, "scheduler", None)
    workers = getattr(args, "workers", None)
    if sched is None and (workers is None or not workers_mean_dask):
        return contextlib.nullcontext(None)
    return dask_client(sched, workers)
