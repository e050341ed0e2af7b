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

**Refinement of Π (our addition; the thesis does not refine).** The texture is only read at the
target's vertices, so a target coarser than the copied feature loses the feature's fine detail:
the crown of the drop splash (a rim and fingers one or two 5-10 mm texels wide) pasted into a 3 cm
ocean keeps only 0.60-0.99 of its peak displacement. With ``refine=True`` the faces of Π (faces
whose three vertices are in Π) whose edges on Π' are longer than ``refine_texels`` texels
(``scale * step``, world units) and whose (u, v) box reaches a covered texel (elsewhere the
displacement is zero: refining there adds nothing) are split 1-to-4, up to ``refine_levels``
times, with a conforming red-green closure on the ring just outside
(:func:`smartshapes.fluids.refine.refine_faces`): no T-junction, and a watertight manifold target
stays so. The new vertices are edge midpoints of Π; their Π' positions and normals are the same
midpoints of Π' (normals renormalised), so the old vertices of Π move exactly as without
refinement and the new ones add the texture's detail between them; new vertices on the border of
the refined region are fixed like Π's border. They are appended after the target's vertices
(``InsertResult.added``); faces that were not split keep their index. A frame no paste touches,
or a paste of weight 0, is never refined. Measured on the crown pasted twice into the 128 x 128
ocean (tests/fluids/test_tools.py): peak ratio min 0.60 -> 0.83, median 0.76 -> 0.94; one paste
stays under the 50 ms target (bench/fluids_paste.py). Peaks that are a single texel wide need a
vertex within about 0.1 texel of that texel's centre to be kept above 0.9, which uniform
refinement cannot give at this cost (0.5-texel edges: 100k new vertices, 0.2 s, min 0.88).

``insert_frame`` is the thesis's step as written unless ``refine=True``; the tools that paste
(:func:`~smartshapes.fluids.tools.paste_frames`, ``smartshapes fluids paste``, the editor) refine
by default (``--no-refine`` / ``refine=False`` to turn it off).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from smartshapes.core.mesh import vertex_normals
from smartshapes.errors import BadInput
from smartshapes.fluids import operators as ops
from smartshapes.fluids.patch import grow_part, part_border, rotate_between, sample_bilinear, smooth_part, texture_reach
from smartshapes.fluids.refine import Refinement, refine_faces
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
    moved: np.ndarray  #: (k,) vertex ids displaced (Π, refined: ids of the output), empty for a mesh frame
    displacement: np.ndarray  #: (k, 3) their displacement
    added: int  #: number of vertices appended (a mesh frame's copy, or the refinement's new vertices)
    coverage: np.ndarray = None  # type: ignore[assignment]  #: (k,) texture coverage (0..1) at the moved vertices
    refinement: Refinement | None = None  #: how Π was refined (None when it was not)


def _texture_sample(rep: FeatureRepresentation, k: int, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f = rep.frames[k]
    assert isinstance(f, TextureFrame)
    lo = f.lo + rep.offsets[k][:2]
    tex = np.concatenate([f.disp, f.normal, f.mask[..., None]], axis=2).astype(np.float64)  # one lookup for all channels
    s = sample_bilinear(tex, uv, lo, f.step)
    d, n, m = s[:, :3], s[:, 3:6], s[:, 6]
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
    refine: bool = False,
    refine_levels: int = 3,
    refine_texels: float = 1.0,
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
    refine : bool, refine the covered faces of Π to the texel size first (module docstring; our addition)
    refine_levels : int in 0..6, most 1-to-4 splits of a face of Π
    refine_texels : float > 0, the longest edge a refined face keeps, in texels of the texture

    Returns
    -------
    InsertResult
    """
    if not 0 <= k < len(rep.frames):
        raise BadInput(f"feature frame {k} out of range 0..{len(rep.frames) - 1}")
    if not np.isfinite(weight) or not 0 <= weight <= 1:
        raise BadInput(f"fade weight must be in [0, 1], got {weight!r}")
    if isinstance(refine_levels, bool) or not isinstance(refine_levels, (int, np.integer)) or not 0 <= refine_levels <= 6:
        raise BadInput(f"refine_levels must be a whole number in 0..6, got {refine_levels!r}")
    if isinstance(refine_texels, bool) or not isinstance(refine_texels, numbers.Real) or not np.isfinite(refine_texels) or refine_texels <= 0:
        raise BadInput(f"refine_texels must be a positive number of texels, got {refine_texels!r}")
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
        return InsertResult(
            np.concatenate([V, W]), np.concatenate([F, f.faces.astype(np.int64) + len(V)]), empty, np.zeros((0, 3)), len(W), np.zeros(0)
        )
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
    inF = np.take(inside, F)  # (m, 3): which corners of each face are in Π
    sub_faces = np.compress(inF[:, 0] | inF[:, 1] | inF[:, 2], F, axis=0)
    nrm = vertex_normals(Vp, sub_faces)[ids]
    uv = placement.to_local(Pp)[:, :2]
    ks, w2 = [k], 0.0
    if blend is not None and isinstance(rep.frames[blend[0]], TextureFrame) and blend[1] > 0:
        ks, w2 = [k, blend[0]], float(blend[1])
    is_fixed = fixed[ids]
    info = None
    region = inF[:, 0] & inF[:, 1] & inF[:, 2] if refine and refine_levels > 0 and weight > 0 else None  # the faces of Π
    if region is not None and region.any():
        texs = [(rep.frames[kk].mask, rep.frames[kk].lo + rep.offsets[kk][:2], rep.frames[kk].step) for kk in ks]
        uv_of = [np.zeros((0, 2))]  # (u, v) of the refined Π' vertices, extended as refinement adds them

        def covered(X, T):  # split only the faces whose (u, v) box reads a covered texel
            if len(uv_of[0]) < len(X):
                uv_of[0] = np.concatenate([uv_of[0], placement.to_local(X[len(uv_of[0]) :])[:, :2]])
            uv_c = np.take(uv_of[0], T, axis=0)
            hit = np.zeros(len(T), dtype=bool)
            for msk, lo, st in texs:
                hit |= texture_reach(msk, uv_c, lo, st)
            return hit

        max_edge = refine_texels * placement.scale * min(st for _, _, st in texs)  # a texel, world units
        Vp2, F2, info = refine_faces(Vp, F, region, max_edge, int(refine_levels), split_if=covered)  # refined Π'
        if info.n_new:
            n = len(V)
            new = np.arange(n, n + info.n_new)
            VN = np.zeros((n, 6))
            VN[:, :3] = V
            VN[ids, 3:] = nrm
            VN = info.interpolate(VN)  # positions of Π and normals of Π' carried to the new vertices (midpoints)
            nrm_new = VN[n:, 3:]
            ln = np.sqrt(np.einsum("ij,ij->i", nrm_new, nrm_new))[:, None]
            nrm = np.concatenate([nrm, np.divide(nrm_new, ln, out=np.zeros_like(nrm_new), where=ln > 1e-12)])
            uv = np.concatenate([uv, placement.to_local(Vp2[n:])[:, :2]])
            ids = np.concatenate([ids, new])
            is_fixed = np.concatenate([is_fixed, info.on_border])  # the refined region's border stays too
            V, F = np.ascontiguousarray(VN[:, :3]), F2
        else:
            info = None
    d0, m0, cov = _texture_sample(rep, k, uv)
    if len(ks) == 2:
        d2, m2, cov2 = _texture_sample(rep, ks[1], uv)
        d0 = (1 - w2) * d0 + w2 * d2
        m0 = (1 - w2) * m0 + w2 * m2
        cov = np.maximum(cov, cov2)
    R = placement.rotation
    disp_w = d0 @ R.T  # local -> world directions
    norm_w = m0 @ R.T
    disp_w = rotate_between(norm_w, nrm, disp_w)  # rot(norm0, norm(Π'))
    disp_w *= weight * placement.scale
    disp_w[~is_fixed & (cov <= 0)] = 0.0
    disp_w[is_fixed] = 0.0  # the border of Π stays in place: the patch joins the surface
    out = V.copy() if info is None else V  # a refined V is already a new array
    out[ids] += disp_w
    cov = np.where(is_fixed, 0.0, cov)
    return InsertResult(out, F.copy() if info is None else F, ids, disp_w, 0 if info is None else info.n_new, cov, info)
