"""Candidate pairs of replaceable substructures (S1 in a host, S2 in a donor), at every level.

:func:`candidates` gathers, for one host/donor pair (the same assembly for in-object
replacement), the pairs the substitution then tries. There are four levels; they take turns
(one candidate of each in turn), and within a level the candidates are in a seeded random order,
those with more part types first, then those made of different parts (in-object, a swap of two
copies of the same parts only turns them):

``substructure``
    two substructures of the same class (:mod:`.substructures`: instances of one LDraw
    sub-model, ``Minifig 1`` and ``Minifig 3``, ``Door front`` and ``Door back``): the cut is
    every connection crossing the substructure's boundary (its docking signature). In-object, a
    substructure is never paired with one that contains it or with an identical copy of itself.
``level``
    matching cuts (Algorithm 1, :mod:`.matching`) in the *level graphs* of the substructure
    tree: each sub-model's children, every child sub-model contracted to one node of its class
    (levels made mostly of loose parts are left to the brick-level search).
``bridge``
    substructures hanging from the rest by one or two connections (a mirror on its bracket, a
    wheel on its holder): cuts of one or two edges, for which the dual graph has no circuit (a
    cut around them would have length 1 or 2 < 3), found directly — a bridge is an edge on no
    cycle; two edges form a cut when every cycle through one goes through the other, found by
    giving every non-tree edge of a spanning forest a random 64-bit label and every tree edge
    the XOR of the labels of the non-tree edges whose cycles cover it (bridges get 0, the two
    edges of a 2-cut get equal labels). Two such cuts match when their connections have the same
    (inside type, outside type, kind) in some order, as the thesis's cuts do;
``cut``
    matching cuts of the full shape graphs, the thesis's brick-level search.

Every candidate is then placed (:mod:`.docking`) and judged (:mod:`.plausibility`) by
:func:`smartshapes.parts.variation.vary`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from smartshapes.parts.shape_graph import ShapeGraph
from smartshapes.parts.substructures import boundary_edges, level_graph, substructure_classes

__all__ = ["Candidate", "candidates", "small_cuts", "LEVELS"]

LEVELS = ("substructure", "level", "bridge", "cut")


@dataclass
class Candidate:
    """S1 (host nodes) and S2 (donor nodes), sorted, with where they come from."""

    s1: np.ndarray
    s2: np.ndarray
    level: str
    info: dict[str, Any] = field(default_factory=dict)
    cut: Any = None  # the MatchingCut for level "cut"


def _key_of(g: ShapeGraph, s: np.ndarray) -> tuple:
    """What a substructure is made of, placement-free: sorted (file, colour) of its parts."""
    return tuple(sorted((g.names[i], int(g.codes[i])) for i in s.tolist()))


_ARR: dict[tuple[int, tuple[int, ...]], tuple] = {}


def _arrangement(g: ShapeGraph, s: np.ndarray) -> tuple:
    """Files, colours and relative placements (to the first part): equal for identical copies."""
    key = (id(g), tuple(np.asarray(s).tolist()))
    hit = _ARR.get(key)
    if hit is not None:
        return hit
    if len(_ARR) > 20000:
        _ARR.clear()
    _ARR[key] = out = _arrangement_of(g, s)
    return out


def _arrangement_of(g: ShapeGraph, s: np.ndarray) -> tuple:
    s = np.asarray(s)
    if not len(s):
        return ()
    # placements relative to the part that sorts first by (file, colour): the same for any copy
    first = min(s.tolist(), key=lambda i: (g.names[i], int(g.codes[i]), tuple(np.round(g.poses[i][:3, :3] * 10).astype(int).ravel().tolist())))
    P = np.linalg.inv(g.poses[first]) @ g.poses[s]
    t = np.round(P[:, :3, 3]).astype(int)
    R = np.round(P[:, :3, :3] * 10).astype(int).reshape(len(s), -1)
    return tuple(sorted((g.names[i], int(g.codes[i]), tuple(t[k].tolist()), tuple(R[k].tolist())) for k, i in enumerate(s.tolist())))


def _substructure_pairs(gx: ShapeGraph, gy: ShapeGraph, same: bool) -> list[Candidate]:
    cls = substructure_classes([gx] if same else [gx, gy])
    mx = gx.substructure_parts()
    my = mx if same else gy.substructure_parts()
    out = []
    for a in gx.substructures:
        if not a.get("parent"):
            continue
        for b in gy.substructures:
            if not b.get("parent"):
                continue
            ca, cb = cls[(0, a["id"])], cls[(0, b["id"])] if same else cls[(1, b["id"])]
            if ca != cb or (same and a["id"] == b["id"]):
                continue
            s1, s2 = mx.get(a["id"]), my.get(b["id"])
            if s1 is None or s2 is None or not len(s1) or not len(s2):
                continue
            if same and (np.intersect1d(s1, s2).size or _arrangement(gx, s1) == _arrangement(gy, s2)):
                continue
            out.append(Candidate(s1, s2, "substructure", {"substructures": [a["id"], b["id"]], "names": [a.get("name"), b.get("name")], "class": ca}))
    return out


def _level_pairs(gx: ShapeGraph, gy: ShapeGraph, same: bool, *, q: int, max_length: int, limit: int) -> list[Candidate]:
    from smartshapes.parts.matching import matching_cuts

    cls_all = substructure_classes([gx] if same else [gx, gy])
    cx = {sid: c for (gi, sid), c in cls_all.items() if gi == 0}
    cy = cx if same else {sid: c for (gi, sid), c in cls_all.items() if gi == 1}
    lx = [level_graph(gx, s["id"], cx) for s in gx.substructures]
    ly = lx if same else [level_graph(gy, s["id"], cy) for s in gy.substructures]
    out: list[Candidate] = []
    for i, (La, ma) in enumerate(lx):
        if La.n < 3 or not len(La.edges):
            continue
        # only levels made mostly of contracted children: the brick level is searched anyway
        if sum(len(m) for m in ma if len(m) > 1) < 0.5 * sum(len(m) for m in ma):
            continue
        for j, (Lb, mb) in enumerate(ly):
            if same and j != i:
                continue
            if Lb.n < 3 or not len(Lb.edges) or sum(len(m) for m in mb if len(m) > 1) < 0.5 * sum(len(m) for m in mb):
                continue
            s = matching_cuts(La, None if same else Lb, q=q, max_length=max_length, max_cuts=limit)
            for c in s.cuts[:limit]:
                s1 = np.unique(np.concatenate([ma[k] for k in c.s1.tolist()]))
                s2 = np.unique(np.concatenate([mb[k] for k in c.s2.tolist()]))
                out.append(
                    Candidate(
                        s1,
                        s2,
                        "level",
                        {"level": [La.name, Lb.name], "nodes": [[La.ids[k] for k in c.s1.tolist()], [Lb.ids[k] for k in c.s2.tolist()]]},
                    )
                )
    return out


def small_cuts(g: ShapeGraph, *, seed: int = 0, max_per_group: int = 64) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cuts of one or two connections: ``[(edge indices, smaller side's nodes), ...]``.

    See the module docstring for the XOR labelling, made on a depth-first spanning forest so
    that every side is read off the preorder: the subtree below a tree edge is a slice of it; a
    bridge cuts off its subtree; two tree edges of one label cut off the nodes between them
    (nested) or both their subtrees (side by side); a tree edge and the one non-tree edge of its
    label cut off the tree edge's subtree. Each side is at most half of its component (both sides
    when they are equal); equal sides are listed once.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, depth_first_order

    n, E = g.n, g.edges
    m = len(E)
    if m == 0:
        return []
    A = coo_matrix((np.arange(1, m + 1), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = A + A.T
    ncomp, comp = connected_components(A, directed=False)
    pre_parts, pred = [], np.full(n, -9999, dtype=np.int64)
    for c in range(ncomp):
        root = int(np.flatnonzero(comp == c)[0])
        order, pr = depth_first_order(A, root, directed=False, return_predecessors=True)
        pre_parts.append(order)
        pred[order] = pr[order]
    pre = np.concatenate(pre_parts)
    tin = np.empty(n, dtype=np.int64)
    tin[pre] = np.arange(n)
    child = pre[pred[pre] >= 0]  # every non-root node, with its tree edge to its parent
    parent_edge = np.full(n, -1, dtype=np.int64)
    if len(child):
        parent_edge[child] = np.asarray(A[child, pred[child]]).ravel().astype(np.int64) - 1
    tree = np.zeros(m, dtype=bool)
    tree[parent_edge[child]] = True
    child_of = np.full(m, -1, dtype=np.int64)
    child_of[parent_edge[child]] = child
    rng = np.random.default_rng(seed)
    label = np.zeros(m, dtype=np.uint64)
    nontree = np.flatnonzero(~tree)
    label[nontree] = rng.integers(1, np.iinfo(np.uint64).max, size=len(nontree), dtype=np.uint64, endpoint=True)
    acc = np.zeros(n, dtype=np.uint64)  # XOR of the labels of non-tree edges at each node
    np.bitwise_xor.at(acc, E[nontree, 0], label[nontree])
    np.bitwise_xor.at(acc, E[nontree, 1], label[nontree])
    size = np.ones(n, dtype=np.int64)
    sub = acc.copy()
    for v in pre[::-1].tolist():  # children before parents
        p = pred[v]
        if p >= 0:
            size[p] += size[v]
            sub[p] ^= sub[v]
    label[tree] = sub[child_of[tree]]
    csize = np.bincount(comp, minlength=ncomp)

    def subtree(c: int) -> np.ndarray:
        return pre[tin[c] : tin[c] + size[c]]

    def smaller(S: np.ndarray, k: int) -> list[np.ndarray]:
        """The side(s) of at most half the component: S or its complement (both on a tie)."""
        total = csize[comp[k]]
        inside = np.zeros(n, dtype=bool)
        inside[S] = True
        other = np.flatnonzero(~inside & (comp == comp[k]))
        return [np.sort(x) for x in (S, other) if 0 < len(x) <= total // 2]

    out: list[tuple[np.ndarray, np.ndarray]] = []
    seen: set[bytes] = set()

    def add(edges: list[int], sides: list[np.ndarray]) -> None:
        for S in sides:
            key = S.tobytes()
            if key not in seen:
                seen.add(key)
                out.append((np.array(edges, dtype=np.int64), S))

    for e in np.flatnonzero(tree & (label == 0)).tolist():  # bridges
        c = int(child_of[e])
        add([e], smaller(subtree(c), c))
    nz = label != 0
    uniq, cnt = np.unique(label[nz], return_counts=True)
    for L in uniq[cnt >= 2].tolist():
        grp = np.flatnonzero(label == L)[:max_per_group].tolist()
        for x in range(len(grp)):
            for y in range(x + 1, len(grp)):
                e, f = grp[x], grp[y]
                if tree[e] and tree[f]:
                    ce, cf = int(child_of[e]), int(child_of[f])
                    if tin[ce] <= tin[cf] < tin[ce] + size[ce]:  # f below e: the nodes between them
                        inner = np.zeros(n, dtype=bool)
                        inner[subtree(cf)] = True
                        S = subtree(ce)[~inner[subtree(ce)]]
                    elif tin[cf] <= tin[ce] < tin[cf] + size[cf]:
                        inner = np.zeros(n, dtype=bool)
                        inner[subtree(ce)] = True
                        S = subtree(cf)[~inner[subtree(cf)]]
                    else:
                        S = np.concatenate([subtree(ce), subtree(cf)])
                    add([e, f], smaller(S, ce))
                elif tree[e] or tree[f]:
                    t = e if tree[e] else f
                    c = int(child_of[t])
                    add([e, f], smaller(subtree(c), c))
    return out


def _diag_ratio(g1: ShapeGraph, s1: np.ndarray, g2: ShapeGraph, s2: np.ndarray) -> float:
    d1 = float(np.linalg.norm(g1.bboxes[s1, 1].max(axis=0) - g1.bboxes[s1, 0].min(axis=0)))
    d2 = float(np.linalg.norm(g2.bboxes[s2, 1].max(axis=0) - g2.bboxes[s2, 0].min(axis=0)))
    return max(d1, d2) / max(min(d1, d2), 1e-12)


def _cut_signature(g: ShapeGraph, edges: np.ndarray, s: np.ndarray) -> tuple:
    inside = np.zeros(g.n, dtype=bool)
    inside[s] = True
    sig = []
    for e in edges.tolist():
        a, b = g.edges[e]
        i, o = (a, b) if inside[a] else (b, a)
        sig.append((g.types[i], g.types[o], g.kinds[e]))
    return tuple(sorted(sig))


def _bridge_pairs(gx: ShapeGraph, gy: ShapeGraph, same: bool, seed: int) -> list[Candidate]:
    cx = small_cuts(gx, seed=seed)
    cy = cx if same else small_cuts(gy, seed=seed)
    by_sig: dict[tuple, list[tuple[np.ndarray, np.ndarray]]] = {}
    for e, s in cy:
        by_sig.setdefault(_cut_signature(gy, e, s), []).append((e, s))
    out = []
    sets = {id(s): set(s.tolist()) for _, s in cx + (cy if not same else [])}
    for e1, s1 in cx:
        sig = _cut_signature(gx, e1, s1)
        for e2, s2 in by_sig.get(sig, ()):
            if same:
                if not sets[id(s1)].isdisjoint(sets[id(s2)]) or _arrangement(gx, s1) == _arrangement(gy, s2):
                    continue
            out.append(Candidate(s1, s2, "bridge", {"cut_length": int(len(e1)), "signature": [list(x) for x in sig]}))
    return out


def candidates(
    gx: ShapeGraph,
    gy: ShapeGraph | None = None,
    *,
    q: int = 1,
    max_length: int = 8,
    seed: int = 0,
    levels=LEVELS,
    max_cuts: int = 400,
    order: str = "types",
    max_size_ratio: float | None = None,
) -> Iterator[Candidate]:
    """Candidate (S1, S2) pairs between host ``gx`` and donor ``gy`` (None: in-object), level by level.

    Within a level the order is seeded-random, then (``order="types"``) pairs with more part
    types first, or (``order="size"``) pairs whose S1 and S2 differ in size first (they always
    change the graph: the order the thesis-level search of plain meshes uses). With
    ``max_size_ratio``, pairs whose boxes' diagonals differ by more are dropped at once (the
    ``fit`` check of :mod:`.plausibility`, made before any geometry is moved).
    """
    from smartshapes.parts.matching import matching_cuts

    same = gy is None
    gy = gx if same else gy
    rng = np.random.default_rng(seed)
    queues: list[list[Candidate]] = []
    for level in levels:
        if level == "substructure":
            items = _substructure_pairs(gx, gy, same)
        elif level == "level":
            items = _level_pairs(gx, gy, same, q=q, max_length=max_length, limit=max_cuts)
        elif level == "bridge":
            items = _bridge_pairs(gx, gy, same, seed)
        else:
            s = matching_cuts(gx, None if same else gy, q=q, max_length=max_length)
            cuts = s.cuts
            sz = cuts.sizes() if hasattr(cuts, "sizes") else np.array([[len(c.s1), len(c.s2)] for c in cuts]).reshape(-1, 2)
            pick = np.flatnonzero(np.maximum(sz[:, 0] / gx.n, sz[:, 1] / gy.n) <= 0.5) if len(cuts) else np.zeros(0, np.int64)
            pick = rng.permutation(pick)
            pick = pick[np.argsort(sz[pick, 0] == sz[pick, 1], kind="stable")][:max_cuts]  # sizes that differ first
            items = []
            for k in pick.tolist():
                c = cuts[k]
                items.append(Candidate(c.s1, c.s2, "cut", {"length": c.length, "violations": c.violations}, c))
        if max_size_ratio is not None:
            items = [c for c in items if _diag_ratio(gx, c.s1, gy, c.s2) <= max_size_ratio]
        perm = rng.permutation(len(items)) if items else []
        items = [items[k] for k in perm]
        if order == "types":
            # more part types first, then different parts (a swap of identical parts only turns them)
            items.sort(
                key=lambda c: (
                    -(len(set(gx.types[i] for i in c.s1.tolist())) + len(set(gy.types[i] for i in c.s2.tolist()))),
                    _key_of(gx, c.s1) == _key_of(gy, c.s2),
                    len(c.s1) == len(c.s2),
                )
            )
        else:
            items.sort(key=lambda c: len(c.s1) == len(c.s2))
        queues.append(items)
    # the levels take turns, so a few results already mix sub-model and brick-level swaps
    k = 0
    while any(k < len(qu) for qu in queues):
        for qu in queues:
            if k < len(qu):
                yield qu[k]
        k += 1
