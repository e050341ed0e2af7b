"""Shape graphs G = (V, E) and the rule table R learned from them (thesis 3.2.1.1, Figs 3.6 and 3.10).

A :class:`ShapeGraph` holds one node per part (its id, semantic type ``t(e)``, axis-aligned
bounding box, rigid tag, colour and source name) and one edge per connection. It is pure data
(arrays and lists); the algorithms (:mod:`.dual_graph`, :mod:`.matching`) are functions over it.

The rule table R (:class:`RuleTable`) is the thesis's *tiling grammar*: the boolean matrix of type
pairs that may be connected (Fig. 3.10), learned as the union of the type pairs seen in one or
more input graphs. Following the paper's claim that results have "no dangling open connections",
R also records, per type, the **docking signatures** seen in the inputs: the multiset of
docking sites of a node of that type, a site being the neighbour's type and the connector kind
of the connection (``Plate@stud``: a plate attached by studs; just ``Plate`` for a ``contact``
connection, the only kind plain meshes have), so a substituted part must clip on the way the
inputs show. A node whose signature was never seen has a docking site
left open (a missing neighbour) or an extra one. :func:`check` reports both kinds of violation;
grammar-consistent substitution (:mod:`.substitute`) preserves every edge's type pair and every
node's signature by construction, so every result passes.

File formats (JSON, written atomically)
---------------------------------------
``smartshapes.parts.graph`` v1::

    {"format": "smartshapes.parts.graph", "version": 1, "name": ..., "source": ..., "units": "LDU",
     "mesh": "NAME.glb" or null,            # geometry, relative to the JSON file
     "nodes": [{"id": "p0", "type": "Brick", "bbox": [[x0, y0, z0], [x1, y1, z1]],
                "rigid": true, "color": [r, g, b], "name": "3001.dat",
                "pose": 4 x 4 placement of the part's frame (optional)}, ...],
     "edges": [["p0", "p1"], ["p1", "p2", "stud"], ...],   # a third entry: the connector kind
     "substructures": [{"id": "s1", "name": "Door front.ldr", "class": "Door", "parent": "s0",
                        "pose": 4 x 4}, ...]}               # optional; nodes then carry "group"

    Nodes of LDraw parts also carry ``"code"`` (the LDraw colour code) and ``"group"`` (the
    innermost sub-model instance holding them).

``smartshapes.parts.rules`` v1::

    {"format": "smartshapes.parts.rules", "version": 1, "sources": [...], "types": [...],
     "pairs": [["Brick", "Plate"], ...],
     "signatures": {"Brick": [{"Plate": 2, "Brick": 1}, ...], ...}}
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from smartshapes.errors import BadFile, BadInput

__all__ = [
    "dock_key",
    "GRAPH_FORMAT",
    "RULES_FORMAT",
    "ShapeGraph",
    "RuleTable",
    "learn_rules",
    "check",
    "graph_to_dict",
    "graph_from_dict",
    "save_graph",
    "load_graph",
    "save_rules",
    "load_rules",
]

GRAPH_FORMAT = "smartshapes.parts.graph"
RULES_FORMAT = "smartshapes.parts.rules"


@dataclass
class ShapeGraph:
    """The shape graph of an assembly (thesis Fig. 3.6): typed nodes, undirected connections.

    Attributes
    ----------
    ids : list of str, length n
        Unique part ids.
    types : list of str, length n
        Semantic type ``t(v)`` of each part.
    bboxes : (n, 2, 3) float array
        Axis-aligned bounding box ``[min, max]`` of each part, world units.
    edges : (m, 2) int array
        Connections as node indices, ``i < j``, sorted, no duplicates.
    rigid : (n,) bool array
        Parts the skinning moves rigidly (thesis 3.2.3.2, "rigid element case").
    colors : (n, 3) uint8 array
    names : list of str
        Source names (LDraw part file, OBJ group...).
    poses : (n, 4, 4) float array
        Placement of each part's own frame in the world (LDraw: the instance matrix; otherwise
        a translation to the box centre). Structural variation places one part's shape with
        another's pose.
    kinds : list of str, length m
        Connector kind of each edge (:mod:`.connectors`: ``stud``, ``pin``, ``axle``,
        ``wheelpin``, ``bar``, ``hinge``, ``clip``; ``contact`` when the parts only touch, the
        default and what plain meshes get).
    codes : (n,) int array
        LDraw colour code of each part (-1: not an LDraw part).
    groups : list of str, length n
        Id of the innermost substructure holding each part (``""``: none).
    substructures : list of dict
        The substructure tree (LDraw sub-model instances, or groups from a labels file): each
        ``{"id", "name", "class", "parent", "pose"}``; a substructure's parts are those whose
        group is it or one of its descendants (:meth:`substructure_parts`).
    """

    ids: list[str]
    types: list[str]
    bboxes: np.ndarray
    edges: np.ndarray
    rigid: np.ndarray | None = None
    colors: np.ndarray | None = None
    names: list[str] | None = None
    name: str = "assembly"
    source: str = ""
    units: str = ""
    mesh: str | None = None
    poses: np.ndarray | None = None
    kinds: list[str] | None = None
    codes: np.ndarray | None = None
    groups: list[str] | None = None
    substructures: list[dict[str, Any]] | None = None
    _index: dict[str, int] = field(default=None, repr=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        n = len(self.ids)
        self.ids = [str(i) for i in self.ids]
        self.types = [str(t) for t in self.types]
        if len(self.types) != n:
            raise BadInput(f"shape graph {self.name!r}: {n} ids but {len(self.types)} types")
        if len(set(self.ids)) != n:
            dup = next(i for i, c in Counter(self.ids).items() if c > 1)
            raise BadInput(f"shape graph {self.name!r}: part id {dup!r} is used twice; ids must be unique")
        self.bboxes = np.asarray(self.bboxes, dtype=np.float64).reshape(n, 2, 3)
        if not np.all(np.isfinite(self.bboxes)) or np.any(self.bboxes[:, 0] > self.bboxes[:, 1]):
            raise BadInput(f"shape graph {self.name!r}: every bbox must be finite with min <= max")
        e = np.asarray(self.edges, dtype=np.int64).reshape(-1, 2)
        kinds = ["contact"] * len(e) if self.kinds is None else [str(k) for k in self.kinds]
        if len(kinds) != len(e):
            raise BadInput(f"shape graph {self.name!r}: {len(e)} edges but {len(kinds)} edge kinds")
        self.edges, self.kinds = _clean_edges(e, n, self.name, kinds)
        self.codes = np.full(n, -1, dtype=np.int64) if self.codes is None else np.asarray(self.codes, dtype=np.int64).reshape(n)
        self.groups = [""] * n if self.groups is None else [str(x) for x in self.groups]
        if len(self.groups) != n:
            raise BadInput(f"shape graph {self.name!r}: {n} parts but {len(self.groups)} group ids")
        self.substructures = [] if self.substructures is None else [dict(x) for x in self.substructures]
        self.rigid = np.zeros(n, dtype=bool) if self.rigid is None else np.asarray(self.rigid, dtype=bool).reshape(n)
        self.colors = np.full((n, 3), 170, dtype=np.uint8) if self.colors is None else np.asarray(self.colors).astype(np.uint8).reshape(n, 3)
        self.names = list(self.ids) if self.names is None else [str(s) for s in self.names]
        if self.poses is None:
            self.poses = np.tile(np.eye(4), (n, 1, 1))
            self.poses[:, :3, 3] = self.bboxes.mean(axis=1)
        else:
            self.poses = np.asarray(self.poses, dtype=np.float64).reshape(n, 4, 4)
        self._index = {k: i for i, k in enumerate(self.ids)}

    # --- views ------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def centres(self) -> np.ndarray:
        """(n, 3) centres of the bounding boxes."""
        return self.bboxes.mean(axis=1)

    @property
    def sizes(self) -> np.ndarray:
        """(n,) bounding-box diagonals."""
        return np.linalg.norm(self.bboxes[:, 1] - self.bboxes[:, 0], axis=1)

    def index(self, part_id: str) -> int:
        """Node index of ``part_id`` (BadInput naming the graph if unknown)."""
        try:
            return self._index[str(part_id)]
        except KeyError:
            raise BadInput(f"shape graph {self.name!r} has no part {part_id!r}") from None

    def neighbours(self) -> list[list[int]]:
        """Adjacency lists (sorted)."""
        adj: list[list[int]] = [[] for _ in range(self.n)]
        for a, b in self.edges.tolist():
            adj[a].append(b)
            adj[b].append(a)
        return [sorted(x) for x in adj]

    def degree(self) -> np.ndarray:
        return np.bincount(self.edges.reshape(-1), minlength=self.n)

    def type_set(self) -> list[str]:
        return sorted(set(self.types))

    def to_networkx(self):
        """``networkx.Graph`` with node attributes ``type``, ``id`` (nodes are indices)."""
        import networkx as nx

        G = nx.Graph()
        for i, (k, t) in enumerate(zip(self.ids, self.types)):
            G.add_node(i, type=t, id=k)
        G.add_edges_from(self.edges.tolist())
        return G

    def n_components(self) -> int:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        if self.n == 0:
            return 0
        e = self.edges
        A = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(self.n, self.n))
        return int(connected_components(A, directed=False)[0])

    def subgraph(self, nodes: Iterable[int], *, name: str | None = None) -> "ShapeGraph":
        """Induced subgraph on ``nodes`` (kept in the given order)."""
        idx = np.asarray(list(nodes), dtype=np.int64)
        remap = np.full(self.n, -1, dtype=np.int64)
        remap[idx] = np.arange(len(idx))
        e = remap[self.edges]
        keep = (e >= 0).all(axis=1)
        return ShapeGraph(
            [self.ids[i] for i in idx],
            [self.types[i] for i in idx],
            self.bboxes[idx],
            e[keep],
            self.rigid[idx],
            self.colors[idx],
            [self.names[i] for i in idx],
            name or self.name,
            self.source,
            self.units,
            None,
            self.poses[idx],
            [k for k, ok in zip(self.kinds, keep.tolist()) if ok],
            self.codes[idx],
            [self.groups[i] for i in idx],
            self.substructures,
        )

    def edge_kind(self, a: int, b: int) -> str:
        """Connector kind of the edge a-b (KeyError if there is none)."""
        if not hasattr(self, "_kind_of") or self._kind_of is None or len(self._kind_of) != len(self.edges):
            self._kind_of = {(int(x), int(y)): k for (x, y), k in zip(self.edges.tolist(), self.kinds)}
        return self._kind_of[(min(a, b), max(a, b))]

    def substructure(self, sid: str) -> dict[str, Any]:
        """The substructure ``sid`` (BadInput if unknown)."""
        for s in self.substructures:
            if s["id"] == sid:
                return s
        raise BadInput(f"shape graph {self.name!r} has no substructure {sid!r}")

    def substructure_parts(self) -> dict[str, np.ndarray]:
        """Substructure id -> node indices of all its parts (its own and its descendants')."""
        parent = {s["id"]: s.get("parent") for s in self.substructures}
        members: dict[str, list[int]] = {s["id"]: [] for s in self.substructures}
        for i, gid in enumerate(self.groups):
            seen = set()
            while gid and gid in members and gid not in seen:
                seen.add(gid)
                members[gid].append(i)
                gid = parent.get(gid) or ""
        return {k: np.asarray(sorted(v), dtype=np.int64) for k, v in members.items()}

    def __repr__(self) -> str:
        return f"ShapeGraph({self.name!r}, {self.n} parts, {len(self.edges)} connections, {len(set(self.types))} types)"


def _clean_edges(e: np.ndarray, n: int, name: str, kinds: list[str]) -> tuple[np.ndarray, list[str]]:
    """Edges sorted (i < j, rows in order), without loops and duplicates (the first kind is kept)."""
    if e.size == 0:
        return np.zeros((0, 2), dtype=np.int64), []
    if e.min() < 0 or e.max() >= n:
        raise BadInput(f"shape graph {name!r}: an edge references a node outside 0..{n - 1}")
    e = np.sort(e, axis=1)
    keep = e[:, 0] != e[:, 1]
    e = e[keep]
    kinds = [k for k, ok in zip(kinds, keep.tolist()) if ok]
    if not len(e):
        return np.zeros((0, 2), dtype=np.int64), []
    u, first = np.unique(e, axis=0, return_index=True)
    return u, [kinds[i] for i in first.tolist()]


# --- JSON -----------------------------------------------------------------------------------------
def graph_to_dict(g: ShapeGraph) -> dict[str, Any]:
    """The ``smartshapes.parts.graph`` v1 document of a shape graph."""
    return {
        "format": GRAPH_FORMAT,
        "version": 1,
        "name": g.name,
        "source": g.source,
        "units": g.units,
        "mesh": g.mesh,
        "nodes": [
            {
                "id": g.ids[i],
                "type": g.types[i],
                "bbox": np.round(g.bboxes[i], 9).tolist(),
                "rigid": bool(g.rigid[i]),
                "color": [int(c) for c in g.colors[i]],
                "name": g.names[i],
                "pose": np.round(g.poses[i], 9).tolist(),
                **({"code": int(g.codes[i])} if g.codes[i] >= 0 else {}),
                **({"group": g.groups[i]} if g.groups[i] else {}),
            }
            for i in range(g.n)
        ],
        "edges": [[g.ids[a], g.ids[b]] if k == "contact" else [g.ids[a], g.ids[b], k] for (a, b), k in zip(g.edges.tolist(), g.kinds)],
        **(
            {
                "substructures": [
                    {
                        "id": s["id"],
                        "name": s.get("name", s["id"]),
                        "class": s.get("class", s.get("name", s["id"])),
                        "parent": s.get("parent"),
                        "pose": np.round(np.asarray(s.get("pose", np.eye(4)), dtype=np.float64), 12).tolist(),
                    }
                    for s in g.substructures
                ]
            }
            if g.substructures
            else {}
        ),
    }


def graph_from_dict(d: Any, *, where: str = "graph") -> ShapeGraph:
    """Parse a ``smartshapes.parts.graph`` document; errors name ``where`` and the field."""

    def fail(problem: str, fix: str | None = None) -> BadFile:
        return BadFile(where, problem, fix)

    if not isinstance(d, dict) or d.get("format") != GRAPH_FORMAT:
        raise fail(f'is not a shape graph (expected "format": "{GRAPH_FORMAT}")', "write it with 'smartshapes parts graph'")
    if d.get("version") != 1:
        raise fail(f"shape graph version {d.get('version')!r} is not supported (this reader knows version 1)")
    nodes = d.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        raise fail('"nodes" must be a non-empty list')
    ids, types, boxes, rigid, colors, names, poses, codes, groups = [], [], [], [], [], [], [], [], []
    for k, nd in enumerate(nodes):
        if not isinstance(nd, dict) or "id" not in nd or "type" not in nd:
            raise fail(f'nodes[{k}] needs an "id" and a "type"')
        ids.append(str(nd["id"]))
        types.append(str(nd["type"]))
        try:
            bb = np.asarray(nd.get("bbox", [[0, 0, 0], [0, 0, 0]]), dtype=np.float64)
        except (TypeError, ValueError):
            raise fail(f'nodes[{k}] ({nd["id"]}): "bbox" must be [[x0, y0, z0], [x1, y1, z1]]') from None
        if bb.shape != (2, 3) or not np.all(np.isfinite(bb)) or np.any(bb[0] > bb[1]):
            raise fail(f'nodes[{k}] ({nd["id"]}): "bbox" must be [[x0, y0, z0], [x1, y1, z1]] with min <= max')
        boxes.append(bb)
        rigid.append(bool(nd.get("rigid", False)))
        c = nd.get("color", [170, 170, 170])
        if not (isinstance(c, list) and len(c) == 3 and all(isinstance(x, (int, float)) and 0 <= x <= 255 for x in c)):
            raise fail(f'nodes[{k}] ({nd["id"]}): "color" must be [r, g, b] in 0..255')
        colors.append(c)
        names.append(str(nd.get("name", nd["id"])))
        pose = nd.get("pose")
        if pose is None:
            P = np.eye(4)
            P[:3, 3] = bb.mean(axis=0)
        else:
            try:
                P = np.asarray(pose, dtype=np.float64)
            except (TypeError, ValueError):
                raise fail(f'nodes[{k}] ({nd["id"]}): "pose" must be a 4 x 4 matrix') from None
            if P.shape != (4, 4) or not np.all(np.isfinite(P)):
                raise fail(f'nodes[{k}] ({nd["id"]}): "pose" must be a finite 4 x 4 matrix')
        poses.append(P)
        code = nd.get("code", -1)
        if not (isinstance(code, int) and not isinstance(code, bool) and code >= -1):
            raise fail(f'nodes[{k}] ({nd["id"]}): "code" must be an LDraw colour code (an integer >= 0)')
        codes.append(code)
        grp = nd.get("group", "")
        if not isinstance(grp, str):
            raise fail(f'nodes[{k}] ({nd["id"]}): "group" must be a substructure id (a string)')
        groups.append(grp)
    if len(set(ids)) != len(ids):
        dup = next(i for i, c in Counter(ids).items() if c > 1)
        raise fail(f"part id {dup!r} is used by two nodes", "give every node its own id")
    index = {k: i for i, k in enumerate(ids)}
    edges = d.get("edges", [])
    if not isinstance(edges, list):
        raise fail('"edges" must be a list of [id, id] pairs')
    E = []
    K = []
    for k, e in enumerate(edges):
        if not (isinstance(e, list) and len(e) in (2, 3)) or (len(e) == 3 and not isinstance(e[2], str)):
            raise fail(f"edges[{k}] must be a pair [id, id] or [id, id, kind], got {str(e)[:60]}")
        K.append(e[2] if len(e) == 3 else "contact")
        e = e[:2]
        a, b = (index.get(str(x)) for x in e)
        if a is None or b is None:
            missing = e[0] if a is None else e[1]
            raise fail(f"edges[{k}] connects {missing!r}, which is not a node (a dangling connection)", "remove the edge or add the node")
        if a == b:
            raise fail(f"edges[{k}] connects {e[0]!r} to itself")
        E.append((a, b))
    mesh = d.get("mesh")
    subs = d.get("substructures", [])
    if not isinstance(subs, list):
        raise fail('"substructures" must be a list of {id, name, class, parent, pose}')
    S = []
    known = set()
    for k, sd in enumerate(subs):
        if not (isinstance(sd, dict) and isinstance(sd.get("id"), str)):
            raise fail(f'substructures[{k}] needs an "id" (a string)')
        par = sd.get("parent")
        if par is not None and not isinstance(par, str):
            raise fail(f'substructures[{k}] ({sd["id"]}): "parent" must be a substructure id or null')
        try:
            P = np.asarray(sd.get("pose", np.eye(4)), dtype=np.float64)
        except (TypeError, ValueError):
            raise fail(f'substructures[{k}] ({sd["id"]}): "pose" must be a 4 x 4 matrix') from None
        if P.shape != (4, 4) or not np.all(np.isfinite(P)):
            raise fail(f'substructures[{k}] ({sd["id"]}): "pose" must be a finite 4 x 4 matrix')
        S.append(
            {"id": sd["id"], "name": str(sd.get("name", sd["id"])), "class": str(sd.get("class", sd.get("name", sd["id"]))), "parent": par, "pose": P}
        )
        known.add(sd["id"])
    for k, sd in enumerate(S):
        if sd["parent"] is not None and sd["parent"] not in known:
            raise fail(f"substructures[{k}] ({sd['id']}): parent {sd['parent']!r} is not a substructure")
    bad = [g for g in groups if g and g not in known]
    if bad:
        raise fail(f'a node\'s "group" {bad[0]!r} is not a substructure', 'list it under "substructures" or drop the group')
    return ShapeGraph(
        ids,
        types,
        np.stack(boxes),
        np.asarray(E, dtype=np.int64).reshape(-1, 2),
        np.array(rigid),
        np.asarray(colors),
        names,
        str(d.get("name", "assembly")),
        str(d.get("source", "")),
        str(d.get("units", "")),
        None if mesh in (None, "") else str(mesh),
        np.stack(poses),
        K,
        np.asarray(codes, dtype=np.int64),
        groups,
        S,
    )


def read_json(path: str | os.PathLike[str], what: str) -> Any:
    """A JSON file's content, with a clear error for JSON nested too deeply to read.

    (Python's parser recurses per nesting level; a file of 100 000 ``[`` would otherwise end in a
    RecursionError traceback.)
    """
    from smartshapes.core.io import check_input_file, load_json

    p = check_input_file(path, formats=(".json",), what=what)
    try:
        return load_json(p)
    except (RecursionError, MemoryError):
        raise BadInput(f"{p}: the JSON is nested too deeply to be a {what}") from None


def parse_graph(d: Any, path: str | os.PathLike[str]) -> ShapeGraph:
    """:func:`graph_from_dict` with deep or malformed nesting reported as BadInput naming ``path``."""
    from smartshapes.core.validate import guarded

    try:  # guarded: the messages never repeat a string of the file (issue 17)
        return guarded(path, "shape graph", lambda: graph_from_dict(d, where=str(path)), doc=d)
    except (RecursionError, MemoryError):
        raise BadInput(f"{path}: the shape graph is nested too deeply (a bbox, pose or edge is not a flat list of numbers)") from None


def save_graph(g: ShapeGraph, path: str | os.PathLike[str]) -> Path:
    """Write the graph JSON atomically."""
    from smartshapes.core.io import write_json_atomic

    return write_json_atomic(path, graph_to_dict(g), indent=1 if g.n <= 500 else None)  # large graphs compact: 3x faster to write


def load_graph(path: str | os.PathLike[str]) -> ShapeGraph:
    """Read a ``smartshapes.parts.graph`` JSON file."""
    return parse_graph(read_json(path, "shape graph"), path)


# --- the rule table ------------------------------------------------------------------------------
def _pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


def dock_key(neighbour_type: str, kind: str) -> str:
    """A docking site of a signature: the neighbour's type, with the connector kind unless ``contact``."""
    return neighbour_type if kind == "contact" else f"{neighbour_type}@{kind}"


def _signatures(g: ShapeGraph) -> list[tuple[tuple[str, int], ...]]:
    counts: list[Counter] = [Counter() for _ in range(g.n)]
    for (a, b), k in zip(g.edges.tolist(), g.kinds):
        counts[a][dock_key(g.types[b], k)] += 1
        counts[b][dock_key(g.types[a], k)] += 1
    return [tuple(sorted(c.items())) for c in counts]


@dataclass
class RuleTable:
    """The rule table R of thesis Fig. 3.10, plus the docking signatures seen per type.

    Attributes
    ----------
    pairs : set of (str, str)
        Unordered type pairs allowed to connect, ``R(t_i, t_j) = true`` (stored sorted).
    signatures : dict str -> set of tuples
        Per type, the neighbour-type multisets (as sorted ``(type, count)`` tuples) seen.
    sources : list of str
        Names of the graphs R was learned from.
    kinded : set of (str, str, str)
        ``(type, type, connector kind)`` of every connection seen (types sorted).
    mode : "exact" or "sites"
        How :func:`check` reads the signatures. ``"exact"`` (graphs with ``contact``
        connections only, e.g. plain meshes): a part's whole docking signature must have been
        seen. ``"sites"`` (learned from a graph with connector kinds, e.g. LDraw): each of a
        part's connections must have been seen with its type pair *and connector kind*, and a
        docking site may stay free (a LEGO part has free studs everywhere; whether a substituted
        part really clips on is measured on its geometry, :mod:`.plausibility`).
    """

    pairs: set[tuple[str, str]] = field(default_factory=set)
    signatures: dict[str, set[tuple[tuple[str, int], ...]]] = field(default_factory=dict)
    sources: list[str] = field(default_factory=list)
    kinded: set[tuple[str, str, str]] = field(default_factory=set)
    mode: str = "exact"

    @property
    def types(self) -> list[str]:
        return sorted(set(self.signatures) | {t for p in self.pairs for t in p})

    def allows(self, a: str, b: str) -> bool:
        """``R(a, b)``."""
        return _pair(a, b) in self.pairs

    def matrix(self) -> tuple[list[str], np.ndarray]:
        """``(types, M)`` with ``M[i, j] = R(types[i], types[j])`` (the matrix of Fig. 3.10)."""
        t = self.types
        M = np.zeros((len(t), len(t)), dtype=bool)
        pos = {x: i for i, x in enumerate(t)}
        for a, b in self.pairs:
            M[pos[a], pos[b]] = M[pos[b], pos[a]] = True
        return t, M

    def learn(self, g: ShapeGraph) -> "RuleTable":
        """Add the type pairs and signatures of ``g`` (in place; returns self)."""
        for (a, b), k in zip(g.edges.tolist(), g.kinds):
            self.pairs.add(_pair(g.types[a], g.types[b]))
            self.kinded.add(_pair(g.types[a], g.types[b]) + (k,))
            if k != "contact":
                self.mode = "sites"
        for t, s in zip(g.types, _signatures(g)):
            self.signatures.setdefault(t, set()).add(s)
        self.sources.append(g.name)
        return self

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": RULES_FORMAT,
            "version": 1,
            "sources": list(self.sources),
            "types": self.types,
            "pairs": [list(p) for p in sorted(self.pairs)],
            "signatures": {t: [dict(s) for s in sorted(self.signatures[t])] for t in sorted(self.signatures)},
            "mode": self.mode,
            "kinded_pairs": [list(p) for p in sorted(self.kinded)],
        }

    @classmethod
    def from_dict(cls, d: Any, *, where: str = "rules") -> "RuleTable":
        if not isinstance(d, dict) or d.get("format") != RULES_FORMAT:
            raise BadFile(where, f'is not a rule table (expected "format": "{RULES_FORMAT}")', "write it with 'smartshapes parts rules'")
        if d.get("version") != 1:
            raise BadFile(where, f"rule table version {d.get('version')!r} is not supported (this reader knows version 1)")
        r = cls(sources=[str(s) for s in d.get("sources", [])])
        pairs = d.get("pairs", [])
        if not isinstance(pairs, list):
            raise BadFile(where, '"pairs" must be a list of [type, type]')
        for k, p in enumerate(pairs):
            if not (isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) for x in p)):
                raise BadFile(where, f"pairs[{k}] must be [type, type], got {p!r}")
            r.pairs.add(_pair(p[0], p[1]))
        sigs = d.get("signatures", {})
        if not isinstance(sigs, dict):
            raise BadFile(where, '"signatures" must map a type to a list of {neighbour type: count}')
        for t, lst in sigs.items():
            if not isinstance(lst, list) or not all(isinstance(s, dict) and all(isinstance(v, int) and v > 0 for v in s.values()) for s in lst):
                raise BadFile(where, f"signatures[{t!r}] must be a list of {{type: positive count}}")
            r.signatures[str(t)] = {tuple(sorted((str(k), int(v)) for k, v in s.items())) for s in lst}
        mode = d.get("mode", "exact")
        if mode not in ("exact", "sites"):
            raise BadFile(where, f'"mode" must be "exact" or "sites", got {str(mode)[:40]!r}')
        r.mode = mode
        kp = d.get("kinded_pairs", [])
        if not isinstance(kp, list) or not all(isinstance(p, list) and len(p) == 3 and all(isinstance(x, str) for x in p) for p in kp):
            raise BadFile(where, '"kinded_pairs" must be a list of [type, type, kind]')
        r.kinded = {_pair(p[0], p[1]) + (p[2],) for p in kp}
        if not r.kinded:  # an older table: every pair with the contact kind
            r.kinded = {p + ("contact",) for p in r.pairs}
        return r


def learn_rules(graphs: Iterable[ShapeGraph]) -> RuleTable:
    """The rule table learned from one or more shape graphs (union of what they show)."""
    r = RuleTable()
    for g in graphs:
        r.learn(g)
    if not r.sources:
        raise BadInput("learning rules needs at least one shape graph")
    return r


def save_rules(r: RuleTable, path: str | os.PathLike[str]) -> Path:
    from smartshapes.core.io import write_json_atomic

    return write_json_atomic(path, r.to_dict(), indent=1)


def load_rules(path: str | os.PathLike[str]) -> RuleTable:
    from smartshapes.core.validate import guarded

    d = read_json(path, "rule table")
    try:  # guarded: the messages never repeat a string of the file (issue 17)
        return guarded(path, "rule table", lambda: RuleTable.from_dict(d, where=str(path)), doc=d)
    except (RecursionError, MemoryError):
        raise BadInput(f"{path}: the rule table is nested too deeply") from None


def check(g: ShapeGraph, rules: RuleTable) -> list[dict[str, Any]]:
    """Violations of the rule table by a shape graph (an empty list: coherent).

    Kinds
    -----
    ``"unknown-type"``
        a part whose type R has never seen;
    ``"rule"``
        a connection whose type pair R does not allow (``R(t_i, t_j) = false``);
    ``"dangling"``
        (``mode == "exact"``) a part whose neighbour types (its docking signature) were never
        seen for its type: a docking site left open, or an extra one;
    ``"site"``
        (``mode == "sites"``) a connection whose type pair was seen, but never with its
        connector kind (a plate clipped on a brick by a pin where the inputs only stud them).

    Each violation is a JSON-able dict with ``kind``, the part ids and a ``message``.
    """
    out: list[dict[str, Any]] = []
    known = set(rules.types)
    for i, t in enumerate(g.types):
        if t not in known:
            out.append({"kind": "unknown-type", "part": g.ids[i], "type": t, "message": f"part {g.ids[i]} has type {t!r}, which the rules never saw"})
    for (a, b), k in zip(g.edges.tolist(), g.kinds):
        ta, tb = g.types[a], g.types[b]
        if not rules.allows(ta, tb):
            out.append(
                {
                    "kind": "rule",
                    "parts": [g.ids[a], g.ids[b]],
                    "types": [ta, tb],
                    "message": f"connection {g.ids[a]}-{g.ids[b]}: R({ta}, {tb}) is false",
                }
            )
        elif rules.mode == "sites" and _pair(ta, tb) + (k,) not in rules.kinded:
            out.append(
                {
                    "kind": "site",
                    "parts": [g.ids[a], g.ids[b]],
                    "types": [ta, tb],
                    "connector": k,
                    "message": f"connection {g.ids[a]}-{g.ids[b]}: {ta} and {tb} are never joined by {k} in the inputs",
                }
            )
    if rules.mode == "sites":
        return out
    for i, s in enumerate(_signatures(g)):
        t = g.types[i]
        if t in rules.signatures and s not in rules.signatures[t]:
            seen = rules.signatures[t]
            # the closest seen signature tells which docking site is open or extra
            have = Counter(dict(s))
            best = min(seen, key=lambda x: sum(((Counter(dict(x)) - have) + (have - Counter(dict(x)))).values()))
            missing = Counter(dict(best)) - have
            extra = have - Counter(dict(best))
            detail = "; ".join(
                ([f"open docking site(s): {', '.join(f'{k} x{v}' for k, v in sorted(missing.items()))}"] if missing else [])
                + ([f"unexpected connection(s): {', '.join(f'{k} x{v}' for k, v in sorted(extra.items()))}"] if extra else [])
            )
            out.append({"kind": "dangling", "part": g.ids[i], "type": t, "neighbours": dict(s), "message": f"part {g.ids[i]} ({t}): {detail}"})
    return out
