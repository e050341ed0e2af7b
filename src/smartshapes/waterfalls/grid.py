"""The terrain as the waterfall pipeline sees it: a metric heightmap and point sampling on it.

Slopes need horizontal distances in metres. :func:`metric_terrain` turns any loaded
:class:`~smartshapes.core.heightmap.Heightmap` into one with metre cells:

* projected grids (UTM, local metres) keep their cell size and origin, so scene points are in
  the grid's own coordinates;
* **geographic grids** (cell size in degrees: ``meta["crs_kind"] == "geographic"``, or cells
  under 0.01 with an origin and extent inside longitude/latitude bounds) are converted with the
  length of a degree at the grid's **centre latitude** on the WGS84 ellipsoid
  (``111412.84 cos(phi) - 93.5 cos(3 phi)`` m per degree of longitude,
  ``111132.954 - 559.822 cos(2 phi) + 1.175 cos(4 phi)`` per degree of latitude), and the origin
  becomes ``(0, 0)``: scene coordinates are metres east and north of the grid's south-west
  corner (a local equirectangular projection; over the 0.12 degree tiles of ``shared/data`` the
  east-west scale varies by under 0.2 % from the centre value);
* ``cell_size`` (``--cell-size``) overrides both: the grid is taken as metric with that cell,
  keeping a projected origin (a geographic origin becomes ``(0, 0)``).

The original grid is kept (``TerrainGrid.source_hm``) so outputs are written on the input's own
grid and cell size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadInput

__all__ = ["TerrainGrid", "metric_terrain", "is_geographic", "metres_per_degree"]


def metres_per_degree(lat_deg: float) -> tuple[float, float]:
    """(metres per degree of longitude, of latitude) at latitude ``lat_deg`` (WGS84 series)."""
    phi = math.radians(lat_deg)
    lon = 111412.84 * math.cos(phi) - 93.5 * math.cos(3 * phi)
    lat = 111132.954 - 559.822 * math.cos(2 * phi) + 1.175 * math.cos(4 * phi)
    return lon, lat


def is_geographic(hm: Heightmap) -> bool:
    """True when the grid's cells are in degrees (see the module docstring for the test)."""
    kind = hm.meta.get("crs_kind")
    if kind == "geographic":
        return True
    if kind == "projected":
        return False
    dx, dy = hm.cell_size
    x0, x1, y0, y1 = hm.extent
    return max(dx, dy) < 0.01 and -180.0 <= x0 and x1 <= 360.0 and -90.0 <= y0 and y1 <= 90.0


@dataclass(eq=False)
class TerrainGrid:
    """A heightmap in metres plus precomputed sampling data.

    Attributes
    ----------
    hm : Heightmap
        Metric grid (z in metres, cells in metres, row 0 north).
    source_hm : Heightmap
        The grid as loaded (possibly in degrees); outputs are written on it.
    geographic : bool
        Whether a degree-to-metre conversion was applied.
    note : str
        How the cell size was decided (for reports).
    """

    hm: Heightmap
    source_hm: Heightmap
    geographic: bool = False
    note: str = ""
    _grad: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @property
    def z(self) -> np.ndarray:
        return self.hm.z

    @property
    def shape(self) -> tuple[int, int]:
        return self.hm.shape

    @property
    def cell(self) -> float:
        """Mean cell size in metres (for grid-relative sizes)."""
        return float(np.sqrt(self.hm.cell_size[0] * self.hm.cell_size[1]))

    @property
    def valid(self) -> np.ndarray:
        """(rows, cols) bool: cells with data (computed once)."""
        v = getattr(self, "_valid", None)
        if v is None or v.shape != self.hm.z.shape:
            v = np.isfinite(self.hm.z)
            self._valid = v
        return v

    @property
    def all_valid(self) -> bool:
        """True when no cell is nodata (computed once)."""
        v = getattr(self, "_all_valid", None)
        if v is None:
            v = bool(self.valid.all())
            self._all_valid = v
        return v

    def inside(self, xy: np.ndarray) -> np.ndarray:
        """(n,) bool: points within the grid's cell-centre rectangle."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        xs, ys = self.hm.cell_centers()
        return (xy[:, 0] >= xs[0]) & (xy[:, 0] <= xs[-1]) & (xy[:, 1] >= ys[-1]) & (xy[:, 1] <= ys[0])

    def height(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear terrain height (n,) at points (n, 2), clamped at the border.

        NaN when the cell containing the point is nodata; otherwise the bilinear weights of nodata
        neighbours are dropped and the others renormalised (so a point next to a void keeps a height).
        """
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        row, col = self.hm.world_to_index(xy[:, 0], xy[:, 1])
        rows, cols = self.shape
        row = np.clip(row, 0, rows - 1)
        col = np.clip(col, 0, cols - 1)
        r0 = np.minimum(np.floor(row).astype(np.intp), rows - 2)
        c0 = np.minimum(np.floor(col).astype(np.intp), cols - 2)
        fr, fc = row - r0, col - c0
        z = self.hm.z
        num = np.zeros(row.shape)
        den = np.zeros(row.shape)
        for dr, dc, w in ((0, 0, (1 - fr) * (1 - fc)), (0, 1, (1 - fr) * fc), (1, 0, fr * (1 - fc)), (1, 1, fr * fc)):
            v = z[r0 + dr, c0 + dc]
            ok = np.isfinite(v)
            num += np.where(ok, v, 0.0) * w
            den += np.where(ok, w, 0.0)
        near = z[np.clip(np.rint(row).astype(np.intp), 0, rows - 1), np.clip(np.rint(col).astype(np.intp), 0, cols - 1)]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(np.isfinite(near) & (den > 1e-12), num / np.maximum(den, 1e-300), np.nan)

    def unit_gradient(self, xy: np.ndarray) -> np.ndarray:
        """Normalised horizontal height gradient ``g~`` (n, 2) at points (zero where flat or nodata)."""
        if self._grad is None:
            gx, gy = self.hm.gradient()
            norm = np.hypot(gx, gy)
            with np.errstate(invalid="ignore", divide="ignore"):
                ux = np.where(norm > 1e-12, gx / norm, 0.0)
                uy = np.where(norm > 1e-12, gy / norm, 0.0)
            self._grad = (np.nan_to_num(ux), np.nan_to_num(uy))
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        row, col = self.hm.world_to_index(xy[:, 0], xy[:, 1])
        rows, cols = self.shape
        row = np.clip(row, 0, rows - 1)
        col = np.clip(col, 0, cols - 1)
        r0 = np.minimum(np.floor(row).astype(np.intp), rows - 2)
        c0 = np.minimum(np.floor(col).astype(np.intp), cols - 2)
        fr, fc = row - r0, col - c0
        out = np.empty((xy.shape[0], 2))
        for k, g in enumerate(self._grad):
            out[:, k] = g[r0, c0] * (1 - fr) * (1 - fc) + g[r0, c0 + 1] * (1 - fr) * fc + g[r0 + 1, c0] * fr * (1 - fc) + g[r0 + 1, c0 + 1] * fr * fc
        return out

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest (row, col) integer cell of points."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        row, col = self.hm.world_to_index(xy[:, 0], xy[:, 1])
        rows, cols = self.shape
        return np.clip(np.rint(row), 0, rows - 1).astype(np.intp), np.clip(np.rint(col), 0, cols - 1).astype(np.intp)


def metric_terrain(hm: Heightmap, *, cell_size: float | tuple[float, float] | None = None) -> TerrainGrid:
    """The metric view of a loaded heightmap (see the module docstring for the rules).

    Parameters
    ----------
    hm : Heightmap
        As returned by :func:`smartshapes.core.io.load_heightmap`.
    cell_size : float or (dx, dy), optional
        Metres per cell, overriding the file's georeference.

    Returns
    -------
    TerrainGrid
    """
    if not isinstance(hm, Heightmap):
        raise BadInput(f"metric_terrain needs a Heightmap, got {type(hm).__name__}")
    if not np.isfinite(hm.z).any():
        raise BadInput(f"{hm.source}: the terrain has no valid cell")
    geo = is_geographic(hm)
    if cell_size is not None:
        cs = np.broadcast_to(np.asarray(cell_size, dtype=np.float64), (2,))
        if not np.all(np.isfinite(cs)) or np.any(cs <= 0):
            raise BadInput(f"--cell-size must be positive metres, got {cell_size!r}")
        origin = (0.0, 0.0) if geo else hm.origin
        metric = Heightmap(hm.z, cell_size=(float(cs[0]), float(cs[1])), origin=origin, source=hm.source, meta=dict(hm.meta))
        return TerrainGrid(metric, hm, geographic=False, note=f"cell size {cs[0]:g} x {cs[1]:g} m given by the user")
    if geo:
        x0, x1, y0, y1 = hm.extent
        lat_c = 0.5 * (y0 + y1)
        mx, my = metres_per_degree(lat_c)
        dx, dy = hm.cell_size[0] * mx, hm.cell_size[1] * my
        metric = Heightmap(hm.z, cell_size=(dx, dy), origin=(0.0, 0.0), source=hm.source, meta=dict(hm.meta))
        note = f"geographic grid: {hm.cell_size[0]:.6g} deg cells = {dx:.2f} m E-W x {dy:.2f} m N-S at the centre latitude {lat_c:.4f}; origin (0, 0) = SW corner"
        return TerrainGrid(metric, hm, geographic=True, note=note)
    return TerrainGrid(hm, hm, geographic=False, note=f"cell size {hm.cell_size[0]:g} x {hm.cell_size[1]:g} m from the file")
