"""Progress bars for work longer than a second (tqdm), silenced by ``quiet`` or a non-TTY test run."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")

__all__ = ["progress", "set_quiet"]

_quiet = False


def set_quiet(quiet: bool) -> None:
    """Turn every progress bar off (``smartshapes -q``) or back on."""
    global _quiet
    _quiet = bool(quiet)


def progress(iterable: Iterable[T], *, desc: str = "", total: int | None = None, enabled: bool = True, unit: str = "it") -> Iterator[T]:
    """Wrap ``iterable`` in a tqdm bar on stderr, unless disabled, quiet, or ``SMARTSHAPES_NO_PROGRESS`` is set."""
    if not enabled or _quiet or os.environ.get("SMARTSHAPES_NO_PROGRESS"):
        yield from iterable
        return
    from tqdm.auto import tqdm

    yield from tqdm(iterable, desc=desc, total=total, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)
