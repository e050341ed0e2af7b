"""Plausibility of a substitution: would a builder accept the result? (on by default in :func:`~smartshapes.parts.variation.vary`)

The rule table only guarantees local coherency (thesis 3.2.5.1) and the thesis itself notes that
"putting huge sub-structure in place of a tiny one" is not handled (3.2.5.3). On LEGO models the
gap is large: a short cut around a minifig matches a cut around the rest of the model. Each
substitution ``host - S1 + S2'`` (S2' the donor's S2 where it landed) is therefore measured, and
rejected when a measure is out of bounds (:class:`Bounds`):

``disjoint``
    in-object: S1 and S2 share no part (a swap of a subgraph with a part of itself, or of its
    own complement, is no swap).
``size``
    neither S1 nor S2 is more than ``max_fraction`` (default 1/2) of its model, unless asked.
``part-count``
    the result has ``n_host (1 +- part_bound)`` parts (default +-30 %).
``fit``
    S2 is about the size of S1: the diagonals of their bounding boxes differ by at most a factor
    ``max_size_ratio`` (default 2) and their solid volumes (:mod:`.occupancy`) by at most
    ``max_volume_ratio`` (default 3). This is the "geometrical deformation penalty" the thesis asks
    for (3.2.5.3: "putting huge sub-structure in place of a tiny one"); rigid LEGO parts are not
    deformed, so the penalty is on the size itself (a wheel set replaced by one plate, a tower by
    a flag).
``interpenetration``
    no *new* pair of parts (an inserted part and a kept one) whose solids share more than
    ``max(64 voxels, 2 % of the smaller solid)`` (:mod:`.occupancy`, 1-LDU voxels for LDraw).
    A pair that appears in an input with the same part files and the same relative placement
    (within 1 LDU and 2 degrees; a designed overlap such as a hand holding a tool) is not new.
``attachments``
    every attachment is realised: each outside part that S1 was attached to through connectors
    mates with a connector of S2' (studs and anti-studs, pins and holes... within 1 LDU and 2
    degrees, :func:`~smartshapes.parts.connectors.find_mates`), each one S1 only touched still
    touches S2', and each part of S2 that was attached outside S2 in its donor is attached to the
    host in the result.
``connected``
    the result is in no more pieces than the host (one connected assembly when the host is).

:func:`assess` returns ``(problems, figures)``: the problems by check (empty when plausible) and
the figures (what ``vary.json`` reports for each variation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smartshapes.errors import BadInput

__all__ = ["Bounds", "CHECKS", "assess", "precheck", "geometry_key", "looks_same", "interpenetrations"]

CHECKS = ("disjoint", "size", "part-count", "fit", "interpenetration", "attachments", "connected")
_CONNECTOR_KINDS = ("stud", "pin", "axle", "wheelpin", "bar")


@dataclass
class Bounds:
    """Bounds of the plausibility checks (see the module docstring).

    ``max_fraction`` most share of its model S1 or S2 may be (``allow_large`` lifts it);
    ``part_bound`` relative change of the part count; ``max_size_ratio`` and
    ``max_volume_ratio`` most ratios of the box diagonals and of the solid volumes of S1 and
    S2; ``overlap_voxels`` and
    ``overlap_fraction`` the interpenetration tolerance; ``checks`` the checks to run.
    """

    max_fraction: float = 0.5
    allow_large: bool = False
    part_bound: float = 0.3
    max_size_ratio: float = 2.0
    max_volume_ratio: float = 3.0
    overlap_voxels: float = 64.0
    overlap_fraction: float = 0.02
    checks: tuple[str, ...] = CHECKS

    def __post_init__(self) -> None:
        if not 0 < self.max_fraction <= 1:
            raise BadInput(f"max_fraction must be in (0, 1], got {self.max_fraction!r}")
        if not self.max_size_ratio >= 1:
            raise BadInput(f"max_size_ratio must be >= 1, got {self.max_size_ratio!r}")
        if not self.part_bound >= 0:
            raise BadInput(f"part_bound must be >= 0 (a fraction: 0.3 is +-30 %), got {self.part_bound!r}")
        if self.overlap_voxels < 0 or not 0 <= self.overlap_fraction < 1:
            raise BadInput("the overlap tolerance must be >= 0 voxels and a fraction in [0, 1)")
        unknown = set(self.checks) - set(CHECKS)
        if unknown:
            raise BadInput(f"unknown plausibility check(s) {', '.join(sorted(unknown))}; known: {', '.join(CHECKS)}")


# --- solids of parts ------------------------------------------------------------------------------
def _pitch(asm) -> float:
    if asm.graph.units == "LDU":
        return 1.0
    return float(np.median(asm.graph.sizes)) / 24.0 or 1.0


_BIG = 200_000  # voxels: larger parts are voxelised only near the other part of a pair


def _local(asm, k: int) -> tuple[np.ndarray, np.ndarray]:
    g = asm.graph
    P = g.poses[k]
    if getattr(asm, "local", None) is not None:
        return asm.local[k][1], P
    V = asm.vertices[k]
    try:
        return (V - P[:3, 3]) @ np.linalg.inv(P[:3, :3]).T, P
    except np.linalg.LinAlgError:
        return V, np.eye(4)


def _solid(asm, k: int, pitch: float, region_world: np.ndarray | None = None):
    """The solid of part k in its own frame (cached), and its pose; with ``region_world``
    ((2, 3) world box) a large part is voxelised only there."""
    from smartshapes.parts.occupancy import _CACHE, solid_voxels

    g = asm.graph
    Vl, P = _local(asm, k)
    if getattr(asm, "local", None) is not None:
        base = (asm.local[k][0], len(Vl), len(asm.faces[k]), pitch)
    else:
        base = (g.names[k], len(Vl), len(asm.faces[k]), pitch, round(float(np.abs(Vl).sum()), 3))  # type: ignore[assignment]
    ext = Vl.max(axis=0) - Vl.min(axis=0)
    region = None
    if region_world is not None and np.prod(ext / pitch + 2) > _BIG:
        corners = np.array([[region_world[i][0], region_world[j][1], region_world[l][2]] for i in (0, 1) for j in (0, 1) for l in (0, 1)])
        loc = (corners - P[:3, 3]) @ np.linalg.inv(P[:3, :3]).T
        region = (np.floor(loc.min(axis=0) / pitch) * pitch - pitch, np.ceil(loc.max(axis=0) / pitch) * pitch + pitch)
    key = base if region is None else base + (tuple(region[0].tolist()), tuple(region[1].tolist()))
    s = _CACHE.get(key)
    if s is None:
        if len(_CACHE) > 4000:
            _CACHE.clear()
        s = _CACHE[key] = solid_voxels(Vl, asm.faces[k], pitch=pitch, region=region)
    return s, P


def _volume(asm, k: int, pitch: float) -> float:
    """Solid volume of part k (a large part's from its box: only the ratio to another matters)."""
    Vl, _ = _local(asm, k)
    ext = Vl.max(axis=0) - Vl.min(axis=0)
    if np.prod(ext / pitch + 2) > _BIG:
        return float(np.prod(np.maximum(ext, pitch)))
    return _solid(asm, k, pitch)[0].volume


def _rel_pose(Pi: np.ndarray, Pj: np.ndarray) -> np.ndarray:
    return np.linalg.inv(Pj) @ Pi


def _input_pairs(inputs) -> dict[tuple[str, str], list[np.ndarray]]:
    """(name_i, name_j) -> relative placements of such pairs with touching boxes in the inputs."""
    from smartshapes.parts.contact import candidate_pairs

    index: dict[tuple[str, str], list[np.ndarray]] = {}
    for asm in inputs:
        cached = getattr(asm, "_pair_index", None)
        if cached is None:
            g = asm.graph
            cached = {}
            for i, j in candidate_pairs(g.bboxes, np.full(g.n, 0.5)).tolist():
                cached.setdefault((g.names[i], g.names[j]), []).append(_rel_pose(g.poses[i], g.poses[j]))
                cached.setdefault((g.names[j], g.names[i]), []).append(_rel_pose(g.poses[j], g.poses[i]))
            asm._pair_index = cached
        for k, v in cached.items():
            index.setdefault(k, []).extend(v)
    return index


def _seen(index, ni: str, nj: str, rel: np.ndarray) -> bool:
    for Q in index.get((ni, nj), ()):
        if np.linalg.norm(Q[:3, 3] - rel[:3, 3]) <= 1.0 and np.linalg.norm(Q[:3, :3] - rel[:3, :3]) <= 0.05:
            return True
    return False


def interpenetrations(asm, inserted: np.ndarray, *, bounds: Bounds | None = None, inputs=()) -> list[dict[str, Any]]:
    """New interpenetrating pairs between ``inserted`` parts and the others (see the module doc).

    Each is ``{"parts": [id, id], "volume": shared volume, "fraction": of the smaller solid}``.
    """
    from smartshapes.parts.contact import candidate_pairs
    from smartshapes.parts.occupancy import overlap_volume

    b = bounds or Bounds()
    g = asm.graph
    ins = np.zeros(g.n, dtype=bool)
    ins[np.asarray(inserted, dtype=np.int64)] = True
    pitch = _pitch(asm)
    shrink = g.bboxes.copy()
    shrink[:, 0] += 0.5 * pitch
    shrink[:, 1] -= 0.5 * pitch
    shrink[:, 1] = np.maximum(shrink[:, 1], shrink[:, 0])
    pairs = candidate_pairs(shrink, np.zeros(g.n))
    pairs = pairs[ins[pairs[:, 0]] != ins[pairs[:, 1]]] if len(pairs) else pairs
    index = _input_pairs(inputs) if len(pairs) and inputs else {}
    out = []
    for i, j in pairs.tolist():
        region = np.stack([np.maximum(g.bboxes[i, 0], g.bboxes[j, 0]) - pitch, np.minimum(g.bboxes[i, 1], g.bboxes[j, 1]) + pitch])
        si, Pi = _solid(asm, i, pitch, region)
        sj, Pj = _solid(asm, j, pitch, region)
        v = overlap_volume(si, Pi, sj, Pj)
        small = min(_volume(asm, i, pitch), _volume(asm, j, pitch)) or 1.0
        if v > max(b.overlap_voxels * pitch**3, b.overlap_fraction * small):
            if index and _seen(index, g.names[i], g.names[j], _rel_pose(Pi, Pj)):
                continue
            out.append({"parts": [g.ids[i], g.ids[j]], "names": [g.names[i], g.names[j]], "volume": round(v, 3), "fraction": round(v / small, 4)})
    return out


# --- attachments ----------------------------------------------------------------------------------
def _neighbours(g, s: np.ndarray) -> tuple[dict[int, set[str]], np.ndarray]:
    inside = np.zeros(g.n, dtype=bool)
    inside[np.asarray(s, dtype=np.int64)] = True
    out: dict[int, set[str]] = {}
    attached_inside = np.zeros(g.n, dtype=bool)
    for (a, b), k in zip(g.edges.tolist(), g.kinds):
        if inside[a] != inside[b]:
            o, i = (b, a) if inside[a] else (a, b)
            out.setdefault(o, set()).add(k)
            attached_inside[i] = True
    return out, attached_inside


def _attachments(host, s1, donor, s2, res, in_result: np.ndarray) -> tuple[list[str], dict[str, Any]]:
    from smartshapes.parts.connectors import Connectors, find_mates

    g1, g2, gr = host.graph, donor.graph, res.graph
    nb, _ = _neighbours(g1, s1)
    _, att2 = _neighbours(g2, s2)
    ins = np.zeros(gr.n, dtype=bool)
    ins[in_result] = True
    kept_ids = {gr.ids[k]: k for k in np.flatnonzero(~ins).tolist()}
    res_nb: dict[int, set[str]] = {}
    attached = np.zeros(gr.n, dtype=bool)
    for (a, b), k in zip(gr.edges.tolist(), gr.kinds):
        if ins[a] != ins[b]:
            o, i = (b, a) if ins[a] else (a, b)
            res_nb.setdefault(o, set()).add(k)
            attached[i] = True
    problems = []
    needed = realised = 0
    for u, kinds in sorted(nb.items()):
        r = kept_ids.get(g1.ids[u])
        if r is None:
            continue
        needed += 1
        got = res_nb.get(r, set())
        want_conn = any(k in _CONNECTOR_KINDS for k in kinds)
        ok = any(k in _CONNECTOR_KINDS for k in got) if want_conn else bool(got)
        if ok:
            realised += 1
        else:
            problems.append(
                f"{g1.ids[u]} ({g1.types[u]}) was attached to S1 by {'/'.join(sorted(kinds))} but nothing of S2 {'clips on it' if want_conn else 'touches it'}"
            )
    s2 = np.asarray(s2, dtype=np.int64)
    donor_needed = int(att2[s2].sum())
    donor_realised = int(sum(1 for j, i in enumerate(s2.tolist()) if att2[i] and attached[in_result[j]]))
    if donor_realised < donor_needed:
        missing = [g2.ids[i] for j, i in enumerate(s2.tolist()) if att2[i] and not attached[in_result[j]]]
        problems.append(
            f"{donor_needed - donor_realised} part(s) of S2 attached outside S2 in {g2.name} are attached to nothing in the result ({', '.join(missing[:4])})"
        )
    # errors of the connector mates across the boundary
    pos_err = ang_err = 0.0
    if res.connectors is not None:
        items = []
        for k in range(gr.n):
            c = res.connectors[k]
            if len(c) and (ins[k] or k in res_nb):
                items.append(Connectors(c.kinds, c.pos, c.axis, c.length, np.full(len(c), k, dtype=np.int64)))
        C = Connectors.concat(items)
        if len(C):
            m, f, pe, ae = find_mates(C)
            cross = ins[C.owner[m]] != ins[C.owner[f]]
            if cross.any():
                pos_err, ang_err = float(pe[cross].max()), float(ae[cross].max())
    figures = {
        "needed": needed,
        "realised": realised,
        "donor_needed": donor_needed,
        "donor_realised": donor_realised,
        "max_position_error": round(pos_err, 4),
        "max_angle_error": round(ang_err, 4),
    }
    return problems, figures


# --- the assessment --------------------------------------------------------------------------------
def precheck(host, s1: np.ndarray, donor, s2: np.ndarray, *, in_object: bool, bounds: Bounds | None = None) -> list[str]:
    """The checks that need no geometry (disjoint, size, part-count, the box part of fit): the
    names of those that fail, so that a candidate can be dropped before it is placed."""
    b = bounds or Bounds()
    s1 = np.asarray(s1, dtype=np.int64)
    s2 = np.asarray(s2, dtype=np.int64)
    gh, gd = host.graph, donor.graph
    out = []
    if "disjoint" in b.checks and in_object and np.intersect1d(s1, s2).size:
        out.append("disjoint")
    limit = 1.0 if b.allow_large else b.max_fraction
    if "size" in b.checks and (len(s1) / gh.n > limit or len(s2) / gd.n > limit):
        out.append("size")
    if "part-count" in b.checks and abs((gh.n - len(s1) + len(s2)) / gh.n - 1.0) > b.part_bound + 1e-12:
        out.append("part-count")
    if "fit" in b.checks:
        d1 = float(np.linalg.norm(gh.bboxes[s1, 1].max(axis=0) - gh.bboxes[s1, 0].min(axis=0)))
        d2 = float(np.linalg.norm(gd.bboxes[s2, 1].max(axis=0) - gd.bboxes[s2, 0].min(axis=0)))
        if max(d1, d2) > b.max_size_ratio * max(min(d1, d2), 1e-12):
            out.append("fit")
    return out


def assess(
    host, s1: np.ndarray, donor, s2: np.ndarray, res, *, in_object: bool, bounds: Bounds | None = None, inputs=(), stop_early: bool = False
) -> tuple[dict[str, list[str]], dict[str, Any]]:
    """Problems (by check; empty lists when plausible) and figures of ``res`` = ``host - s1 + s2``.

    ``res`` is the result assembly; its inserted parts are its last ``len(s2)`` nodes (what
    :mod:`.substitute` produces). ``inputs`` are the original assemblies (for designed overlaps).
    With ``stop_early`` the costly checks (attachments, then interpenetration) are skipped once
    a problem is found.
    """
    b = bounds or Bounds()
    s1 = np.asarray(s1, dtype=np.int64)
    s2 = np.asarray(s2, dtype=np.int64)
    gh, gd, gr = host.graph, donor.graph, res.graph
    inserted = np.arange(gr.n - len(s2), gr.n)
    problems: dict[str, list[str]] = {c: [] for c in b.checks}
    fig: dict[str, Any] = {}
    common = np.intersect1d(s1, s2) if in_object else np.zeros(0, np.int64)
    fig["disjoint"] = not len(common)
    if "disjoint" in problems and len(common):
        problems["disjoint"].append(f"S1 and S2 share {len(common)} part(s) ({', '.join(gh.ids[i] for i in common[:4].tolist())})")
    f1, f2 = len(s1) / gh.n, len(s2) / gd.n
    fig["s1_fraction"], fig["s2_fraction"] = round(f1, 4), round(f2, 4)
    limit = 1.0 if b.allow_large else b.max_fraction
    if "size" in problems:
        if f1 > limit:
            problems["size"].append(f"S1 is {f1:.0%} of {gh.name} (more than {limit:.0%})")
        if f2 > limit:
            problems["size"].append(f"S2 is {f2:.0%} of {gd.name} (more than {limit:.0%})")
    change = gr.n / gh.n - 1.0
    fig["part_count"] = [gh.n, gr.n]
    fig["part_count_change"] = round(change, 4)
    if "part-count" in problems and abs(change) > b.part_bound + 1e-12:
        problems["part-count"].append(f"{gh.n} -> {gr.n} parts ({change:+.0%}, bound +-{b.part_bound:.0%})")
    d1 = float(np.linalg.norm(gh.bboxes[s1, 1].max(axis=0) - gh.bboxes[s1, 0].min(axis=0)))
    d2 = float(np.linalg.norm(gd.bboxes[s2, 1].max(axis=0) - gd.bboxes[s2, 0].min(axis=0)))
    ratio = max(d1, d2) / max(min(d1, d2), 1e-12)
    fig["size_ratio"] = round(ratio, 4)
    if "fit" in problems and ratio > b.max_size_ratio:
        problems["fit"].append(f"S2 is {d2 / max(d1, 1e-12):.2g} times the size of S1 (box diagonals; bound {b.max_size_ratio:g})")
    if "fit" in problems:
        p1, p2 = _pitch(host), _pitch(donor)
        v1 = sum(_volume(host, i, p1) for i in s1.tolist())
        v2 = sum(_volume(donor, i, p2) for i in s2.tolist())
        vr = max(v1, v2) / max(min(v1, v2), 1e-12)
        fig["volume_ratio"] = round(vr, 4)
        if vr > b.max_volume_ratio:
            problems["fit"].append(f"S2 has {v2 / max(v1, 1e-12):.2g} times the volume of S1 (bound {b.max_volume_ratio:g})")
    if True:
        ch, cr = gh.n_components(), gr.n_components()
        fig["pieces"] = [ch, cr]
        if "connected" in problems and cr > ch:
            problems["connected"].append(f"the result falls apart into {cr} pieces (the host has {ch})")
    if "attachments" in problems and not (stop_early and any(problems.values())):
        p, f = _attachments(host, s1, donor, s2, res, inserted)
        problems["attachments"] += p
        fig["attachments"] = f
    if "interpenetration" in problems and not (stop_early and any(problems.values())):
        pen = interpenetrations(res, inserted, bounds=b, inputs=inputs)
        fig["interpenetrations"] = len(pen)
        fig["worst_overlap"] = max((x["volume"] for x in pen), default=0.0)
        for x in pen[:6]:
            problems["interpenetration"].append(
                f"{x['parts'][0]} ({x['names'][0]}) and {x['parts'][1]} ({x['names'][1]}) share {x['volume']:.0f} {'LDU^3' if gr.units == 'LDU' else 'units^3'} ({x['fraction']:.0%} of the smaller)"
            )
        if len(pen) > 6:
            problems["interpenetration"].append(f"... and {len(pen) - 6} more pairs")
    return {k: v for k, v in problems.items() if v}, fig


def geometry_key(asm) -> str:
    """A hash of what the assembly looks like: each part's file (or type), colour and box.

    Two results with the same typed graph but parts in different places get different keys; the
    same parts in the same places (in any order, under any ids) get the same key, and so does a
    part turned about itself onto its own box (a wheel turned on its axle, a round plate turned
    on its stud): its box is the same, and so is what a builder sees.
    """
    import hashlib

    g = asm.graph
    scale = 1.0 if g.units == "LDU" else max(float(np.median(g.sizes)), 1e-9) / 100.0
    q = np.round(g.bboxes / scale / 0.5).astype(np.int64).reshape(g.n, 6)
    rows = sorted((g.names[k] if g.units == "LDU" else g.types[k], int(g.codes[k]), tuple(q[k].tolist())) for k in range(g.n))
    return hashlib.sha1(repr(rows).encode()).hexdigest()


def looks_same(a, b) -> bool:
    """True when assemblies ``a`` and ``b`` (with equal :func:`geometry_key`) look the same: their
    parts pair up with equal files, colours and boxes, and a pair placed differently covers the
    same surface (a wheel turned on its axle does; leaves turned half a turn do not)."""
    ga, gb = a.graph, b.graph
    if ga.n != gb.n:
        return False
    scale = 1.0 if ga.units == "LDU" else max(float(np.median(ga.sizes)), 1e-9) / 100.0
    qa = np.round(ga.bboxes / scale / 0.5).astype(np.int64).reshape(ga.n, 6)
    qb = np.round(gb.bboxes / scale / 0.5).astype(np.int64).reshape(gb.n, 6)
    groups: dict[tuple, list[int]] = {}
    for k in range(gb.n):
        groups.setdefault((gb.names[k], int(gb.codes[k]), tuple(qb[k].tolist())), []).append(k)
    for i in range(ga.n):
        cand = groups.get((ga.names[i], int(ga.codes[i]), tuple(qa[i].tolist())))
        if not cand:
            return False
        hit = None
        for j in cand:
            if np.allclose(ga.poses[i], gb.poses[j], atol=1e-3 * max(scale, 1.0)) or _same_surface(a, i, b, j, scale):
                hit = j
                break
        if hit is None:
            return False
        cand.remove(hit)
    return True


def _same_surface(a, i: int, b, j: int, scale: float) -> bool:
    """The two parts' world vertices, rounded to 0.1 (LDU), are the same set."""
    Va = np.unique(np.round(a.vertices[i] / scale * 10).astype(np.int64), axis=0)
    Vb = np.unique(np.round(b.vertices[j] / scale * 10).astype(np.int64), axis=0)
    return Va.shape == Vb.shape and bool(np.array_equal(Va, Vb))
