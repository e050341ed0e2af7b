"""Docking a substructure where another was: the rigid placement that makes its connectors clip on.

For parts with connection geometry (LDraw), the thesis's boundary frames (3.2.3.1) are taken at
the *connectors* of the cut instead of at bounding-box intersections: the host's **docking
sites** are the connectors of S1's parts that mate with parts outside S1; the donor's are the
connectors of S2's parts that mate outside S2 (or, for a free-standing S2, every connector of S2
that does not mate inside it). LEGO parts are rigid and snap to a grid, so the fit is the rigid
motion (thesis: "rigid element case") that lands the most donor docking sites on host docking
sites of the same kind, within 1 LDU and 2 degrees:

* candidates: each donor site d of the kind of a host site h of the *anchor* neighbour (the
  outside part attached to S1 through the fewest sites), turned so that d's axis is h's axis,
  then spun about it by 0, 90, 180 and 270 degrees (the symmetries of the stud grid), and moved
  so that d lands on h;
* score: first how many outside neighbours of S1 get at least one of their sites back, then how
  many sites land, then (closest to S1's place) the distance between the box centres of S1 and
  of the moved S2.

:func:`dock` returns the best candidate; the validators then check what it really realises
(:mod:`.plausibility`). Without connectors at S1's boundary (contact only), the fit falls back
to the thesis's bounding-box frames (:func:`smartshapes.parts.skinning.rigid_fit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smartshapes.parts.connectors import DEFAULT_ANGLE_TOL, DEFAULT_POS_TOL, Connectors, find_mates

__all__ = ["Docking", "docking_sites", "dock", "rotation_aligning"]


@dataclass
class Docking:
    """A placement of S2 (``transform`` (4, 4), world) and how it docks.

    ``neighbours`` outside parts of S1 attached through connectors; ``realised`` how many of
    them get a docking site back; ``sites`` / ``landed`` host docking sites and how many a donor
    site reaches; ``method`` ``"connectors"`` or ``"frames"``.
    """

    transform: np.ndarray
    neighbours: int
    realised: int
    sites: int
    landed: int
    method: str


def _part_connectors(asm, parts: np.ndarray) -> Connectors:
    items = []
    for k in np.asarray(parts, dtype=np.int64).tolist():
        c = asm.connectors[k]
        if len(c):
            items.append(Connectors(c.kinds, c.pos, c.axis, c.length, np.full(len(c), k, dtype=np.int64)))
    return Connectors.concat(items)


def docking_sites(asm, s: np.ndarray) -> tuple[Connectors, Connectors, np.ndarray]:
    """``(inside sites, their mates outside, outside part of each)`` for the substructure ``s``.

    The inside sites are connectors of parts of ``s`` mating with connectors of their outside
    neighbours (graph neighbours and any part whose box touches ``s``'s).
    """
    g = asm.graph
    inside = np.zeros(g.n, dtype=bool)
    inside[np.asarray(s, dtype=np.int64)] = True
    lo = g.bboxes[inside, 0].min(axis=0) - 2.0
    hi = g.bboxes[inside, 1].max(axis=0) + 2.0
    near = np.flatnonzero(~inside & np.all((g.bboxes[:, 0] <= hi) & (g.bboxes[:, 1] >= lo), axis=1))
    Cin = _part_connectors(asm, np.flatnonzero(inside))
    Cout = _part_connectors(asm, near)
    if not len(Cin) or not len(Cout):
        return Connectors.empty(), Connectors.empty(), np.zeros(0, np.int64)
    C = Connectors.concat([Cin, Cout])
    side = np.concatenate([np.ones(len(Cin), bool), np.zeros(len(Cout), bool)])
    m, f, _, _ = find_mates(C)
    cross = side[m] != side[f]
    m, f = m[cross], f[cross]
    ins = np.where(side[m], m, f)
    out = np.where(side[m], f, m)
    return C.select(ins), C.select(out), C.owner[out]


def free_sites(asm, s: np.ndarray) -> Connectors:
    """Connectors of ``s``'s parts that do not mate inside ``s``."""
    C = _part_connectors(asm, s)
    if not len(C):
        return C
    m, f, _, _ = find_mates(C)
    used = np.zeros(len(C), dtype=bool)
    used[m] = used[f] = True
    return C.select(~used)


def rotation_aligning(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) turning unit vector ``a`` onto unit vector ``b`` (180 degrees about a
    perpendicular axis when they are opposite)."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c > 1 - 1e-12:
        return np.eye(3)
    if c < -1 + 1e-12:
        p = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(p) < 1e-6:
            p = np.cross(a, [0.0, 1.0, 0.0])
        p /= np.linalg.norm(p)
        return 2.0 * np.outer(p, p) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def _spin(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis / np.linalg.norm(axis)
    c, s = np.cos(angle), np.sin(angle)
    return np.array(
        [
            [c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
            [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
            [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)],
        ]
    )


def dock(
    host,
    s1: np.ndarray,
    donor,
    s2: np.ndarray,
    *,
    pos_tol: float = DEFAULT_POS_TOL,
    angle_tol: float = DEFAULT_ANGLE_TOL,
    max_anchor_sites: int = 8,
    max_candidates: int = 4096,
) -> Docking | None:
    """The best rigid placement of ``donor``'s ``s2`` in place of ``host``'s ``s1`` (see the module doc).

    Returns None when S1's boundary has no connector docking sites (use the frames instead) or
    no candidate lands a single site.
    """
    from scipy.spatial import cKDTree

    h_in, h_out, h_owner = docking_sites(host, s1)
    if not len(h_in):
        return None
    d_in, _, _ = docking_sites(donor, s2)
    if not len(d_in):
        d_in = free_sites(donor, s2)
    if not len(d_in):
        return None
    owners, counts = np.unique(h_owner, return_counts=True)
    anchor = owners[np.argmin(counts)]
    A = np.flatnonzero(h_owner == anchor)[:max_anchor_sites]
    Rs, ts = [], []
    for h in A.tolist():
        same = np.flatnonzero(d_in.kinds == h_in.kinds[h])
        for d in same.tolist():
            R0 = rotation_aligning(d_in.axis[d], h_in.axis[h])
            for ang in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
                R = _spin(h_in.axis[h], ang) @ R0
                Rs.append(R)
                ts.append(h_in.pos[h] - R @ d_in.pos[d])
                if len(Rs) >= max_candidates:
                    break
    if not Rs:
        return None
    R = np.stack(Rs)
    t = np.stack(ts)
    # dedupe candidates (same motion from different site pairs)
    key = np.round(np.concatenate([R.reshape(len(R), -1) * 1000, t * 10], axis=1)).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    R, t = R[first], t[first]
    K = len(R)
    P = np.einsum("kij,mj->kmi", R, d_in.pos) + t[:, None, :]  # (K, m, 3)
    X = np.einsum("kij,mj->kmi", R, d_in.axis)
    tree = cKDTree(h_in.pos)
    flatP = P.reshape(-1, 3)
    dist, idx = tree.query(flatP, distance_upper_bound=pos_tol)
    hit = np.isfinite(dist)
    cos_tol = np.cos(np.radians(angle_tol))
    idx_c = np.where(hit, idx, 0)
    ok = (
        hit
        & (d_in.kinds[np.tile(np.arange(len(d_in)), K)] == h_in.kinds[idx_c])
        & (np.einsum("ij,ij->i", X.reshape(-1, 3), h_in.axis[idx_c]) >= cos_tol)
    )
    ok = ok.reshape(K, -1)
    idx_c = idx_c.reshape(K, -1)
    landed = np.zeros(K, dtype=np.int64)
    realised = np.zeros(K, dtype=np.int64)
    owner_of = h_owner
    for k in range(K):
        sites = np.unique(idx_c[k][ok[k]])
        landed[k] = len(sites)
        realised[k] = len(np.unique(owner_of[sites]))
    c1 = host.graph.bboxes[np.asarray(s1)].reshape(-1, 3).mean(axis=0)
    c2 = donor.graph.bboxes[np.asarray(s2)].reshape(-1, 3).mean(axis=0)
    dist_c = np.linalg.norm(np.einsum("kij,j->ki", R, c2) + t - c1, axis=1)
    best = int(np.lexsort((dist_c, -landed, -realised))[0])
    if landed[best] == 0:
        return None
    T = np.eye(4)
    T[:3, :3] = R[best]
    T[:3, 3] = t[best]
    return Docking(T, int(len(owners)), int(realised[best]), int(len(np.unique(np.arange(len(h_in))))), int(landed[best]), "connectors")
