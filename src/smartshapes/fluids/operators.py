"""Per-frame mesh operators of the fluids tool, as fused numba kernels (thesis 4.3.3.2-4.3.3.3).

Detection runs on every frame of a liquid animation, and its sliders (beta, gamma) must react in
tens of milliseconds on 40k-vertex frames, so the operators :mod:`smartshapes.core.mesh` builds
as sparse matrices are fused here into single passes over the faces:

- :func:`frame_geometry`: area-weighted vertex normals, the mixed Voronoi mass and ``L @ pos`` with
  the cotangent ``L`` in one loop over the faces; the same numbers as ``core.mesh`` (tested), with
  the same treatment of degenerate faces (``core.mesh.DEGENERATE_RTOL``: a zero-area face adds no
  cotangent weight and no mass; a vertex of zero mass gets ``Δ = 0``).
- :func:`vertex_neighbours`: the vertex adjacency (Eq. 4.11) as CSR arrays ``(indptr, indices)``,
  each row sorted and without duplicates or self loops, plus the number of valid faces per vertex.
- :func:`umbrella_diffusion`: ``beta`` steps of ``x <- x - lam * (x - mean of the 1-ring)``.
- :func:`region_components`: connected components of a vertex set (Eq. 4.21, breadth-first).
- :func:`component_stats`: centre of mass, area, closedness and volume of each component.

Every kernel takes plain arrays (``V`` (n, 3) float64, ``F`` (m, 3) int64) and is compiled with
``cache=True``; the first call in a fresh environment compiles (a few seconds), later processes
load the cache.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp

from smartshapes.core.mesh import DEGENERATE_RTOL

__all__ = [
    "frame_geometry",
    "vertex_neighbours",
    "adjacency_matrix",
    "mesh_boundary_vertices",
    "umbrella_diffusion",
    "region_components",
    "component_stats",
]


@numba.njit(cache=True)
def _frame_geometry(V, F, rtol):
    n = V.shape[0]
    N = np.zeros((n, 3))
    LV = np.zeros((n, 3))
    mass = np.zeros(n)
    E = np.empty((3, 3))
    cot = np.empty(3)
    l2 = np.empty(3)
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        idx = (a, b, c)
        # edge opposite corner k runs from corner k+1 to corner k+2
        for k in range(3):
            i = idx[(k + 1) % 3]
            j = idx[(k + 2) % 3]
            for d in range(3):
                E[k, d] = V[j, d] - V[i, d]
        cx = E[0, 1] * E[1, 2] - E[0, 2] * E[1, 1]
        cy = E[0, 2] * E[1, 0] - E[0, 0] * E[1, 2]
        cz = E[0, 0] * E[1, 1] - E[0, 1] * E[1, 0]
        # face normal (v1 - v0) x (v2 - v0) equals E0 x E1 up to sign: E0 = v2 - v1, E1 = v0 - v2
        # (v1-v0) x (v2-v0) = E0 x E1 (cyclic identity), so this is twice the area times the normal
        for k in range(3):
            v = idx[k]
            N[v, 0] += cx
            N[v, 1] += cy
            N[v, 2] += cz
        dbl = np.sqrt(cx * cx + cy * cy + cz * cz)
        lmax = 0.0
        for k in range(3):
            l2[k] = E[k, 0] * E[k, 0] + E[k, 1] * E[k, 1] + E[k, 2] * E[k, 2]
            if l2[k] > lmax:
                lmax = l2[k]
        if dbl <= rtol * lmax or a == b or b == c or a == c:
            continue
        obtuse = False
        for k in range(3):
            # at corner k the two edges leaving it are -E[k+1] and E[k+2]
            p = (k + 1) % 3
            q = (k + 2) % 3
            dot = -(E[p, 0] * E[q, 0] + E[p, 1] * E[q, 1] + E[p, 2] * E[q, 2])
            cot[k] = dot / dbl
            if cot[k] < 0.0:
                obtuse = True
        area = 0.5 * dbl
        for k in range(3):
            i = idx[(k + 1) % 3]
            j = idx[(k + 2) % 3]
            w = 0.5 * cot[k]
            for d in range(3):
                diff = V[j, d] - V[i, d]
                LV[i, d] += w * diff
                LV[j, d] -= w * diff
            v = idx[k]
            if obtuse:
                mass[v] += area / 2.0 if cot[k] < 0.0 else area / 4.0
            else:
                p = (k + 1) % 3
                q = (k + 2) % 3
                mass[v] += (l2[p] * cot[p] + l2[q] * cot[q]) / 8.0
    tiny = 2.2250738585072014e-308
    for v in range(n):
        s = np.sqrt(N[v, 0] ** 2 + N[v, 1] ** 2 + N[v, 2] ** 2)
        if s > tiny:
            for d in range(3):
                N[v, d] /= s
        else:
            for d in range(3):
                N[v, d] = 0.0
    return N, mass, LV


def frame_geometry(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex normals, Voronoi mass and cotangent ``L @ pos`` of one frame, in one pass.

    Parameters
    ----------
    V : (n, 3) float array, positions (metres for the fluid data)
    F : (m, 3) int array, counter-clockwise seen from outside

    Returns
    -------
    normals : (n, 3) float64, unit area-weighted outward normals (zero where undefined)
    mass : (n,) float64, mixed Voronoi area per vertex, unit² (Meyer et al. 2003)
    LV : (n, 3) float64, ``L @ V`` with the cotangent Laplacian (``Δpos = LV / mass``), unit
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    return _frame_geometry(V, F, DEGENERATE_RTOL)


@numba.njit(cache=True)
def _neighbours(F, n):
    deg = np.zeros(n + 1, dtype=np.int64)
    nface = np.zeros(n, dtype=np.int64)
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        if a == b or b == c or a == c:
            continue
        nface[a] += 1
        nface[b] += 1
        nface[c] += 1
        deg[a + 1] += 2
        deg[b + 1] += 2
        deg[c + 1] += 2
    ptr = np.cumsum(deg)
    fill = ptr[:-1].copy()
    raw = np.empty(ptr[-1], dtype=np.int64)
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        if a == b or b == c or a == c:
            continue
        raw[fill[a]] = b
        raw[fill[a] + 1] = c
        fill[a] += 2
        raw[fill[b]] = c
        raw[fill[b] + 1] = a
        fill[b] += 2
        raw[fill[c]] = a
        raw[fill[c] + 1] = b
        fill[c] += 2
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(ptr[-1], dtype=np.int64)
    out = 0
    for v in range(n):
        lo, hi = ptr[v], ptr[v + 1]
        for i in range(lo + 1, hi):  # insertion sort: rows hold about 12 entries
            x = raw[i]
            j = i - 1
            while j >= lo and raw[j] > x:
                raw[j + 1] = raw[j]
                j -= 1
            raw[j + 1] = x
        last = -1
        for i in range(lo, hi):
            x = raw[i]
            if x != last:
                indices[out] = x
                out += 1
                last = x
        indptr[v + 1] = out
    return indptr, indices[:out].copy(), nface


def vertex_neighbours(F: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertex adjacency of Eq. 4.11 as CSR arrays, and the number of faces around each vertex.

    Parameters
    ----------
    F : (m, 3) int array
    n : int
        Number of vertices.

    Returns
    -------
    indptr : (n + 1,) int64
    indices : (nnz,) int64, neighbours of ``v`` are ``indices[indptr[v]:indptr[v + 1]]`` (sorted,
        distinct, without ``v``)
    face_count : (n,) int64, faces with three distinct vertices around each vertex
    """
    return _neighbours(np.ascontiguousarray(F, dtype=np.int64), int(n))


def adjacency_matrix(indptr: np.ndarray, indices: np.ndarray) -> sp.csr_matrix:
    """The boolean ``scipy.sparse`` adjacency of CSR arrays (for :mod:`smartshapes.core.morphology`)."""
    n = len(indptr) - 1
    return sp.csr_matrix((np.ones(len(indices), dtype=bool), indices, indptr), shape=(n, n))


def mesh_boundary_vertices(indptr: np.ndarray, face_count: np.ndarray) -> np.ndarray:
    """Vertices on the mesh's own boundary (or non-manifold): their fan of faces is not closed.

    Around an interior manifold vertex the faces and the neighbours alternate in one closed cycle, so
    there are as many faces as neighbours; on a boundary there is one neighbour more. Isolated
    vertices (no face) are not boundary vertices.

    Returns
    -------
    (n,) bool ndarray.
    """
    degree = np.diff(indptr)
    return (degree != face_count) & (degree > 0)


@numba.njit(cache=True)
def _diffuse(indptr, indices, x, beta, lam):
    n = x.shape[0]
    cur = x.copy()
    nxt = np.empty(n)
    for _ in range(beta):
        for v in range(n):
            a, b = indptr[v], indptr[v + 1]
            if b == a:
                nxt[v] = cur[v]
                continue
            s = 0.0
            for k in range(a, b):
                s += cur[indices[k]]
            mean = s / (b - a)
            nxt[v] = cur[v] - lam * (cur[v] - mean)  # Eq. 4.19 with the positive umbrella operator
        cur, nxt = nxt, cur
    return cur


def umbrella_diffusion(indptr: np.ndarray, indices: np.ndarray, x: np.ndarray, beta: int, lam: float = 1.0) -> np.ndarray:
    """``beta`` iterations of Laplacian diffusion, Eq. 4.19, read as smoothing.

    ``x_{i+1}(v) = x_i(v) - lam * Δ̃x_i(v)`` with ``Δ̃x(v) = x(v) - mean_{u in ring(v)} x(u)``, the
    *positive* normalised umbrella operator: with ``lam = 1`` each iteration replaces a value by the
    mean of its neighbours (the reading the thesis's "decrease the spatial frequency" needs; with
    the negative semi-definite Laplace-Beltrami of ``core.mesh`` the literal ``curv - λΔcurv``
    would sharpen). Stable for ``0 < lam <= 1``; constant fields are fixed points.

    Parameters
    ----------
    indptr, indices : CSR adjacency (:func:`vertex_neighbours`)
    x : (n,) float array
    beta : int >= 0
    lam : float in (0, 1]

    Returns
    -------
    (n,) float64 ndarray (a new array).
    """
    return _diffuse(indptr, indices, np.ascontiguousarray(x, dtype=np.float64), int(beta), float(lam))


@numba.njit(cache=True)
def _components(indptr, indices, mask):
    n = mask.shape[0]
    labels = np.full(n, -1, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    count = 0
    for s in range(n):
        if not mask[s] or labels[s] >= 0:
            continue
        labels[s] = count
        head = 0
        tail = 1
        queue[0] = s
        while head < tail:
            v = queue[head]
            head += 1
            for k in range(indptr[v], indptr[v + 1]):
                u = indices[k]
                if mask[u] and labels[u] < 0:
                    labels[u] = count
                    queue[tail] = u
                    tail += 1
        count += 1
    return count, labels


def region_components(indptr: np.ndarray, indices: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of a mesh part ``R`` (Eq. 4.21), by breadth-first search.

    Components are numbered in the order of their smallest vertex index.

    Returns
    -------
    count : int
    labels : (n,) int64, component of each vertex of R, -1 outside R
    """
    count, labels = _components(indptr, indices, np.ascontiguousarray(mask, dtype=np.bool_))
    return int(count), labels


@numba.njit(cache=True)
def _stats(V, F, labels, k, open_vertex):
    area = np.zeros(k)
    cen = np.zeros((k, 3))
    vol = np.zeros(k)
    nvert = np.zeros(k, dtype=np.int64)
    vsum = np.zeros((k, 3))
    is_open = np.zeros(k, dtype=np.bool_)
    ref = np.full((k, 3), np.nan)
    for v in range(V.shape[0]):
        c = labels[v]
        if c < 0:
            continue
        if nvert[c] == 0:
            for d in range(3):
                ref[c, d] = V[v, d]
        nvert[c] += 1
        for d in range(3):
            vsum[c, d] += V[v, d]
        if open_vertex[v]:
            is_open[c] = True
    for f in range(F.shape[0]):
        a, b, c3 = F[f, 0], F[f, 1], F[f, 2]
        c = labels[a]
        if c < 0 or labels[b] != c or labels[c3] != c:
            continue
        p0 = V[a] - ref[c]
        p1 = V[b] - ref[c]
        p2 = V[c3] - ref[c]
        e1 = p1 - p0
        e2 = p2 - p0
        cx = e1[1] * e2[2] - e1[2] * e2[1]
        cy = e1[2] * e2[0] - e1[0] * e2[2]
        cz = e1[0] * e2[1] - e1[1] * e2[0]
        ar = 0.5 * np.sqrt(cx * cx + cy * cy + cz * cz)
        area[c] += ar
        for d in range(3):
            cen[c, d] += ar * (V[a, d] + V[b, d] + V[c3, d]) / 3.0
        vol[c] += (p0[0] * (p1[1] * p2[2] - p1[2] * p2[1]) + p0[1] * (p1[2] * p2[0] - p1[0] * p2[2]) + p0[2] * (p1[0] * p2[1] - p1[1] * p2[0])) / 6.0
    for c in range(k):
        if area[c] > 0.0:
            for d in range(3):
                cen[c, d] /= area[c]
        else:
            for d in range(3):
                cen[c, d] = vsum[c, d] / max(nvert[c], 1)
    return cen, area, vol, ~is_open, nvert


def component_stats(
    V: np.ndarray, F: np.ndarray, labels: np.ndarray, count: int, border: np.ndarray, mesh_boundary: np.ndarray
) -> dict[str, np.ndarray]:
    """Centre of mass, area, closedness and volume of each component of a mesh part.

    The surface of a component is the set of faces whose three vertices belong to it. It is
    *closed* when no vertex of the component lies on the part's border ∂R (Eq. 4.10: all its
    neighbours are in R, so all its faces are in the surface) or on the mesh's own boundary: on a
    manifold mesh this is exactly "the surface has no boundary edge".

    Parameters
    ----------
    V, F : the frame
    labels : (n,) int, component per vertex, -1 outside (:func:`region_components`)
    count : int, number of components
    border : (n,) bool, ∂R (:func:`smartshapes.core.morphology.border`)
    mesh_boundary : (n,) bool (:func:`mesh_boundary_vertices`)

    Returns
    -------
    dict of (count,) arrays: ``centroid`` (count, 3) area-weighted mean of face centroids (vertex
    mean when the surface is empty), ``area`` (unit²), ``closed`` (bool), ``volume`` (unit³, NaN
    where not closed), ``n_vertices`` (int).
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    open_vertex = np.ascontiguousarray(np.asarray(border, dtype=bool) | np.asarray(mesh_boundary, dtype=bool))
    cen, area, vol, closed, nvert = _stats(V, F, np.ascontiguousarray(labels, dtype=np.int64), int(count), open_vertex)
    vol = np.where(closed, vol, np.nan)
    return {"centroid": cen, "area": area, "closed": closed, "volume": vol, "n_vertices": nvert}
