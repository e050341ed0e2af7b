"""Top-down rendering of a world (map, graphs, elements coloured by type) to an RGB image or a PNG.

Vectorised: elements are stamped as filled discs with one numpy scatter per disc offset, graphs
are rasterised by sampling their segments, so a 10^5-element world renders in well under a
second. The first type gets the first colour of :data:`TYPE_COLORS`, and so on.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np

from smartshapes.errors import BadInput

__all__ = ["TYPE_COLORS", "GRAPH_COLORS", "type_color", "render_world", "save_png", "render_png"]

#: colours of element types, by position in the world's type list (RGB 0-255)
TYPE_COLORS = [
    (196, 62, 52), (36, 122, 54), (88, 88, 96), (214, 160, 40), (120, 70, 160),
    (40, 110, 190), (150, 100, 60), (230, 110, 160), (90, 170, 160), (30, 30, 30),
]  # fmt: skip
GRAPH_COLORS = [(52, 116, 200), (120, 96, 70), (90, 90, 90), (160, 60, 160)]


def type_color(i: int) -> tuple[int, int, int]:
    return TYPE_COLORS[i % len(TYPE_COLORS)]


def _background(world, H: int, W: int) -> np.ndarray:
    img = np.full((H, W, 3), 244.0)
    if not world.maps:
        return img
    hm = next(iter(world.maps.values()))
    x0, x1, y0, y1 = world.extent
    xs = x0 + (np.arange(W) + 0.5) * (x1 - x0) / W
    ys = y1 - (np.arange(H) + 0.5) * (y1 - y0) / H  # row 0 north
    X, Y = np.meshgrid(xs, ys)
    v = hm.sample(X.ravel(), Y.ravel()).reshape(H, W)
    ok = np.isfinite(v)
    if ok.any():
        lo, hi = np.nanpercentile(v, 1), np.nanpercentile(v, 99)
        u = np.clip((v - lo) / max(hi - lo, 1e-12), 0, 1)
        u = np.where(ok, u, 0.5)
        low, high = np.array([198.0, 214.0, 170.0]), np.array([236.0, 226.0, 206.0])
        img = low[None, None, :] * (1 - u[..., None]) + high[None, None, :] * u[..., None]
    return img


def render_world(world, *, width: int = 800, dot: float | None = None, show_elements: bool = True, highlight=None) -> np.ndarray:
    """(H, W, 3) uint8 picture of ``world`` seen from above, north up.

    Parameters
    ----------
    width : int
        Image width in pixels (the height follows the extent's aspect ratio).
    dot : float, optional
        Element disc radius in pixels (default: from the element density, 1.5 to 6 px); elements
        with a ``radius`` use it when it is larger.
    show_elements : bool
        False draws only the map and the graphs (the editor's background).
    highlight : Zone, optional
        A zone outlined in cyan (the synthesis zone of the last edit).
    """
    if not (isinstance(width, (int, np.integer)) and 16 <= width <= 8192):
        raise BadInput(f"image width must be an integer in 16..8192, got {width!r}")
    x0, x1, y0, y1 = world.extent
    W = int(width)
    H = max(16, int(round(W * (y1 - y0) / (x1 - x0))))
    if H > 8192:
        raise BadInput(f"the world's aspect ratio makes a {W}x{H} image; render it wider than tall or smaller")
    sx, sy = W / (x1 - x0), H / (y1 - y0)
    img = _background(world, H, W)

    def to_px(P):
        return (P[:, 0] - x0) * sx, (y1 - P[:, 1]) * sy

    for gi, gt in enumerate(world.graph_types()):
        segs = world.segments(gt)
        col = np.array(GRAPH_COLORS[gi % len(GRAPH_COLORS)], dtype=np.float64)
        thick = max(1, W // 300)
        for a, b in segs:
            L = max(abs(b[0] - a[0]) * sx, abs(b[1] - a[1]) * sy)
            n = max(2, int(L * 1.5) + 1)
            s = np.linspace(0, 1, n)[:, None]
            px, py = to_px(a[None, :] * (1 - s) + b[None, :] * s)
            for ox in range(-thick, thick + 1):
                for oy in range(-thick, thick + 1):
                    ix, iy = (px + ox).astype(int), (py + oy).astype(int)
                    ok = (ix >= 0) & (ix < W) & (iy >= 0) & (iy < H)
                    img[iy[ok], ix[ok]] = col
    if highlight is not None and not highlight.is_empty:
        hx0, hx1, hy0, hy1 = highlight.extent
        geom = highlight.geometry
        bnd = geom.boundary
        L = bnd.length
        n = max(16, int(L * max(sx, sy) * 1.5))
        pts = np.array([bnd.interpolate(t, normalized=True).coords[0] for t in np.linspace(0, 1, n)])
        px, py = to_px(pts)
        ix, iy = px.astype(int), py.astype(int)
        ok = (ix >= 0) & (ix < W) & (iy >= 0) & (iy < H)
        img[iy[ok], ix[ok]] = (0, 190, 210)
    if show_elements and len(world):
        lam = len(world) / world.area
        r_px = dot if dot is not None else float(np.clip(0.18 / math.sqrt(lam) * sx, 1.5, 6.0))
        for ti in range(len(world.types)):
            m = world.kind == ti
            if not m.any():
                continue
            P = world.xy[m]
            rad = world.radius[m]
            px, py = to_px(P)
            rr = np.where(np.isfinite(rad), np.maximum(rad * sx, r_px), r_px)
            col = np.array(type_color(ti), dtype=np.float64)
            R = int(math.ceil(rr.max()))
            for ox in range(-R, R + 1):
                for oy in range(-R, R + 1):
                    d2 = ox * ox + oy * oy
                    sel = d2 <= rr * rr
                    if not sel.any():
                        continue
                    ix = (px[sel] + ox).astype(int)
                    iy = (py[sel] + oy).astype(int)
                    ok = (ix >= 0) & (ix < W) & (iy >= 0) & (iy < H)
                    img[iy[ok], ix[ok]] = col
    return np.clip(img, 0, 255).astype(np.uint8)


def save_png(img: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write an (H, W, 3) uint8 image as PNG, atomically."""
    from PIL import Image

    from smartshapes.core.io import write_bytes_atomic

    buf = io.BytesIO()
    Image.fromarray(np.asarray(img, dtype=np.uint8)).save(buf, format="PNG")
    return write_bytes_atomic(path, buf.getvalue())


def render_png(world, path: str | os.PathLike[str], **kwargs) -> Path:
    """Render ``world`` (see :func:`render_world`) to a PNG file."""
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise BadInput(f"{p}: render writes PNG images; give a .png output name")
    return save_png(render_world(world, **kwargs), p)
