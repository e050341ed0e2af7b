"""Mathematical morphology of mesh parts: border, erosion, dilation, opening, closure (thesis 4.3.3.1).

A *mesh part* R is a subset of a mesh's vertices (thesis 4.3.3.1), represented here as a boolean
mask of length n (index arrays are accepted as input too). Every operator returns a new (n,) bool
mask and costs one sparse matrix-vector product per step on the vertex adjacency ``A``
(:func:`smartshapes.core.mesh.vertex_adjacency`, or any :class:`~smartshapes.core.mesh.SurfaceMesh`,
whose cached ``adjacency`` is used).

Reading of the neighbourhood (Eq. 4.11). ``neib(n) = {n' | exists p in P_X, n in p and n' in p}``:
the vertices sharing a face with n, **n itself included** (n shares its own faces). So the
structuring element is the closed 1-ring ``N[n] = {n} ∪ ring(n)``, and

- ``∂R = {n in R | some neighbour of n is not in R}``                 (Eq. 4.10)
- ``ero(R) = {n in R | every neighbour of n is in R} = R \\ ∂R``      (Eq. 4.12)
- ``dil(R) = {n | N[n] meets R} = R ∪ {vertices with a neighbour in R}`` (Eq. 4.13)

so ``ero(R) ⊆ R ⊆ dil(R)``, and a vertex in no face (empty ring) is kept by both. With a symmetric
adjacency, ``dil`` and ``ero`` are adjoint (``dil(X) ⊆ Y  <=>  X ⊆ ero(Y)``) and dual
(``ero(R) = ~dil(~R)``), which makes the opening anti-extensive and idempotent and the closure
extensive and idempotent, for every order k.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from smartshapes.core.mesh import vertex_mask
from smartshapes.errors import BadInput

__all__ = ["border", "erode", "dilate", "opening", "closure"]


def _adjacency(A) -> sp.csr_matrix:
    """The boolean adjacency of a sparse matrix or of an object with an ``adjacency`` attribute."""
    A = getattr(A, "adjacency", A)
    if not sp.issparse(A) or A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise BadInput(
            f"morphology: expected a square sparse vertex adjacency (smartshapes.core.mesh.vertex_adjacency) or a SurfaceMesh, got {type(A).__name__}"
        )
    if A.dtype != bool:
        A = A.astype(bool)
    return A.tocsr()


def _order(k) -> int:
    if int(k) != k or k < 0:
        raise BadInput(f"morphology: the order k must be a non-negative integer, got {k!r}")
    return int(k)


def _touches(A: sp.csr_matrix, X: np.ndarray) -> np.ndarray:
    """Mask of the vertices with at least one neighbour in X (one boolean mat-vec)."""
    return np.asarray(A @ X, dtype=bool)


def border(A, R) -> np.ndarray:
    """Border ∂R: the vertices of R with a neighbour outside R (Eq. 4.10).

    Parameters
    ----------
    A : (n, n) sparse adjacency or SurfaceMesh
    R : (n,) bool mask or (k,) int vertex indices

    Returns
    -------
    (n,) bool ndarray.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> A = sp.csr_matrix(np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=bool))  # path 0-1-2
    >>> border(A, [0, 1]).tolist()
    [False, True, False]
    """
    A = _adjacency(A)
    R = vertex_mask(R, A.shape[0], name="mesh part R")
    return R & _touches(A, ~R)  # Eq. 4.10


def erode(A, R, k: int = 1) -> np.ndarray:
    """Erosion of order k: remove the border k times, ``ero^k(R)`` (Eqs. 4.12, 4.15).

    Parameters
    ----------
    A : (n, n) sparse adjacency or SurfaceMesh
    R : (n,) bool mask or (k,) int vertex indices
    k : int, >= 0
        Order; 0 returns R.

    Returns
    -------
    (n,) bool ndarray, a subset of R.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> A = sp.csr_matrix(np.eye(5, k=1, dtype=bool) | np.eye(5, k=-1, dtype=bool))  # path 0-1-2-3-4
    >>> erode(A, [0, 1, 2, 3]).tolist()
    [True, True, True, False, False]
    """
    A = _adjacency(A)
    R = vertex_mask(R, A.shape[0], name="mesh part R")
    for _ in range(_order(k)):
        nxt = R & ~_touches(A, ~R)  # Eq. 4.12
        if np.array_equal(nxt, R):  # fixed point: further steps change nothing
            break
        R = nxt
    return R


def dilate(A, R, k: int = 1) -> np.ndarray:
    """Dilation of order k: add every neighbour of R, k times, ``dil^k(R)`` (Eqs. 4.13, 4.14).

    R itself is always kept (a vertex belongs to its own neighbourhood, Eq. 4.11).

    Parameters
    ----------
    A : (n, n) sparse adjacency or SurfaceMesh
    R : (n,) bool mask or (k,) int vertex indices
    k : int, >= 0
        Order; 0 returns R.

    Returns
    -------
    (n,) bool ndarray, a superset of R.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> A = sp.csr_matrix(np.eye(5, k=1, dtype=bool) | np.eye(5, k=-1, dtype=bool))  # path 0-1-2-3-4
    >>> dilate(A, [0], k=2).tolist()
    [True, True, True, False, False]
    """
    A = _adjacency(A)
    R = vertex_mask(R, A.shape[0], name="mesh part R")
    for _ in range(_order(k)):
        nxt = R | _touches(A, R)  # Eq. 4.13
        if np.array_equal(nxt, R):
            break
        R = nxt
    return R


def opening(A, R, k: int = 1) -> np.ndarray:
    """Opening of order k, ``ope^k(R) = dil^k(ero^k(R))`` (Eq. 4.16).

    Removes the parts of R thinner than about 2k rings and keeps the rest; anti-extensive
    (``ope^k(R) ⊆ R``) and idempotent.

    Returns
    -------
    (n,) bool ndarray.
    """
    A = _adjacency(A)
    return dilate(A, erode(A, R, k), k)  # Eq. 4.16


def closure(A, R, k: int = 1) -> np.ndarray:
    """Closure of order k, ``clo^k(R) = ero^k(dil^k(R))`` (Eq. 4.17).

    Fills the holes and gaps of R narrower than about 2k rings; extensive (``R ⊆ clo^k(R)``) and
    idempotent.

    Returns
    -------
    (n,) bool ndarray.
    """
    A = _adjacency(A)
    return erode(A, dilate(A, R, k), k)  # Eq. 4.17
