"""Connections detected by contact between part meshes (when no sidecar lists them).

Two parts are connected when their surfaces come within ``tol = contact_tol * min(d_i, d_j)``
of each other, ``d`` being each part's bounding-box diagonal: the tolerance is relative to the
smaller part, so a gap that is negligible for a brick but large for a tile does not join the tile.
The default ``contact_tol = 0.02`` (2 % of the smaller part's diagonal, 0.6 LDU for a 1 x 1
LEGO plate) joins parts that touch face to face, rim on face, or interpenetrate (a stud in a tube),
and keeps apart parts separated by a visible gap.

Method: candidate pairs are those whose bounding boxes, grown by ``tol``, overlap. For a
candidate, the vertices of each part that lie in the other's grown box are tested against the
other's triangles in the overlap region (exact point-triangle distance, Ericson's closest-point
test, numba), with early exit at the first point within ``tol``. Vertex-to-triangle distances
find every contact of face-on-face, vertex-on-face and interpenetrating parts; only two triangles
crossing edge through edge with no vertex near the other part is missed (rare for assembled parts).
"""

from __future__ import annotations

import numba
import numpy as np

from smartshapes.errors import BadInput

__all__ = ["DEFAULT_CONTACT_TOL", "detect_contacts", "candidate_pairs"]

DEFAULT_CONTACT_TOL = 0.02


@numba.njit(cache=True)
def _pt_tri_d2(px, py, pz, t):  # pragma: no cover - compiled
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        qx, qy, qz = apx - v * abx, apy - v * aby, apz - v * abz
        return qx * qx + qy * qy + qz * qz
    cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        qx, qy, qz = apx - w * acx, apy - w * acy, apz - w * acz
        return qx * qx + qy * qy + qz * qz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bcx, bcy, bcz = t[2, 0] - t[1, 0], t[2, 1] - t[1, 1], t[2, 2] - t[1, 2]
        qx, qy, qz = bpx - w * bcx, bpy - w * bcy, bpz - w * bcz
        return qx * qx + qy * qy + qz * qz
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    qx = apx - v * abx - w * acx
    qy = apy - v * aby - w * acy
    qz = apz - v * abz - w * acz
    return qx * qx + qy * qy + qz * qz


@numba.njit(cache=True)
def _any_within(P, T, tol2):  # pragma: no cover - compiled
    """True when some point of P (k, 3) is within sqrt(tol2) of some triangle of T (t, 3, 3)."""
    for i in range(P.shape[0]):
        for j in range(T.shape[0]):
            if (
                _pt_tri_d2(
                    P[i, 0],
                    P[i, 1],
                    P[i, 2],
                    T[j],
                )
                <= tol2
            ):
                return True
    return False


@numba.njit(cache=True)
def _region_contact(P, T, Tlo, Thi, rlo, rhi, tol2):  # pragma: no cover - compiled
    """True when a point of P (k, 3) inside the box [rlo, rhi] is within sqrt(tol2) of a
    triangle of T (t, 3, 3) that meets the box (``Tlo``/``Thi`` the triangles' boxes)."""
    sel = np.empty(T.shape[0], dtype=np.int64)
    m = 0
    for j in range(T.shape[0]):
        if (
            Thi[j, 0] >= rlo[0]
            and Thi[j, 1] >= rlo[1]
            and Thi[j, 2] >= rlo[2]
            and Tlo[j, 0] <= rhi[0]
            and Tlo[j, 1] <= rhi[1]
            and Tlo[j, 2] <= rhi[2]
        ):
            sel[m] = j
            m += 1
    if m == 0:
        return False
    tol = np.sqrt(tol2)
    for i in range(P.shape[0]):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        if px < rlo[0] or py < rlo[1] or pz < rlo[2] or px > rhi[0] or py > rhi[1] or pz > rhi[2]:
            continue
        for q in range(m):
            j = sel[q]
            # the triangle's box, grown by tol, must hold the point
            if (
                px < Tlo[j, 0] - tol
                or px > Thi[j, 0] + tol
                or py < Tlo[j, 1] - tol
                or py > Thi[j, 1] + tol
                or pz < Tlo[j, 2] - tol
                or pz > Thi[j, 2] + tol
            ):
                continue
            if _pt_tri_d2(px, py, pz, T[j]) <= tol2:
                return True
    return False


def candidate_pairs(bboxes: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """Pairs ``(i, j)``, i < j, whose boxes grown by ``min(tol_i, tol_j)`` overlap, in sorted order.

    ``bboxes`` (n, 2, 3); ``tol`` (n,) per-part tolerances (or a scalar). Sort and sweep along x
    (numpy): each box is compared with the boxes starting within its x extent only.
    """
    bboxes = np.asarray(bboxes, dtype=np.float64)
    n = len(bboxes)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    tol = np.broadcast_to(np.asarray(tol, dtype=np.float64), (n,))
    lo, hi = bboxes[:, 0], bboxes[:, 1]
    order = np.argsort(lo[:, 0], kind="stable")
    slo = lo[order, 0]
    ends = np.searchsorted(slo, hi[order, 0] + float(tol.max()), side="right")
    counts = np.maximum(ends - np.arange(n) - 1, 0)
    total = int(counts.sum())
    if total == 0:
        return np.zeros((0, 2), dtype=np.int64)
    I = np.repeat(np.arange(n), counts)
    starts = np.cumsum(counts) - counts
    J = np.arange(total) - np.repeat(starts, counts) + I + 1
    a, b = order[I], order[J]
    t = np.minimum(tol[a], tol[b])[:, None]
    ok = np.all((lo[a] <= hi[b] + t) & (lo[b] <= hi[a] + t), axis=1)
    P = np.sort(np.stack([a[ok], b[ok]], axis=1), axis=1)
    return P[np.lexsort((P[:, 1], P[:, 0]))] if len(P) else np.zeros((0, 2), dtype=np.int64)


_LOCAL: dict[tuple, tuple] = {}  # per part file: sorted points and triangles in its own frame


def _sorted_mesh(V: np.ndarray, F: np.ndarray):
    """Points sorted by x, triangles sorted by their lowest x, their boxes and widest x extent."""
    V = np.asarray(V, dtype=np.float64)
    o = np.argsort(V[:, 0], kind="stable")
    P = np.ascontiguousarray(V[o])
    t = V[np.asarray(F)]
    lo_, hi_ = t.min(axis=1), t.max(axis=1)
    o = np.argsort(lo_[:, 0], kind="stable")
    return (
        P,
        P[:, 0].copy(),
        np.ascontiguousarray(t[o]),
        np.ascontiguousarray(lo_[o]),
        np.ascontiguousarray(hi_[o]),
        float((hi_[:, 0] - lo_[:, 0]).max()) if len(t) else 0.0,
    )


def _box_to(M: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned box of the box [lo, hi] moved by the affine M (4, 4) (centre and radius)."""
    c = 0.5 * (lo + hi)
    r = 0.5 * (hi - lo)
    cc = M[:3, :3] @ c + M[:3, 3]
    rr = np.abs(M[:3, :3]) @ r
    return cc - rr, cc + rr


def detect_contacts(
    vertices: list[np.ndarray],
    faces: list[np.ndarray],
    *,
    contact_tol: float = DEFAULT_CONTACT_TOL,
    select=None,
    bboxes: np.ndarray | None = None,
    local=None,
    poses: np.ndarray | None = None,
) -> np.ndarray:
    """Connections ``(m, 2)`` (i < j) between parts whose surfaces come within the relative tolerance.

    Parameters
    ----------
    vertices, faces : lists of (n_k, 3) float and (m_k, 3) int arrays, one per part
    contact_tol : float
        Tolerance as a fraction of the smaller part's bounding-box diagonal (see module doc).
    select : callable, optional
        ``select(pairs (p, 2)) -> bool mask``: only the candidate pairs it keeps are tested.
    bboxes : (n, 2, 3) array, optional
        The parts' boxes, when the caller has them.
    local, poses : optional
        Rigid parts (LDraw): ``local[k] = (key, vertices, faces)`` in the part's own frame and
        ``poses[k]`` (4, 4) its placement (isometric). The tests then run in the parts' own frames,
        on sorted copies cached per key (a baseplate is sorted once for all its instances).
    """
    if not (isinstance(contact_tol, (int, float)) and 0 <= contact_tol < 1):
        raise BadInput(f"contact_tol must be a fraction in [0, 1), got {contact_tol!r}")
    bb = np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in vertices]) if bboxes is None else np.asarray(bboxes, dtype=np.float64)
    diag = np.linalg.norm(bb[:, 1] - bb[:, 0], axis=1)
    ptol = contact_tol * diag
    pairs = candidate_pairs(bb, ptol)
    if select is not None and len(pairs):
        pairs = pairs[np.asarray(select(pairs), dtype=bool)]
    if local is not None and poses is not None:
        R = np.asarray(poses, dtype=np.float64)[:, :3, :3]
        # isometries only (LDraw writes rotations to 3-6 decimals: 1e-3 is a 0.1 LDU error on a 100 LDU part)
        if np.allclose(np.einsum("kji,kjl->kil", R, R), np.eye(3), atol=2e-3):
            return _local_contacts(pairs, bb, ptol, local, np.asarray(poses, dtype=np.float64))
    need = np.unique(pairs) if len(pairs) else np.zeros(0, np.int64)
    # per part: vertices sorted by x, triangles sorted by their lowest x (with the widest extent),
    # so a pair only scans the slices that can reach the overlap region
    pts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    tris: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, float]] = {}
    for k in need.tolist():
        V = np.asarray(vertices[k], dtype=np.float64)
        o = np.argsort(V[:, 0], kind="stable")
        pts[k] = (np.ascontiguousarray(V[o]), V[o, 0])
        t = V[np.asarray(faces[k])]
        lo_, hi_ = t.min(axis=1), t.max(axis=1)
        o = np.argsort(lo_[:, 0], kind="stable")
        tris[k] = (
            np.ascontiguousarray(t[o]),
            np.ascontiguousarray(lo_[o]),
            np.ascontiguousarray(hi_[o]),
            float((hi_[:, 0] - lo_[:, 0]).max()) if len(t) else 0.0,
        )
    found = []
    for i, j in pairs.tolist():
        tol = float(min(ptol[i], ptol[j]))
        # the region where a contact can be: the two boxes' overlap grown by tol
        rlo = np.maximum(bb[i, 0], bb[j, 0]) - tol
        rhi = np.minimum(bb[i, 1], bb[j, 1]) + tol
        hit = False
        for a, b in ((i, j), (j, i)):
            P, px = pts[a]
            p0, p1 = np.searchsorted(px, rlo[0]), np.searchsorted(px, rhi[0], side="right")
            if p0 >= p1:
                continue
            T, Tlo, Thi, wide = tris[b]
            t0, t1 = np.searchsorted(Tlo[:, 0], rlo[0] - wide), np.searchsorted(Tlo[:, 0], rhi[0], side="right")
            if t0 >= t1:
                continue
            if _region_contact(P[p0:p1], T[t0:t1], Tlo[t0:t1], Thi[t0:t1], rlo, rhi, tol * tol):
                hit = True
                break
        if hit:
            found.append((i, j))
    return np.asarray(found, dtype=np.int64).reshape(-1, 2)


def _local_contacts(pairs: np.ndarray, bb: np.ndarray, ptol: np.ndarray, local, poses: np.ndarray) -> np.ndarray:
    """:func:`detect_contacts` for rigid parts, in the parts' own frames (see ``local``)."""
    if not len(pairs):
        return np.zeros((0, 2), dtype=np.int64)

    def mesh(k: int):
        key = (local[k][0], len(local[k][1]), len(local[k][2]))
        m = _LOCAL.get(key)
        if m is None:
            if len(_LOCAL) > 4000:
                _LOCAL.clear()
            m = _LOCAL[key] = _sorted_mesh(local[k][1], local[k][2])
        return m

    inv = np.linalg.inv(poses)
    I, J = pairs[:, 0], pairs[:, 1]
    tol = np.minimum(ptol[I], ptol[J])
    rlo = np.maximum(bb[I, 0], bb[J, 0]) - tol[:, None]
    rhi = np.minimum(bb[I, 1], bb[J, 1]) + tol[:, None]
    c, r = 0.5 * (rlo + rhi), 0.5 * (rhi - rlo)

    def boxes(K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # the region in part K's frame
        cc = np.einsum("pij,pj->pi", inv[K, :3, :3], c) + inv[K, :3, 3]
        rr = np.einsum("pij,pj->pi", np.abs(inv[K, :3, :3]), r)
        return cc - rr, cc + rr

    box_i, box_j = boxes(I), boxes(J)
    found = []
    for q, (i, j) in enumerate(pairs.tolist()):
        t2 = float(tol[q]) ** 2
        for a, b, (alo, ahi), (blo, bhi) in (
            (i, j, (box_i[0][q], box_i[1][q]), (box_j[0][q], box_j[1][q])),
            (j, i, (box_j[0][q], box_j[1][q]), (box_i[0][q], box_i[1][q])),
        ):
            Pa, pax = mesh(a)[:2]
            p0, p1 = np.searchsorted(pax, alo[0]), np.searchsorted(pax, ahi[0], side="right")
            if p0 >= p1:
                continue
            _, _, T, Tlo, Thi, wide = mesh(b)
            t0, t1 = np.searchsorted(Tlo[:, 0], blo[0] - wide), np.searchsorted(Tlo[:, 0], bhi[0], side="right")
            if t0 >= t1:
                continue
            M = inv[b] @ poses[a]
            if _moved_region_contact(Pa[p0:p1], alo, ahi, M, T[t0:t1], Tlo[t0:t1], Thi[t0:t1], blo, bhi, t2):
                found.append((i, j))
                break
    return np.asarray(found, dtype=np.int64).reshape(-1, 2)


@numba.njit(cache=True)
def _moved_region_contact(P, alo, ahi, M, T, Tlo, Thi, blo, bhi, tol2):  # pragma: no cover - compiled
    """The points of P inside [alo, ahi] (their own frame), moved by M into the other part's
    frame, tested against its triangles by :func:`_region_contact`."""
    k = 0
    Q = np.empty((P.shape[0], 3))
    for i in range(P.shape[0]):
        x, y, z = P[i, 0], P[i, 1], P[i, 2]
        if x < alo[0] or y < alo[1] or z < alo[2] or x > ahi[0] or y > ahi[1] or z > ahi[2]:
            continue
        Q[k, 0] = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z + M[0, 3]
        Q[k, 1] = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z + M[1, 3]
        Q[k, 2] = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z + M[2, 3]
        k += 1
    if k == 0:
        return False
    return _region_contact(Q[:k], T, Tlo, Thi, blo, bhi, tol2)
