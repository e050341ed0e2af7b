"""Branches of neighbouring trees tested against each other (thesis 3.4.4.2, across the trees of a forest).

The tree rule keeps the branches of one tree from intersecting; in a forest, the branches of
*different* trees must not intersect either. This module gives every tree its branches as capsules
(axis segment, radius) and finds the pairs of neighbouring trees whose branches meet:

* a tree with branches (one that an edit bent) uses them;
* a lightweight tree (no branch children, :func:`~smartshapes.grammars.library.tree.tree_template`)
  uses its template's branches. The template is a depth-2 L-system (13 branches) whose geometry is
  the tree's ``height`` times that of its ``seed``; :func:`template_capsules` reads many at once
  with a turtle vectorised over the trees, and falls back to the exact ``tree_template`` for the
  few whose raw L-system intersects itself (``untangle`` changes those). The unit-height geometry
  of each seed is cached (a template is its height times it).

Neighbours come from a uniform grid over the trees' crown boxes
(:func:`smartshapes.core.spatial.box_pairs`, the grid the tree rule uses for its branches), then
the branch pairs of each tree pair are tested on the same grid over branch boxes, with the tree
rule's capsule distance. :func:`tree_collisions` returns, per intersecting tree pair, the deepest
penetration (m).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from smartshapes.core.element import Element
from smartshapes.core.spatial import box_pairs
from smartshapes.grammars.geometry import segment_distance

__all__ = ["template_capsules", "tree_capsules", "tree_collisions", "capsule_pairs_depth", "crown_boxes", "crown_reach", "untangle_forest"]

#: trunk / height and trunk radius / height of the forest template (see tree_template)
_TRUNK, _RADIUS = 1.0 / 2.3, 0.035
_CACHE: dict = {}  # seed -> unit-height (S, E, R) or None (untangled: see (seed, height)); (seed, height) -> exact
_CACHE_MAX = 50_000


def _is_lightweight(t: Element) -> bool:
    return not any(c.type == "branch" for c in t._children)  # noqa: SLF001


def _derive_batch(
    seeds: Sequence[int], *, depth: int = 2, b: int = 3, length_ratio: float = 0.7, radius_ratio: float = 0.6, spread_deg: float = 35.0
) -> tuple[list[tuple[str, tuple]], list[np.ndarray | None]]:
    """:func:`smartshapes.objects.tree.derive` for many seeds at once: the word's modules and, per module, its args (N, k).

    Every seed's generator is drawn once (``random(10 * applications)``) and mapped exactly as
    ``Generator.uniform`` maps it (``low + (high - low) * u``), in the order ``derive`` draws, so the
    arguments are bit-identical to ``derive``'s (tested).
    """
    n_apply = sum(b**k for k in range(depth))
    U = np.array([np.random.default_rng(int(sd)).random(n_apply * (1 + 3 * b)) for sd in seeds]).reshape(len(seeds), n_apply, 1 + 3 * b)
    word: list[tuple[str, np.ndarray | None]] = [("A", np.column_stack([np.full(len(seeds), _TRUNK), np.full(len(seeds), _RADIUS)]))]
    k = 0
    jl, jh = -90.0 / b, 90.0 / b
    for _ in range(depth):
        nxt: list[tuple[str, np.ndarray | None]] = []
        for sym, a in word:
            if sym != "A":
                nxt.append((sym, a))
                continue
            u = U[:, k]
            k += 1
            phase = 0.0 + (360.0 - 0.0) * u[:, 0]
            jitter = jl + (jh - jl) * u[:, 1 : 1 + b]
            pitch = spread_deg * (0.75 + (1.25 - 0.75) * u[:, 1 + b : 1 + 2 * b])
            ratio = length_ratio * (0.85 + (1.15 - 0.85) * u[:, 1 + 2 * b : 1 + 3 * b])
            nxt.append(("F", a))
            for i in range(b):
                roll = phase + 360.0 * i / b + jitter[:, i]
                nxt += [
                    ("[", None),
                    ("/", roll[:, None]),
                    ("&", pitch[:, i : i + 1]),
                    ("A", np.column_stack([a[:, 0] * ratio[:, i], a[:, 1] * radius_ratio])),
                    ("]", None),
                ]
        word = nxt
    word = [("F", a) if sym == "A" else (sym, a) for sym, a in word]
    return [(sym, ()) for sym, _ in word], [a for _, a in word]


def _turtle(seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The template L-system of unit height for many seeds at once: S, E (N, k, 3), R (N, k), parent (k,).

    The same derivation and turtle as :func:`smartshapes.objects.tree.lsystem_tree` (depth 2,
    branching 3), vectorised over the trees (the word has the same modules for every seed).
    """
    from smartshapes.core.primitives import UP as _UP

    w0, args = _derive_batch(seeds)
    N = len(seeds)
    pos = np.zeros((N, 3))
    H = np.tile(_UP, (N, 1))
    L = np.tile([0.0, 1.0, 0.0], (N, 1))
    S, E, R, parent = [], [], [], []
    current = -1
    stack = []

    def cross(a, b):  # row-wise, the products of np.cross in its order (cheaper on small arrays)
        return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2], a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])

    def rot(v, axis, ang):  # Rodrigues, row-wise
        c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
        return v * c + cross(axis, v) * s + axis * np.einsum("ij,ij->i", axis, v)[:, None] * (1.0 - c)

    U = cross(H, L)

    for m, (sym, _) in enumerate(w0):
        a = args[m]
        if sym == "F":
            end = pos + a[:, 0:1] * H
            S.append(pos)
            E.append(end)
            R.append(a[:, 1])
            parent.append(current)
            current = len(S) - 1
            pos = end
            axis = cross(H, np.broadcast_to(_UP, H.shape))
            sin = np.linalg.norm(axis, axis=1)
            ok = sin > 1e-12
            if ok.any():
                ax = np.where(ok[:, None], axis / np.where(ok, sin, 1.0)[:, None], 0.0)
                ang = np.where(ok, 0.2 * sin, 0.0)
                H, L, U = rot(H, ax, ang), rot(L, ax, ang), rot(U, ax, ang)
        elif sym == "/":
            ang = np.radians(a[:, 0])
            L, U = rot(L, H, ang), rot(U, H, ang)
        elif sym == "&":
            ang = np.radians(a[:, 0])
            H, U = rot(H, L, ang), rot(U, L, ang)
        elif sym == "[":
            stack.append((pos, H, L, U, current))
        elif sym == "]":
            pos, H, L, U, current = stack.pop()
    return np.stack(S, axis=1), np.stack(E, axis=1), np.stack(R, axis=1), np.asarray(parent, dtype=np.int64)


def _self_intersecting(S: np.ndarray, E: np.ndarray, R: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """(N,) bool: templates whose raw branches intersect (``untangle`` would change them)."""
    from smartshapes.grammars.library.tree import _capsule_depth, _pair_kind

    k = S.shape[1]
    I, J = np.triu_indices(k, 1)
    kind = _pair_kind(parent, I, J)
    N = len(S)
    dep = _capsule_depth(
        S[:, I].reshape(-1, 3),
        E[:, I].reshape(-1, 3),
        R[:, I].ravel(),
        S[:, J].reshape(-1, 3),
        E[:, J].reshape(-1, 3),
        R[:, J].ravel(),
        np.tile(kind, N),
    )
    return (dep.reshape(N, -1) > 0.0).any(axis=1)


def template_capsules(trees: Sequence[Element]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per lightweight tree, its template's capsules relative to its origin: ``(S, E)`` (k, 3) m and ``R`` (k,) m.

    The unit-height geometry of each seed is cached (a template is its height times it), so trees
    sharing a seed -- a crown redrawn from the forest's pool -- cost one lookup; templates that
    ``untangle`` changes are cached per (seed, height), read from the exact ``tree_template``.
    """
    from smartshapes.grammars.library.tree import tree_template

    keys = [(int(t.params.get("seed", 0)), float(t.params.get("height", 4.0))) for t in trees]
    todo = sorted({sd for sd, _ in keys if sd not in _CACHE})
    if todo:
        if len(_CACHE) + len(todo) > _CACHE_MAX:
            _CACHE.clear()
        S, E, R, par = _turtle(todo)
        bad = _self_intersecting(S, E, R, par)
        for i, sd in enumerate(todo):
            _CACHE[sd] = None if bad[i] else (S[i], E[i], R[i])  # type: ignore[index]
    out = []
    for sd, h in keys:
        unit = _CACHE[sd]  # type: ignore[index]
        if unit is not None:
            out.append((h * unit[0], h * unit[1], h * unit[2]))
            continue
        got = _CACHE.get((sd, h))  # type: ignore[arg-type]
        if got is None:  # untangle re-rolls, shortens or prunes some branches: read the exact template
            probe = Element("tree", {"origin": np.zeros(3), "height": h, "seed": sd}, id="probe")
            br = [b for b in tree_template(probe).descendants() if b.type == "branch"]
            got = _CACHE[(sd, h)] = (
                np.array([b.params["start"] for b in br]),
                np.array([b.params["end"] for b in br]),  # type: ignore[index]
                np.array([float(b.params["radius"]) for b in br]),
            )
        out.append(got)
    return out


def tree_capsules(trees: Sequence[Element], *, origins: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every branch of ``trees`` as a capsule in world coordinates: S, E (m, 3), R (m,), owner (m,) index into ``trees``.

    ``origins`` ((n, 3), optional): where each tree's foot is to be (a tree with branches is
    translated with its foot), for testing positions an edit has not applied yet.
    """
    n = len(trees)
    if not n:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64)
    O2 = None if origins is None else np.asarray(origins, dtype=np.float64).reshape(n, 3)
    light = [not t._children for t in trees]  # noqa: SLF001  (a forest tree's only children are its branches)
    light = [lw or _is_lightweight(t) for lw, t in zip(light, trees)]
    parts: list[tuple] = [None] * n  # type: ignore[list-item]
    L = [i for i in range(n) if light[i]]
    if L:
        for i, c in zip(L, template_capsules([trees[i] for i in L])):
            parts[i] = c  # local to the foot
    for i, t in enumerate(trees):
        if parts[i] is not None:
            continue
        br = [b for b in t.descendants() if b.type == "branch"]
        o = np.asarray(t.params["origin"], dtype=np.float64)
        parts[i] = (
            np.array([b.params["start"] for b in br], dtype=np.float64).reshape(-1, 3) - o,
            np.array([b.params["end"] for b in br], dtype=np.float64).reshape(-1, 3) - o,
            np.array([float(b.params["radius"]) for b in br]),
        )
    O = np.array([t.params["origin"] for t in trees], dtype=np.float64).reshape(n, 3) if O2 is None else O2
    counts = np.fromiter((len(p[2]) for p in parts), dtype=np.int64, count=n)
    owner = np.repeat(np.arange(n), counts)
    shift = O[owner]
    S = np.concatenate([p[0] for p in parts]) + shift
    E = np.concatenate([p[1] for p in parts]) + shift
    R = np.concatenate([p[2] for p in parts])
    return S, E, R, owner


def crown_reach(trees: Sequence[Element]) -> np.ndarray:
    """(n,) a bound (m) on how far each tree's branches reach from its foot, horizontally or up (``1.1 height`` for a template)."""
    out = np.empty(len(trees))
    for i, t in enumerate(trees):
        if _is_lightweight(t):
            out[i] = 1.1 * float(t.params.get("height", 4.0))
        else:
            o = np.asarray(t.params["origin"], dtype=np.float64)
            pts = [np.asarray(b.params[k], dtype=np.float64) for b in t.descendants() if b.type == "branch" for k in ("start", "end")]
            rad = max((float(b.params["radius"]) for b in t.descendants() if b.type == "branch"), default=0.0)
            out[i] = (float(np.linalg.norm(np.array(pts) - o, axis=1).max()) if pts else 0.0) + rad
    return out


def crown_boxes(S: np.ndarray, E: np.ndarray, R: np.ndarray, owner: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per tree, the box (lo, hi) (n, 3) holding all its capsules."""
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    count = np.bincount(owner, minlength=n)
    start = np.r_[0, np.cumsum(count)[:-1]]
    has = count > 0
    if has.any():
        lo[has] = np.minimum.reduceat(np.minimum(S, E) - R[:, None], start[has], axis=0)
        hi[has] = np.maximum.reduceat(np.maximum(S, E) + R[:, None], start[has], axis=0)
    return lo, hi


def capsule_pairs_depth(S, E, R, owner, *, candidates: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs of capsules of *different* owners that overlap: (a, b) capsule rows and the depth (m, > 0).

    ``candidates`` ((m,) bool, optional): only pairs with at least one candidate capsule. Two levels
    on the uniform grid (:func:`smartshapes.core.spatial.box_pairs`): pairs of owners whose boxes
    overlap, then the capsule pairs of those owners whose boxes overlap, then the exact distance.
    """
    lo = np.minimum(S, E) - R[:, None]
    hi = np.maximum(S, E) + R[:, None]
    n = int(owner.max()) + 1 if len(owner) else 0
    count = np.bincount(owner, minlength=n)
    start = np.r_[0, np.cumsum(count)[:-1]]  # owners are contiguous and increasing
    tlo = np.full((n, 3), np.inf)
    thi = np.full((n, 3), -np.inf)
    has = count > 0
    if has.any():
        tlo[has] = np.minimum.reduceat(lo, start[has], axis=0)
        thi[has] = np.maximum.reduceat(hi, start[has], axis=0)
    ta, tb = box_pairs(tlo, thi)  # neighbouring trees
    if candidates is not None and len(ta):
        ct = np.zeros(n, dtype=bool)
        ct[owner[candidates]] = True
        keep = ct[ta] | ct[tb]
        ta, tb = ta[keep], tb[keep]
    if not len(ta):
        z = np.zeros(0, dtype=np.int64)
        return z, z, np.zeros(0)

    def reaching(t_own, t_other):  # per tree pair, the capsules of t_own inside t_other's box
        k = count[t_own]
        pair = np.repeat(np.arange(len(t_own)), k)
        rows = start[t_own][pair] + (np.arange(int(k.sum())) - np.repeat(np.cumsum(k) - k, k))
        inside = np.all((lo[rows] <= thi[t_other][pair]) & (hi[rows] >= tlo[t_other][pair]), axis=1)
        return pair[inside], rows[inside]

    pa, ra = reaching(ta, tb)
    pb, rb = reaching(tb, ta)
    ka = np.bincount(pa, minlength=len(ta))
    kb = np.bincount(pb, minlength=len(ta))
    sa = np.r_[0, np.cumsum(ka)[:-1]]
    sb = np.r_[0, np.cumsum(kb)[:-1]]
    per = ka * kb
    pair = np.repeat(np.arange(len(ta)), per)
    local = np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per)
    a = ra[sa[pair] + local // np.maximum(kb[pair], 1)]
    b = rb[sb[pair] + local % np.maximum(kb[pair], 1)]
    ov = np.all((lo[a] <= hi[b]) & (hi[a] >= lo[b]), axis=1)
    if candidates is not None:
        ov &= candidates[a] | candidates[b]
    a, b = a[ov], b[ov]
    if not len(a):
        return a, b, np.zeros(0)
    dep = R[a] + R[b] - segment_distance(S[a], E[a], S[b], E[b])
    hit = dep > 0.0
    return a[hit], b[hit], dep[hit]


def _clusters(P: np.ndarray, h: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Boxes covering the points ``P`` (k, 2), one per occupied cell of side ``4 h`` (so distant edits do not make one huge box)."""
    c = np.floor(P / (4.0 * h)).astype(np.int64)
    out = []
    for key in np.unique(c, axis=0):
        m = np.all(c == key, axis=1)
        out.append((P[m].min(axis=0), P[m].max(axis=0)))
    return out


def tree_collisions(
    trees: Sequence[Element], *, among: np.ndarray | None = None, origins: np.ndarray | None = None, heights: np.ndarray | None = None
) -> list[tuple[int, int, float]]:
    """Pairs ``(i, j, depth)`` (``i < j`` indices into ``trees``) whose branches intersect, deepest penetration in m.

    ``among`` ((n,) bool, optional): only pairs with at least one of these trees (and only trees
    whose feet are within two reach bounds of theirs are read); ``origins``: feet to test instead
    of the trees' own; ``heights``: the trees' heights, when the caller has them.
    """
    n = len(trees)
    if n < 2:
        return []
    idx = np.arange(n)
    if among is not None:
        among = np.asarray(among, dtype=bool)
        if not among.any():
            return []
        O = np.array([t.params["origin"] for t in trees], dtype=np.float64) if origins is None else np.asarray(origins, dtype=np.float64)
        A = np.flatnonzero(among)

        def height(i):
            return float(heights[i]) if heights is not None else float(trees[i].params.get("height", 4.0))

        # feet within the two trees' reach bounds (1.25 x the template's 1.1 h, for bent trees):
        # pad from the tested trees' heights and their candidates', grown until it holds both
        ha = max(height(i) for i in A.tolist())
        hn = ha
        while True:
            pad = 1.25 * 1.1 * (ha + hn)
            near = np.zeros(n, dtype=bool)
            for lo_, hi_ in _clusters(O[A, :2], pad):
                near |= np.all((O[:, :2] >= lo_ - pad) & (O[:, :2] <= hi_ + pad), axis=1)
            got = max((height(i) for i in np.flatnonzero(near).tolist()), default=hn)
            if got <= hn:
                break
            hn = got
        if len(A) <= 16:  # a few trees: each pair's own reach bound, not the boxes around them
            cand = np.flatnonzero(near)
            hc = np.fromiter((height(i) for i in cand.tolist()), dtype=np.float64, count=len(cand))
            hA = np.fromiter((height(i) for i in A.tolist()), dtype=np.float64, count=len(A))
            dist = np.sqrt(((O[cand, None, :2] - O[None, A, :2]) ** 2).sum(axis=2))
            near[cand[~np.any(dist <= 1.25 * 1.1 * (hc[:, None] + hA[None, :]), axis=1)]] = False
        idx = np.flatnonzero(near | among)
        trees = [trees[i] for i in idx]
        origins = None if origins is None else np.asarray(origins)[idx]
        among = among[idx]
    S, E, R, owner = tree_capsules(trees, origins=origins)
    cand = None if among is None else among[owner]
    a, b, dep = capsule_pairs_depth(S, E, R, owner, candidates=cand)
    out: dict[tuple[int, int], float] = {}
    for i, j, x in zip(idx[owner[a]].tolist(), idx[owner[b]].tolist(), dep.tolist()):
        key = (i, j) if i < j else (j, i)
        out[key] = max(out.get(key, 0.0), x)
    return [(i, j, x) for (i, j), x in sorted(out.items())]


def untangle_forest(trees: Sequence[Element], *, seed: int = 0, rounds: int = 12) -> int:
    """Re-seed lightweight trees until no two trees' branches intersect (in place); returns the trees re-seeded.

    Of each intersecting pair the later lightweight tree gets a new ``seed`` (a new crown; its foot,
    height and colours stay), drawn from a generator seeded with ``seed``. Trees with branches are
    never changed. Stops after ``rounds`` (a pair of trees too close for any crown stays).
    """
    rng = np.random.default_rng([int(seed) & 0x7FFFFFFF, 0x5EED])
    changed = 0
    among = None
    for _ in range(int(rounds)):
        col = tree_collisions(trees, among=among)
        if not col:
            break
        among = np.zeros(len(trees), dtype=bool)
        for i, j, _ in col:
            k = j if _is_lightweight(trees[j]) else i
            if not _is_lightweight(trees[k]) or among[k]:
                continue
            trees[k].params["seed"] = int(rng.integers(0, 2**31 - 1))
            among[k] = True
            changed += 1
        if not among.any():
            break
    return changed
