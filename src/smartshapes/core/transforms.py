"""Affine transforms in 3D: the ``trans``, ``rot``, ``scale`` of thesis 3.4.2.3 and the frames of 3.2.3.1.

Every constructor returns a ``(4, 4)`` homogeneous matrix (or ``(..., 4, 4)`` for batched
inputs) acting on column vectors, so the thesis's products read as written:
``M = T @ R @ S`` applies ``S`` first. Points are ``(n, 3)`` arrays; :func:`apply` maps them.

>>> import numpy as np
>>> M = rot([1, 0, 0], [0, 1, 0])
>>> np.round(apply(M, [[2.0, 0, 0]]), 12)
array([[0., 2., 0.]])
"""

from __future__ import annotations

import numpy as np

from smartshapes.errors import BadInput

__all__ = [
    "EPS",
    "unit",
    "trans",
    "translation",
    "rot",
    "rotation_between",
    "axis_angle",
    "scale",
    "scale_along",
    "compose",
    "invert",
    "apply",
    "apply_vectors",
    "frame",
    "frame_axes",
    "is_rigid",
    "is_affine",
    "matrix_to_wxyz",
    "wxyz_to_matrix",
    "any_perpendicular",
]

EPS = 1e-12


def _vec3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise BadInput(f"{name} must have 3 components in its last axis, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise BadInput(f"{name} has NaN or infinite components: {a.tolist()}")
    return a


def unit(v, *, name: str = "vector") -> np.ndarray:
    """``v / |v|`` along the last axis; a zero vector is an error."""
    a = _vec3(v, name)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n <= EPS):
        raise BadInput(f"{name} has zero length; a direction is needed")
    return a / n


def _eye(batch: tuple[int, ...]) -> np.ndarray:
    return np.broadcast_to(np.eye(4), batch + (4, 4)).copy()


def trans(t) -> np.ndarray:
    """Translation by vector ``t`` (3,) or (..., 3): ``trans(x)`` in the thesis."""
    t = _vec3(t, "translation")
    M = _eye(t.shape[:-1])
    M[..., :3, 3] = t
    return M


translation = trans


def any_perpendicular(v) -> np.ndarray:
    """A unit vector perpendicular to ``v`` (..., 3), chosen continuously away from the axes' poles."""
    v = unit(v)
    # cross with the world axis least aligned with v: never degenerate
    axis = np.zeros_like(v)
    idx = np.argmin(np.abs(v), axis=-1)
    np.put_along_axis(axis, idx[..., None], 1.0, axis=-1)
    p = np.cross(v, axis)
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


def _quat_to_rot3(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def rotation_between(a, b) -> np.ndarray:
    """The ``(3, 3)`` (or ``(..., 3, 3)``) minimal rotation taking direction ``a`` to direction ``b``.

    Built from the half-angle quaternion ``q = (1 + a.b, a x b)``, normalised, with
    ``1 + a.b = |a + b|^2 / 2`` so that nearly opposite vectors lose no precision. When ``a = -b``
    (``1 + a.b`` ~ 0, where the rotation axis is undefined) the rotation is the half turn about
    :func:`any_perpendicular` of ``a``, so the result is always a proper rotation.
    """
    a = unit(a, name="a")
    b = unit(b, name="b")
    a, b = np.broadcast_arrays(a, b)
    dot = np.sum(a * b, axis=-1)
    # 1 + a.b written as |a + b|^2 / 2: no cancellation when a ~ -b
    w = 0.5 * np.sum((a + b) ** 2, axis=-1)
    xyz = np.cross(a, b)
    # rounding leaves a component of a x b along a, which tilts the axis when a ~ -b: remove it
    xyz = xyz - np.sum(xyz * a, axis=-1, keepdims=True) * a
    # (w, a x b) stays accurate down to |a x b| ~ 1e-15; only then is the axis truly undefined
    anti = (np.linalg.norm(xyz, axis=-1) < 1e-13) & (dot < 0)
    if np.any(anti):
        perp = any_perpendicular(a)
        w = np.where(anti, 0.0, w)
        xyz = np.where(anti[..., None], perp, xyz)
    q = np.concatenate([w[..., None], xyz], axis=-1)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return _quat_to_rot3(q)


def rot(a, b, *, center=None) -> np.ndarray:
    """Rotation from vector ``a`` to vector ``b`` (thesis ``rot(a, b)``), about ``center`` (default origin)."""
    R3 = rotation_between(a, b)
    M = _eye(R3.shape[:-2])
    M[..., :3, :3] = R3
    return _about(M, center)


def axis_angle(axis, angle, *, center=None) -> np.ndarray:
    """Rotation by ``angle`` radians about ``axis`` (right-hand rule), about ``center``."""
    n = unit(axis, name="axis")
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    q = np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * n], axis=-1)
    M = _eye(q.shape[:-1])
    M[..., :3, :3] = _quat_to_rot3(q)
    return _about(M, center)


def scale(s, *, center=None) -> np.ndarray:
    """Uniform (scalar ``s``) or per-axis (``(3,)``) scaling about ``center``."""
    s = np.broadcast_to(np.asarray(s, dtype=np.float64), (3,))
    if not np.all(np.isfinite(s)):
        raise BadInput(f"scale factors must be finite, got {s.tolist()}")
    M = np.diag([*s, 1.0])
    return _about(M, center)


def scale_along(axis, s, *, center=None) -> np.ndarray:
    """Scaling of magnitude ``s`` along direction ``axis``, identity across it (thesis ``scale(a, s)``).

    The linear part is ``I + (s - 1) n n^T`` with ``n = axis / |axis|``.
    """
    n = unit(axis, name="axis")
    s = np.asarray(s, dtype=np.float64)
    if not np.all(np.isfinite(s)):
        raise BadInput(f"scale factor must be finite, got {s}")
    M = _eye(np.broadcast_shapes(n.shape[:-1], s.shape))
    M[..., :3, :3] += (s[..., None, None] - 1.0) * n[..., :, None] * n[..., None, :]
    return _about(M, center)


def _about(M: np.ndarray, center) -> np.ndarray:
    if center is None:
        return M
    c = _vec3(center, "center")
    return compose(trans(c), M, trans(-c))


def compose(*Ms) -> np.ndarray:
    """``Ms[0] @ Ms[1] @ ...``: the last transform is applied first, as in ``T x R x S``."""
    if not Ms:
        return np.eye(4)
    out = np.asarray(Ms[0], dtype=np.float64)
    for M in Ms[1:]:
        out = out @ np.asarray(M, dtype=np.float64)
    return out


def invert(M) -> np.ndarray:
    """Inverse of an affine ``(..., 4, 4)`` matrix (linear part inverted, translation mapped back)."""
    M = np.asarray(M, dtype=np.float64)
    if M.shape[-2:] != (4, 4):
        raise BadInput(f"an affine transform is a 4x4 matrix, got shape {M.shape}")
    A = M[..., :3, :3]
    det = np.linalg.det(A)
    if np.any(np.abs(det) < EPS):
        raise BadInput("this transform is singular (it flattens space) and has no inverse")
    Ai = np.linalg.inv(A)
    out = _eye(M.shape[:-2])
    out[..., :3, :3] = Ai
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Ai, M[..., :3, 3])
    return out


def apply(M, points) -> np.ndarray:
    """Map ``(n, 3)`` (or ``(3,)``) points by the affine ``M``."""
    M = np.asarray(M, dtype=np.float64)
    p = _vec3(points, "points")
    return p @ M[:3, :3].T + M[:3, 3]


def apply_vectors(M, vectors) -> np.ndarray:
    """Map directions (no translation) by the linear part of ``M``."""
    M = np.asarray(M, dtype=np.float64)
    return _vec3(vectors, "vectors") @ M[:3, :3].T


def frame_axes(x_axis, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Orthonormal axes ``(..., 3, 3)`` (columns X, Y, Z) from an X direction and an up vector.

    Thesis 3.2.3.1: X along ``x_axis``, Z the projection of ``up`` on the plane orthogonal to X,
    Y = Z x X. When ``up`` is parallel to X, Z falls back to a perpendicular of X (documented
    choice: the frame still exists and is continuous in X there).
    """
    X = unit(x_axis, name="x_axis")
    up = unit(up, name="up")
    X, up = np.broadcast_arrays(X, up)
    Z = up - np.sum(up * X, axis=-1, keepdims=True) * X
    n = np.linalg.norm(Z, axis=-1, keepdims=True)
    bad = (n < 1e-9)[..., 0]
    if np.any(bad):
        Z = np.where(bad[..., None], any_perpendicular(X), Z)
        n = np.linalg.norm(Z, axis=-1, keepdims=True)
    Z = Z / n
    # a second Gram-Schmidt pass: up nearly parallel to X leaves Z a few ulps off orthogonal
    Z = Z - np.sum(Z * X, axis=-1, keepdims=True) * X
    Z = Z / np.linalg.norm(Z, axis=-1, keepdims=True)
    Y = np.cross(Z, X)
    return np.stack([X, Y, Z], axis=-1)


def frame(origin, x_axis, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Frame-to-world matrix ``(4, 4)``: columns X, Y, Z of :func:`frame_axes`, translation ``origin``.

    ``apply(frame(o, x), [[1, 0, 0]])`` is the point one unit along X from ``o``.
    """
    o = _vec3(origin, "origin")
    R = frame_axes(x_axis, up)
    M = _eye(np.broadcast_shapes(o.shape[:-1], R.shape[:-2]))
    M[..., :3, :3] = R
    M[..., :3, 3] = o
    return M


def is_affine(M, *, atol: float = 1e-9) -> bool:
    M = np.asarray(M, dtype=np.float64)
    return M.shape[-2:] == (4, 4) and bool(np.allclose(M[..., 3, :], [0, 0, 0, 1], atol=atol))


def is_rigid(M, *, atol: float = 1e-9) -> bool:
    """True when ``M`` is a proper rigid motion (orthonormal linear part, det +1)."""
    M = np.asarray(M, dtype=np.float64)
    if not is_affine(M, atol=atol):
        return False
    A = M[..., :3, :3]
    I = np.eye(3)
    return bool(np.allclose(np.swapaxes(A, -1, -2) @ A, I, atol=atol) and np.allclose(np.linalg.det(A), 1.0, atol=atol))


def matrix_to_wxyz(R) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` (w >= 0) of a rotation given as (3,3) or the linear part of (4,4)."""
    R = np.asarray(R, dtype=np.float64)[..., :3, :3]
    # Shepperd's method, branch on the largest of the four squared components
    t = np.trace(R, axis1=-2, axis2=-1)
    cands = np.stack([1 + t, 1 + 2 * R[..., 0, 0] - t, 1 + 2 * R[..., 1, 1] - t, 1 + 2 * R[..., 2, 2] - t], axis=-1)
    k = np.argmax(cands, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    s = np.sqrt(np.maximum(np.take_along_axis(cands, k[..., None], -1)[..., 0], EPS)) * 2
    r = R
    opts = [
        np.stack([s / 4, (r[..., 2, 1] - r[..., 1, 2]) / s, (r[..., 0, 2] - r[..., 2, 0]) / s, (r[..., 1, 0] - r[..., 0, 1]) / s], -1),
        np.stack([(r[..., 2, 1] - r[..., 1, 2]) / s, s / 4, (r[..., 0, 1] + r[..., 1, 0]) / s, (r[..., 0, 2] + r[..., 2, 0]) / s], -1),
        np.stack([(r[..., 0, 2] - r[..., 2, 0]) / s, (r[..., 0, 1] + r[..., 1, 0]) / s, s / 4, (r[..., 1, 2] + r[..., 2, 1]) / s], -1),
        np.stack([(r[..., 1, 0] - r[..., 0, 1]) / s, (r[..., 0, 2] + r[..., 2, 0]) / s, (r[..., 1, 2] + r[..., 2, 1]) / s, s / 4], -1),
    ]
    for i, o in enumerate(opts):
        q = np.where((k == i)[..., None], o, q)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def wxyz_to_matrix(q) -> np.ndarray:
    """``(4, 4)`` rotation of a quaternion ``(w, x, y, z)`` (normalised here)."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise BadInput(f"a quaternion has 4 components (w, x, y, z), got shape {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n <= EPS):
        raise BadInput("a zero quaternion is not a rotation")
    M = _eye(q.shape[:-1])
    M[..., :3, :3] = _quat_to_rot3(q / n)
    return M
