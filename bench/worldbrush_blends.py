"""Colour blends that hit their target (issue 14): cells/redwood and japanesepines/redwood at t = 0.25, 0.5, 0.75.

Run: ``PYTHONPATH=src python bench/worldbrush_blends.py [--seeds 5] [--baseline]``

Protocol: learn both end colors from their whole exemplar windows (calibrated, seed 0); blend them
at t (:func:`smartshapes.worldbrush.interpolation.interpolate_colors`: the ICDF-interpolated
descriptors are the blend's targets and its model is calibrated to them); paste each color over
4x the exemplar's area (a 2 x 2 square) with seeds 0..S-1 and measure

* the mean error of the synthesis against the color's *own* targets
  (:func:`smartshapes.worldbrush.analysis.color_target_error`: histogram PCF on the descriptor's
  bins, both smoothed over the PCF kernel's half-width) -- target: a blend's <= 1.5x the worse end's;
* the fraction of empty quadrats of side 1/8 (:func:`~smartshapes.worldbrush.analysis.empty_quadrat_fraction`)
  -- target: between the ends' (widened by 10 % of their difference).

``--baseline`` also paints the blends as they were before issue 14 (the ends' tables
interpolated, never calibrated). A gradient of 8 slices is timed twice: the second reuses the
cached calibrations.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from smartshapes.worldbrush import World, gradient, load_world, paste, pipette, rect_zone  # noqa: E402
from smartshapes.worldbrush.analysis import color_target_error, empty_quadrat_fraction  # noqa: E402
from smartshapes.worldbrush.interpolation import blend_cache_info, interpolate_colors  # noqa: E402

PAIRS = [("cells", "redwood"), ("japanesepines", "redwood")]
TS = (0.25, 0.5, 0.75)


def data_dir() -> Path:
    shared = Path(os.environ.get("SMARTSHAPES_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    if shared.name == "data":
        shared = shared.parent
    return shared / "data" / "points"


def learn(name):
    ex = load_world(data_dir() / f"{name}.csv")
    x0, x1, y0, y1 = ex.extent
    return pipette(ex, rect_zone(x0, y0, x1, y1), name).calibrated(rng=np.random.default_rng(0))


def measure(color, seeds):
    errs, empty = [], []
    W = (0.0, 2.0, 0.0, 2.0)
    for s in seeds:
        out, _ = paste(World(W, list(color.types)), color, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(100 + s))
        errs.append(color_target_error(out, W, color)["mean"])
        empty.append(empty_quadrat_fraction(out.xy, W, 1 / 8))
    return float(np.mean(errs)), float(np.mean(empty))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--baseline", action="store_true", help="also paint the uncalibrated blends")
    args = ap.parse_args()
    seeds = range(args.seeds)
    for na, nb in PAIRS:
        a, b = learn(na), learn(nb)
        ea, qa = measure(a, seeds)
        eb, qb = measure(b, seeds)
        lo, hi = min(qa, qb) - 0.1 * abs(qa - qb), max(qa, qb) + 0.1 * abs(qa - qb)
        print(
            f"blend {na}->{nb} t=0 error={ea:.3f} empty={qa:.3f}; t=1 error={eb:.3f} empty={qb:.3f}; targets error<={1.5 * max(ea, eb):.3f} empty in [{lo:.3f}, {hi:.3f}]",
            flush=True,
        )
        for t in TS:
            t0 = time.perf_counter()
            c = interpolate_colors(a, b, t)
            tc = time.perf_counter() - t0
            e, q = measure(c, seeds)
            ok = e <= 1.5 * max(ea, eb) and lo <= q <= hi
            line = f"blend {na}->{nb} t={t} error={e:.3f} empty={q:.3f} calibrate_s={tc:.1f} met={'yes' if ok else 'no'}"
            if args.baseline:
                u = interpolate_colors(a, b, t, calibrate=False)
                eu, qu = measure(u, seeds)
                line += f" | uncalibrated error={eu:.3f} empty={qu:.3f}"
            print(line, flush=True)
        for k in (1, 2):
            t0 = time.perf_counter()
            gradient(World((0, 4, 0, 1), list(a.types)), a, b, rect_zone(0, 0, 4, 1), 8, rng=np.random.default_rng(k))
            print(f"gradient {na}->{nb} 8 slices run {k}: {time.perf_counter() - t0:.2f} s (cache {blend_cache_info()})", flush=True)


if __name__ == "__main__":
    main()
