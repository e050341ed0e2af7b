"""Segmented assemblies: a shape graph plus one mesh per part; loading and saving them.

An :class:`Assembly` is the 2-level complex object of thesis 3.2.1: a root with no geometry and
its parts (the bottom level, which carries the visual representation). It holds a
:class:`~smartshapes.parts.shape_graph.ShapeGraph` (types, boxes, connections) and, per node,
the part's triangles in world coordinates.

Inputs :func:`load_assembly` reads
----------------------------------
``.ldr`` / ``.mpd``
    LDraw models (:mod:`.ldraw`): one part per part instance, type = first word of the part's
    description, colours from ``LDConfig.ldr``, every part tagged rigid (plastic bricks do not
    bend; pass ``rigid=`` to change it). Units LDU, z up.
``.glb`` / ``.gltf`` / ``.obj``
    One part per glTF node or OBJ object/group (:func:`smartshapes.core.io.load_mesh_parts`).
    A file with one part whose mesh has several connected components is split into them.
``.ply`` / ``.stl`` / ``.off``
    One mesh whose connected components (:func:`smartshapes.core.mesh.vertex_components`,
    ordered by their first vertex in the file) are the parts.
``.graph.json``
    Our own shape graph; its ``"mesh"`` field names the GLB holding one node per part id. A
    graph without a mesh gives box-shaped parts (enough for matching, not for a nice picture).

Labels and connections (JSON sidecar)
-------------------------------------
``--labels L.json`` (or ``<stem>.labels.json`` beside the model, found automatically)::

    {"labels": {"<part name>": "<type>", ...}   # or a list, one type per part in file order
     "connections": [["<part name>", "<part name>"], ...],   # optional: else detected by contact
     "rigid": ["<part name or type>", ...],     # optional: parts the skinning keeps rigid
     "contact_tol": 0.02}                        # optional: relative contact tolerance

Without labels, a named part's type is its name with a trailing number removed (``Wall_3`` ->
``Wall``, ``tower.02`` -> ``tower``); unnamed components need the sidecar. Without listed
connections they are detected by contact (:mod:`.contact`: surfaces within 2 % of the smaller
part's bounding-box diagonal).

Outputs
-------
:func:`save_assembly` writes ``NAME.glb`` (one node per part id, vertex colours) and
``NAME.graph.json`` (the same schema as ``smartshapes parts graph``, its ``"mesh"`` pointing at
the GLB), both atomically; :func:`load_assembly` reopens the pair.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from smartshapes.errors import BadFile, BadInput, MissingFile, UnsupportedFormat
from smartshapes.parts.contact import DEFAULT_CONTACT_TOL, detect_contacts
from smartshapes.parts.shape_graph import GRAPH_FORMAT, ShapeGraph, graph_from_dict, graph_to_dict, parse_graph, read_json

__all__ = ["Assembly", "load_assembly", "save_assembly", "assembly_from_parts", "ASSEMBLY_FORMATS", "box_mesh", "type_from_name"]

ASSEMBLY_FORMATS = (".ldr", ".mpd", ".glb", ".gltf", ".obj", ".ply", ".stl", ".off", ".json")

_PALETTE = np.array(
    [
        [230, 159, 0],
        [86, 180, 233],
        [0, 158, 115],
        [240, 228, 66],
        [0, 114, 178],
        [213, 94, 0],
        [204, 121, 167],
        [150, 150, 150],
        [120, 80, 40],
        [160, 60, 200],
        [40, 170, 170],
        [200, 40, 60],
    ],
    dtype=np.uint8,
)


def box_mesh(lo: Any, hi: Any) -> tuple[np.ndarray, np.ndarray]:
    """The 8 vertices and 12 outward triangles of the axis-aligned box ``[lo, hi]``."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    c = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64)
    V = lo + c * (hi - lo)
    F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return V, F


def type_from_name(name: str) -> str:
    """A part's type from its name: the name without a trailing number (``Wall_3``, ``Wall3`` -> ``Wall``).

    The number goes when a separator (space . _ # : -) precedes it, or when the rest is letters
    only; ``2x4`` stays ``2x4``.
    """
    name = str(name).strip()
    m = re.match(r"^(.*?)[\s._#:-]+\d+$", name)
    if m and m.group(1):
        return m.group(1)
    m = re.match(r"^([A-Za-z]+)\d+$", name)
    return m.group(1) if m else name


@dataclass
class Assembly:
    """A segmented assembly: its shape graph and each part's triangles (world coordinates).

    Attributes
    ----------
    graph : ShapeGraph
    vertices : list of (n_k, 3) float arrays, one per node of ``graph``
    faces : list of (m_k, 3) int arrays
    meta : dict
        Free information (source, counts) carried into the graph JSON's name/source.
    """

    graph: ShapeGraph
    vertices: list[np.ndarray]
    faces: list[np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    connectors: list[Any] | None = None
    local: list[tuple[str, np.ndarray, np.ndarray]] | None = None

    def __post_init__(self) -> None:
        if len(self.vertices) != self.graph.n or len(self.faces) != self.graph.n:
            raise BadInput(
                f"assembly {self.graph.name!r}: {self.graph.n} parts but {len(self.vertices)} vertex arrays and {len(self.faces)} face arrays"
            )
        self.vertices = [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v in self.vertices]
        self.faces = [np.asarray(f, dtype=np.int64).reshape(-1, 3) for f in self.faces]
        if self.connectors is not None and len(self.connectors) != self.graph.n:
            raise BadInput(f"assembly {self.graph.name!r}: {self.graph.n} parts but {len(self.connectors)} connector sets")

    # ``local``: for parts moved rigidly (LDraw), ``(key, vertices, faces)`` of each part in its
    # own frame (vertices = pose^-1 applied to the world vertices), shared by every instance of a file

    @property
    def has_connectors(self) -> bool:
        """True when the parts carry connection geometry (LDraw studs, holes...): see :mod:`.connectors`."""
        return self.connectors is not None

    @property
    def name(self) -> str:
        return self.graph.name

    @property
    def n(self) -> int:
        return self.graph.n

    def part_bboxes(self) -> np.ndarray:
        """(n, 2, 3) boxes of the current vertices."""
        return np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in self.vertices])

    def refresh_bboxes(self) -> None:
        """Recompute the graph's boxes from the vertices (after moving parts)."""
        self.graph.bboxes = self.part_bboxes()

    def merged(self, *, colors: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """All parts in one mesh: ``(V, F, vertex colours (V, 3) uint8, part index per face)``."""
        offs = np.cumsum([0] + [len(v) for v in self.vertices])
        V = np.concatenate(self.vertices) if self.vertices else np.zeros((0, 3))
        F = np.concatenate([f + o for f, o in zip(self.faces, offs[:-1])]) if self.faces else np.zeros((0, 3), np.int64)
        C = np.concatenate([np.broadcast_to(self.graph.colors[k], (len(v), 3)) for k, v in enumerate(self.vertices)]) if colors else None
        owner = np.concatenate([np.full(len(f), k) for k, f in enumerate(self.faces)])
        return V, F, C, owner

    def copy(self) -> "Assembly":
        g = self.graph
        g2 = ShapeGraph(
            list(g.ids),
            list(g.types),
            g.bboxes.copy(),
            g.edges.copy(),
            g.rigid.copy(),
            g.colors.copy(),
            list(g.names),
            g.name,
            g.source,
            g.units,
            g.mesh,
            g.poses.copy(),
            list(g.kinds),
            g.codes.copy(),
            list(g.groups),
            [dict(s) for s in g.substructures],
        )
        out = Assembly(
            g2,
            [v.copy() for v in self.vertices],
            [f.copy() for f in self.faces],
            dict(self.meta),
            None if self.connectors is None else list(self.connectors),
        )
        out.local = None if self.local is None else list(self.local)
        return out

    def __repr__(self) -> str:
        return f"Assembly({self.name!r}, {self.n} parts, {len(self.graph.edges)} connections)"


def _colors_for(types: list[str]) -> np.ndarray:
    order = {t: k for k, t in enumerate(sorted(set(types)))}
    return _PALETTE[[order[t] % len(_PALETTE) for t in types]]


def assembly_from_parts(
    parts: Iterable[tuple[str, str, np.ndarray, np.ndarray]],
    *,
    connections: Iterable[tuple[str, str]] | None = None,
    name: str = "assembly",
    source: str = "",
    units: str = "",
    rigid: Iterable[str] = (),
    colors: dict[str, Any] | None = None,
    contact_tol: float = DEFAULT_CONTACT_TOL,
    where: str | None = None,
) -> Assembly:
    """An assembly from ``(id, type, vertices, faces)`` tuples.

    ``connections`` by id (None: detected by contact); ``rigid`` lists ids or types to keep
    rigid; ``colors`` maps id -> RGB (default: one colour per type). ``where`` names the file
    in error messages.
    """
    parts = list(parts)
    where = where or name
    if len(parts) < 2:
        raise BadFile(
            where,
            f"has {len(parts)} part{'s' if len(parts) != 1 else ''}; an assembly needs at least two parts to connect and swap",
            "segment the model into parts (nodes, groups or connected components)",
        )
    ids = [str(p[0]) for p in parts]
    types = [str(p[1]) for p in parts]
    Vs, Fs = [], []
    for pid, _, V, F in parts:
        V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
        F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
        if len(F) == 0 or len(V) == 0:
            raise BadFile(where, f"part {pid!r} has no geometry (no triangles)", "remove the empty part or give it a mesh")
        if not np.all(np.isfinite(V)):
            raise BadFile(where, f"part {pid!r} has NaN or infinite vertices")
        Vs.append(V)
        Fs.append(F)
    bb = np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in Vs])
    index = {k: i for i, k in enumerate(ids)}
    if len(index) != len(ids):
        raise BadFile(where, "two parts have the same name; part names must be unique")
    if connections is None:
        E = detect_contacts(Vs, Fs, contact_tol=contact_tol)
    else:
        E = []
        for k, (a, b) in enumerate(connections):
            if str(a) not in index or str(b) not in index:
                missing = a if str(a) not in index else b
                raise BadFile(where, f"connection {k} ({a!r}, {b!r}) names part {missing!r}, which does not exist", "use the part names of the model")
            E.append((index[str(a)], index[str(b)]))
        E = np.asarray(E, dtype=np.int64).reshape(-1, 2)
    rig = set(map(str, rigid))
    rflags = np.array([(i in rig) or (t in rig) for i, t in zip(ids, types)], dtype=bool)
    cols = _colors_for(types)
    if colors:
        for k, c in colors.items():
            if k in index:
                cols[index[k]] = np.asarray(c, dtype=np.uint8)
    g = ShapeGraph(ids, types, bb, E, rflags, cols, list(ids), name, source, units, None)
    return Assembly(g, Vs, Fs, {"source": source})


# --- sidecar ------------------------------------------------------------------------------------
def _read_sidecar(path: Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    from smartshapes.core.io import check_input_file, load_json

    p = check_input_file(path, formats=(".json",), what="labels sidecar")
    d = load_json(p, format="smartshapes.parts.labels")  # bounded parse + schema (smartshapes.core.schemas.PARTS_LABELS)
    if not isinstance(d, dict):
        raise BadFile(p, 'a labels sidecar must be a JSON object with "labels" (and optionally "connections", "rigid")')
    for key in d:
        if key not in ("labels", "connections", "rigid", "contact_tol", "name"):
            raise BadFile(p, f"unknown key {key!r}", "use labels, connections, rigid, contact_tol, name")
    if "labels" in d and not isinstance(d["labels"], (dict, list)):
        raise BadFile(p, '"labels" must map part names to types, or list one type per part')
    if "connections" in d and not (isinstance(d["connections"], list) and all(isinstance(c, list) and len(c) == 2 for c in d["connections"])):
        raise BadFile(p, '"connections" must be a list of [part, part] pairs')
    if "rigid" in d and not (isinstance(d["rigid"], list) and all(isinstance(x, str) for x in d["rigid"])):
        raise BadFile(p, '"rigid" must be a list of part names or types')
    if "contact_tol" in d and not (isinstance(d["contact_tol"], (int, float)) and 0 <= d["contact_tol"] < 1):
        raise BadFile(p, '"contact_tol" must be a fraction in [0, 1)')
    d["_path"] = str(p)
    return d


def _labels_for(names: list[str], side: dict[str, Any], where: str, *, need: bool) -> list[str]:
    labels = side.get("labels")
    src = side.get("_path", where)
    if labels is None:
        if need:
            raise BadFile(
                where,
                f"its {len(names)} parts are unnamed connected components: their types need a labels sidecar",
                'pass --labels L.json with {"labels": [type per component]}',
            )
        return [type_from_name(n) for n in names]
    if isinstance(labels, list):
        if len(labels) != len(names):
            raise BadFile(src, f'"labels" lists {len(labels)} types but the model has {len(names)} parts', "give one type per part, in file order")
        return [str(t) for t in labels]
    missing = [n for n in names if n not in labels]
    if missing:
        raise BadFile(
            src,
            f'"labels" gives no type for part {missing[0]!r}' + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""),
            'add the part to "labels"',
        )
    return [str(labels[n]) for n in names]


def _safe_id(name: str, taken: set[str]) -> str:
    base = re.sub(r"[\s/\\]+", "_", str(name)) or "part"
    pid, k = base, 1
    while pid in taken:
        k += 1
        pid = f"{base}_{k}"
    taken.add(pid)
    return pid


# --- loading --------------------------------------------------------------------------------------
def load_assembly(
    path: str | os.PathLike[str],
    *,
    labels: str | os.PathLike[str] | None = None,
    library: str | os.PathLike[str] | None = None,
    rigid: Iterable[str] | str | None = None,
    contact_tol: float | None = None,
    skip_types: Iterable[str] = (),
    max_parts: int | None = None,
) -> Assembly:
    """Load a segmented assembly (see the module docstring for formats and the sidecar).

    Parameters
    ----------
    path : path
        Model file.
    labels : path, optional
        Labels/connections sidecar (default ``<stem>.labels.json`` beside the model, if present).
    library : path, optional
        LDraw library root (LDraw models only).
    rigid : "all", "none" or iterable of types/ids, optional
        Override which parts are rigid (default: LDraw all, others the sidecar's list).
    contact_tol : float, optional
        Relative contact tolerance (default the sidecar's, else 0.02).
    skip_types : iterable of str
        Part types to leave out (e.g. ``Minifig`` figures standing on a LEGO set; a word also
        leaves out the LDraw categories it starts, ``Minifig Headwear``...).
    max_parts : int, optional
        LDraw only: most part instances the model may expand to (default
        :data:`smartshapes.parts.ldraw.DEFAULT_MAX_PARTS`).
    """
    p = Path(path)
    if not p.exists():
        raise MissingFile(p, "does not exist")
    if p.is_dir():
        raise BadInput(f"{p} is a folder; pass a model file ({', '.join(ASSEMBLY_FORMATS)})")
    ext = p.suffix.lower()
    if ext not in ASSEMBLY_FORMATS:
        raise UnsupportedFormat(p, f"is not an assembly format we read ({ext or 'no extension'})", "use one of " + ", ".join(ASSEMBLY_FORMATS))
    if labels is None and ext != ".json":
        auto = p.with_name(p.stem + ".labels.json")
        labels = auto if auto.is_file() else None
    side = _read_sidecar(Path(labels) if labels is not None else None)
    tol = contact_tol if contact_tol is not None else float(side.get("contact_tol", DEFAULT_CONTACT_TOL))
    skip = set(skip_types)
    if ext == ".json":
        asm = _load_graph_assembly(p)
    elif ext in (".ldr", ".mpd"):
        asm = _load_ldraw_assembly(p, side, tol, skip, library=library, max_parts=max_parts, all_rigid=rigid is None)
    else:
        asm = _load_mesh_assembly(p, side, tol, skip)
    if rigid is not None:
        if isinstance(rigid, str) and rigid in ("all", "none"):
            asm.graph.rigid[:] = rigid == "all"
        else:
            r = set([rigid] if isinstance(rigid, str) else rigid)
            asm.graph.rigid[:] = [(i in r) or (t in r) or (nm in r) for i, t, nm in zip(asm.graph.ids, asm.graph.types, asm.graph.names)]
    elif side.get("rigid") and ext in (".ldr", ".mpd"):
        r = set(side["rigid"])
        asm.graph.rigid[:] = [(i in r) or (t in r) for i, t in zip(asm.graph.ids, asm.graph.types)]
    return asm


def _placed_connectors(insts) -> list:
    """Each instance's connectors in the world, transformed a part file at a time (vectorised)."""
    from smartshapes.parts.connectors import Connectors

    out: list = [None] * len(insts)
    groups: dict[int, list[int]] = {}
    for k, q in enumerate(insts):
        groups.setdefault(id(q.mesh), []).append(k)
    for ks in groups.values():
        c = insts[ks[0]].mesh.connectors
        if not len(c):
            for k in ks:
                out[k] = c
            continue
        M = np.stack([insts[k].matrix for k in ks])  # (g, 4, 4)
        pos = np.einsum("gij,cj->gci", M[:, :3, :3], c.pos) + M[:, None, :3, 3]
        ax = np.einsum("gij,cj->gci", M[:, :3, :3], c.axis)
        s = np.linalg.norm(ax, axis=2)
        s = np.where(s > 0, s, 1.0)
        ax = ax / s[..., None]
        for g, k in enumerate(ks):
            out[k] = Connectors(c.kinds, pos[g], ax[g], c.length * s[g], np.zeros(len(c), np.int64))
    return out


def _load_ldraw_assembly(p: Path, side: dict[str, Any], tol: float, skip: set[str], *, library, max_parts: int | None, all_rigid: bool) -> Assembly:
    """An LDraw model as an assembly: connections from connection geometry, sub-models as substructures."""
    from smartshapes.parts.connections import ldraw_connections
    from smartshapes.parts.ldraw import DEFAULT_MAX_PARTS, read_ldraw
    from smartshapes.parts.substructures import substructure_classes

    model = read_ldraw(p, library=library, max_parts=DEFAULT_MAX_PARTS if max_parts is None else max_parts)
    insts = [q for q in model.parts if q.type not in skip and q.type.split()[0] not in skip]  # "Minifig" also skips "Minifig Headwear"
    if len(insts) < 2:
        raise BadFile(
            p, f"has {len(insts)} part{'s' if len(insts) != 1 else ''} (after --skip); an assembly needs at least two parts to connect and swap"
        )
    ids = [f"p{k}" for k in range(len(insts))]
    cons = _placed_connectors(insts)
    Vs = [q.vertices for q in insts]
    Fs = [q.faces for q in insts]
    if "connections" in side:
        index = {k: i for i, k in enumerate(ids)}
        E = []
        for k, (a, b) in enumerate(side["connections"]):
            if str(a) not in index or str(b) not in index:
                raise BadFile(
                    side["_path"], f"connection {k} ({a!r}, {b!r}) names a part that does not exist", "use the part ids p0, p1, ... of the model"
                )
            E.append((index[str(a)], index[str(b)]))
        E = np.asarray(E, dtype=np.int64).reshape(-1, 2)
        kinds = ["contact"] * len(E)
        stats: dict[str, int] = {}
    else:
        E, kinds, stats = ldraw_connections(
            cons,
            Vs,
            Fs,
            [q.description for q in insts],
            contact_tol=tol,
            local=[(q.file.lower(), q.mesh.vertices, q.faces) for q in insts],
            poses=np.stack([q.matrix for q in insts]),
        )
    bb = np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in Vs])
    used = {q.group for q in insts}
    keep_groups = set()
    byid = {s.id: s for s in model.submodels}
    for gid in used:
        while gid is not None and gid not in keep_groups:
            keep_groups.add(gid)
            gid = byid[gid].parent
    subs = [{"id": s.id, "name": s.file, "class": s.file, "parent": s.parent, "pose": s.matrix} for s in model.submodels if s.id in keep_groups]
    g = ShapeGraph(
        ids,
        [q.type for q in insts],
        bb,
        E,
        np.full(len(insts), bool(all_rigid)),
        np.array([q.color for q in insts], dtype=np.uint8),
        [q.file for q in insts],
        p.stem,
        str(p),
        "LDU",
        None,
        np.stack([q.matrix for q in insts]),
        kinds,
        np.array([q.color_code for q in insts], dtype=np.int64),
        [q.group for q in insts],
        subs,
    )
    cls = substructure_classes([g])
    for s in g.substructures:
        s["class"] = cls[(0, s["id"])] if s.get("parent") else s["name"]
    asm = Assembly(
        g,
        Vs,
        Fs,
        {
            "source": str(p),
            "format": "ldraw",
            "library": str(model.library.root),
            "triangles": model.triangles,
            "quads": model.quads,
            "connections": stats,
            "contact_tol": tol,
            "descriptions": {q.file: q.description for q in insts},
        },
        cons,
    )
    # world = L (W v) and the pose is [L W_R | L W_t], so in the pose's frame a vertex is v: the file's own
    asm.local = [(q.file.lower(), q.mesh.vertices, q.faces) for q in insts]
    return asm


def _load_mesh_assembly(p: Path, side: dict[str, Any], tol: float, skip: set[str]) -> Assembly:
    from smartshapes.core.io import load_mesh_parts
    from smartshapes.core.mesh import vertex_components

    parts = load_mesh_parts(p)
    names = list(parts)
    unnamed = False
    if len(parts) == 1:
        m = next(iter(parts.values()))
        V, F = np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)
        count, lab = vertex_components(F, len(V))
        if count >= 2:
            # components ordered by their first vertex in the file
            first = np.full(count, len(V))
            np.minimum.at(first, lab, np.arange(len(V)))
            order = np.argsort(first, kind="stable")
            comps = []
            for k, c in enumerate(order):
                vid = np.flatnonzero(lab == c)
                remap = np.full(len(V), -1, dtype=np.int64)
                remap[vid] = np.arange(len(vid))
                fsel = lab[F[:, 0]] == c
                comps.append((f"c{k}", V[vid], remap[F[fsel]]))
            names = [c[0] for c in comps]
            unnamed = True
            geo = {c[0]: (c[1], c[2]) for c in comps}
        else:
            geo = {names[0]: (V, F)}
    else:
        geo = {k: (np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)) for k, m in parts.items()}
    types = _labels_for(names, side, str(p), need=unnamed)
    taken: set[str] = set()
    ids = [_safe_id(n, taken) for n in names]
    by_name = dict(zip(names, ids))
    keep = [k for k, t in enumerate(types) if t not in skip]
    conns = None
    if "connections" in side:
        conns = []
        for a, b in side["connections"]:
            if a not in by_name or b not in by_name:
                missing = a if a not in by_name else b
                raise BadFile(
                    side["_path"],
                    f"connection [{a!r}, {b!r}] names part {missing!r}, which is not in {p.name}",
                    f"use the part names of the model ({', '.join(names[:6])}{', ...' if len(names) > 6 else ''})",
                )
            conns.append((by_name[a], by_name[b]))
        kept = {ids[k] for k in keep}
        conns = [(a, b) for a, b in conns if a in kept and b in kept]
    asm = assembly_from_parts(
        [(ids[k], types[k], geo[names[k]][0], geo[names[k]][1]) for k in keep],
        connections=conns,
        name=p.stem,
        source=str(p),
        rigid=[by_name.get(x, x) for x in side.get("rigid", [])],
        contact_tol=tol,
        where=str(p),
    )
    asm.graph.names = [names[k] for k in keep]
    asm.meta["format"] = p.suffix.lower()[1:]
    return asm


def _load_graph_assembly(p: Path) -> Assembly:
    from smartshapes.core.io import load_mesh_parts

    d = read_json(p, "shape graph")
    if not isinstance(d, dict) or d.get("format") != GRAPH_FORMAT:
        raise BadFile(p, f'is not a shape graph (expected "format": "{GRAPH_FORMAT}")', "pass a model or a file written by 'smartshapes parts graph'")
    g = parse_graph(d, p)
    if g.n < 2:
        raise BadFile(p, f"has {g.n} part; an assembly needs at least two parts")
    Vs, Fs = [], []
    if g.mesh:
        mp = (p.parent / g.mesh) if not Path(g.mesh).is_absolute() else Path(g.mesh)
        if not mp.is_file():
            # the path is named by the file, not repeated from it (issue 17: messages never quote file contents)
            raise MissingFile(
                p, 'its "mesh" field names a mesh file that does not exist', 'keep NAME.glb beside NAME.graph.json, or set "mesh": null'
            )
        parts = load_mesh_parts(mp)
        for k, pid in enumerate(g.ids):
            m = parts.get(pid)
            if m is None:
                raise BadFile(mp, f"has no node for part #{k} of {p.name}", "write the pair with smartshapes parts swap/vary, or fix the node names")
            Vs.append(np.asarray(m.vertices, dtype=np.float64))
            Fs.append(np.asarray(m.faces, dtype=np.int64))
    else:
        for bb in g.bboxes:
            V, F = box_mesh(bb[0], bb[1])
            Vs.append(V)
            Fs.append(F)
    asm = Assembly(g, Vs, Fs, {"format": "graph", "geometry": "mesh" if g.mesh else "bbox"})
    if g.mesh:
        asm.refresh_bboxes()
    return asm


# --- saving -------------------------------------------------------------------------------------
def assembly_glb_bytes(asm: Assembly) -> bytes:
    """GLB with one node per part (named by its id), vertex colours from the graph.

    Written directly (glTF 2.0: one mesh per node, float32 positions, uint32 indices, uint8
    normalised RGBA colours in one binary buffer): a 2,000-part LEGO set is written in a fraction
    of a second, where building a trimesh scene part by part took seconds.
    """
    import json
    import struct

    nodes, meshes, accessors, views = [], [], [], []
    chunks: list[bytes] = []
    offset = 0

    def view(data: bytes, target: int) -> int:
        nonlocal offset
        pad = (-offset) % 4
        if pad:
            chunks.append(b"\0" * pad)
            offset += pad
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data), "target": target})
        chunks.append(data)
        offset += len(data)
        return len(views) - 1

    for k, pid in enumerate(asm.graph.ids):
        V = np.ascontiguousarray(asm.vertices[k], dtype=np.float32)
        F = np.ascontiguousarray(asm.faces[k], dtype=np.uint32)
        C = np.ascontiguousarray(np.broadcast_to(np.append(asm.graph.colors[k], 255).astype(np.uint8), (len(V), 4)))
        pv = view(V.tobytes(), 34962)
        accessors.append(
            {
                "bufferView": pv,
                "componentType": 5126,
                "count": len(V),
                "type": "VEC3",
                "min": V.min(axis=0).tolist() if len(V) else [0, 0, 0],
                "max": V.max(axis=0).tolist() if len(V) else [0, 0, 0],
            }
        )
        ap = len(accessors) - 1
        cv = view(C.tobytes(), 34962)
        accessors.append({"bufferView": cv, "componentType": 5121, "normalized": True, "count": len(V), "type": "VEC4"})
        ac = len(accessors) - 1
        iv = view(F.ravel().tobytes(), 34963)
        accessors.append({"bufferView": iv, "componentType": 5125, "count": int(F.size), "type": "SCALAR"})
        ai = len(accessors) - 1
        meshes.append({"name": pid, "primitives": [{"attributes": {"POSITION": ap, "COLOR_0": ac}, "indices": ai, "mode": 4}]})
        nodes.append({"name": pid, "mesh": k})
    binary = b"".join(chunks)
    binary += b"\0" * ((-len(binary)) % 4)
    doc = {
        "asset": {"version": "2.0", "generator": "smartshapes.parts"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(binary)}],
    }
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * ((-len(js)) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return b"".join(
        [struct.pack("<4sII", b"glTF", 2, total), struct.pack("<I4s", len(js), b"JSON"), js, struct.pack("<I4s", len(binary), b"BIN\0"), binary]
    )


def save_assembly(asm: Assembly, path: str | os.PathLike[str], *, extra: dict[str, Any] | None = None) -> tuple[Path, Path]:
    """Write ``NAME.glb`` and ``NAME.graph.json`` (``path`` is ``NAME``, ``NAME.glb`` or ``NAME.graph.json``).

    Returns the two paths. Both are written atomically; the JSON's ``"mesh"`` is the GLB's file
    name. ``extra`` entries are added to the JSON (``vary`` and ``swap`` put ``"swap"`` there:
    the inserted and removed part ids, which ``parts render`` outlines).
    """
    from smartshapes.core.io import write_bytes_atomic, write_json_atomic

    p = Path(path)
    name = p.name
    for suffix in (".graph.json", ".glb", ".json"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
            break
    if not name:
        raise BadInput(f"{path}: give the result a file name")
    glb = p.with_name(name + ".glb")
    js = p.with_name(name + ".graph.json")
    for pid in asm.graph.ids:
        if not re.fullmatch(r"[^\s/\\]+", pid):
            raise BadInput(f"part id {pid!r} cannot name a GLB node: use ids without spaces or slashes")
    asm.refresh_bboxes()
    write_bytes_atomic(glb, assembly_glb_bytes(asm))
    d = graph_to_dict(asm.graph)
    d["mesh"] = glb.name
    d["name"] = name
    for k, v in (extra or {}).items():
        if k not in d:
            d[k] = v
    write_json_atomic(js, d, indent=1)
    return glb, js
