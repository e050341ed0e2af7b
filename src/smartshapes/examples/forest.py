"""Procedural forests and point distributions for the forest and village grammars (thesis 3.4.4.4, Fig. 3.37).

A forest is ``Element("forest")`` whose children are lightweight ``"tree"`` elements (``origin``
on the ground, ``height``, ``seed``, ``foliage``, ``bark``): their branches are grown from
``seed`` and ``height`` only when an edit bends them (see
:func:`smartshapes.grammars.library.tree.tree_template`), so a forest of 10,000 trees stays
10,000 elements.

Positions come from a jittered hexagonal lattice (spacing ``a``, each point moved by up to
``jitter a`` in a random direction) in a square: a quasi-uniform distribution whose smallest
distance is at least ``(1 - 2 jitter) a`` and whose largest empty circle is about
``a / sqrt(3) + jitter a``; with the default ``jitter = 0.1`` the learned bounds are exactly the
thesis's band (``r_max = d_detail / 2``). The forest's ``d_detail`` and coverage bound ``r_max`` are learned
from the result (:func:`~smartshapes.grammars.library.distribution.learn_spacing`), so every
generated forest is coherent. :func:`forest_from_points` builds a forest from any point set
(e.g. a real field survey).
"""

from __future__ import annotations

import numbers

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput

__all__ = ["hex_points", "square_boundary", "rectangle_boundary", "forest", "forest_from_points", "TREE_FOLIAGE"]

#: foliage colours the generator draws from (RGB in [0, 1])
TREE_FOLIAGE = np.array([[0.27, 0.55, 0.22], [0.20, 0.47, 0.20], [0.35, 0.58, 0.25], [0.24, 0.50, 0.30]])


def _int(name: str, v, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not lo <= int(v) <= hi:
        raise BadInput(f"{name} must be an integer from {lo} to {hi}, got {v!r}")
    return int(v)


def hex_points(n: int, spacing: float, *, rng: np.random.Generator, jitter: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """About ``n`` jittered hexagonal-lattice points (k, 2) in a square centred on the origin, and their outline.

    The outline (a counter-clockwise polygon) runs through the first and last point of every
    lattice row, slightly outside, so the points fill it with no empty margin (a straight outline
    would leave half-spacing gaps where alternate rows end).
    """
    side = float(np.sqrt(n * spacing * spacing * np.sqrt(3.0) / 2.0))
    dy = spacing * np.sqrt(3) / 2
    rows = max(2, int(round(side / dy)) + 1)
    cols = max(2, int(round(side / spacing)) + 1)
    j, i = np.mgrid[0:rows, 0:cols]
    x = (i + 0.5 * (j % 2)) * spacing - 0.5 * (cols - 0.5) * spacing
    y = j * dy - 0.5 * (rows - 1) * dy
    P = np.column_stack([x.ravel(), y.ravel()])
    ang = rng.uniform(0, 2 * np.pi, len(P))
    rad = jitter * spacing * np.sqrt(rng.uniform(0, 1, len(P)))
    P = P + np.column_stack([np.cos(ang), np.sin(ang)]) * rad[:, None]
    G = P.reshape(rows, cols, 2)
    chain = np.concatenate([G[0], G[1:, -1], G[-1, ::-1][1:], G[-2:0:-1, 0]])
    c = P.mean(axis=0)
    outline = c + (chain - c) * (1.0 + 1e-6)
    return P, outline


def rectangle_boundary(lo, hi, *, per_edge: int = 24) -> np.ndarray:
    """(4 per_edge, 2) counter-clockwise outline of the rectangle ``lo``-``hi`` (densified, so a sculpt can bend it)."""
    (x0, y0), (x1, y1) = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    t = np.arange(per_edge) / per_edge
    edges = [
        np.column_stack([x0 + (x1 - x0) * t, np.full(per_edge, y0)]),
        np.column_stack([np.full(per_edge, x1), y0 + (y1 - y0) * t]),
        np.column_stack([x1 - (x1 - x0) * t, np.full(per_edge, y1)]),
        np.column_stack([np.full(per_edge, x0), y1 - (y1 - y0) * t]),
    ]
    return np.concatenate(edges)


def square_boundary(side: float, *, per_edge: int = 24, center=(0.0, 0.0)) -> np.ndarray:
    """(4 per_edge, 2) counter-clockwise outline of a square of the given side (densified)."""
    c = np.asarray(center, dtype=np.float64)
    return rectangle_boundary(c - side / 2, c + side / 2, per_edge=per_edge)


def forest_from_points(
    points: np.ndarray,
    boundary: np.ndarray,
    *,
    seed: int = 0,
    ground: float = 0.0,
    height: float = 4.5,
    heights: np.ndarray | None = None,
    id_prefix: str = "forest",
    untangle: bool = True,
) -> Element:
    """A forest whose trees stand at ``points`` (n, 2), inside ``boundary`` (k, 2); spacing learned from them.

    ``heights`` (n,) gives each tree's height (m); by default they are ``height`` times U(0.8, 1.2).
    With ``untangle`` (default) trees whose crowns would intersect a neighbour's get another seed
    (:func:`smartshapes.grammars.library.crowns.untangle_forest`), so a generated forest starts with
    no two trees' branches intersecting. Where trees stand too close for any crown (real stands:
    saplings 0.5 m apart), the deepest overlap left is learned as the forest's ``crown_overlap``
    (m), like ``d_detail``: the check ``forest.no_tree_intersection`` allows that much, so an input
    is coherent by construction, and edits never make a pair intersect deeper than it was.
    """
    from smartshapes.grammars.library.distribution import learn_spacing
    from smartshapes.grammars.library.tree import BARK

    P = np.asarray(points, dtype=np.float64)
    B = np.asarray(boundary, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 2 or not np.all(np.isfinite(P)):
        raise BadInput(f"forest points must be a finite (n, 2) array, got shape {P.shape}")
    if B.ndim != 2 or B.shape[1] != 2 or len(B) < 3:
        raise BadInput(f"forest boundary must be a (k >= 3, 2) polygon, got shape {B.shape}")
    rng = np.random.default_rng(seed)
    d_detail, r_max = learn_spacing(P, B)
    root = Element(
        "forest",
        {
            "boundary": B,
            "ground": float(ground),
            "d_detail": d_detail,
            "r_max": r_max,
            "height": float(height),
            "seed": int(seed),
            "next_tree": len(P),
        },
        id=id_prefix,
    )
    H = height * rng.uniform(0.8, 1.2, len(P))
    if heights is not None:
        H = np.asarray(heights, dtype=np.float64).reshape(-1)
        if H.shape != (len(P),) or not np.all(np.isfinite(H)) or np.any(H <= 0):
            raise BadInput(f"forest heights must be {len(P)} positive numbers, got shape {H.shape}")
    S = rng.integers(0, 2**31 - 1, len(P))
    F = TREE_FOLIAGE[rng.integers(0, len(TREE_FOLIAGE), len(P))]
    for k in range(len(P)):
        root.add_child(
            Element(
                "tree",
                {
                    "origin": np.array([P[k, 0], P[k, 1], ground]),
                    "height": float(H[k]),
                    "seed": int(S[k]),
                    "foliage": F[k].copy(),
                    "bark": BARK.copy(),
                },
                id=f"{id_prefix}.t{k}",
            )
        )
    from smartshapes.grammars.library.crowns import tree_collisions, untangle_forest

    if untangle:
        untangle_forest(root.children, seed=seed)
    left = tree_collisions(root.children)
    root.params["crown_overlap"] = float(max((x for _, _, x in left), default=0.0))
    return root


def forest(n: int = 400, *, seed: int = 0, spacing: float = 3.0, jitter: float = 0.1, id_prefix: str = "forest") -> Element:
    """A square forest of about ``n`` trees, ``spacing`` metres apart (deterministic in ``seed``).

    Examples
    --------
    >>> f = forest(200, seed=1)
    >>> f.type, 150 < len(f.children) < 260
    ('forest', True)
    """
    n = _int("forest size", n, 3, 2_000_000)
    try:
        spacing = float(spacing)
    except (TypeError, ValueError):
        raise BadInput(f"spacing must be a number, got {spacing!r}") from None
    if not np.isfinite(spacing) or spacing <= 0:
        raise BadInput(f"spacing must be > 0 m, got {spacing!r}")
    if not 0 <= jitter < 0.3:
        raise BadInput(f"jitter must be in [0, 0.3), got {jitter!r}")
    rng = np.random.default_rng(seed)
    P, outline = hex_points(n, spacing, rng=rng, jitter=jitter)
    return forest_from_points(P, outline, seed=seed, height=1.5 * spacing, id_prefix=id_prefix)
