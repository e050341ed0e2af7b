"""The ``grammars`` part of ``smartshapes demo``: each library object before and after a scripted edit sequence, beside the naive result.

For the tree, the house, the forest, the village, the flock and the scene (thesis Figs. 3.33-3.41)
a short sequence of user edits -- global and local, in both orders -- is applied twice: once
interpreted by the object's deformation grammar, once naively (each element deformed on its own,
Fig. 3.4). Each item is a PNG with three panels (initial, grammar, naive) captioned with the
number of coherency violations of each result, plus a GLB of the grammar result. A last item
shows persistent editing (Fig. 3.42): a bent tree lost in a global squeeze of the forest, and
kept when it was tagged persistent.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from smartshapes.demo import DemoItem, register_section

__all__ = ["grammars_section", "EDIT_SCRIPTS"]


def _panels(path: Path, roots, titles, *, size: int = 380, elevation: float = 25.0) -> Path:
    """Three (or more) renders side by side, framed alike, in one PNG."""
    from PIL import Image

    from smartshapes.core.io import write_bytes_atomic
    from smartshapes.grammars.render import object_meshes, render_png

    pts = np.concatenate([V for r in roots for V, _, _ in object_meshes(r).values()])
    bounds = (pts.min(axis=0), pts.max(axis=0))
    images: list[Image.Image] = []
    for r, t in zip(roots, titles):
        buf = path.with_suffix(f".{len(images)}.tmp.png")
        render_png(r, buf, size=size, elevation=elevation, title=t, bounds=bounds)
        images.append(Image.open(buf).convert("RGB"))
        buf.unlink()
    sheet = Image.new("RGB", (size * len(images), size), (240, 243, 247))
    for i, im in enumerate(images):
        sheet.paste(im, (i * size, 0))
    out = io.BytesIO()
    sheet.save(out, format="PNG", optimize=False)
    return write_bytes_atomic(path, out.getvalue())


def _tree_edits(root):
    from smartshapes.grammars import Sculpt, Translate

    b = root.children[0].children[1].children[0]
    twig = root.of_type("branch")[-1]
    L = np.linalg.norm(twig.params["end"] - twig.params["start"])
    u = (twig.params["end"] - twig.params["start"]) / L
    return [
        (None, Sculpt([0.0, 0.0, 5.0], [1.6, 0.4, 0.0], 3.0)),  # global sculpt (Fig. 3.33)
        (b.id, Sculpt(b.params["start"], [0.5, -0.4, 0.3], 1.2)),  # local edit of a sub-branch (Fig. 3.34)
        (twig.id, Translate(2.4 * L * u)),  # stretch a twig past its split length (Fig. 3.34d)
    ]


def _house_edits(root):
    from smartshapes.grammars import Sculpt, Translate

    roof = root.children[-1]
    wall = root.children[0].children[1]
    return [
        (roof.id, Translate([0.0, 0.0, 3.5])),  # roof drag: vertical house scale -> last floor, which splits
        (wall.id, Translate([2.5, 0.0, 0.0])),  # wall drag: horizontal extrusion, roof rebuilt
        (None, Sculpt([6.0, 3.0, 4.0], [1.5, 1.0, 1.0], 5.0)),  # a global sculpt
    ]


def _forest_edits(root):
    from smartshapes.grammars import Scale, Sculpt

    return [(None, Sculpt([-8.0, 0.0, 0.0], [9.0, 0.0, 0.0], 16.0)), (None, Scale([1.3, 0.8, 1.0], [0.0, 0.0, 0.0]))]


def _village_edits(root):
    from smartshapes.grammars import Scale, Sculpt

    return [(None, Scale([0.6, 0.75, 1.0], [0.0, 0.0, 0.0])), (None, Sculpt([20.0, 0.0, 0.0], [14.0, 0.0, 0.0], 30.0))]


def _flock_edits(root):
    from smartshapes.grammars import Scale, Sculpt

    c = np.mean([b.params["position"] for b in root.children], axis=0)
    return [(None, Sculpt(c, [0.0, 0.0, 3.0], 6.0)), (None, Scale([0.75, 0.75, 0.75], c))]


def _scene_edits(root):
    from smartshapes.grammars import Sculpt, Translate

    v = root.children[1]
    return [(None, Sculpt([0.0, 0.0, 15.0], [10.0, 0.0, -6.0], 40.0)), (v.id, Translate([-12.0, 4.0, 0.0]))]


#: name -> (kind, size, grammar, edit script, caption)
EDIT_SCRIPTS = {
    "tree": ("tree", 121, "tree", _tree_edits, "a global sculpt, a local sculpt of a sub-branch at its base, a twig stretched 2.4x"),
    "house": ("house", 2, "house", _house_edits, "roof dragged up 3.5 m, a wall dragged out 2.5 m, a global sculpt"),
    "forest": ("forest", 350, "forest", _forest_edits, "a sculpt pushing trees right, then a stretch in x and squeeze in y"),
    "village": ("houses", 18, "houses", _village_edits, "a squeeze, then a sculpt stretching the east"),
    "flock": ("flock", 300, "flock", _flock_edits, "a sculpt lifting the middle, then a squeeze of the whole flock"),
    "scene": ("scene", 360, "scene", _scene_edits, "one gesture over everything, then the village moved into the forest"),
}


def grammars_section(out_dir: Path, seed: int) -> list[DemoItem]:
    """Demo section ``grammars``: before / grammar / naive for each library object, GLB exports, persistence."""
    from smartshapes.grammars import deform, get_grammar, naive_deform, save_object
    from smartshapes.grammars.render import export_object
    from smartshapes.grammars.tools import new_object

    items: list[DemoItem] = []
    for name, (kind, size, gname, script, caption) in EDIT_SCRIPTS.items():
        g = get_grammar(gname)
        root = new_object(kind, seed=seed, size=size)
        state, naive = root, root
        for eid, d in script(root):
            state = deform(g, state, d, element=eid).root
            naive_target = eid if eid is None or any(e.id == eid for e in naive.preorder()) else None
            naive = naive_deform(g, naive, d, element=naive_target)
        vg, vn = g.checks.violations(state), g.checks.violations(naive)
        png = _panels(
            out_dir / f"{name}.png",
            [root, state, naive],
            ["initial", f"grammar: {len(vg)} violations", f"naive: {len(vn)} violations"],
            elevation=35.0 if name in ("forest", "village", "scene") else 20.0,
        )
        glb = export_object(state, out_dir / f"{name}.glb")
        save_object(state, out_dir / f"{name}.json")
        figures = {"elements_before": len(root), "elements_after": len(state), "violations_grammar": len(vg), "violations_naive": len(vn)}
        naive_checks = sorted({v.check for v in vn})
        items.append(
            DemoItem(
                f"{name.capitalize()}: grammar vs naive",
                png,
                f"{caption}. Left: initial; middle: interpreted by the '{gname}' grammar ({len(vg)} coherency violations); "
                f"right: the same edits applied naively ({len(vn)} violations: {', '.join(naive_checks[:4]) or 'none'}).",
                figures,
            )
        )
        items.append(
            DemoItem(
                f"{name.capitalize()} after the edits (GLB)",
                glb,
                f"The grammar result with colours: {len(state)} elements.",
                {"elements": len(state)},
            )
        )
    items.append(_persistence(out_dir, seed))
    return items


def _persistence(out_dir: Path, seed: int) -> DemoItem:
    """Fig. 3.42: local edit, then a global squeeze, without and with the persistent tag."""
    from smartshapes.grammars.library.generators import forest
    from smartshapes.grammars import Scale, Sculpt, deform, get_grammar
    from smartshapes.grammars.persistence import rigid_residual, shape_signature

    from smartshapes.grammars import Colour
    from smartshapes.grammars.library.colour import crown_centres

    g = get_grammar("forest")
    f = forest(130, seed=seed)
    orange = [0.95, 0.55, 0.1]
    squeeze = Scale([0.55, 0.55, 1.0], np.r_[np.asarray(f.params["boundary"]).mean(axis=0), 0.0])  # type: ignore[arg-type]
    chosen = None

    def edit(t, persistent=False):
        """Paint the tree orange (so it shows), then bend it."""
        painted = deform(g, f, Colour(orange, crown_centres([t])[0], 0.5), element=t.id).root
        top = t.params["origin"] + np.array([0, 0, 0.8 * t.params["height"]])
        return deform(g, painted, Sculpt(top, [2.0, 0.8, 0.0], 3.5), element=t.id, persistent=persistent).root

    for t in f.children[len(f.children) // 3 :]:
        local = edit(t)
        lost = deform(g, local, squeeze).root
        if all(c.id != t.id for c in lost.children):
            chosen = (t, local, lost)
            break
    if chosen is None:  # every edited tree survived: show the last one anyway
        t = f.children[-1]
        local = edit(t)
        chosen = (t, local, deform(g, local, squeeze).root)
    t, local, lost = chosen
    kept_local = edit(t, persistent=True)
    kept = deform(g, kept_local, squeeze).root
    residual = rigid_residual(shape_signature(kept_local.find(t.id)), shape_signature(kept.find(t.id)))
    png = _panels(
        out_dir / "persistence.png",
        [f, local, lost, kept],
        ["(a) initial", "(b) one tree bent", "(c) squeeze: edit lost", "(d) persistent: kept"],
        size=320,
        elevation=55.0,
    )
    return DemoItem(
        "Persistent editing (Fig. 3.42)",
        png,
        f"Tree {t.id} is painted orange and bent (b); a global squeeze re-distributes the forest and merges it away (c); tagged persistent, it survives the same squeeze "
        f"with its shape (d; largest deviation from a rigid motion {residual:.1e} m).",
        {"tree": t.id, "lost_without_tag": all(c.id != t.id for c in lost.children), "shape_residual_m": float(residual)},
    )


register_section("grammars", "Deformation grammars (thesis 3.4)", grammars_section)
