"""The ``worldbrush`` part of ``smartshapes demo``: learn colors from an example world, paint a larger one.

1. :func:`smartshapes.examples.world.village_world` makes an exemplar (a village, a clustered
   forest, rocks along a river, an elevation map).
2. The pipette learns three colors: *village* (houses and garden trees), *forest* (trees) and
   *riverbank* (rocks, by PCF and by their distance to the river, a GCF).
3. A world twice as large, with its own river, is painted with every tool: paste (village, with
   an influence margin), brush (forest), gradient (forest to village), paste in a polygon (the
   river corridor, riverbank), stretch (the village) and move (a block of forest).
4. PNG renders of both worlds and PCF plots (matplotlib) comparing exemplar and result.

The calibration uses fewer iterations than the CLI's pipette (6 instead of 16) so the section
stays within a few seconds; the JSON outputs are deterministic in the seed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smartshapes.demo import DemoItem, register_section

__all__ = ["worldbrush_section"]


def _pcf_plot(path: Path, panels) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from smartshapes.core.io import write_bytes_atomic
    from smartshapes.worldbrush.descriptors import pcf_kernel

    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.2), dpi=100)
    maes = {}
    for ax, (title, (P0, W0), (P1, W1), rmax) in zip(np.atleast_1d(axes), panels):
        r = np.linspace(rmax / 64, rmax, 64)
        g0 = pcf_kernel(P0, W0, r)
        g1 = pcf_kernel(P1, W1, r)
        maes[title] = float(np.mean(np.abs(g1 - g0)))
        ax.plot(r, g0, "k-", label=f"exemplar (n={len(P0)})")
        ax.plot(r, g1, "C3--", label=f"painted (n={len(P1)})")
        ax.axhline(1.0, color="0.7", lw=0.8)
        ax.set_title(f"{title}: MAE {maes[title]:.2f}", fontsize=10)
        ax.set_xlabel("r (m)")
        ax.set_ylabel("g(r)")
        ax.legend(fontsize=8)
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())
    return maes


def worldbrush_section(out_dir: Path, seed: int) -> list[DemoItem]:
    """Write the exemplar, the palette, the painted world, renders and PCF plots into ``out_dir``."""
    import shapely
    from shapely.geometry import LineString

    from smartshapes.examples.world import river_polyline, village_world
    from smartshapes.worldbrush import Graph, Palette, World, brush, gradient, move, paste, pipette, rect_zone, stretch
    from smartshapes.worldbrush.io import save_palette, save_world
    from smartshapes.worldbrush.render import render_png
    from smartshapes.worldbrush.zones import Zone

    out_dir = Path(out_dir).resolve()
    rng = np.random.default_rng(seed)
    ex = village_world(seed)
    W, H = ex.extent[1], ex.extent[3]
    exemplar_json = save_world(ex, out_dir / "exemplar.json")
    exemplar_png = render_png(ex, out_dir / "exemplar.png", width=720)
    fast = dict(iterations=6, repeats=1)
    vx, vy = 0.25 * W, 0.78 * H
    vr = 0.17 * min(W, H) + 10
    village_zone = rect_zone(max(0, vx - vr), max(0, vy - vr), min(W, vx + vr), min(H, vy + vr))
    village = pipette(ex, village_zone, "village", types=["house", "tree"]).calibrated(rng=rng, **fast)
    forest_zone = rect_zone(0.6 * W, 0.0, W, 0.4 * H)
    forest = pipette(ex, forest_zone, "forest", types=["tree"]).calibrated(rng=rng, **fast)
    riverbank = pipette(ex, rect_zone(0, 0, W, H), "riverbank", types=["rock"], interactions="rock:pcf:rock,rock:gcf:river").calibrated(
        rng=rng, **fast
    )
    palette = Palette([village, forest, riverbank])
    palette_json = save_palette(palette, out_dir / "palette.json")

    # the larger world: its own river and elevation, nothing else yet
    big_ext = (0.0, 2 * W, 0.0, 2 * H)
    river = river_polyline(big_ext, seed + 1)
    elev_src = village_world(seed + 1, size=(2 * W, 2 * H)).maps["elevation"]
    world = World(big_ext, ["house", "tree", "rock"], graphs=[Graph("river", river)], maps={"elevation": elev_src})
    steps = {}
    world, rep = paste(world, village, rect_zone(0.08 * W, 1.3 * H, 0.55 * W, 1.9 * H), influence=10.0, rng=rng)
    steps["paste village"] = {k: v["count"] for k, v in rep["types"].items()}
    stroke = np.array([[1.0 * W, 1.75 * H], [1.35 * W, 1.55 * H], [1.75 * W, 1.7 * H]])
    world, rep = brush(world, forest, stroke, 0.12 * H, rng=rng)
    steps["brush forest"] = {"dabs": len(rep["dabs"]), "added": sum(d["added"] for d in rep["dabs"])}
    world, rep = gradient(world, forest, village, rect_zone(1.05 * W, 0.08 * H, 1.95 * W, 0.55 * H), 5, rng=rng)
    steps["gradient forest->village"] = {f"slice {i}": s["counts"] for i, s in enumerate(rep["slices"])}
    corridor = Zone(shapely.intersection(LineString(river).buffer(12.0), shapely.box(*[big_ext[i] for i in (0, 2, 1, 3)])))
    world, rep = paste(world, riverbank, corridor, rng=rng)
    steps["paste riverbank"] = {k: v["count"] for k, v in rep["types"].items()}
    world, rep = stretch(world, rect_zone(0.08 * W, 1.3 * H, 0.55 * W, 1.9 * H), "x", 0.12 * W, rng=rng, color=village)
    steps["stretch village"] = {"moved": rep["moved"], "added": rep["added"]}
    world, rep = move(world, rect_zone(1.2 * W, 1.45 * H, 1.45 * W, 1.75 * H), (0.0, -0.12 * H), rng=rng, color=forest)
    steps["move forest block"] = {"selected": rep["selected"], "kept_identity": rep["kept_identity"], "discarded": rep["discarded"]}
    painted_json = save_world(world, out_dir / "painted.json")
    painted_png = render_png(world, out_dir / "painted.png", width=960)

    def pts(w, t, zone):
        m = (w.kind == w.type_index(t)) & zone.contains(w.xy)
        x0, x1, y0, y1 = zone.extent
        return w.xy[m], (x0, x1, y0, y1)

    pasted = rect_zone(0.1 * W, 1.32 * H, 0.5 * W, 1.88 * H)
    brushed = rect_zone(1.05 * W, 1.6 * H, 1.65 * W, 1.82 * H)
    maes = _pcf_plot(
        out_dir / "pcf.png",
        [
            ("house-house (village)", pts(ex, "house", village_zone), pts(world, "house", pasted), 40.0),
            ("tree-tree (forest)", pts(ex, "tree", forest_zone), pts(world, "tree", brushed), 25.0),
        ],
    )
    counts = world.counts()
    return [
        DemoItem(
            "Exemplar world",
            exemplar_png,
            f"Procedural exemplar (seed {seed}): {ex.counts()['house']} houses (regular), {ex.counts()['tree']} trees (clustered), {ex.counts()['rock']} rocks along the river.",
            {"elements": ex.counts()},
        ),
        DemoItem(
            "Exemplar (JSON world)",
            exemplar_json,
            "The exemplar as a JSON world: typed elements, river and road graphs, an elevation map.",
            {"elements": len(ex)},
        ),
        DemoItem(
            "Palette",
            palette_json,
            "Colors learned with the pipette and calibrated: village (houses + garden trees), forest (trees), riverbank (rocks; PCF and GCF to the river).",
            {
                c.name: {"types": c.types, "intensity_per_ha": {t: round(v * 1e4, 2) for t, v in c.intensity.items()}, "active": c.active}
                for c in palette
            },
        ),
        DemoItem(
            "Painted world",
            painted_png,
            "A world 4x larger painted with every tool: pasted village (then stretched), brushed forest (a block of it moved), a forest-to-village gradient, riverbank rocks pasted in the river corridor.",
            {"elements": counts, "steps": steps},
        ),
        DemoItem("Painted world (JSON)", painted_json, f"{len(world)} elements.", {"elements": counts}),
        DemoItem(
            "PCF: exemplar vs painted",
            out_dir / "pcf.png",
            "Kernel PCFs (spatstat conventions) of the exemplar zones and of the painted ones; MAE over the plotted range.",
            {"pcf_mae": maes},
        ),
    ]


register_section("worldbrush", "Worldbrush: learn distribution colors and paint a world (thesis 3.3)", worldbrush_section)
