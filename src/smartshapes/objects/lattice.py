"""Point layouts of the library's distributions: a jittered hexagonal lattice and densified outlines (thesis 3.4.4.4).

A forest's trees and a village's houses start on a jittered hexagonal lattice (spacing ``a``,
each point moved by up to ``jitter a`` in a random direction) in a square: a quasi-uniform
distribution whose smallest distance is at least ``(1 - 2 jitter) a`` and whose largest empty
circle is about ``a / sqrt(3) + jitter a``. Outlines are counter-clockwise polygons, densified so
that a sculpt can bend them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hex_points", "rectangle_boundary", "square_boundary"]


def hex_points(n: int, spacing: float, *, rng: np.random.Generator, jitter: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """About ``n`` jittered hexagonal-lattice points (k, 2) in a square centred on the origin, and their outline.

    The outline (a counter-clockwise polygon) runs through the first and last point of every
    lattice row, slightly outside, so the points fill it with no empty margin (a straight outline
    would leave half-spacing gaps where alternate rows end).
    """
    side = float(np.sqrt(n * spacing * spacing * np.sqrt(3.0) / 2.0))
    dy = spacing * np.sqrt(3) / 2
    rows = max(2, int(round(side / dy)) + 1)
    cols = max(2, int(round(side / spacing)) + 1)
    j, i = np.mgrid[0:rows, 0:cols]
    x = (i + 0.5 * (j % 2)) * spacing - 0.5 * (cols - 0.5) * spacing
    y = j * dy - 0.5 * (rows - 1) * dy
    P = np.column_stack([x.ravel(), y.ravel()])
    ang = rng.uniform(0, 2 * np.pi, len(P))
    rad = jitter * spacing * np.sqrt(rng.uniform(0, 1, len(P)))
    P = P + np.column_stack([np.cos(ang), np.sin(ang)]) * rad[:, None]
    G = P.reshape(rows, cols, 2)
    chain = np.concatenate([G[0], G[1:, -1], G[-1, ::-1][1:], G[-2:0:-1, 0]])
    c = P.mean(axis=0)
    outline = c + (chain - c) * (1.0 + 1e-6)
    return P, outline


def rectangle_boundary(lo, hi, *, per_edge: int = 24) -> np.ndarray:
    """(4 per_edge, 2) counter-clockwise outline of the rectangle ``lo``-``hi`` (densified, so a sculpt can bend it)."""
    (x0, y0), (x1, y1) = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    t = np.arange(per_edge) / per_edge
    edges = [
        np.column_stack([x0 + (x1 - x0) * t, np.full(per_edge, y0)]),
        np.column_stack([np.full(per_edge, x1), y0 + (y1 - y0) * t]),
        np.column_stack([x1 - (x1 - x0) * t, np.full(per_edge, y1)]),
        np.column_stack([np.full(per_edge, x0), y1 - (y1 - y0) * t]),
    ]
    return np.concatenate(edges)


def square_boundary(side: float, *, per_edge: int = 24, center=(0.0, 0.0)) -> np.ndarray:
    """(4 per_edge, 2) counter-clockwise outline of a square of the given side (densified)."""
    c = np.asarray(center, dtype=np.float64)
    return rectangle_boundary(c - side / 2, c + side / 2, per_edge=per_edge)
