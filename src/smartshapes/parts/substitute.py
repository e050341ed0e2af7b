"""Grammar-consistent subgraph substitution in the three modes of thesis 3.2.4.

Given a matching cut (:class:`~smartshapes.parts.matching.MatchingCut`) between a host G1 and a
donor G2, :func:`replace_substructure` builds ``G1' = (G1 - S1) + S2``: the parts of S1 are removed,
a copy of S2's parts is inserted, and each cut connection ``(outside1_i, inside1_i)`` of the host is
re-made as ``(outside1_i, copy(inside2_i))``. Because ``t(inside2_i) = t(inside1_i)``, every
connection keeps its type pair and every part keeps its neighbour types, so G1' abides by the rule
table R of the inputs with no dangling connection (:func:`~smartshapes.parts.shape_graph.check`).

Geometry (3.2.3): the donor's boundary frames are mapped onto the host's
(:func:`~smartshapes.parts.skinning.skin_parts`), so the inserted substructure blends into the
hole S1 left.

Modes
-----
``cross`` (3.2.4.1)
    :func:`swap`: S1 of A and S2 of B are exchanged, giving A' and B'.
``in`` (in-object, 3.2.4.2)
    :func:`in_object_swap`: A is its own donor; S1 is replaced by a copy of S2 (S2 stays). The cut
    search already drops the trivial pairs (S1 = S2). When S1 lies inside S2, the copy of S2
    brings a new copy of S1 with it, so the swap can be repeated on the result (see
    :func:`smartshapes.parts.variation.vary`).
``structural`` (3.2.4.3)
    Either of the above with ``structural=True``: the *topology* of S2 is inserted, but each
    inserted part takes the geometry of a part of the same type already in the host (preferring
    the removed parts of S1, then the most similar box), placed rigidly with the pose the skinning
    gives the donor part. Only the host's own element shapes appear in the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.parts.assembly import Assembly
from smartshapes.parts.matching import MatchingCut
from smartshapes.parts.shape_graph import ShapeGraph
from smartshapes.parts.skinning import boundary_frames, frame_errors, linear_blend, polar_rotation, rigid_fit, skin_parts, skinning_weights

__all__ = ["SwapResult", "replace_substructure", "substituted_graph", "swap", "in_object_swap"]


@dataclass
class SwapResult:
    """One substituted assembly and what the substitution did.

    Attributes
    ----------
    assembly : Assembly
        The result (G1' with its geometry).
    inserted, removed : list of str
        Ids of the parts inserted (in the result) and removed (from the host).
    frames_host : (L, 4, 4)
        Host boundary frames f(e1_i).
    frames_mapped : (L, 4, 4)
        The donor's boundary frames carried by the transform applied to their inside part.
    frames_recomputed : (L, 4, 4)
        Boundary frames recomputed from the boxes of the result's parts.
    errors : dict
        ``mapped`` and ``recomputed`` landing errors (:func:`~smartshapes.parts.skinning.frame_errors`).
    distortion : dict
        ``score``, ``stretch``, ``residual``, ``misfit`` (see :mod:`.skinning`).
    """

    assembly: Assembly
    inserted: list[str]
    removed: list[str]
    frames_host: np.ndarray
    frames_mapped: np.ndarray
    frames_recomputed: np.ndarray
    errors: dict[str, dict[str, float]]
    distortion: dict[str, float]
    mode: str = "cross"
    info: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-able summary (what the CLI writes next to each result)."""
        return {
            "name": self.assembly.name,
            "mode": self.mode,
            "parts": self.assembly.n,
            "connections": int(len(self.assembly.graph.edges)),
            "inserted": list(self.inserted),
            "removed": list(self.removed),
            "distortion": {k: float(v) for k, v in self.distortion.items()},
            "frame_errors": {k: {kk: float(vv) for kk, vv in v.items()} for k, v in self.errors.items()},
            **self.info,
        }


def _fresh_ids(base: list[str], tag: str, taken: set[str]) -> list[str]:
    out = []
    for b in base:
        root = f"{tag}.{b}" if tag else b
        pid, k = root, 1
        while pid in taken:
            k += 1
            pid = f"{root}_{k}"
        taken.add(pid)
        out.append(pid)
    return out


def _host_shape_for(host: Assembly, typ: str, size: np.ndarray, prefer: np.ndarray) -> int | None:
    """Host part of type ``typ`` whose box extents are closest to ``size`` (removed parts first)."""
    g = host.graph
    cands = [i for i in prefer.tolist() if g.types[i] == typ] or [i for i in range(g.n) if g.types[i] == typ]
    if not cands:
        return None
    ext = g.bboxes[cands, 1] - g.bboxes[cands, 0]
    d = np.abs(np.sort(ext, axis=1) - np.sort(size)[None, :]).sum(axis=1)
    return cands[int(np.argmin(d))]


def substituted_graph(
    g1: ShapeGraph,
    s_host: np.ndarray,
    out_host: np.ndarray,
    g2: ShapeGraph,
    s_donor: np.ndarray,
    in_donor: np.ndarray,
    *,
    name: str = "result",
    cut_kinds: list[str] | None = None,
) -> ShapeGraph:
    """The shape graph ``(G1 - S1) + copy(S2)`` alone (no geometry): what the rules and the duplicate test need.

    Node order and edges are those :func:`replace_substructure` produces; boxes are the parts' old ones.
    """
    in_S = np.zeros(g1.n, dtype=bool)
    in_S[np.asarray(s_host, dtype=np.int64)] = True
    kept = np.flatnonzero(~in_S)
    s_donor = np.asarray(s_donor, dtype=np.int64)
    nk = len(kept)
    remap_host = np.full(g1.n, -1, dtype=np.int64)
    remap_host[kept] = np.arange(nk)
    remap_donor = np.full(g2.n, -1, dtype=np.int64)
    remap_donor[s_donor] = nk + np.arange(len(s_donor))
    e_host = remap_host[g1.edges]
    kh = (e_host >= 0).all(axis=1)
    e_host = e_host[kh]
    e_donor = remap_donor[g2.edges]
    kd = (e_donor >= 0).all(axis=1)
    e_donor = e_donor[kd]
    out_host = np.asarray(out_host, dtype=np.int64)
    in_donor = np.asarray(in_donor, dtype=np.int64)
    e_cut = np.stack([remap_host[out_host], remap_donor[in_donor]], axis=1)
    k_cut = [_cut_kind(g1, s_host, o) for o in out_host.tolist()] if cut_kinds is None else list(cut_kinds)
    ids = [g1.ids[i] for i in kept.tolist()] + [f"+{g2.ids[i]}#{k}" for k, i in enumerate(s_donor.tolist())]
    types = [g1.types[i] for i in kept.tolist()] + [g2.types[i] for i in s_donor.tolist()]
    bb = np.concatenate([g1.bboxes[kept], g2.bboxes[s_donor]])
    kinds = [k for k, ok in zip(g1.kinds, kh.tolist()) if ok] + [k for k, ok in zip(g2.kinds, kd.tolist()) if ok] + k_cut
    return ShapeGraph(ids, types, bb, np.concatenate([e_host, e_donor, e_cut]), name=name, kinds=kinds)


def _cut_kind(g: ShapeGraph, s: np.ndarray, outside: int) -> str:
    """Kind of a connection between ``outside`` and the substructure ``s`` (the first found)."""
    inS = set(np.asarray(s).tolist())
    for (a, b), k in zip(g.edges.tolist(), g.kinds):
        if (a == outside and b in inS) or (b == outside and a in inS):
            return k
    return "contact"


def replace_substructure(
    host: Assembly,
    s_host: np.ndarray,
    in_host: np.ndarray,
    out_host: np.ndarray,
    donor: Assembly,
    s_donor: np.ndarray,
    in_donor: np.ndarray,
    out_donor: np.ndarray,
    *,
    structural: bool = False,
    tag: str = "",
    name: str | None = None,
    mode: str = "cross",
) -> SwapResult:
    """``(host - S_host) + copy(S_donor)``, re-connected along the cut and fitted by skinning.

    Parameters
    ----------
    host, donor : Assembly
        (The same object for in-object replacement.)
    s_host, s_donor : int arrays
        Node indices of the replaced and of the inserted substructure.
    in_host, out_host, in_donor, out_donor : (L,) int arrays
        Cut connections in corresponding order: ``(out_host[i], in_host[i])`` in the host,
        ``(out_donor[i], in_donor[i])`` in the donor; ``in_*`` inside the substructures.
    structural : bool
        Structural variation: inserted parts take host shapes (see the module docstring).
    tag : str
        Prefix of the inserted parts' new ids (``"<tag>.<donor id>"``).
    """
    g1, g2 = host.graph, donor.graph
    s_host = np.asarray(s_host, dtype=np.int64)
    s_donor = np.asarray(s_donor, dtype=np.int64)
    in_host, out_host = np.asarray(in_host, dtype=np.int64), np.asarray(out_host, dtype=np.int64)
    in_donor, out_donor = np.asarray(in_donor, dtype=np.int64), np.asarray(out_donor, dtype=np.int64)
    if not (len(in_host) == len(out_host) == len(in_donor) == len(out_donor) >= 1):
        raise BadInput("a substitution needs the same number (>= 1) of cut connections on both sides")
    in_S = np.zeros(g1.n, dtype=bool)
    in_S[s_host] = True
    if not in_S[in_host].all() or in_S[out_host].any():
        raise BadInput("the host's cut connections must each have one part inside S and one outside")
    in_D = np.zeros(g2.n, dtype=bool)
    in_D[s_donor] = True
    if not in_D[in_donor].all() or in_D[out_donor].any():
        raise BadInput("the donor's cut connections must each have one part inside S and one outside")
    bad = [i for i in range(len(in_host)) if g1.types[in_host[i]] != g2.types[in_donor[i]] or g1.types[out_host[i]] != g2.types[out_donor[i]]]
    if bad:
        i = bad[0]
        raise BadInput(
            f"cut connection {i} does not match: host {g1.types[out_host[i]]}-{g1.types[in_host[i]]}, donor {g2.types[out_donor[i]]}-{g2.types[in_donor[i]]}"
        )
    kept = np.flatnonzero(~in_S)
    F_host = boundary_frames(g1.bboxes, in_host, out_host)
    F_donor = boundary_frames(g2.bboxes, in_donor, out_donor)
    pos_in_sub = np.full(g2.n, -1, dtype=np.int64)
    pos_in_sub[s_donor] = np.arange(len(s_donor))
    Vd = [donor.vertices[i] for i in s_donor.tolist()]
    T = np.einsum("kij,kjl->kil", F_host, np.linalg.inv(F_donor))
    O = F_donor[:, :3, 3]
    inside_pos = pos_in_sub[in_donor]
    if structural:
        new_V, new_F, part_T, shapes = [], [], [], []
        whole = None
        if len(s_donor) > 1 and g2.rigid[s_donor].all():  # a rigid sub-assembly moves as one body (see skinning)
            whole = rigid_fit(np.concatenate(Vd), F_donor, F_host, weights=np.full(len(F_donor), 1.0 / len(F_donor)))
        for k, i in enumerate(s_donor.tolist()):
            M = whole if whole is not None else rigid_fit(Vd[k], F_donor, F_host)
            ext = g2.bboxes[i, 1] - g2.bboxes[i, 0]
            h = _host_shape_for(host, g2.types[i], ext, s_host)
            if h is None:  # the host has no part of that type: keep the donor's shape, rigidly
                V = Vd[k] @ M[:3, :3].T + M[:3, 3]
                F = donor.faces[i]
                shapes.append(f"{g2.ids[i]} (donor)")
            else:
                place = M @ g2.poses[i] @ np.linalg.inv(g1.poses[h])
                V = host.vertices[h] @ place[:3, :3].T + place[:3, 3]
                F = host.faces[h]
                shapes.append(g1.ids[h])
            new_V.append(V)
            new_F.append(F.copy())
            part_T.append(M)
        misfit = 0.0
        for j, k in enumerate(inside_pos.tolist()):
            moved = part_T[k][:3, :3] @ O[j] + part_T[k][:3, 3]
            diag = float(np.linalg.norm(g2.bboxes[s_donor[k], 1] - g2.bboxes[s_donor[k], 0])) or 1.0
            misfit = max(misfit, float(np.linalg.norm(moved - F_host[j, :3, 3])) / diag)
        stretch = np.zeros(len(Vd))
        residual = np.zeros(len(Vd))
        extra = {"shapes_from": shapes}
    else:
        sk = skin_parts(Vd, g2.rigid[s_donor], F_donor, F_host, inside_parts=inside_pos)
        new_V, part_T, misfit, stretch, residual = sk.vertices, sk.part_transforms, sk.misfit, sk.stretch, sk.residual
        new_F = [donor.faces[i].copy() for i in s_donor.tolist()]
        extra = {}
    # the inserted parts' poses follow the motion of their frame origin
    new_poses = []
    for k, i in enumerate(s_donor.tolist()):
        M = part_T[k]
        if M is None:
            P = g2.poses[i]
            o = linear_blend(P[None, :3, 3], T, skinning_weights(P[None, :3, 3], O))[0]
            R = polar_rotation(np.einsum("i,ijk->jk", skinning_weights(P[None, :3, 3], O)[0], T)[:3, :3])
            Q = np.eye(4)
            Q[:3, :3] = R @ P[:3, :3]
            Q[:3, 3] = o
            new_poses.append(Q)
        else:
            new_poses.append(M @ g2.poses[i])
    taken = {g1.ids[i] for i in kept.tolist()}
    new_ids = _fresh_ids([g2.ids[i] for i in s_donor.tolist()], tag, taken)
    nk = len(kept)
    remap_host = np.full(g1.n, -1, dtype=np.int64)
    remap_host[kept] = np.arange(nk)
    remap_donor = np.full(g2.n, -1, dtype=np.int64)
    remap_donor[s_donor] = nk + np.arange(len(s_donor))
    e_host = remap_host[g1.edges]
    kh = (e_host >= 0).all(axis=1)
    e_host = e_host[kh]
    e_donor = remap_donor[g2.edges]
    kd = (e_donor >= 0).all(axis=1)
    e_donor = e_donor[kd]
    e_cut = np.stack([remap_host[out_host], remap_donor[in_donor]], axis=1)
    edges = np.concatenate([e_host, e_donor, e_cut])
    kinds = (
        [k for k, ok in zip(g1.kinds, kh.tolist()) if ok]
        + [k for k, ok in zip(g2.kinds, kd.tolist()) if ok]
        + [g1.edge_kind(int(a), int(b)) for a, b in zip(in_host, out_host)]
    )
    ids = [g1.ids[i] for i in kept.tolist()] + new_ids
    types = [g1.types[i] for i in kept.tolist()] + [g2.types[i] for i in s_donor.tolist()]
    rigid = np.concatenate([g1.rigid[kept], g2.rigid[s_donor]])
    colors = np.concatenate(
        [
            g1.colors[kept],
            (
                g1.colors[[_host_shape_for(host, g2.types[i], g2.bboxes[i, 1] - g2.bboxes[i, 0], s_host) or 0 for i in s_donor.tolist()]]
                if structural
                else g2.colors[s_donor]
            ),
        ]
    )
    names = [g1.names[i] for i in kept.tolist()] + [g2.names[i] for i in s_donor.tolist()]
    poses = np.concatenate([g1.poses[kept], np.stack(new_poses)])
    V = [host.vertices[i] for i in kept.tolist()] + list(new_V)
    F = [host.faces[i] for i in kept.tolist()] + list(new_F)
    bb = np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in V])
    groups, subs = _result_groups(g1, s_host, kept, g2, s_donor, np.eye(4), tag or "c")
    codes = np.concatenate([g1.codes[kept], g2.codes[s_donor]])
    g = ShapeGraph(ids, types, bb, edges, rigid, colors, names, name or f"{g1.name}'", g1.source, g1.units, None, poses, kinds, codes, groups, subs)
    result = Assembly(g, [v.copy() for v in V], [f.copy() for f in F], {"parents": [g1.name, g2.name], "mode": mode})
    # landing of the boundary frames
    mapped = np.stack([(part_T[k] if part_T[k] is not None else T[j]) @ F_donor[j] for j, k in enumerate(inside_pos.tolist())])
    new_in = remap_donor[in_donor]
    recomputed = boundary_frames(bb, new_in, remap_host[out_host])
    scale = float(np.mean(g1.sizes[np.concatenate([in_host, out_host])])) or 1.0
    errors = {"mapped": frame_errors(mapped, F_host, scale=scale), "recomputed": frame_errors(recomputed, F_host, scale=scale)}
    s_max = float(np.max(stretch)) if len(stretch) else 0.0
    r_max = float(np.max(residual)) if len(residual) else 0.0
    distortion = {"score": s_max + r_max + float(misfit), "stretch": s_max, "residual": r_max, "misfit": float(misfit)}
    return SwapResult(result, new_ids, [g1.ids[i] for i in s_host.tolist()], F_host, mapped, recomputed, errors, distortion, mode, extra)


def swap(
    a: Assembly, b: Assembly, cut: MatchingCut, *, structural: bool = False, names: tuple[str, str] | None = None
) -> tuple[SwapResult, SwapResult]:
    """Cross-object replacement (3.2.4.1): exchange S1 of ``a`` and S2 of ``b`` along ``cut``.

    Returns ``(A', B')``. ``cut`` must come from ``matching_cuts(a.graph, b.graph)``.
    """
    mode = "structural" if structural else "cross"
    na, nb = names or (f"{a.name}'", f"{b.name}'")
    ra = replace_substructure(
        a, cut.s1, cut.inside1, cut.outside1, b, cut.s2, cut.inside2, cut.outside2, structural=structural, tag="b", name=na, mode=mode
    )
    rb = replace_substructure(
        b, cut.s2, cut.inside2, cut.outside2, a, cut.s1, cut.inside1, cut.outside1, structural=structural, tag="a", name=nb, mode=mode
    )
    return ra, rb


def in_object_swap(a: Assembly, cut: MatchingCut, *, structural: bool = False, name: str | None = None, tag: str = "c") -> SwapResult:
    """In-object replacement (3.2.4.2): replace S1 of ``a`` by a copy of its own S2.

    ``cut`` must come from ``matching_cuts(a.graph)`` (the in-object search).
    """
    mode = "structural" if structural else "in"
    return replace_substructure(
        a,
        cut.s1,
        cut.inside1,
        cut.outside1,
        a,
        cut.s2,
        cut.inside2,
        cut.outside2,
        structural=structural,
        tag=tag,
        name=name or f"{a.name}'",
        mode=mode,
    )


# --- substructures of a result -------------------------------------------------------------------
def _ancestors(g: ShapeGraph, gid: str) -> list[str]:
    parent = {s["id"]: s.get("parent") for s in g.substructures}
    out = []
    while gid and gid in parent and gid not in out:
        out.append(gid)
        gid = parent[gid] or ""
    return out


def _result_groups(
    g1: ShapeGraph, s_host: np.ndarray, kept: np.ndarray, g2: ShapeGraph, s_donor: np.ndarray, T: np.ndarray, tag: str
) -> tuple[list[str], list[dict]]:
    """Groups of the result's nodes (kept host parts, then inserted ones) and its substructure tree.

    Host substructures keep their ids while they keep a part. A donor substructure wholly inside
    S2 is copied (id ``<tag>.<id>``, pose moved by ``T``); inserted parts of other donor
    substructures join the host substructure that held all of S1 (the innermost one that keeps
    a part).
    """
    if not g1.substructures and not g2.substructures:
        return [""] * (len(kept) + len(s_donor)), []
    mem1 = g1.substructure_parts()
    removed = set(np.asarray(s_host).tolist())
    alive = {sid for sid, m in mem1.items() if any(i not in removed for i in m.tolist())}
    subs = [dict(s) for s in g1.substructures if s["id"] in alive]
    # the innermost host substructure holding all of S1 and surviving
    chains = [_ancestors(g1, g1.groups[i]) for i in np.asarray(s_host).tolist()]
    common = [x for x in (chains[0] if chains else []) if all(x in c for c in chains)]
    attach = next((x for x in common if x in alive), "")
    if not attach and subs:
        attach = next((s["id"] for s in subs if not s.get("parent")), "")
    mem2 = g2.substructure_parts()
    inS2 = set(np.asarray(s_donor).tolist())
    copied: dict[str, str] = {}
    taken = {s["id"] for s in subs}
    for s in g2.substructures:
        m = mem2.get(s["id"], np.zeros(0, np.int64))
        if len(m) and all(i in inS2 for i in m.tolist()):
            nid, k = f"{tag}.{s['id']}", 1
            while nid in taken:
                k += 1
                nid = f"{tag}.{s['id']}_{k}"
            taken.add(nid)
            copied[s["id"]] = nid
    for s in g2.substructures:
        if s["id"] in copied:
            par = s.get("parent")
            subs.append(
                {
                    "id": copied[s["id"]],
                    "name": s.get("name", s["id"]),
                    "class": s.get("class", s.get("name", s["id"])),
                    "parent": copied.get(par, attach or None) if par is not None else (attach or None),
                    "pose": T @ np.asarray(s.get("pose", np.eye(4)), dtype=np.float64),
                }
            )
    groups = [g1.groups[i] for i in kept.tolist()] + [copied.get(g2.groups[i], attach) for i in np.asarray(s_donor).tolist()]
    return groups, subs


# --- rigid docking of parts with connectors (LDraw) -----------------------------------------------
def _site_frames(C) -> np.ndarray:
    """Frames (k, 4, 4) at connectors: origin at the site, X along its axis, Z from world up."""
    from smartshapes.core.transforms import frame

    if not len(C):
        return np.zeros((0, 4, 4))
    return np.stack([frame(p, a, UP_AXIS) for p, a in zip(C.pos, C.axis)])


UP_AXIS = np.array([0.0, 0.0, 1.0])


def boundary_connections(
    asm: Assembly, inserted: np.ndarray, host_lone: np.ndarray | None = None, *, contact_tol: float = 0.02
) -> tuple[np.ndarray, list[str]]:
    """Connections between the ``inserted`` parts of ``asm`` and the others, from geometry.

    As :func:`smartshapes.parts.connections.ldraw_connections` does for a whole model, restricted
    to pairs (inserted, other): mating connectors first; then ``contact`` where one of the two
    parts has no mating connector at all (``host_lone`` flags the others that are such parts).
    """
    from smartshapes.parts.connections import _contact_kind
    from smartshapes.parts.connectors import KINDS, Connectors, connection_kind, find_mates
    from smartshapes.parts.contact import detect_contacts

    g = asm.graph
    ins = np.zeros(g.n, dtype=bool)
    ins[np.asarray(inserted, dtype=np.int64)] = True
    lo = g.bboxes[ins, 0].min(axis=0) - 2.0
    hi = g.bboxes[ins, 1].max(axis=0) + 2.0
    near = np.flatnonzero(~ins & np.all((g.bboxes[:, 0] <= hi) & (g.bboxes[:, 1] >= lo), axis=1))
    sub = np.concatenate([np.flatnonzero(ins), near])
    local_ins = np.zeros(len(sub), dtype=bool)
    local_ins[: int(ins.sum())] = True
    items = []
    if asm.connectors is not None:
        for j, k in enumerate(sub.tolist()):
            c = asm.connectors[k]
            if len(c):
                items.append(Connectors(c.kinds, c.pos, c.axis, c.length, np.full(len(c), j, dtype=np.int64)))
    C = Connectors.concat(items)
    kinds_of: dict[tuple[int, int], set[str]] = {}
    mated = np.zeros(len(sub), dtype=bool)
    if len(C):
        m, f, _, _ = find_mates(C)
        for a, b, kk in zip(C.owner[m].tolist(), C.owner[f].tolist(), C.kinds[m].tolist()):
            if local_ins[a] != local_ins[b]:
                key = (min(sub[a], sub[b]), max(sub[a], sub[b]))
                kinds_of.setdefault(key, set()).add(KINDS[kk])
            mated[a] = mated[b] = True
    E = sorted(kinds_of)
    K = [connection_kind(kinds_of[e]) for e in E]
    # inserted parts mated only inside S2 still count as mated: internal mates were found above too
    lone = ~mated
    if host_lone is not None:
        lone[~local_ins] |= np.asarray(host_lone, dtype=bool)[sub[~local_ins]]
    if lone.any():
        Vs = [asm.vertices[k] for k in sub.tolist()]
        Fs = [asm.faces[k] for k in sub.tolist()]
        have = set(E)
        hits = detect_contacts(
            Vs, Fs, contact_tol=contact_tol, select=lambda p: (local_ins[p[:, 0]] != local_ins[p[:, 1]]) & (lone[p[:, 0]] | lone[p[:, 1]])
        )
        desc = asm.meta.get("descriptions", {})
        for a, b in hits.tolist():
            key = (min(sub[a], sub[b]), max(sub[a], sub[b]))
            if key not in have:
                have.add(key)
                E.append(key)
                K.append(_contact_kind(desc.get(g.names[key[0]], g.types[key[0]]), desc.get(g.names[key[1]], g.types[key[1]])))
    return np.asarray(E, dtype=np.int64).reshape(-1, 2), K


def docked_substitution(
    host: Assembly,
    s_host: np.ndarray,
    donor: Assembly,
    s_donor: np.ndarray,
    T: np.ndarray,
    *,
    tag: str = "",
    name: str | None = None,
    mode: str = "cross",
    docking: Any = None,
) -> SwapResult:
    """``(host - S_host) + T(S_donor)``: the donor's parts moved rigidly by ``T`` (4, 4), re-connected from geometry.

    The connections between the inserted parts and the host are not copied from the cut but
    found again (:func:`boundary_connections`): what the placement really attaches. Poses,
    connectors and substructures move with the parts.
    """
    from smartshapes.parts.connectors import find_mates

    g1, g2 = host.graph, donor.graph
    s_host = np.asarray(s_host, dtype=np.int64)
    s_donor = np.asarray(s_donor, dtype=np.int64)
    in_S = np.zeros(g1.n, dtype=bool)
    in_S[s_host] = True
    kept = np.flatnonzero(~in_S)
    nk = len(kept)
    R, t = T[:3, :3], T[:3, 3]
    new_V = [donor.vertices[i] @ R.T + t for i in s_donor.tolist()]
    new_F = [donor.faces[i].copy() for i in s_donor.tolist()]
    new_P = np.stack([T @ g2.poses[i] for i in s_donor.tolist()])
    new_C = [donor.connectors[i].transformed(T) for i in s_donor.tolist()] if donor.connectors is not None else None
    taken = {g1.ids[i] for i in kept.tolist()}
    new_ids = _fresh_ids([g2.ids[i] for i in s_donor.tolist()], tag, taken)
    remap_host = np.full(g1.n, -1, dtype=np.int64)
    remap_host[kept] = np.arange(nk)
    remap_donor = np.full(g2.n, -1, dtype=np.int64)
    remap_donor[s_donor] = nk + np.arange(len(s_donor))
    e_host = remap_host[g1.edges]
    kh = (e_host >= 0).all(axis=1)
    e_donor = remap_donor[g2.edges]
    kd = (e_donor >= 0).all(axis=1)
    V = [host.vertices[i] for i in kept.tolist()] + new_V
    F = [host.faces[i] for i in kept.tolist()] + new_F
    bb = np.concatenate([g1.bboxes[kept], np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in new_V])])
    groups, subs = _result_groups(g1, s_host, kept, g2, s_donor, T, tag or "c")
    ids = [g1.ids[i] for i in kept.tolist()] + new_ids
    types = [g1.types[i] for i in kept.tolist()] + [g2.types[i] for i in s_donor.tolist()]
    cons = None
    if host.connectors is not None and new_C is not None:
        cons = [host.connectors[i] for i in kept.tolist()] + new_C
    base_edges = np.concatenate([e_host[kh], e_donor[kd]])
    base_kinds = [k for k, ok in zip(g1.kinds, kh.tolist()) if ok] + [k for k, ok in zip(g2.kinds, kd.tolist()) if ok]
    g = ShapeGraph(
        ids,
        types,
        bb,
        base_edges,
        np.concatenate([g1.rigid[kept], g2.rigid[s_donor]]),
        np.concatenate([g1.colors[kept], g2.colors[s_donor]]),
        [g1.names[i] for i in kept.tolist()] + [g2.names[i] for i in s_donor.tolist()],
        name or f"{g1.name}'",
        g1.source,
        g1.units,
        None,
        np.concatenate([g1.poses[kept], new_P]),
        base_kinds,
        np.concatenate([g1.codes[kept], g2.codes[s_donor]]),
        groups,
        subs,
    )
    meta = {
        "parents": [g1.name, g2.name],
        "mode": mode,
        **{k: v for k, v in host.meta.items() if k in ("format", "library")},
        "descriptions": {**donor.meta.get("descriptions", {}), **host.meta.get("descriptions", {})},
    }
    result = Assembly(g, V, F, meta, cons)  # kept parts share the host's (unchanged) arrays
    if host.local is not None and donor.local is not None:
        result.local = [host.local[i] for i in kept.tolist()] + [donor.local[i] for i in s_donor.tolist()]
    # host parts attached only by contact (no connector edge) stay "lone" for the contact test
    conn_kind = np.zeros(g1.n, dtype=bool)
    for (a, b), k in zip(g1.edges.tolist(), g1.kinds):
        if k != "contact" and k not in ("hinge", "clip"):
            conn_kind[a] = conn_kind[b] = True
    host_lone = np.concatenate([~conn_kind[kept], np.zeros(len(s_donor), dtype=bool)])
    inserted = nk + np.arange(len(s_donor))
    E, K = boundary_connections(result, inserted, host_lone)
    g.edges, g.kinds = np.concatenate([g.edges, E]), g.kinds + K
    g.__post_init__()
    # frames at the docking sites (the connector version of Fig. 3.11) and where the donor's land
    from smartshapes.parts.docking import docking_sites

    h_in, _, _ = docking_sites(host, s_host) if host.connectors is not None else (None, None, None)
    frames_host = _site_frames(h_in) if h_in is not None else np.zeros((0, 4, 4))
    d_in, _, _ = docking_sites(donor, s_donor) if donor.connectors is not None else (None, None, None)
    frames_mapped = np.einsum("ij,kjl->kil", T, _site_frames(d_in)) if d_in is not None and len(d_in) else np.zeros((0, 4, 4))
    landed = float(docking.landed) / max(docking.sites, 1) if docking is not None else 1.0
    distortion = {"score": 1.0 - landed, "stretch": 0.0, "residual": 0.0, "misfit": 1.0 - landed}
    zero = {"origin_max": 0.0, "origin_rel_max": 0.0, "axis_deg_max": 0.0}
    info = {"placement": "docking" if docking is not None else "frames", "transform": np.round(T, 9).tolist()}
    if docking is not None:
        info["docking"] = {
            "neighbours": docking.neighbours,
            "realised": docking.realised,
            "sites": docking.sites,
            "landed": docking.landed,
            "method": docking.method,
        }
    return SwapResult(
        result,
        new_ids,
        [g1.ids[i] for i in s_host.tolist()],
        frames_host,
        frames_mapped,
        frames_host,
        {"mapped": zero, "recomputed": zero},
        distortion,
        mode,
        info,
    )
