"""A procedural mountain terrain (fBm + ridged noise, with a carved valley), its hillshade and preview.

The example terrain of ``smartshapes demo`` and of the terrain-based tools' tests (waterfalls,
thesis 4.2, need relief and somewhere for water to go). Built in normalised height units:

1. ``h = (1 - ridged) * N(fbm) + ridged * N(ridges)``: :func:`~smartshapes.core.noise.fbm2`
   mixed with :func:`~smartshapes.core.noise.ridged2` (crests), each rescaled to ``[0, 1]`` by
   ``N``; the coarsest octave spans about a third of the map.
2. With ``valley=True``: a regional tilt (north higher) and a meandering valley running north to
   south along ``x_c(y) = W (0.5 + 0.22 perlin1(...))``. Its floor falls steadily southwards and
   is blended in with a Gaussian cross profile of half-width ``w = 0.12 W``; carving only lowers
   the ground (``min``), so the valley drains south, out of the map.
3. Heights are rescaled so that ``min = 0`` and ``max - min = relief`` exactly.

Terrain coordinates are local to the grid (the same seed gives the same landscape at any
``origin``); world axes are x east, y north, z up, row 0 north (see
:class:`~smartshapes.core.heightmap.Heightmap`).
"""

from __future__ import annotations

import io
import numbers
import os
from pathlib import Path

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.core.io import write_bytes_atomic
from smartshapes.errors import BadInput
from smartshapes.core.noise import fbm2, perlin1, ridged2
from smartshapes.core.shading import hillshade, terrain_colors  # moved to core (the waterfall tool draws with them); re-exported

__all__ = ["fbm_terrain", "hillshade", "terrain_colors", "terrain_preview_png", "valley_mask"]

#: valley half-width as a fraction of the map width (east-west)
VALLEY_HALF_WIDTH = 0.12
#: lateral meander amplitude of the valley centre line, fraction of the map width
VALLEY_MEANDER = 0.22


def _normalise(a: np.ndarray) -> np.ndarray:
    lo, hi = float(a.min()), float(a.max())
    return (a - lo) / (hi - lo) if hi > lo else np.zeros_like(a)


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise BadInput(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise BadInput(f"{name} must be a positive finite number, got {value!r}")
    return v


def fbm_terrain(
    shape: tuple[int, int] = (129, 129),
    *,
    cell_size: float = 10.0,
    relief: float = 250.0,
    seed: int = 0,
    octaves: int = 6,
    ridged: float = 0.3,
    valley: bool = True,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Heightmap:
    """A plausible mountain terrain: fBm mixed with ridged noise, plus a carved valley.

    Parameters
    ----------
    shape : (rows, cols)
        Grid size (each >= 2). Row 0 is north.
    cell_size : float
        Cell size in metres (square cells).
    relief : float
        ``max - min`` elevation in metres; the lowest cell is at 0.
    seed : int
        Non-negative seed; the same seed gives the same terrain, bit for bit.
    octaves : int
        Octaves of the fractal noise (1 to 30). Octaves finer than a cell only add aliasing.
    ridged : float
        Weight in ``[0, 1]`` of the ridged noise against the plain fBm.
    valley : bool
        Carve a valley running north to south (with a regional tilt that drains it south).
    origin : (x0, y0)
        World coordinates of the south-west corner of the grid.

    Returns
    -------
    Heightmap
        ``z`` (rows, cols) float64 in metres. ``meta`` holds the generator settings and, with
        ``valley``, ``valley_center_x`` (rows,) world x of the valley centre line at each row
        and ``valley_half_width`` (m).

    Examples
    --------
    >>> hm = fbm_terrain((65, 65), seed=3)
    >>> hm.shape, round(float(np.ptp(hm.z)), 6)
    ((65, 65), 250.0)
    """
    try:
        rows, cols = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise BadInput(f"terrain shape must be two integers (rows, cols), got {shape!r}") from None
    if rows < 2 or cols < 2 or rows * cols > 64_000_000:
        raise BadInput(f"terrain shape must be at least 2x2 and at most 64M cells, got {rows}x{cols}")
    cell = _positive("cell_size", cell_size)
    relief = _positive("relief", relief)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise BadInput(f"seed must be a non-negative integer, got {seed!r}")
    try:
        ridged = float(ridged)
    except (TypeError, ValueError):
        raise BadInput(f"ridged must be a number in [0, 1], got {ridged!r}") from None
    if not 0.0 <= ridged <= 1.0:
        raise BadInput(f"ridged must be in [0, 1] (weight of ridged noise), got {ridged}")

    width, height = cols * cell, rows * cell
    # local cell-centre coordinates, y north (row 0 at the top)
    xs = (np.arange(cols) + 0.5) * cell
    ys = (rows - np.arange(rows) - 0.5) * cell
    X, Y = np.meshgrid(xs, ys)
    wavelength = max(width, height) / 3.0  # the coarsest octave spans a third of the map
    u, v = X / wavelength, Y / wavelength

    smooth = _normalise(fbm2(u, v, octaves=octaves, seed=seed))
    ridges = _normalise(ridged2(u + 17.31, v + 41.97, octaves=octaves, seed=seed))
    h = (1.0 - ridged) * smooth + ridged * ridges

    meta: dict = {"generator": "fbm_terrain", "seed": int(seed), "octaves": int(octaves), "ridged": ridged, "relief": relief, "valley": bool(valley)}
    if valley:
        t = (height - ys) / height  # 0 at the north edge, 1 at the south edge, per row
        h = 0.75 * h + 0.25 * (1.0 - t)[:, None]  # regional tilt: north higher
        x_c = width * (0.5 + VALLEY_MEANDER * perlin1(1.7 * t + 0.37, seed))  # (rows,) centre line
        w = VALLEY_HALF_WIDTH * width
        profile = np.exp(-(((X - x_c[:, None]) / w) ** 2))  # 1 on the centre line
        floor = (0.02 + 0.2 * (1.0 - t))[:, None]  # falls steadily southwards
        h = np.minimum(h, (1.0 - profile) * h + profile * floor)
        x0 = float(origin[0])
        meta["valley_center_x"] = x0 + x_c
        meta["valley_half_width"] = w

    z = relief * _normalise(h)
    return Heightmap(z, cell_size=(cell, cell), origin=(float(origin[0]), float(origin[1])), source=f"fbm_terrain(seed={int(seed)})", meta=meta)


def valley_mask(hm: Heightmap, *, fraction: float = 0.5) -> np.ndarray:
    """Cells within ``fraction`` valley half-widths of the carved valley's centre line.

    Parameters
    ----------
    hm : Heightmap
        A terrain from :func:`fbm_terrain` with ``valley=True`` (its ``meta`` says where the valley is).
    fraction : float
        Distance from the centre line, in valley half-widths.

    Returns
    -------
    (rows, cols) bool array.
    """
    if "valley_center_x" not in hm.meta:
        raise BadInput(f"{hm.source}: this heightmap has no carved valley; generate it with fbm_terrain(valley=True)")
    xs, _ = hm.cell_centers()
    xc = np.asarray(hm.meta["valley_center_x"], dtype=np.float64)
    return np.abs(xs[None, :] - xc[:, None]) <= fraction * float(hm.meta["valley_half_width"])


def terrain_preview_png(hm: Heightmap, path: str | os.PathLike[str], *, min_size: int = 512) -> Path:
    """Save a shaded relief preview of the terrain as PNG (written atomically).

    The image is upscaled by an integer factor (nearest neighbour) until its longer side is at
    least ``min_size`` pixels. Returns the path written.
    """
    from PIL import Image

    rgb = terrain_colors(hm)
    k = max(1, -(-int(min_size) // max(rgb.shape[:2])))
    if k > 1:
        rgb = np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)
    buf = io.BytesIO()
    Image.fromarray(rgb, "RGB").save(buf, format="PNG", optimize=False)
    return write_bytes_atomic(path, buf.getvalue())
