"""``smartshapes waterfalls <verb>``: build, check and generate waterfall scenes over a terrain.

* ``build SCENE.json --terrain T -o OUTDIR``: the whole pipeline; OUTDIR gets network.json,
  water.glb, terrain.npy/.png/.asc, maps/*.png, render.png (an oblique 3D view) and report.json
  (written all at once);
* ``check SCENE.json --terrain T``: the coherency report (downhill, loops, flow conservation,
  implausible segments); exit code 0 when there is nothing to report, 1 otherwise;
* ``example --terrain T -o SCENE.json``: a plausible network following the terrain's drainage.

TERRAIN is .asc, .tif, .png or .npy; geographic grids (degrees) are converted to metres at their
centre latitude unless ``--cell-size`` gives the metres per cell.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from smartshapes.errors import BadInput
from smartshapes import cli_types as ct

__all__ = ["register"]


def _terrain_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--terrain", "-t", required=True, type=Path, help="heightmap: .asc, .tif, .png (16-bit) or .npy; NaN / nodata cells are never crossed"
    )
    p.add_argument(
        "--cell-size",
        type=ct.finite(1e-3, 1e5, what="a cell size in metres"),
        default=None,
        metavar="M",
        help="metres per cell, overriding the file (needed for .npy; geographic grids are converted otherwise)",
    )


def _load_terrain(args):
    from smartshapes.core.io import load_heightmap
    from smartshapes.waterfalls.grid import metric_terrain

    hm = load_heightmap(args.terrain)
    return metric_terrain(hm, cell_size=args.cell_size)


def _load_scene(args):
    from smartshapes.waterfalls.controllers import load_scene

    net = load_scene(args.scene)
    if getattr(args, "seed", None) is not None:
        net.params = net.params.with_(seed=int(args.seed))
    return net


def _cmd_build(args: argparse.Namespace) -> int:
    from smartshapes.core.progress import progress
    from smartshapes.waterfalls.export import write_outputs
    from smartshapes.waterfalls.pipeline import build_scene

    out = Path(args.output)
    if out.resolve() in (Path(args.scene).resolve(), Path(args.terrain).resolve()):
        raise BadInput(f"-o {out} is an input file; the inputs are never modified, choose an output folder")
    steps = ["load", "pipeline", "write"]
    result = None
    terrain = net = None
    for step in progress(steps, desc="waterfalls build", unit="stage"):
        if step == "load":
            terrain = _load_terrain(args)
            net = _load_scene(args)
        elif step == "pipeline":
            assert net is not None  # by construction: the load step ran first
            result = build_scene(net, terrain)
        else:
            write_outputs(result, out)
    assert result is not None and terrain is not None  # by construction: every step ran
    t = result.timings
    check = result.check()
    print(
        f"waterfalls build: {len(result.graph.arcs)} arcs, {sum(a.segments for a in result.waterfall.arcs.values())} segments, "
        f"{int(result.maps.water.sum())} water cells on a {terrain.shape[0]}x{terrain.shape[1]} grid -> {out}"
    )
    print("timings (ms): " + ", ".join(f"{k} {1000 * t[k]:.0f}" for k in ("G", "W", "M", "terrain", "speed", "maps", "total")))
    if not check["ok"]:
        print(f"note: {_summary(check)} (details in {out / 'report.json'})")
    return 0


def _summary(check: dict) -> str:
    parts = []
    low = check["downhill"]["lowered_points"] + check["downhill"]["lowered_pools"]
    up = check["downhill"]["raised_points"] + check["downhill"]["raised_pools"]
    if low or up:
        parts.append(f"{len(low)} point(s)/pool(s) lowered and {len(up)} raised to the minimum slope (least change)")
    if check["loops"]:
        parts.append(f"{len(check['loops'])} loop(s) removed: " + ", ".join(lp["removed"] for lp in check["loops"]))
    if check["conservation"]["worst_m3s"] > 1e-9:
        parts.append(f"flow not conserved (worst {check['conservation']['worst_m3s']:.3g} m3/s)")
    if check["implausible"]:
        ctrls = sorted({s["controller"] for s in check["implausible"]})
        parts.append(f"{len(check['implausible'])} implausible segment(s) in {', '.join(ctrls)}")
    return "; ".join(parts) or "coherent"


def _cmd_check(args: argparse.Namespace) -> int:
    from smartshapes.waterfalls.hydraulics import build_hydraulic_graph
    from smartshapes.waterfalls.network import build_waterfall_network
    from smartshapes.waterfalls.pipeline import check_scene
    from smartshapes.waterfalls.slope import correct_slopes

    terrain = _load_terrain(args)
    net = _load_scene(args)
    net.validate_on(terrain)
    corrected = correct_slopes(net, terrain)
    graph = build_hydraulic_graph(corrected)
    W = build_waterfall_network(corrected, graph, terrain)
    rep = check_scene(corrected, graph, W)
    if args.json:
        print(json.dumps(rep, indent=2, default=float))
    else:
        d = rep["downhill"]
        moved = d["lowered_points"] + d["raised_points"]
        print(
            f"downhill: {len(moved)} point(s) and {len(d['lowered_pools']) + len(d['raised_pools'])} pool(s) off the minimum slope, moved with the least change"
            + ("" if not moved else ": " + ", ".join(f"{x['point']} ({x['from']:.2f} -> {x['to']:.2f} m)" for x in moved[:8]))
        )
        print(f"loops: {len(rep['loops'])}" + ("" if not rep["loops"] else " (removed " + ", ".join(lp["removed"] for lp in rep["loops"]) + ")"))
        print(
            f"flow conservation: worst |in - out| = {rep['conservation']['worst_m3s']:.3g} m3/s over {len(rep['conservation']['per_node'])} node(s)"
        )
        imp = rep["implausible"]
        print(f"implausible segments: {len(imp)}" + ("" if not imp else " in " + ", ".join(sorted({s["controller"] for s in imp}))))
        for note in rep["notes"]:
            print(f"note: {note}")
        print("coherent" if rep["ok"] else "not coherent as written (build corrects slopes and removes loops)")
    return 0 if rep["ok"] else 1


def register(parser: argparse.ArgumentParser) -> None:
    """Add the waterfalls verbs to the ``smartshapes waterfalls`` sub-parser."""
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    p = sub.add_parser(
        "build",
        help="run the whole pipeline: hydraulic graph, waterfall network, mesh, maps, carved terrain",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", type=Path, help="SCENE.json: named control points and typed controllers (see smartshapes.waterfalls.controllers)")
    _terrain_args(p)
    p.add_argument("--output", "-o", required=True, type=Path, help="output folder (written atomically; replaced if it exists)")
    p.add_argument(
        "--seed", type=ct.seed(), default=None, help="seed of the Perlin random cost of the trajectories (default: the scene's params.seed)"
    )
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("check", help="report downhill violations, loops, flow conservation and implausible segments (exit 1 if any)")
    p.add_argument("scene", type=Path, help="SCENE.json")
    _terrain_args(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--seed", type=ct.seed(), default=None, help="seed of the random cost (default: the scene's)")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("example", help="generate a controller network on the terrain's drainage (channels, pools in depressions, falls where steep)")
    _terrain_args(p)
    p.add_argument("--output", "-o", required=True, type=Path, help="SCENE.json to write")
    p.add_argument("--seed", type=ct.seed(), default=0, help="random seed: the same seed gives the same scene (default 0)")
    p.add_argument("--controllers", type=ct.count(1000), default=12, help="most contact reaches (default 12)")
    p.add_argument(
        "--falls", type=ct.integer(0, 100), default=1, help="most free falls, where a channel is steeper than every contact type (default 1)"
    )
    p.add_argument(
        "--runoff",
        type=ct.positive(hi=1e6),
        default=0.02,
        help="flow per drainage area, m^3/s per km^2 (default 0.02, bankfull-like; widths grow as sqrt(flow))",
    )
    p.set_defaults(func=ct.handler("smartshapes.examples.verbs:waterfalls_example"))
    parser.set_defaults(func=lambda args, _p=parser: (_p.print_help(), 0)[1])
