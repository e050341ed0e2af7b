"""Editor jobs: every browser event runs as a job on a worker thread, with a time budget and a Cancel.

A :class:`JobRunner` belongs to one editor session (one browser tab, or the shared session). It
runs the session's jobs one at a time, in the order the browser sent the events, on a worker
thread of its own, so a slow job never stalls viser's websocket loop or another session.

A job can be **cancelled** -- by the user (the shell's Cancel button, or Undo / Redo / a page
switch while it runs, see ``urgent`` in :meth:`JobRunner.submit`) or by its **time budget**
(:attr:`JobRunner.budget` seconds). Python cannot kill a thread, so cancelling

1. marks the job cancelled: from then on every document mutation and every scene or GUI update it
   tries raises :class:`JobCancelled` (see :func:`protected`), so it can change nothing any more;
2. raises :class:`JobCancelled` inside its thread (``PyThreadState_SetAsyncExc``), which stops it
   at the next Python bytecode -- a loop over brush dabs stops at the next dab; one long C call
   (a single shapely operation) finishes first;
3. hands the queue to a fresh worker thread at once, so the next event (the Undo the user
   pressed) runs immediately while the abandoned thread winds down. Workers are daemon threads:
   the process can always exit (SIGTERM included).

Jobs waiting behind a cancelled one are dropped (they were meant for the state that job would
have made); a job stopped by its budget lets the waiting ones run. Documents change only inside :func:`protected` sections, which a cancellation never
interrupts, so a document is always either before or after an edit, never half-way.

>>> runner = JobRunner(budget=5.0)
>>> runner.call(lambda: 6 * 7)
42
>>> runner.stop()
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import CancelledError, Future
from dataclasses import dataclass, field
from typing import Any

from smartshapes.errors import BadInput, EditorError

__all__ = ["JobRunner", "Job", "JobCancelled", "current_job", "check_cancelled", "protected", "DEFAULT_BUDGET"]

log = logging.getLogger("smartshapes.editor")

#: seconds an editor job may run before it is stopped (``smartshapes edit --job-timeout``)
DEFAULT_BUDGET = 120.0
#: a job running longer than this shows "Working: ..." and the Cancel button
BUSY_AFTER = 0.4


class JobCancelled(BaseException):
    """Raised inside a cancelled job (a BaseException, so ``except Exception`` does not swallow it)."""


@dataclass
class Job:
    """One queued or running call: ``fn(*args)``, its label (for the status line) and its future."""

    fn: Callable[..., Any]
    args: tuple
    label: str
    client_id: int | None
    future: Future
    report_errors: bool = True
    coalesce: str | None = None
    preempted: "Job | None" = None  #: the job this urgent one stopped
    started: float | None = None
    thread: int | None = None
    cancelled: bool = False
    reason: str = ""
    _protect: int = 0
    _in_fn: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @property
    def elapsed(self) -> float:
        return 0.0 if self.started is None else time.monotonic() - self.started


_local = threading.local()


def current_job() -> Job | None:
    """The job the calling thread runs (None outside jobs: scripts, tests, viser's loop)."""
    return getattr(_local, "job", None)


def check_cancelled() -> None:
    """Raise :class:`JobCancelled` if the calling thread's job was cancelled."""
    job = current_job()
    if job is not None and job.cancelled:
        raise JobCancelled(job.reason)


@contextlib.contextmanager
def protected() -> Iterator[None]:
    """A section a cancellation never interrupts (a document mutation, a scene update).

    Entering it in a cancelled job raises :class:`JobCancelled`; while a job is inside it, a
    cancellation marks the job but raises nothing in its thread (the job then stops at the next
    :func:`protected` or :func:`check_cancelled`).
    """
    job = current_job()
    if job is None:
        yield
        return
    with job._lock:
        if job.cancelled:
            raise JobCancelled(job.reason)
        job._protect += 1
    try:
        yield
    finally:
        with job._lock:
            job._protect -= 1


def _raise_in_thread(thread_id: int) -> None:
    """Ask the interpreter to raise JobCancelled in thread ``thread_id`` at its next bytecode."""
    n = ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), ctypes.py_object(JobCancelled))
    if n > 1:  # never happens for a real thread id; undo it as the CPython docs ask
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), None)


class JobRunner:
    """Runs one session's jobs in order on a worker thread; cancellable, with a time budget.

    Parameters
    ----------
    budget : float
        Seconds a job may run before it is cancelled (> 0; ``inf`` for none).
    on_error : callable, optional
        ``on_error(exc, job)`` for an exception a job raised (the editor shows it).
    on_busy : callable, optional
        ``on_busy(job)`` when a job has run :data:`BUSY_AFTER` seconds and then about once a
        second while it runs, and ``on_busy(None)`` when the runner is idle again.
    on_cancel : callable, optional
        ``on_cancel(job)`` after a job was cancelled (the editor says so and redraws).
    name : str
        Prefix of the worker threads' names.
    """

    def __init__(
        self,
        budget: float = DEFAULT_BUDGET,
        *,
        on_error: Callable[[BaseException, Job], None] | None = None,
        on_busy: Callable[[Job | None], None] | None = None,
        on_cancel: Callable[[Job], None] | None = None,
        name: str = "smartshapes-editor",
    ):
        if not (isinstance(budget, (int, float)) and budget > 0):
            raise BadInput(f"job time budget must be a positive number of seconds, got {budget!r}")
        self.budget = float(budget)
        self.on_error, self.on_busy, self.on_cancel = on_error, on_busy, on_cancel
        self.name = name
        self._cv = threading.Condition()
        self._queue: deque[Job] = deque()
        self._running: Job | None = None
        self._generation = 0
        self._stopped = False
        self._busy_shown = False
        self.coalesced = 0  #: how many waiting jobs were replaced by newer ones (drag updates)
        self.last_cancel: tuple[Job, float] | None = None  #: the last cancelled job and when
        self._just_cancelled: Job | None = None
        self._threads = 0
        self._worker_ids: set[int] = set()
        self._spawn()
        self._watchdog = threading.Thread(target=self._watch, name=f"{name}-watchdog", daemon=True)
        self._watchdog.start()

    # --- submitting ---------------------------------------------------------------------------
    def submit(
        self,
        fn: Callable[..., Any],
        *args: Any,
        label: str = "",
        client_id: int | None = None,
        urgent: bool = False,
        report_errors: bool = True,
        coalesce: str | None = None,
    ) -> Future:
        """Queue ``fn(*args)``; returns its future (result, or None when it raised and was reported).

        ``urgent`` jobs (Cancel, Undo, Redo, a page switch) first cancel the running job and
        drop the waiting ones, so they run at once. With ``report_errors=False`` the future
        carries the exception instead (for :meth:`call`). A job with a ``coalesce`` key replaces
        the last waiting job if it has the same key (drag updates: only the newest position
        matters while the editor is still drawing the previous one).
        """
        job = Job(fn, args, label or getattr(fn, "__name__", "job"), client_id, Future(), report_errors, coalesce)
        cancelled = None
        try:
            with self._cv:
                return self._enqueue(job, urgent, coalesce)
        finally:
            cancelled, self._just_cancelled = self._just_cancelled, None
            if cancelled is not None and self.on_cancel is not None:
                self._safe(self.on_cancel, cancelled)

    def _enqueue(self, job: Job, urgent: bool, coalesce: str | None) -> Future:
        fn, args = job.fn, job.args
        if self._stopped:
            raise EditorError("the editor session has stopped")
        if urgent and (self._running is not None or self._queue):
            job.preempted = self._cancel_locked("stopped by " + job.label)
        if coalesce is not None and self._queue and self._queue[-1].coalesce == coalesce and self._queue[-1].fn == fn:
            last = self._queue[-1]
            last.args = args
            self.coalesced += 1
            return last.future
        self._queue.append(job)
        self._cv.notify_all()
        return job.future

    def call(self, fn: Callable[..., Any], *args: Any, timeout: float | None = 60.0, label: str = "", urgent: bool = False) -> Any:
        """Run ``fn(*args)`` as a job and wait for it; its exception is raised here (not reported).

        Called from inside a job of this runner, ``fn`` runs at once (no queueing).
        """
        if threading.get_ident() in self._worker_ids and current_job() is not None:
            return fn(*args)
        fut = self.submit(fn, *args, label=label, urgent=urgent, report_errors=False)
        try:
            return fut.result(timeout=timeout)
        except (CancelledError, JobCancelled):
            raise EditorError(f"{label or getattr(fn, '__name__', 'the job')} was cancelled") from None

    def wait_idle(self, timeout: float = 60.0) -> None:
        """Block until every job queued so far has finished (or was dropped)."""
        if threading.get_ident() in self._worker_ids:
            return
        deadline = time.monotonic() + timeout
        with self._cv:
            while self._running is not None or self._queue:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise EditorError(f"the editor is still busy after {timeout:.0f} s ({self._running.label if self._running else 'queued jobs'})")
                self._cv.wait(min(left, 0.1))

    # --- cancelling ---------------------------------------------------------------------------
    @property
    def running(self) -> Job | None:
        """The job running now (None when idle)."""
        return self._running

    @property
    def busy(self) -> bool:
        with self._cv:
            return self._running is not None or bool(self._queue)

    def cancel(self, reason: str = "cancelled") -> Job | None:
        """Cancel the running job and drop the waiting ones; returns the cancelled job (or None)."""
        try:
            with self._cv:
                return self._cancel_locked(reason)
        finally:
            cancelled, self._just_cancelled = self._just_cancelled, None
            if cancelled is not None and self.on_cancel is not None:
                self._safe(self.on_cancel, cancelled)

    def _cancel_locked(self, reason: str, *, drop_queue: bool = True) -> Job | None:
        if drop_queue:
            for waiting in self._queue:
                waiting.future.cancel()
            self._queue.clear()
        job = self._running
        if job is None:
            return None
        with job._lock:
            job.cancelled, job.reason = True, reason
            if job._protect == 0 and job._in_fn and job.thread is not None:
                _raise_in_thread(job.thread)
        # the worker running it is abandoned: a fresh one takes the queue now
        self._running = None
        self._generation += 1
        self._spawn()
        if not job.future.done():
            job.future.cancel() if not job.future.running() else job.future.set_exception(JobCancelled(reason))
        self._cv.notify_all()
        self._just_cancelled = job  # told to on_cancel once the lock is released
        self.last_cancel = (job, time.monotonic())
        return job

    def stop(self) -> None:
        """Cancel everything and let the workers go (never waits for a running job)."""
        with self._cv:
            self._cancel_locked("the editor is stopping")
            self._just_cancelled = None  # nobody to tell
            self._stopped = True
            self._cv.notify_all()

    # --- the workers --------------------------------------------------------------------------
    def _spawn(self) -> None:
        self._threads += 1
        t = threading.Thread(target=self._work, args=(self._generation,), name=f"{self.name}-{self._threads}", daemon=True)
        t.start()

    @staticmethod
    def current() -> "JobRunner | None":
        """The runner whose worker is the calling thread (None elsewhere)."""
        return getattr(_local, "runner", None)

    def _work(self, generation: int) -> None:
        me = threading.get_ident()
        self._worker_ids.add(me)
        _local.runner = self
        try:
            while True:
                with self._cv:
                    while not self._stopped and generation == self._generation and not self._queue:
                        self._cv.wait()
                    if self._stopped or generation != self._generation:
                        return
                    job = self._queue.popleft()
                    if not job.future.set_running_or_notify_cancel():
                        continue
                    job.started, job.thread = time.monotonic(), me
                    self._running = job
                _local.job = job
                result, error = None, None
                try:
                    try:
                        with job._lock:
                            job._in_fn = True
                        result = job.fn(*job.args)
                    finally:
                        with job._lock:
                            job._in_fn = False
                except JobCancelled:
                    pass
                except BaseException as exc:  # noqa: BLE001 (reported, never kills the worker)
                    error = exc
                _local.job = None
                with self._cv:
                    if job.cancelled or generation != self._generation:
                        return  # abandoned: a fresh worker already took over
                    self._running = None
                    self._cv.notify_all()
                if error is not None and job.report_errors:
                    if self.on_error is not None:
                        self._safe(self.on_error, error, job)
                    job.future.set_result(None)
                elif error is not None:
                    job.future.set_exception(error)
                else:
                    job.future.set_result(result)
        finally:
            self._worker_ids.discard(me)

    def _watch(self) -> None:
        last_shown = 0.0
        while True:
            time.sleep(0.1)
            with self._cv:
                if self._stopped:
                    return
                job = self._running
                over = job is not None and job.elapsed > self.budget
                if over:
                    self._cancel_locked(f"took longer than its {self.budget:g} s budget", drop_queue=False)
            cancelled, self._just_cancelled = self._just_cancelled, None
            if cancelled is not None and self.on_cancel is not None:
                self._safe(self.on_cancel, cancelled)
            if self.on_busy is None or over:
                continue
            now = time.monotonic()
            if job is not None and job.elapsed >= BUSY_AFTER and (not self._busy_shown or now - last_shown >= 1.0):
                self._busy_shown, last_shown = True, now
                self._safe(self.on_busy, job)
            elif job is None and self._busy_shown and not self._queue:
                self._busy_shown = False
                self._safe(self.on_busy, None)

    @staticmethod
    def _safe(fn: Callable[..., Any], *args: Any) -> None:
        try:
            fn(*args)
        except BaseException:  # noqa: BLE001 (a callback must never kill the runner's threads)
            log.exception("editor job callback %r failed", fn)
