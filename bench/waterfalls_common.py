"""Shared set-up of the waterfall benchmarks: procedural scenes at a given grid size, and timing.

Scenes: :func:`smartshapes.examples.terrain.fbm_terrain` (half-metre cells, 120 m relief, like
the 2048 x 2048 at 10 px/m terrains of the thesis, Table 4.2) with an example network that
follows its drainage (``max_controllers`` contacts plus ``falls`` free falls and pools).
Generated scenes are cached under ``$TMPDIR/smartshapes-bench`` (the terrain generator alone
takes about 15 s at 2048 x 2048).
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.examples.terrain import fbm_terrain
from smartshapes.examples.waterfall_scene import example_network
from smartshapes.waterfalls import metric_terrain
from smartshapes.waterfalls.controllers import load_scene, save_scene

CACHE = Path(os.environ.get("SMARTSHAPES_BENCH_CACHE", Path(tempfile.gettempdir()) / "smartshapes-bench"))


def scene(n: int, *, controllers: int, falls: int, seed: int = 7):
    """(TerrainGrid, ControllerNetwork) of an n x n procedural scene (cached on disk)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    tz = CACHE / f"wf_terrain_{n}_{seed}.npy"
    sj = CACHE / f"wf_scene_{n}_{seed}_{controllers}_{falls}.json"
    if tz.exists():
        T = metric_terrain(Heightmap(np.load(tz), cell_size=(0.5, 0.5)))
    else:
        T = metric_terrain(fbm_terrain((n, n), cell_size=0.5, seed=seed, relief=120.0 * n / 2048))
        np.save(tz, T.z)
    if sj.exists():
        net = load_scene(sj)
    else:
        net = example_network(T, seed=0, max_controllers=controllers, falls=falls, fall_grade=0.3)
        save_scene(net, sj)
    return T, net


def timed(fn, repeat: int = 5, warmup: int = 1) -> tuple[float, float, object]:
    """(median seconds, min seconds, last result) of ``fn()`` after ``warmup`` calls."""
    out = None
    for _ in range(warmup):
        out = fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts), out


def load_note() -> str:
    """The 1-minute load average, printed with every figure (the machine is shared)."""
    return f"load1={os.getloadavg()[0]:.2f}"
