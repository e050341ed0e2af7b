"""Benchmark: the whole waterfall pipeline at 2048 x 2048 with about 30 controllers (Table 4.2).

Run: ``PYTHONPATH=src python bench/waterfalls_pipeline.py [--size 2048] [--repeat 3]``

Prints one line per stage of Table 4.2 (``G``, ``W``, ``M``, ``terrain``, ``speed``, ``maps``)
with the paper's figures on its GPU prototype (GTX 660, 17-36 controllers) beside ours, and the
total against the 2 s target. The baseline is the paper's own table (the same workload, other
hardware); ours are medians over ``--repeat`` runs after a warm-up run, with the fastest run
beside them (the benchmark machine is shared: ``load1`` is its load average).
"""

from __future__ import annotations

import argparse
import statistics

from waterfalls_common import load_note, scene
from smartshapes.waterfalls import build_scene

#: Table 4.2: min-max over the four scenes, milliseconds
PAPER = {"G": (1, 2), "W": (1, 2), "M": (30, 177), "terrain": (677, 1115), "speed": (258, 494), "maps": (428, 428)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--controllers", type=int, default=26)
    ap.add_argument("--falls", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    T, net = scene(args.size, controllers=args.controllers, falls=args.falls)
    build_scene(net, T)  # warm-up (Numba caches, first-touch of the arrays)
    runs = [build_scene(net, T).timings for _ in range(args.repeat)]
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    best = min(runs, key=lambda r: r["total"])
    n_ctrl = len(net.controllers)
    for k, (lo, hi) in PAPER.items():
        paper = f"{lo}" if lo == hi else f"{lo}-{hi}"
        print(
            f"pipeline_{k}_ms n={args.size} controllers={n_ctrl} ours={1000 * med[k]:.0f} (fastest run {1000 * best[k]:.0f}) paper_gpu={paper} {load_note()}"
        )
    paper_total = (sum(v[0] for v in PAPER.values()), sum(v[1] for v in PAPER.values()))
    print(
        f"pipeline_total_ms n={args.size} controllers={n_ctrl} ours={1000 * med['total']:.0f} (fastest run {1000 * best['total']:.0f}) target=2000 "
        f"paper_gpu={paper_total[0]}-{paper_total[1]} ratio={paper_total[0] / (1000 * med['total']):.2f} {load_note()}"
    )


if __name__ == "__main__":
    main()
