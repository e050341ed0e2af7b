"""What the CLI and the editor share: the editing tools as deformations, new example objects.

A *tool* turns a grab point ``at``, a drag ``by`` and a brush ``radius`` into the raw deformation
the grammar interprets (thesis 3.4.2.3: "the deformation is controlled by the user's mouse
displacement"):

==========  ==========================================================================================
tool        deformation
==========  ==========================================================================================
sculpt      :class:`Sculpt`: the points near ``at`` move by ``by``, fading to nothing at ``radius``
translate   :class:`Translate` by ``by`` (``at`` and ``radius`` unused)
scale       :class:`Scale`: ``by`` holds the three scale factors, about ``at``
affine      :class:`Affine`: ``matrix`` (3x4, row-major) if given; else the shear-stretch that keeps
            ``at`` and moves the point ``radius`` above it by ``by``: ``x -> at + (I + by z^T / radius)(x - at)``
radius      :class:`RadiusChange`: radii near ``at`` grow by ``1 + by_z / radius`` (drag up thickens)
color       :class:`Colour`: ``by`` is the RGB paint colour in [0, 1], brush ``radius`` around ``at``
==========  ==========================================================================================
"""

from __future__ import annotations

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Affine, Colour, Deformation, RadiusChange, Scale, Sculpt, Translate

__all__ = ["TOOLS", "tool_deformation", "default_radius", "new_object", "KINDS", "object_extent"]

TOOLS = ("sculpt", "affine", "translate", "scale", "radius", "color")
#: kind -> (what --size counts, default size)
KINDS = {
    "tree": ("branches (the smallest full L-system tree with at least this many)", 121),
    "house": ("floors", 2),
    "forest": ("trees (about)", 400),
    "houses": ("houses (about)", 24),
    "flock": ("birds", 300),
    "scene": ("forest trees (about; houses and birds follow)", 800),
}


def tool_deformation(tool: str, at, by, radius: float, *, matrix=None) -> Deformation:
    """The raw deformation of ``tool`` (see the module table)."""
    at = np.asarray(at, dtype=np.float64).reshape(3)
    by = np.asarray(by, dtype=np.float64).reshape(3)
    if not (np.all(np.isfinite(at)) and np.all(np.isfinite(by))):
        raise BadInput("--at and --by must be finite numbers")
    if tool == "sculpt":
        return Sculpt(at, by, radius)
    if tool == "translate":
        return Translate(by)
    if tool == "scale":
        return Scale(by, at)
    if tool == "affine":
        if matrix is not None:
            return Affine(np.asarray(matrix, dtype=np.float64).reshape(3, 4))
        A = np.eye(4)
        A[:3, 2] += by / float(radius)
        A[:3, 3] = at - A[:3, :3] @ at
        if A[2, 2] <= 0:
            raise BadInput(
                f"degenerate edit: an affine drag of {by[2]:g} m down over a radius of {radius:g} m flattens the object; use a larger --radius"
            )
        return Affine(A)
    if tool == "radius":
        return RadiusChange(at, radius, by[2] / float(radius))
    if tool == "color":
        return Colour(by, at, radius)
    raise BadInput(f"unknown tool {tool!r}; choose one of {', '.join(TOOLS)}")


def object_extent(root: Element) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lo (3,), hi (3,)) of every point parameter of the object."""
    pts = []
    for e in root.preorder():
        for k in ("start", "end", "origin", "position", "center"):
            v = e.params.get(k)
            if v is not None:
                a = np.asarray(v, dtype=np.float64)
                if a.shape == (3,) and np.all(np.isfinite(a)):
                    pts.append(a)
        b = e.params.get("boundary")
        if b is not None:
            B = np.asarray(b, dtype=np.float64)
            pts += [np.r_[B.min(axis=0), 0.0], np.r_[B.max(axis=0), 0.0]]
    if not pts:
        return np.zeros(3), np.ones(3)
    P = np.array(pts)
    return P.min(axis=0), P.max(axis=0)


def default_radius(root: Element, element: Element | None = None) -> float:
    """A brush radius suited to the object (a fifth of its size, or of the edited element's)."""
    lo, hi = object_extent(element if element is not None else root)
    size = float(np.linalg.norm(hi - lo))
    if size <= 0:
        lo, hi = object_extent(root)
        size = float(np.linalg.norm(hi - lo))
    return max(0.2 * size, 0.5)


def new_object(kind: str, *, seed: int = 0, size: int | None = None, footprint: str | None = None) -> Element:
    """A new example object of ``kind`` (one of :data:`KINDS`), deterministic in ``seed``.

    ``footprint`` (houses only): "rect", "L", "T" or "U" (orthogonal polygons).
    """
    if kind not in KINDS:
        raise BadInput(f"unknown object kind {kind!r}; choose one of {', '.join(KINDS)}")
    if footprint is not None and kind != "house":
        raise BadInput(f"--footprint is for houses, not for a {kind}")
    n = KINDS[kind][1] if size is None else size
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise BadInput(f"--size must be a positive integer, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BadInput(f"--seed must be an integer >= 0, got {seed!r}")
    if kind == "tree":
        from smartshapes.grammars.library.tree import tree_of_size

        if n > 100_000:
            raise BadInput(f"a tree of {n} branches is too large (limit 100000)")
        return tree_of_size(int(n), seed=int(seed))
    if kind == "house":
        from smartshapes.objects.house import house  # a random house needs no grammar solver (numba, scipy)

        if n > 60:
            raise BadInput(f"a house of {n} floors is too tall (limit 60)")
        return house(seed=int(seed), floors=int(n), footprint=footprint or "rect")
    if kind == "forest":
        from smartshapes.grammars.library.generators import forest

        return forest(int(n), seed=int(seed))
    if kind == "houses":
        from smartshapes.grammars.library.generators import village

        return village(int(n), seed=int(seed))
    if kind == "flock":
        from smartshapes.objects.flock import flock

        return flock(int(n), seed=int(seed))
    from smartshapes.grammars.library.generators import scene

    n = max(int(n), 60)
    return scene(seed=int(seed), trees=n, houses=max(3, n // 130), birds=max(2, n // 4))
