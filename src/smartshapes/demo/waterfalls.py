"""``smartshapes demo`` section: a waterfall network over the procedural terrain, layer by layer.

Builds an example network (:func:`smartshapes.examples.waterfall_scene.example_network`, with
free falls and pools) over :func:`smartshapes.examples.terrain.fbm_terrain`, runs the whole
pipeline, renders each layer top-down (thesis Figs. 4.3 / 4.21: controllers, hydraulic graph,
types, carved terrain, speed, foam) and writes the build folder (network.json, water.glb,
terrain files, maps) as ``smartshapes waterfalls build`` does. Deterministic in the seed (the
demo's report.json leaves timings out).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smartshapes.demo import DemoItem, register_section

__all__ = ["waterfalls_section"]


def waterfalls_section(out_dir: Path, seed: int) -> list[DemoItem]:
    """Run the waterfall pipeline on the example terrain and describe every file it wrote."""
    from smartshapes.examples.terrain import fbm_terrain
    from smartshapes.examples.waterfall_scene import example_network
    from smartshapes.waterfalls import build_scene, metric_terrain, save_scene, write_outputs
    from smartshapes.waterfalls.classification import TYPES
    from smartshapes.waterfalls.render import render_layers

    T = metric_terrain(fbm_terrain((161, 161), cell_size=5.0, seed=seed, relief=220.0))
    # runoff 10 m^3/s per km^2, a flash flood (small catchments record such peaks): on this 0.8 km
    # map the channels drain 0.1 km^2 at most, and at the usual 0.02 their 1 m width would not read
    net = example_network(T, seed=seed, max_controllers=10, falls=2, fall_grade=0.25, runoff=10.0)
    scene_path = save_scene(net, out_dir / "scene.json")
    R = build_scene(net, T)
    build = write_outputs(R, out_dir / "build", timings=False)
    import json

    R_render = json.loads((build / "report.json").read_text())["render"]
    layers = render_layers(R, out_dir)
    check = R.check()
    kinds = [c.type for c in net.controllers.values()]
    W = R.waterfall
    types = sorted({TYPES[k] for a in W.arcs.values() for k in a.kappa})
    n_seg = int(sum(a.segments for a in W.arcs.values()))
    water = int(R.maps.water.sum())
    carve = R.adaptation.carved - T.z
    figs = {
        "contacts": kinds.count("contact"),
        "free_falls": kinds.count("free_fall"),
        "pools": kinds.count("pool"),
        "segments": n_seg,
        "water_cells": water,
        "flow_conservation_m3s": check["conservation"]["worst_m3s"],
        "implausible_segments": len(check["implausible"]),
        "deepest_cut_m": float(-np.nanmin(carve)),
        "watertight_joins": int(sum(j["watertight"] for j in R.mesh.joins.values())),
        "joins": len(R.mesh.joins),
    }
    cap = {
        "controllers": f"{figs['contacts']} contacts, {figs['free_falls']} free falls and {figs['pools']} pools placed along the terrain's drainage (flow routing on the filled DEM); cardinal splines through shared control points.",
        "graph": f"{len(R.graph.nodes)} nodes and {len(R.graph.arcs)} arcs; flows by Eqs. 4.1-4.2 at branches, equal shares at pools; conserved to {check['conservation']['worst_m3s']:.1g} m3/s.",
        "types": f"{n_seg} fine segments typed by the slope-flow diagram (Table 4.1): {', '.join(types)}; {len(check['implausible'])} implausible.",
        "carved": f"Constrained Poisson diffusion of height differences, bounded by the riverbed: beds under the water, banks never lowered, the far field untouched; deepest cut {figs['deepest_cut_m']:.2f} m.",
        "speed": "Eq. 4.7 across ribbons, Eqs. 4.8-4.9 in branches, stable fluids in pools (free falls are animated ballistically instead).",
        "foam": "Table 4.1 foam values per type, Gaussian-filtered at type transitions; pools inherit the foam of the falls that feed them.",
    }
    items = [
        DemoItem(f"Layer: {k}", layers[k], cap[k], figs if k == "controllers" else {})
        for k in ("controllers", "graph", "types", "carved", "speed", "foam")
    ]
    items += [
        DemoItem(
            "Scene (SCENE.json)",
            scene_path,
            "The controller network as a scene file: named control points and typed controllers.",
            {"points": len(net.points)},
        ),
        DemoItem(
            "Water mesh (GLB)",
            build / "water.glb",
            f"The integration mesh M with per-vertex type, flow, speed, foam, rocks and waves: {R.mesh.vertices.shape[0]} vertices, {R.mesh.faces.shape[0]} triangles; {figs['watertight_joins']} of {figs['joins']} joins watertight.",
            {"vertices": int(R.mesh.vertices.shape[0]), "faces": int(R.mesh.faces.shape[0])},
        ),
        DemoItem(
            "Hydraulic and waterfall network (JSON)",
            build / "network.json",
            "Nodes (source / well / branch / pool), arcs with flows, and every fine segment's type, slope, flow, speed, width and depth.",
        ),
        DemoItem(
            "3D view (render.png)",
            build / "render.png",
            f"Oblique offscreen 3D view of the carved terrain (heights x{R_render['exaggeration']:.1f}) with the water mesh coloured by type and whitened by its foam (Table 4.1), as in the thesis's Figs. 4.19-4.21; drawn by a Numba z-buffer rasteriser, no GPU.",
            {"water_pixels": R_render["water_pixels"]},
        ),
        DemoItem(
            "Carved terrain (16-bit PNG)",
            build / "terrain.png",
            "The adapted heightfield on the input grid, metric range in the PNG text chunk (also terrain.npy, terrain.asc).",
        ),
        DemoItem("Types map (PNG)", build / "maps" / "types.png", "The type of each water cell, rendered top-down at the terrain resolution."),
        DemoItem("Build report (JSON)", build / "report.json", "Coherency check, counts, mesh joins and parameters of this build."),
    ]
    return items


register_section("waterfalls", "Waterfall scenes: controllers, hydraulic graph, types, carved terrain (thesis 4.2)", waterfalls_section)
