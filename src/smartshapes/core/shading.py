"""Shaded relief of a heightmap: Lambertian hillshade and hypsometric colours.

Used by the example terrain's preview (:mod:`smartshapes.examples.terrain`), the waterfall tool's
renders and the editor's terrain meshes, so it lives in ``core`` (a tool never imports ``examples``).
"""

from __future__ import annotations

import numpy as np

from smartshapes.core.heightmap import Heightmap

__all__ = ["hillshade", "terrain_colors"]


def hillshade(hm: Heightmap, azimuth: float = 315.0, altitude: float = 45.0, *, z_factor: float = 1.0) -> np.ndarray:
    """Lambertian shading of the terrain lit from a distant sun.

    Parameters
    ----------
    hm : Heightmap
        The terrain (row 0 north).
    azimuth : float
        Sun direction in degrees clockwise from north (315 = north-west, the cartographic default).
    altitude : float
        Sun elevation above the horizon in degrees.
    z_factor : float
        Vertical exaggeration applied to the slopes.

    Returns
    -------
    (rows, cols) float array in ``[0, 1]`` (``cos`` of the angle between normal and sun, clamped);
    NaN near nodata cells.
    """
    az, alt = np.radians(float(azimuth)), np.radians(float(altitude))
    sun = np.array([np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt)])  # x east, y north
    gx, gy = hm.gradient()
    gx, gy = z_factor * gx, z_factor * gy
    # surface normal (-dz/dx, -dz/dy, 1) / norm
    shade = (-gx * sun[0] - gy * sun[1] + sun[2]) / np.sqrt(gx * gx + gy * gy + 1.0)
    return np.clip(shade, 0.0, 1.0)


# hypsometric tint: normalised elevation -> RGB in [0, 1]
_TINT_STOPS = np.array([0.0, 0.12, 0.35, 0.6, 0.82, 1.0])
_TINT_RGB = np.array(
    [
        [0.20, 0.42, 0.24],  # valley floor green
        [0.36, 0.58, 0.30],
        [0.70, 0.72, 0.42],  # upland yellow-green
        [0.58, 0.45, 0.32],  # brown slopes
        [0.55, 0.53, 0.52],  # rock
        [0.97, 0.97, 0.98],  # snow
    ]
)


def terrain_colors(hm: Heightmap, *, azimuth: float = 315.0, altitude: float = 45.0) -> np.ndarray:
    """Colour-mapped elevation modulated by the hillshade: (rows, cols, 3) uint8 RGB (nodata grey)."""
    z = hm.z
    finite = np.isfinite(z)
    lo = float(z[finite].min()) if finite.any() else 0.0
    hi = float(z[finite].max()) if finite.any() else 1.0
    e = np.where(finite, (z - lo) / (hi - lo) if hi > lo else 0.0, 0.0)
    rgb = np.stack([np.interp(e, _TINT_STOPS, _TINT_RGB[:, k]) for k in range(3)], axis=-1)
    shade = np.nan_to_num(hillshade(hm, azimuth, altitude), nan=0.7)
    rgb *= (0.35 + 0.75 * shade)[..., None]
    rgb[~finite] = 0.5
    return np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)
