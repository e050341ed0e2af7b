"""An oblique 3D picture of a built scene (thesis Figs. 4.19-4.21): carved terrain, water by type, foam.

No GPU: a small Numba z-buffer rasteriser, orthographic, from a camera at azimuth ``azimuth``
(degrees clockwise from north, the side the camera stands on) and ``elevation`` degrees above
the horizon.

* the **terrain** is the carved heightfield (every ``step``-th cell, so at most about 600 x 600
  vertices), two triangles per cell, coloured by the hypsometric tint of
  :func:`smartshapes.examples.terrain.terrain_colors` (elevation times hillshade), muted
  towards grey so that the water's colours stand out, and shaded again by the view's own light;
* the **water** is the integration mesh M itself, lifted by a hair above the bed, each vertex
  coloured by its waterfall type (:data:`~smartshapes.waterfalls.export.TYPE_COLORS`: cool falls,
  warm rapids, teal pools) and whitened by its foam (Table 4.1, the mesh's ``foam``
  attribute) with a speckle pattern, so falls and cascades read as white water;
* water narrower than a pixel (a 20 m river on a 40 km map) would vanish, so the fine paths are
  also drawn as depth-tested strokes at least ``min_stroke_px`` wide, in the same colours;
* heights are exaggerated by ``exaggeration`` (default: enough for the relief to fill about a
  fifth of the map's width, between 1 and 4), written in the picture's caption.

:func:`render_scene` returns an (H, W, 3) uint8 image; :func:`write_render` writes ``render.png``.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numba as nb
import numpy as np

from smartshapes.waterfalls.classification import APPEARANCE, POOL_TYPE

__all__ = ["render_scene", "write_render"]


@nb.njit(cache=True)
def _raster_tris(sx, sy, depth, col, F, zbuf, img, bias):
    """Gouraud-shaded, depth-tested triangles; larger ``depth`` is nearer (kept)."""
    H, W = zbuf.shape
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        x0, y0, x1, y1, x2, y2 = sx[a], sy[a], sx[b], sy[b], sx[c], sy[c]
        den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        if abs(den) < 1e-12:
            continue
        xmin = max(int(np.floor(min(x0, x1, x2))), 0)
        xmax = min(int(np.ceil(max(x0, x1, x2))), W - 1)
        ymin = max(int(np.floor(min(y0, y1, y2))), 0)
        ymax = min(int(np.ceil(max(y0, y1, y2))), H - 1)
        for py in range(ymin, ymax + 1):
            for px in range(xmin, xmax + 1):
                X = px + 0.5
                Y = py + 0.5
                wa = ((y1 - y2) * (X - x2) + (x2 - x1) * (Y - y2)) / den
                wb = ((y2 - y0) * (X - x2) + (x0 - x2) * (Y - y2)) / den
                wc = 1.0 - wa - wb
                if wa < -1e-6 or wb < -1e-6 or wc < -1e-6:
                    continue
                d = wa * depth[a] + wb * depth[b] + wc * depth[c] + bias
                if d > zbuf[py, px]:
                    zbuf[py, px] = d
                    for k in range(3):
                        img[py, px, k] = wa * col[a, k] + wb * col[b, k] + wc * col[c, k]


@nb.njit(cache=True)
def _strokes(sx, sy, depth, col, rad, seg_a, seg_b, zbuf, img, tol):
    """Depth-tested round strokes along segments (radius ``rad`` px per vertex)."""
    H, W = zbuf.shape
    for s in range(seg_a.size):
        a = seg_a[s]
        b = seg_b[s]
        L = np.hypot(sx[b] - sx[a], sy[b] - sy[a])
        n = max(1, int(np.ceil(L / 0.5)))
        for i in range(n + 1):
            t = i / n
            x = sx[a] + t * (sx[b] - sx[a])
            y = sy[a] + t * (sy[b] - sy[a])
            d = depth[a] + t * (depth[b] - depth[a])
            r = rad[a] + t * (rad[b] - rad[a])
            ri = int(np.ceil(r))
            for py in range(max(int(y) - ri, 0), min(int(y) + ri + 1, H)):
                for px in range(max(int(x) - ri, 0), min(int(x) + ri + 1, W)):
                    if (px + 0.5 - x) ** 2 + (py + 0.5 - y) ** 2 > r * r:
                        continue
                    if d + tol >= zbuf[py, px]:
                        if d > zbuf[py, px]:
                            zbuf[py, px] = d
                        for k in range(3):
                            img[py, px, k] = (1 - t) * col[a, k] + t * col[b, k]


def _camera(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    az, el = np.radians(azimuth), np.radians(elevation)
    d = np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])  # towards the camera
    right = np.array([-np.cos(az), np.sin(az), 0.0])
    up = np.cross(d, right)
    up /= np.linalg.norm(up)
    if up[2] < 0:
        up = -up
        right = -right
    return d, right, up


def _lambert(normal: np.ndarray, light: np.ndarray) -> np.ndarray:
    return np.clip(normal @ light, 0.0, 1.0)


def render_scene(
    result,
    *,
    size: tuple[int, int] = (1280, 800),
    azimuth: float = 200.0,
    elevation: float = 35.0,
    exaggeration: float | None = None,
    min_stroke_px: float = 2.0,
    max_vertices: int = 600,
) -> tuple[np.ndarray, dict]:
    """Render the carved terrain and the water of a :class:`SceneResult` (see the module docstring).

    Returns the (H, W, 3) uint8 image and a dict of what was drawn (``exaggeration``,
    ``terrain_triangles``, ``water_triangles``, ``strokes``, ``water_pixels``).
    """
    from smartshapes.core.heightmap import Heightmap
    from smartshapes.core.shading import terrain_colors
    from smartshapes.waterfalls.export import TYPE_COLORS

    T = result.terrain
    hm = T.hm
    carved = result.adaptation.carved
    rows, cols = carved.shape
    step = max(1, int(np.ceil(max(rows, cols) / max_vertices)))
    zc = carved[::step, ::step]
    xs, ys = hm.cell_centers()
    xs, ys = xs[::step], ys[::step]
    valid = np.isfinite(zc)
    lo = float(np.nanmin(zc)) if valid.any() else 0.0
    hi = float(np.nanmax(zc)) if valid.any() else 1.0
    ext = hm.extent
    span = max(ext[1] - ext[0], ext[3] - ext[2])
    relief = max(hi - lo, 1e-6)
    ex = float(exaggeration) if exaggeration is not None else float(np.clip(0.2 * span / relief, 1.0, 4.0))
    W_px, H_px = int(size[0]), int(size[1])
    d, right, up = _camera(azimuth, elevation)
    light = np.array([-0.45, 0.55, 0.70])
    light /= np.linalg.norm(light)
    # terrain vertices and colours
    X, Y = np.meshgrid(xs, ys)
    Z = np.where(valid, zc, lo) * ex
    P = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
    rgb = (
        terrain_colors(Heightmap(np.where(valid, zc, np.nan), cell_size=(hm.cell_size[0] * step, hm.cell_size[1] * step)))
        .reshape(-1, 3)
        .astype(np.float64)
        / 255.0
    )
    gy, gx = np.gradient(Z, -(hm.cell_size[1] * step), hm.cell_size[0] * step)  # rows go south
    N = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1).reshape(-1, 3)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    grey = rgb.mean(axis=1, keepdims=True)
    rgb = 0.45 * rgb + 0.55 * (0.85 * grey + 0.15)  # muted land, so the water's type colours read
    rgb *= (0.55 + 0.55 * _lambert(N, light))[:, None]
    h, w = zc.shape
    idx = np.arange(h * w).reshape(h, w)
    q00, q01, q10, q11 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    ok = (valid[:-1, :-1] & valid[:-1, 1:] & valid[1:, :-1] & valid[1:, 1:]).ravel()
    FT = np.concatenate([np.column_stack([q00, q10, q11])[ok], np.column_stack([q00, q11, q01])[ok]])
    # water mesh vertices and colours
    M = result.mesh
    V = M.vertices.copy()
    V[:, 2] = V[:, 2] * ex + 0.002 * relief * ex  # a hair above the bed
    typ = np.clip(np.asarray(M.attributes["type"], dtype=np.int64), 0, POOL_TYPE)
    foam = np.asarray(M.attributes.get("foam", APPEARANCE[typ, 0]), dtype=np.float64)
    wcol = TYPE_COLORS[typ].astype(np.float64) / 255.0
    rng = np.random.default_rng(0)
    speck = rng.uniform(0.6, 1.0, V.shape[0])
    wcol = wcol * (1 - 0.75 * foam[:, None]) + 0.75 * foam[:, None] * speck[:, None]
    # project everything with one frame
    allP = np.vstack([P, V]) if V.size else P
    sx_all, sy_all = allP @ right, allP @ up
    x0, x1 = sx_all.min(), sx_all.max()
    y0, y1 = sy_all.min(), sy_all.max()
    scale = 0.94 * min(W_px / max(x1 - x0, 1e-9), H_px / max(y1 - y0, 1e-9))
    ox = 0.5 * (W_px - scale * (x1 - x0))
    oy = 0.5 * (H_px - scale * (y1 - y0))

    def proj(Q):
        return ox + scale * (Q @ right - x0), H_px - (oy + scale * (Q @ up - y0)), Q @ d

    img = np.zeros((H_px, W_px, 3))
    sky = np.linspace(0.0, 1.0, H_px)[:, None, None]
    img[:] = (1 - sky) * np.array([0.62, 0.75, 0.90]) + sky * np.array([0.92, 0.94, 0.97])
    zbuf = np.full((H_px, W_px), -np.inf)
    sx, sy, dz = proj(P)
    _raster_tris(sx, sy, dz, rgb, FT.astype(np.int64), zbuf, img, 0.0)
    stats = {"exaggeration": ex, "terrain_triangles": int(FT.shape[0]), "water_triangles": int(M.faces.shape[0]), "strokes": 0, "step": step}
    terrain_z = zbuf.copy()
    if M.faces.size:
        vx, vy, vz = proj(V)
        _raster_tris(vx, vy, vz, wcol, M.faces.astype(np.int64), zbuf, img, 1e-6 * relief)
    # strokes along the fine paths, for water narrower than a pixel or two
    W = result.waterfall
    segs_a, segs_b, pts, cols_, rad = [], [], [], [], []
    base = 0
    for a in W.arcs.values():
        Q = a.xyz.copy()
        Q[:, 2] = Q[:, 2] * ex + 0.004 * relief * ex
        k = Q.shape[0]
        seg = np.minimum(np.arange(k), a.segments - 1)
        t = np.clip(a.kappa[seg], 0, POOL_TYPE)
        c = TYPE_COLORS[t].astype(np.float64) / 255.0
        fo = APPEARANCE[t, 0][:, None]
        c = c * (1 - 0.75 * fo) + 0.75 * fo
        wpx = a.vertex_width() * scale
        pts.append(Q)
        cols_.append(c)
        rad.append(np.maximum(0.5 * wpx, 0.5 * min_stroke_px))
        segs_a.append(base + np.arange(k - 1))
        segs_b.append(base + np.arange(1, k))
        base += k
    if pts:
        Q = np.vstack(pts)
        qx, qy, qz = proj(Q)
        sa, sb = np.concatenate(segs_a).astype(np.int64), np.concatenate(segs_b).astype(np.int64)
        _strokes(qx, qy, qz, np.vstack(cols_), np.concatenate(rad), sa, sb, zbuf, img, 0.01 * relief * ex + 2.0 / scale)
        stats["strokes"] = int(sa.size)
    stats["water_pixels"] = int((zbuf > terrain_z).sum())
    out = np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)
    return out, stats


def write_render(result, path: str | os.PathLike[str], **kw) -> tuple[Path, dict]:
    """Render (:func:`render_scene`) and write a PNG atomically; returns (path, stats)."""
    from PIL import Image

    from smartshapes.core.io import write_bytes_atomic

    img, stats = render_scene(result, **kw)
    buf = io.BytesIO()
    Image.fromarray(img, "RGB").save(buf, format="PNG")
    return write_bytes_atomic(path, buf.getvalue()), stats
