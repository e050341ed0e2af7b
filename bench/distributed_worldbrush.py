"""Benchmark of a 1,000,000-element Worldbrush paste in tiles, in-process and on Dask (issue 8; thesis 3.3.2).

Run: ``PYTHONPATH=src python bench/distributed_worldbrush.py [--elements 1000000] [--skip-single]``

The color: the cells pattern (shared/data/points/cells.csv, 42 points per unit square, a hard core
and a peak: the most demanding fidelity target), learned and calibrated with seed 0. The zone: an
empty square holding ``--elements`` elements at the color's density (154 x 154 units for 10^6).
Timed in this process, on the same color and zone:

* ``single_process``: :func:`smartshapes.worldbrush.paste` over the whole zone, one
  Metropolis-Hastings chain (the baseline: the thesis's paste);
* ``tiled_here``: :func:`tiled_paste` with ``executor=None`` (tiles of ~4000 elements, 4 phases);
* ``tiled_dask_2``: the same on a LocalCluster of 2 worker processes (started before the clock).

For each: seconds, microseconds per element, and the ratio to the single-process path; the tiled
worlds are checked identical (``same=True``: same seed, any worker count). Fidelity: the kernel PCF
MAE against the exemplar (r in (0.01, 0.25]) over a central 30 x 30 window, and the same MAE of
:func:`seam_pcfs` along the tile borders and the tiles' mid-lines (the seam check), and the count
against the color's density.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from smartshapes.distributed import get_executor  # noqa: E402
from smartshapes.worldbrush.tiling import seam_pcfs, tile_grid, tiled_paste  # noqa: E402
from smartshapes.worldbrush import World, paste, pipette, rect_zone  # noqa: E402
from smartshapes.worldbrush.analysis import FIDELITY_R as R  # noqa: E402
from smartshapes.worldbrush.analysis import pcf_mae  # noqa: E402
from smartshapes.worldbrush.descriptors import pcf_kernel  # noqa: E402
from smartshapes.worldbrush.io import load_world  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "points" / "cells.csv"


def fidelity(P: np.ndarray, side: float, g_ex: np.ndarray, grid) -> str:
    c0, c1 = side / 2 - 15, side / 2 + 15
    W = P[(P[:, 0] >= c0) & (P[:, 0] < c1) & (P[:, 1] >= c0) & (P[:, 1] < c1)]
    whole = pcf_mae(g_ex, pcf_kernel(W, (c0, c1, c0, c1), R), R, lo=0.01, hi=0.25)
    s = seam_pcfs(P, grid, R)
    b = pcf_mae(g_ex, s["border"], R, lo=0.01, hi=0.25)
    i = pcf_mae(g_ex, s["inside"], R, lo=0.01, hi=0.25)
    return f"pcf_mae={whole:.3f} border_mae={b:.3f} inside_mae={i:.3f} hard_core_kept={bool(np.all(s['border'][R < 0.04] == 0))}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--elements", type=int, default=1_000_000)
    ap.add_argument("--skip-single", action="store_true", help="do not run the single-process paste (minutes at 10^6)")
    args = ap.parse_args()
    if not SHARED.exists():
        print(f"dask_worldbrush skipped: {SHARED} missing")
        return
    ex = load_world(SHARED)
    color = pipette(ex, rect_zone(0, 0, 1, 1), "cells").calibrated(rng=np.random.default_rng(0))
    g_ex = pcf_kernel(ex.xy, ex.extent, R)
    lam = len(ex) / ex.area
    n = args.elements
    side = math.sqrt(n / lam)
    empty = World((0, side, 0, side), ex.types)
    D = rect_zone(0, 0, side, side)
    grid = tile_grid(D, color.model)
    print(
        f"dask_worldbrush_setup elements={n} side={side:.1f} tiles={grid.nx}x{grid.ny} tile_side={grid.side:.2f} "
        f"halo={grid.halo:.3f} overlap={grid.overlap:.3f}",
        flush=True,
    )
    paste(World((0, 10, 0, 10), ex.types), color, rect_zone(0, 0, 10, 10), rng=np.random.default_rng(0))  # numba warm
    res = {}
    if not args.skip_single:
        t = time.perf_counter()
        single, _ = paste(empty, color, D, rng=np.random.default_rng(1))
        res["single"] = time.perf_counter() - t
        print(
            f"dask_worldbrush_single_process elements={len(single)} seconds={res['single']:.1f} "
            f"us_per_element={res['single'] / len(single) * 1e6:.1f} count_ratio={len(single) / (lam * side * side):.4f} "
            f"{fidelity(single.xy, side, g_ex, grid)}",
            flush=True,
        )
        del single
    t = time.perf_counter()
    here, rep = tiled_paste(empty, color, D, rng=np.random.default_rng(1))
    res["here"] = time.perf_counter() - t
    print(
        f"dask_worldbrush_tiled_here elements={len(here)} seconds={res['here']:.1f} us_per_element={res['here'] / len(here) * 1e6:.1f} "
        f"count_ratio={len(here) / (lam * side * side):.4f} {fidelity(here.xy, side, g_ex, grid)}",
        flush=True,
    )
    with get_executor("local", 2, memory_limit="4GiB") as executor:
        tiled_paste(
            World((0, 12, 0, 12), ex.types), color, rect_zone(0, 0, 12, 12), rng=np.random.default_rng(0), tile=4, executor=executor
        )  # warm both workers
        t = time.perf_counter()
        dist, rep2 = tiled_paste(empty, color, D, rng=np.random.default_rng(1), executor=executor)
        res["dask"] = time.perf_counter() - t
    print(
        f"dask_worldbrush_tiled_dask_2 elements={len(dist)} seconds={res['dask']:.1f} us_per_element={res['dask'] / len(dist) * 1e6:.1f} "
        f"same={dist.same_as(here)} phases_s={[round(p['seconds'], 1) for p in rep2['phases']]}",
        flush=True,
    )
    per = {k: v / n * 1e6 for k, v in res.items()}
    if "single" in res:
        print(
            f"dask_worldbrush_us_per_element elements={n} ours_dask_2={per['dask']:.1f} baseline_single_process={per['single']:.1f} "
            f"ratio={per['single'] / per['dask']:.2f}"
        )
        print(
            f"dask_worldbrush_us_per_element elements={n} ours_tiled_here={per['here']:.1f} baseline_single_process={per['single']:.1f} "
            f"ratio={per['single'] / per['here']:.2f}"
        )
    print(
        f"dask_worldbrush_speedup elements={n} ours_dask_2={res['dask']:.1f} baseline_tiled_here={res['here']:.1f} "
        f"ratio={res['here'] / res['dask']:.2f} bound=2"
    )


if __name__ == "__main__":
    main()
