"""Visual representation of grammar objects: coloured meshes, GLB / OBJ export, PNG previews.

:func:`object_meshes` turns any library object (tree, forest, house, village, flock, scene, and
naive results) into a few coloured parts, built for all elements of a kind at once:

* ``bark``: one cylinder per branch (:func:`smartshapes.objects.tree.tree_mesh`'s layout; a
  branch's own ``vertices``, written by the naive deformation, are used as they are), and a
  trunk for each lightweight forest tree;
* ``foliage``: a low-poly crown per lightweight tree, a leaf cluster at each twig of a tree with
  branches, in each tree's ``foliage`` colour;
* ``walls`` (boxes), ``windows`` (quads just outside their wall), ``roofs`` (gable prisms);
* ``birds``: a small arrow-head along each bird's heading, scaled by its size.

:func:`export_object` writes GLB (with face colours) or OBJ (geometry, one object per part)
atomically; :func:`render_png` draws an orthographic, flat-shaded preview (painter's algorithm,
matplotlib), used by the demo.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput, UnsupportedFormat

__all__ = ["object_meshes", "object_meshes_with_owners", "export_object", "render_png", "PART_COLOURS"]

PART_COLOURS = {
    "bark": (115, 79, 48),
    "foliage": (69, 140, 56),
    "walls": (226, 214, 190),
    "windows": (60, 92, 140),
    "roofs": (150, 58, 42),
    "birds": (40, 40, 46),
}
SIDES = 8


def _ico(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _instances(V0: np.ndarray, F0: np.ndarray, centres: np.ndarray, scales: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = len(centres)
    V = (V0[None] * np.asarray(scales).reshape(n, -1)[:, None, :] + centres[:, None, :]).reshape(-1, 3)
    F = (F0[None] + (np.arange(n) * len(V0))[:, None, None]).reshape(-1, 3)
    return V, F


def _colours(rgb, n_faces_each: int, count: int) -> np.ndarray:
    c = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    if c.max() <= 1.0:
        c = c * 255.0
    c = np.clip(np.round(c), 0, 255).astype(np.uint8)
    if len(c) == 1:
        c = np.repeat(c, count, axis=0)
    return np.repeat(c, n_faces_each, axis=0)


class _Parts:
    """Parts under construction; each face remembers the element it draws (for picking)."""

    def __init__(self) -> None:
        self.parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = {}
        self.ids: list[str] = []

    def add(self, name: str, V: np.ndarray, F: np.ndarray, C: np.ndarray, owners: list[Element], per: int) -> None:
        """Faces ``per`` at a time belong to ``owners`` (one element per instance)."""
        if len(F):
            base = len(self.ids)
            self.ids.extend(e.id for e in owners)
            self.parts.setdefault(name, []).append((V, F, C, np.repeat(np.arange(base, base + len(owners)), per)))

    def merged(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        out = {}
        for name, items in self.parts.items():
            Vs, Fs, Cs, Os, off = [], [], [], [], 0
            for V, F, C, O in items:
                Vs.append(V)
                Fs.append(F + off)
                Cs.append(C)
                Os.append(O)
                off += len(V)
            out[name] = (np.concatenate(Vs), np.concatenate(Fs).astype(np.int64), np.concatenate(Cs), np.concatenate(Os))
        return out


def _branches(parts: _Parts, branches: list[Element]) -> None:
    from smartshapes.core.primitives import cylinders as _cylinders

    if not branches:
        return
    S = np.array([b.params["start"] for b in branches], dtype=np.float64)
    E = np.array([b.params["end"] for b in branches], dtype=np.float64)
    R = np.array([float(b.params["radius"]) for b in branches])
    V, F = _cylinders(S, E, R, SIDES)
    per = 2 * SIDES + 2
    V = V.reshape(len(branches), per, 3)
    for i, b in enumerate(branches):
        if "vertices" in b.params:
            W = np.asarray(b.params["vertices"], dtype=np.float64)
            if W.shape == (per, 3):
                V[i] = W
            else:  # a mesh of another resolution: its own cylinder layout
                V[i] = _cylinders(S[i : i + 1], E[i : i + 1], R[i : i + 1], SIDES)[0]
    parts.add("bark", V.reshape(-1, 3), F, _colours(PART_COLOURS["bark"], 4 * SIDES, len(branches)), branches, 4 * SIDES)
    # leaf clusters at the twigs
    twigs = [i for i, b in enumerate(branches) if not any(c.type == "branch" for c in b.children)]
    if twigs:
        tree_of = []
        for i in twigs:
            t = branches[i]
            while t.parent is not None and t.type != "tree":
                t = t.parent
            tree_of.append(t)
        idx = np.array(twigs)
        L = np.linalg.norm(E[idx] - S[idx], axis=1)
        V0, F0 = _ico(0)
        Vl, Fl = _instances(V0, F0, E[idx], np.maximum(0.45 * L, 3 * R[idx])[:, None])
        fol = np.array([np.asarray(t.params.get("foliage", (0.27, 0.55, 0.22)), dtype=np.float64) for t in tree_of])
        parts.add("foliage", Vl, Fl, _colours(fol, len(F0), len(idx)), [branches[i] for i in twigs], len(F0))


def _light_trees(parts: _Parts, trees: list[Element]) -> None:
    from smartshapes.core.primitives import cylinders as _cylinders

    if not trees:
        return
    O = np.array([t.params["origin"] for t in trees], dtype=np.float64)
    H = np.array([float(t.params.get("height", 4.5)) for t in trees])
    top = O + np.column_stack([np.zeros((len(trees), 2)), 0.5 * H])
    V, F = _cylinders(O, top, 0.04 * H, 6)
    parts.add("bark", V, F, _colours(PART_COLOURS["bark"], 24, len(trees)), trees, 24)
    V0, F0 = _ico(1)
    centre = O + np.column_stack([np.zeros((len(trees), 2)), 0.68 * H])
    scale = np.column_stack([0.3 * H, 0.3 * H, 0.36 * H])
    Vc, Fc = _instances(V0, F0, centre, scale)
    fol = np.array([np.asarray(t.params.get("foliage", (0.27, 0.55, 0.22)), dtype=np.float64) for t in trees])
    parts.add("foliage", Vc, Fc, _colours(fol, len(F0), len(trees)), trees, len(F0))


_BOX_F = np.array(
    [[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6], [0, 4, 5], [0, 5, 1], [1, 5, 6], [1, 6, 2], [2, 6, 7], [2, 7, 3], [3, 7, 4], [3, 4, 0]]
)


def _walls(parts: _Parts, walls: list[Element], thickness: float = 0.25) -> None:
    if not walls:
        return
    S = np.array([w.params["start"] for w in walls], dtype=np.float64)
    E = np.array([w.params["end"] for w in walls], dtype=np.float64)
    H = np.array([float(w.params["height"]) for w in walls])
    d = E - S
    n = np.column_stack([-d[:, 1], d[:, 0], np.zeros(len(d))])  # inward for a ccw footprint
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    up = np.column_stack([np.zeros((len(d), 2)), H])
    ins = n * thickness
    V = np.stack([S, E, E + ins, S + ins, S + up, E + up, E + ins + up, S + ins + up], axis=1).reshape(-1, 3)
    F = (_BOX_F[None] + (np.arange(len(walls)) * 8)[:, None, None]).reshape(-1, 3)
    parts.add("walls", V, F, _colours(PART_COLOURS["walls"], 12, len(walls)), walls, 12)


def _windows(parts: _Parts, windows: list[Element]) -> None:
    good = [w for w in windows if w.parent is not None and (w.parent.type == "wall" or "corners" in w.parent.params)]
    if not good:
        return
    C = np.array([w.params["center"] for w in good], dtype=np.float64)
    W = np.array([float(w.params["width"]) for w in good])
    Hh = np.array([float(w.params["height"]) for w in good])
    along = []
    for w in good:
        if w.parent.type == "wall":  # windows are openings of their wall
            e = (np.asarray(w.parent.params["end"], dtype=np.float64) - np.asarray(w.parent.params["start"], dtype=np.float64))[:2]
        else:  # older files: windows under the floor, wall k from corner k
            corners = np.asarray(w.parent.params["corners"], dtype=np.float64)
            k = int(w.params["wall"])
            e = corners[(k + 1) % len(corners)] - corners[k]
        along.append(np.r_[e / max(np.linalg.norm(e), 1e-12), 0.0])
    u = np.array(along)
    out = np.column_stack([u[:, 1], -u[:, 0], np.zeros(len(u))]) * 0.03
    z = np.array([0.0, 0.0, 1.0])
    a = C + out - 0.5 * W[:, None] * u - 0.5 * Hh[:, None] * z
    b = C + out + 0.5 * W[:, None] * u - 0.5 * Hh[:, None] * z
    c = C + out + 0.5 * W[:, None] * u + 0.5 * Hh[:, None] * z
    dd = C + out - 0.5 * W[:, None] * u + 0.5 * Hh[:, None] * z
    V = np.stack([a, b, c, dd], axis=1).reshape(-1, 3)
    F = (np.array([[0, 1, 2], [0, 2, 3]])[None] + (np.arange(len(good)) * 4)[:, None, None]).reshape(-1, 3)
    parts.add("windows", V, F, _colours(PART_COLOURS["windows"], 2, len(good)), good, 2)


def _gable(C: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, list[list[int]]]:
    """A gable prism on eave rectangle C (4, 3) with ridge R (2, 3): 6 vertices, 6 faces."""
    if np.linalg.norm(R[0, :2] - 0.5 * (C[0, :2] + C[3, :2])) < np.linalg.norm(R[0, :2] - 0.5 * (C[0, :2] + C[1, :2])):
        F = [[0, 1, 5], [0, 5, 4], [2, 3, 4], [2, 4, 5], [3, 0, 4], [1, 2, 5]]
    else:
        F = [[1, 2, 5], [1, 5, 4], [3, 0, 4], [3, 4, 5], [0, 1, 4], [2, 3, 5]]
    return np.vstack([C, R]), F


def _roofs(parts: _Parts, roofs: list[Element]) -> None:
    """One gable prism per wing of each roof (6 faces a wing; the faces of a roof all belong to it)."""
    if not roofs:
        return
    Vs, Fs, owners, per = [], [], [], []
    off = 0
    for r in roofs:
        wings = r.params.get("wings")
        ridges = r.params.get("ridges")
        if wings is None or ridges is None:
            wings = [np.asarray(r.params["corners"], dtype=np.float64)]
            ridges = [np.asarray(r.params["ridge"], dtype=np.float64)]
        for Cw, Rw in zip(np.asarray(wings, dtype=np.float64), np.asarray(ridges, dtype=np.float64)):
            V, F = _gable(Cw, Rw)
            Vs.append(V)
            Fs.append(np.asarray(F) + off)
            off += 6
            owners.append(r)
    V = np.concatenate(Vs)
    F = np.concatenate(Fs)
    parts.add("roofs", V, F, _colours(PART_COLOURS["roofs"], 6, len(owners)), owners, 6)


def _birds(parts: _Parts, birds: list[Element], radius: dict[str, float]) -> None:
    if not birds:
        return
    P = np.array([b.params["position"] for b in birds], dtype=np.float64)
    H = np.array([b.params["heading"] for b in birds], dtype=np.float64)
    H /= np.maximum(np.linalg.norm(H, axis=1, keepdims=True), 1e-12)
    s = np.array([radius.get(b.parent.id if b.parent is not None else "", 0.3) * float(b.params.get("size", 1.0)) for b in birds])
    side = np.cross(H, [0.0, 0.0, 1.0])
    bad = np.linalg.norm(side, axis=1) < 1e-9
    side[bad] = [0.0, 1.0, 0.0]
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    up = np.cross(side, H)
    nose = P + 1.2 * s[:, None] * H
    left = P - 0.6 * s[:, None] * H + 1.3 * s[:, None] * side
    right = P - 0.6 * s[:, None] * H - 1.3 * s[:, None] * side
    back = P - 0.4 * s[:, None] * H + 0.35 * s[:, None] * up
    V = np.stack([nose, left, right, back], axis=1).reshape(-1, 3)
    F = (np.array([[0, 1, 3], [0, 3, 2], [0, 2, 1], [1, 2, 3]])[None] + (np.arange(len(birds)) * 4)[:, None, None]).reshape(-1, 3)
    parts.add("birds", V, F, _colours(PART_COLOURS["birds"], 4, len(birds)), birds, 4)


def object_meshes_with_owners(root: Element) -> tuple[dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], list[str]]:
    """Like :func:`object_meshes`, with each face's element: ``({name: (V, F, C, owner (m,))}, ids)``.

    ``ids[owner[f]]`` is the id of the element face ``f`` draws (a branch, a tree, a wall, a
    window, a roof, a bird; leaf clusters belong to their twig).
    """
    if not isinstance(root, Element):
        raise BadInput(f"an Element is needed, got {type(root).__name__}")
    by: dict[str, list[Element]] = {}
    for e in root.preorder():
        by.setdefault(e.type, []).append(e)
    parts = _Parts()
    _branches(parts, by.get("branch", []))
    _light_trees(parts, [t for t in by.get("tree", []) if not any(c.type == "branch" for c in t.children)])
    _walls(parts, by.get("wall", []))
    _windows(parts, by.get("window", []))
    _roofs(parts, by.get("roof", []))
    radius = {f.id: float(f.params.get("bird_radius", 0.3)) for f in by.get("flock", [])}
    _birds(parts, by.get("bird", []), radius)
    out = parts.merged()
    if not out:
        raise BadInput(f"{root.type} {root.id} has nothing to draw (no branches, trees, walls, roofs or birds)")
    return out, parts.ids


def object_meshes(root: Element) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Coloured parts of an object: ``{name: (V (n, 3), F (m, 3), face colours (m, 3) uint8)}``."""
    parts, _ = object_meshes_with_owners(root)
    return {k: (V, F, C) for k, (V, F, C, _) in parts.items()}


def export_object(root: Element, path: str | os.PathLike[str]) -> Path:
    """Write the object's meshes as GLB (face colours, one node per part) or OBJ (one object per part), atomically."""
    import trimesh

    from smartshapes.core.io import save_mesh_parts, write_bytes_atomic

    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".glb", ".obj"):
        raise UnsupportedFormat(p, f"cannot export objects as {ext or '(no extension)'!r}", "use .glb or .obj")
    parts = object_meshes(root)
    if ext == ".obj":
        return save_mesh_parts({k: (V, F) for k, (V, F, _) in parts.items()}, p)
    scene = trimesh.Scene()
    for name, (V, F, C) in parts.items():
        m = trimesh.Trimesh(V, F, process=False, validate=False)
        m.visual.face_colors = np.column_stack([C, np.full(len(C), 255, dtype=np.uint8)])
        scene.add_geometry(m, node_name=name, geom_name=name)
    return write_bytes_atomic(p, scene.export(file_type="glb"))


def render_png(
    root: Element,
    path: str | os.PathLike[str],
    *,
    size: int = 640,
    azimuth: float = 35.0,
    elevation: float = 25.0,
    title: str | None = None,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> Path:
    """Orthographic flat-shaded preview of the object (painter's algorithm), written atomically as PNG.

    ``bounds`` (lo (3,), hi (3,)) fixes the framing, so before / after / naive renders line up.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from smartshapes.core.io import write_bytes_atomic

    parts = object_meshes(root)
    az, el = np.radians(azimuth), np.radians(elevation)
    toward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    tris, cols, bias = [], [], []
    for name, (V, F, C) in parts.items():
        T = V[F]
        if name in ("bark", "foliage"):  # closed, outward-facing meshes: drop the back faces
            front = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]) @ toward > 0
            T, C = T[front], C[front]
        tris.append(T)
        cols.append(C.astype(np.float64) / 255.0)
        # decals just outside a wall sort in front of it (painter's algorithm has no depth buffer)
        bias.append(np.full(len(T), 2.5 if name == "windows" else 0.0))
    tri = np.concatenate(tris)
    col = np.concatenate(cols)
    bias_all = np.concatenate(bias)
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nl = np.linalg.norm(normal, axis=1)
    ok = nl > 1e-15
    tri, col, normal, bias_all = tri[ok], col[ok], normal[ok] / nl[ok, None], bias_all[ok]
    facing = normal @ toward
    normal = np.where(facing[:, None] < 0, -normal, normal)  # double-sided shading
    order = np.argsort(tri.mean(axis=1) @ toward + bias_all, kind="stable")
    tri, col, normal = tri[order], col[order], normal[order]
    sun = np.array([0.35, -0.45, 0.82])
    sun /= np.linalg.norm(sun)
    light = 0.4 + 0.6 * np.clip(normal @ sun, 0.0, 1.0)
    shaded = np.clip(col * light[:, None], 0.0, 1.0)
    screen = np.stack([tri @ right, tri @ up], axis=-1)
    if bounds is not None:
        lo3, hi3 = (np.asarray(b, dtype=np.float64) for b in bounds)
        box = np.array([[x, y, z] for x in (lo3[0], hi3[0]) for y in (lo3[1], hi3[1]) for z in (lo3[2], hi3[2])])
        pts = np.stack([box @ right, box @ up], axis=-1)
    else:
        pts = screen.reshape(-1, 2)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = 0.5 * float((hi - lo).max()) * 1.06 + 1e-9
    cx, cy = 0.5 * (lo + hi)
    fig = Figure(figsize=(size / 100.0, size / 100.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    bg = (0.93, 0.95, 0.97)
    ax.set_facecolor(bg)
    ax.add_collection(PolyCollection(screen, facecolors=shaded, edgecolors=shaded, linewidths=0.2))
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy - half, cy + half)
    ax.set_aspect("equal")
    ax.set_axis_off()
    if title:
        ax.text(0.02, 0.97, title, transform=ax.transAxes, fontsize=11, va="top", color=(0.15, 0.15, 0.2))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", facecolor=bg, metadata={"Software": None})
    return write_bytes_atomic(path, buf.getvalue())
