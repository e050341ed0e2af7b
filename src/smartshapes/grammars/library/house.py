"""The house grammar: a man-made object whose walls stay orthogonal and floors bounded (thesis 3.4.4.3, Fig. 3.36).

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

Rules ("element specific deformation interpretation"):

* ``house.reshape`` (house, d, none/parent): the closest coherent change to d: the footprint
  slides with d at its centre (on the ground), turns with d about the vertical, each wall moves
  out or in by d at its middle (along its normal, so the walls stay orthogonal); the height change
  at the top scales the last floor.
* ``house.persistent`` (house, d, parent): a persistent house follows rigidly.
* ``roof.up`` (roof, d, none) -> ``(house, d, roof)``; ``house.roof_drag`` (house, d, child from
  the roof): "a vertical translation of the roof is propagated to the house object and
  interpreted as a global vertical scaling" -> ``(house, scale_z, house)``;
  ``house.scale_last_floor`` (house, scale, self): "a house scaling is interpreted as a scaling of
  the last floor".
* ``floor.up`` / ``house.floor_drag``: a floor dragged up or down changes its own height.
* "A translation of a wall piece is interpreted a horizontal wall extrusion, which also results in
  a re-generation of the roof thanks to our bilateral grammar rules" -- *downward*, element by
  element: ``wall.up`` (wall, d, none) -> ``(floor, d, wall)``; ``floor.wall_drag`` (floor, d,
  child) -> ``(house, extrude(j, s), floor)``; ``house.extrude`` (house, extrude, child): the
  footprint's edge ``j`` moves ``s`` along its normal (clamped so the polygon stays simple and no
  wall gets shorter than ``MIN_WALL``), then ``⊕ (floor, extrude, house)`` for every floor and
  ``(roof, extrude, house)``; ``floor.extrude`` (floor, extrude, parent): its corners ``j`` and
  ``j + 1`` move, then ``⊕ (wall, extrude, floor)`` for walls ``j - 1``, ``j``, ``j + 1``;
  ``wall.extrude`` (wall, extrude, parent): wall ``j`` translates and so do its windows
  (``window.follow``), walls ``j +- 1`` lengthen or shorten and their windows keep their place
  (``window.refit``, pushed back inside if the wall got too short); ``roof.refit`` rebuilds the
  roof on the new footprint. Nothing else of the house is touched (ids, other walls, windows).
* ``window.slide`` (window, d, none): a window slides along its wall, kept inside it.
* floors: "A floor higher than a given threshold splits into two floors on top of each other, an
  in return a floor too low is merged with the underlying one" (:func:`normalise_heights`).

The rules that change the floors' number (reshape, roof drag, floor drag) compute a new
:class:`HouseLayout` and emit one topological terminal that rebuilds the floors, walls, windows and
roof from it (keeping element ids).

Our reading: the thesis's house is a box; the issue asked for orthogonal polygonal footprints and
for the wall drag to go down the hierarchy. A roof over an L, T or U is not described; one gable
per wing of the slab decomposition (cut along the axis that gives fewer wings) is what real L-
and T-shaped houses have, with ridges meeting where the wings cross.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Deformation, Scale, Translate, register_deformation
from smartshapes.grammars.rules import Context, Grammar
from smartshapes.grammars.symbols import PHASE_TOPOLOGY, Symbol

__all__ = [
    "Extrude",
    "HouseLayout",
    "FOOTPRINTS",
    "MIN_WALL",
    "footprint_polygon",
    "house_corners",
    "roof_wings",
    "move_wall",
    "house_grammar",
    "install_house_rules",
    "build_house",
    "read_layout",
    "apply_layout",
    "normalise_heights",
    "house_rectangle",
    "floor_area",
    "HOUSE_CHECKS",
    "MIN_SIDE",
]

GEOM = "geometric"
#: smallest footprint side (m): each side of the footprint's bounding box
MIN_SIDE = 3.0
#: shortest wall (m) of a polygonal footprint
MIN_WALL = 1.5
#: footprint shapes :func:`footprint_polygon` makes
FOOTPRINTS = ("rect", "L", "T", "U")
#: window sill and height as fractions of the floor height; margin (m) kept at wall ends
SILL, WIN_H, WIN_MARGIN = 0.3, 0.45, 0.3


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Extrude(Deformation):
    """A horizontal wall extrusion: wall ``side`` (0 to k - 1) of a house moves out by ``amount`` m (in if < 0).

    A deformation type of the house grammar's own (thesis 3.4.4.3), registered like any user type.
    """

    kind: ClassVar[str] = "extrude"
    side: int = 0
    amount: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.side, bool) or not isinstance(self.side, (int, np.integer)) or int(self.side) < 0:
            raise BadInput(f"a house's walls are numbered from 0, got {self.side!r}")
        a = float(self.amount)
        if not np.isfinite(a):
            raise BadInput("extrusion amount must be finite")
        object.__setattr__(self, "side", int(self.side))
        object.__setattr__(self, "amount", a)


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


def _recentred(lay: "HouseLayout", F: np.ndarray) -> "HouseLayout":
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


def _window_params(corners: np.ndarray, z0: float, h: float, wall: int, t: float, width: float) -> dict[str, Any]:
    k = len(corners)
    a, b = corners[wall % k], corners[(wall + 1) % k]
    L = float(np.linalg.norm(b - a))
    width = min(width, max(0.2, L - 2 * WIN_MARGIN))
    lo = (WIN_MARGIN + width / 2) / L
    t = float(np.clip(t, lo, 1.0 - lo)) if lo < 0.5 else 0.5
    xy = a + t * (b - a)
    sill, wh = SILL * h, WIN_H * h
    return {"wall": int(wall), "t": t, "width": float(width), "height": wh, "sill": sill, "center": np.array([xy[0], xy[1], z0 + sill + wh / 2])}


def _wall_params(corners: np.ndarray, j: int, z0: float, h: float) -> dict[str, Any]:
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


def _roof_for(lay: "HouseLayout") -> dict[str, Any]:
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
            w.params.update(_wall_params(corners, j, z, h))
            f.add_child(w)
            walls.append(w)
        for wid, wall, t, width in lay.windows[i] if i < len(lay.windows) else []:
            if not 0 <= wall < k:
                continue
            e = kids.get(wid)
            if e is None or e.type != "window":
                e = Element("window", id=wid)
            e.params.clear()
            e.params.update(_window_params(corners, z, h, wall, t, width))
            walls[wall].add_child(e)
        house.add_child(f)
        z += float(h)
    if roof is None:
        roof = Element("roof", id=f"{house.id}.roof")
    roof.params.clear()
    roof.params.update(_roof_for(lay))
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
    lay = _recentred(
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


# --- layout changes ------------------------------------------------------------------------------
def _fresh_floor_ids(
    house: Element, lay: HouseLayout, heights: list[float], index: int, ops: list[tuple[str, int]]
) -> tuple[list[str], list[list], int]:
    """Floor ids, windows and the next floor counter after :func:`normalise_heights` changed floor ``index``."""
    ids = list(lay.floor_ids)
    wins = [list(w) for w in lay.windows]
    counter = int(house.params.get("next_floor", len(ids))) if lay.next_floor is None else lay.next_floor
    i = index
    for op, k in ops:
        if op == "merge":
            # floor k + 1 merged into floor k: its windows go
            del ids[k + 1]
            del wins[k + 1]
            i = k
        elif op == "split":
            base = wins[i]
            new_ids, new_wins = [], []
            for _ in range(k - 1):
                fid = f"{house.id}.f{counter}"
                counter += 1
                new_ids.append(fid)
                new_wins.append([(f"{fid}.n{w[0].rsplit('.n', 1)[-1]}", w[1], w[2], w[3]) for w in base])
            ids[i + 1 : i + 1] = new_ids
            wins[i + 1 : i + 1] = new_wins
    assert len(ids) == len(heights)
    return ids, wins, counter


def _change_floor(house: Element, lay: HouseLayout, index: int, dz: float) -> HouseLayout:
    hs, ops = normalise_heights(lay.heights, index, dz, lay.h_min, lay.h_max)
    ids, wins, counter = _fresh_floor_ids(house, lay, hs, index, ops)
    return replace(lay, heights=hs, floor_ids=ids, windows=wins, next_floor=counter)


def _extrude(lay: HouseLayout, side: int, amount: float) -> HouseLayout:
    """Wall ``side`` moves out by ``amount`` along its normal (clamped, :func:`move_wall`); the footprint is re-centred."""
    F, _ = move_wall(lay.local_footprint(), int(side) % len(lay.local_footprint()), float(amount))
    return _recentred(lay, F)


def _slide(house: Element, t: np.ndarray) -> None:
    """Translate a whole house horizontally by ``t`` (3,) (every point parameter of its subtree)."""
    t2 = t[:2]
    for e in house.preorder():
        p = e.params
        for k in ("origin", "start", "end", "center", "corners", "ridge", "ridges", "wings"):
            v = p.get(k)
            if v is None:
                continue
            a = np.asarray(v, dtype=np.float64)
            p[k] = a + (t2 if a.shape[-1] == 2 else t)


def _terminal(ctx: Context, house: Element, lay: HouseLayout, d: Deformation):
    def apply(elements: list[Element], _d: Deformation) -> None:
        apply_layout(elements[0], lay)

    return ctx.terminal((house,), d, apply, phase=PHASE_TOPOLOGY)


def reshape_layout(house: Element, d: Deformation) -> HouseLayout:
    """The closest coherent layout to ``d`` applied to ``house`` (slide, turn, each wall moved along its normal, last-floor scale)."""
    lay = read_layout(house)
    o = lay.origin
    corners = lay.corners()
    k = len(corners)
    top = o + np.array([0.0, 0.0, lay.total_height()])
    mids = 0.5 * (corners + np.roll(corners, -1, axis=0))
    pts = np.vstack([o, o + np.array([math.cos(lay.yaw), math.sin(lay.yaw), 0.0]), top, np.column_stack([mids, np.full(k, o[2])])])
    q = d(pts)
    new_o = np.array([q[0, 0], q[0, 1], o[2]])
    axis = q[1, :2] - q[0, :2]
    yaw = math.atan2(axis[1], axis[0]) if np.linalg.norm(axis) > 1e-12 else lay.yaw
    lay = replace(lay, origin=new_o, yaw=yaw)
    F = lay.local_footprint()
    # each wall's middle, moved by d, in the moved house's axes: how far out along its normal
    c, s_ = math.cos(yaw), math.sin(yaw)
    rel = q[3:, :2] - new_o[:2]
    local = np.column_stack([rel @ np.array([c, s_]), rel @ np.array([-s_, c])])
    for j in range(k):
        e = F[(j + 1) % k] - F[j]
        n = np.array([e[1], -e[0]]) / max(float(np.hypot(*e)), 1e-12)
        mid = 0.5 * (F[j] + F[(j + 1) % k])
        out = float((local[j] - mid) @ n)
        if abs(out) > 1e-12:
            F, _ = move_wall(F, j, out)
    lay = _recentred(lay, F)
    dz = float((q[2, 2] - q[0, 2]) - lay.total_height())
    if abs(dz) > 1e-12:
        lay = _change_floor(house, lay, len(lay.heights) - 1, dz)
    return lay


# --- rules ------------------------------------------------------------------------------------------
def install_house_rules(g: Grammar) -> Grammar:
    """Add the house rules, types and checks to ``g``."""
    from smartshapes.grammars.library.colour import install_colour_rules

    g.declare(
        "house",
        points=("origin",),
        anchor=lambda e: (
            np.asarray(e.params["origin"], dtype=np.float64)
            + np.array([0, 0, sum(float(f.params["height"]) for f in e.children if f.type == "floor")])
        ),
        doc="a house: ground centre, yaw, footprint size, floor bounds",
    )
    g.declare(
        "floor",
        anchor=lambda e: np.r_[np.asarray(e.params["corners"]).mean(axis=0), float(e.params["z0"]) + float(e.params["height"])],
        doc="a storey: z0, height, footprint corners",
    )
    g.declare(
        "wall",
        points=("start", "end"),
        anchor=lambda e: 0.5 * (np.asarray(e.params["start"]) + np.asarray(e.params["end"])) + np.array([0, 0, 0.5 * float(e.params["height"])]),
        doc="a wall: bottom edge start-end, height",
    )
    g.declare("window", points=("center",), doc="a window on a wall: position t, width; derived centre")
    g.declare(
        "roof",
        points=("corners", "ridge", "ridges", "wings"),
        anchor=lambda e: np.asarray(e.params["ridge"]).mean(axis=0),
        doc="a roof of one gable per wing: eave corners, wings, ridges",
    )
    g.checks = g.checks.merge(HOUSE_CHECKS)

    @g.rule("house", GEOM, "parent", name="house.persistent", priority=2, when=lambda s: any(e.persistent for e in s.elements))
    def house_persistent(sym: Symbol, ctx: Context):
        """A persistent house reached from above keeps its shape and follows its ground centre rigidly."""
        out: list = []
        for i, h in enumerate(sym.elements):
            d = sym.deformation.row(i)
            o = np.asarray(h.params["origin"], dtype=np.float64)
            t = (d(o[None])[0] - o) * np.array([1.0, 1.0, 0.0])
            lay = read_layout(h)
            out.append(_terminal(ctx, h, replace(lay, origin=o + t), Translate(t)))
        return out

    @g.rule("house", GEOM, ("none", "parent"), name="house.reshape")
    def house_reshape(sym: Symbol, ctx: Context):
        """The closest coherent house: slide and turn on the ground, extrude sides, scale the last floor."""
        out: list = []
        for i, h in enumerate(sym.elements):
            d = sym.deformation.row(i)
            if d.kind == "translate":
                # a slide on the ground: every point of the house moves by t, nothing is rebuilt
                t = np.asarray(d.vector, dtype=np.float64).reshape(3) * np.array([1.0, 1.0, 0.0])  # type: ignore[attr-defined]
                out.append(ctx.terminal((h,), d, lambda els, _d, t=t: _slide(els[0], t)))
                continue
            out.append(_terminal(ctx, h, reshape_layout(h, d), d))
        return out

    @g.rule("roof", GEOM, "none", name="roof.up")
    def roof_up(sym: Symbol, ctx: Context):
        """A roof drag goes to the house (``D_up``)."""
        return ctx.up(sym)

    @g.rule("house", GEOM, "child", name="house.roof_drag", when=lambda s: s.emitter is not None and s.emitter.type == "roof")
    def house_roof_drag(sym: Symbol, ctx: Context):
        """A vertical roof drag becomes a vertical house scale about the ground (3.4.4.3)."""
        h = sym.element
        lay = read_layout(h)
        ridge = np.asarray(sym.emitter.params["ridge"], dtype=np.float64).mean(axis=0)
        dz = float(sym.deformation(ridge[None])[0, 2] - ridge[2])
        H = lay.total_height()
        s = max((H + dz) / H, 1e-6)
        return [Symbol((h,), Scale([1.0, 1.0, s], lay.origin), (h,), Relation.SELF)]

    @g.rule("house", "scale", "self", name="house.scale_last_floor")
    def house_scale_last_floor(sym: Symbol, ctx: Context):
        """A house scaling is interpreted as a scaling of the last floor, which may split or merge (3.4.4.3)."""
        h = sym.element
        lay = read_layout(h)
        dz = (float(sym.deformation.factors[2]) - 1.0) * lay.total_height()  # type: ignore[attr-defined]
        return [_terminal(ctx, h, _change_floor(h, lay, len(lay.heights) - 1, dz), sym.deformation)]

    @g.rule("floor", GEOM, "none", name="floor.up")
    def floor_up(sym: Symbol, ctx: Context):
        """A floor drag goes to the house (``D_up``)."""
        return ctx.up(sym)

    @g.rule("house", GEOM, "child", name="house.floor_drag", when=lambda s: s.emitter is not None and s.emitter.type == "floor")
    def house_floor_drag(sym: Symbol, ctx: Context):
        """A floor dragged up or down changes its own height; the floors above and the roof follow."""
        h, f = sym.element, sym.emitter
        lay = read_layout(h)
        top = np.r_[np.asarray(f.params["corners"]).mean(axis=0), float(f.params["z0"]) + float(f.params["height"])]
        dz = float(sym.deformation(top[None])[0, 2] - top[2])
        return [_terminal(ctx, h, _change_floor(h, lay, lay.floor_ids.index(f.id), dz), sym.deformation)]

    @g.rule("wall", GEOM, "none", name="wall.up")
    def wall_up(sym: Symbol, ctx: Context):
        """A wall drag goes to its floor (``D_up``)."""
        return ctx.up(sym)

    @g.rule("floor", GEOM, "child", name="floor.wall_drag")
    def floor_wall_drag(sym: Symbol, ctx: Context):
        """A wall translation is a horizontal extrusion of that side: ``(house, extrude(k, s), floor)``."""
        f, w = sym.element, sym.emitter
        k = int(w.id.rsplit(".w", 1)[-1]) if ".w" in w.id else [c for c in f.children if c.type == "wall"].index(w)
        a, b = np.asarray(w.params["start"], dtype=np.float64), np.asarray(w.params["end"], dtype=np.float64)
        mid = 0.5 * (a + b) + np.array([0, 0, 0.5 * float(w.params["height"])])
        e = b - a
        n = np.array([e[1], -e[0], 0.0]) / max(float(np.hypot(e[0], e[1])), 1e-12)  # outward for a ccw footprint
        s = float((sym.deformation(mid[None])[0] - mid) @ n)
        return [Symbol((f.parent,), Extrude(k, s), (f,), Relation.CHILD)] if f.parent is not None else []

    @g.rule("house", "extrude", "child", name="house.extrude")
    def house_extrude(sym: Symbol, ctx: Context):
        """Wall ``j`` of the footprint moves out (clamped); the extrusion goes down to every floor and to the roof."""
        h = sym.element
        d = sym.deformation
        lay = read_layout(h)
        F0 = lay.local_footprint()
        j = int(d.side) % len(F0)  # type: ignore[attr-defined]
        F, amount = move_wall(F0, j, float(d.amount))  # type: ignore[attr-defined]
        new = _recentred(lay, F)
        C = lay.corners()
        e = C[(j + 1) % len(C)] - C[j]
        n = np.array([e[1], -e[0], 0.0]) / max(float(np.hypot(e[0], e[1])), 1e-12)
        dd = Extrude(j, amount)
        params = {"origin": new.origin, "width": new.width, "depth": new.depth, "footprint": new.local_footprint().copy()}

        def apply(elements, _d):
            elements[0].params.update({k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in params.items()})

        out: list = [ctx.terminal((h,), dd, apply)]
        floors = tuple(c for c in h.children if c.type == "floor")
        if floors:
            sf = Symbol(floors, dd, (h,) * len(floors), Relation.PARENT)
            sf.data = {"normal": n}
            out.append(sf)
        roofs = tuple(c for c in h.children if c.type == "roof")
        if roofs:
            sr = Symbol(roofs, dd, (h,) * len(roofs), Relation.PARENT)
            sr.data = {"roof": _roof_for(new)}  # "a re-generation of the roof": on the new footprint
            out.append(sr)
        return out

    @g.rule("floor", "extrude", "parent", name="floor.extrude")
    def floor_extrude(sym: Symbol, ctx: Context):
        """Corners ``j`` and ``j + 1`` of the floor move with the wall; walls ``j - 1``, ``j``, ``j + 1`` get the extrusion."""
        d = sym.deformation
        j, amount = int(d.side), float(d.amount)  # type: ignore[attr-defined]
        n = np.asarray(sym.data["normal"], dtype=np.float64)
        out: list = []
        for f in sym.elements:
            C = np.asarray(f.params["corners"], dtype=np.float64)
            k = len(C)
            C2 = C.copy()
            C2[j % k] += amount * n[:2]
            C2[(j + 1) % k] += amount * n[:2]

            def apply(elements, _d, C2=C2):
                elements[0].params["corners"] = C2.copy()

            out.append(ctx.terminal((f,), d, apply))
            walls = [c for c in f.children if c.type == "wall"]
            touched = tuple(walls[i % k] for i in sorted({(j - 1) % k, j % k, (j + 1) % k}) if i % k < len(walls))
            if touched:
                sw = Symbol(touched, d, (f,) * len(touched), Relation.PARENT)
                sw.data = {"normal": n, "corners": C2, "z0": float(f.params["z0"]), "height": float(f.params["height"])}
                out.append(sw)
        return out

    @g.rule("wall", "extrude", "parent", name="wall.extrude")
    def wall_extrude(sym: Symbol, ctx: Context):
        """The dragged wall translates and its windows follow; its two neighbours lengthen or shorten, their windows stay put."""
        d = sym.deformation
        j, amount = int(d.side), float(d.amount)  # type: ignore[attr-defined]
        C2, z0, hgt, n = sym.data["corners"], sym.data["z0"], sym.data["height"], np.asarray(sym.data["normal"], dtype=np.float64)
        k = len(C2)
        out: list = []
        for w in sym.elements:
            i = int(w.id.rsplit(".w", 1)[-1]) if ".w" in w.id else [c for c in w.parent.children if c.type == "wall"].index(w)
            params = _wall_params(C2, i, z0, hgt)

            def apply(elements, _d, params=params):
                elements[0].params.update({kk: (v.copy() if isinstance(v, np.ndarray) else v) for kk, v in params.items()})

            out.append(ctx.terminal((w,), d, apply))
            wins = tuple(c for c in w.children if c.type == "window")
            if not wins:
                continue
            if i == j % k:  # the wall moved as a whole: its openings move with it
                out.append(Symbol(wins, Translate(amount * n), (w,) * len(wins), Relation.PARENT))
            else:
                sv = Symbol(wins, d, (w,) * len(wins), Relation.PARENT)
                sv.data = {"corners": C2, "z0": z0, "height": hgt}
                out.append(sv)
        return out

    @g.rule("window", GEOM, "parent", name="window.follow")
    def window_follow(sym: Symbol, ctx: Context):
        """A window follows its wall's motion (its place along the wall unchanged)."""
        out: list = []
        for win in sym.elements:
            c = np.asarray(win.params["center"], dtype=np.float64)
            q = sym.deformation(c[None])[0]

            def apply(elements, _d, q=q):
                elements[0].params["center"] = q.copy()

            out.append(ctx.terminal((win,), sym.deformation, apply))
        return out

    @g.rule("window", "extrude", "parent", name="window.refit")
    def window_refit(sym: Symbol, ctx: Context):
        """Its wall changed length: the window keeps its place along it, pushed back inside if the wall got too short."""
        C2, z0, hgt = sym.data["corners"], sym.data["z0"], sym.data["height"]
        k = len(C2)
        out: list = []
        for win in sym.elements:
            i = int(win.params["wall"]) % k
            a, b = C2[i], C2[(i + 1) % k]
            c = np.asarray(win.params["center"], dtype=np.float64)
            t = float((c[:2] - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-12))
            params = _window_params(C2, z0, hgt, i, t, float(win.params["width"]))

            def apply(elements, _d, params=params):
                elements[0].params.update(params)

            out.append(ctx.terminal((win,), sym.deformation, apply))
        return out

    @g.rule("roof", "extrude", "parent", name="roof.refit")
    def roof_refit(sym: Symbol, ctx: Context):
        """The roof is re-generated on the extruded footprint (bilateral rules, 3.4.4.3)."""
        params = sym.data["roof"]

        def apply(elements, _d):
            elements[0].params.clear()
            elements[0].params.update({kk: (v.copy() if isinstance(v, np.ndarray) else v) for kk, v in params.items()})

        return [ctx.terminal(sym.elements, sym.deformation, apply)]

    @g.rule("window", GEOM, "none", name="window.slide")
    def window_slide(sym: Symbol, ctx: Context):
        """A window slides along its wall and stays inside it (its floor and wall are unchanged)."""
        out: list = []
        for win in sym.elements:
            f = _floor_of(win)
            corners = np.asarray(f.params["corners"], dtype=np.float64)
            k = int(win.params["wall"])
            a, b = corners[k], corners[(k + 1) % len(corners)]
            c = np.asarray(win.params["center"], dtype=np.float64)
            q = sym.deformation(c[None])[0]
            t = float((q[:2] - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-12))
            params = _window_params(corners, float(f.params["z0"]), float(f.params["height"]), k, t, float(win.params["width"]))

            def apply(elements, _d, params=params):
                elements[0].params.update(params)

            out.append(ctx.terminal((win,), sym.deformation, apply))
        return out

    install_colour_rules(g, ignore=("house", "floor", "wall", "window", "roof"))

    @g.naive("floor")
    def naive_floor(elements: list[Element], d: Deformation) -> None:
        if not d.geometric:
            return
        for f in elements:
            C0 = np.asarray(f.params["corners"])
            C = np.column_stack([C0, np.full(len(C0), float(f.params["z0"]))])
            q = d(C)
            f.params["corners"] = q[:, :2]
            f.params["z0"] = float(q[:, 2].mean())

    return g


def house_grammar() -> Grammar:
    """The house grammar of thesis 3.4.4.3 (see the module docstring)."""
    g = Grammar(
        "house",
        doc="Houses of floors, walls, windows and a gable roof: walls orthogonal and closing each floor, floors stacked with "
        "bounded heights (too high splits, too low merges), the roof on the last floor, windows inside their walls.",
    )
    return install_house_rules(g)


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


def _floor_of(win: Element) -> Element | None:
    """The floor of a window (its wall's parent; older files hold windows directly under floors)."""
    p = win.parent
    if p is not None and p.type == "wall":
        p = p.parent
    return p if p is not None and p.type == "floor" else None


@HOUSE_CHECKS.internal("window", name="window.on_wall", tolerance=1e-9, unit="m")
def window_on_wall(win: Element) -> float:
    """Distance from the window's centre to its place on its wall, plus how far it overflows the wall."""
    f = _floor_of(win)
    if f is None:
        return float("inf")
    C = np.asarray(f.params["corners"], dtype=np.float64)
    k = int(win.params["wall"])
    if not 0 <= k < len(C) or (win.parent.type == "wall" and not win.parent.id.endswith(f".w{k}")):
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
