"""Measurements on worlds: PCF tables (the ``pcf`` verb) and the fidelity metrics of the benchmarks.

* :func:`pcf_table`: kernel PCF (translation and isotropic corrections) of a type, or of a type
  against another (``pcfcross``), in a rectangle of the world, on a regular r grid.
* :func:`pcf_mae`: mean absolute difference of two kernel PCFs over ``r in (r_lo, r_hi]`` -- the
  fidelity measure of the issue (exemplar against synthesis, 0.01 to 0.25 of the window).
* :func:`graph_distance_w1`: Wasserstein-1 distance between the nearest-graph distances of two
  point sets (the copper GCF check).
"""

from __future__ import annotations

import math

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush.descriptors import pcf_kernel, segment_distances

__all__ = ["pcf_table", "pcf_mae", "graph_distance_w1", "FIDELITY_R"]

#: the r grid of the fidelity metric, in units of the window's smaller side: 256 steps of 1/1024
FIDELITY_R = np.arange(1, 257) / 1024.0


def pcf_table(world, a: str, *, b: str | None = None, zone=None, rmax: float | None = None, n: int = 257) -> dict[str, np.ndarray]:
    """Kernel PCF columns ``r, g_translate, g_iso`` of type ``a`` (against ``b``) inside a rectangle.

    ``zone`` defaults to the world's extent (it must be a rectangle); ``rmax`` to a quarter of its
    smaller side; ``r`` runs from 0 to ``rmax`` in ``n`` steps (row 0 is NaN/inf, as spatstat's).
    """
    from smartshapes.worldbrush.zones import rect_zone

    if zone is None:
        x0, x1, y0, y1 = world.extent
        zone = rect_zone(x0, y0, x1, y1)
    if zone.rect is None:
        raise BadInput("the pcf verb measures inside a rectangle X0,Y0,X1,Y1")
    x0, y0, x1, y1 = zone.rect
    if not zone.within_extent(world.extent):
        raise BadInput(f"the zone {[x0, y0, x1, y1]} is not inside the world extent {list(world.extent)}")
    if rmax is None:
        rmax = 0.25 * min(x1 - x0, y1 - y0)
    rmax = float(rmax)
    if not (rmax > 0 and math.isfinite(rmax)):
        raise BadInput(f"--rmax must be a positive distance, got {rmax}")
    if not isinstance(n, (int, np.integer)) or n < 2:
        raise BadInput(f"the r grid needs at least 2 values, got {n!r}")
    inside = zone.contains(world.xy)
    A = world.xy[inside & world.mask(a)]
    B = None if b is None or b == a else world.xy[inside & world.mask(b)]
    need = 2 if B is None else 1
    if len(A) < need or (B is not None and len(B) < 1):
        raise BadInput(f"type {a!r}{'' if B is None else ' and ' + repr(b)} need more elements in the zone to estimate a PCF ({len(A)} found)")
    r = np.linspace(0.0, rmax, n)
    W = (x0, x1, y0, y1)
    return {
        "r": r,
        "g_translate": pcf_kernel(A, W, r, points_b=B, correction="translate"),
        "g_iso": pcf_kernel(A, W, r, points_b=B, correction="isotropic"),
    }


def pcf_mae(g_ref: np.ndarray, g: np.ndarray, r: np.ndarray, *, lo: float, hi: float) -> float:
    """Mean |g - g_ref| over the grid values with ``lo < r <= hi``."""
    r = np.asarray(r)
    sel = (r > lo) & (r <= hi)
    if not sel.any():
        raise BadInput(f"no r value in ({lo}, {hi}]")
    return float(np.mean(np.abs(np.asarray(g)[sel] - np.asarray(g_ref)[sel])))


def graph_distance_w1(points_a, points_b, segments) -> float:
    """Wasserstein-1 distance between the nearest-segment distance distributions of two point sets."""
    from scipy.stats import wasserstein_distance

    da = segment_distances(points_a, segments)
    db = segment_distances(points_b, segments)
    if len(da) == 0 or len(db) == 0:
        raise BadInput("graph_distance_w1 needs points on both sides")
    return float(wasserstein_distance(da, db))
