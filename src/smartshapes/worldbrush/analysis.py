"""Measurements on worlds: PCF tables (the ``pcf`` verb) and the fidelity metrics of the benchmarks.

* :func:`pcf_table`: kernel PCF (translation and isotropic corrections) of a type, or of a type
  against another (``pcfcross``), in a rectangle of the world, on a regular r grid.
* :func:`pcf_mae`: mean absolute difference of two kernel PCFs over ``r in (r_lo, r_hi]`` -- the
  fidelity measure of the issue (exemplar against synthesis, 0.01 to 0.25 of the window).
* :func:`graph_distance_w1`: Wasserstein-1 distance between the nearest-graph distances of two
  point sets (the copper GCF check).
* :func:`pcf_errors` / :func:`paste_sweep`: the seed-stability measurement of issue 14 -- every
  within- and cross-type kernel PCF of a synthesis against the exemplar's (mean absolute error,
  and the largest value against the exemplar's largest), and the same over many seeds of a paste
  over ``scale`` times the exemplar's area (worst seed against the median seed).
* :func:`empty_quadrat_fraction`: the share of empty square quadrats (the blend check of issue 14).
* :func:`color_target_error`: how far a synthesis is from a color's own PCF descriptors (its
  targets: the pipette's histograms, or a blend's ICDF-interpolated ones), on their bins.
"""

from __future__ import annotations

import math

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush.descriptors import pcf_kernel, segment_distances

__all__ = [
    "pcf_table",
    "pcf_mae",
    "graph_distance_w1",
    "FIDELITY_R",
    "fidelity_radii",
    "type_pairs",
    "pcf_set",
    "pcf_errors",
    "paste_sweep",
    "empty_quadrat_fraction",
    "color_target_error",
]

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


# =============================================================================================
# Seed stability (issue 14)
# =============================================================================================


def fidelity_radii(window, *, lo: float = 0.01, hi: float = 0.25) -> np.ndarray:
    """The r values of :data:`FIDELITY_R` scaled to the smaller side of ``window`` and kept in (lo, hi] of it."""
    x0, x1, y0, y1 = window
    side = min(x1 - x0, y1 - y0)
    r = FIDELITY_R * side
    return r[(r > lo * side) & (r <= hi * side)]


def type_pairs(types) -> list[tuple[str, str]]:
    """Every (a, b) with b not higher than a: the within- and cross-type PCFs of a color (3.3.1.2)."""
    types = list(types)
    return [(a, b) for i, a in enumerate(types) for b in types[: i + 1]]


def pcf_set(xy_by_type: dict, window, r: np.ndarray, pairs) -> dict:
    """Kernel PCFs (translation correction) ``{(a, b): g (len(r),)}``; a pair with too few points reads NaN."""
    out = {}
    for a, b in pairs:
        A = np.asarray(xy_by_type.get(a, np.zeros((0, 2))))
        B = None if a == b else np.asarray(xy_by_type.get(b, np.zeros((0, 2))))
        if len(A) < (2 if B is None else 1) or (B is not None and len(B) < 1):
            out[(a, b)] = np.full(len(r), np.nan)
        else:
            out[(a, b)] = pcf_kernel(A, window, r, points_b=B)
    return out


def _by_type(world, types) -> dict:
    return {t: world.points(t) if t in world.types else np.zeros((0, 2)) for t in types}


def pcf_errors(g_ref: dict, g: dict) -> dict:
    """Per pair: mean |g - g_ref| and max(g) / max(g_ref); plus their mean and largest over the pairs.

    Returns ``{"pairs": {"a|b": {"mae", "max_ratio"}}, "mae": mean over pairs, "max_ratio": largest}``;
    a pair missing on either side (too few points) counts as an error of ``inf``.
    """
    per = {}
    for p, gr in g_ref.items():
        gs = g.get(p)
        if gs is None or not np.isfinite(gs).all() or not np.isfinite(gr).all():
            per[f"{p[0]}|{p[1]}"] = {"mae": math.inf, "max_ratio": math.inf}
            continue
        per[f"{p[0]}|{p[1]}"] = {"mae": float(np.mean(np.abs(gs - gr))), "max_ratio": float(gs.max() / max(gr.max(), 1e-12))}
    maes = [v["mae"] for v in per.values()]
    return {"pairs": per, "mae": float(np.mean(maes)) if maes else 0.0, "max_ratio": max([v["max_ratio"] for v in per.values()] + [0.0])}


def paste_sweep(
    exemplar, color, seeds, *, scale: float = 4.0, lo: float = 0.01, hi: float = 0.25, seed_base: int = 100, paste_kwargs: dict | None = None
) -> dict:
    """Paste ``color`` over ``scale`` times the exemplar's area once per seed; measure every PCF against the exemplar's.

    The exemplar is the world the color was learned from (its whole extent). Each seed ``s``
    paints an empty world of sides ``sqrt(scale)`` times the exemplar's with
    ``numpy.random.default_rng(seed_base + s)``; the kernel PCFs of every within- and cross-type
    pair of the color's types (:func:`type_pairs`) are compared with the exemplar's over
    ``r in (lo, hi]`` of the smaller side (:func:`fidelity_radii`, :func:`pcf_errors`).

    Returns
    -------
    dict
        ``per_seed``: list of {"seed", "mae", "max_ratio", "pairs", "counts"};
        ``mae_median``, ``mae_worst``, ``worst_over_median``, ``max_ratio`` (largest of any pair
        and seed), ``worst_seed``.
    """
    from smartshapes.worldbrush.tools import paste
    from smartshapes.worldbrush.world import World
    from smartshapes.worldbrush.zones import rect_zone

    x0, x1, y0, y1 = exemplar.extent
    k = math.sqrt(float(scale))
    W = (0.0, k * (x1 - x0), 0.0, k * (y1 - y0))
    r = fidelity_radii(exemplar.extent, lo=lo, hi=hi)
    types = [t for t in exemplar.types if t in color.types]
    pairs = type_pairs(types)
    g_ref = pcf_set(_by_type(exemplar, types), exemplar.extent, r, pairs)
    rows = []
    for s in seeds:
        out, _ = paste(
            World(W, list(exemplar.types), graphs=[]),
            color,
            rect_zone(W[0], W[2], W[1], W[3]),
            rng=np.random.default_rng(seed_base + int(s)),
            **(paste_kwargs or {}),
        )
        e = pcf_errors(g_ref, pcf_set(_by_type(out, types), W, r, pairs))
        rows.append({"seed": int(s), "mae": e["mae"], "max_ratio": e["max_ratio"], "pairs": e["pairs"], "counts": {t: out.count(t) for t in types}})
    maes = np.array([row["mae"] for row in rows])
    med = float(np.median(maes)) if len(maes) else math.nan
    worst = int(np.argmax(maes)) if len(maes) else -1
    return {
        "per_seed": rows,
        "mae_median": med,
        "mae_worst": float(maes.max()) if len(maes) else math.nan,
        "worst_over_median": float(maes.max() / med) if len(maes) and med > 0 else math.nan,
        "max_ratio": max([row["max_ratio"] for row in rows] + [0.0]),
        "worst_seed": rows[worst]["seed"] if rows else None,
        "pairs": [f"{a}|{b}" for a, b in pairs],
    }


def empty_quadrat_fraction(points, window, side: float) -> float:
    """Fraction of the square quadrats of side ``side`` tiling ``window`` that hold no point (partial ones dropped)."""
    x0, x1, y0, y1 = window
    nx, ny = int(math.floor((x1 - x0) / side + 1e-9)), int(math.floor((y1 - y0) / side + 1e-9))
    if nx < 1 or ny < 1:
        raise BadInput(f"quadrats of side {side} do not fit in the window {list(window)}")
    P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ix = np.floor((P[:, 0] - x0) / side).astype(np.int64)
    iy = np.floor((P[:, 1] - y0) / side).astype(np.int64)
    ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    occupied = np.zeros(nx * ny, dtype=bool)
    occupied[ix[ok] * ny + iy[ok]] = True
    return float(1.0 - occupied.mean())


def color_target_error(world, window, color) -> dict:
    """Mean |g - g_target| of a synthesis against each active PCF descriptor of ``color``, on its bins.

    The synthesis's histogram PCF (:func:`descriptors.pcf_histogram`, translation-corrected in
    the rectangle ``window``) and the target are both smoothed over the PCF kernel's half-width
    (Stoyan's ``0.15 / sqrt(lambda_b)``, an Epanechnikov average) before the mean over every bin,
    the hard core included. Returns ``{"pairs": {key: error}, "mean": mean over the keys}``.
    """
    from smartshapes.worldbrush.descriptors import PCF, pcf_histogram
    from smartshapes.worldbrush.synthesis import _smooth, kernel_half_bins
    from smartshapes.worldbrush.zones import rect_zone

    x0, x1, y0, y1 = window
    Z = rect_zone(x0, y0, x1, y1)
    out = {}
    for key in color.active:
        d = color.descriptors[key]
        if not isinstance(d, PCF):
            continue
        A = world.points(d.a) if d.a in world.types else np.zeros((0, 2))
        B = None if d.a == d.b else (world.points(d.b) if d.b in world.types else np.zeros((0, 2)))
        if len(A) < 2 or (B is not None and len(B) < 1):
            out[key] = math.inf
            continue
        g = pcf_histogram(A, Z, d.bin_width, d.n_bins, points_b=B).values
        half = kernel_half_bins(color.intensity[d.b], d.bin_width)
        nofreeze = np.zeros(d.n_bins, dtype=bool)
        out[key] = float(np.mean(np.abs(_smooth(g, half, nofreeze) - _smooth(np.asarray(d.values, dtype=np.float64), half, nofreeze))))
    return {"pairs": out, "mean": float(np.mean(list(out.values()))) if out else 0.0}
