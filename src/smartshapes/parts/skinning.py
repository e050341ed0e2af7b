"""Geometric fit of a substructure into its new host (thesis 3.2.3): boundary frames and skinning.

Boundary frame (3.2.3.1, Fig. 3.11) of a cut connection between part v1 (inside the
substructure) and v2 (outside), from their axis-aligned boxes BB1 and BB2:

* origin: the centre of ``BB1 n BB2``. Boxes of parts detected in contact within a tolerance may
  not overlap; the centre of ``[max(lo1, lo2), min(hi1, hi2)]`` per axis is then the centre of
  the gap between them, so the same formula is used in both cases;
* X along the line of box centres, from BB1's centre to BB2's (inside to outside);
* Z the normalised projection of world up (0, 0, 1) on the plane orthogonal to X;
* Y = Z x X (:func:`smartshapes.core.transforms.frame`; when X is vertical, Z falls back to a
  perpendicular of X). When the two centres coincide (a wheel in its tyre) X is undefined: we
  take the direction from the inside centre to the origin, else world x.

Skinning (3.2.3.2): with ``t_i = f(e1_i) f(e2_i)^-1`` the rigid map from the donor's i-th frame to
the host's, each donor vertex p moves to ``p' = sum_i w_i(p) t_i(p)`` (linear blend skinning),
``w_i(p) = d_i^-1 / sum_j d_j^-1``, ``d_i = |p - o_i|`` the distance to the donor frame origins
(normalised inverse distances; a vertex on an origin follows that frame only).

Rigid parts: the thesis averages the weights over the part's vertices. A blend of rotations with
constant weights is still not a rotation when the t_i rotate differently (LBS shrinks it, and two
frames turned 180 degrees apart blend to a singular matrix), so we keep the averaged weights
``w`` and take the rigid motion that best carries the donor frames onto the host frames under
them: weighted Procrustes (Kabsch, det +1) on each frame's origin and the tips of its three axes
scaled to half the part's diagonal (:func:`rigid_fit`). When all t_i agree it is exactly that
t_i; in general it is the rigid motion closest to the blend, and the part keeps its shape
(singular values 1).

Distortion (beyond the thesis, 3.2.5.3): per inserted part, the least-squares affine map from its
old to its new vertices gives singular values ``s``; ``stretch = max |log s|``, ``residual`` the
RMS of what the affine map does not explain over the part's diagonal, and ``misfit`` how far
the inserted boundary frames' origins land from the host's (over the part's diagonal; zero for
skinned parts, which land exactly). ``score = stretch + residual + misfit`` ranks swaps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smartshapes.core.transforms import frame, invert
from smartshapes.errors import BadInput

__all__ = [
    "boundary_frame",
    "boundary_frames",
    "frame_transforms",
    "skinning_weights",
    "linear_blend",
    "polar_rotation",
    "rigid_fit",
    "SkinningResult",
    "skin_parts",
    "frame_errors",
]

UP = np.array([0.0, 0.0, 1.0])


def boundary_frame(bb_inside: np.ndarray, bb_outside: np.ndarray, *, up: Any = UP) -> np.ndarray:
    """The ``(4, 4)`` frame-to-world matrix of a cut connection (thesis 3.2.3.1, Fig. 3.11).

    Parameters
    ----------
    bb_inside, bb_outside : (2, 3) arrays
        ``[min, max]`` boxes of the part inside the substructure (v1) and outside it (v2).
    """
    b1 = np.asarray(bb_inside, dtype=np.float64).reshape(2, 3)
    b2 = np.asarray(bb_outside, dtype=np.float64).reshape(2, 3)
    lo = np.maximum(b1[0], b2[0])
    hi = np.minimum(b1[1], b2[1])
    origin = 0.5 * (lo + hi)  # centre of BB1 n BB2 (or of the gap between the boxes)
    c1, c2 = b1.mean(axis=0), b2.mean(axis=0)
    x = c2 - c1
    scale = max(float(np.linalg.norm(b1[1] - b1[0])), float(np.linalg.norm(b2[1] - b2[0])), 1e-300)
    if np.linalg.norm(x) <= 1e-9 * scale:
        x = origin - c1
        if np.linalg.norm(x) <= 1e-9 * scale:
            x = np.array([1.0, 0.0, 0.0])
    return frame(origin, x, up)


def boundary_frames(bboxes: np.ndarray, inside: np.ndarray, outside: np.ndarray) -> np.ndarray:
    """``(L, 4, 4)`` boundary frames of the cut connections ``(inside[i], outside[i])``."""
    return np.stack([boundary_frame(bboxes[a], bboxes[b]) for a, b in zip(np.asarray(inside).tolist(), np.asarray(outside).tolist())])


def frame_transforms(frames_from: np.ndarray, frames_to: np.ndarray) -> np.ndarray:
    """``t_i = F_to_i F_from_i^-1``: the rigid maps taking each donor frame onto its host frame."""
    return np.einsum("kij,kjl->kil", frames_to, invert(frames_from))


def skinning_weights(points: np.ndarray, origins: np.ndarray, *, power: float = 1.0) -> np.ndarray:
    """Normalised inverse-distance weights ``(n, L)`` of points to frame origins (rows sum to 1).

    ``w_i(p) = d_i^-power / sum_j d_j^-power`` (thesis 3.2.3.2 with power 1); a point on an
    origin gets weight 1 there.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    O = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    if len(O) == 0:
        raise BadInput("skinning needs at least one boundary frame")
    d = np.linalg.norm(P[:, None, :] - O[None, :, :], axis=2)
    scale = max(float(np.abs(O).max()), float(np.abs(P).max()) if len(P) else 0.0, 1.0)
    at = d <= 1e-12 * scale
    with np.errstate(divide="ignore"):
        w = np.where(at, 0.0, d ** -float(power))
    hit = at.any(axis=1)
    w[hit] = at[hit].astype(np.float64)
    return w / w.sum(axis=1, keepdims=True)  # 3.2.3.2: normalised inverse distances


def linear_blend(points: np.ndarray, transforms: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``p' = sum_i w_i (R_i p + t_i)`` for every point (linear blend skinning)."""
    P = np.asarray(points, dtype=np.float64)
    A = np.einsum("ni,ijk->njk", weights, transforms)  # (n, 4, 4) blended affine per point
    return np.einsum("njk,nk->nj", A[:, :3, :3], P) + A[:, :3, 3]


def rigid_fit(V: np.ndarray, frames_from: np.ndarray, frames_to: np.ndarray, *, weights: np.ndarray | None = None) -> np.ndarray:
    """The ``(4, 4)`` rigid motion of a rigid part (see the module docstring).

    Weighted Procrustes over the points ``o_i`` and ``o_i + h X_i``, ``o_i + h Y_i``, ``o_i + h Z_i``
    of every frame (h = half the part's diagonal), weighted by the part's averaged skinning
    weights (or by ``weights``, (L,)).
    """
    V = np.asarray(V, dtype=np.float64)
    w = skinning_weights(V, frames_from[:, :3, 3]).mean(axis=0) if weights is None else np.asarray(weights, dtype=np.float64)
    h = 0.5 * float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0

    def pts(F: np.ndarray) -> np.ndarray:
        o = F[:, :3, 3]
        return np.concatenate([o, o + h * F[:, :3, 0], o + h * F[:, :3, 1], o + h * F[:, :3, 2]])

    P, Q = pts(frames_from), pts(frames_to)
    W = np.tile(w, 4)
    W = W / W.sum()
    cp, cq = W @ P, W @ Q
    H = ((P - cp) * W[:, None]).T @ (Q - cq)
    R = polar_rotation(H.T)
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = cq - R @ cp
    return M


def polar_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation of the polar decomposition of a (3, 3) matrix (closest rotation, det +1)."""
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=np.float64))
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    return U @ D @ Vt


@dataclass
class SkinningResult:
    """Output of :func:`skin_parts`: moved vertices and the per-part measures."""

    vertices: list[np.ndarray]
    part_transforms: list[np.ndarray | None]  # (4, 4) for rigid parts, None for skinned ones
    stretch: np.ndarray
    residual: np.ndarray
    misfit: float
    transforms: np.ndarray  # (L, 4, 4) the t_i
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def score(self) -> float:
        """``max stretch + max residual + misfit`` (dimensionless; 0 for a perfect fit)."""
        s = float(self.stretch.max()) if len(self.stretch) else 0.0
        r = float(self.residual.max()) if len(self.residual) else 0.0
        return s + r + float(self.misfit)


def _affine_measures(V0: np.ndarray, V1: np.ndarray) -> tuple[float, float]:
    """``(stretch, residual)`` of the least-squares affine map V0 -> V1 (see module doc)."""
    c0, c1 = V0.mean(axis=0), V1.mean(axis=0)
    X, Y = V0 - c0, V1 - c1
    diag = float(np.linalg.norm(V0.max(axis=0) - V0.min(axis=0))) or 1.0
    if len(V0) < 4 or np.linalg.matrix_rank(X, tol=1e-9 * diag) < 3:
        # flat or degenerate part: measure the stretch along its own span only
        U, s, Vt = np.linalg.svd(X, full_matrices=False)
        keep = s > 1e-9 * diag
        if not keep.any():
            return 0.0, 0.0
        B = Vt[keep].T  # (3, r)
        A, *_ = np.linalg.lstsq(X @ B, Y, rcond=None)  # (r, 3)
        sv = np.linalg.svd(A, compute_uv=False)
        res = Y - (X @ B) @ A
    else:
        A, *_ = np.linalg.lstsq(X, Y, rcond=None)
        sv = np.linalg.svd(A, compute_uv=False)
        res = Y - X @ A
    sv = np.maximum(sv, 1e-300)
    return float(np.abs(np.log(sv)).max()), float(np.sqrt((res**2).sum(axis=1).mean()) / diag)


def skin_parts(
    vertices: list[np.ndarray],
    rigid: np.ndarray,
    frames_from: np.ndarray,
    frames_to: np.ndarray,
    *,
    inside_parts: np.ndarray | None = None,
    power: float = 1.0,
    group_rigid: bool = True,
) -> SkinningResult:
    """Move a substructure's parts from the donor's boundary frames onto the host's (3.2.3.2).

    Parameters
    ----------
    vertices : list of (n_k, 3) arrays
        The substructure's parts in the donor's coordinates.
    rigid : (K,) bool
        Parts moved rigidly (averaged weights, polar rotation).
    frames_from, frames_to : (L, 4, 4)
        Donor and host boundary frames, in cut order.
    inside_parts : (L,) int, optional
        Position (0..K-1) of the part inside the substructure at each cut connection; used to
        measure where the moved part takes the frame origin (``misfit``).
    power : float
        Exponent of the inverse distances (1 in the thesis).
    group_rigid : bool
        Move an all-rigid substructure as one rigid body (see the module docstring).
    """
    T = frame_transforms(frames_from, frames_to)
    O = frames_from[:, :3, 3]
    out: list[np.ndarray] = []
    part_T: list[np.ndarray | None] = []
    stretch = np.zeros(len(vertices))
    residual = np.zeros(len(vertices))
    rigid = np.asarray(rigid, dtype=bool)
    whole = None
    if group_rigid and len(vertices) > 1 and rigid.all():
        whole = rigid_fit(
            np.concatenate([np.asarray(v, dtype=np.float64) for v in vertices]),
            frames_from,
            frames_to,
            weights=np.full(len(frames_from), 1.0 / len(frames_from)),
        )
    for k, V in enumerate(vertices):
        V = np.asarray(V, dtype=np.float64)
        if rigid[k]:
            M = whole if whole is not None else rigid_fit(V, frames_from, frames_to)
            out.append(V @ M[:3, :3].T + M[:3, 3])
            part_T.append(M)
        else:
            W = skinning_weights(V, O, power=power)
            V1 = linear_blend(V, T, W)
            out.append(V1)
            part_T.append(None)
            stretch[k], residual[k] = _affine_measures(V, V1)
    misfit = 0.0
    if inside_parts is not None:
        target = frames_to[:, :3, 3]
        for i, k in enumerate(np.asarray(inside_parts).tolist()):
            if part_T[k] is not None:
                moved = part_T[k][:3, :3] @ O[i] + part_T[k][:3, 3]
            else:
                moved = linear_blend(O[i : i + 1], T, skinning_weights(O[i : i + 1], O, power=power))[0]
            V = np.asarray(vertices[k])
            diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
            misfit = max(misfit, float(np.linalg.norm(moved - target[i])) / diag)
    return SkinningResult(out, part_T, stretch, residual, misfit, T)


def frame_errors(frames_a: np.ndarray, frames_b: np.ndarray, *, scale: float = 1.0) -> dict[str, float]:
    """How far two sets of frames differ: max origin distance (absolute and over ``scale``) and axis angle (deg)."""
    d = np.linalg.norm(frames_a[:, :3, 3] - frames_b[:, :3, 3], axis=1)
    R = np.einsum("kji,kjl->kil", frames_a[:, :3, :3], frames_b[:, :3, :3])
    # |R - I|_F = 2 sqrt(2) sin(theta / 2): accurate for tiny angles, unlike arccos of the trace
    f = np.linalg.norm(R - np.eye(3), axis=(1, 2))
    ang = np.degrees(2.0 * np.arcsin(np.clip(f / (2.0 * np.sqrt(2.0)), 0.0, 1.0)))
    return {
        "origin_max": float(d.max()) if len(d) else 0.0,
        "origin_rel_max": float(d.max() / scale) if len(d) else 0.0,
        "axis_deg_max": float(ang.max()) if len(ang) else 0.0,
    }
