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
            if _pt_tri_d2(P[i, 0], P[i, 1], P[i, 2], T[j], ) <= tol2:
                return True
    return False


def candidate_pairs(bboxes: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """Pairs ``(i, j)``, i < j, whose boxes grown by ``tol[i, j]`` overlap (vectorised by blocks).

    ``bboxes`` (n, 2, 3); ``tol`` either a scalar or a function of the pair given as the (n,)
    per-part sizes times a factor: here ``tol`` is (n,) and the pair tolerance is ``min(tol_i, tol_j)``.
    """
    n = len(bboxes)
    lo, hi = bboxes[:, 0], bboxes[:, 1]
    out = []
    block = max(1, 2_000_000 // max(n, 1))
    for s in range(0, n, block):
        e = min(n, s + block)
        t = np.minimum(tol[s:e, None], tol[None, :])  # (b, n)
        ok = np.all((lo[s:e, None, :] <= hi[None, :, :] + t[..., None]) & (lo[None, :, :] <= hi[s:e, None, :] + t[..., None]), axis=2)
        i, j = np.nonzero(ok)
        i = i + s
        keep = i < j
        out.append(np.stack([i[keep], j[keep]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), dtype=np.int64)


def detect_contacts(vertices: list[np.ndarray], faces: list[np.ndarray], *, contact_tol: float = DEFAULT_CONTACT_TOL,
                    select=None) -> np.ndarray:
    """Connections ``(m, 2)`` (i < j) between parts whose surfaces come within the relative tolerance.

    Parameters
    ----------
    vertices, faces : lists of (n_k, 3) float and (m_k, 3) int arrays, one per part
    contact_tol : float
        Tolerance as a fraction of the smaller part's bounding-box diagonal (see module doc).
    select : callable, optional
        ``select(pairs (p, 2)) -> bool mask``: only the candidate pairs it keeps are tested.
    """
    if not (isinstance(contact_tol, (int, float)) and 0 <= contact_tol < 1):
        raise BadInput(f"contact_tol must be a fraction in [0, 1), got {contact_tol!r}")
    bb = np.stack([np.stack([v.min(axis=0), v.max(axis=0)]) for v in vertices])
    diag = np.linalg.norm(bb[:, 1] - bb[:, 0], axis=1)
    ptol = contact_tol * diag
    pairs = candidate_pairs(bb, ptol)
    if select is not None and len(pairs):
        pairs = pairs[np.asarray(select(pairs), dtype=bool)]
    need = np.unique(pairs) if len(pairs) else np.zeros(0, np.int64)
    tris: dict[int, np.ndarray] = {}
    tri_lo: dict[int, np.ndarray] = {}
    tri_hi: dict[int, np.ndarray] = {}
    for k in need.tolist():
        t = np.ascontiguousarray(np.asarray(vertices[k], dtype=np.float64)[np.asarray(faces[k])])
        tris[k], tri_lo[k], tri_hi[k] = t, t.min(axis=1), t.max(axis=1)
    found = []
    for i, j in pairs.tolist():
        tol = float(min(ptol[i], ptol[j]))
        # the region where a contact can be: the two boxes' overlap grown by tol
        rlo = np.maximum(bb[i, 0], bb[j, 0]) - tol
        rhi = np.minimum(bb[i, 1], bb[j, 1]) + tol
        hit = False
        for a, b in ((i, j), (j, i)):
            V = vertices[a]
            P = V[np.all((V >= rlo) & (V <= rhi), axis=1)]
            if not len(P):
                continue
            sel = np.all((tri_hi[b] >= rlo) & (tri_lo[b] <= rhi), axis=1)
            if not sel.any():
                continue
            if _any_within(np.ascontiguousarray(P, dtype=np.float64), tris[b][sel], tol * tol):
                hit = True
                break
        if hit:
            found.append((i, j))
    return np.asarray(found, dtype=np.int64).reshape(-1, 2)
