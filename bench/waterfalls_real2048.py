"""Benchmark: the waterfall pipeline on a shared real DEM resampled to 2048 x 2048 (issue 13).

Run: ``PYTHONPATH=src python bench/waterfalls_real2048.py [--dem zion] [--size 2048] [--repeat 5]``

The DEM (Zion's SRTM by default) is resampled bilinearly to ``size x size`` cells (the cell size
scaled to keep the extent: 18.8 m cells for Zion), ``waterfalls example`` places its network
(not timed), then after one warm-up build each run times:

* ``terrain_ms``: the terrain adaptation (4.2.2.4), target <= 400 ms;
* ``pipeline_ms``: the whole :func:`~smartshapes.waterfalls.build_scene`, target <= 1000 ms;
* ``dct_poisson_ms``: the floor of this stage on this machine, an unconstrained Poisson solve
  of the same grid with ``scipy.fft`` (DCT-II, Neumann borders: forward transform, division by
  the Laplacian's eigenvalues, inverse transform), timed in the same run, interleaved;

and prints both figures as multiples of that floor (targets 7x and 18x: the machines are noisy
and shared, the ratio is what compares across runs). Medians over ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import scipy.fft as sfft
from scipy import ndimage

from waterfalls_common import load_note
from waterfalls_realism import DEMS, shared_terrain_dir
from smartshapes.core.heightmap import Heightmap
from smartshapes.core.io import load_heightmap
from smartshapes.examples.waterfall_scene import example_network
from smartshapes.waterfalls import build_scene, metric_terrain


def resampled(name: str, n: int):
    """(TerrainGrid) the DEM resampled bilinearly to n x n (nodata kept as nodata)."""
    T0 = metric_terrain(load_heightmap(shared_terrain_dir() / DEMS[name]))
    z = T0.z
    valid = np.isfinite(z)
    filled = np.where(valid, z, np.nanmean(z))
    zy, zx = n / z.shape[0], n / z.shape[1]
    zz = ndimage.zoom(filled, (zy, zx), order=1)
    vv = ndimage.zoom(valid.astype(np.float32), (zy, zx), order=1) > 0.5
    zz = np.where(vv, zz, np.nan)[:n, :n]
    dx, dy = T0.hm.cell_size
    hm = Heightmap(zz, cell_size=(dx * z.shape[1] / n, dy * z.shape[0] / n), source=f"{name} resampled to {n}x{n}")
    return metric_terrain(hm)


def dct_poisson(f: np.ndarray) -> np.ndarray:
    """Unconstrained Poisson solve (Neumann) of lap u = f by DCT-II: the floor of the terrain stage."""
    rows, cols = f.shape
    F = sfft.dctn(f, type=2, norm="ortho", workers=1)
    ly = 2 * np.cos(np.pi * np.arange(rows) / rows) - 2
    lx = 2 * np.cos(np.pi * np.arange(cols) / cols) - 2
    lam = ly[:, None] + lx[None, :]
    lam[0, 0] = 1.0
    F /= lam
    F[0, 0] = 0.0
    return sfft.idctn(F, type=2, norm="ortho", workers=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dem", default="zion", choices=sorted(DEMS))
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    T = resampled(args.dem, args.size)
    net = example_network(T, seed=0)
    build_scene(net, T)  # warm-up (Numba caches, first touch)
    rhs = np.random.default_rng(0).normal(size=T.shape).astype(np.float32)
    dct_poisson(rhs)
    terr, tot, dct, stages = [], [], [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        dct_poisson(rhs)
        dct.append(time.perf_counter() - t0)
        R = build_scene(net, T)
        terr.append(R.timings["terrain"])
        tot.append(R.timings["total"])
        stages.append(R.timings)
    m_t, m_p, m_d = statistics.median(terr), statistics.median(tot), statistics.median(dct)
    n_ctrl = len(net.controllers)
    cell = T.cell
    print(
        f"real2048 dem={args.dem} n={args.size} cell_m={cell:.1f} controllers={n_ctrl} water_cells={int(R.maps.water.sum())} free_cells={R.adaptation.info.free_cells if R.adaptation.info else 0} {load_note()}"
    )
    print(f"terrain_ms ours={1000 * m_t:.0f} target=400 dct_poisson_ms={1000 * m_d:.0f} ratio={m_t / m_d:.1f}x target_ratio=7")
    print(f"pipeline_ms ours={1000 * m_p:.0f} target=1000 ratio={m_p / m_d:.1f}x target_ratio=18")
    med = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
    print("stages_ms " + " ".join(f"{k}={1000 * v:.0f}" for k, v in med.items()))


if __name__ == "__main__":
    main()
