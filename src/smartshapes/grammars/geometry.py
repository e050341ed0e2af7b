"""Small vectorised geometry the library rules share (segments, cylinders, gathers).

All functions work on arrays of many items at once; none creates a Python object per item.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from smartshapes.core.element import Element

__all__ = ["gather", "gather_scalar", "segment_distance", "branch_frames_matrix", "circumcircles"]


def gather(elements: Sequence[Element], name: str) -> np.ndarray:
    """(n, 3) stack of the (3,) parameter ``name`` of each element."""
    if not elements:
        return np.zeros((0, 3))
    vals = [e.params[name] for e in elements]
    try:
        out = np.concatenate(vals).astype(np.float64, copy=False)  # faster than np.array on many small arrays
    except ValueError:
        out = np.array(vals, dtype=np.float64)
    return out.reshape(len(elements), 3)


def gather_scalar(elements: Sequence[Element], name: str, default: float | None = None) -> np.ndarray:
    """(n,) float parameter ``name`` of each element (``default`` where absent, if given)."""
    if default is None:
        return np.array([float(e.params[name]) for e in elements], dtype=np.float64)
    return np.array([float(e.params.get(name, default)) for e in elements], dtype=np.float64)


def segment_distance(P0: np.ndarray, P1: np.ndarray, Q0: np.ndarray, Q1: np.ndarray) -> np.ndarray:
    """(m,) distances between segments ``[P0, P1]`` and ``[Q0, Q1]`` (each (m, 3)), robust to degeneracy.

    The closest-point parameters are found by the classic clamped solve (Ericson, *Real-Time
    Collision Detection*, 5.1.9), vectorised.
    """
    d1 = P1 - P0
    d2 = Q1 - Q0
    r = P0 - Q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    eps = 1e-18
    s = np.where(denom > eps * np.maximum(a * e, eps), np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0.0, 1.0), 0.0)
    s = np.where(a <= eps, 0.0, s)
    t = np.where(e > eps, (b * s + f) / np.where(e > eps, e, 1.0), 0.0)
    # clamp t and recompute s where t left [0, 1]
    lo, hi = t < 0.0, t > 1.0
    t = np.clip(t, 0.0, 1.0)
    s_lo = np.where(a > eps, np.clip(-c / np.where(a > eps, a, 1.0), 0.0, 1.0), 0.0)
    s_hi = np.where(a > eps, np.clip((b - c) / np.where(a > eps, a, 1.0), 0.0, 1.0), 0.0)
    s = np.where(lo, s_lo, np.where(hi, s_hi, s))
    C1 = P0 + s[:, None] * d1
    C2 = Q0 + t[:, None] * d2
    return np.linalg.norm(C1 - C2, axis=1)


def branch_frames_matrix(S: np.ndarray, E: np.ndarray, S2: np.ndarray, E2: np.ndarray) -> np.ndarray:
    """(n, 4, 4) matrices ``M = T R S`` of thesis 3.4.2.3 taking each segment ``[S, E]`` to ``[S2, E2]``.

    ``T = trans(S2 - S)``, ``R = rot(u, u2)``, ``S = scale(u, |E2 - S2| / |E - S|)`` about ``S``
    (the thesis leaves the centre of ``R`` and ``S`` implicit; they act about ``p_start`` so that
    ``M p_start = d(p_start)`` and ``M p_end = d(p_end)``). The map keeps a cylinder of axis
    ``[S, E]`` a cylinder of the same radius around ``[S2, E2]``.
    """
    from smartshapes.core.transforms import rotation_between

    a = E - S
    b = E2 - S2
    la = np.linalg.norm(a, axis=1)
    lb = np.linalg.norm(b, axis=1)
    u = a / la[:, None]
    R = rotation_between(a, b)  # (n, 3, 3)
    s = lb / la
    Sc = np.eye(3)[None] + (s - 1.0)[:, None, None] * u[:, :, None] * u[:, None, :]
    L = R @ Sc
    M = np.zeros((len(S), 4, 4))
    M[:, :3, :3] = L
    M[:, :3, 3] = S2 - np.einsum("nij,nj->ni", L, S)
    M[:, 3, 3] = 1.0
    return M


def circumcircles(P: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (m, 2) and radii (m,) of the circumcircles of triangles ``tri`` (m, 3) over 2D points ``P``."""
    A, B, C = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
    b = B - A
    c = C - A
    d = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    bb = np.einsum("ij,ij->i", b, b)
    cc = np.einsum("ij,ij->i", c, c)
    safe = np.where(np.abs(d) > 1e-300, d, np.inf)
    ux = (c[:, 1] * bb - b[:, 1] * cc) / safe
    uy = (b[:, 0] * cc - c[:, 0] * bb) / safe
    centre = A + np.column_stack([ux, uy])
    radius = np.hypot(ux, uy)
    radius = np.where(np.isfinite(safe), radius, np.inf)
    return centre, radius
