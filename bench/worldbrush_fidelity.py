"""Fidelity of Worldbrush synthesis on the real point patterns (shared/data/points), 5 seeds each.

Run: ``PYTHONPATH=src python bench/worldbrush_fidelity.py [--quick]``

Protocol (the issue's): learn a color from the whole exemplar window, paste it into an empty zone
4x its area, compare the kernel PCF (translation correction, spatstat conventions) of the result
with the exemplar's over r in (0.01, 0.25] as a mean absolute error (MAE), 5 seeds. Baseline:
complete spatial randomness (CSR) with the same count, in the same process. Figures per model:

* ``gm-fixed``: Geyer-Møller birth-death pairs, calibrated interactions (the default);
* ``gm-free``: Geyer-Møller free births and deaths, calibrated interactions and activity;
* ``balanced``: the thesis's balanced death ratio (Eq. 3.2), free count, calibrated;
* ``balanced-raw``: the thesis as written: balanced ratio, h = the histogram PCF;
* ``gm-raw``: Geyer-Møller pairs with h = the histogram PCF (the "exemplar PCF as Gibbs
  interaction" of the research note);
* ``strauss``: the compact piecewise-Strauss model (3 pieces, 7 parameters per type pair).

Targets: cells MAE <= 0.25, redwood <= 0.5, japanesepines <= CSR, density within +-10 %;
amacrine counts per type within +-10 % and on->off cross-PCF MAE below CSR's; copper: W1 of the
nearest-lineament distances below CSR's.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from scipy.stats import wasserstein_distance  # noqa: E402

from smartshapes.worldbrush import World, load_world, paste, pipette, rect_zone  # noqa: E402
from smartshapes.worldbrush.analysis import FIDELITY_R as R  # noqa: E402
from smartshapes.worldbrush.analysis import pcf_mae  # noqa: E402
from smartshapes.worldbrush.descriptors import pcf_kernel, segment_distances  # noqa: E402
from smartshapes.worldbrush.io import load_segments_csv  # noqa: E402
from smartshapes.worldbrush.strauss import learn_strauss  # noqa: E402

MODELS = {
    "gm-fixed": dict(ratio="geyer-moller", count="fixed"),
    "gm-free": dict(ratio="geyer-moller", count="free"),
    "balanced": dict(ratio="balanced", count="free"),
    "balanced-raw": dict(ratio="balanced", count="free", raw=True),
    "gm-raw": dict(ratio="geyer-moller", count="fixed", raw=True),
    "strauss": None,
}


def data_dir() -> Path:
    shared = Path(os.environ.get("SMARTSHAPES_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    if shared.name == "data":
        shared = shared.parent
    return shared / "data" / "points"


def line(name, **kv):
    parts = []
    for k, v in kv.items():
        if isinstance(v, float):
            v = f"{v:.3g}"
        parts.append(f"{k}={v}")
    print(name, " ".join(parts), flush=True)


def learn(ex, model, interactions=None):
    x0, x1, y0, y1 = ex.extent
    c = pipette(ex, rect_zone(x0, y0, x1, y1), "c", interactions=interactions)
    rng = np.random.default_rng(0)
    if model == "strauss":
        return learn_strauss(c, rng=rng).to_color()
    return c.calibrated(rng=rng, **MODELS[model])


def paste4(ex, color, seed, graphs=()):
    x0, x1, y0, y1 = ex.extent
    sx, sy = 2 * (x1 - x0), 2 * (y1 - y0)
    out, rep = paste(World((0, sx, 0, sy), ex.types, graphs=list(graphs)), color, rect_zone(0, 0, sx, sy), rng=np.random.default_rng(100 + seed))
    return out, (0, sx, 0, sy), rep["seconds"]


def single(ex, name, model, seeds):
    t = ex.types[0]
    g_ex = pcf_kernel(ex.points(t), ex.extent, R)
    t0 = time.perf_counter()
    color = learn(ex, model)
    tc = time.perf_counter() - t0
    m, c, d = [], [], []
    for s in seeds:
        out, W, _ = paste4(ex, color, s)
        P = out.points(t)
        m.append(pcf_mae(g_ex, pcf_kernel(P, W, R), R, lo=0.01, hi=0.25))
        d.append(len(P) / (4 * ex.count(t)))
        C = np.random.default_rng(200 + s).random((4 * ex.count(t), 2)) * [W[1], W[3]]
        c.append(pcf_mae(g_ex, pcf_kernel(C, W, R), R, lo=0.01, hi=0.25))
    line(
        "fidelity_pcf_mae",
        data=name,
        model=model,
        seeds=len(seeds),
        ours=float(np.mean(m)),
        worst=float(np.max(m)),
        csr=float(np.mean(c)),
        ratio=float(np.mean(c) / np.mean(m)),
        density_min=float(min(d)),
        density_max=float(max(d)),
        calibrate_s=tc,
    )


def amacrine(ex, model, seeds):
    g_ex = pcf_kernel(ex.points("on"), ex.extent, R, points_b=ex.points("off"))
    color = learn(ex, model)
    m, c, dens = [], [], []
    for s in seeds:
        out, W, _ = paste4(ex, color, s)
        dens += [out.count(t) / (4 * ex.count(t)) for t in ("on", "off")]
        m.append(pcf_mae(g_ex, pcf_kernel(out.points("on"), W, R, points_b=out.points("off")), R, lo=0.01, hi=0.25))
        rng = np.random.default_rng(300 + s)
        A, B = rng.random((4 * ex.count("on"), 2)) * [W[1], W[3]], rng.random((4 * ex.count("off"), 2)) * [W[1], W[3]]
        c.append(pcf_mae(g_ex, pcf_kernel(A, W, R, points_b=B), R, lo=0.01, hi=0.25))
    line(
        "fidelity_cross_pcf_mae",
        data="amacrine on->off",
        model=model,
        seeds=len(seeds),
        ours=float(np.mean(m)),
        csr=float(np.mean(c)),
        ratio=float(np.mean(c) / np.mean(m)),
        count_min=float(min(dens)),
        count_max=float(max(dens)),
    )


def copper(ex, lines, model, seeds):
    x0, x1, y0, y1 = ex.extent
    w, h = x1 - x0, y1 - y0
    tiled = [type(g)(g.type, g.points - [x0, y0] + [i * w, j * h]) for i in range(2) for j in range(2) for g in lines]
    color = learn(ex, model, interactions="point:pcf:point,point:gcf:lineament")
    d_ex = segment_distances(ex.xy, ex.segments())
    m, c, dens = [], [], []
    for s in seeds:
        out, W, _ = paste4(ex, color, s, graphs=tiled)
        segs = out.segments()
        dens.append(len(out) / (4 * len(ex)))
        m.append(wasserstein_distance(segment_distances(out.xy, segs), d_ex))
        C = np.random.default_rng(400 + s).random((len(out), 2)) * [W[1], W[3]]
        c.append(wasserstein_distance(segment_distances(C, segs), d_ex))
    line(
        "fidelity_gcf_w1_km",
        data="copper",
        model=model,
        seeds=len(seeds),
        ours=float(np.mean(m)),
        csr=float(np.mean(c)),
        ratio=float(np.mean(c) / np.mean(m)),
        density_min=float(min(dens)),
        density_max=float(max(dens)),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the default model only")
    args = ap.parse_args()
    D = data_dir()
    if not (D / "cells.csv").exists():
        print(f"# {D} not found: set SMARTSHAPES_SHARED to the folder holding data/points; nothing measured")
        return
    models = ["gm-fixed"] if args.quick else list(MODELS)
    seeds = range(5)
    print(
        "# spatstat/R is not installed here: no rmh side-by-side (see the research note: rmh lookup h=g gives cells 0.178, redwood 21.6)", flush=True
    )
    for model in models:
        for name in ("cells", "redwood", "japanesepines"):
            single(load_world(D / f"{name}.csv"), name, model, seeds)
        amacrine(load_world(D / "amacrine.csv"), model, seeds)
        ex = load_world(D / "copper.csv")
        lines = load_segments_csv(D / "copper_lines.csv", graph_type="lineament")
        copper(World(ex.extent, ex.types, ex.xy, ex.kind, graphs=lines), lines, model, seeds)


if __name__ == "__main__":
    main()
