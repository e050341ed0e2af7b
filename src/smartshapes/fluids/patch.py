"""Mesh-part helpers shared by representation, insertion and cut (thesis 4.3.4).

- :func:`smooth_part`: the smooth version ``X'`` of a mesh part (``S'`` of 4.3.4.1, ``Π'`` of 4.3.4.2):
  Laplacian smoothing of the inner vertices with the border ∂X (Eq. 4.10) and the mesh's own
  boundary fixed. We take the *limit* of the smoothing iterations, the discrete harmonic surface
  ``L_II x_I = -L_IB x_B`` with the umbrella (uniform) Laplacian, solved directly: it is well
  defined (no iteration count to tune), the same on every frame, and a fixed point of any further
  smoothing, which is what makes a cut "leave a smooth surface" measurable.
- :func:`grow_part`: Eq. 4.24's region Π, grown breadth-first from a seed vertex over the vertices
  inside an oriented box.
- :func:`sample_bilinear` / :func:`rasterise_uv`: texture sampling and texture rasterisation;
  :func:`texture_reach`: the faces whose (u, v) box reads a covered texel (where a paste refines Π).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from smartshapes.errors import BadInput

__all__ = ["part_border", "smooth_part", "grow_part", "rasterise_uv", "sample_bilinear", "texture_reach", "rotate_between"]


@numba.njit(cache=True)
def _border(indptr, indices, mask, mesh_boundary):
    n = mask.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for v in range(n):
        if not mask[v]:
            continue
        if mesh_boundary[v]:
            out[v] = True
            continue
        for k in range(indptr[v], indptr[v + 1]):
            if not mask[indices[k]]:
                out[v] = True
                break
    return out


def part_border(indptr: np.ndarray, indices: np.ndarray, mask: np.ndarray, mesh_boundary: np.ndarray) -> np.ndarray:
    """Vertices of the part with a neighbour outside it (∂X, Eq. 4.10) or on the mesh's boundary."""
    return _border(indptr, indices, np.ascontiguousarray(mask, dtype=np.bool_), np.ascontiguousarray(mesh_boundary, dtype=np.bool_))


def smooth_part(
    V: np.ndarray,
    indptr: np.ndarray,
    indices: np.ndarray,
    ids: np.ndarray,
    fixed: np.ndarray,
    *,
    solver: str = "direct",
    rtol: float = 1e-10,
    iterations: int = 20,
) -> np.ndarray:
    """Harmonic smoothing of the vertices ``ids`` with the ``fixed`` ones (a mask over all) held.

    Parameters
    ----------
    V : (n, 3) positions
    indptr, indices : CSR vertex adjacency of the whole mesh
    ids : (k,) int, the part's vertices
    fixed : (n,) bool, vertices that keep their position (the part's border)
    solver : ``"direct"`` (sparse LU: the exact harmonic surface; representation and cut),
        ``"cg"`` (Jacobi-preconditioned conjugate gradients from the current positions, to relative
        residual ``rtol``) or ``"relax"`` (``iterations`` explicit umbrella steps of factor 0.5: the
        thesis's "Laplacian smoothing" literally, cheap; insertion's Π' uses it, since Π' only serves
        to project the textures and to orient the displacements)
    iterations : int, for ``"relax"``

    Returns
    -------
    (k, 3) float64, the smoothed positions of ``ids`` (fixed ones unchanged). Inner vertices not
    connected to any fixed vertex keep their positions.
    """
    ids = np.asarray(ids, dtype=np.int64)
    V = np.asarray(V, dtype=np.float64)
    out = V[ids].copy()
    free_local = np.flatnonzero(~np.asarray(fixed)[ids])
    if free_local.size == 0:
        return out
    n = len(V)
    free = ids[free_local]
    if solver == "relax":
        X = _relax(V, indptr, indices, np.ascontiguousarray(free), int(iterations), 0.5)
        out[free_local] = X[free]
        return out
    A = sp.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(n, n))
    Af = A[free]  # rows of the free vertices
    notfree = np.ones(n)
    notfree[free] = 0.0
    b = Af @ (V * notfree[:, None])  # Σ of the fixed neighbours' positions
    Aff = Af[:, free]
    L = (sp.diags(np.diff(indptr)[free].astype(np.float64)) - Aff).tocsr()  # (D - A) on the free vertices
    reach = (Af @ notfree) > 0
    A = Aff
    from scipy.sparse.csgraph import connected_components

    ncomp, lab = connected_components(A, directed=False)
    ok = np.zeros(ncomp, dtype=bool)
    ok[lab[reach]] = True
    keep = ok[lab]
    if not keep.all():  # components with no fixed neighbour cannot be solved: they stay put
        idx = np.flatnonzero(keep)
        L = L[idx][:, idx]
        b = b[idx]
    else:
        idx = np.arange(free.size)
    if idx.size:
        if solver == "cg":
            x0 = V[free[idx]]
            Minv = sp.diags(1.0 / L.diagonal())
            X = np.empty_like(x0)
            for d in range(3):
                X[:, d], _ = spla.cg(L, b[:, d], x0=x0[:, d], rtol=rtol, atol=0.0, M=Minv, maxiter=20 * idx.size)
        elif solver == "direct":
            try:
                X = spla.splu(L.tocsc()).solve(b)
            except RuntimeError as e:  # singular despite the checks (should not happen)
                raise BadInput(f"smoothing the mesh part failed: {e}") from None
        else:
            raise BadInput(f"smooth_part: solver must be 'direct' or 'cg', got {solver!r}")
        out[free_local[idx]] = X
    return out


@numba.njit(cache=True)
def _relax(V, indptr, indices, free, iterations, lam):
    X = V.copy()
    nxt = np.empty((free.shape[0], 3))
    for _ in range(iterations):
        for a in range(free.shape[0]):
            v = free[a]
            lo, hi = indptr[v], indptr[v + 1]
            for d in range(3):
                s = 0.0
                for k in range(lo, hi):
                    s += X[indices[k], d]
                nxt[a, d] = X[v, d] + lam * (s / max(hi - lo, 1) - X[v, d])
        for a in range(free.shape[0]):
            for d in range(3):
                X[free[a], d] = nxt[a, d]
    return X


@numba.njit(cache=True)
def _grow(V, indptr, indices, seed, centre, axes, half):
    n = V.shape[0]
    inside = np.zeros(n, dtype=np.bool_)
    seen = np.zeros(n, dtype=np.bool_)
    queue = np.empty(n, dtype=np.int64)
    queue[0] = seed
    seen[seed] = True
    head, tail = 0, 1
    while head < tail:
        v = queue[head]
        head += 1
        ok = True
        for a in range(3):
            s = 0.0
            for d in range(3):
                s += (V[v, d] - centre[d]) * axes[a, d]
            if abs(s) > half[a]:
                ok = False
                break
        if not ok and v != seed:
            continue
        inside[v] = True
        for k in range(indptr[v], indptr[v + 1]):
            u = indices[k]
            if not seen[u]:
                seen[u] = True
                queue[tail] = u
                tail += 1
    return inside


def grow_part(V, indptr, indices, seed: int, centre, axes, half_extents) -> np.ndarray:
    """Π of Eq. 4.24: dilate ``{seed}`` while the new vertices lie inside the oriented box.

    Parameters
    ----------
    seed : int, n0
    centre : (3,), axes : (3, 3) rows = box axes (orthonormal), half_extents : (3,)

    Returns
    -------
    (n,) bool mask, connected, containing the seed.
    """
    return _grow(
        np.ascontiguousarray(V, dtype=np.float64),
        indptr,
        indices,
        int(seed),
        np.asarray(centre, dtype=np.float64),
        np.ascontiguousarray(axes, dtype=np.float64),
        np.asarray(half_extents, dtype=np.float64),
    )


@numba.njit(cache=True)
def _raster_uv(UV, Hn, F, A, R, lo, step):
    C = A.shape[1]
    tex = np.zeros((R, R, C), dtype=np.float64)
    zb = np.full((R, R), -np.inf)
    cover = np.zeros((R, R), dtype=np.bool_)
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        x0 = (UV[a, 0] - lo[0]) / step - 0.5
        y0 = (UV[a, 1] - lo[1]) / step - 0.5
        x1 = (UV[b, 0] - lo[0]) / step - 0.5
        y1 = (UV[b, 1] - lo[1]) / step - 0.5
        x2 = (UV[c, 0] - lo[0]) / step - 0.5
        y2 = (UV[c, 1] - lo[1]) / step - 0.5
        den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        if abs(den) < 1e-14:
            continue
        i0 = max(int(np.ceil(min(y0, y1, y2))), 0)
        i1 = min(int(np.floor(max(y0, y1, y2))), R - 1)
        j0 = max(int(np.ceil(min(x0, x1, x2))), 0)
        j1 = min(int(np.floor(max(x0, x1, x2))), R - 1)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                w0 = ((y1 - y2) * (j - x2) + (x2 - x1) * (i - y2)) / den
                w1 = ((y2 - y0) * (j - x2) + (x0 - x2) * (i - y2)) / den
                w2 = 1.0 - w0 - w1
                if w0 < -1e-9 or w1 < -1e-9 or w2 < -1e-9:
                    continue
                h = w0 * Hn[a] + w1 * Hn[b] + w2 * Hn[c]
                if h <= zb[i, j]:
                    continue
                zb[i, j] = h
                cover[i, j] = True
                for k in range(C):
                    tex[i, j, k] = w0 * A[a, k] + w1 * A[b, k] + w2 * A[c, k]
    return tex, cover


def rasterise_uv(UV: np.ndarray, height: np.ndarray, F: np.ndarray, attrs: np.ndarray, size: int, lo, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise per-vertex attributes over a uv triangulation into a ``size x size`` texture.

    Texel ``(i, j)`` has its centre at ``uv = lo + (j + 0.5, i + 0.5) step``; values are linearly
    interpolated in each triangle; where triangles overlap in uv, the one highest along ``height``
    wins (a z-buffer, as the thesis's off-screen rasterisation would do).

    Returns
    -------
    texture : (size, size, C) float64, coverage : (size, size) bool
    """
    return _raster_uv(
        np.ascontiguousarray(UV, dtype=np.float64),
        np.ascontiguousarray(height, dtype=np.float64),
        np.ascontiguousarray(F, dtype=np.int64),
        np.ascontiguousarray(attrs, dtype=np.float64),
        int(size),
        np.asarray(lo, dtype=np.float64),
        float(step),
    )


def sample_bilinear(tex: np.ndarray, uv: np.ndarray, lo, step: float) -> np.ndarray:
    """Bilinear lookup of a ``(R, R, C)`` texture at points ``uv`` (k, 2); zero outside the texture."""
    R = tex.shape[0]
    flat = np.ascontiguousarray(tex).reshape(R * R, tex.shape[2])
    x = (uv[:, 0] - lo[0]) / step - 0.5
    y = (uv[:, 1] - lo[1]) / step - 0.5
    j0 = np.floor(x).astype(np.int64)
    i0 = np.floor(y).astype(np.int64)
    fx = x - j0
    fy = y - i0
    out = np.zeros((len(uv), tex.shape[2]))
    for di, wy in ((0, 1 - fy), (1, fy)):
        for dj, wx in ((0, 1 - fx), (1, fx)):
            i, j = i0 + di, j0 + dj
            ok = (i >= 0) & (i < R) & (j >= 0) & (j < R)
            w = np.where(ok, wx * wy, 0.0)  # texels outside the texture weigh nothing
            out += w[:, None] * np.take(flat, np.where(ok, i * R + j, 0), axis=0)  # np.take: a flat gather, fast
    return out


def texture_reach(mask: np.ndarray, uv: np.ndarray, lo, step: float) -> np.ndarray:
    """Faces whose (u, v) bounding box reaches a covered texel through :func:`sample_bilinear`.

    Parameters
    ----------
    mask : (R, R) bool, covered texels (texel ``(i, j)`` centred at ``lo + (j + 0.5, i + 0.5) step``)
    uv : (k, 3, 2) float, texture-plane coordinates of each face's corners, length units
    lo : (2,), step : float, the texture's corner and texel size, length units

    Returns
    -------
    (k,) bool. A face's box holds the texels any bilinear lookup inside it reads, so a face reported
    False reads only uncovered texels (zero displacement) wherever it is sampled. A summed-area
    table makes each test O(1).
    """
    R = mask.shape[0]
    uv = np.asarray(uv, dtype=np.float64)
    if len(uv) == 0 or not mask.any():
        return np.zeros(len(uv), dtype=bool)
    S = np.zeros((R + 1, R + 1), dtype=np.int64)
    S[1:, 1:] = np.asarray(mask, dtype=np.int64).cumsum(axis=0).cumsum(axis=1)
    x = (uv[..., 0] - lo[0]) / step - 0.5
    y = (uv[..., 1] - lo[1]) / step - 0.5
    j0, j1 = np.floor(x.min(axis=1)), np.floor(x.max(axis=1)) + 1  # bilinear reads floor(x) and floor(x) + 1
    i0, i1 = np.floor(y.min(axis=1)), np.floor(y.max(axis=1)) + 1
    inside = (j1 >= 0) & (j0 <= R - 1) & (i1 >= 0) & (i0 <= R - 1)
    j0, j1, i0, i1 = (np.clip(a, 0, R - 1).astype(np.int64) for a in (j0, j1, i0, i1))
    count = S[i1 + 1, j1 + 1] - S[i0, j1 + 1] - S[i1 + 1, j0] + S[i0, j0]
    return inside & (count > 0)


def rotate_between(a: np.ndarray, b: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate each ``v[i]`` by the minimal rotation taking direction ``a[i]`` to ``b[i]`` (Rodrigues).

    Rows where ``a`` or ``b`` is zero are left unrotated; opposite directions turn by a half turn
    about an axis perpendicular to ``a``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    na = np.sqrt(np.einsum("ij,ij->i", a, a))
    nb = np.sqrt(np.einsum("ij,ij->i", b, b))
    ok = (na > 1e-12) & (nb > 1e-12)
    out = v.copy()
    if not ok.any():
        return out
    au = a / np.where(ok, na, 1.0)[:, None]
    bu = b / np.where(ok, nb, 1.0)[:, None]
    c = np.einsum("ij,ij->i", au, bu)
    far = ok & (c > -0.99)  # R v = v + w x v + w x (w x v) / (1 + c), w = a x b: exact, stable away from a = -b
    w = np.cross(au, bu)
    wv = np.cross(w, v)
    rv = v + wv + np.cross(w, wv) / np.where(far, 1.0 + c, 1.0)[:, None]
    out[far] = rv[far]
    near = ok & ~far
    if near.any():  # nearly opposite: the quaternion construction handles the half turn
        from smartshapes.core.transforms import rotation_between

        R = rotation_between(au[near], bu[near])
        out[near] = np.einsum("kij,kj->ki", R, v[near])
    return out
