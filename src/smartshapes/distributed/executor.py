"""A Dask cluster as a ``concurrent.futures.Executor``: what the tools' ``executor=`` takes.

:func:`get_executor` connects to a running cluster or starts a local one (:func:`~.cluster.dask_client`)
and yields a :class:`DaskExecutor` on it; the tools (the tiled paste, fluids' extraction, parts'
batch variation) run their tasks on it as on any executor (:mod:`smartshapes.core.executor`), and
give the same results as without one. Dask's own ``client.get_executor()`` fits the tools too;
:class:`DaskExecutor` adds what they use when it is there:

* ``max_workers``: the workers the scheduler knows (for the tasks' granularity);
* ``share(value)``: ``value`` sent to the cluster once (a task result every task that names it
  shares) instead of with every task: a world's maps, a color's model, a sequence's file list;
* ``run_on_workers(fn, *args)``: ``client.run`` (can every worker read the input files?);
* tasks submitted ``pure=False`` (a task is never merged with an equal one), their results released
  on the cluster as soon as this process holds them, and a task that killed every worker it ran on
  raised as a :class:`~.cluster.DaskError` that says what probably happened.

A task whose worker dies (killed, out of memory) is re-run by the scheduler on another worker; the
tools' tasks are pure functions of their arguments, so the re-run gives the same result.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import itertools
import os
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from smartshapes.core.executor import run_tasks as _run_tasks
from smartshapes.distributed.cluster import DaskError, dask_available, dask_client, require_distributed, worker_count

__all__ = ["DaskExecutor", "get_executor", "executor_from_args", "run_tasks"]


def _identity(x: Any) -> Any:
    return x


def _dask_error(e: BaseException, desc: str) -> BaseException:
    """A KilledWorker as a DaskError that says what to do; any other exception as it is."""
    import distributed

    killed = getattr(distributed.scheduler, "KilledWorker", None)
    if killed is not None and isinstance(e, killed):
        return DaskError(
            f"{desc}: the workers running one task died too many times ({e}); they were probably killed for "
            "using too much memory: give the workers more memory or split the work finer"
        )
    return e


class DaskExecutor(cf.Executor):
    """A ``concurrent.futures.Executor`` whose tasks run on the workers of a ``distributed.Client``.

    Parameters
    ----------
    client : distributed.Client
        Not owned: :meth:`shutdown` waits for (or cancels) this executor's tasks and leaves the
        client open (:func:`get_executor` closes the client it made).
    key : str, optional
        Task key prefix: tasks are ``"{key}-{n}"`` (default: Dask's, the function name and a uuid).
    """

    def __init__(self, client: Any, *, key: str | None = None):
        require_distributed("a Dask executor")
        self.client = client
        self._key = key
        self._count = itertools.count()
        self._live: set[Any] = set()
        self._lock = threading.Lock()
        self._shutdown = False

    def __repr__(self) -> str:
        return f"DaskExecutor({getattr(self.client.scheduler, 'address', self.client)!s})"

    @property
    def max_workers(self) -> int:
        """Workers the scheduler currently knows (at least 1)."""
        return max(1, worker_count(self.client))

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        """``fn(*args, **kwargs)`` as a Dask task; Dask futures among the arguments are resolved on the worker."""
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        opts: dict[str, Any] = {"pure": False}
        if self._key is not None:
            opts["key"] = f"{self._key}-{next(self._count)}"
        task = self.client.submit(fn, *args, **opts, **kwargs)
        desc = getattr(fn, "__name__", "task")
        out: cf.Future[Any] = cf.Future()
        with self._lock:
            self._live.add(task)

        def on_cancel(f: cf.Future[Any]) -> None:
            if f.cancelled():
                task.cancel()

        def transfer(t: Any) -> None:  # in Dask's callback thread, when the task finished, failed or was cancelled
            with self._lock:
                self._live.discard(t)
            if not out.set_running_or_notify_cancel():
                return
            try:
                res = t.result()
            except BaseException as e:  # noqa: BLE001 - handed to the caller through the future
                out.set_exception(_dask_error(e, desc))
            else:
                out.set_result(res)
            finally:
                t.release()  # the result lives here now, not on the cluster

        out.add_done_callback(on_cancel)
        task.add_done_callback(transfer)
        return out

    @contextlib.contextmanager
    def share(self, value: Any) -> Iterator[Any]:
        """A handle for ``value`` in task arguments: sent to the cluster once, released on exit."""
        fut = self.client.submit(_identity, value, pure=False)
        try:
            yield fut
        finally:
            fut.release()

    def run_on_workers(self, fn: Callable[..., Any], *args: Any) -> dict[str, Any]:
        """``{worker address: fn(*args)}`` on every worker (``client.run``)."""
        return dict(self.client.run(fn, *args))

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True
        with self._lock:
            live = list(self._live)
        if cancel_futures and live:
            self.client.cancel(live)
        elif wait and live:
            import distributed

            distributed.wait(live)


@contextlib.contextmanager
def get_executor(
    scheduler: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    *,
    fallback: bool = False,
    **client_options: Any,
) -> Iterator[cf.Executor]:
    """``with get_executor("tcp://HOST:PORT") as ex`` (or ``workers=N``): an executor on a Dask cluster.

    ``scheduler`` and ``workers`` are those of :func:`~.cluster.dask_client` (a running cluster by
    address or scheduler file, or a LocalCluster of N worker processes on 127.0.0.1), as are
    ``client_options``; the client and any cluster started are closed on exit.

    ``fallback=True``: without Dask installed, ``workers=N`` (no scheduler) yields a
    ``ProcessPoolExecutor`` of N processes instead of raising :class:`~.cluster.DaskNotInstalled`
    (the tools give the same results on it).
    """
    if fallback and scheduler is None and workers is not None and not dask_available():
        from smartshapes.distributed.cluster import _check_workers_argument

        with cf.ProcessPoolExecutor(max_workers=_check_workers_argument(workers)) as pool:
            yield pool
        return
    with dask_client(scheduler, workers, **client_options) as client, DaskExecutor(client) as ex:
        yield ex


def executor_from_args(args: Any, *, workers_mean_dask: bool = True) -> contextlib.AbstractContextManager[cf.Executor | None]:
    """The :func:`get_executor` context for parsed CLI args (``--scheduler``, ``--workers``), or a null
    context yielding None (the tool runs in this process).

    ``workers_mean_dask``: whether ``--workers`` alone starts a LocalCluster (worldbrush, parts);
    fluids' ``--workers`` keeps meaning its process-pool size unless ``--scheduler`` is given.
    """
    sched = getattr(args, "scheduler", None)
    workers = getattr(args, "workers", None)
    if sched is None and (workers is None or not workers_mean_dask):
        return contextlib.nullcontext(None)
    return get_executor(sched, workers)


def run_tasks(
    client: Any,
    fn: Callable[..., Any],
    items: Iterable[tuple[Any, ...]],
    *,
    total: int | None = None,
    max_pending: int | None = None,
    desc: str = "dask",
    show_progress: bool = True,
    unit: str = "task",
    key: str | None = None,
    weights: list[int] | None = None,
) -> Iterator[tuple[int, Any]]:
    """:func:`smartshapes.core.executor.run_tasks` on a ``distributed.Client``: ``(i, fn(*items[i]))`` as tasks complete.

    ``key`` is the task key prefix (tasks ``"{key}-{n}"``, default unique per call); the other
    parameters are those of the core function. The first exception cancels the tasks still pending
    and is raised (a task that killed every worker it ran on as a :class:`~.cluster.DaskError`).
    """
    import uuid

    key = key or f"smartshapes-{getattr(fn, '__name__', 'task')}-{uuid.uuid4().hex[:8]}"
    ex = DaskExecutor(client, key=key)
    try:
        yield from _run_tasks(ex, fn, items, total=total, max_pending=max_pending, desc=desc, show_progress=show_progress, unit=unit, weights=weights)
    finally:
        ex.shutdown(wait=False, cancel_futures=True)
