"""Benchmark: interactive editing, one control point moved at a time (thesis 4.2.4).

Run: ``PYTHONPATH=src python bench/waterfalls_incremental.py [--size 512] [--moves 30]``

A :class:`smartshapes.waterfalls.WaterfallScene` on an n x n procedural scene; each move
displaces a random contact control point by up to two river widths and updates the scene.
Baseline: what the paper did, the whole pipeline re-run on every edit (``build_scene``), on the
same scene in the same process. Prints the median and 90th percentile update time against the
100 ms target, the mean fraction of the grid re-solved, and a check that the last incremental
result matches a full rebuild (largest carved-height difference, metres).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from waterfalls_common import load_note, scene
from smartshapes.waterfalls import WaterfallScene, build_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--moves", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    T, net = scene(args.size, controllers=8, falls=1)
    rng = np.random.default_rng(args.seed)
    ws = WaterfallScene(T, net)
    movable = [p for c in net.controllers.values() if c.type == "contact" for p in c.points[1:-1]]
    step = 2.0 * net.params.metres(T.cell)["min_width"]
    ws.move_point(movable[0], net.points[movable[0]].xy + step / 4)  # warm-up
    times, fracs = [], []
    for _ in range(args.moves):
        pid = movable[rng.integers(len(movable))]
        xy = ws.network.points[pid].xy + rng.uniform(-step, step, 2)
        if not T.inside(xy[None])[0]:
            continue
        t0 = time.perf_counter()
        R = ws.move_point(pid, xy)
        times.append(time.perf_counter() - t0)
        fracs.append(R.timings.get("window_cells", 0) / (T.shape[0] * T.shape[1]))
    full = [0.0] * 3
    for i in range(3):
        t0 = time.perf_counter()
        F = build_scene(ws.network, T)
        full[i] = time.perf_counter() - t0
    med, p90 = statistics.median(times), float(np.percentile(times, 90))
    base = statistics.median(full)
    diff = float(np.nanmax(np.abs(F.adaptation.carved - ws.result.adaptation.carved)))
    print(
        f"incremental_update_ms n={args.size} moves={len(times)} ours={1000 * med:.0f} p90={1000 * p90:.0f} target=100 "
        f"full_rebuild={1000 * base:.0f} ratio={base / med:.1f} window_fraction={np.mean(fracs):.2f} maxdiff_vs_full_m={diff:.2g} {load_note()}"
    )


if __name__ == "__main__":
    main()
