"""The connections of an LDraw assembly: mating connectors first, contact where nothing mates.

An edge of the shape graph means *attached*. For LDraw parts (:func:`ldraw_connections`):

1. every pair of parts with a mating pair of connectors (:func:`~smartshapes.parts.connectors.find_mates`:
   a stud in an anti-stud, a pin or an axle in a hole, a wheel on a wheel pin, a bar in a clip)
   is an edge labelled with the male kind (``stud``, ``pin``, ...; the strongest when several);
2. a part with no mating connector at all (LDraw draws no connection geometry for tyres on
   rims, minifig arms in torsos, hands on arms) is joined by ``contact`` edges to the parts its
   surface touches (:mod:`.contact`);
3. if the assembly is still in several pieces, every touching pair of parts in different pieces
   is joined too (a hinge pivot, a clip on a bar that no primitive draws).

A ``contact`` edge between a part described as a ``Hinge`` (or ``Clip``) and its neighbour is
labelled ``hinge`` (``clip``). Two bricks that only touch side by side, both attached elsewhere,
are *not* connected: that is what keeps the graph of a brick model from being dense.
"""

from __future__ import annotations

import re
from collections import defaultdict

import numpy as np

from smartshapes.parts.connectors import KINDS, Connectors, connection_kind, find_mates
from smartshapes.parts.contact import DEFAULT_CONTACT_TOL, detect_contacts

__all__ = ["ldraw_connections", "world_connectors"]


def world_connectors(items: list[Connectors]) -> Connectors:
    """One :class:`Connectors` of all parts (owner = part index)."""
    out = []
    for k, c in enumerate(items):
        if len(c):
            out.append(type(c)(c.kinds, c.pos, c.axis, c.length, np.full(len(c), k, dtype=np.int64)))
    return Connectors.concat(out)


def _components(n: int, edges: np.ndarray) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not len(edges):
        return np.arange(n)
    A = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return connected_components(A, directed=False)[1]


def _contact_kind(da: str, db: str) -> str:
    for word, kind in (("hinge", "hinge"), ("clip", "clip")):
        if re.search(rf"\b{word}\b", da.lower()) or re.search(rf"\b{word}\b", db.lower()):
            return kind
    return "contact"


def ldraw_connections(
    connectors: list[Connectors],
    vertices: list[np.ndarray],
    faces: list[np.ndarray],
    descriptions: list[str],
    *,
    contact_tol: float = DEFAULT_CONTACT_TOL,
    local=None,
    poses: np.ndarray | None = None,
) -> tuple[np.ndarray, list[str], dict[str, int]]:
    """Edges ``(m, 2)``, their kinds and counts for parts with world-frame ``connectors``.

    See the module docstring for the three steps. ``local`` and ``poses`` (rigid parts in their own
    frames, :func:`~smartshapes.parts.contact.detect_contacts`) make the contact tests faster. ``counts`` has ``mates`` (mating connector
    pairs), ``connector_edges``, ``contact_edges`` and ``bridge_edges``.
    """
    n = len(vertices)
    bb = np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in vertices])
    C = world_connectors(connectors)
    a, b, _, _ = find_mates(C)
    kinds_of: dict[tuple[int, int], set[str]] = defaultdict(set)
    for i, j, k in zip(C.owner[a].tolist(), C.owner[b].tolist(), C.kinds[a].tolist()):
        kinds_of[(min(i, j), max(i, j))].add(KINDS[k])
    edges = sorted(kinds_of)
    kinds = [connection_kind(kinds_of[e]) for e in edges]
    mated = np.zeros(n, dtype=bool)
    for i, j in edges:
        mated[i] = mated[j] = True
    counts = {"mates": int(len(a)), "connector_edges": len(edges), "contact_edges": 0, "bridge_edges": 0}
    have = set(edges)
    # 2. parts no connector attaches: contact
    lone = ~mated
    if lone.any():
        E = detect_contacts(
            vertices, faces, contact_tol=contact_tol, select=lambda p: lone[p[:, 0]] | lone[p[:, 1]], bboxes=bb, local=local, poses=poses
        )
        for i, j in E.tolist():
            if (i, j) not in have:
                have.add((i, j))
                edges.append((i, j))
                kinds.append(_contact_kind(descriptions[i], descriptions[j]))
                counts["contact_edges"] += 1
    # 3. pieces still apart: every touching pair across them
    comp = _components(n, np.asarray(edges, dtype=np.int64).reshape(-1, 2))
    if len(np.unique(comp)) > 1:
        E = detect_contacts(
            vertices, faces, contact_tol=contact_tol, select=lambda p: comp[p[:, 0]] != comp[p[:, 1]], bboxes=bb, local=local, poses=poses
        )
        for i, j in E.tolist():
            if (i, j) not in have:
                have.add((i, j))
                edges.append((i, j))
                kinds.append(_contact_kind(descriptions[i], descriptions[j]))
                counts["bridge_edges"] += 1
    return np.asarray(edges, dtype=np.int64).reshape(-1, 2), kinds, counts
