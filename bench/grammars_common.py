"""Timing shared by the grammars benchmarks: a drag of sculpt updates against the naive deformation."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from smartshapes.grammars import deform


def time_drag(g, obj, drag: Sequence, *, between: Callable[[], None] | None = None) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds of each update of ``drag`` applied in place to ``obj`` (after one warm-up on a copy).

    ``between`` (optional) is called before and after each update, outside the timing (e.g. to
    count merged elements).
    """
    deform(g, obj.copy(), drag[0], inplace=True, measure=False)
    ts, cs = [], []
    for d in drag:
        if between is not None:
            between()
        c0, t0 = time.process_time(), time.perf_counter()
        deform(g, obj, d, inplace=True, measure=False)
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
        if between is not None:
            between()
    return ts, cs


def naive_ms(drag: Sequence, V: np.ndarray) -> float:
    """Median milliseconds of the naive per-vertex deformation of each edit of ``drag`` on mesh vertices ``V``."""
    tb = []
    for d in drag:
        t0 = time.perf_counter()
        d(V)
        tb.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(tb))
