"""Flat-shaded pictures of assemblies (PNG): one view, or a gallery of several, with highlights and frames.

An orthographic view along a direction given by ``azimuth`` (about z, from +x) and ``elevation``
(degrees), rasterised with a depth buffer (numba, 2x supersampled, no OpenGL). Both faces are lit
(LDraw parts have no consistent winding). Highlighted parts keep their colour, the others are
greyed; outlined parts (a swapped substructure) get a magenta contour where they are visible,
every part keeping its colour (LDraw colours from ``LDConfig.ldr`` for LDraw parts);
:func:`render_views` puts two or three views side by side. Boundary frames are drawn as
red/green/blue axis segments (X, Y, Z) over the picture.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Iterable, Sequence

import numba
import numpy as np

from smartshapes.parts.assembly import Assembly

__all__ = ["render_assembly", "render_gallery", "render_views", "save_png", "BACKGROUND", "VIEWS"]

BACKGROUND = (242, 244, 247)
_SS = 2  # supersampling factor


@numba.njit(cache=True)
def _raster(P, Z, C, W, H, img, zbuf, ids, owner):  # pragma: no cover - compiled
    """Depth-buffered fill of triangles P (T, 3, 2) pixels, depth Z (T, 3) (smaller is nearer),
    colours C (T, 3); ``ids`` (H, W) receives the ``owner`` (T,) of the nearest triangle."""
    for t in range(P.shape[0]):
        x0, y0 = P[t, 0, 0], P[t, 0, 1]
        x1, y1 = P[t, 1, 0], P[t, 1, 1]
        x2, y2 = P[t, 2, 0], P[t, 2, 1]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(area) < 1e-12:
            continue
        xmin = max(int(np.floor(min(x0, x1, x2))), 0)
        xmax = min(int(np.ceil(max(x0, x1, x2))), W - 1)
        ymin = max(int(np.floor(min(y0, y1, y2))), 0)
        ymax = min(int(np.ceil(max(y0, y1, y2))), H - 1)
        inv = 1.0 / area
        for y in range(ymin, ymax + 1):
            py = y + 0.5
            for x in range(xmin, xmax + 1):
                px = x + 0.5
                w0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) * inv
                w1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) * inv
                w2 = 1.0 - w0 - w1
                if w0 < -1e-9 or w1 < -1e-9 or w2 < -1e-9:
                    continue
                z = w0 * Z[t, 0] + w1 * Z[t, 1] + w2 * Z[t, 2]
                if z < zbuf[y, x]:
                    zbuf[y, x] = z
                    ids[y, x] = owner[t]
                    img[y, x, 0] = C[t, 0]
                    img[y, x, 1] = C[t, 1]
                    img[y, x, 2] = C[t, 2]


def _view(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    az, el = np.radians(azimuth), np.radians(elevation)
    toward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    return toward, right, up


def _outline(mask: np.ndarray, width: int) -> np.ndarray:
    """Pixels within ``width`` outside ``mask`` (H, W): a contour that leaves the parts visible."""
    from scipy.ndimage import binary_dilation

    if not mask.any():
        return mask
    return binary_dilation(mask, np.ones((3, 3), dtype=bool), iterations=max(width, 1)) & ~mask


def _picture(
    asm: Assembly,
    size: int,
    *,
    highlight: Iterable[str] | None,
    frames: Sequence[np.ndarray] | None,
    azimuth: float,
    elevation: float,
    outline: Iterable[str] | None = None,
    outline_color: tuple[int, int, int] = (230, 0, 126),
):
    from PIL import Image, ImageDraw

    toward, right, up = _view(azimuth, elevation)
    V, F, _, owner = asm.merged(colors=False)
    tri = V[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nl = np.linalg.norm(n, axis=1)
    ok = nl > 0
    tri, n, owner = tri[ok], n[ok] / nl[ok, None], owner[ok]
    sun = np.array([0.35, -0.45, 0.82])
    sun /= np.linalg.norm(sun)
    light = 0.42 + 0.58 * np.abs(n @ sun)
    base = asm.graph.colors[owner].astype(np.float64) / 255.0  # type: ignore[index]
    if highlight is not None:
        hl = set(highlight)
        mask = np.array([asm.graph.ids[k] in hl for k in range(asm.n)])[owner]
        grey = base.mean(axis=1, keepdims=True) * 0.3 + 0.62
        base = np.where(mask[:, None], base, np.repeat(grey, 3, axis=1))
    colors = np.clip(light[:, None] * base * 255.0, 0, 255).astype(np.uint8)
    S = np.stack([tri @ right, tri @ up], axis=-1)
    pts = S.reshape(-1, 2)
    fr_pts = None
    if frames is not None and len(frames):
        Fr = np.asarray(frames)
        L = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) * 0.06
        o = Fr[:, :3, 3]
        ends = [o + L * Fr[:, :3, k] for k in range(3)]
        fr_pts = (np.stack([o @ right, o @ up], -1), [np.stack([e @ right, e @ up], -1) for e in ends])
        pts = np.vstack([pts, fr_pts[0]] + fr_pts[1])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = 0.5 * float((hi - lo).max()) * 1.08 + 1e-12
    centre = (lo + hi) / 2
    W = size * _SS
    scale = W / (2 * half)

    def to_px(p: np.ndarray) -> np.ndarray:
        q = (p - centre) * scale + W / 2
        return np.stack([q[..., 0], W - q[..., 1]], axis=-1)

    img = np.empty((W, W, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    zbuf = np.full((W, W), np.inf)
    ids = np.full((W, W), -1, dtype=np.int64)
    _raster(
        np.ascontiguousarray(to_px(S)),
        np.ascontiguousarray(-(tri @ toward)),
        colors,
        W,
        W,
        img,
        zbuf,
        ids,
        np.ascontiguousarray(owner, dtype=np.int64),
    )
    if outline is not None:
        ol = set(outline)
        sel = np.array([asm.graph.ids[k] in ol for k in range(asm.n)] + [False])
        mask = sel[ids]  # ids == -1 indexes the trailing False
        ring = _outline(mask, 2 * _SS)  # 2 pixels after the 2x supersampling
        img[ring] = outline_color
    pic = Image.fromarray(img)
    if fr_pts is not None:
        d = ImageDraw.Draw(pic)
        o = to_px(fr_pts[0])
        for k, col in enumerate(((220, 30, 30), (30, 170, 30), (30, 80, 230))):
            e = to_px(fr_pts[1][k])
            for a, b in zip(o, e):
                d.line([tuple(a), tuple(b)], fill=col, width=3 * _SS)
    return pic.resize((size, size), Image.LANCZOS)  # type: ignore[attr-defined]


def _png(pic) -> bytes:
    buf = io.BytesIO()
    pic.save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def _caption(pic, text: str):
    from PIL import Image, ImageDraw

    out = Image.new("RGB", (pic.width, pic.height + 18), BACKGROUND)
    out.paste(pic, (0, 18))
    ImageDraw.Draw(out).text((6, 3), text, fill=(30, 35, 40))
    return out


def render_assembly(
    asm: Assembly,
    *,
    size: int = 480,
    highlight: Iterable[str] | None = None,
    frames: Sequence[np.ndarray] | None = None,
    azimuth: float = -60.0,
    elevation: float = 30.0,
    title: str | None = None,
) -> bytes:
    """PNG bytes of one assembly (``size`` x ``size`` pixels, plus a caption line if ``title``)."""
    pic = _picture(asm, int(size), highlight=highlight, frames=frames, azimuth=azimuth, elevation=elevation)
    return _png(_caption(pic, title) if title else pic)


#: the views of :func:`render_views`: (azimuth, elevation, caption)
VIEWS = ((-60.0, 30.0, "azimuth -60"), (30.0, 30.0, "azimuth 30"), (120.0, 25.0, "azimuth 120"))


def render_views(
    asm: Assembly,
    *,
    size: int = 420,
    views: Sequence[tuple[float, float, str]] = VIEWS,
    outline: Iterable[str] | None = None,
    title: str | None = None,
) -> bytes:
    """PNG bytes of ``asm`` seen from several sides (default three), side by side, parts in
    their own colours (LDraw colours for LDraw parts), the parts ``outline`` outlined in magenta."""
    from PIL import Image, ImageDraw

    outline = None if outline is None else list(outline)
    pics = [_caption(_picture(asm, int(size), highlight=None, frames=None, azimuth=az, elevation=el, outline=outline), cap) for az, el, cap in views]
    top = 20 if title else 0
    out = Image.new("RGB", (len(pics) * int(size), pics[0].height + top), BACKGROUND)
    for k, p in enumerate(pics):
        out.paste(p, (k * int(size), top))
    if title:
        ImageDraw.Draw(out).text((6, 4), title, fill=(30, 35, 40))
    return _png(out)


def render_gallery(
    items: Sequence[tuple[Assembly, str]],
    *,
    columns: int = 4,
    cell: int = 260,
    azimuth: float = -60.0,
    elevation: float = 30.0,
    highlights: Sequence[Iterable[str] | None] | None = None,
    outlines: Sequence[Iterable[str] | None] | None = None,
) -> bytes:
    """PNG bytes of a grid of assemblies, each with its caption (``highlights``: parts kept in
    colour, the others greyed; ``outlines``: parts outlined, every part in its colour)."""
    from PIL import Image

    pics = [
        _caption(
            _picture(
                a,
                cell,
                highlight=None if highlights is None else highlights[k],
                frames=None,
                azimuth=azimuth,
                elevation=elevation,
                outline=None if outlines is None else outlines[k],
            ),
            c,
        )
        for k, (a, c) in enumerate(items)
    ]
    n = max(1, len(pics))
    cols = min(columns, n)
    rows = (n + cols - 1) // cols
    h = pics[0].height if pics else cell
    out = Image.new("RGB", (cols * cell, rows * h), BACKGROUND)
    for k, p in enumerate(pics):
        r, c = divmod(k, cols)
        out.paste(p, (c * cell, r * h))
    return _png(out)


def save_png(data: bytes, path: str | os.PathLike[str]) -> Path:
    """Write PNG bytes atomically."""
    from smartshapes.core.io import write_bytes_atomic

    return write_bytes_atomic(path, data)
