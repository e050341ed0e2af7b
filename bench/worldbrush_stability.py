"""Seed stability of Worldbrush synthesis on the real point patterns (issue 14), 20 seeds each.

Run: ``PYTHONPATH=src python bench/worldbrush_stability.py [--seeds 20] [--seed-base 100] [--sets redwood,paracou] [--json out.json]``

Protocol: learn a color from the whole exemplar window (pipette + calibration, seed 0), paste it
over 4x the exemplar's area once per seed, and compare every within- and cross-type kernel PCF
(translation correction) with the exemplar's over r in (0.01, 0.25] of the window's smaller side
(:func:`smartshapes.worldbrush.analysis.paste_sweep`). Figures per set: median and worst seed of
the PCF mean error (mean over the type pairs), their ratio (target <= 1.5), and the largest
max(g_synth) / max(g_exemplar) of any pair and seed (target <= 2). A synthetic dense multitype
clustered exemplar (``thomas6``: ~2,000 points over 6 segregated Thomas types,
:func:`smartshapes.worldbrush.patterns.multitype_thomas`) tests the scale the issue reports.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from smartshapes.worldbrush import load_world, pipette, rect_zone  # noqa: E402
from smartshapes.worldbrush.analysis import paste_sweep  # noqa: E402

SETS = ["redwood", "amacrine", "longleaf", "copper", "japanesepines", "bramblecanes", "paracou"]


def data_dir() -> Path:
    shared = Path(os.environ.get("SMARTSHAPES_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    if shared.name == "data":
        shared = shared.parent
    return shared / "data" / "points"


def exemplar(name: str):
    if name == "thomas6":
        from smartshapes.worldbrush.patterns import multitype_thomas

        return multitype_thomas(np.random.default_rng(2024))
    return load_world(data_dir() / f"{name}.csv")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--sets", default=",".join(SETS + ["thomas6"]))
    ap.add_argument("--seed-base", type=int, default=100, help="paste seeds are seed_base + 0..seeds-1 (default 100)")
    ap.add_argument("--json", default=None, help="write every figure to this JSON file")
    args = ap.parse_args()
    results = {}
    for name in [s for s in args.sets.split(",") if s]:
        ex = exemplar(name)
        x0, x1, y0, y1 = ex.extent
        t0 = time.perf_counter()
        color = pipette(ex, rect_zone(x0, y0, x1, y1), name).calibrated(rng=np.random.default_rng(0))
        tc = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = paste_sweep(ex, color, range(args.seeds), seed_base=args.seed_base)
        tp = (time.perf_counter() - t0) / args.seeds
        res["calibrate_s"], res["paste_s"] = tc, tp
        results[name] = res
        worst_pair = max(res["per_seed"][0]["pairs"], key=lambda k: max(r["pairs"][k]["max_ratio"] for r in res["per_seed"]))
        print(
            f"stability data={name} n={len(ex)} types={len(color.types)} seeds={args.seeds} mae_median={res['mae_median']:.3f} "
            f"mae_worst={res['mae_worst']:.3f} worst/median={res['worst_over_median']:.2f} (target <= 1.5) worst_seed={res['worst_seed']} "
            f"max_ratio={res['max_ratio']:.2f} (target <= 2, pair {worst_pair}) calibrate_s={tc:.1f} paste_s={tp:.2f}",
            flush=True,
        )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
