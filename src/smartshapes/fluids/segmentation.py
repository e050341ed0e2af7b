"""Segmentation of a region of interest into frame features (thesis 4.3.3.3, Eq. 4.21).

``R^t`` is cut into its connected components ``C_k^t`` (breadth-first search over the vertex
adjacency of Eq. 4.11); each one is a *frame feature*, the node of the aggregation graph, with the
quantities Eq. 4.22 compares: centre of mass ``C``, area ``A`` and, when its surface is closed,
volume ``V`` (see :func:`smartshapes.fluids.operators.component_stats` for "closed").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smartshapes.core import morphology
from smartshapes.fluids import operators as ops

__all__ = ["FrameFeature", "segment"]


@dataclass(frozen=True, eq=False)
class FrameFeature:
    """A connected component ``C_k^t`` of ``R^t``.

    Attributes
    ----------
    frame : int
        Frame index t (0-based position in the sequence).
    index : int
        k, its rank in the frame (components ordered by their smallest vertex index).
    vertex_ids : (n_k,) int64
        Vertices of ``M^t`` in the feature (sorted).
    centroid : (3,) float
        ``C(S(F))``, area-weighted centre of its faces, length units.
    area : float
        ``A(S(F))``, length².
    volume : float
        ``V(S(F))`` when closed, else NaN; length³.
    closed : bool
        Its surface (faces with three vertices in the feature) has no boundary.
    """

    frame: int
    index: int
    vertex_ids: np.ndarray
    centroid: np.ndarray
    area: float
    volume: float
    closed: bool

    @property
    def n_vertices(self) -> int:
        return int(len(self.vertex_ids))

    def summary(self) -> dict:
        """The JSON record of FEATURES.json (volume None when open)."""
        return {
            "frame": int(self.frame),
            "index": int(self.index),
            "centroid": [float(x) for x in self.centroid],
            "area": float(self.area),
            "volume": None if not self.closed else float(self.volume),
            "closed": bool(self.closed),
            "n_vertices": self.n_vertices,
        }


def segment(
    V: np.ndarray,
    F: np.ndarray,
    R: np.ndarray,
    *,
    frame: int,
    indptr: np.ndarray,
    indices: np.ndarray,
    mesh_boundary: np.ndarray,
    adjacency=None,
    min_vertices: int = 1,
) -> list[FrameFeature]:
    """Connected components of ``R`` as frame features (Eq. 4.21).

    Parameters
    ----------
    V, F : the frame's mesh
    R : (n,) bool, the region of interest
    frame : int, its index t
    indptr, indices : CSR adjacency (:func:`smartshapes.fluids.operators.vertex_neighbours`)
    mesh_boundary : (n,) bool, vertices on the mesh's own boundary
    adjacency : scipy sparse, optional (built from the CSR arrays if not given)
    min_vertices : int
        Components with fewer vertices are dropped (their vertices stay out of every feature).

    Returns
    -------
    list of FrameFeature, ordered by smallest vertex index, re-indexed 0.. after filtering.
    """
    count, labels = ops.region_components(indptr, indices, R)  # Eq. 4.21
    if count == 0:
        return []
    A = adjacency if adjacency is not None else ops.adjacency_matrix(indptr, indices)
    stats = ops.component_stats(V, F, labels, count, morphology.border(A, R), mesh_boundary)
    sel = labels >= 0
    order = np.argsort(labels[sel], kind="stable")
    ids_sorted = np.flatnonzero(sel)[order]
    bounds = np.concatenate([[0], np.cumsum(np.bincount(labels[sel], minlength=count))])
    out: list[FrameFeature] = []
    for c in range(count):
        if stats["n_vertices"][c] < min_vertices:
            continue
        ids = ids_sorted[bounds[c] : bounds[c + 1]]
        ids.setflags(write=False)
        cen = stats["centroid"][c].copy()
        cen.setflags(write=False)
        out.append(FrameFeature(int(frame), len(out), ids, cen, float(stats["area"][c]), float(stats["volume"][c]), bool(stats["closed"][c])))
    return out
