"""The house grammar: a man-made object whose walls stay orthogonal and floors bounded (thesis 3.4.4.3, Fig. 3.36).

Hierarchy: ``house`` (params ``origin`` (3,) ground centre, ``yaw`` (rad), ``width`` and ``depth``
(m, along the house's axes), ``h_min`` / ``h_max`` (floor height bounds, m), ``roof_height`` (m))
-> ``floor`` elements bottom to top (``z0``, ``height``, ``corners`` (4, 2) footprint,
counter-clockwise) and one ``roof`` (``corners`` (4, 3) eaves, ``ridge`` (2, 3), ``height``).
A floor holds four ``wall`` elements (``start`` / ``end`` (3,) bottom edge, ``height``; wall ``k``
runs from corner ``k`` to corner ``k + 1``) and ``window`` elements (``wall`` index, ``t`` position
along it in (0, 1), ``width``, and the derived ``center`` (3,), ``height``, ``sill``).

Coherency (:data:`HOUSE_CHECKS`): "Adjacent walls must be orthogonal, the maximum height of each
floor is bounded, and the roof is positioned at the top of the last floor" -- and floors are
stacked from the ground with the house's rectangular footprint, walls close each floor, windows
sit inside their wall.

Rules ("element specific deformation interpretation"):

* ``house.reshape`` (house, d, none/parent): the closest coherent change to d: the footprint
  slides with d at its centre (on the ground), turns with d about the vertical, each side moves
  out or in by d at its middle; the height change at the top scales the last floor.
* ``house.persistent`` (house, d, parent): a persistent house follows rigidly.
* ``roof.up`` (roof, d, none) -> ``(house, d, roof)``; ``house.roof_drag`` (house, d, child from
  the roof): "a vertical translation of the roof is propagated to the house object and
  interpreted as a global vertical scaling" -> ``(house, scale_z, house)``;
  ``house.scale_last_floor`` (house, scale, self): "a house scaling is interpreted as a scaling of
  the last floor".
* ``floor.up`` / ``house.floor_drag``: a floor dragged up or down changes its own height.
* ``wall.up`` (wall, d, none) -> ``(floor, d, wall)``; ``floor.wall_drag`` (floor, d, child):
  "a translation of a wall piece is interpreted a horizontal wall extrusion" ->
  ``(house, extrude(side, s), floor)``; ``house.extrude`` (house, extrude, child): that side of
  every floor moves by ``s`` "which also results in a re-generation of the roof".
* ``window.slide`` (window, d, none): a window slides along its wall, kept inside it.
* floors: "A floor higher than a given threshold splits into two floors on top of each other, an
  in return a floor too low is merged with the underlying one" (:func:`normalise_heights`).

Every house-level rule computes a new :class:`HouseLayout` and emits one topological terminal
that rebuilds the floors, walls, windows and roof from it (keeping element ids).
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
#: smallest footprint side (m)
MIN_SIDE = 3.0
#: window sill and height as fractions of the floor height; margin (m) kept at wall ends
SILL, WIN_H, WIN_MARGIN = 0.3, 0.45, 0.3


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Extrude(Deformation):
    """A horizontal wall extrusion: side ``side`` (0-3) of a house moves out by ``amount`` m (in if < 0).

    A deformation type of the house grammar's own (thesis 3.4.4.3), registered like any user type.
    """

    kind: ClassVar[str] = "extrude"
    side: int = 0
    amount: float = 0.0

    def __post_init__(self) -> None:
        if int(self.side) not in (0, 1, 2, 3):
            raise BadInput(f"a house has sides 0 to 3, got {self.side!r}")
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

    def total_height(self) -> float:
        return float(sum(self.heights))


def house_rectangle(origin: np.ndarray, yaw: float, width: float, depth: float) -> np.ndarray:
    """(4, 2) counter-clockwise footprint corners of a house."""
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
    """The layout of an existing house element."""
    p = house.params
    floors = [c for c in house.children if c.type == "floor"]
    roof = next((c for c in house.children if c.type == "roof"), None)
    windows = []
    for f in floors:
        windows.append([(w.id, int(w.params["wall"]), float(w.params["t"]), float(w.params["width"])) for w in f.children if w.type == "window"])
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
    )


def _window_params(corners: np.ndarray, z0: float, h: float, wall: int, t: float, width: float) -> dict[str, Any]:
    a, b = corners[wall], corners[(wall + 1) % 4]
    L = float(np.linalg.norm(b - a))
    width = min(width, max(0.2, L - 2 * WIN_MARGIN))
    lo = (WIN_MARGIN + width / 2) / L
    t = float(np.clip(t, lo, 1.0 - lo)) if lo < 0.5 else 0.5
    xy = a + t * (b - a)
    sill, wh = SILL * h, WIN_H * h
    return {"wall": int(wall), "t": t, "width": float(width), "height": wh, "sill": sill, "center": np.array([xy[0], xy[1], z0 + sill + wh / 2])}


def _floor_children(fid: str, corners: np.ndarray, z0: float, h: float, windows: list[tuple[str, int, float, float]]) -> list[tuple[str, str, dict]]:
    out = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        out.append((f"{fid}.w{k}", "wall", {"start": np.array([a[0], a[1], z0]), "end": np.array([b[0], b[1], z0]), "height": float(h)}))
    for wid, wall, t, width in windows:
        out.append((wid, "window", _window_params(corners, z0, h, wall, t, width)))
    return out


def _roof_params(corners: np.ndarray, z: float, height: float, width: float, depth: float) -> dict[str, Any]:
    C = np.column_stack([corners, np.full(4, z)])
    if width >= depth:  # ridge along the long axis, between the middles of the short sides
        r0, r1 = 0.5 * (C[0] + C[3]), 0.5 * (C[1] + C[2])
    else:
        r0, r1 = 0.5 * (C[0] + C[1]), 0.5 * (C[2] + C[3])
    r0[2] = r1[2] = z + height
    return {"corners": C, "ridge": np.stack([r0, r1]), "height": float(height)}


def apply_layout(house: Element, lay: HouseLayout) -> None:
    """Rebuild the floors, walls, windows and roof of ``house`` from ``lay``, keeping ids where they exist."""
    p = house.params
    p.update(origin=np.asarray(lay.origin, dtype=np.float64).copy(), yaw=float(lay.yaw), width=float(lay.width), depth=float(lay.depth), roof_height=float(lay.roof_height))
    if lay.next_floor is not None:
        p["next_floor"] = int(lay.next_floor)
    corners = house_rectangle(lay.origin, lay.yaw, lay.width, lay.depth)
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
            c.detach()
        for cid, ctype, params in _floor_children(fid, corners, z, h, lay.windows[i] if i < len(lay.windows) else []):
            e = kids.get(cid)
            if e is None or e.type != ctype:
                e = Element(ctype, id=cid)
            e.params.clear()
            e.params.update(params)
            f.add_child(e)
        house.add_child(f)
        z += float(h)
    if roof is None:
        roof = Element("roof", id=f"{house.id}.roof")
    roof.params.clear()
    roof.params.update(_roof_params(corners, z, lay.roof_height, lay.width, lay.depth))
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
    id: str = "house",
) -> Element:
    """A coherent house element (see the module docstring); ``windows_per_wall`` evenly spaced windows."""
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
    house = Element("house", {"origin": o, "yaw": float(yaw), "width": float(width), "depth": float(depth), "h_min": float(h_min), "h_max": float(h_max), "roof_height": float(roof_height), "next_floor": int(floors)}, id=id)
    fids = [f"{id}.f{i}" for i in range(floors)]
    wins = []
    for fid in fids:
        row = []
        for k in range(4):
            for j in range(windows_per_wall):
                row.append((f"{fid}.n{k}{j}", k, (j + 1) / (windows_per_wall + 1), 1.1))
        wins.append(row)
    apply_layout(house, HouseLayout(o, float(yaw), float(width), float(depth), [float(floor_height)] * floors, float(roof_height), float(h_min), float(h_max), fids, wins))
    return house


def floor_area(house: Element) -> float:
    """Total floor area (m^2): footprint area times number of floors."""
    n = sum(1 for c in house.children if c.type == "floor")
    return float(house.params["width"]) * float(house.params["depth"]) * n


# --- layout changes ------------------------------------------------------------------------------
def _fresh_floor_ids(house: Element, lay: HouseLayout, heights: list[float], index: int, ops: list[tuple[str, int]]) -> tuple[list[str], list[list], int]:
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
    """Side ``side`` moves out by ``amount`` (clamped so the footprint keeps MIN_SIDE)."""
    c, s = math.cos(lay.yaw), math.sin(lay.yaw)
    u, v = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    # outward normals: side 0 -v, side 1 +u, side 2 +v, side 3 -u
    normal = [-v, u, v, -u][side]
    along_width = side in (1, 3)
    cur = lay.width if along_width else lay.depth
    amount = max(float(amount), MIN_SIDE - cur)
    o = lay.origin + 0.5 * amount * normal
    if along_width:
        return replace(lay, origin=o, width=cur + amount)
    return replace(lay, origin=o, depth=cur + amount)


def _slide(house: Element, t: np.ndarray) -> None:
    """Translate a whole house horizontally by ``t`` (3,) (every point parameter of its subtree)."""
    t2 = t[:2]
    for e in house.preorder():
        p = e.params
        for k in ("origin", "start", "end", "center", "corners", "ridge"):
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
    """The closest coherent layout to ``d`` applied to ``house`` (slide, turn, side extrusions, last-floor scale)."""
    lay = read_layout(house)
    o = lay.origin
    corners = house_rectangle(o, lay.yaw, lay.width, lay.depth)
    top = o + np.array([0.0, 0.0, lay.total_height()])
    mids = 0.5 * (corners + np.roll(corners, -1, axis=0))
    pts = np.vstack([o, o + np.array([math.cos(lay.yaw), math.sin(lay.yaw), 0.0]), top, np.column_stack([mids, np.full(4, o[2])])])
    q = d(pts)
    new_o = np.array([q[0, 0], q[0, 1], o[2]])
    axis = q[1, :2] - q[0, :2]
    yaw = math.atan2(axis[1], axis[0]) if np.linalg.norm(axis) > 1e-12 else lay.yaw
    lay = replace(lay, origin=new_o, yaw=yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = np.array([c, s]), np.array([-s, c])
    normals = [-v, u, v, -u]
    half = [lay.depth / 2, lay.width / 2, lay.depth / 2, lay.width / 2]
    for side in range(4):
        # how far the middle of this side moved away from the (moved) centre, along its normal
        out = float((q[3 + side, :2] - new_o[:2]) @ normals[side]) - half[side]
        if abs(out) > 1e-12:
            lay = _extrude(lay, side, out)
            half = [lay.depth / 2, lay.width / 2, lay.depth / 2, lay.width / 2]
            new_o = lay.origin
    dz = float((q[2, 2] - q[0, 2]) - lay.total_height())
    if abs(dz) > 1e-12:
        lay = _change_floor(house, lay, len(lay.heights) - 1, dz)
    return lay


# --- rules ------------------------------------------------------------------------------------------
def install_house_rules(g: Grammar) -> Grammar:
    """Add the house rules, types and checks to ``g``."""
    from smartshapes.grammars.library.colour import install_colour_rules

    g.declare("house", points=("origin",), anchor=lambda e: np.asarray(e.params["origin"], dtype=np.float64) + np.array([0, 0, sum(float(f.params["height"]) for f in e.children if f.type == "floor")]), doc="a house: ground centre, yaw, footprint size, floor bounds")
    g.declare("floor", anchor=lambda e: np.r_[np.asarray(e.params["corners"]).mean(axis=0), float(e.params["z0"]) + float(e.params["height"])], doc="a storey: z0, height, footprint corners")
    g.declare("wall", points=("start", "end"), anchor=lambda e: 0.5 * (np.asarray(e.params["start"]) + np.asarray(e.params["end"])) + np.array([0, 0, 0.5 * float(e.params["height"])]), doc="a wall: bottom edge start-end, height")
    g.declare("window", points=("center",), doc="a window on a wall: position t, width; derived centre")
    g.declare("roof", points=("corners", "ridge"), anchor=lambda e: np.asarray(e.params["ridge"]).mean(axis=0), doc="a gable roof: eave corners and ridge")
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
        """That side moves out on every floor; walls lengthen, windows keep their place, the roof is rebuilt."""
        h = sym.element
        d = sym.deformation
        return [_terminal(ctx, h, _extrude(read_layout(h), d.side, d.amount), d)]  # type: ignore[attr-defined]

    @g.rule("window", GEOM, "none", name="window.slide")
    def window_slide(sym: Symbol, ctx: Context):
        """A window slides along its wall and stays inside it (its floor and wall are unchanged)."""
        out: list = []
        for win in sym.elements:
            f = win.parent
            corners = np.asarray(f.params["corners"], dtype=np.float64)
            k = int(win.params["wall"])
            a, b = corners[k], corners[(k + 1) % 4]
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
            C = np.column_stack([np.asarray(f.params["corners"]), np.full(4, float(f.params["z0"]))])
            q = d(C)
            f.params["corners"] = q[:, :2]
            f.params["z0"] = float(q[:, 2].mean())

    return g


def house_grammar() -> Grammar:
    """The house grammar of thesis 3.4.4.3 (see the module docstring)."""
    g = Grammar("house", doc="Houses of floors, walls, windows and a gable roof: walls orthogonal and closing each floor, floors stacked with "
                "bounded heights (too high splits, too low merges), the roof on the last floor, windows inside their walls.")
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
    """Each floor's corners are the house's rectangle (so floors are aligned and corners right-angled)."""
    R = house_rectangle(h.params["origin"], float(h.params["yaw"]), float(h.params["width"]), float(h.params["depth"]))
    return [(f"floor {f.id}", float(np.abs(np.asarray(f.params["corners"], dtype=np.float64) - R).max())) for f in _floors(h)]


@HOUSE_CHECKS.hierarchical("house", name="house.roof_on_top", tolerance=1e-9, unit="m")
def roof_on_top(h: Element) -> list[tuple[str, float]]:
    """The roof's eaves are the last floor's top, and there is exactly one roof."""
    roofs = [c for c in h.children if c.type == "roof"]
    fl = _floors(h)
    if len(roofs) != 1 or not fl:
        return [("roof count", float("inf"))]
    top = fl[-1]
    z = float(top.params["z0"]) + float(top.params["height"])
    want = np.column_stack([np.asarray(top.params["corners"]), np.full(4, z)])
    r = roofs[0]
    dev = float(np.abs(np.asarray(r.params["corners"], dtype=np.float64) - want).max())
    ridge_z = float(np.abs(np.asarray(r.params["ridge"], dtype=np.float64)[:, 2] - (z + float(r.params["height"]))).max())
    return [(f"roof {r.id}", max(dev, ridge_z))]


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
    if len(walls) != 4:
        return [("wall count", float("inf"))]
    out = []
    for k, w in enumerate(walls):
        a = np.r_[C[k], z0]
        b = np.r_[C[(k + 1) % 4], z0]
        dev = max(float(np.abs(np.asarray(w.params["start"]) - a).max()), float(np.abs(np.asarray(w.params["end"]) - b).max()), abs(float(w.params["height"]) - h))
        out.append((f"wall {w.id}", dev))
    return out


@HOUSE_CHECKS.hierarchical("floor", name="floor.walls_orthogonal", tolerance=1e-9, unit="")
def walls_orthogonal(f: Element) -> list[tuple[str, float]]:
    """|cos| of the angle between adjacent walls (0 when orthogonal) -- and the walls are horizontal."""
    walls = [c for c in f.children if c.type == "wall"]
    if len(walls) != 4:
        return [("wall count", float("inf"))]
    D = [np.asarray(w.params["end"], dtype=np.float64) - np.asarray(w.params["start"], dtype=np.float64) for w in walls]
    out = []
    for k in range(4):
        a, b = D[k], D[(k + 1) % 4]
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na < 1e-12 or nb < 1e-12:
            out.append((f"walls {walls[k].id}", float("inf")))
            continue
        out.append((f"walls {walls[k].id} / {walls[(k + 1) % 4].id}", max(abs(float(a @ b) / (na * nb)), abs(a[2]) / na)))
    return out


@HOUSE_CHECKS.internal("wall", name="wall.min_length", tolerance=1e-9, unit="m")
def wall_min_length(w: Element) -> float:
    """How much shorter than MIN_SIDE the wall is."""
    return max(0.0, MIN_SIDE - float(np.linalg.norm(np.asarray(w.params["end"]) - np.asarray(w.params["start"]))))


@HOUSE_CHECKS.internal("window", name="window.on_wall", tolerance=1e-9, unit="m")
def window_on_wall(win: Element) -> float:
    """Distance from the window's centre to its place on its wall, plus how far it overflows the wall."""
    f = win.parent
    if f is None or f.type != "floor":
        return float("inf")
    C = np.asarray(f.params["corners"], dtype=np.float64)
    k = int(win.params["wall"])
    a, b = C[k], C[(k + 1) % 4]
    L = float(np.linalg.norm(b - a))
    t, w = float(win.params["t"]), float(win.params["width"])
    h = float(f.params["height"])
    xy = a + t * (b - a)
    want = np.array([xy[0], xy[1], float(f.params["z0"]) + float(win.params["sill"]) + float(win.params["height"]) / 2])
    dev = float(np.linalg.norm(np.asarray(win.params["center"], dtype=np.float64) - want))
    over = max(0.0, w / 2 - t * L, t * L + w / 2 - L, float(win.params["sill"]) + float(win.params["height"]) - h)
    return dev + over
