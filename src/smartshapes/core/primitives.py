"""Mesh primitives built with NumPy alone, for many shapes at once: capped cylinders.

The branch cylinders of the example tree (:mod:`smartshapes.objects.tree`) and of the grammars'
renders and deformations share this layout, so it lives in ``core`` (a tool never imports
``examples``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["UP", "cylinders"]

#: the world's up axis (+z)
UP = np.array([0.0, 0.0, 1.0])


def cylinders(S: np.ndarray, E: np.ndarray, R: np.ndarray, sides: int) -> tuple[np.ndarray, np.ndarray]:
    """Capped cylinders, all at once: vertices (n * (2 sides + 2), 3) and faces (n * 4 sides, 3), outward.

    Per cylinder the vertices are the ``sides`` ring at ``start``, the ring at ``end``, then the
    two cap centres.
    """
    n = len(S)
    axis = E - S
    length = np.linalg.norm(axis, axis=1)
    a = np.where(length[:, None] > 1e-300, axis / np.maximum(length, 1e-300)[:, None], UP)
    # (u, v, a) right-handed orthonormal frame per branch, u from the world axis least aligned with a
    helper = np.zeros_like(a)
    helper[np.arange(n), np.argmin(np.abs(a), axis=1)] = 1.0
    u = np.cross(a, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(a, u)
    theta = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(theta)[None, :, None] * u[:, None, :] + np.sin(theta)[None, :, None] * v[:, None, :]  # (n, s, 3)
    ring *= R[:, None, None]
    V = np.concatenate([S[:, None] + ring, E[:, None] + ring, S[:, None], E[:, None]], axis=1)  # (n, 2s+2, 3)

    k = np.arange(sides)
    k1 = (k + 1) % sides
    b0, b1, t0, t1 = k, k1, sides + k, sides + k1
    cb, ct = np.full(sides, 2 * sides), np.full(sides, 2 * sides + 1)
    local = np.concatenate(
        [
            np.column_stack([b0, b1, t1]),  # side, outward since (u, v, a) is right-handed
            np.column_stack([b0, t1, t0]),
            np.column_stack([cb, b1, b0]),  # bottom cap faces -a
            np.column_stack([ct, t0, t1]),  # top cap faces +a
        ]
    )
    F = local[None, :, :] + (np.arange(n) * (2 * sides + 2))[:, None, None]
    return V.reshape(-1, 3), F.reshape(-1, 3).astype(np.int64)
