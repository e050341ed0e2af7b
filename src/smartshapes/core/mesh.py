"""Triangle-mesh operators shared by every tool: adjacency, Laplacians, normals, components, volumes.

Operators are pure functions on arrays, named after the mathematics (libigl style):

- ``V`` : (n, 3) float array of vertex positions (any length unit; areas come out in unit², volumes
  in unit³, curvatures in unit⁻¹).
- ``F`` : (m, 3) int array of 0-based vertex indices, counter-clockwise seen from outside, so that
  face normals ``(v1 - v0) x (v2 - v0)`` point outwards and closed meshes have positive volume.

:class:`SurfaceMesh` wraps one ``(V, F)`` pair and caches the derived data (adjacency, Laplacians,
mass matrix, normals); setting ``.vertices`` drops the geometric caches and keeps the topological
ones. ``trimesh.Trimesh`` is the type at the API boundary (:meth:`SurfaceMesh.from_trimesh`).

Sign conventions (the fluids tool relies on them)
-------------------------------------------------
- ``uniform_laplacian`` is ``L = A - D``: ``(L @ x)[i] = sum_j (x_j - x_i)`` over the neighbours j of i.
- ``cotangent_laplacian`` is ``L_ij = (cot a_ij + cot b_ij) / 2`` off the diagonal and ``L_ii = -sum_j
  L_ij``: symmetric, negative semi-definite, rows summing to 0 (the same sign as ``A - D``).
- ``laplace_beltrami(V, F, X) = M^-1 L X`` is the thesis's Δ (section 4.3.3). On positions it gives the
  mean curvature normal: ``Δpos = -2 H n`` with ``n`` the **outward** unit normal and ``H`` the mean
  curvature, **positive on convex parts** (a sphere of radius r has ``H = 1/r``).
- Hence the thesis's curvature ``curv = norm · Δpos`` (Eq. 4.18) equals ``-2 H``: it is **negative on
  convex crests** (a sphere of radius r gives ``curv = -2/r``) and positive in concave troughs.

Degenerate geometry (real liquid meshes have zero-area faces and zero-length edges): a face whose
double area is at most ``DEGENERATE_RTOL`` times its longest squared edge is treated as a zero-area
face. It adds nothing to the cotangent Laplacian, the mass matrix or the vertex normals, so no NaN or
inf is ever produced; vertices with zero mass get ``Δ = 0``; vertices with no valid face get a zero
normal.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from smartshapes.errors import BadInput

__all__ = [
    "DEGENERATE_RTOL",
    "as_vertices",
    "as_faces",
    "vertex_mask",
    "inverse_map",
    "edges_unique",
    "vertex_adjacency",
    "face_areas",
    "face_normals",
    "surface_area",
    "vertex_normals",
    "uniform_laplacian",
    "cotangent_laplacian",
    "mass_matrix",
    "laplace_beltrami",
    "mean_curvature_normal",
    "mean_curvature",
    "vertex_components",
    "ray_triangle_hit",
    "face_components",
    "signed_volume",
    "component_volumes",
    "boundary_edges",
    "boundary_vertices",
    "is_closed",
    "SubMesh",
    "submesh",
    "smooth_laplacian",
    "SurfaceMesh",
]

#: A face whose double area is at most this fraction of its longest squared edge counts as zero-area.
DEGENERATE_RTOL = 1e-10

# corner c of a face is opposite the edge (NEXT[c], PREV[c])
_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


# --- validation ---------------------------------------------------------------------------------
def as_vertices(V, *, name: str = "vertices") -> np.ndarray:
    """Check and convert vertex positions to a (n, 3) float64 array.

    Parameters
    ----------
    V : array_like, shape (n, 3)
        Vertex positions; must be finite.
    name : str
        How the array is called in error messages.

    Returns
    -------
    (n, 3) float64 ndarray (the input itself when it already is one).

    Raises
    ------
    BadInput
        On a wrong shape, a non-numeric array or NaN/inf values.
    """
    try:
        V = np.asarray(V, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise BadInput(f"{name}: expected an (n, 3) array of numbers, could not convert it ({exc})") from None
    if V.ndim != 2 or V.shape[1] != 3:
        raise BadInput(f"{name}: expected an (n, 3) array of vertex positions, got shape {V.shape}")
    if not np.all(np.isfinite(V)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(V), axis=1))[0])
        raise BadInput(f"{name}: vertex {bad} has a NaN or infinite coordinate; remove or repair it")
    return V


def as_faces(F, n_vertices: int | None = None, *, name: str = "faces") -> np.ndarray:
    """Check and convert a face array to (m, 3) int64 with indices in ``[0, n_vertices)``.

    Parameters
    ----------
    F : array_like, shape (m, 3)
        0-based vertex indices of triangles.
    n_vertices : int, optional
        Number of vertices the faces index into; when given, every index must be below it.
    name : str
        How the array is called in error messages.

    Returns
    -------
    (m, 3) int64 ndarray.

    Raises
    ------
    BadInput
        On a wrong shape, non-integer values or an out-of-range index.
    """
    arr = np.asarray(F)
    if arr.size == 0:
        arr = arr.reshape(0, 3) if arr.ndim < 2 or arr.shape[-1] in (0, 3) else arr
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise BadInput(f"{name}: expected an (m, 3) array of triangle vertex indices, got shape {arr.shape}")
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
            pass  # integral floats (e.g. read from a text file) are accepted
        elif arr.size:
            raise BadInput(f"{name}: face indices must be integers, got dtype {arr.dtype}")
    arr = arr.astype(np.int64, copy=False)
    if arr.size:
        lo, hi = int(arr.min()), int(arr.max())
        if lo < 0:
            raise BadInput(f"{name}: face {int(np.argmin(arr.min(axis=1)))} has a negative vertex index ({lo})")
        if n_vertices is not None and hi >= n_vertices:
            raise BadInput(
                f"{name}: face {int(np.argmax(arr.max(axis=1)))} references vertex {hi}, but there are only "
                f"{n_vertices} vertices (valid indices 0..{n_vertices - 1})"
            )
    return arr


def _n_from(F: np.ndarray, n_vertices: int | None) -> int:
    if n_vertices is None:
        return int(F.max()) + 1 if F.size else 0
    n = int(n_vertices)
    if n < 0:
        raise BadInput(f"n_vertices must be >= 0, got {n_vertices}")
    return n


def _mesh(V, F) -> tuple[np.ndarray, np.ndarray]:
    V = as_vertices(V)
    return V, as_faces(F, len(V))


def vertex_mask(selection, n_vertices: int, *, name: str = "vertex selection") -> np.ndarray:
    """A vertex set as a boolean mask, from a mask or an array of vertex indices.

    Parameters
    ----------
    selection : (n,) bool array_like, or (k,) int array_like
        Either a mask over all vertices or the indices of the selected vertices (duplicates allowed,
        negative indices are rejected).
    n_vertices : int
        Number of vertices of the mesh.

    Returns
    -------
    (n,) bool ndarray (a new array).

    Examples
    --------
    >>> vertex_mask([0, 2], 4)
    array([ True, False,  True, False])
    """
    sel = np.asarray(selection)
    if sel.dtype == bool:
        if sel.shape != (n_vertices,):
            raise BadInput(f"{name}: a boolean mask must have one entry per vertex ({n_vertices}), got shape {sel.shape}")
        return sel.copy()
    if sel.size == 0:
        return np.zeros(n_vertices, dtype=bool)
    if sel.dtype.kind not in "iu" or sel.ndim != 1:
        raise BadInput(
            f"{name}: expected a boolean mask of length {n_vertices} or a 1-D array of vertex indices, got dtype {sel.dtype} and shape {sel.shape}"
        )
    if sel.min() < 0 or sel.max() >= n_vertices:
        raise BadInput(f"{name}: vertex indices must lie in 0..{n_vertices - 1}, got {int(sel.min())}..{int(sel.max())}")
    mask = np.zeros(n_vertices, dtype=bool)
    mask[sel] = True
    return mask


def inverse_map(new_to_old, n_old: int) -> np.ndarray:
    """Invert an index map: ``old_to_new[new_to_old[i]] = i``, and -1 for old indices not kept.

    Parameters
    ----------
    new_to_old : (k,) int array_like
        Distinct old indices, e.g. ``vertex_map`` or ``face_map`` returned by :func:`submesh`.
    n_old : int
        Number of old elements.

    Returns
    -------
    (n_old,) int64 ndarray.
    """
    new_to_old = np.asarray(new_to_old, dtype=np.int64)
    out = np.full(int(n_old), -1, dtype=np.int64)
    out[new_to_old] = np.arange(len(new_to_old))
    return out


# --- edges and adjacency ------------------------------------------------------------------------
def _directed_edges(F: np.ndarray) -> np.ndarray:
    """(3m, 2) directed edges (v_c, v_next(c)) of every face, face-major order."""
    return np.stack([F, F[:, _NEXT]], axis=2).reshape(-1, 2)


def _edge_keys(E: np.ndarray, n: int) -> np.ndarray:
    lo = np.minimum(E[:, 0], E[:, 1])
    hi = np.maximum(E[:, 0], E[:, 1])
    return lo * np.int64(max(n, 1)) + hi


def edges_unique(F) -> np.ndarray:
    """Undirected edges of a triangle mesh, each once.

    Parameters
    ----------
    F : (m, 3) int array_like

    Returns
    -------
    (e, 2) int64 ndarray of ``(i, j)`` with ``i < j``, sorted lexicographically. Edges of faces with a
    repeated index (``i == j``) are left out.
    """
    F = as_faces(F)
    n = _n_from(F, None)
    E = _directed_edges(F)
    E = E[E[:, 0] != E[:, 1]]
    keys = np.unique(_edge_keys(E, n))
    return np.stack([keys // max(n, 1), keys % max(n, 1)], axis=1)


def vertex_adjacency(F, n_vertices: int | None = None) -> sp.csr_matrix:
    """Vertex adjacency matrix: ``A[i, j]`` is True when i and j share a face edge (thesis Eq. 4.11).

    Parameters
    ----------
    F : (m, 3) int array_like
    n_vertices : int, optional
        Matrix size; default ``F.max() + 1``. Vertices in no face have an empty row.

    Returns
    -------
    (n, n) bool ``scipy.sparse.csr_matrix``, symmetric, with no diagonal (a vertex is not its own
    neighbour here; the morphology operators add it back).
    """
    F = as_faces(F, n_vertices)
    n = _n_from(F, n_vertices)
    E = _directed_edges(F)
    E = E[E[:, 0] != E[:, 1]]
    rows = np.concatenate([E[:, 0], E[:, 1]])
    cols = np.concatenate([E[:, 1], E[:, 0]])
    A = sp.csr_matrix((np.ones(len(rows), dtype=bool), (rows, cols)), shape=(n, n))
    A.sum_duplicates()
    return A


# --- per-face geometry --------------------------------------------------------------------------
def _face_cross(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(m, 3) cross products (v1 - v0) x (v2 - v0): twice the area times the unit normal."""
    v0 = V[F[:, 0]]
    return np.cross(V[F[:, 1]] - v0, V[F[:, 2]] - v0)


def face_areas(V, F) -> np.ndarray:
    """Triangle areas.

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like

    Returns
    -------
    (m,) float64 ndarray, unit².
    """
    V, F = _mesh(V, F)
    return 0.5 * np.linalg.norm(_face_cross(V, F), axis=1)


def face_normals(V, F) -> np.ndarray:
    """Unit face normals ``(v1 - v0) x (v2 - v0)`` normalised; zero for zero-area faces.

    Returns
    -------
    (m, 3) float64 ndarray.
    """
    V, F = _mesh(V, F)
    c = _face_cross(V, F)
    norm = np.linalg.norm(c, axis=1, keepdims=True)
    return np.divide(c, norm, out=np.zeros_like(c), where=norm > 0)


def surface_area(V, F) -> float:
    """Total area of the mesh, unit².

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box(extents=(1, 2, 3))
    >>> round(surface_area(box.vertices, box.faces), 12)
    22.0
    """
    return float(face_areas(V, F).sum())


def _scatter_corners(F: np.ndarray, per_corner: np.ndarray, n: int) -> np.ndarray:
    """Sum per-corner values (m, 3[, k]) into vertices: returns (n[, k])."""
    idx = F.ravel()
    if per_corner.ndim == 2:
        return np.bincount(idx, weights=per_corner.ravel(), minlength=n)
    flat = per_corner.reshape(-1, per_corner.shape[-1])
    return np.stack([np.bincount(idx, weights=flat[:, k], minlength=n) for k in range(flat.shape[1])], axis=1)


def vertex_normals(V, F) -> np.ndarray:
    """Area-weighted unit vertex normals.

    Each vertex gets the sum of its faces' ``area * unit normal`` (zero-area faces weigh nothing),
    normalised. Vertices in no face, or whose weighted normals cancel, get the zero vector.

    Returns
    -------
    (n, 3) float64 ndarray.
    """
    V, F = _mesh(V, F)
    c = _face_cross(V, F)  # = 2 * area * unit normal
    N = _scatter_corners(F, np.repeat(c[:, None, :], 3, axis=1), len(V))
    norm = np.linalg.norm(N, axis=1, keepdims=True)
    tiny = np.finfo(np.float64).tiny
    return np.divide(N, norm, out=np.zeros_like(N), where=norm > tiny)


# --- Laplacians ---------------------------------------------------------------------------------
def uniform_laplacian(F, n_vertices: int | None = None) -> sp.csr_matrix:
    """Graph (umbrella) Laplacian ``L = A - D``.

    ``(L @ x)[i] = sum_j (x_j - x_i)`` over the neighbours j of vertex i: negative semi-definite, rows
    sum to 0, the same sign convention as :func:`cotangent_laplacian`.

    Parameters
    ----------
    F : (m, 3) int array_like
    n_vertices : int, optional

    Returns
    -------
    (n, n) float64 ``scipy.sparse.csr_matrix``.
    """
    A = vertex_adjacency(F, n_vertices).astype(np.float64)
    deg = np.asarray(A.sum(axis=1)).ravel()
    return (A - sp.diags(deg)).tocsr()


def _corner_cotangents(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cotangent of each corner angle, twice the face area and a degenerate-face flag.

    Returns ``cot`` (m, 3) with zeros on degenerate faces, ``dbl`` (m,) = 2 * area, and ``bad`` (m,).
    """
    P = V[F]  # (m, 3, 3)
    # edge opposite corner c runs from corner NEXT[c] to PREV[c]
    E = P[:, _PREV] - P[:, _NEXT]  # (m, 3, 3)
    dbl = np.linalg.norm(np.cross(E[:, 0], E[:, 1]), axis=1)
    l2max = np.einsum("mcd,mcd->mc", E, E).max(axis=1)
    bad = dbl <= DEGENERATE_RTOL * l2max
    # at corner c the two edges leaving it are -E[NEXT[c]] and E[PREV[c]]; cot = dot / |cross|
    dots = -np.einsum("mcd,mcd->mc", E[:, _NEXT], E[:, _PREV])
    safe = np.where(bad, 1.0, dbl)
    cot = np.where(bad[:, None], 0.0, dots / safe[:, None])
    return cot, dbl, bad


def cotangent_laplacian(V, F) -> sp.csr_matrix:
    """Cotangent Laplacian ``L_ij = (cot a_ij + cot b_ij) / 2``, ``L_ii = -sum_j L_ij``.

    a_ij, b_ij are the angles opposite edge ij in its two faces. ``L`` is symmetric, negative
    semi-definite (``x @ L @ x = -sum_faces area * |grad x|^2``) and its rows sum to 0. It is the
    stiffness matrix of linear finite elements, so ``L @ f = 0`` at interior vertices of a flat mesh
    for any linear function f (linear precision). Degenerate faces (see ``DEGENERATE_RTOL``) are
    dropped whole, which keeps the matrix negative semi-definite and free of NaN/inf.

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like

    Returns
    -------
    (n, n) float64 ``scipy.sparse.csr_matrix`` (dimensionless weights).
    """
    V, F = _mesh(V, F)
    n = len(V)
    cot, _, _ = _corner_cotangents(V, F)
    w = 0.5 * cot.ravel()
    i = F[:, _NEXT].ravel()
    j = F[:, _PREV].ravel()
    keep = (w != 0) & (i != j)
    i, j, w = i[keep], j[keep], w[keep]
    diag = -(np.bincount(i, weights=w, minlength=n) + np.bincount(j, weights=w, minlength=n))
    rows = np.concatenate([i, j, np.arange(n)])
    cols = np.concatenate([j, i, np.arange(n)])
    data = np.concatenate([w, w, diag])
    L = sp.csr_matrix((data, (rows, cols)), shape=(n, n))
    L.sum_duplicates()
    return L


def mass_matrix(V, F, *, kind: str = "voronoi") -> sp.csr_matrix:
    """Diagonal lumped mass matrix: the area each vertex stands for.

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like
    kind : {"voronoi", "barycentric"}
        ``"voronoi"``: the mixed Voronoi area of Meyer et al. 2003 (Voronoi area of each corner in
        non-obtuse triangles; in an obtuse triangle, half its area to the obtuse corner and a quarter to
        each other). ``"barycentric"``: a third of each face's area to each of its corners.

    Returns
    -------
    (n, n) float64 diagonal ``scipy.sparse.csr_matrix``, unit². Both kinds sum to the surface area;
    vertices in no (non-degenerate) face have mass 0.
    """
    V, F = _mesh(V, F)
    n = len(V)
    cot, dbl, bad = _corner_cotangents(V, F)
    area = np.where(bad, 0.0, 0.5 * dbl)
    if kind == "barycentric":
        corner = np.repeat(area[:, None] / 3.0, 3, axis=1)
    elif kind == "voronoi":
        P = V[F]
        E = P[:, _PREV] - P[:, _NEXT]
        l2 = np.einsum("mcd,mcd->mc", E, E)  # squared length of the edge opposite each corner
        # Voronoi area at corner c: (|e_next|^2 cot(next) + |e_prev|^2 cot(prev)) / 8, where e_k is the
        # edge opposite corner k (both e_next and e_prev touch corner c)
        vor = (l2[:, _NEXT] * cot[:, _NEXT] + l2[:, _PREV] * cot[:, _PREV]) / 8.0
        obtuse_corner = cot < 0  # angle > 90 degrees
        obtuse_face = obtuse_corner.any(axis=1)
        mixed = np.where(obtuse_corner, area[:, None] / 2.0, area[:, None] / 4.0)
        corner = np.where(obtuse_face[:, None], mixed, vor)  # type: ignore[index]  # an array (numpy's stubs allow a scalar)
        corner[bad] = 0.0
    else:
        raise BadInput(f"mass_matrix: kind must be 'voronoi' or 'barycentric', got {kind!r}")
    m = _scatter_corners(F, corner, n)
    return sp.diags(m).tocsr()


def laplace_beltrami(V, F, X, *, laplacian=None, mass=None) -> np.ndarray:
    """The discrete Laplace-Beltrami operator Δ applied to per-vertex values: ``M^-1 L X``.

    This is the thesis's ``Δ_A(n, X)`` (section 4.3.3, Eqs. 4.18-4.19) with the cotangent ``L`` and the
    mixed Voronoi ``M``. On positions, ``Δpos = -2 H n`` (see :func:`mean_curvature`). Vertices with
    zero mass get 0.

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like
    X : (n,) or (n, k) float array_like
        Values per vertex.
    laplacian, mass : sparse (n, n), optional
        Precomputed :func:`cotangent_laplacian` and :func:`mass_matrix` (what :class:`SurfaceMesh`
        passes from its cache).

    Returns
    -------
    ndarray with the shape of X, in X's unit per unit².
    """
    V, F = _mesh(V, F)
    n = len(V)
    X = np.asarray(X, dtype=np.float64)
    if X.shape[:1] != (n,) or X.ndim > 2:
        raise BadInput(f"laplace_beltrami: X must have shape (n,) or (n, k) with n = {n} vertices, got {X.shape}")
    L = cotangent_laplacian(V, F) if laplacian is None else laplacian
    m = (mass_matrix(V, F) if mass is None else mass).diagonal()
    inv = np.divide(1.0, m, out=np.zeros_like(m), where=m > 0)
    LX = L @ X
    return LX * (inv if X.ndim == 1 else inv[:, None])


def mean_curvature_normal(V, F, *, laplacian=None, mass=None) -> np.ndarray:
    """Mean curvature normal ``H n = -Δpos / 2`` per vertex.

    For a sphere of radius r it is ``n / r``: it points along the outward normal on convex parts.

    Returns
    -------
    (n, 3) float64 ndarray, unit⁻¹.
    """
    return -0.5 * laplace_beltrami(V, F, V, laplacian=laplacian, mass=mass)


def mean_curvature(V, F, *, normals=None, laplacian=None, mass=None) -> np.ndarray:
    """Signed mean curvature H per vertex, positive where the surface is convex (outward normals).

    ``H = -(n · Δpos) / 2`` with ``n`` the area-weighted outward vertex normal, so a sphere of radius
    r gives ``H = 1/r`` everywhere. The thesis's ``curv = norm · Δpos`` (Eq. 4.18) is ``-2 H``:
    negative on convex crests.

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like
    normals : (n, 3) float array_like, optional
        Unit normals to project on; default :func:`vertex_normals`.

    Returns
    -------
    (n,) float64 ndarray, unit⁻¹.

    Examples
    --------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere(3, radius=2.0)
    >>> H = mean_curvature(s.vertices, s.faces)
    >>> bool(abs(H.mean() - 0.5) < 0.01)
    True
    """
    V, F = _mesh(V, F)
    N = vertex_normals(V, F) if normals is None else np.asarray(normals, dtype=np.float64)
    if N.shape != V.shape:
        raise BadInput(f"mean_curvature: normals must have shape {V.shape}, got {N.shape}")
    lap = laplace_beltrami(V, F, V, laplacian=laplacian, mass=mass)
    return -0.5 * np.einsum("ij,ij->i", N, lap)


# --- components, volumes, boundaries ------------------------------------------------------------
def vertex_components(F, n_vertices: int | None = None) -> tuple[int, np.ndarray]:
    """Connected components of the vertex graph (vertices joined by face edges).

    Returns
    -------
    count : int
    labels : (n,) int32 ndarray in ``0..count-1``; a vertex in no face is a component of its own.
    """
    A = vertex_adjacency(F, n_vertices)
    count, labels = connected_components(A, directed=False)
    return int(count), labels


def face_components(F) -> tuple[int, np.ndarray]:
    """Connected components of faces, two faces being connected when they **share an edge**.

    Faces that only touch at a vertex (a "bowtie") are in different components; use
    :func:`vertex_components` for connectivity through vertices.

    Returns
    -------
    count : int
    labels : (m,) int32 ndarray in ``0..count-1``.
    """
    F = as_faces(F)
    m = len(F)
    if m == 0:
        return 0, np.zeros(0, dtype=np.int32)
    n = _n_from(F, None)
    E = _directed_edges(F)
    keys = _edge_keys(E, n)
    face_of = np.repeat(np.arange(m), 3)
    ok = E[:, 0] != E[:, 1]
    keys, face_of = keys[ok], face_of[ok]
    order = np.argsort(keys, kind="stable")
    ks, fs = keys[order], face_of[order]
    same = ks[1:] == ks[:-1]  # consecutive faces around the same edge are connected
    G = sp.csr_matrix((np.ones(int(same.sum()), dtype=bool), (fs[:-1][same], fs[1:][same])), shape=(m, m))
    count, labels = connected_components(G, directed=False)
    return int(count), labels


def _edge_use(F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per directed face edge: inverse index into unique undirected edges, and use counts.

    Returns ``E`` (3m, 2) directed edges, ``inv`` (3m,) and ``counts`` (e,).
    """
    n = _n_from(F, None)
    E = _directed_edges(F)
    _, inv, counts = np.unique(_edge_keys(E, n), return_inverse=True, return_counts=True)
    return E, inv, counts


def boundary_edges(F) -> np.ndarray:
    """Edges used by exactly one face, oriented as in that face.

    With counter-clockwise faces, the boundary loops run with the surface on their left.

    Returns
    -------
    (b, 2) int64 ndarray of directed edges, in face order.
    """
    F = as_faces(F)
    if len(F) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    E, inv, counts = _edge_use(F)
    return E[counts[inv] == 1]


def boundary_vertices(F, n_vertices: int | None = None) -> np.ndarray:
    """Mask of the vertices on a boundary edge (an edge used by exactly one face).

    Returns
    -------
    (n,) bool ndarray.
    """
    F = as_faces(F, n_vertices)
    n = _n_from(F, n_vertices)
    mask = np.zeros(n, dtype=bool)
    mask[boundary_edges(F).ravel()] = True
    return mask


def is_closed(F) -> bool:
    """True when every edge is shared by exactly two faces (watertight, edge-manifold).

    Orientation is not checked here (see :func:`component_volumes`). An empty mesh is not closed.
    """
    F = as_faces(F)
    if len(F) == 0:
        return False
    _, _, counts = _edge_use(F)
    return bool(np.all(counts == 2))


def _signed_volume(V: np.ndarray, F: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(m,) signed volumes of the tetrahedra (origin, v0, v1, v2)."""
    P = V[F] - origin
    return np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])) / 6.0


def signed_volume(V, F) -> float:
    """Volume enclosed by a closed, consistently oriented mesh (positive for outward normals), unit³.

    Sum of signed tetrahedra from the mean face corner (divergence theorem). Closedness is not checked:
    for an open mesh the number depends on that reference point. Use :func:`component_volumes` to get
    NaN on open components instead.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box(extents=(1, 2, 3))
    >>> round(signed_volume(box.vertices, box.faces), 12), round(signed_volume(box.vertices, box.faces[:, ::-1]), 12)
    (6.0, -6.0)
    """
    V, F = _mesh(V, F)
    if len(F) == 0:
        return 0.0
    origin = V[F].reshape(-1, 3).mean(axis=0)
    return float(_signed_volume(V, F, origin).sum())


def component_volumes(V, F, *, labels=None) -> np.ndarray:
    """Signed volume of each face component (:func:`face_components`), NaN where it is not closed.

    A component counts as closed when each of its edges is used by exactly two of its faces, in
    opposite directions (closed and consistently oriented); otherwise its volume is NaN.

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like
    labels : (m,) int array_like, optional
        Face component labels, default ``face_components(F)[1]``.

    Returns
    -------
    (count,) float64 ndarray, unit³, indexed by component label.
    """
    V, F = _mesh(V, F)
    if labels is None:
        _, labels = face_components(F)
    labels = np.asarray(labels, dtype=np.int64)
    if labels.shape != (len(F),):
        raise BadInput(f"component_volumes: labels must have one entry per face ({len(F)}), got {labels.shape}")
    k = int(labels.max()) + 1 if len(labels) else 0
    if k == 0:
        return np.zeros(0)
    # a reference point per component keeps the sum accurate far from the origin
    corner_lab = np.repeat(labels, 3)
    cnt = np.bincount(corner_lab, minlength=k).astype(np.float64)
    P = V[F].reshape(-1, 3)
    ref = np.stack([np.bincount(corner_lab, weights=P[:, d], minlength=k) for d in range(3)], axis=1)
    ref /= np.maximum(cnt, 1)[:, None]  # type: ignore[misc]  # float sums of weights (the stubs read bincount as int)
    Q = V[F] - ref[labels][:, None, :]
    tet = np.einsum("ij,ij->i", Q[:, 0], np.cross(Q[:, 1], Q[:, 2])) / 6.0
    vol = np.bincount(labels, weights=tet, minlength=k)
    # closed and oriented: every undirected edge twice, every directed edge once
    E, inv, counts = _edge_use(F)
    n = len(V)
    _, dinv, dcounts = np.unique(E[:, 0] * np.int64(max(n, 1)) + E[:, 1], return_inverse=True, return_counts=True)
    bad_edge = (counts[inv] != 2) | (dcounts[dinv] != 1) | (E[:, 0] == E[:, 1])
    open_comp = np.bincount(corner_lab[bad_edge], minlength=k) > 0
    vol[open_comp] = np.nan
    return vol


# --- sub-meshes and smoothing -------------------------------------------------------------------
class SubMesh(NamedTuple):
    """Result of :func:`submesh`; unpacks as ``V2, F2, vertex_map, face_map``."""

    vertices: np.ndarray  #: (k, 3) float64 positions of the kept vertices
    faces: np.ndarray  #: (m2, 3) int64 faces re-indexed into ``vertices``
    vertex_map: np.ndarray  #: (k,) int64, new vertex index -> old vertex index (increasing)
    face_map: np.ndarray  #: (m2,) int64, new face index -> old face index (increasing)


def submesh(V, F, vertex_ids) -> SubMesh:
    """Extract the part of a mesh spanned by a vertex set.

    Keeps every selected vertex (in increasing index order, so some may be isolated) and the faces
    whose three vertices are all selected. Use :func:`inverse_map` for the old -> new maps (-1 where
    dropped).

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like
    vertex_ids : (n,) bool mask or (k,) int indices

    Returns
    -------
    SubMesh(vertices, faces, vertex_map, face_map)

    Examples
    --------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere(2)
    >>> V2, F2, vmap, fmap = submesh(s.vertices, s.faces, s.vertices[:, 2] > 0)
    >>> bool((V2 == s.vertices[vmap]).all() and (vmap[F2] == s.faces[fmap]).all())
    True
    """
    V, F = _mesh(V, F)
    mask = vertex_mask(vertex_ids, len(V))
    vertex_map = np.flatnonzero(mask).astype(np.int64)
    old_to_new = inverse_map(vertex_map, len(V))
    face_map = np.flatnonzero(mask[F].all(axis=1)).astype(np.int64)
    return SubMesh(V[vertex_map], old_to_new[F[face_map]], vertex_map, face_map)


def smooth_laplacian(V, F, vertex_ids, *, iterations: int = 10, lam: float = 0.5, kind: str = "uniform") -> np.ndarray:
    """Explicit Laplacian smoothing of the selected vertices; all others stay exactly where they are.

    Each iteration applies ``x_i <- x_i + lam * (sum_j w_ij (x_j - x_i)) / sum_j w_ij`` to the selected
    vertices at once, as one sparse product ``X <- S @ X`` with ``S = I + lam * P W^-1 L`` (P keeps the
    selected rows). ``kind="uniform"`` uses ``w_ij = 1`` (umbrella operator); ``kind="cotangent"`` uses
    the cotangent weights of the *input* geometry, kept fixed over the iterations. Selected vertices
    whose weights sum to zero or less (no neighbours, only degenerate faces) do not move.

    Parameters
    ----------
    V : (n, 3) float array_like
    F : (m, 3) int array_like
    vertex_ids : (n,) bool mask or (k,) int indices
        Vertices allowed to move.
    iterations : int, >= 0
    lam : float, > 0
        Step size; 0 < lam <= 1 keeps the uniform scheme stable.
    kind : {"uniform", "cotangent"}

    Returns
    -------
    (n, 3) float64 ndarray of new positions (V is not modified).
    """
    V, F = _mesh(V, F)
    n = len(V)
    mask = vertex_mask(vertex_ids, n)
    if int(iterations) != iterations or iterations < 0:
        raise BadInput(f"smooth_laplacian: iterations must be a non-negative integer, got {iterations!r}")
    if not np.isfinite(lam) or lam <= 0:
        raise BadInput(f"smooth_laplacian: lam must be a positive number, got {lam!r}")
    if kind == "uniform":
        L = uniform_laplacian(F, n)
    elif kind == "cotangent":
        L = cotangent_laplacian(V, F)
    else:
        raise BadInput(f"smooth_laplacian: kind must be 'uniform' or 'cotangent', got {kind!r}")
    d = -L.diagonal()
    scale = np.zeros(n)
    move = mask & (d > 0)
    scale[move] = lam / d[move]
    S = (sp.identity(n, format="csr") + sp.diags(scale) @ L).tocsr()
    S.eliminate_zeros()
    X = V.copy()
    for _ in range(int(iterations)):
        X = S @ X
    return X


# --- cached wrapper -----------------------------------------------------------------------------
_TOPOLOGY_KEYS = frozenset(
    {"adjacency", "edges", "uniform_laplacian", "vertex_components", "face_components", "boundary_edges", "boundary_vertices", "is_closed"}
)


class SurfaceMesh:
    """A triangle mesh that computes its derived data once and caches it.

    Thin wrapper over this module's functions. Setting :attr:`vertices` (same vertex count) drops the
    geometric caches (normals, cotangent Laplacian, mass, curvature) and keeps the topological ones
    (adjacency, uniform Laplacian, components, boundary). The stored arrays are read-only, so an
    in-place edit cannot leave a stale cache: assign a new array instead.

    Parameters
    ----------
    vertices : (n, 3) float array_like
    faces : (m, 3) int array_like

    Examples
    --------
    >>> import trimesh
    >>> mesh = SurfaceMesh.from_trimesh(trimesh.creation.icosphere(3, radius=2.0))
    >>> bool(abs(mesh.area - 16 * 3.14159) < 0.5)
    True
    >>> mesh.vertices = 2 * mesh.vertices   # caches of geometry are dropped
    >>> bool(abs(mesh.area - 64 * 3.14159) < 2.0)
    True
    """

    def __init__(self, vertices, faces):
        V = np.array(as_vertices(vertices), dtype=np.float64)  # own copy
        F = np.array(as_faces(faces, len(V)), dtype=np.int64)
        V.setflags(write=False)
        F.setflags(write=False)
        self._V = V
        self._F = F
        self._cache: dict = {}

    # --- construction -----------------------------------------------------------------------------
    @classmethod
    def from_trimesh(cls, mesh) -> "SurfaceMesh":
        """Wrap a ``trimesh.Trimesh`` (its arrays are copied, not processed)."""
        return cls(mesh.vertices, mesh.faces)

    def to_trimesh(self):
        """A ``trimesh.Trimesh`` with exactly these arrays (``process=False``: nothing merged or dropped)."""
        import trimesh

        return trimesh.Trimesh(vertices=np.array(self._V), faces=np.array(self._F), process=False)

    # --- data ---------------------------------------------------------------------------------------
    @property
    def vertices(self) -> np.ndarray:
        """(n, 3) float64 read-only positions; assigning a new (n, 3) array drops the geometric caches."""
        return self._V

    @vertices.setter
    def vertices(self, value) -> None:
        V = np.array(as_vertices(value), dtype=np.float64)
        if V.shape != self._V.shape:
            raise BadInput(
                f"SurfaceMesh.vertices: new positions must keep the shape {self._V.shape} (the faces index them), "
                f"got {V.shape}; build a new SurfaceMesh to change the vertex count"
            )
        V.setflags(write=False)
        self._V = V
        self._cache = {k: v for k, v in self._cache.items() if k in _TOPOLOGY_KEYS}

    @property
    def faces(self) -> np.ndarray:
        """(m, 3) int64 read-only faces."""
        return self._F

    @property
    def n_vertices(self) -> int:
        return len(self._V)

    @property
    def n_faces(self) -> int:
        return len(self._F)

    def _cached(self, key, fn):
        if key not in self._cache:
            value = fn()
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            self._cache[key] = value
        return self._cache[key]

    # --- topology -----------------------------------------------------------------------------------
    @property
    def adjacency(self) -> sp.csr_matrix:
        """(n, n) bool vertex adjacency, see :func:`vertex_adjacency`."""
        return self._cached("adjacency", lambda: vertex_adjacency(self._F, self.n_vertices))

    @property
    def edges(self) -> np.ndarray:
        """(e, 2) unique undirected edges, see :func:`edges_unique`."""
        return self._cached("edges", lambda: edges_unique(self._F))

    @property
    def uniform_laplacian(self) -> sp.csr_matrix:
        """``A - D``, see :func:`uniform_laplacian`."""
        return self._cached("uniform_laplacian", lambda: uniform_laplacian(self._F, self.n_vertices))

    @property
    def vertex_components(self) -> tuple[int, np.ndarray]:
        """(count, labels (n,)), see :func:`vertex_components`."""
        return self._cached("vertex_components", lambda: vertex_components(self._F, self.n_vertices))

    @property
    def face_components(self) -> tuple[int, np.ndarray]:
        """(count, labels (m,)), faces joined through edges, see :func:`face_components`."""
        return self._cached("face_components", lambda: face_components(self._F))

    @property
    def boundary_edges(self) -> np.ndarray:
        """(b, 2) directed boundary edges, see :func:`boundary_edges`."""
        return self._cached("boundary_edges", lambda: boundary_edges(self._F))

    @property
    def boundary_vertices(self) -> np.ndarray:
        """(n,) bool mask of boundary vertices."""
        return self._cached("boundary_vertices", lambda: boundary_vertices(self._F, self.n_vertices))

    @property
    def is_closed(self) -> bool:
        """Every edge shared by exactly two faces, see :func:`is_closed`."""
        return self._cached("is_closed", lambda: is_closed(self._F))

    # --- geometry -----------------------------------------------------------------------------------
    @property
    def face_areas(self) -> np.ndarray:
        """(m,) triangle areas, unit²."""
        return self._cached("face_areas", lambda: face_areas(self._V, self._F))

    @property
    def face_normals(self) -> np.ndarray:
        """(m, 3) unit face normals."""
        return self._cached("face_normals", lambda: face_normals(self._V, self._F))

    @property
    def vertex_normals(self) -> np.ndarray:
        """(n, 3) area-weighted unit vertex normals."""
        return self._cached("vertex_normals", lambda: vertex_normals(self._V, self._F))

    @property
    def area(self) -> float:
        """Total surface area, unit²."""
        return float(self.face_areas.sum())

    @property
    def volume(self) -> float:
        """Signed enclosed volume, unit³ (meaningful for closed oriented meshes), see :func:`signed_volume`."""
        return self._cached("volume", lambda: signed_volume(self._V, self._F))

    @property
    def component_volumes(self) -> np.ndarray:
        """(count,) volume per face component, NaN for open ones, see :func:`component_volumes`."""
        return self._cached("component_volumes", lambda: component_volumes(self._V, self._F, labels=self.face_components[1]))

    @property
    def cotangent_laplacian(self) -> sp.csr_matrix:
        """Cotangent Laplacian, see :func:`cotangent_laplacian`."""
        return self._cached("cotangent_laplacian", lambda: cotangent_laplacian(self._V, self._F))

    def mass_matrix(self, kind: str = "voronoi") -> sp.csr_matrix:
        """Diagonal mass matrix, see :func:`mass_matrix`."""
        return self._cached(("mass", kind), lambda: mass_matrix(self._V, self._F, kind=kind))

    def laplace_beltrami(self, X) -> np.ndarray:
        """``M^-1 L X`` with the cached cotangent Laplacian and Voronoi mass, see :func:`laplace_beltrami`."""
        return laplace_beltrami(self._V, self._F, X, laplacian=self.cotangent_laplacian, mass=self.mass_matrix())

    @property
    def mean_curvature_normal(self) -> np.ndarray:
        """(n, 3) ``H n = -Δpos / 2``, see :func:`mean_curvature_normal`."""
        return self._cached("mean_curvature_normal", lambda: -0.5 * self.laplace_beltrami(self._V))

    @property
    def mean_curvature(self) -> np.ndarray:
        """(n,) signed H, positive on convex parts; the thesis's curv (Eq. 4.18) is ``-2 H``."""
        return self._cached(
            "mean_curvature",
            lambda: np.einsum("ij,ij->i", self.vertex_normals, self.mean_curvature_normal),
        )

    # --- derived meshes -----------------------------------------------------------------------------
    def submesh(self, vertex_ids) -> SubMesh:
        """The part spanned by a vertex set, see :func:`submesh`."""
        return submesh(self._V, self._F, vertex_ids)

    def smoothed(self, vertex_ids, *, iterations: int = 10, lam: float = 0.5, kind: str = "uniform") -> "SurfaceMesh":
        """A new mesh with the selected vertices smoothed, see :func:`smooth_laplacian`."""
        X = smooth_laplacian(self._V, self._F, vertex_ids, iterations=iterations, lam=lam, kind=kind)
        out = SurfaceMesh.__new__(SurfaceMesh)
        X.setflags(write=False)
        out._V, out._F = X, self._F
        out._cache = {k: v for k, v in self._cache.items() if k in _TOPOLOGY_KEYS}
        return out

    def __repr__(self) -> str:
        return f"SurfaceMesh(n_vertices={self.n_vertices}, n_faces={self.n_faces})"


def ray_triangle_hit(origin: np.ndarray, direction: np.ndarray, V: np.ndarray, F: np.ndarray) -> tuple[int, float]:
    """First triangle hit by a ray (Moller-Trumbore, all faces at once).

    Parameters
    ----------
    origin, direction : (3,) float
        The ray ``origin + t direction``, ``t >= 0`` (world units; direction need not be unit).
    V : (n, 3) float array; F : (m, 3) int array
        The mesh, in the same frame as the ray.

    Returns
    -------
    face : int
        Index of the nearest face hit, or -1 when the ray misses.
    t : float
        Ray parameter of the hit (``inf`` when missed).
    """
    o = np.asarray(origin, dtype=np.float64).reshape(3)
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    A, B, C = (np.asarray(V, dtype=np.float64)[np.asarray(F)[:, k]] for k in range(3))
    e1, e2 = B - A, C - A
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    # a ray parallel to a face (relative to the face's size) cannot hit it
    ok = np.abs(det) > 1e-12 * np.linalg.norm(d) * np.einsum("ij,ij->i", e1, e1)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - A
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0)
    if not hit.any():
        return -1, float("inf")
    t = np.where(hit, t, np.inf)
    face = int(np.argmin(t))
    return face, float(t[face])
