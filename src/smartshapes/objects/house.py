"""The house as a complex object: its layout, builder and coherency checks (thesis 3.4.4.3, Fig. 3.36).

Hierarchy: ``house`` (params ``origin`` (3,) ground centre, ``yaw`` (rad), ``footprint`` (k, 2)
the ground polygon in the house's own axes (u along ``yaw``, v to its left; counter-clockwise,
every edge along u or v, its bounding box centred on the origin), ``width`` and ``depth`` (m, the
footprint's bounding box), ``h_min`` / ``h_max`` (floor height bounds, m), ``roof_height`` (m))
-> ``floor`` elements bottom to top (``z0``, ``height``, ``corners`` (k, 2) footprint in the world)
and one ``roof`` -> each floor holds ``k`` ``wall`` elements (``start`` / ``end`` (3,) bottom edge,
``height``; wall ``j`` runs from corner ``j`` to corner ``j + 1``) -> each wall holds its
``window`` elements (openings: ``wall`` index, ``t`` position along it in (0, 1), ``width``, and
the derived ``center`` (3,), ``height``, ``sill``). A footprint is a rectangle (4 corners) or an
orthogonal polygon: ``build_house(footprint="L" | "T" | "U")`` (:func:`footprint_polygon`). The
roof (``corners`` (k, 3) eaves, ``wings`` (m, 4, 3), ``ridges`` (m, 2, 3), ``height``) is one gable
per wing, the wings being the rectangles of the footprint's slab decomposition (:func:`roof_wings`;
an L has two, a T two, a U three); ``ridge`` is the first wing's.

Coherency (:data:`HOUSE_CHECKS`): "Adjacent walls must be orthogonal, the maximum height of each
floor is bounded, and the roof is positioned at the top of the last floor" -- and floors are
stacked from the ground with the house's footprint, walls close each floor, windows sit inside
their wall, the footprint is a simple polygon with walls at least ``MIN_WALL`` long.

A house's elements are built from one :class:`HouseLayout` (its coherent parameters) by
:func:`apply_layout`, and read back by :func:`read_layout`; :func:`build_house` makes a new one.
The house grammar (:mod:`smartshapes.grammars.library.house`) interprets edits as layout changes
and rebuilds the elements from the new layout; :func:`house` is a random coherent house.

Our reading: the thesis's house is a box; the issue asked for orthogonal polygonal footprints and
for the wall drag to go down the hierarchy. A roof over an L, T or U is not described; one gable
per wing of the slab decomposition (cut along the axis that gives fewer wings) is what real L-
and T-shaped houses have, with ridges meeting where the wings cross.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element
from smartshapes.errors import BadInput

__all__ = [
    "HouseLayout",
    "FOOTPRINTS",
    "MIN_SIDE",
    "MIN_WALL",
    "footprint_polygon",
    "house_corners",
    "roof_wings",
    "move_wall",
    "recentred",
    "house_rectangle",
    "normalise_heights",
    "read_layout",
    "window_params",
    "wall_params",
    "roof_for",
    "apply_layout",
    "build_house",
    "floor_area",
    "house",
    "HOUSE_CHECKS",
    "floor_of",
]

#: smallest footprint side (m): each side of the footprint's bounding box
MIN_SIDE = 3.0
#: shortest wall (m) of a polygonal footprint
MIN_WALL = 1.5
#: footprint shapes :func:`footprint_polygon` makes
FOOTPRINTS = ("rect", "L", "T", "U")
#: window sill and height as fractions of the floor height; margin (m) kept at wall ends
SILL, WIN_H, WIN_MARGIN = 0.3, 0.45, 0.3


# --- layout ------------------------------------------------------------------------------------
@dataclass
class HouseLayout:
    """Everything a house's elements are built from (the house's coherent parameters).

    ``windows[i]`` lists the windows of floor ``i`` as ``(id, wall index, t, width)``.
    """

    origin: np.ndarray
    yaw: float
    width: float
    depth: float
    heights: list[float]
    roof_height: float
    h_min: float
    h_max: float
    floor_ids: list[str]
    windows: list[list[tuple[str, int, float, float]]] = field(default_factory=list)
    next_floor: int | None = None
    footprint: np.ndarray | None = None  #: (k, 2) local polygon; None: the width x depth rectangle

    def local_footprint(self) -> np.ndarray:
        if self.footprint is None:
            hw, hd = self.width / 2, self.depth / 2
            return np.array([[-hw, -hd], [hw, -hd], [hw, hd], [-hw, hd]])
        return np.asarray(self.footprint, dtype=np.float64)

    def corners(self) -> np.ndarray:
        return house_corners(self.origin, self.yaw, self.local_footprint())

    def total_height(self) -> float:
        return float(sum(self.heights))


def footprint_polygon(kind: str, width: float, depth: float) -> np.ndarray:
    """(k, 2) counter-clockwise orthogonal footprint ``kind`` ("rect", "L", "T", "U") of bounding box ``width`` x ``depth``, centred.

    L: a bar along the front (0.45 of the depth) and a wing up the left side (0.45 of the width);
    T: a bar along the back (0.45 of the depth) on a centred stem (0.4 of the width); U: a bar along
    the front (0.45 of the depth) with two wings up the sides (0.33 of the width each).
    """
    if kind not in FOOTPRINTS:
        raise BadInput(f"unknown footprint {kind!r}; choose one of {', '.join(FOOTPRINTS)}")
    w, d = float(width) / 2, float(depth) / 2
    if kind == "rect":
        return np.array([[-w, -d], [w, -d], [w, d], [-w, d]])
    if kind == "L":
        tw, td = 0.45 * width, 0.45 * depth
        return np.array([[-w, -d], [w, -d], [w, -d + td], [-w + tw, -d + td], [-w + tw, d], [-w, d]])
    if kind == "T":
        sw, td = 0.4 * width, 0.45 * depth
        return np.array([[-sw / 2, -d], [sw / 2, -d], [sw / 2, d - td], [w, d - td], [w, d], [-w, d], [-w, d - td], [-sw / 2, d - td]])
    tw, td = 0.33 * width, 0.45 * depth
    return np.array([[-w, -d], [w, -d], [w, d], [w - tw, d], [w - tw, -d + td], [-w + tw, -d + td], [-w + tw, d], [-w, d]])


def house_corners(origin: np.ndarray, yaw: float, footprint: np.ndarray) -> np.ndarray:
    """(k, 2) world corners of a local footprint (k, 2) placed at ``origin`` turned by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    F = np.asarray(footprint, dtype=np.float64)
    o = np.asarray(origin, dtype=np.float64)[:2]
    return o + F[:, :1] * np.array([c, s]) + F[:, 1:2] * np.array([-s, c])


def _slabs(F: np.ndarray, axis: int) -> list[tuple[float, float, float, float]]:
    """Rectangles (lo_a, hi_a, lo_b, hi_b) of an orthogonal polygon cut at every vertex coordinate along ``axis``; merged when stacked alike."""
    b = 1 - axis
    cuts = np.unique(np.round(F[:, axis], 12))
    E0, E1 = F, np.roll(F, -1, axis=0)
    across = np.abs(E0[:, axis] - E1[:, axis]) > 1e-12  # edges crossing the slabs (parallel to ``axis``)
    rows = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        m = 0.5 * (lo + hi)
        hit = across & (np.minimum(E0[:, axis], E1[:, axis]) < m) & (np.maximum(E0[:, axis], E1[:, axis]) > m)
        xs = np.sort(E0[hit, b])
        rows.append((lo, hi, [(float(xs[i]), float(xs[i + 1])) for i in range(0, len(xs) - 1, 2)]))
    out = []
    open_: dict[tuple[float, float], float] = {}
    for lo, hi, ivs in rows:
        keys = [(round(a, 9), round(c, 9)) for a, c in ivs]
        for k in list(open_):
            if k not in keys:
                out.append((open_.pop(k), lo, k[0], k[1]))
        for k in keys:
            open_.setdefault(k, lo)
    last = rows[-1][1] if rows else 0.0
    out += [(start, last, k[0], k[1]) for k, start in open_.items()]
    return out


def roof_wings(footprint: np.ndarray) -> np.ndarray:
    """(m, 4, 2) local rectangles covering an orthogonal footprint: its slab decomposition with the fewer pieces."""
    F = np.asarray(footprint, dtype=np.float64)
    best = None
    for axis in (1, 0):
        sl = _slabs(F, axis)
        rects = []
        for lo, hi, a, c in sl:
            if axis == 1:  # slabs in v, intervals in u
                rects.append([[a, lo], [c, lo], [c, hi], [a, hi]])
            else:
                rects.append([[lo, a], [hi, a], [hi, c], [lo, c]])
        if best is None or len(rects) < len(best):
            best = rects
    return np.asarray(best, dtype=np.float64)


def _polygon_problem(F: np.ndarray) -> str | None:
    """Why a local footprint is not a coherent house footprint, or None."""
    from shapely.geometry import Polygon

    P = Polygon(F)
    if not P.is_valid or not P.exterior.is_simple or P.area <= 0:
        return "the footprint is not a simple polygon"
    if Polygon(F).exterior.is_ccw is False:
        return "the footprint is not counter-clockwise"
    e = np.roll(F, -1, axis=0) - F
    if np.any((np.abs(e[:, 0]) > 1e-9) & (np.abs(e[:, 1]) > 1e-9)):
        return "a wall is not along the house's axes"
    if np.linalg.norm(e, axis=1).min() < MIN_WALL - 1e-9:
        return f"a wall is shorter than {MIN_WALL} m"
    ext = F.max(axis=0) - F.min(axis=0)
    if ext.min() < MIN_SIDE - 1e-9:
        return f"the footprint is narrower than {MIN_SIDE} m"
    return None


def move_wall(footprint: np.ndarray, j: int, s: float) -> tuple[np.ndarray, float]:
    """Wall ``j`` of a local footprint moved ``s`` m out along its normal (in if < 0): corners ``j``, ``j + 1`` move.

    Adjacent walls lengthen or shorten, so every wall stays along the axes. ``s`` is clamped (by
    bisection) to the largest part that keeps a coherent footprint (:func:`_polygon_problem`).
    Returns the new footprint and the ``s`` applied.
    """
    F = np.asarray(footprint, dtype=np.float64)
    k = len(F)
    e = F[(j + 1) % k] - F[j]
    n = np.array([e[1], -e[0]]) / max(float(np.hypot(*e)), 1e-12)  # outward for a ccw polygon

    def moved(x: float) -> np.ndarray:
        G = F.copy()
        G[j] += x * n
        G[(j + 1) % k] += x * n
        return G

    if _polygon_problem(moved(s)) is None:
        return moved(s), float(s)
    ok, bad = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (ok + bad)
        if _polygon_problem(moved(mid * s)) is None:
            ok = mid
        else:
            bad = mid
    return moved(ok * s), float(ok * s)


def recentred(lay: "HouseLayout", F: np.ndarray) -> "HouseLayout":
    """``lay`` with local footprint ``F``, its bounding box re-centred on the origin (world corners unchanged)."""
    lo, hi = F.min(axis=0), F.max(axis=0)
    c = 0.5 * (lo + hi)
    co, si = math.cos(lay.yaw), math.sin(lay.yaw)
    o = np.asarray(lay.origin, dtype=np.float64) + np.array([c[0] * co - c[1] * si, c[0] * si + c[1] * co, 0.0])
    G = F - c
    return replace(lay, origin=o, footprint=G, width=float(hi[0] - lo[0]), depth=float(hi[1] - lo[1]))


def house_rectangle(origin: np.ndarray, yaw: float, width: float, depth: float) -> np.ndarray:
    """(4, 2) counter-clockwise corners of the rectangle ``width`` x ``depth`` at ``origin`` (a house's bounding footprint)."""
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = np.array([c, s]), np.array([-s, c])
    o = np.asarray(origin, dtype=np.float64)[:2]
    hw, hd = width / 2, depth / 2
    return np.stack([o - hw * u - hd * v, o + hw * u - hd * v, o + hw * u + hd * v, o - hw * u + hd * v])


def normalise_heights(heights: list[float], index: int, dz: float, h_min: float, h_max: float) -> tuple[list[float], list[tuple[str, int]]]:
    """Floor ``index`` changes height by ``dz``; too-low floors merge down, too-high ones split (3.4.4.3).

    Returns the new heights and the operations done (``("merge", i)``, ``("split", k)``,
    ``("clamp", i)``). Needs ``h_max >= 2 h_min`` so halves of a split stay above ``h_min``.
    """
    hs = list(map(float, heights))
    ops: list[tuple[str, int]] = []
    i = int(index)
    hs[i] += float(dz)
    while hs[i] < h_min and i > 0:
        hs[i - 1] += hs[i]
        del hs[i]
        i -= 1
        ops.append(("merge", i))
    if hs[i] < h_min:
        hs[i] = h_min
        ops.append(("clamp", i))
    if hs[i] > h_max:
        k = math.ceil(hs[i] / h_max - 1e-12)
        hs[i : i + 1] = [hs[i] / k] * k
        ops.append(("split", k))
    return hs, ops


def read_layout(house: Element) -> HouseLayout:
    """The layout of an existing house element (windows read from its walls, or from its floors in older files)."""
    p = house.params
    floors = [c for c in house.children if c.type == "floor"]
    roof = next((c for c in house.children if c.type == "roof"), None)
    windows = []
    for f in floors:
        wins = [w for wall in f.children if wall.type == "wall" for w in wall.children if w.type == "window"]
        wins += [w for w in f.children if w.type == "window"]
        windows.append([(w.id, int(w.params["wall"]), float(w.params["t"]), float(w.params["width"])) for w in wins])
    fp = p.get("footprint")
    return HouseLayout(
        np.asarray(p["origin"], dtype=np.float64).copy(),
        float(p["yaw"]),
        float(p["width"]),
        float(p["depth"]),
        [float(f.params["height"]) for f in floors],
        float(p.get("roof_height", roof.params["height"] if roof is not None else 2.0)),
        float(p["h_min"]),
        float(p["h_max"]),
        [f.id for f in floors],
        windows,
        footprint=None if fp is None else np.asarray(fp, dtype=np.float64).copy(),
    )


def window_params(corners: np.ndarray, z0: float, h: float, wall: int, t: float, width: float) -> dict[str, Any]:
    k = len(corners)
    a, b = corners[wall % k], corners[(wall + 1) % k]
    L = float(np.linalg.norm(b - a))
    width = min(width, max(0.2, L - 2 * WIN_MARGIN))
    lo = (WIN_MARGIN + width / 2) / L
    t = float(np.clip(t, lo, 1.0 - lo)) if lo < 0.5 else 0.5
    xy = a + t * (b - a)
    sill, wh = SILL * h, WIN_H * h
    return {"wall": int(wall), "t": t, "width": float(width), "height": wh, "sill": sill, "center": np.array([xy[0], xy[1], z0 + sill + wh / 2])}


def wall_params(corners: np.ndarray, j: int, z0: float, h: float) -> dict[str, Any]:
    a, b = corners[j], corners[(j + 1) % len(corners)]
    return {"start": np.array([a[0], a[1], z0]), "end": np.array([b[0], b[1], z0]), "height": float(h)}


def _roof_params(
    corners: np.ndarray,
    z: float,
    height: float,
    width: float,
    depth: float,
    *,
    footprint: np.ndarray | None = None,
    origin: np.ndarray | None = None,
    yaw: float = 0.0,
) -> dict[str, Any]:
    """Eaves, wings and ridges of the roof on ``corners`` (k, 2) at height ``z`` (one gable per wing, ridge along its long side)."""
    C = np.column_stack([corners, np.full(len(corners), z)])
    if footprint is None or origin is None:
        wings_w = [np.asarray(corners, dtype=np.float64)] if len(corners) == 4 else []
    else:
        wings_w = [house_corners(origin, yaw, r) for r in roof_wings(footprint)]
    W, Rg = [], []
    for r in wings_w:
        R3 = np.column_stack([r, np.full(4, z)])
        a, b = np.linalg.norm(R3[1] - R3[0]), np.linalg.norm(R3[2] - R3[1])
        if a >= b:  # ridge along the long axis, between the middles of the short sides
            r0, r1 = 0.5 * (R3[0] + R3[3]), 0.5 * (R3[1] + R3[2])
        else:
            r0, r1 = 0.5 * (R3[0] + R3[1]), 0.5 * (R3[2] + R3[3])
        r0[2] = r1[2] = z + height
        W.append(R3)
        Rg.append(np.stack([r0, r1]))
    return {"corners": C, "wings": np.array(W), "ridges": np.array(Rg), "ridge": Rg[0].copy(), "height": float(height)}


def roof_for(lay: "HouseLayout") -> dict[str, Any]:
    z = float(lay.origin[2]) + lay.total_height()
    return _roof_params(lay.corners(), z, lay.roof_height, lay.width, lay.depth, footprint=lay.local_footprint(), origin=lay.origin, yaw=lay.yaw)


def apply_layout(house: Element, lay: HouseLayout) -> None:
    """Rebuild the floors, walls, windows and roof of ``house`` from ``lay``, keeping ids where they exist."""
    p = house.params
    p.update(
        origin=np.asarray(lay.origin, dtype=np.float64).copy(),
        yaw=float(lay.yaw),
        width=float(lay.width),
        depth=float(lay.depth),
        roof_height=float(lay.roof_height),
        footprint=lay.local_footprint().copy(),
    )
    if lay.next_floor is not None:
        p["next_floor"] = int(lay.next_floor)
    corners = lay.corners()
    k = len(corners)
    old = {c.id: c for c in house.children}
    roof = next((c for c in house.children if c.type == "roof"), None)
    for c in list(house.children):
        c.detach()
    z = float(lay.origin[2])
    for i, (fid, h) in enumerate(zip(lay.floor_ids, lay.heights)):
        f = old.get(fid)
        if f is None or f.type != "floor":
            f = Element("floor", id=fid)
        f.params.update(z0=z, height=float(h), corners=corners.copy(), level=i)
        kids = {c.id: c for c in f.children}
        for c in list(f.children):
            kids.update({w.id: w for w in c.children})
            c.detach()
        for c in kids.values():
            if c.parent is not None:
                c.detach()
        walls = []
        for j in range(k):
            wid = f"{fid}.w{j}"
            w = kids.get(wid)
            if w is None or w.type != "wall":
                w = Element("wall", id=wid)
            w.params.clear()
            w.params.update(wall_params(corners, j, z, h))
            f.add_child(w)
            walls.append(w)
        for wid, wall, t, width in lay.windows[i] if i < len(lay.windows) else []:
            if not 0 <= wall < k:
                continue
            e = kids.get(wid)
            if e is None or e.type != "window":
                e = Element("window", id=wid)
            e.params.clear()
            e.params.update(window_params(corners, z, h, wall, t, width))
            walls[wall].add_child(e)
        house.add_child(f)
        z += float(h)
    if roof is None:
        roof = Element("roof", id=f"{house.id}.roof")
    roof.params.clear()
    roof.params.update(roof_for(lay))
    house.add_child(roof)


def build_house(
    *,
    origin=(0.0, 0.0, 0.0),
    yaw: float = 0.0,
    width: float = 9.0,
    depth: float = 7.0,
    floors: int = 2,
    floor_height: float = 3.0,
    roof_height: float = 2.5,
    h_min: float = 2.0,
    h_max: float = 4.2,
    windows_per_wall: int = 2,
    footprint: str | np.ndarray = "rect",
    id: str = "house",
) -> Element:
    """A coherent house element (see the module docstring); ``windows_per_wall`` evenly spaced windows per wall long enough.

    ``footprint``: a shape of :data:`FOOTPRINTS` within the ``width`` x ``depth`` box, or a local
    polygon (k, 2) (counter-clockwise, edges along the axes; its box is re-centred on ``origin``).
    """
    o = np.asarray(origin, dtype=np.float64)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise BadInput(f"house origin must be 3 finite numbers, got {origin!r}")
    for name, v in (("width", width), ("depth", depth)):
        if not (np.isfinite(v) and v >= MIN_SIDE):
            raise BadInput(f"house {name} must be at least {MIN_SIDE} m, got {v!r}")
    if not (0 < h_min and h_max >= 2 * h_min):
        raise BadInput(f"floor bounds need 0 < h_min and h_max >= 2 h_min (so a split floor stays above h_min), got {h_min}, {h_max}")
    if not (h_min <= floor_height <= h_max):
        raise BadInput(f"floor_height {floor_height} m is outside [{h_min}, {h_max}]")
    if isinstance(floors, bool) or not isinstance(floors, (int, np.integer)) or not 1 <= floors <= 60:
        raise BadInput(f"floors must be an integer from 1 to 60, got {floors!r}")
    F = footprint_polygon(footprint, width, depth) if isinstance(footprint, str) else np.asarray(footprint, dtype=np.float64)
    if F.ndim != 2 or F.shape[1] != 2 or len(F) < 4 or not np.all(np.isfinite(F)):
        raise BadInput(f"a footprint is a (k >= 4, 2) polygon, got shape {F.shape}")
    problem = _polygon_problem(F)
    if problem is not None:
        raise BadInput(f"house footprint: {problem}")
    house = Element(
        "house",
        {
            "origin": o,
            "yaw": float(yaw),
            "width": float(width),
            "depth": float(depth),
            "h_min": float(h_min),
            "h_max": float(h_max),
            "roof_height": float(roof_height),
            "next_floor": int(floors),
        },
        id=id,
    )
    fids = [f"{id}.f{i}" for i in range(floors)]
    lay = recentred(
        HouseLayout(
            o, float(yaw), float(width), float(depth), [float(floor_height)] * floors, float(roof_height), float(h_min), float(h_max), fids, []
        ),
        F,
    )
    L = np.linalg.norm(np.roll(lay.local_footprint(), -1, axis=0) - lay.local_footprint(), axis=1)
    wins = []
    for fid in fids:
        row = []
        for k in range(len(L)):
            n = min(windows_per_wall, int((L[k] - 2 * WIN_MARGIN) // 2.2))  # a window needs ~2 m of wall
            for j in range(n):
                row.append((f"{fid}.n{k}{j}", k, (j + 1) / (n + 1), 1.1))
        wins.append(row)
    apply_layout(house, replace(lay, windows=wins))
    return house


def floor_area(house: Element) -> float:
    """Total floor area (m^2): footprint area times number of floors."""
    n = sum(1 for c in house.children if c.type == "floor")
    F = house.params.get("footprint")
    if F is None:
        return float(house.params["width"]) * float(house.params["depth"]) * n
    F = np.asarray(F, dtype=np.float64)
    area = 0.5 * float(np.sum(F[:, 0] * np.roll(F[:, 1], -1) - np.roll(F[:, 0], -1) * F[:, 1]))
    return area * n


def house(*, seed: int = 0, floors: int | None = None, origin=(0.0, 0.0, 0.0), footprint: str = "rect", id: str = "house") -> Element:
    """A random coherent house (deterministic in ``seed``); ``floors`` defaults to 1-3 at random.

    ``footprint``: "rect", "L", "T" or "U" (orthogonal polygons, :func:`footprint_polygon`).

    >>> h = house(seed=2, floors=3)
    >>> [c.type for c in h.children]
    ['floor', 'floor', 'floor', 'roof']
    """
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise BadInput(f"seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4)) if floors is None else floors
    return build_house(
        origin=origin,
        yaw=float(rng.uniform(-0.3, 0.3)),
        width=float(rng.uniform(7.0, 11.0)),
        depth=float(rng.uniform(5.5, 8.0)),
        floors=n,
        floor_height=float(rng.uniform(2.7, 3.3)),
        roof_height=float(rng.uniform(2.0, 3.2)),
        windows_per_wall=int(rng.integers(1, 3)),
        footprint=footprint,
        id=id,
    )


# --- coherency ----------------------------------------------------------------------------------------
HOUSE_CHECKS = CoherencyChecks()


def _floors(h: Element) -> list[Element]:
    return [c for c in h.children if c.type == "floor"]


@HOUSE_CHECKS.hierarchical("house", name="house.floors_stacked", tolerance=1e-9, unit="m")
def floors_stacked(h: Element) -> list[tuple[str, float]]:
    """Each floor starts where the one below ends; the first on the ground (floor linear arrangement)."""
    z = float(np.asarray(h.params["origin"])[2])
    out = []
    for f in _floors(h):
        out.append((f"floor {f.id}", abs(float(f.params["z0"]) - z)))
        z = float(f.params["z0"]) + float(f.params["height"])
    return out


@HOUSE_CHECKS.hierarchical("house", name="house.footprint", tolerance=1e-9, unit="m")
def footprint(h: Element) -> list[tuple[str, float]]:
    """Each floor's corners are the house's footprint placed (so floors are aligned, walls along the house's axes)."""
    R = read_layout(h).corners()
    out = []
    for f in _floors(h):
        C = np.asarray(f.params["corners"], dtype=np.float64)
        out.append((f"floor {f.id}", float(np.abs(C - R).max()) if C.shape == R.shape else float("inf")))
    return out


@HOUSE_CHECKS.internal("house", name="house.footprint_simple", tolerance=0.0, unit="")
def footprint_simple(h: Element) -> float:
    """0 when the footprint is a simple, counter-clockwise polygon with walls along the axes, at least MIN_WALL long; else inf."""
    return 0.0 if _polygon_problem(read_layout(h).local_footprint()) is None else float("inf")


@HOUSE_CHECKS.hierarchical("house", name="house.roof_on_top", tolerance=1e-9, unit="m")
def roof_on_top(h: Element) -> list[tuple[str, float]]:
    """The roof's eaves are the last floor's top, its wings and ridges those of the footprint, and there is exactly one roof."""
    roofs = [c for c in h.children if c.type == "roof"]
    fl = _floors(h)
    if len(roofs) != 1 or not fl:
        return [("roof count", float("inf"))]
    top = fl[-1]
    z = float(top.params["z0"]) + float(top.params["height"])
    C = np.asarray(top.params["corners"])
    want = np.column_stack([C, np.full(len(C), z)])
    r = roofs[0]
    got = np.asarray(r.params["corners"], dtype=np.float64)
    if got.shape != want.shape:
        return [(f"roof {r.id}", float("inf"))]
    dev = float(np.abs(got - want).max())
    lay = read_layout(h)
    ideal = _roof_params(C, z, float(r.params["height"]), lay.width, lay.depth, footprint=lay.local_footprint(), origin=lay.origin, yaw=lay.yaw)
    ridges = np.asarray(r.params.get("ridges", np.asarray(r.params["ridge"])[None]), dtype=np.float64)
    if ridges.shape != ideal["ridges"].shape:
        return [(f"roof {r.id}", float("inf"))]
    dev = max(dev, float(np.abs(ridges - ideal["ridges"]).max()))
    return [(f"roof {r.id}", dev)]


@HOUSE_CHECKS.internal("floor", name="floor.height_bounds", tolerance=1e-9, unit="m")
def height_bounds(f: Element) -> float:
    """How far the floor height is outside [h_min, h_max] of its house."""
    h = f.parent
    if h is None:
        return 0.0
    x = float(f.params["height"])
    return max(0.0, float(h.params["h_min"]) - x, x - float(h.params["h_max"]))


@HOUSE_CHECKS.hierarchical("floor", name="floor.walls_closed", tolerance=1e-9, unit="m")
def walls_closed(f: Element) -> list[tuple[str, float]]:
    """Wall k runs from corner k to corner k + 1 at the floor's level, as high as the floor."""
    C = np.asarray(f.params["corners"], dtype=np.float64)
    z0, h = float(f.params["z0"]), float(f.params["height"])
    walls = [c for c in f.children if c.type == "wall"]
    if len(walls) != len(C):
        return [("wall count", float("inf"))]
    out = []
    for k, w in enumerate(walls):
        a = np.r_[C[k], z0]
        b = np.r_[C[(k + 1) % len(C)], z0]
        dev = max(
            float(np.abs(np.asarray(w.params["start"]) - a).max()),
            float(np.abs(np.asarray(w.params["end"]) - b).max()),
            abs(float(w.params["height"]) - h),
        )
        out.append((f"wall {w.id}", dev))
    return out


@HOUSE_CHECKS.hierarchical("floor", name="floor.walls_orthogonal", tolerance=1e-9, unit="")
def walls_orthogonal(f: Element) -> list[tuple[str, float]]:
    """|cos| of the angle between adjacent walls (0 when orthogonal) -- and the walls are horizontal."""
    walls = [c for c in f.children if c.type == "wall"]
    if len(walls) < 4:
        return [("wall count", float("inf"))]
    D = [np.asarray(w.params["end"], dtype=np.float64) - np.asarray(w.params["start"], dtype=np.float64) for w in walls]
    out = []
    n = len(walls)
    for k in range(n):
        a, b = D[k], D[(k + 1) % n]
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na < 1e-12 or nb < 1e-12:
            out.append((f"walls {walls[k].id}", float("inf")))
            continue
        out.append((f"walls {walls[k].id} / {walls[(k + 1) % n].id}", max(abs(float(a @ b) / (na * nb)), abs(a[2]) / na)))
    return out


@HOUSE_CHECKS.internal("wall", name="wall.min_length", tolerance=1e-9, unit="m")
def wall_min_length(w: Element) -> float:
    """How much shorter than MIN_WALL the wall is."""
    return max(0.0, MIN_WALL - float(np.linalg.norm(np.asarray(w.params["end"]) - np.asarray(w.params["start"]))))


def floor_of(win: Element) -> Element | None:
    """The floor of a window (its wall's parent; older files hold windows directly under floors)."""
    p = win.parent
    if p is not None and p.type == "wall":
        p = p.parent
    return p if p is not None and p.type == "floor" else None


@HOUSE_CHECKS.internal("window", name="window.on_wall", tolerance=1e-9, unit="m")
def window_on_wall(win: Element) -> float:
    """Distance from the window's centre to its place on its wall, plus how far it overflows the wall."""
    f = floor_of(win)
    if f is None:
        return float("inf")
    C = np.asarray(f.params["corners"], dtype=np.float64)
    k = int(win.params["wall"])
    wall = win.parent  # never None here: floor_of found the window's floor through it
    if not 0 <= k < len(C) or (wall is not None and wall.type == "wall" and not wall.id.endswith(f".w{k}")):
        return float("inf")
    a, b = C[k], C[(k + 1) % len(C)]
    L = float(np.linalg.norm(b - a))
    t, w = float(win.params["t"]), float(win.params["width"])
    h = float(f.params["height"])
    xy = a + t * (b - a)
    want = np.array([xy[0], xy[1], float(f.params["z0"]) + float(win.params["sill"]) + float(win.params["height"]) / 2])
    dev = float(np.linalg.norm(np.asarray(win.params["center"], dtype=np.float64) - want))
    over = max(0.0, w / 2 - t * L, t * L + w / 2 - L, float(win.params["sill"]) + float(win.params["height"]) - h)
    return dev + over
