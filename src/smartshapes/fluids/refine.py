"""Conforming red-green refinement of a face region, for pasting textures (our addition to 4.3.4.2).

The thesis pastes a texture frame by moving the vertices of the target patch Π (Eq. 4.24), so the
displacement texture ``τ_d`` is only read at the target's vertices. When the target is coarser than
the copied feature (the crown of the drop splash pasted into a 3 cm ocean: its rim and fingers are
one or two 5-10 mm texels wide), details between two target vertices are lost: the pasted peak
displacement measured 0.60-0.99 of the source's. The thesis does not refine the target; we do,
before applying the displacement, so that the target's edges are no longer than a texel (see
:mod:`smartshapes.fluids.insertion` for the paste's use of it and the figures measured):

* **Red** refinement: every face of the region (``face_mask``, and later its descendants) with an
  edge longer than ``max_edge`` is split 1-to-4 at its edge midpoints; repeated up to
  ``max_level`` times, each level only on the faces still too long.
* **Green closure**: at each level, every other face with split edges is split conformingly, so
  the mesh never has a T-junction: 1 split edge -> 2 triangles, 2 -> 3 (the quadrilateral left is
  cut along its shorter diagonal), 3 -> 4. A region face split by closure stays in the region (it
  may be red-refined at the next level); faces outside the region (the ring just outside Π) are
  only ever closed. The closure keeps each parent's orientation, so a closed, consistently
  oriented, manifold mesh stays so; the Euler characteristic is unchanged.
* New vertices are the **midpoints** of the edges they split (the displacement pasted on them
  dominates any smoothing of the surface). They lie on the old triangles, so the surface, its
  area and its enclosed volume do not change. They are numbered after the input's vertices, level
  by level, and the input's vertices keep their numbers. Any per-vertex field
  is carried over the same way by :meth:`Refinement.interpolate` (the paste uses it for the
  smooth patch Π' and its normals).

All work is vectorised over faces (split edges as sorted ``(lo, hi)`` pairs keyed ``lo * n + hi``,
``np.unique`` / ``np.searchsorted``); the only Python loop is over levels. Faces far from the
region are not looked at: only the region and the faces sharing two vertices with it are.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from smartshapes.errors import BadInput

__all__ = ["Refinement", "refine_faces"]


@dataclass(frozen=True)
class Refinement:
    """How :func:`refine_faces` built its output from its input (the ``parent_info``).

    Attributes
    ----------
    n_vertices : int, vertex count of the input; output vertices ``0..n-1`` are the input's, unmoved
    parents : (n_new, 2) int64, the edge (two output vertex ids, both created earlier) each new
        vertex ``n + i`` is the midpoint of
    level_starts : (levels + 1,) int64, new vertices of level ``l`` are ``n + level_starts[l]`` up to
        ``n + level_starts[l + 1]``
    on_border : (n_new,) bool, the new vertex halves an edge on the border of the refined region
        (an edge used by exactly one region face: shared with a face outside it, or a mesh boundary)
    face_parent : (m2,) int64, the input face each output face comes from; input faces that were
        not split keep their index (the first child of a split face takes its parent's slot, the
        other children follow the input's faces)
    levels : int, refinement levels done (0 when no face was too long)
    capped : bool, some region face is still longer than ``max_edge`` (and accepted by ``split_if``)
        after ``max_level`` levels
    """

    n_vertices: int
    parents: np.ndarray
    level_starts: np.ndarray
    on_border: np.ndarray
    face_parent: np.ndarray
    levels: int
    capped: bool

    @property
    def n_new(self) -> int:
        """Number of vertices added."""
        return int(len(self.parents))

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Carry a per-vertex field over the refinement: each new vertex gets its edge's mean.

        Parameters
        ----------
        values : (n, ...) array over the input's vertices

        Returns
        -------
        (n + n_new, ...) float64, ``values`` first, then the new vertices' values (for the input's
        positions this is exactly the refined mesh's positions).
        """
        values = np.asarray(values, dtype=np.float64)
        if len(values) != self.n_vertices:
            raise BadInput(f"Refinement.interpolate: expected {self.n_vertices} values, one per input vertex, got {len(values)}")
        out = np.empty((self.n_vertices + self.n_new,) + values.shape[1:])
        out[: self.n_vertices] = values
        n = self.n_vertices
        for lo, hi in zip(self.level_starts[:-1], self.level_starts[1:]):  # parents precede children: one level at a time
            p = self.parents[lo:hi]
            out[n + lo : n + hi] = 0.5 * (np.take(out, p[:, 0], axis=0) + np.take(out, p[:, 1], axis=0))
        return out


# children of a face (a, b, c) whose split edges come first, as indices into (a, b, c, m_ab, m_bc, m_ca)
_GREEN1 = np.array([[0, 3, 2], [3, 1, 2]])  # ab split
_GREEN2 = (
    np.array([[3, 1, 4], [0, 3, 4], [0, 4, 2]]),  # ab, bc split: quad (a, m_ab, m_bc, c) cut along a-m_bc
    np.array([[3, 1, 4], [0, 3, 2], [3, 4, 2]]),
)  # ... or along m_ab-c
_RED = np.array([[0, 3, 5], [3, 1, 4], [5, 4, 2], [3, 4, 5]])


def _rows(A: np.ndarray, keep: np.ndarray) -> np.ndarray:
    return np.compress(keep, A, axis=0)  # much faster than A[keep] for (k, 3) arrays


def _children(Q: np.ndarray, tmpl: np.ndarray) -> np.ndarray:
    """(k * len(tmpl), 3) children of the k faces ``Q`` (k, 6), each face's children together."""
    return np.take(Q, tmpl.ravel(), axis=1).reshape(-1, 3)


def _longest_edge2(XT: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(k,) squared length of each face's longest edge; ``XT`` (3, n) are the positions, transposed."""
    Tt = np.ascontiguousarray(T.T)
    d0 = d1 = d2 = 0.0
    for x in XT:  # one coordinate at a time, on contiguous arrays (much faster than (k, 3, 3) gathers)
        p0, p1, p2 = np.take(x, Tt[0]), np.take(x, Tt[1]), np.take(x, Tt[2])
        d0 = d0 + (p0 - p1) ** 2
        d1 = d1 + (p1 - p2) ** 2
        d2 = d2 + (p2 - p0) ** 2
    return np.maximum(np.maximum(d0, d1), d2)


def _at_least_two(B: np.ndarray) -> np.ndarray:
    """(k,) bool: at least two of the three flags of each row of ``B`` (k, 3)."""
    a, b, c = B[:, 0], B[:, 1], B[:, 2]
    return (a & b) | (b & c) | (c & a)


def _too_long(X: np.ndarray, XT: np.ndarray, T: np.ndarray, ids: np.ndarray, lim2: float, split_if) -> np.ndarray:
    """(k,) bool: the faces ``T[ids]`` longer than the limit (and accepted by ``split_if``)."""
    Ti = np.take(T, ids, axis=0)
    out = _longest_edge2(XT, Ti) > lim2
    if split_if is not None and out.any():
        sel = np.flatnonzero(out)
        ok = np.asarray(split_if(X, np.take(Ti, sel, axis=0)), dtype=bool)
        if ok.shape != sel.shape:
            raise BadInput(f"refine_faces: split_if must return one flag per face ({len(sel)}), got shape {ok.shape}")
        out[sel] = ok
    return out


def refine_faces(vertices, faces, face_mask, max_edge: float, max_level: int = 3, *, split_if=None) -> tuple[np.ndarray, np.ndarray, Refinement]:
    """Conforming midpoint (red-green) refinement of the faces ``face_mask`` longer than ``max_edge``.

    Parameters
    ----------
    vertices : (n, 3) float, positions, any length unit
    faces : (m, 3) int, triangles (any orientation; each child keeps its parent's)
    face_mask : (m,) bool, the region to refine (Π's faces for a paste)
    max_edge : float > 0, same unit as ``vertices``: region faces with a longer edge are split 1-to-4
    max_level : int >= 0, most 1-to-4 splits a face goes through
    split_if : callable ``(X, T) -> (k,) bool``, optional: at each level, of the region faces ``T``
        (k, 3) (indices into the current positions ``X``) that are too long, split only those it
        accepts; a face it refuses is not red-refined again (its children never appear). The paste
        uses it to refine only where the texture has content.

    Returns
    -------
    V2 : (n + n_new, 3) float64, the input's vertices (unchanged, same order) then the new ones
    F2 : (m2, 3) int64, conforming: no vertex lies inside another face's edge
    parent_info : Refinement

    Faces with a repeated vertex index are never red-refined (they have no proper edge to split).

    Examples
    --------
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    >>> F = np.array([[0, 1, 2], [1, 3, 2]])
    >>> V2, F2, info = refine_faces(V, F, np.array([True, False]), max_edge=0.9, max_level=1)
    >>> len(V2), len(F2), info.face_parent.tolist()  # 1-to-4, and the neighbour split in 2
    (7, 6, [0, 1, 0, 0, 0, 1])
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces)
    if V.ndim != 2 or V.shape[1] != 3:
        raise BadInput(f"refine_faces: vertices must be an (n, 3) array, got shape {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or not np.issubdtype(F.dtype, np.integer):
        raise BadInput(f"refine_faces: faces must be an (m, 3) integer array, got shape {F.shape} of {F.dtype}")
    F = F.astype(np.int64, copy=False)
    if len(F) and (F.min() < 0 or F.max() >= len(V)):
        raise BadInput(f"refine_faces: faces index vertices 0..{len(V) - 1}, found {int(F.min())}..{int(F.max())}")
    mask = np.asarray(face_mask, dtype=bool)
    if mask.shape != (len(F),):
        raise BadInput(f"refine_faces: face_mask must have one flag per face ({len(F)}), got shape {mask.shape}")
    if isinstance(max_edge, bool) or not isinstance(max_edge, numbers.Real) or not np.isfinite(max_edge) or max_edge <= 0:
        raise BadInput(f"refine_faces: max_edge must be a positive length, got {max_edge!r}")
    if isinstance(max_level, bool) or not isinstance(max_level, (int, np.integer)) or max_level < 0:
        raise BadInput(f"refine_faces: max_level must be a whole number >= 0, got {max_level!r}")
    n, m = len(V), len(F)
    proper = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])
    mask = mask & proper
    # the pool: the region and every face sharing two vertices with it (a superset of its ring)
    vin = np.zeros(n, dtype=bool)
    vin[_rows(F, mask)] = True
    pool_ids = np.flatnonzero(_at_least_two(np.take(vin, F)))
    T, red, origin = np.take(F, pool_ids, axis=0), mask[pool_ids], pool_ids
    X, XT = V, np.ascontiguousarray(V.T)
    N = n
    lim2 = float(max_edge) ** 2
    parents, border, starts = [], [], [0]
    levels = 0
    long = np.zeros(len(T), dtype=bool)
    red_ids = np.flatnonzero(red)
    long[red_ids] = _too_long(X, XT, T, red_ids, lim2, split_if)
    while long.any() and levels < max_level:
        vmark = np.zeros(N, dtype=bool)
        vmark[_rows(T, long)] = True
        cand = _at_least_two(np.take(vmark, T))  # every face holding a split edge is among these
        C, Cred, Clong, Corg = _rows(T, cand), red[cand], long[cand], origin[cand]
        Cn = np.take(C, [1, 2, 0], axis=1)  # edge k of a face is (C[:, k], C[:, k + 1])
        key = np.minimum(C, Cn) * N + np.maximum(C, Cn)
        sk = np.unique(_rows(key, Clong))  # the split edges: every edge of a face too long
        pos = np.minimum(np.searchsorted(sk, key), len(sk) - 1)
        hit = np.take(sk, pos) == key  # (c, 3): edge k of face c is split
        lo_, hi_ = sk // N, sk % N
        Xn = 0.5 * (np.take(X, lo_, axis=0) + np.take(X, hi_, axis=0))
        X = np.concatenate([X, Xn])
        XT = np.concatenate([XT, Xn.T], axis=1)
        parents.append(np.stack([lo_, hi_], axis=1))
        border.append(np.bincount(pos[hit & Cred[:, None]], minlength=len(sk)) == 1)
        starts.append(starts[-1] + len(sk))
        levels += 1

        ns = hit[:, 0].astype(np.int8) + hit[:, 1] + hit[:, 2]
        r = np.where(ns == 1, np.argmax(hit, axis=1), (np.argmin(hit, axis=1) + 1) % 3)  # rotate: split edges first
        idx = (r[:, None] + np.arange(3)) % 3
        Q = np.concatenate([np.take_along_axis(C, idx, axis=1), N + np.take_along_axis(pos, idx, axis=1)], axis=1)
        N += len(sk)
        kids, kred, korg = [_rows(T, ~cand), _rows(C, ns == 0)], [red[~cand], Cred[ns == 0]], [origin[~cand], Corg[ns == 0]]
        s = ns == 1
        kids.append(_children(_rows(Q, s), _GREEN1))
        s = ns == 2
        Qs = _rows(Q, s)
        P = np.take(X, Qs, axis=0)
        diag = ((P[:, 0] - P[:, 4]) ** 2).sum(1) <= ((P[:, 3] - P[:, 2]) ** 2).sum(1)  # the shorter diagonal
        kids.append(np.where(np.repeat(diag, 3)[:, None], _children(Qs, _GREEN2[0]), _children(Qs, _GREEN2[1])))
        s = ns == 3
        kids.append(_children(_rows(Q, s), _RED))
        for s, k in ((ns == 1, 2), (ns == 2, 3), (ns == 3, 4)):
            kred.append(np.repeat(Cred[s], k))
            korg.append(np.repeat(Corg[s], k))
        # faces carried over were not too long and keep their edges: only the new region faces are measured
        carried = len(kids[0]) + len(kids[1])
        T, red, origin = np.concatenate(kids), np.concatenate(kred), np.concatenate(korg)
        long = np.zeros(len(T), dtype=bool)
        new_red = carried + np.flatnonzero(red[carried:])
        long[new_red] = _too_long(X, XT, T, new_red, lim2, split_if)
    capped = bool(long.any())
    # output: unsplit faces keep their slot, a split face's first child takes it, the other children follow
    order = np.argsort(origin, kind="stable")
    o, To = np.take(origin, order), np.take(T, order, axis=0)
    first = np.ones(len(o), dtype=bool)
    first[1:] = o[1:] != o[:-1]
    F2 = F.copy()
    F2[o[first]] = To[first]
    F2 = np.concatenate([F2, _rows(To, ~first)])
    face_parent = np.concatenate([np.arange(m, dtype=np.int64), o[~first]])
    info = Refinement(
        n_vertices=n,
        parents=np.concatenate(parents) if parents else np.zeros((0, 2), dtype=np.int64),
        level_starts=np.asarray(starts, dtype=np.int64),
        on_border=np.concatenate(border) if border else np.zeros(0, dtype=bool),
        face_parent=face_parent,
        levels=levels,
        capped=capped,
    )
    return X, F2, info
