"""Heightmaps: regular elevation grids shared by the terrain-based tools (waterfalls, worldbrush maps).

Conventions (those of the real DEMs in ``shared/data/terrain``): ``z[0]`` is the **north** row and
``z[:, 0]`` the **west** column; ``origin`` is the south-west (lower-left) corner of the grid
*cells*, as in ESRI ASCII ``xllcorner``/``yllcorner``; cell centres sit half a cell inside it.
World axes: x east, y north, z up. Missing data is ``NaN``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smartshapes.errors import BadInput

__all__ = ["Heightmap"]


@dataclass(eq=False)
class Heightmap:
    """A regular elevation grid.

    Parameters
    ----------
    z : (rows, cols) float array
        Elevations (metres, or any unit shared with ``cell_size``); NaN marks nodata.
        Row 0 is north, column 0 is west.
    cell_size : float or (dx, dy)
        Cell width east-west and north-south, in world units (> 0).
    origin : (x0, y0)
        World coordinates of the south-west corner of the south-west cell.
    source : str
        Where the grid came from (a path, or a generator description), for messages.
    """

    z: np.ndarray
    cell_size: tuple[float, float] = (1.0, 1.0)
    origin: tuple[float, float] = (0.0, 0.0)
    source: str = "<memory>"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        z = np.asarray(self.z, dtype=np.float64)
        if z.ndim != 2 or min(z.shape) < 2:
            raise BadInput(f"{self.source}: a heightmap needs a 2D grid of at least 2x2 cells, got shape {z.shape}")
        if np.isinf(z).any():
            raise BadInput(f"{self.source}: heightmap has infinite values; use NaN for nodata")
        cs = np.broadcast_to(np.asarray(self.cell_size, dtype=np.float64), (2,))
        if not np.all(np.isfinite(cs)) or np.any(cs <= 0):
            raise BadInput(f"{self.source}: cell size must be positive, got {self.cell_size}")
        self.z = z
        self.cell_size = (float(cs[0]), float(cs[1]))
        self.origin = (float(self.origin[0]), float(self.origin[1]))

    # --- geometry -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.z.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the cell edges, world units."""
        rows, cols = self.shape
        dx, dy = self.cell_size
        x0, y0 = self.origin
        return (x0, x0 + cols * dx, y0, y0 + rows * dy)

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """World x of each column (cols,) and world y of each row (rows,), row 0 north."""
        rows, cols = self.shape
        dx, dy = self.cell_size
        x0, y0 = self.origin
        xs = x0 + (np.arange(cols) + 0.5) * dx
        ys = y0 + (rows - np.arange(rows) - 0.5) * dy
        return xs, ys

    def world_to_index(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fractional (row, col) of world points, cell centres at integers."""
        rows, _ = self.shape
        dx, dy = self.cell_size
        x0, y0 = self.origin
        col = (np.asarray(x, dtype=np.float64) - x0) / dx - 0.5
        row = rows - 0.5 - (np.asarray(y, dtype=np.float64) - y0) / dy
        return row, col

    def sample(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear height at world points (clamped to the grid; NaN propagates)."""
        row, col = self.world_to_index(x, y)
        rows, cols = self.shape
        row = np.clip(row, 0, rows - 1)
        col = np.clip(col, 0, cols - 1)
        r0 = np.minimum(np.floor(row).astype(np.intp), rows - 2)
        c0 = np.minimum(np.floor(col).astype(np.intp), cols - 2)
        fr, fc = row - r0, col - c0
        z = self.z
        return z[r0, c0] * (1 - fr) * (1 - fc) + z[r0, c0 + 1] * (1 - fr) * fc + z[r0 + 1, c0] * fr * (1 - fc) + z[r0 + 1, c0 + 1] * fr * fc

    def gradient(self) -> tuple[np.ndarray, np.ndarray]:
        """(dz/dx, dz/dy) per cell, world units (central differences; y points north)."""
        gy_rows, gx = np.gradient(self.z, self.cell_size[1], self.cell_size[0])
        return gx, -gy_rows  # rows run south, so d/dy = -d/drow

    def slope_degrees(self) -> np.ndarray:
        """Slope angle per cell in degrees."""
        gx, gy = self.gradient()
        return np.degrees(np.arctan(np.hypot(gx, gy)))

    def stats(self) -> dict:
        """Summary numbers for ``smartshapes info``: shape, cell size, extent, min/max/mean, nodata count."""
        finite = np.isfinite(self.z)
        vals = self.z[finite]
        return {
            "kind": "heightmap",
            "shape": list(self.shape),
            "cell_size": list(self.cell_size),
            "origin": list(self.origin),
            "extent": list(self.extent),
            "nodata_cells": int((~finite).sum()),
            "min": float(vals.min()) if vals.size else None,
            "max": float(vals.max()) if vals.size else None,
            "mean": float(vals.mean()) if vals.size else None,
        }

    def to_mesh(self, *, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Triangulate the cell centres as a surface, z up.

        Returns (V, 3) float vertices and (F, 3) int faces oriented counter-clockwise seen from
        above (normals up). Quads touching a NaN cell are dropped; ``stride`` subsamples the grid.
        """
        if stride < 1:
            raise BadInput(f"stride must be >= 1, got {stride}")
        xs, ys = self.cell_centers()
        z = self.z[::stride, ::stride]
        xs, ys = xs[::stride], ys[::stride]
        rows, cols = z.shape
        X, Y = np.meshgrid(xs, ys)
        V = np.column_stack([X.ravel(), Y.ravel(), z.ravel()])
        idx = np.arange(rows * cols).reshape(rows, cols)
        a = idx[:-1, :-1].ravel()  # north-west corner of each quad
        b = idx[:-1, 1:].ravel()  # north-east
        c = idx[1:, :-1].ravel()  # south-west
        d = idx[1:, 1:].ravel()  # south-east
        # rows run south, so (c, d, b) is counter-clockwise seen from +z
        F = np.concatenate([np.column_stack([c, d, b]), np.column_stack([c, b, a])])
        bad = ~np.isfinite(V[:, 2])
        if bad.any():
            F = F[~bad[F].any(axis=1)]
        return V, F.astype(np.int64)
