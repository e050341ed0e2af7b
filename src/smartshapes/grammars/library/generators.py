"""Procedural complex objects the library's grammars start from: forests, villages, scenes (thesis 3.4.4.4-3.4.4.6; Figs. 3.37, 3.38, 3.41).

The starting objects of ``smartshapes grammars new`` (:func:`smartshapes.grammars.tools.new_object`),
of the editor's grammars page and of the tests. They are built with the grammars' own
machinery, which is why they live here and not in :mod:`smartshapes.objects`: a forest's crowns
are untangled by the tree grammar's crown solver (:mod:`~smartshapes.grammars.library.crowns`),
and the spacing of a forest or a village is learned by the distribution's statistics
(:func:`~smartshapes.grammars.library.distribution.learn_spacing`). The tree, the house and the
flock, which need none of it, are in :mod:`smartshapes.objects.tree`,
:mod:`smartshapes.objects.house` (:func:`~smartshapes.objects.house.house`, re-exported here) and
:mod:`smartshapes.objects.flock`.

Forest (Fig. 3.37)
    ``Element("forest")`` whose children are lightweight ``"tree"`` elements (``origin`` on the
    ground, ``height``, ``seed``, ``foliage``, ``bark``): their branches are grown from ``seed`` and
    ``height`` only when an edit bends them (see
    :func:`smartshapes.grammars.library.tree.tree_template`), so a forest of 10,000 trees stays
    10,000 elements. Positions come from :func:`smartshapes.objects.lattice.hex_points`; with the
    default ``jitter = 0.1`` the learned bounds are exactly the thesis's band
    (``r_max = d_detail / 2``). The forest's ``d_detail`` and coverage bound ``r_max`` are learned
    from the result, so every generated forest is coherent. :func:`forest_from_points` builds a
    forest from any point set (e.g. a real field survey).
Village (Fig. 3.38)
    :func:`village` scatters houses (:func:`smartshapes.objects.house.build_house`) on a jittered
    hexagonal lattice (so footprints never overlap) inside an outline, with the village's spacing
    learned from the result and its total floor area recorded (the quantity the village grammar
    keeps when houses merge and split).
Scene (Fig. 3.41)
    ``Element("scene")`` with three children: a forest, a village standing in a clearing of the
    forest, and a flock (:func:`smartshapes.objects.flock.flock`) flying above both. Trees are
    removed from the village's clearing (footprints grown by the scene's ``margin``), so the scene
    starts coherent.
"""

from __future__ import annotations

import numbers

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput
from smartshapes.grammars.library.crowns import tree_collisions, untangle_forest
from smartshapes.grammars.library.distribution import learn_spacing, obstacle_distance
from smartshapes.grammars.library.houses import footprints
from smartshapes.grammars.library.scene import grow_rectangles
from smartshapes.objects.colours import BARK, TREE_FOLIAGE
from smartshapes.objects.flock import flock
from smartshapes.objects.house import build_house, floor_area, house  # house: re-exported (a random house needs no grammar)
from smartshapes.objects.lattice import hex_points

__all__ = ["forest", "forest_from_points", "house", "village", "scene"]


def _int(name: str, v, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not lo <= int(v) <= hi:
        raise BadInput(f"{name} must be an integer from {lo} to {hi}, got {v!r}")
    return int(v)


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


def village(n: int = 24, *, seed: int = 0, spacing: float = 16.0, center=(0.0, 0.0), id_prefix: str = "village") -> Element:
    """About ``n`` houses ``spacing`` m apart inside an outline centred on ``center`` (deterministic in ``seed``)."""
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 3 <= n <= 100_000:
        raise BadInput(f"village size must be an integer from 3 to 100000, got {n!r}")
    if not (np.isfinite(spacing) and spacing >= 12.0):
        raise BadInput(f"house spacing must be at least 12 m (houses are up to 11 m wide), got {spacing!r}")
    rng = np.random.default_rng(seed)
    P, outline = hex_points(n, spacing, rng=rng, jitter=0.1)
    c = np.asarray(center, dtype=np.float64).reshape(2)
    P, outline = P + c, outline + c
    root = Element("village", {"boundary": outline, "ground": 0.0, "seed": int(seed), "next_house": len(P)}, id=id_prefix)
    for k, (x, y) in enumerate(P):
        s = spacing / 16.0
        root.add_child(
            build_house(
                origin=(float(x), float(y), 0.0),
                yaw=float(rng.uniform(-0.25, 0.25)),
                width=float(rng.uniform(7.0, 10.0) * s),
                depth=float(rng.uniform(5.5, 7.5) * s),
                floors=int(rng.integers(1, 4)),
                floor_height=float(rng.uniform(2.7, 3.3)),
                roof_height=float(rng.uniform(2.0, 3.0)),
                windows_per_wall=int(rng.integers(1, 3)),
                id=f"{id_prefix}.h{k}",
            )
        )
    d_detail, r_max = learn_spacing(P, outline)
    root.params.update(d_detail=d_detail, r_max=r_max, total_floor_area=float(sum(floor_area(h) for h in root.children)))
    return root


def scene(*, seed: int = 0, trees: int = 800, houses: int = 6, birds: int = 200, margin: float = 1.5, id_prefix: str = "scene") -> Element:
    """A forest with a village in its clearing and a flock above (deterministic in ``seed``).

    >>> s = scene(seed=1, trees=150, houses=4, birds=30)
    >>> [c.type for c in s.children]
    ['forest', 'village', 'flock']
    """
    for name, v, lo in (("trees", trees, 10), ("houses", houses, 3), ("birds", birds, 2)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
            raise BadInput(f"scene {name} must be an integer >= {lo}, got {v!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise BadInput(f"seed must be an integer >= 0, got {seed!r}")
    f = forest(trees, seed=seed, id_prefix=f"{id_prefix}.forest")
    side = float(np.ptp(np.asarray(f.params["boundary"])[:, 0]))
    # the village stands in a clearing in the east of the forest
    v = village(houses, seed=seed + 1, spacing=13.0, center=(0.22 * side, 0.0), id_prefix=f"{id_prefix}.village")
    obstacles = grow_rectangles(footprints(v), margin)
    origins = np.array([t.params["origin"][:2] for t in f.children])
    clear = obstacle_distance(origins, obstacles, within=0.0) >= 0
    keep = [t for t, ok in zip(f.children, clear) if ok]
    for t in list(f.children):
        t.detach()
    for t in keep:
        f.add_child(t)
    f.params["obstacles"] = obstacles
    P = np.array([t.params["origin"][:2] for t in keep])
    f.params["d_detail"], f.params["r_max"] = learn_spacing(P, np.asarray(f.params["boundary"]), obstacles)
    top = max(float(t.params["height"]) for t in keep) if keep else 5.0
    fl = flock(birds, seed=seed + 2, altitude=top + 18.0, id_prefix=f"{id_prefix}.flock")
    return Element("scene", {"margin": float(margin)}, [f, v, fl], id=id_prefix)
