"""Fault injection for the Dask tests: objects that kill the worker process that uses them, once.

Each holds the path of a marker file and the pid of the test process. In another process (a Dask
worker) where the marker does not exist yet, using the object creates the marker and sends
SIGKILL to its own process: the worker dies mid-task, its nanny starts a new one, the scheduler
re-runs the task elsewhere, and this time the marker exists, so the task completes.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

from smartshapes.core.sequence import MeshSequence


def kill_once(marker: str, owner_pid: int) -> None:
    if os.getpid() == owner_pid or Path(marker).exists():
        return
    Path(marker).write_text(str(os.getpid()))
    os.kill(os.getpid(), signal.SIGKILL)


class KillOnceSequence(MeshSequence):
    """A MeshSequence whose frame ``kill_at`` kills the worker that loads it first."""

    def __init__(self, source, *, marker, kill_at: int, **kw):
        super().__init__(source, **kw)
        self.marker, self.kill_at, self.owner = str(marker), int(kill_at), os.getpid()

    def __getitem__(self, i):
        if isinstance(i, int) and i == self.kill_at:
            kill_once(self.marker, self.owner)
        return super().__getitem__(i)


class KillOnceAttributes(dict):
    """A color's attribute table that kills the worker unpickling it at its ``after``-th task."""

    _seen = 0  # per process

    def __init__(self, data, *, marker, after: int):
        super().__init__(data)
        self.marker, self.after, self.owner = str(marker), int(after), os.getpid()

    def __reduce__(self):
        return (_rebuild_attributes, (dict(self), self.marker, self.after, self.owner))


def _rebuild_attributes(data, marker, after, owner):
    KillOnceAttributes._seen += 1
    if KillOnceAttributes._seen >= after:
        kill_once(marker, owner)
    obj = KillOnceAttributes(data, marker=marker, after=after)
    obj.owner = owner
    return obj
