"""Benchmark: realism of ``waterfalls example`` + ``build`` on every shared real DEM (issue 13).

Run: ``PYTHONPATH=src python bench/waterfalls_realism.py [--seed 0] [--json out.json] [--renders DIR]``

For each DEM of ``shared/data/terrain`` (and Exploradores with six nodata patches masked in),
generates the example network, builds the scene and prints the measurements of
:func:`smartshapes.waterfalls.realism.measure_scene` beside the targets of
:data:`smartshapes.waterfalls.realism.TARGETS` (the same numbers the tests assert).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from smartshapes.core.io import load_heightmap
from smartshapes.examples.waterfall_scene import example_network
from smartshapes.waterfalls import build_scene, metric_terrain
from smartshapes.waterfalls.realism import TARGETS, failures, measure_scene, with_nodata_patches

DEMS = {
    "hugo": "hugo_site.asc",
    "frontrange": "SRTMGL3_40.09_-105.56_40.209999999999994_-105.44.asc",
    "zion": "srtm.tif",
    "exploradores": "AST_L1A_00303182012144228_Z.tif",
}


def shared_terrain_dir() -> Path:
    env = os.environ.get("SMARTSHAPES_SHARED")
    root = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared"
    if root.name == "data":
        root = root.parent
    return root / "data" / "terrain"


def terrains():
    d = shared_terrain_dir()
    for name, f in DEMS.items():
        hm = load_heightmap(d / f)
        yield name, metric_terrain(hm)
        if name == "exploradores":
            yield "exploradores+nodata", metric_terrain(with_nodata_patches(hm, seed=1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--renders", type=Path, default=None, help="write render_<dem>.png (the oblique 3D view of build) into this folder")
    args = ap.parse_args()
    out = {}
    for name, T in terrains():
        t0 = time.perf_counter()
        net = example_network(T, seed=args.seed)
        R = build_scene(net, T)
        m = measure_scene(R)
        m["seconds"] = time.perf_counter() - t0
        if args.renders:
            from smartshapes.waterfalls.render3d import write_render

            args.renders.mkdir(parents=True, exist_ok=True)
            write_render(R, args.renders / f"render_{name.replace('+', '_')}.png", size=(960, 600))
        out[name] = m
        bad = failures(m)
        print(
            f"realism dem={name} cell_m={T.cell:.1f} shape={T.shape[0]}x{T.shape[1]} controllers={len(net.controllers)} "
            f"deepest_carve_m={m['deepest_carve_m']:.2f} deepest_bed_m={m['deepest_bed_m']:.2f} carve_over_bed={m['carve_over_bed']:.2f} "
            f"p95_change_m={m['p95_change_m']:.2f} raised_pct={m['raised_pct']:.3f} water_gap_m={m['water_gap_m']:.2f} "
            f"surface_vs_terrain_m={m['surface_vs_terrain_m'][0]:.1f}..{m['surface_vs_terrain_m'][1]:.1f} "
            f"spearman_flow_width={m['spearman_flow_width']:.2f} controllers_over_nodata={m['controllers_over_nodata']} "
            f"water_cells={m['water_cells']} {'OK' if not bad else 'MISSES ' + '; '.join(bad)}",
            flush=True,
        )
    print("targets: " + ", ".join(f"{k} {op} {v:g}" for k, (op, v) in TARGETS.items()))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    sys.exit(main())
