"""Insertion of a frame representation into a mesh (thesis 4.3.4.2, Eq. 4.24).

A :class:`Placement` maps the feature's local coordinates to the target's world coordinates,
``x = position + scale * M (q - anchor)`` with ``M`` a rotation (the space-time deformation of
4.3.5 fixes it once per paste). Then, for one target frame:

* a :class:`~smartshapes.fluids.representation.MeshFrame` is copied into ``M^t`` (a union of
  meshes, no boolean), scaled about its centre by the fade weight;
* a :class:`~smartshapes.fluids.representation.TextureFrame` is applied as the thesis describes:
  ``n0 = argmin ||pos(n) - p||`` (Eq. 4.24) with ``p`` the placed frame centre; Π grows from ``n0``
  over the vertices inside the box of the texture's footprint (half-side ``scale * half_size``
  around p, oriented like the placement); ``Π'`` is its smooth version (``smoothing`` = 20 umbrella
  steps of factor 0.5, border fixed: it removes the target's small detail, such as an ocean's
  ripples, under the patch); each
  vertex of Π' is projected on the texture plane and reads ``disp0`` and ``norm0`` (bilinear);
  ``rot(n) = rot(norm0, norm(n, Π'))`` and the vertex of Π moves by ``w * scale * rot(n) disp0``
  (``w`` the fade weight). The target's own detail (the ocean's waves) stays: only Π moves, Π' is
  used for projecting and orienting.

Frames are blended in time when the placement time falls between two texture frames
(``blend``): both textures are sampled and mixed linearly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smartshapes.core.mesh import vertex_normals
from smartshapes.errors import BadInput
from smartshapes.fluids import operators as ops
from smartshapes.fluids.patch import grow_part, part_border, rotate_between, sample_bilinear, smooth_part
from smartshapes.fluids.representation import FeatureRepresentation, MeshFrame, TextureFrame

__all__ = ["Placement", "InsertResult", "insert_frame", "TargetFrame"]


@dataclass(frozen=True)
class Placement:
    """Where and how a feature is placed: ``x = position + scale * rotation @ (q - anchor)``."""

    position: np.ndarray  #: (3,) world point the anchor goes to
    rotation: np.ndarray  #: (3, 3) local -> world rotation (columns: images of u, v, n)
    scale: float
    anchor: np.ndarray  #: (3,) local point mapped to ``position``

    def to_world(self, q: np.ndarray) -> np.ndarray:
        return self.position + self.scale * (np.asarray(q) - self.anchor) @ self.rotation.T

    def to_local(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - self.position) @ self.rotation / self.scale + self.anchor


@dataclass
class TargetFrame:
    """A target frame with its adjacency cached (several pastes into the same frame reuse it)."""

    vertices: np.ndarray
    faces: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    mesh_boundary: np.ndarray

    @classmethod
    def from_arrays(cls, V, F) -> "TargetFrame":
        V = np.ascontiguousarray(V, dtype=np.float64)
        F = np.ascontiguousarray(F, dtype=np.int64)
        ip, ix, fc = ops.vertex_neighbours(F, len(V))
        return cls(V, F, ip, ix, ops.mesh_boundary_vertices(ip, fc))


@dataclass
class InsertResult:
    """Result of :func:`insert_frame`."""

    vertices: np.ndarray  #: (n', 3) new positions (meshes appended after the target's vertices)
    faces: np.ndarray  #: (m', 3)
    moved: np.ndarray  #: (k,) target vertex ids displaced (Π), empty for a mesh frame
    displacement: np.ndarray  #: (k, 3) their displacement
    added: int  #: number of vertices appended (mesh frames)
    coverage: np.ndarray = None  # type: ignore[assignment]  #: (k,) texture coverage (0..1) at the moved vertices


def _texture_sample(rep: FeatureRepresentation, k: int, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f = rep.frames[k]
    assert isinstance(f, TextureFrame)
    lo = f.lo + rep.offsets[k][:2]
    d = sample_bilinear(f.disp.astype(np.float64), uv, lo, f.step)
    n = sample_bilinear(f.normal.astype(np.float64), uv, lo, f.step)
    m = sample_bilinear(f.mask[..., None].astype(np.float64), uv, lo, f.step)[:, 0]
    d = d + rep.offsets[k][2] * m[:, None] * np.array([0.0, 0.0, 1.0])  # a normal trajectory edit lifts the patch
    return d, n, m


def insert_frame(
    target: TargetFrame,
    rep: FeatureRepresentation,
    k: int,
    placement: Placement,
    *,
    weight: float = 1.0,
    blend: tuple[int, float] | None = None,
    smoothing: int = 20,
) -> InsertResult:
    """Paste frame ``k`` of ``rep`` into one target frame (thesis 4.3.4.2).

    Parameters
    ----------
    target : TargetFrame
    rep : FeatureRepresentation
    k : int, frame index in ``rep``
    placement : Placement
    weight : float in [0, 1], the fade weight (4.3.5): scales the displacement / the mesh
    blend : (k2, w2), optional, mix frame ``k`` with texture frame ``k2`` by ``w2`` (time resampling)
    smoothing : int, umbrella smoothing iterations that make Π' from Π

    Returns
    -------
    InsertResult
    """
    if not 0 <= k < len(rep.frames):
        raise BadInput(f"feature frame {k} out of range 0..{len(rep.frames) - 1}")
    if not np.isfinite(weight) or not 0 <= weight <= 1:
        raise BadInput(f"fade weight must be in [0, 1], got {weight!r}")
    f = rep.frames[k]
    V, F = target.vertices, target.faces
    empty = np.zeros(0, dtype=np.int64)
    if isinstance(f, MeshFrame):
        q = f.vertices.astype(np.float64) + rep.offsets[k]
        c = f.centre + rep.offsets[k]
        q = c + weight * (q - c)  # a fading droplet shrinks about its centre
        W = placement.to_world(q)
        if weight <= 0:
            return InsertResult(V.copy(), F.copy(), empty, np.zeros((0, 3)), 0, np.zeros(0))
        return InsertResult(np.concatenate([V, W]), np.concatenate([F, f.faces.astype(np.int64) + len(V)]), empty, np.zeros((0, 3)),
                            len(W), np.zeros(0))
    centre = f.centre + rep.offsets[k]
    foot = np.array([centre[0], centre[1], f.base])
    p = placement.to_world(foot)
    n0 = int(np.argmin(np.einsum("ij,ij->i", V - p, V - p)))  # Eq. 4.24
    half = placement.scale * f.half_size
    thick = placement.scale * max(f.half_size, f.height)
    axes = placement.rotation.T  # rows: u, v, n in world
    inside = grow_part(V, target.indptr, target.indices, n0, p, axes, np.array([half, half, thick]))
    ids = np.flatnonzero(inside)
    fixed = part_border(target.indptr, target.indices, inside, target.mesh_boundary)
    Pp = smooth_part(V, target.indptr, target.indices, ids, fixed, solver="relax", iterations=smoothing)  # Π'
    # normals of Π' : vertex normals of the target with Π replaced by Π'
    Vp = V.copy()
    Vp[ids] = Pp
    sub_faces = F[inside[F].any(axis=1)]
    nrm = vertex_normals(Vp, sub_faces)[ids]
    uv = placement.to_local(Pp)[:, :2]
    d0, m0, cov = _texture_sample(rep, k, uv)
    if blend is not None:
        k2, w2 = blend
        f2 = rep.frames[k2]
        if isinstance(f2, TextureFrame) and w2 > 0:
            d2, m2, cov2 = _texture_sample(rep, k2, uv)
            d0 = (1 - w2) * d0 + w2 * d2
            m0 = (1 - w2) * m0 + w2 * m2
            cov = np.maximum(cov, cov2)
    R = placement.rotation
    disp_w = d0 @ R.T  # local -> world directions
    norm_w = m0 @ R.T
    disp_w = rotate_between(norm_w, nrm, disp_w)  # rot(norm0, norm(Π'))
    disp_w *= weight * placement.scale
    disp_w[~fixed[ids] & (cov <= 0)] = 0.0
    disp_w[fixed[ids]] = 0.0  # the border of Π stays in place: the patch joins the surface
    out = V.copy()
    out[ids] += disp_w
    cov = np.where(fixed[ids], 0.0, cov)
    return InsertResult(out, F.copy(), ids, disp_w, 0, cov)
