"""Software rendering of liquid frames and contact sheets (``smartshapes fluids render``).

A small z-buffer rasteriser in numba: perspective camera looking at a point, per-vertex colours,
two-sided Lambert shading with a head light plus ambient. It needs no GPU and no display, so the
CLI, the demo and the tests render the same way on a headless machine. A 35k-vertex frame renders
at 320 x 240 in a few milliseconds.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numba
import numpy as np

from smartshapes.errors import BadInput

__all__ = [
    "Camera",
    "default_camera",
    "render_frame",
    "contact_sheet",
    "save_png",
    "curvature_colors",
    "feature_colors",
    "render_sequence",
    "WATER",
    "FEATURE_COLORS",
]

WATER = np.array([110, 160, 205], dtype=np.uint8)
#: distinct colours for features (cycled)
FEATURE_COLORS = np.array(
    [
        [230, 80, 60],
        [250, 170, 40],
        [90, 190, 90],
        [170, 90, 200],
        [240, 120, 180],
        [60, 200, 200],
        [200, 200, 60],
        [140, 100, 60],
        [255, 255, 255],
        [120, 120, 255],
    ],
    dtype=np.uint8,
)


class Camera:
    """A pinhole camera: ``eye`` looking at ``target`` with ``up``; ``fov`` vertical, degrees."""

    def __init__(self, eye, target, up=(0.0, 1.0, 0.0), fov: float = 40.0):
        self.eye = np.asarray(eye, dtype=np.float64).reshape(3)
        self.target = np.asarray(target, dtype=np.float64).reshape(3)
        up = np.asarray(up, dtype=np.float64).reshape(3)
        f = self.target - self.eye
        if not np.all(np.isfinite(f)) or np.linalg.norm(f) == 0:
            raise BadInput("camera: eye and target must be finite and distinct")
        f /= np.linalg.norm(f)
        r = np.cross(f, up)
        if np.linalg.norm(r) < 1e-9:
            r = np.cross(f, np.array([1.0, 0.0, 0.0]))
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        self.R = np.stack([r, u, f])  # world -> camera rows
        self.fov = float(fov)


def default_camera(bounds: np.ndarray, *, up_axis: int = 1, azimuth: float = 30.0, elevation: float = 35.0, fov: float = 40.0) -> Camera:
    """A camera seeing the whole box ``bounds`` (2, 3) from the given azimuth / elevation (degrees)."""
    b = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
    c = b.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(b[1] - b[0])) or 1.0
    az, el = np.radians(azimuth), np.radians(elevation)
    up = np.zeros(3)
    up[up_axis] = 1.0
    a1, a2 = [k for k in range(3) if k != up_axis]
    d = np.zeros(3)
    d[a1] = np.cos(el) * np.sin(az)
    d[a2] = np.cos(el) * np.cos(az)
    d[up_axis] = np.sin(el)
    dist = radius / np.sin(np.radians(fov) / 2) * 1.05
    return Camera(c + dist * d, c, up, fov)


@numba.njit(cache=True)
def _raster(P, Z, F, C, shade, W, H):
    img = np.empty((H, W, 3), dtype=np.uint8)
    for y in range(H):
        for x in range(W):
            img[y, x, 0] = 245
            img[y, x, 1] = 246
            img[y, x, 2] = 248
    zbuf = np.full((H, W), np.inf)
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        if Z[a] <= 0 or Z[b] <= 0 or Z[c] <= 0:
            continue
        x0, y0 = P[a, 0], P[a, 1]
        x1, y1 = P[b, 0], P[b, 1]
        x2, y2 = P[c, 0], P[c, 1]
        den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        if den == 0.0:
            continue
        xmin = max(int(np.floor(min(x0, x1, x2))), 0)
        xmax = min(int(np.ceil(max(x0, x1, x2))), W - 1)
        ymin = max(int(np.floor(min(y0, y1, y2))), 0)
        ymax = min(int(np.ceil(max(y0, y1, y2))), H - 1)
        s = shade[f]
        for y in range(ymin, ymax + 1):
            py = y + 0.5
            for x in range(xmin, xmax + 1):
                px = x + 0.5
                w0 = ((y1 - y2) * (px - x2) + (x2 - x1) * (py - y2)) / den
                w1 = ((y2 - y0) * (px - x2) + (x0 - x2) * (py - y2)) / den
                w2 = 1.0 - w0 - w1
                if w0 < 0 or w1 < 0 or w2 < 0:
                    continue
                z = w0 * Z[a] + w1 * Z[b] + w2 * Z[c]
                if z < zbuf[y, x]:
                    zbuf[y, x] = z
                    for k in range(3):
                        v = (w0 * C[a, k] + w1 * C[b, k] + w2 * C[c, k]) * s
                        img[y, x, k] = min(255, max(0, int(v)))
    return img


def render_frame(V, F, camera: Camera, *, colors=None, size: tuple[int, int] = (320, 240)) -> np.ndarray:
    """Render one mesh: ``(H, W, 3)`` uint8 image.

    Parameters
    ----------
    V : (n, 3) float, F : (m, 3) int
    camera : Camera
    colors : (n, 3) uint8 per-vertex colours, or one (3,) colour; default water blue
    size : (W, H) pixels
    """
    W, H = int(size[0]), int(size[1])
    if W < 8 or H < 8 or W > 8192 or H > 8192:
        raise BadInput(f"render size must be between 8 and 8192 pixels a side, got {size}")
    V = np.asarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if colors is None:
        colors = WATER
    C = np.asarray(colors, dtype=np.float64)
    if C.ndim == 1:
        C = np.broadcast_to(C, (len(V), 3))
    C = np.ascontiguousarray(C[:, :3])
    Q = (V - camera.eye) @ camera.R.T
    Z = Q[:, 2]
    fpx = 0.5 * H / np.tan(np.radians(camera.fov) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        P = np.stack([W / 2 + fpx * Q[:, 0] / Z, H / 2 - fpx * Q[:, 1] / Z], axis=1)
    P = np.ascontiguousarray(np.where(np.isfinite(P), P, -1e9))
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    ln = np.linalg.norm(n, axis=1)
    ln[ln == 0] = 1
    centre = V[F].mean(axis=1)
    view = camera.eye - centre
    view /= np.maximum(np.linalg.norm(view, axis=1, keepdims=True), 1e-300)
    lam = np.abs(np.einsum("ij,ij->i", n / ln[:, None], view))
    shade = np.ascontiguousarray(0.35 + 0.65 * lam)
    return _raster(P, np.ascontiguousarray(Z), F, C, shade, W, H)


def contact_sheet(images: Sequence[np.ndarray], *, columns: int | None = None, labels: Sequence[str] | None = None, pad: int = 4) -> np.ndarray:
    """Tile equally sized images into one sheet (row-major), with optional labels under each."""
    if not images:
        raise BadInput("contact sheet: no images")
    H, W = images[0].shape[:2]
    k = len(images)
    cols = columns or int(np.ceil(np.sqrt(k * 1.0)))
    rows = int(np.ceil(k / cols))
    label_h = 14 if labels else 0
    sheet = np.full((rows * (H + label_h + pad) + pad, cols * (W + pad) + pad, 3), 255, dtype=np.uint8)
    for i, im in enumerate(images):
        r, c = divmod(i, cols)
        y, x = pad + r * (H + label_h + pad), pad + c * (W + pad)
        sheet[y : y + H, x : x + W] = im[:H, :W]
    if labels:
        from PIL import Image, ImageDraw

        pil = Image.fromarray(sheet)
        draw = ImageDraw.Draw(pil)
        for i, text in enumerate(labels):
            r, c = divmod(i, cols)
            draw.text((pad + c * (W + pad) + 2, pad + r * (H + label_h + pad) + H + 1), str(text), fill=(30, 30, 30))
        sheet = np.asarray(pil)
    return sheet


def save_png(image: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write an (H, W, 3) uint8 image as PNG, atomically."""
    from PIL import Image

    from smartshapes.core.io import write_bytes_atomic

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buf, format="PNG")
    return write_bytes_atomic(path, buf.getvalue())


def curvature_colors(curv: np.ndarray, *, scale: float | None = None) -> np.ndarray:
    """Diverging colours for a curvature field: blue negative, white zero, red positive.

    ``scale`` (default the 98th percentile of ``|curv|``) maps to full saturation.
    """
    c = np.asarray(curv, dtype=np.float64)
    s = float(scale) if scale else float(np.percentile(np.abs(c), 98)) if c.size else 1.0
    s = s if s > 0 else 1.0
    t = np.clip(c / s, -1, 1)[:, None]
    white = np.array([235.0, 235.0, 235.0])
    red = np.array([215.0, 48.0, 39.0])
    blue = np.array([49.0, 100.0, 189.0])
    out = np.where(t >= 0, white + t * (red - white), white - t * (blue - white))
    return out.astype(np.uint8)


def feature_colors(labels: np.ndarray, *, base=WATER) -> np.ndarray:
    """(n, 3) uint8 vertex colours: water, and one colour per space-time feature id (cycled)."""
    col = np.tile(np.asarray(base, dtype=np.uint8), (len(labels), 1))
    sel = labels >= 0
    col[sel] = FEATURE_COLORS[labels[sel] % len(FEATURE_COLORS)]
    return col


def render_sequence(
    seq,
    frames: Sequence[int],
    *,
    features=None,
    size: tuple[int, int] = (320, 240),
    columns: int | None = None,
    camera: Camera | None = None,
    color_by: str = "water",
) -> np.ndarray:
    """A contact sheet of some frames of a sequence, one labelled tile per frame.

    Parameters
    ----------
    seq : MeshSequence
    frames : frame indices
    features : FeatureSet, optional, colour its space-time features
    size : (W, H) of a tile
    camera : default: :func:`default_camera` on the bounds of the shown frames
    color_by : ``"water"`` or ``"curvature"`` (2H, blue concave, red convex) when no features are given
    """
    if not frames:
        raise BadInput("render: no frames selected")
    from smartshapes.fluids.extraction import load_frame

    loaded = [load_frame(seq, t) for t in frames]
    if camera is None:
        lo = np.min([f.vertices.min(axis=0) for f in loaded], axis=0)
        hi = np.max([f.vertices.max(axis=0) for f in loaded], axis=0)
        camera = default_camera(np.stack([lo, hi]))
    tiles, labels = [], []
    for t, fr in zip(frames, loaded):
        if features is not None:
            lab = features.frame_labels(t, len(fr.vertices))
            col = feature_colors(lab)
            ids = sorted(set(lab[lab >= 0].tolist()))
            text = f"frame {t}: features {', '.join(map(str, ids[:6]))}{'...' if len(ids) > 6 else ''}" if ids else f"frame {t}"
        elif color_by == "curvature":
            from smartshapes.fluids.detection import FrameDetector

            col = curvature_colors(FrameDetector.from_arrays(fr.vertices, fr.faces).curvature())
            text = f"frame {t}"
        else:
            col, text = None, f"frame {t}"
        tiles.append(render_frame(fr.vertices, fr.faces, camera, colors=col, size=size))
        labels.append(text)
    return contact_sheet(tiles, columns=columns, labels=labels)
