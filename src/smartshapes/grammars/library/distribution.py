"""Quasi-uniform 2D distributions kept by edge collapse and split (thesis 3.4.4.4, after Stanculescu et al. 2011).

"Let us consider that the initial trees are associated to an underlying Delaunay triangular mesh
whose vertices are the tree positions. [...] Mesh vertices are maintained at a distance d such
that d_detail / 2 < d < d_detail (where d_detail is a constant learned from the input
distribution). The edge collapse and split operations [...] trigger the elements merging and
splitting respectively."

Our reading, made measurable and always reachable:

* **collapse** (merge): no two elements closer than ``d_min = d_detail / 2``. A too-short
  Delaunay edge is collapsed: its two elements merge at its midpoint (a persistent element stays
  where it is and absorbs the other; so does any element when the midpoint falls outside a
  concave outline or inside an obstacle). Every merge removes an element, so this terminates.
* **split** (insert): no empty circle of radius above ``r_max`` (``r_max = d_detail / 2`` for a
  quasi-uniform input) centred inside the distribution's boundary. A Delaunay triangle whose
  circumcircle is larger gets a new element at its circumcentre. The thesis splits long edges at
  their midpoint; we insert at the circumcentre (Chew's refinement) because the midpoint of a long
  Delaunay edge can fall within ``d_min`` of a third element, whereas the circumcentre is at
  distance ``R > r_max >= d_min`` from every element (its circle is empty), so a split never undoes
  a collapse and the process terminates.

Both bounds together give the thesis's: every Delaunay edge of an interior triangle is at most the
circumdiameter ``2 r_max = d_detail`` and at least ``d_min = d_detail / 2``.

Learning from the input (:func:`learn_spacing`): ``d_min`` is the input's smallest
nearest-neighbour distance (``d_detail = 2 d_min``), ``r_max`` the larger of ``d_detail / 2`` and
the input's largest interior empty circle, so an input is coherent by construction and a
quasi-uniform input gives exactly the thesis's band.

Everything is array-level: one call handles the whole distribution (thousands of elements), and
:func:`maintain` only re-triangulates the region an edit can have changed.

**The rules a distribution grammar shares** (:func:`install_distribution_rules`, used by the
forest and the village): the distribution's element type (an outline ``boundary`` (k, 2) m on a
``ground`` height z m, grabbed at the outline's centre), its checks, the two rules a global edit
of the distribution goes through -- the one that keeps the density (the forest's
``forest.quasi_uniform``, the village's ``village.merge_split``) and its fallback that only moves
the elements -- and the naive deformation (the outline follows d, nothing keeps the density).
What "keeping the density" means is the grammar's own ``redistribute(element, d, ctx, keep=)``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Deformation
from smartshapes.grammars.geometry import circumcircles
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import Symbol

__all__ = [
    "learn_spacing",
    "inside_polygon",
    "interior_triangles",
    "close_pairs",
    "coverage_excess",
    "maintain",
    "Maintenance",
    "obstacle_distance",
    "polygon_distance_outside",
    "install_distribution_rules",
    "Redistribute",
    "boundary_3d",
    "boundary_centre",
    "support_region",
    "unique_id",
    "redistribute_rule",
    "naive_distribution",
]


def inside_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(n,) bool: points (n, 2) inside the closed polygon (k, 2) (even-odd rule)."""
    from matplotlib.path import Path

    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    return Path(np.asarray(polygon, dtype=np.float64)).contains_points(np.asarray(points, dtype=np.float64))


def polygon_distance_outside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(n,) distance (m) of each point to the polygon, 0 for points inside it."""
    P = np.asarray(points, dtype=np.float64)
    B = np.asarray(polygon, dtype=np.float64)
    out = np.zeros(len(P))
    outside = ~inside_polygon(P, B)
    if outside.any():
        A, C = B, np.roll(B, -1, axis=0)
        Q = P[outside][:, None, :]
        AB = (C - A)[None]
        t = np.clip(np.einsum("nkj,nkj->nk", Q - A[None], AB) / np.maximum(np.einsum("nkj,nkj->nk", AB, AB), 1e-300), 0.0, 1.0)
        proj = A[None] + t[..., None] * AB
        out[outside] = np.linalg.norm(Q - proj, axis=2).min(axis=1)
    return out


def _pair_signed_distance(Q: np.ndarray, O: np.ndarray) -> np.ndarray:
    """(m,) signed distance from each point Q[i] (m, 2) to its own convex quad O[i] (m, 4, 2)."""
    B = O[:, [1, 2, 3, 0]]
    E = B - O  # (m, 4, 2)
    area = 0.5 * np.sum(O[..., 0] * B[..., 1] - B[..., 0] * O[..., 1], axis=1)
    sign = np.where(area >= 0, 1.0, -1.0)
    rel = Q[:, None, :] - O  # (m, 4, 2)
    cross = (E[..., 0] * rel[..., 1] - E[..., 1] * rel[..., 0]) * sign[:, None]
    inside = np.all(cross >= 0, axis=1)
    t = np.clip(np.sum(rel * E, axis=2) / np.maximum(np.sum(E * E, axis=2), 1e-300), 0.0, 1.0)
    dist = np.sqrt(np.min(np.sum((rel - t[..., None] * E) ** 2, axis=2), axis=1))
    return np.where(inside, -dist, dist)


def obstacle_distance(points: np.ndarray, obstacles: np.ndarray | None, *, within: float = np.inf) -> np.ndarray:
    """(n,) signed distance (m) from points (n, 2) to the nearest obstacle rectangle (h, 4, 2); inf without obstacles.

    Negative inside an obstacle. Rectangles are convex quads in either orientation. With a finite
    ``within``, only distances below it are exact (farther points read ``inf``): each obstacle is
    then only compared with the points in its bounding box grown by ``within``, so thousands of
    points against dozens of houses stay cheap.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.full(len(P), np.inf)
    if obstacles is None or len(obstacles) == 0 or len(P) == 0:
        return out
    O = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4, 2)
    if np.isfinite(within):
        lo = O.min(axis=1) - within
        hi = O.max(axis=1) + within
        X, Y = P[:, 0:1], P[:, 1:2]
        pi, oi = np.nonzero((X >= lo[None, :, 0]) & (X <= hi[None, :, 0]) & (Y >= lo[None, :, 1]) & (Y <= hi[None, :, 1]))
    else:
        pi, oi = np.repeat(np.arange(len(P)), len(O)), np.tile(np.arange(len(O)), len(P))
    if len(pi):
        np.minimum.at(out, pi, _pair_signed_distance(P[pi], O[oi]))
    return out


def _delaunay(P: np.ndarray) -> np.ndarray:
    if len(P) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    try:
        return Delaunay(P).simplices.astype(np.int64)
    except QhullError:  # all points collinear: no triangle
        return np.zeros((0, 3), dtype=np.int64)


def interior_triangles(P: np.ndarray, boundary: np.ndarray, obstacles: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Delaunay triangles of ``P`` (n, 2) whose circumcircle is centred inside ``boundary`` and clear of obstacles.

    Returns ``(tri (m, 3), centres (m, 2), radii (m,))``.
    """
    tri = _delaunay(P)
    if len(tri) == 0:
        return tri, np.zeros((0, 2)), np.zeros(0)
    c, r = circumcircles(P, tri)
    keep = np.isfinite(r) & inside_polygon(c, boundary)
    if obstacles is not None and len(obstacles):
        keep &= obstacle_distance(c, obstacles, within=float(r[keep].max()) if keep.any() else 0.0) >= r
    return tri[keep], c[keep], r[keep]


def close_pairs(P: np.ndarray, d_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` (p, 2) of points closer than ``d_min`` and their distances (p,)."""
    if len(P) < 2:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    pr = cKDTree(P).query_pairs(d_min * (1.0 - 1e-12), output_type="ndarray")
    if len(pr) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    dist = np.linalg.norm(P[pr[:, 0]] - P[pr[:, 1]], axis=1)
    keep = dist < d_min
    return pr[keep].astype(np.int64), dist[keep]


def coverage_excess(P: np.ndarray, boundary: np.ndarray, r_max: float, obstacles: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Circumcentres (m, 2) and ``R - r_max`` (m,) of every interior triangle larger than ``r_max``."""
    _, c, r = interior_triangles(P, boundary, obstacles)
    bad = r > r_max
    return c[bad], r[bad] - r_max


def learn_spacing(P: np.ndarray, boundary: np.ndarray, obstacles: np.ndarray | None = None) -> tuple[float, float]:
    """``(d_detail, r_max)`` learned from an input distribution (see the module docstring)."""
    P = np.asarray(P, dtype=np.float64)
    if len(P) < 3:
        raise BadInput(f"a distribution needs at least 3 elements to learn its spacing from, got {len(P)}")
    d, _ = cKDTree(P).query(P, k=2)
    nn = d[:, 1]
    d_min = float(nn.min())
    if not d_min > 0:
        raise BadInput("two elements of the distribution are at the same place; their spacing cannot be learned (remove duplicates)")
    d_detail = 2.0 * d_min
    _, _, r = interior_triangles(P, boundary, obstacles)
    r_max = max(0.5 * d_detail, float(r.max()) * (1.0 + 1e-9) if len(r) else 0.0)
    return d_detail, r_max


@dataclass
class Maintenance:
    """What :func:`maintain` did.

    Attributes
    ----------
    positions : (n, 2)
        New positions of the input points (rows of removed points are left as they were).
    alive : (n,) bool
        False for points merged away or removed (outside the boundary).
    absorbed_into : (n,) int
        For a merged-away point, the index of the point it merged into (-1 otherwise; -2 when it
        was removed for leaving the boundary).
    inserted : (m, 2)
        New points (split), in insertion order.
    """

    positions: np.ndarray
    alive: np.ndarray
    absorbed_into: np.ndarray
    inserted: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def _box_mask(P: np.ndarray, box: tuple[np.ndarray, np.ndarray] | None, pad: float) -> np.ndarray:
    if box is None:
        return np.ones(len(P), dtype=bool)
    lo, hi = box
    return np.all((P >= lo - pad) & (P <= hi + pad), axis=1)


def maintain(
    P: np.ndarray,
    *,
    boundary: np.ndarray,
    d_min: float,
    r_max: float,
    pinned: np.ndarray | None = None,
    region: tuple[np.ndarray, np.ndarray] | None = None,
    obstacles: np.ndarray | None = None,
    max_rounds: int = 200,
) -> Maintenance:
    """Collapse too-close pairs, remove points that left the boundary, split too-large empty circles.

    Parameters
    ----------
    P : (n, 2) float
        Positions after the deformation.
    boundary : (k, 2) float
        The distribution's outline after the deformation.
    d_min, r_max : float
        Bounds of the module docstring (m).
    pinned : (n,) bool, optional
        Points that never move or disappear (persistent elements, the element the user drags):
        a too-close unpinned neighbour merges into them; two pinned points are left as they are.
    region : (lo (2,), hi (2,)), optional
        Box outside which the edit changed nothing (the deformation's support, plus where the
        dragged element went); only that neighbourhood is re-triangulated. None: everywhere.
    obstacles : (h, 4, 2), optional
        Rectangles no point may stand in (houses, in a scene); empty circles touching them count
        as covered.
    """
    P = np.array(P, dtype=np.float64)
    n = len(P)
    pinned = np.zeros(n, dtype=bool) if pinned is None else np.asarray(pinned, dtype=bool).copy()
    alive = np.ones(n, dtype=bool)
    absorbed = np.full(n, -1, dtype=np.int64)
    # look a few empty-circle sizes around the region; a larger hole shows up as a local triangle
    # whose circle is not empty in the whole distribution, which sends the split phase global
    margin = 4.0 * r_max + 2.0 * d_min
    local = np.flatnonzero(_box_mask(P, region, margin))
    # points that left the forest (or stand in an obstacle) are removed, unless pinned
    gone = ~inside_polygon(P[local], boundary)
    if obstacles is not None and len(obstacles):
        gone |= obstacle_distance(P[local], obstacles, within=0.0) < 0.0
    gone &= ~pinned[local]
    alive[local[gone]] = False
    absorbed[local[gone]] = -2
    # collapse: merge pairs closer than d_min, until none
    for _ in range(max_rounds):
        idx = local[alive[local]]
        pr, dist = close_pairs(P[idx], d_min)
        if len(pr) == 0:
            break
        order = np.argsort(dist, kind="stable")
        done = np.zeros(len(idx), dtype=bool)
        changed = False
        for a, b in pr[order].tolist():
            if done[a] or done[b]:
                continue
            i, j = int(idx[a]), int(idx[b])
            if pinned[i] and pinned[j]:
                continue
            if pinned[j] or (not pinned[i] and j < i):
                i, j = j, i  # i survives: the pinned one, else the lower index
            if not pinned[i]:
                mid = 0.5 * (P[i] + P[j])
                ok = inside_polygon(mid[None], boundary)[0]  # a concave outline may not hold the midpoint
                if ok and obstacles is not None and len(obstacles):
                    ok = obstacle_distance(mid[None], obstacles, within=0.0)[0] >= 0  # nor may a house
                if ok:
                    P[i] = mid
            alive[j] = False
            absorbed[j] = i
            done[a] = done[b] = True
            changed = True
        if not changed:
            break
    # split: insert at the circumcentre of every too-large empty circle, until none
    # a merge removes an element up to d_min outside the region; its hole is centred up to r_max further
    reach = 2.0 * r_max + d_min
    inner = None if region is None else (region[0] - reach, region[1] + reach)
    new: list[np.ndarray] = []
    full_tree: cKDTree | None = None
    for _ in range(max_rounds):
        idx = local[alive[local]]
        pts = P[idx] if not new else np.vstack([P[idx], np.asarray(new)])
        tri = _delaunay(pts)
        if len(tri) == 0:
            break
        c, r = circumcircles(pts, tri)
        cand = np.isfinite(r) & (r > r_max)
        if inner is not None:
            cand &= _box_mask(c, inner, 0.0)
        if not cand.any():
            break
        ci = np.flatnonzero(cand)
        ok = inside_polygon(c[ci], boundary)
        if obstacles is not None and len(obstacles):
            ok &= obstacle_distance(c[ci], obstacles, within=float(r[ci].max()) if len(ci) else 0.0) >= r[ci]
        ci = ci[ok]
        if region is not None and len(ci):
            # a circle reaching past the re-triangulated region may hold points outside it
            lo, hi = region[0] - margin, region[1] + margin
            reach = np.minimum(np.min(c[ci] - lo, axis=1), np.min(hi - c[ci], axis=1))
            far = r[ci] >= reach
            if far.any():
                if full_tree is None:
                    full_tree = cKDTree(P[alive])
                cnt = np.array([len(full_tree.query_ball_point(c[k], r[k] * (1.0 - 1e-9))) for k in ci[far]])
                if np.any(cnt > 0):
                    # the local triangulation missed points: redo the split over the whole distribution
                    local = np.arange(n)
                    region = inner = None
                    continue
        if not len(ci):
            break
        ci = ci[np.argsort(-r[ci], kind="stable")]
        accepted: list[np.ndarray] = []
        for k in ci.tolist():
            q = c[k]
            if all(np.hypot(*(q - a)) >= r_max for a in accepted):
                accepted.append(q)
        new.extend(accepted)
        full_tree = None
    return Maintenance(P, alive, absorbed, np.asarray(new, dtype=np.float64).reshape(-1, 2))


# --- the rules a distribution grammar shares (forest, village) ------------------------------------
GEOM = "geometric"


class Redistribute(Protocol):
    """``redistribute(element, d, ctx, keep=)``: ``D'`` of a distribution element deformed by ``d``.

    With ``keep`` the density is kept (merges, insertions); without, the elements only move.
    """

    def __call__(self, element: Element, d: Deformation, ctx: Context, /, *, keep: bool = True) -> list: ...


def boundary_3d(e: Element) -> np.ndarray:
    """(k, 3) outline of a distribution element (m), at its ground height."""
    B = np.asarray(e.params["boundary"], dtype=np.float64)
    return np.column_stack([B, np.full(len(B), float(e.params.get("ground", 0.0)))])


def boundary_centre(e: Element) -> np.ndarray:
    """(3,) where a local edit grabs a distribution: the mean of its outline's vertices, on the ground (m)."""
    return np.r_[np.asarray(e.params["boundary"], dtype=np.float64).mean(axis=0), float(e.params.get("ground", 0.0))]


def support_region(d: Deformation) -> tuple[np.ndarray, np.ndarray] | None:
    """The (lo (2,), hi (2,)) ground box outside which ``d`` moves nothing (m); None for a global deformation."""
    sup = d.support()
    return None if sup is None else (sup[0][:2], sup[1][:2])


def unique_id(base: str, taken: set[str]) -> str:
    """``base``, with ``x`` appended until it is not in ``taken`` (ids stay unique in hand-edited files)."""
    while base in taken:
        base += "x"
    return base


def redistribute_rule(sym: Symbol, ctx: Context, *, redistribute: Redistribute, keep: bool) -> list:
    """Each distribution of ``sym`` deformed by its row of d (``redistribute``); ``D_up`` (Eq. 3.11) when edited as a whole.

    Edited as a whole inside a scene (relation none), the edit climbs to the scene, which keeps its
    other objects clear of this one.
    """
    out: list = []
    for i, e in enumerate(sym.elements):
        out += redistribute(e, sym.deformation.row(i), ctx, keep=keep)
    return out + (ctx.up(sym) if sym.relation is Relation.NONE else [])


def naive_distribution(elements: list[Element], d: Deformation) -> None:
    """The outline follows d; nothing keeps the density (the naive deformation, thesis 3.4.2.1)."""
    if d.geometric:
        for e in elements:
            e.params["boundary"] = d(boundary_3d(e))[:, :2]


def install_distribution_rules(
    g: Grammar,
    type: str,
    *,
    doc: str,
    checks: CoherencyChecks,
    redistribute: Redistribute,
    keep: tuple[str, str],
    move: tuple[str, str],
    first: Sequence[RuleSpec] = (),
    rules: Sequence[RuleSpec] = (),
    before_rules: Callable[[Grammar], object] | None = None,
) -> Grammar:
    """Add a distribution element type, its checks and rules (thesis 3.4.4.4) to ``g``; returns ``g``.

    Parameters
    ----------
    g : Grammar
    type : str
        The distribution's element type (``forest``, ``village``); its params hold ``boundary``
        (k, 2) m and ``ground`` (z, m).
    doc : str
        What the type is (``ElementType.doc``).
    checks : CoherencyChecks
        The distribution's checks, merged into ``g.checks``.
    redistribute : Redistribute
        ``D'`` of one distribution deformed by d, with (``keep=True``) or without the density kept.
    keep, move : (name, doc)
        The rule that keeps the density (priority 1, for global edits and edits from a parent) and
        its fallback that only moves the elements (priority 0, used when the first is off).
    first, rules : RuleSpec rows
        Registered before the two rules above (e.g. a persistent distribution's rigid follow) and
        after them (e.g. the rule for a child edited locally).
    before_rules : callable, optional
        ``fn(g)`` called once the type and checks are in, before any rule (e.g. the colour rules).
    """
    g.declare(type, anchor=boundary_centre, doc=doc)
    g.checks = g.checks.merge(checks)
    if before_rules is not None:
        before_rules(g)
    shared = (
        RuleSpec(keep[0], type, GEOM, ("none", "parent"), functools.partial(redistribute_rule, redistribute=redistribute, keep=True), 1, doc=keep[1]),
        RuleSpec(move[0], type, GEOM, ("none", "parent"), functools.partial(redistribute_rule, redistribute=redistribute, keep=False), doc=move[1]),
    )
    g.add_rules([*first, *shared, *rules])
    g.naive(type)(naive_distribution)
    return g
