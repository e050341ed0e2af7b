"""Benchmark of the Worldbrush tools at interactive sizes (pipette, brush dab, paste, calibration).

Run: ``PYTHONPATH=src python bench/worldbrush_tools.py``

The color is learned from the real ``cells`` pattern (shared/data/points; skipped if missing,
then a synthetic hard-core pattern is used) and calibrated; then:

* ``paste_s``: paste of ~10k elements (a square of 10^4 / lambda); baseline: the same proposals
  with the acceptance ratio summed over all elements in NumPy, timed on 2000 proposals and
  scaled to the same count (it would take minutes);
* ``pipette_s``: pipette (every PCF histogram) of the 10k-element result; baseline: the same
  histogram from all n^2 / 2 pair distances with ``scipy.spatial.distance.pdist``;
* ``brush_dab_ms``: one brush dab adding ~300 elements into the 10k world (the influence is the
  world around it); baseline: NumPy brute-force ratio, scaled as above;
* ``calibrate_s``: the one-off calibration of the color's interactions (not part of painting).

Targets: pipette on 10k under 0.2 s, a ~300-element dab under 100 ms, a 10k paste under 2 s.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from smartshapes.worldbrush import World, brush, paste, pipette, rect_zone  # noqa: E402
from smartshapes.worldbrush.descriptors import pcf_histogram  # noqa: E402


def line(name, **kv):
    parts = []
    for k, v in kv.items():
        if isinstance(v, float):
            v = f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        parts.append(f"{k}={v}")
    print(name, " ".join(parts), flush=True)


def exemplar() -> tuple[World, str]:
    shared = Path(os.environ.get("SMARTSHAPES_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    if shared.name == "data":
        shared = shared.parent
    p = shared / "data" / "points" / "cells.csv"
    if p.exists():
        from smartshapes.worldbrush import load_world

        return load_world(p), "cells"
    rng = np.random.default_rng(0)
    pts = []
    while len(pts) < 42:  # simple sequential inhibition, hard core 0.08
        q = rng.random(2)
        if all(np.hypot(*(q - p)) > 0.08 for p in pts):
            pts.append(q)
    return World((0, 1, 0, 1), ["point"], np.array(pts), np.zeros(42, int)), "synthetic hard core"


def brute_ratio_cost(X: np.ndarray, model, n_steps: int, rng) -> float:
    """Seconds per proposal of the birth-death pair with the ratio summed over all of X in NumPy."""
    w, h = model.per_type["point"].pairs["point"]
    with np.errstate(divide="ignore"):
        logH = np.log(h)
    B = len(h)
    ext = X.min(axis=0), X.max(axis=0)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        i = rng.integers(len(X))
        v = ext[0] + rng.random(2) * (ext[1] - ext[0])
        tot = []
        for q in (v, X[i]):
            d = np.sqrt(((X - q) ** 2).sum(axis=1))
            k = (d / w).astype(np.int64)
            ok = k < B
            ok[i] = False
            tot.append(logH[k[ok]].sum())
        if tot[0] >= tot[1] or rng.random() < math.exp(tot[0] - tot[1]):
            X[i] = v
    return (time.perf_counter() - t0) / n_steps


def main() -> None:
    ex, source = exemplar()
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = ex.extent
    t0 = time.perf_counter()
    color = pipette(ex, rect_zone(x0, y0, x1, y1), "cells").calibrated(rng=rng)
    line("calibrate_s", exemplar=source, types=1, ours=time.perf_counter() - t0)
    lam = color.intensity["point"]
    side = math.sqrt(10_000 / lam)
    world = World((0, side, 0, side + 4), ["point"])
    paste(world, color, rect_zone(0, 0, 1, 1), rng=rng)  # compile / load the kernels
    best = math.inf
    for rep in range(3):
        t0 = time.perf_counter()
        big, rep_ = paste(world, color, rect_zone(0, 0, side, side), rng=np.random.default_rng(rep))
        best = min(best, time.perf_counter() - t0)
    n = rep_["types"]["point"]["count"]
    sweeps = color.model.sweeps
    per = brute_ratio_cost(big.points("point"), color.model, 2000, rng)
    line("paste_s", n=n, sweeps=sweeps, ours=best, brute_numpy=per * sweeps * n, ratio=per * sweeps * n / best)

    zone = rect_zone(0, 0, side, side)
    pipette(big, zone, "warm")
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        c = pipette(big, zone, "big")
        best = min(best, time.perf_counter() - t0)
    d = c.descriptors["pcf:point:point"]
    from scipy.spatial.distance import pdist

    P = big.points("point")
    t0 = time.perf_counter()
    dist = pdist(P)
    np.histogram(dist[dist < d.rmax], bins=d.n_bins, range=(0, d.rmax))
    base = time.perf_counter() - t0
    same = np.allclose(pcf_histogram(P, zone, d.bin_width, d.n_bins).values, d.values)
    line("pipette_s", n=len(P), bins=d.n_bins, ours=best, brute_pdist=base, ratio=base / best, same=same)

    r = math.sqrt(300 / (math.pi * lam))
    cx, cy = side / 2, side / 2
    best = math.inf
    for rep in range(5):
        t0 = time.perf_counter()
        out, br = brush(big, color, [[cx, cy]], r, rng=np.random.default_rng(10 + rep))
        best = min(best, time.perf_counter() - t0)
    added = br["dabs"][0]["added"]
    line("brush_dab_ms", added=added, world=len(big), ours=best * 1e3, brute_numpy=per * sweeps * added * 1e3, ratio=per * sweeps * added / best)


if __name__ == "__main__":
    main()
