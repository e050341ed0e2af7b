"""Solid occupancy of parts on a voxel grid, and how much two placed parts overlap (interpenetration).

Boxes cannot tell a stud sitting in the hollow of a brick (touching, fine) from a brick pushed
into another (interpenetrating), so :func:`overlap_volume` compares the parts' *solids*:

* :func:`solid_voxels` marks the voxels of a part's own frame whose centres are inside its
  triangle mesh. LDraw parts are unions of primitives (a stud's cylinder stands on a full top
  face), so a single ray's crossing parity can be wrong where primitives overlap; we cast rays
  along x, y and z through every voxel column and keep a voxel when at least two of the three
  parities say *inside* (numba, one pass per axis over the triangles). Voxel centres sit at half
  a pitch from the grid's integer planes, where LDraw faces lie, so a face never passes through
  a centre;
* :func:`overlap_volume` carries the occupied voxel centres of one part into the other's frame
  (both rigid placements) and counts those falling in occupied voxels there: the shared volume,
  within one voxel. A stud in an anti-stud, a tyre on its rim, bricks face to face share (almost)
  nothing; a part pushed into another shares its depth times the contact area.

The pitch is 1 LDU for parts up to ``max_voxels`` (larger parts get a coarser pitch); the
occupancy of a part is cached by its geometry key (an LDraw file is voxelised once for all its
instances).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

__all__ = ["Solid", "solid_voxels", "overlap_volume", "solid_for"]

_MAX_VOXELS = 1_500_000


@dataclass
class Solid:
    """Occupied voxels of one part in its own frame.

    ``origin`` (3,) the corner of voxel (0, 0, 0), ``pitch`` its edge, ``occ`` (nx, ny, nz) bool,
    ``centres`` (k, 3) the centres of the occupied voxels, ``volume`` = k * pitch**3.
    """

    origin: np.ndarray
    pitch: float
    occ: np.ndarray
    centres: np.ndarray

    @property
    def volume(self) -> float:
        return float(len(self.centres)) * self.pitch**3


@numba.njit(cache=True)
def _parity_axis(tris, origin, pitch, shape, axis):  # pragma: no cover - compiled
    """Inside flags (by crossing parity) of voxel centres, for rays along ``axis``."""
    a1 = (axis + 1) % 3
    a2 = (axis + 2) % 3
    n0, n1, n2 = shape[axis], shape[a1], shape[a2]
    # crossings per column, collected then sorted
    counts = np.zeros((n1, n2), dtype=np.int64)
    T = tris.shape[0]
    # pass 1: count crossings per column
    for t in range(T):
        u0 = tris[t, 0, a1]
        u1 = tris[t, 1, a1]
        u2 = tris[t, 2, a1]
        v0 = tris[t, 0, a2]
        v1 = tris[t, 1, a2]
        v2 = tris[t, 2, a2]
        det = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
        if abs(det) < 1e-12:
            continue
        i0 = max(0, int(np.ceil((min(u0, min(u1, u2)) - origin[a1]) / pitch - 0.5)))
        i1 = min(n1 - 1, int(np.floor((max(u0, max(u1, u2)) - origin[a1]) / pitch - 0.5)))
        j0 = max(0, int(np.ceil((min(v0, min(v1, v2)) - origin[a2]) / pitch - 0.5)))
        j1 = min(n2 - 1, int(np.floor((max(v0, max(v1, v2)) - origin[a2]) / pitch - 0.5)))
        for i in range(i0, i1 + 1):
            pu = origin[a1] + (i + 0.5) * pitch
            for j in range(j0, j1 + 1):
                pv = origin[a2] + (j + 0.5) * pitch
                l1 = ((u1 - pu) * (v2 - pv) - (u2 - pu) * (v1 - pv)) / det
                l2 = ((u2 - pu) * (v0 - pv) - (u0 - pu) * (v2 - pv)) / det
                l3 = 1.0 - l1 - l2
                if l1 >= 0 and l2 >= 0 and l3 >= 0 and (l1 > 0 or l2 > 0):
                    counts[i, j] += 1
    offs = np.zeros(n1 * n2 + 1, dtype=np.int64)
    for i in range(n1):
        for j in range(n2):
            offs[i * n2 + j + 1] = offs[i * n2 + j] + counts[i, j]
    depth = np.empty(offs[-1], dtype=np.float64)
    fill = np.zeros(n1 * n2, dtype=np.int64)
    for t in range(T):
        u0 = tris[t, 0, a1]
        u1 = tris[t, 1, a1]
        u2 = tris[t, 2, a1]
        v0 = tris[t, 0, a2]
        v1 = tris[t, 1, a2]
        v2 = tris[t, 2, a2]
        w0 = tris[t, 0, axis]
        w1 = tris[t, 1, axis]
        w2 = tris[t, 2, axis]
        det = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
        if abs(det) < 1e-12:
            continue
        i0 = max(0, int(np.ceil((min(u0, min(u1, u2)) - origin[a1]) / pitch - 0.5)))
        i1 = min(n1 - 1, int(np.floor((max(u0, max(u1, u2)) - origin[a1]) / pitch - 0.5)))
        j0 = max(0, int(np.ceil((min(v0, min(v1, v2)) - origin[a2]) / pitch - 0.5)))
        j1 = min(n2 - 1, int(np.floor((max(v0, max(v1, v2)) - origin[a2]) / pitch - 0.5)))
        for i in range(i0, i1 + 1):
            pu = origin[a1] + (i + 0.5) * pitch
            for j in range(j0, j1 + 1):
                pv = origin[a2] + (j + 0.5) * pitch
                l1 = ((u1 - pu) * (v2 - pv) - (u2 - pu) * (v1 - pv)) / det
                l2 = ((u2 - pu) * (v0 - pv) - (u0 - pu) * (v2 - pv)) / det
                l3 = 1.0 - l1 - l2
                if l1 >= 0 and l2 >= 0 and l3 >= 0 and (l1 > 0 or l2 > 0):
                    c = i * n2 + j
                    depth[offs[c] + fill[c]] = l1 * w0 + l2 * w1 + l3 * w2
                    fill[c] += 1
    inside = np.zeros((n0, n1, n2), dtype=np.bool_)
    for i in range(n1):
        for j in range(n2):
            c = i * n2 + j
            k = offs[c + 1] - offs[c]
            if k < 2:
                continue
            d = np.sort(depth[offs[c] : offs[c + 1]])
            # merge near-duplicate crossings (shared edges of two triangles)
            m = 0
            buf = np.empty(k, dtype=np.float64)
            for q in range(k):
                if m == 0 or d[q] - buf[m - 1] > 1e-7:
                    buf[m] = d[q]
                    m += 1
            for q in range(0, m - 1, 2):
                s0 = int(np.ceil((buf[q] - origin[axis]) / pitch - 0.5))
                s1 = int(np.floor((buf[q + 1] - origin[axis]) / pitch - 0.5))
                for s in range(max(s0, 0), min(s1, n0 - 1) + 1):
                    inside[s, i, j] = True
    return inside


def solid_voxels(
    vertices: np.ndarray, faces: np.ndarray, *, pitch: float | None = None, max_voxels: int = _MAX_VOXELS, region: tuple | None = None
) -> Solid:
    """The occupied voxels of a mesh (its own frame): see the module docstring.

    ``region`` ``(lo, hi)`` limits the grid to that box of the mesh's frame (the rays still see
    the whole mesh, so the parities are those of the whole part): a large part (a baseplate) is
    voxelised only where another part comes near it.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    lo, hi = V.min(axis=0), V.max(axis=0)
    if region is not None:
        lo = np.maximum(lo, np.asarray(region[0], dtype=np.float64))
        hi = np.minimum(hi, np.asarray(region[1], dtype=np.float64))
        if np.any(hi < lo):
            p = 1.0 if pitch is None else float(pitch)
            return Solid(lo.copy(), p, np.zeros((1, 1, 1), dtype=bool), np.zeros((0, 3)))
    ext = np.maximum(hi - lo, 1e-9)
    if pitch is None:
        pitch = 1.0
        while np.prod(np.ceil(ext / pitch) + 2) > max_voxels:
            pitch *= 2.0
    origin = np.floor(lo / pitch) * pitch - pitch
    shape = np.ceil((hi - origin) / pitch).astype(np.int64) + 1
    tris = np.ascontiguousarray(V[F])
    votes = np.zeros(tuple(shape.tolist()), dtype=np.uint8)
    for axis in range(3):
        ins = _parity_axis(tris, origin, float(pitch), shape, axis)
        order = np.argsort([axis, (axis + 1) % 3, (axis + 2) % 3])  # ins is indexed (axis, axis+1, axis+2)
        votes += np.transpose(ins, order).astype(np.uint8)
    occ = votes >= 2
    idx = np.argwhere(occ)
    centres = origin + (idx + 0.5) * pitch
    return Solid(origin, float(pitch), occ, centres)


_CACHE: dict[tuple, Solid] = {}


def solid_for(key: tuple, vertices: np.ndarray, faces: np.ndarray) -> Solid:
    """:func:`solid_voxels` cached under ``key`` (e.g. an LDraw part file and its mesh size)."""
    s = _CACHE.get(key)
    if s is None:
        if len(_CACHE) > 4000:
            _CACHE.clear()
        s = _CACHE[key] = solid_voxels(vertices, faces)
    return s


def overlap_volume(a: Solid, pose_a: np.ndarray, b: Solid, pose_b: np.ndarray) -> float:
    """Volume shared by solid ``a`` placed by ``pose_a`` (4, 4) and ``b`` placed by ``pose_b``.

    The centres of the smaller solid are carried into the other's frame; the result is in the
    units of the frames (LDU^3 for LDraw parts).
    """
    if len(a.centres) > len(b.centres):
        a, pose_a, b, pose_b = b, pose_b, a, pose_a
    if not len(a.centres) or not len(b.centres):
        return 0.0
    M = np.linalg.inv(pose_b) @ pose_a
    P = a.centres @ M[:3, :3].T + M[:3, 3]
    idx = np.floor((P - b.origin) / b.pitch).astype(np.int64)
    ok = np.all((idx >= 0) & (idx < np.array(b.occ.shape)), axis=1)
    if not ok.any():
        return 0.0
    hit = b.occ[idx[ok, 0], idx[ok, 1], idx[ok, 2]]
    return float(hit.sum()) * a.pitch**3
