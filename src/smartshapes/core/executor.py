"""Independent tasks of a tool on a ``concurrent.futures.Executor``, or here one after the other.

The tools whose work splits into independent pieces take an ``executor=`` argument: the tiled
Worldbrush paste (:mod:`smartshapes.worldbrush.tiling`, one task per tile of a phase), fluids'
feature extraction (:func:`smartshapes.fluids.extract_features`, one task per group of frames) and
parts' batch variation (:func:`smartshapes.parts.batch.vary_many`, one task per pair). Any
:class:`concurrent.futures.Executor` fits: a ``ProcessPoolExecutor``, a ``ThreadPoolExecutor``,
Dask's ``client.get_executor()`` or :class:`smartshapes.distributed.DaskExecutor`; ``None`` runs
the tasks in this process, in order.

The contract that makes every executor give the same result, bit for bit, as ``None``:

* a task is an importable top-level function (a process pool or Dask pickles it by reference),
  pure: its result depends on its arguments only (a generator it needs is seeded from them), so a
  task re-run after its worker died gives the same result;
* :func:`run_tasks` yields ``(index, result)`` in completion order, and the tool assembles the
  results in index order.

An executor may offer more (duck-typed; :class:`~smartshapes.distributed.DaskExecutor` does), which
the functions below use when it is there and do without otherwise:

* ``max_workers``: how many tasks run at once (:func:`worker_count`);
* ``share(value)``: a context manager yielding a handle that stands for ``value`` in task arguments,
  sent to the workers once instead of with every task (:func:`shared`);
* ``run_on_workers(fn, *args)``: ``{worker: fn(*args)}`` on every worker (:func:`on_every_worker`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import queue
from collections.abc import Callable, Iterable, Iterator, Sized
from typing import Any, ContextManager

from smartshapes.core.progress import progress

__all__ = ["run_tasks", "worker_count", "shared", "on_every_worker"]


def worker_count(executor: cf.Executor | None) -> int:
    """How many tasks ``executor`` runs at once: its ``max_workers`` (a pool's size, a Dask cluster's
    workers), else the CPU count; 1 for ``None`` (this process)."""
    if executor is None:
        return 1
    for name in ("max_workers", "_max_workers"):  # ours and Dask's; the standard pools keep it private
        n = getattr(executor, name, None)
        if isinstance(n, int) and not isinstance(n, bool) and n >= 1:
            return n
    return os.cpu_count() or 1


def shared(executor: cf.Executor | None, value: Any) -> ContextManager[Any]:
    """``with shared(executor, value) as v``: ``v`` stands for ``value`` in the arguments of tasks.

    An executor with a ``share`` method (Dask) sends ``value`` to its workers once, and ``v`` is a
    handle the workers resolve; any other executor (and ``None``) gets ``value`` itself, pickled with
    each task that takes it.
    """
    share = getattr(executor, "share", None)
    if share is None:
        return contextlib.nullcontext(value)
    return share(value)  # type: ignore[no-any-return]


def on_every_worker(executor: cf.Executor | None, fn: Callable[..., Any], *args: Any) -> dict[str, Any]:
    """``{worker: fn(*args)}``: on every worker of an executor that can say (``run_on_workers``), else
    as one task (a pool's workers share this machine: one of them answers for all)."""
    if executor is None:
        return {"local": fn(*args)}
    run = getattr(executor, "run_on_workers", None)
    if run is not None:
        return dict(run(fn, *args))
    return {"pool": executor.submit(fn, *args).result()}


def run_tasks(
    executor: cf.Executor | None,
    fn: Callable[..., Any],
    items: Iterable[tuple[Any, ...]],
    *,
    total: int | None = None,
    max_pending: int | None = None,
    desc: str = "tasks",
    show_progress: bool = True,
    unit: str = "task",
    weights: list[int] | None = None,
) -> Iterator[tuple[int, Any]]:
    """``fn(*args)`` for every ``args`` of ``items``, yielding ``(i, result)`` as the tasks complete.

    Parameters
    ----------
    executor : concurrent.futures.Executor or None
        None calls ``fn`` here, item after item (yielded in item order).
    fn : callable
        An importable top-level function, pure (module docstring).
    items : iterable of argument tuples
        Consumed lazily: with ``max_pending`` at most that many tasks are in flight, so items that
        carry data (frames shipped to workers) are produced only as workers free up.
    total : int, optional
        Number of items, for the progress bar (default ``len(items)`` when it has one).
    max_pending : int, optional
        Cap on submitted but not yet collected tasks (default: everything submitted at once).
    desc, show_progress, unit : the progress bar (one tick per completed task).
    weights : list of int, optional
        How many ``unit`` each item counts for on the bar (the frames of a task); default 1 each.

    The first exception a task raises (a SmartShapesError keeps its type) cancels the tasks not
    started yet and is raised here.
    """
    if total is None and isinstance(items, Sized):
        total = len(items)
    if weights is not None:
        total = int(sum(weights))
    bar = iter(progress(iter(int, 1), desc=desc, total=total, enabled=show_progress, unit=unit))  # ticked by hand

    def tick(i: int) -> None:
        for _ in range(int(weights[i]) if weights is not None else 1):
            next(bar, None)

    try:
        if executor is None:
            for i, args in enumerate(items):
                res = fn(*args)
                tick(i)
                yield i, res
            return
        source = iter(enumerate(items))
        index: dict[cf.Future[Any], int] = {}
        finished: queue.SimpleQueue[cf.Future[Any]] = queue.SimpleQueue()  # fed by the futures' callbacks

        def submit_next() -> bool:
            try:
                i, args = next(source)
            except StopIteration:
                return False
            fut = executor.submit(fn, *args)
            index[fut] = i
            fut.add_done_callback(finished.put)
            return True

        try:
            while (max_pending is None or len(index) < max_pending) and submit_next():
                pass
            while index:
                fut = finished.get()
                i = index.pop(fut)
                res = fut.result()  # raises the task's exception
                submit_next()
                tick(i)
                yield i, res
        finally:
            for fut in index:  # after an error, or when the caller stops early
                fut.cancel()
    finally:
        close = getattr(bar, "close", None)
        if close is not None:
            close()
