"""Representation of space-time features, independent of the source animation (thesis 4.3.4).

A space-time feature ``F_i = (F_i^t)`` becomes a :class:`FeatureRepresentation`: one frame
representation per source frame, each either

* a :class:`MeshFrame` ``M(F_i^t)`` when the frame feature's surface is closed (a droplet, the
  falling drop): a copy of its mesh; or
* a :class:`TextureFrame` ``(τ_d(F_i^t), τ_n(F_i^t))`` when it has a boundary (a wave, the crown):
  the displacement ``disp = pos(S) - pos(S')`` (Eq. 4.23) from the smooth version ``S'`` of its
  surface ``S`` to ``S``, and the normals of ``S'``, sampled into two textures.

Choices the thesis leaves open (documented, tested in ``tests/fluids/test_representation.py``):

* ``S`` is the frame feature dilated by ``margin`` rings (default 2), so the displacement decays to
  zero inside the patch instead of being cut at the curvature threshold; ``S'`` is the harmonic
  smoothing of ``S`` with its border fixed (:func:`smartshapes.fluids.patch.smooth_part`).
* **Local frame.** The whole space-time feature has one orthonormal frame: the normal axis ``n``
  is the area-weighted mean normal of the ``S'`` patches (the underlying surface's normal; ``up``
  if the feature is only meshes), ``u`` is the world x axis (or z) made orthogonal to ``n``, and
  ``v = n × u``; its origin is the centre of mass of the first frame feature. Every position,
  displacement and normal is stored in these local coordinates, so a representation can be placed
  anywhere with any orientation.
* **Parameterisation.** Each ``S'`` patch is projected orthographically on the local (u, v)
  plane (``S'`` is a harmonic, hence nearly flat, membrane over the patch border), in a square of
  half-side ``half_size`` centred on the frame feature's centre of mass. The texture size is
  ``texture_size`` (default: the power of two nearest ``1.5 sqrt(vertices of S)``, clamped to
  16..128), rasterised with linear interpolation inside each triangle and a z-buffer along ``n``.
  Texels no triangle covers have ``mask = 0`` and zero displacement.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np

from smartshapes.core import morphology
from smartshapes.core.mesh import inverse_map, vertex_normals
from smartshapes.errors import BadInput
from smartshapes.fluids import operators as ops
from smartshapes.fluids.patch import part_border, rasterise_uv, smooth_part
from smartshapes.fluids.segmentation import FrameFeature

__all__ = [
    "MeshFrame",
    "TextureFrame",
    "FrameRep",
    "FeatureRepresentation",
    "represent_feature",
    "feature_patch",
    "open_patches",
    "auto_texture_size",
]


@dataclass(eq=False)
class MeshFrame:
    """``M(F_i^t)``: the mesh of a closed frame feature, in the feature's local coordinates."""

    frame: int  #: source frame index
    vertices: np.ndarray  #: (k, 3) float32, local coordinates
    faces: np.ndarray  #: (m, 3) int32
    centre: np.ndarray  #: (3,) centre of mass, local coordinates
    kind: str = "mesh"


@dataclass(eq=False)
class TextureFrame:
    """``(τ_d, τ_n)``: displacement and normal textures of an open frame feature (local coordinates)."""

    frame: int  #: source frame index
    centre: np.ndarray  #: (3,) centre of mass of the frame feature, local coordinates
    half_size: float  #: the texture covers ``centre[:2] ± half_size`` in (u, v), length units
    disp: np.ndarray  #: (R, R, 3) float32, τ_d, displacement S' -> S, local coordinates
    normal: np.ndarray  #: (R, R, 3) float32, τ_n, unit normals of S', local coordinates
    mask: np.ndarray  #: (R, R) bool, texels covered by S'
    height: float = 0.0  #: extent of S along n (bounding box), length units
    base: float = 0.0  #: mean n coordinate of S' (the underlying surface's level), local coordinates
    kind: str = "texture"

    @property
    def size(self) -> int:
        return int(self.disp.shape[0])

    @property
    def lo(self) -> np.ndarray:
        return self.centre[:2] - self.half_size

    @property
    def step(self) -> float:
        return 2.0 * self.half_size / self.size

    def displacement_quantile(self, q: float) -> float:
        """The q-quantile of |τ_d| over the covered texels (an area-weighted statistic of S'), length units."""
        d = np.linalg.norm(self.disp, axis=2)[self.mask]
        return float(np.quantile(d, q)) if d.size else 0.0

    def max_displacement(self) -> float:
        """Largest |τ_d| over covered texels, length units."""
        d = np.linalg.norm(self.disp, axis=2)[self.mask]
        return float(d.max()) if d.size else 0.0


FrameRep = Union[MeshFrame, TextureFrame]


@dataclass(eq=False)
class FeatureRepresentation:
    """A space-time feature independent of its animation: "the current feature" of 4.3.5.

    Attributes
    ----------
    frames : list of MeshFrame / TextureFrame, one per consecutive source frame
    axes : (3, 3) rows u, v, n of the local frame, in the source's world coordinates
    origin : (3,) the local frame's origin in the source's world coordinates
    offsets : (T, 3) per-frame trajectory edits in local coordinates (added to each frame's centre)
    source : str, where it was copied from (informative)
    feature_id : int, its id there (informative)
    fps : float, frame rate of the source (informative, 0 if unknown)
    """

    frames: list[FrameRep]
    axes: np.ndarray
    origin: np.ndarray
    offsets: np.ndarray = field(default=None)  # type: ignore[assignment]
    source: str = ""
    feature_id: int = -1
    fps: float = 0.0

    def __post_init__(self) -> None:
        if not self.frames:
            raise BadInput("a feature representation needs at least one frame")
        self.axes = np.asarray(self.axes, dtype=np.float64).reshape(3, 3)
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        if self.offsets is None:
            self.offsets = np.zeros((len(self.frames), 3))
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(len(self.frames), 3)

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def first_frame(self) -> int:
        return self.frames[0].frame

    @property
    def kinds(self) -> str:
        """One letter per frame: ``m`` mesh, ``t`` texture."""
        return "".join("m" if f.kind == "mesh" else "t" for f in self.frames)

    def centres(self) -> np.ndarray:
        """(T, 3) trajectory of the frame centres, local coordinates, trajectory edits included."""
        return np.array([f.centre for f in self.frames]) + self.offsets

    def move_frame(self, k: int, delta) -> None:
        """Trajectory editing (4.3.5): move frame ``k``'s representation by ``delta`` (local coordinates)."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= int(k) < len(self.frames):
            raise BadInput(f"trajectory edit: frame index must be in 0..{len(self.frames) - 1}, got {k!r}")
        d = np.asarray(delta, dtype=np.float64).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise BadInput(f"trajectory edit: delta must be three finite numbers, got {delta!r}")
        self.offsets[int(k)] += d

    def anchor(self) -> np.ndarray:
        """The local point pasted at the paste position: the foot of the first texture frame's centre
        on its underlying surface ``(c_u, c_v, base)``, or the first mesh frame's centre when the
        feature has no texture frame."""
        for f in self.frames:  # trajectory edits move frames relative to this fixed anchor
            if f.kind == "texture":
                return np.array([f.centre[0], f.centre[1], f.base])
        return np.array(self.frames[0].centre, dtype=np.float64)

    def to_world(self, q: np.ndarray) -> np.ndarray:
        """Local coordinates -> the source's world coordinates."""
        return self.origin + np.asarray(q) @ self.axes

    def max_displacements(self) -> np.ndarray:
        """(T,) largest |τ_d| per frame (0 for mesh frames)."""
        return np.array([f.max_displacement() if f.kind == "texture" else 0.0 for f in self.frames])


def auto_texture_size(n_vertices: int) -> int:
    """The default texture size for a patch of ``n_vertices``: a power of two in 16..128."""
    target = 1.5 * np.sqrt(max(int(n_vertices), 1))
    return int(np.clip(2 ** np.round(np.log2(target)), 16, 128))


@dataclass
class _Patch:
    ids: np.ndarray
    S: np.ndarray  # (k, 3) positions of S
    Sp: np.ndarray  # (k, 3) positions of S'
    faces: np.ndarray  # (m, 3) local indices
    normals: np.ndarray  # (k, 3) normals of S'


def feature_patch(V: np.ndarray, F: np.ndarray, ff: FrameFeature, *, margin: int = 2, detector=None) -> _Patch:
    """The surface ``S`` of an open frame feature (dilated by ``margin`` rings) and its smooth ``S'``."""
    if detector is None:
        indptr, indices, fc = ops.vertex_neighbours(F, len(V))
        mb = ops.mesh_boundary_vertices(indptr, fc)
    else:
        indptr, indices, mb = detector.indptr, detector.indices, detector.mesh_boundary
    A = ops.adjacency_matrix(indptr, indices)
    mask = np.zeros(len(V), dtype=bool)
    mask[ff.vertex_ids] = True
    grown = morphology.dilate(A, mask, margin) if margin else mask
    fixed = part_border(indptr, indices, grown, mb)
    if not fixed.any():  # the dilation closed it (a whole component): use the feature itself
        grown = mask
        fixed = part_border(indptr, indices, grown, mb)
    ids = np.flatnonzero(grown)
    Sp = smooth_part(V, indptr, indices, ids, fixed)
    old_to_new = inverse_map(ids, len(V))
    keep = grown[F].all(axis=1)
    faces = old_to_new[F[keep]]
    normals = vertex_normals(Sp, faces) if len(faces) else np.zeros_like(Sp)
    return _Patch(ids, V[ids].astype(np.float64), Sp, faces, normals)


def _local_frame(normal: np.ndarray) -> np.ndarray:
    n = normal / np.linalg.norm(normal)
    u = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(u) < 1e-6:
        u = np.array([0.0, 0.0, 1.0]) - n[2] * n
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(n, u), n])


def open_patches(frames: list[tuple[np.ndarray, np.ndarray, FrameFeature]], *, margin: int = 2) -> tuple[list[_Patch | None], np.ndarray]:
    """The patch ``(S, S')`` of every open frame feature (None for closed ones), and the sum of their ``S'`` face normals (area-weighted)."""
    patches: list[_Patch | None] = []
    nsum = np.zeros(3)
    for V, F, ff in frames:
        if ff.closed:
            patches.append(None)
            continue
        p = feature_patch(V, F, ff, margin=margin)
        patches.append(p)
        if len(p.faces):
            e1 = p.Sp[p.faces[:, 1]] - p.Sp[p.faces[:, 0]]
            e2 = p.Sp[p.faces[:, 2]] - p.Sp[p.faces[:, 0]]
            nsum += np.cross(e1, e2).sum(axis=0)  # area-weighted mean normal of S'
    return patches, nsum


def represent_feature(
    frames: list[tuple[np.ndarray, np.ndarray, FrameFeature]],
    *,
    margin: int = 2,
    texture_size: int | None = None,
    up=(0.0, 1.0, 0.0),
    source: str = "",
    feature_id: int = -1,
    fps: float = 0.0,
    axes: np.ndarray | None = None,
    origin: np.ndarray | None = None,
    patches: list | None = None,
) -> FeatureRepresentation:
    """Copy (4.3.5): build the representation of a space-time feature.

    Parameters
    ----------
    frames : list of (V, F, frame feature), the feature's frames in time order
    margin : int, rings of dilation around each open frame feature (module docstring)
    texture_size : int, texture resolution R (default :func:`auto_texture_size` per frame)
    up : (3,), the normal axis when the feature has no open frame
    axes, origin : (3, 3) and (3,), optional, a local frame to use instead of the feature's own
        (a feature group shares one, :func:`smartshapes.fluids.groups.copy_group`)
    patches : the :func:`open_patches` of ``frames``, if already computed

    Returns
    -------
    FeatureRepresentation
    """
    if not frames:
        raise BadInput("cannot represent an empty feature")
    if texture_size is not None and (
        isinstance(texture_size, bool) or not isinstance(texture_size, (int, np.integer)) or not 4 <= texture_size <= 1024
    ):
        raise BadInput(f"texture_size must be a whole number in 4..1024, got {texture_size!r}")
    if patches is None:
        patches, nsum = open_patches(frames, margin=margin)
    else:
        nsum = np.zeros(3)
    if axes is None:
        normal = nsum if np.linalg.norm(nsum) > 1e-12 else np.asarray(up, dtype=np.float64)
        axes = _local_frame(normal)
    axes = np.asarray(axes, dtype=np.float64).reshape(3, 3)
    origin = np.asarray(frames[0][2].centroid if origin is None else origin, dtype=np.float64).reshape(3)
    reps: list[FrameRep] = []
    for (V, F, ff), p in zip(frames, patches):
        centre = (np.asarray(ff.centroid) - origin) @ axes.T
        if p is None:
            from smartshapes.core.mesh import submesh

            Vs, Fs, _, _ = submesh(V, F, ff.vertex_ids)
            reps.append(MeshFrame(ff.frame, ((Vs - origin) @ axes.T).astype(np.float32), Fs.astype(np.int32), centre))
            continue
        q = (p.Sp - origin) @ axes.T  # S' in local coordinates
        disp = (p.S - p.Sp) @ axes.T  # Eq. 4.23, local coordinates
        nrm = p.normals @ axes.T
        uv = q[:, :2]
        half = float(np.abs(uv - centre[:2]).max()) * 1.02 + 1e-9
        R = texture_size or auto_texture_size(len(p.ids))
        lo = centre[:2] - half
        step = 2 * half / R
        tex, cover = rasterise_uv(uv, q[:, 2], p.faces, np.concatenate([disp, nrm], axis=1), R, lo, step)
        nt = tex[..., 3:]
        ln = np.linalg.norm(nt, axis=2, keepdims=True)
        nt = np.divide(nt, ln, out=np.zeros_like(nt), where=ln > 1e-12)
        ql = (p.S - origin) @ axes.T
        reps.append(
            TextureFrame(
                ff.frame,
                centre,
                half,
                tex[..., :3].astype(np.float32),
                nt.astype(np.float32),
                cover,
                float(ql[:, 2].max() - ql[:, 2].min()),
                float(q[:, 2].mean()),
            )
        )
    return FeatureRepresentation(reps, axes, origin, None, source, int(feature_id), float(fps))
