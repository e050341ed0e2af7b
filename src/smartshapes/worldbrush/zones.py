"""Synthesis and influence zones (thesis Fig. 3.18): rectangles, closed polygons, discs and their unions.

Every tool is a synthesis zone D (where elements are born) plus an influence zone (whose elements
are neighbours in the acceptance ratio but are never changed): *paste* enlarges D by a margin,
*gradient* uses the neighbouring slices, *brush* the union of the previous dabs, *stretch* the
whole selected rectangle. A :class:`Zone` wraps a shapely geometry, with an exact fast path for
axis-aligned rectangles, which are half-open (``x0 <= x < x1``, ``y0 <= y < y1``) so that the
slices of a gradient partition their rectangle. General zones contain a point when it lies in
the geometry's interior (``shapely.contains_xy``).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Point as _SPoint
from shapely.geometry import Polygon as _SPolygon
from shapely.geometry import box as _sbox

from smartshapes.errors import BadInput

__all__ = ["Zone", "rect_zone", "polygon_zone", "disc_zone", "clip_to_world", "parse_rect", "parse_points"]


class Zone:
    """A planar region: a shapely (Multi)Polygon, with an exact path for rectangles.

    Use :func:`rect_zone`, :func:`polygon_zone`, :func:`disc_zone` or the set operations
    (:meth:`union`, :meth:`difference`, :meth:`buffer`) to make one.
    """

    __slots__ = ("geometry", "rect", "_prepared")

    def __init__(self, geometry, rect: tuple[float, float, float, float] | None = None):
        if geometry is None or geometry.is_empty:
            geometry = _SPolygon()
        self.geometry = geometry
        self.rect = rect  # (x0, y0, x1, y1) when this is an axis-aligned rectangle
        self._prepared = False

    def __repr__(self) -> str:
        if self.rect is not None:
            return f"Zone(rect={[round(v, 6) for v in self.rect]})"
        return f"Zone({self.geometry.geom_type}, area={self.area:.6g})"

    # --- measures ---------------------------------------------------------------------------------
    @property
    def area(self) -> float:
        if self.rect is not None:
            x0, y0, x1, y1 = self.rect
            return (x1 - x0) * (y1 - y0)
        return float(self.geometry.area)

    @property
    def is_empty(self) -> bool:
        return self.area <= 0.0

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """Bounding box as (xmin, xmax, ymin, ymax)."""
        if self.rect is not None:
            x0, y0, x1, y1 = self.rect
            return (x0, x1, y0, y1)
        if self.geometry.is_empty:
            return (0.0, 0.0, 0.0, 0.0)
        x0, y0, x1, y1 = self.geometry.bounds
        return (float(x0), float(x1), float(y0), float(y1))

    # --- tests -----------------------------------------------------------------------------------
    def contains(self, points) -> np.ndarray:
        """(n,) bool: which of the (n, 2) points lie in the zone."""
        P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if self.rect is not None:
            x0, y0, x1, y1 = self.rect
            return (P[:, 0] >= x0) & (P[:, 0] < x1) & (P[:, 1] >= y0) & (P[:, 1] < y1)
        if self.geometry.is_empty or len(P) == 0:
            return np.zeros(len(P), dtype=bool)
        if not self._prepared:
            shapely.prepare(self.geometry)
            self._prepared = True
        x0, y0, x1, y1 = self.geometry.bounds
        near = (P[:, 0] >= x0) & (P[:, 0] <= x1) & (P[:, 1] >= y0) & (P[:, 1] <= y1)
        out = np.zeros(len(P), dtype=bool)
        idx = np.flatnonzero(near)
        if len(idx):
            out[idx] = shapely.contains_xy(self.geometry, P[idx, 0], P[idx, 1])
        return out

    def ring_edges(self) -> np.ndarray:
        """(E, 4) float64 ``[x0, y0, x1, y1]``: every edge of the zone's exterior and interior rings (an even-odd point test)."""
        if self.rect is not None:
            x0, y0, x1, y1 = self.rect
            rings = [np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])]
        else:
            polys = getattr(self.geometry, "geoms", [self.geometry])
            rings = [np.asarray(r.coords)[:, :2] for p in polys if not p.is_empty for r in [p.exterior, *p.interiors]]
        if not rings:
            return np.zeros((0, 4))
        return np.ascontiguousarray(np.concatenate([np.hstack([r[:-1], r[1:]]) for r in rings]), dtype=np.float64)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 2) points uniform in the zone (rejection sampling from the bounding box)."""
        n = int(n)
        if n <= 0:
            return np.zeros((0, 2))
        if self.is_empty:
            raise BadInput("cannot sample points in an empty zone")
        x0, x1, y0, y1 = self.extent
        if self.rect is not None:
            u = rng.random((n, 2))
            return np.column_stack([x0 + u[:, 0] * (x1 - x0), y0 + u[:, 1] * (y1 - y0)])
        frac = self.area / max((x1 - x0) * (y1 - y0), 1e-300)
        out = np.empty((n, 2))
        got = 0
        while got < n:
            m = int(min(4_000_000, max(64, (n - got) / max(frac, 1e-3) * 1.2)))
            u = rng.random((m, 2))
            cand = np.column_stack([x0 + u[:, 0] * (x1 - x0), y0 + u[:, 1] * (y1 - y0)])
            cand = cand[self.contains(cand)]
            k = min(len(cand), n - got)
            out[got : got + k] = cand[:k]
            got += k
        return out

    # --- set operations --------------------------------------------------------------------------
    def buffer(self, margin: float) -> Zone:
        """The zone grown by ``margin`` (>= 0; square corners kept for rectangles)."""
        margin = float(margin)
        if margin < 0 or not math.isfinite(margin):
            raise BadInput(f"influence margin must be a finite number >= 0, got {margin}")
        if margin == 0:
            return self
        if self.rect is not None:
            x0, y0, x1, y1 = self.rect
            return rect_zone(x0 - margin, y0 - margin, x1 + margin, y1 + margin)
        return Zone(self.geometry.buffer(margin, join_style="mitre"))

    def union(self, other: Zone) -> Zone:
        if self.is_empty:
            return other
        if other.is_empty:
            return self
        return Zone(shapely.union(self.geometry, other.geometry))

    def difference(self, other: Zone) -> Zone:
        if other.is_empty or self.is_empty:
            return self
        return Zone(shapely.difference(self.geometry, other.geometry))

    def intersection(self, other: Zone) -> Zone:
        if self.rect is not None and other.rect is not None:
            a, b = self.rect, other.rect
            x0, y0, x1, y1 = max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])
            if x0 >= x1 or y0 >= y1:
                return Zone(None)
            return rect_zone(x0, y0, x1, y1)
        return Zone(shapely.intersection(self.geometry, other.geometry))

    def within_extent(self, extent) -> bool:
        """Whether the zone lies inside the rectangle ``extent`` (xmin, xmax, ymin, ymax), to rounding."""
        x0, x1, y0, y1 = self.extent
        ex0, ex1, ey0, ey1 = extent
        tol = 1e-9 * max(abs(ex1 - ex0), abs(ey1 - ey0), 1.0)
        return x0 >= ex0 - tol and x1 <= ex1 + tol and y0 >= ey0 - tol and y1 <= ey1 + tol

    def overlaps_extent(self, extent) -> bool:
        x0, x1, y0, y1 = self.extent
        ex0, ex1, ey0, ey1 = extent
        return x0 < ex1 and x1 > ex0 and y0 < ey1 and y1 > ey0

    # --- serialisation ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        if self.rect is not None:
            return {"rect": list(self.rect)}
        return {"wkt": self.geometry.wkt}

    @classmethod
    def from_dict(cls, d: dict) -> Zone:
        if "rect" in d:
            return rect_zone(*d["rect"])
        if "polygon" in d:
            return polygon_zone(d["polygon"])
        if "wkt" in d:
            return Zone(shapely.from_wkt(d["wkt"]))
        raise BadInput(f"zone: expected a 'rect', 'polygon' or 'wkt' entry, got keys {sorted(d)}")


def rect_zone(x0: float, y0: float, x1: float, y1: float) -> Zone:
    """The axis-aligned rectangle ``[x0, x1) x [y0, y1)`` (corners in any order)."""
    vals = [float(v) for v in (x0, y0, x1, y1)]
    if not all(math.isfinite(v) for v in vals):
        raise BadInput(f"rectangle corners must be finite numbers, got {vals}")
    x0, y0, x1, y1 = vals
    x0, x1 = min(x0, x1), max(x0, x1)
    y0, y1 = min(y0, y1), max(y0, y1)
    if x0 == x1 or y0 == y1:
        raise BadInput(f"rectangle {[x0, y0, x1, y1]} has zero area; give two opposite corners X0,Y0,X1,Y1")
    return Zone(_sbox(x0, y0, x1, y1), rect=(x0, y0, x1, y1))


def polygon_zone(points) -> Zone:
    """The closed polygon through ``points`` ((m, 2), m >= 3; self-intersections are repaired)."""
    P = np.asarray(points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 2 or len(P) < 3:
        raise BadInput(f"a polygon zone needs at least 3 points (m, 2), got shape {P.shape}")
    if not np.isfinite(P).all():
        raise BadInput("polygon zone points must be finite")
    g = _SPolygon(P)
    if not g.is_valid:
        g = shapely.make_valid(g)
        g = shapely.union_all([p for p in getattr(g, "geoms", [g]) if p.geom_type in ("Polygon", "MultiPolygon")])
    z = Zone(g)
    if z.is_empty:
        raise BadInput("the polygon zone has zero area")
    return z


def disc_zone(center, radius: float, *, segments: int = 64) -> Zone:
    """A disc (a regular polygon of ``segments`` sides, area within 0.2 % of pi r^2)."""
    r = float(radius)
    if not (r > 0 and math.isfinite(r)):
        raise BadInput(f"disc radius must be a positive number, got {radius!r}")
    c = np.asarray(center, dtype=np.float64).reshape(2)
    return Zone(_SPoint(float(c[0]), float(c[1])).buffer(r, quad_segs=max(4, segments // 4)))


def clip_to_world(zone: Zone, world, what: str = "zone") -> Zone:
    """``zone`` within the extent of ``world`` (anything with an ``extent`` (xmin, xmax, ymin, ymax)).

    Raises BadInput naming ``what`` (``"paste zone"``, ``"brush dab"``...) when the zone lies
    outside the extent or does not overlap it.
    """
    x0, x1, y0, y1 = world.extent
    if not zone.overlaps_extent(world.extent):
        raise BadInput(f"the {what} {[round(v, 6) for v in zone.extent]} (xmin, xmax, ymin, ymax) lies outside the world extent {list(world.extent)}")
    clipped = zone.intersection(rect_zone(x0, y0, x1, y1))
    if clipped.is_empty:
        raise BadInput(f"the {what} does not overlap the world extent {list(world.extent)}")
    return clipped


def parse_rect(text: str, what: str = "--rect") -> Zone:
    """``"X0,Y0,X1,Y1"`` -> rectangle zone (BadInput naming the option otherwise)."""
    try:
        vals = [float(v) for v in str(text).replace(" ", "").split(",")]
    except ValueError:
        raise BadInput(f"{what}: expected four numbers X0,Y0,X1,Y1, got {text!r}") from None
    if len(vals) != 4:
        raise BadInput(f"{what}: expected four numbers X0,Y0,X1,Y1, got {len(vals)} in {text!r}")
    return rect_zone(*vals)


def parse_points(text: str, what: str = "--stroke") -> np.ndarray:
    """``"x,y x,y ..."`` -> (m, 2) float array."""
    pts = []
    for tok in str(text).replace(";", " ").split():
        parts = tok.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            pts.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise BadInput(f"{what}: expected points as 'x,y x,y ...', could not read {tok!r}") from None
    if not pts:
        raise BadInput(f"{what}: no points given; write them as 'x,y x,y ...'")
    P = np.array(pts, dtype=np.float64)
    if not np.isfinite(P).all():
        raise BadInput(f"{what}: points must be finite numbers")
    return P
