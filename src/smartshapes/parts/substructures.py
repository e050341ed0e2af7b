"""Substructures at the level a builder thinks in: LDraw sub-models, their classes and their level graphs.

The thesis's objects have two levels (3.2.1); a LEGO model has more: an MPD's ``0 FILE``
sub-models (a minifig, a door, a wheel with its tyre) are nested and instanced several times. The
shape graph keeps every part as a node and records the sub-model instances as a tree of
*substructures* (:attr:`ShapeGraph.substructures`, node ``groups``). This module gives them:

* a **class** (:func:`substructure_classes`): which substructures are interchangeable. Two are
  when they are instances of the same sub-model file; when their names agree once numbers, side
  words (left/right/front/back/rear/top/bottom/upper/lower, l/r) and a set-number prefix
  (``6071 - ``) are removed (``Minifig 1`` ... ``Minifig 5``, ``Door front`` and ``Door back``,
  ``front_axle`` and ``rear_axle``); or when they hold the same *set* of part types and their
  part counts are within ``size_ratio`` (1.3) of each other (a mirrored tower built from the same
  kinds of bricks, the wheel sub-models of two different tractors). Classes are the connected
  components of these relations across all the graphs given, named by their most common base
  name;
* a **docking signature** (:func:`docking_signature`): the multiset of connections crossing a
  substructure's boundary, each as (inside type, outside type, connector kind);
* **level graphs** (:func:`level_graph`): the graph of one substructure's children, each child
  substructure contracted to one node typed by its class (``[Minifig]``), the loose parts kept, so
  the matching-cut search (:mod:`.matching`) runs at the sub-model level as well as the brick level.

Non-LDraw inputs have no substructures (today's behaviour) unless a labels file lists
``"groups"`` (:mod:`.assembly`).
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from typing import Iterable

import numpy as np

from smartshapes.parts.shape_graph import ShapeGraph

__all__ = ["base_name", "substructure_classes", "docking_signature", "boundary_edges", "level_graph", "DEFAULT_SIZE_RATIO"]

DEFAULT_SIZE_RATIO = 1.3
_SIDE = r"(left|right|front|back|rear|top|bottom|upper|lower|inner|outer|l|r|lh|rh|a|b)"


def base_name(name: str) -> str:
    """A sub-model name without extension, set-number prefix, numbers and side words (lower case)."""
    s = re.sub(r"\.(ldr|mpd|dat)$", "", str(name).strip(), flags=re.I)
    s = re.sub(r"^\s*\d+(-\d+)?\s+-\s+", "", s)  # "6071 - Door front" -> "Door front"
    words = [w for w in re.split(r"[\s_\-.#:]+", s.lower()) if w]
    keep = [w for w in words if not re.fullmatch(r"\d+|" + _SIDE, w)]
    return " ".join(keep) or s.lower()


def substructure_classes(graphs: Iterable[ShapeGraph], *, size_ratio: float = DEFAULT_SIZE_RATIO) -> dict[tuple[int, str], str]:
    """``(graph index, substructure id) -> class name`` over all ``graphs`` (see the module doc).

    Root substructures (no parent: the main model) get their own class and never match.
    """
    graphs = list(graphs)
    items: list[tuple[int, str]] = []
    info: list[tuple[str, str, frozenset, int]] = []
    for gi, g in enumerate(graphs):
        members = g.substructure_parts()
        assert g.substructures is not None  # by construction: ShapeGraph.__post_init__ fills it in
        for s in g.substructures:
            parts = members.get(s["id"], np.zeros(0, np.int64))
            items.append((gi, s["id"]))
            info.append(
                (
                    str(s.get("name", s["id"])).lower(),
                    base_name(s.get("name", s["id"])) if s.get("parent") else f"<root {gi}>",
                    frozenset(g.types[i] for i in parts.tolist()),
                    len(parts),
                )
            )
    parent = list(range(len(items)))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    def union(a: int, b: int) -> None:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)

    roots = {k for k, (gi, sid) in enumerate(items) if not graphs[gi].substructure(sid).get("parent")}
    by_file: dict[tuple[int, str], int] = {}
    by_base: dict[str, int] = {}
    for k, (fname, base, _, _) in enumerate(info):
        if k in roots:
            continue
        key = (items[k][0], fname)
        if key in by_file:
            union(k, by_file[key])
        by_file.setdefault(key, k)
        if base in by_base:
            union(k, by_base[base])
        by_base.setdefault(base, k)
    cand = [k for k in range(len(items)) if k not in roots and info[k][3] > 0]
    for x in range(len(cand)):
        for y in range(x + 1, len(cand)):
            a, b = cand[x], cand[y]
            if info[a][2] == info[b][2] and max(info[a][3], info[b][3]) <= size_ratio * min(info[a][3], info[b][3]):
                union(a, b)
    groups: dict[int, list[int]] = defaultdict(list)
    for k in range(len(items)):
        groups[find(k)].append(k)
    out: dict[tuple[int, str], str] = {}
    for group in groups.values():
        name = Counter(info[k][1] for k in group).most_common(1)[0][0]
        for k in group:
            out[items[k]] = name
    return out


def boundary_edges(g: ShapeGraph, parts: np.ndarray) -> np.ndarray:
    """Indices of the edges with exactly one end in ``parts``."""
    inside = np.zeros(g.n, dtype=bool)
    inside[np.asarray(parts, dtype=np.int64)] = True
    if not len(g.edges):
        return np.zeros(0, np.int64)
    return np.flatnonzero(inside[g.edges[:, 0]] != inside[g.edges[:, 1]])


def docking_signature(g: ShapeGraph, parts: np.ndarray) -> Counter:
    """Multiset of ``(inside type, outside type, kind)`` over the connections leaving ``parts``."""
    inside = np.zeros(g.n, dtype=bool)
    inside[np.asarray(parts, dtype=np.int64)] = True
    out: Counter = Counter()
    assert g.kinds is not None  # by construction: ShapeGraph.__post_init__ fills it in
    for k in boundary_edges(g, parts).tolist():
        a, b = g.edges[k]
        i, o = (a, b) if inside[a] else (b, a)
        out[(g.types[i], g.types[o], g.kinds[k])] += 1
    return out


def level_graph(g: ShapeGraph, sid: str, classes: dict[str, str]) -> tuple[ShapeGraph, list[np.ndarray]]:
    """The graph of substructure ``sid``'s children: each child contracted to one node.

    Returns ``(graph, members)``: node k of ``graph`` stands for the parts ``members[k]`` of
    ``g`` (one part for a loose part; all parts of a child substructure, typed ``[class]``).
    Contracted edges keep the kind of one of the connections they stand for (the strongest).
    Parts outside ``sid`` are left out.
    """
    from smartshapes.parts.connectors import connection_kind

    members_of = g.substructure_parts()
    mine = members_of.get(sid, np.zeros(0, np.int64))
    # by construction: ShapeGraph.__post_init__ fills both in
    assert g.substructures is not None and g.kinds is not None
    children = [s["id"] for s in g.substructures if s.get("parent") == sid]
    node_of = np.full(g.n, -1, dtype=np.int64)
    members: list[np.ndarray] = []
    types: list[str] = []
    ids: list[str] = []
    for c in children:
        m = members_of.get(c, np.zeros(0, np.int64))
        if not len(m):
            continue
        node_of[m] = len(members)
        members.append(m)
        types.append(f"[{classes.get(c, c)}]")
        ids.append(c)
    for i in mine.tolist():
        if node_of[i] < 0:
            node_of[i] = len(members)
            members.append(np.array([i], dtype=np.int64))
            types.append(g.types[i])
            ids.append(g.ids[i])
    kinds: dict[tuple[int, int], set[str]] = defaultdict(set)
    for (a, b), k in zip(g.edges.tolist(), g.kinds):
        x, y = node_of[a], node_of[b]
        if x >= 0 and y >= 0 and x != y:
            kinds[(min(x, y), max(x, y))].add(k)
    E = sorted(kinds)
    bb = np.stack([np.stack([g.bboxes[m, 0].min(axis=0), g.bboxes[m, 1].max(axis=0)]) for m in members]) if members else np.zeros((0, 2, 3))
    lg = ShapeGraph(
        ids, types, bb, np.asarray(E, dtype=np.int64).reshape(-1, 2), name=f"{g.name}/{sid}", kinds=[connection_kind(kinds[e]) for e in E]
    )
    return lg, members
