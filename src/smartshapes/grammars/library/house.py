"""The house grammar: a man-made object whose walls stay orthogonal and floors bounded (thesis 3.4.4.3, Fig. 3.36).

The house itself (hierarchy, :class:`~smartshapes.objects.house.HouseLayout`, builder and
coherency checks :data:`~smartshapes.objects.house.HOUSE_CHECKS`: "Adjacent walls must be
orthogonal, the maximum height of each floor is bounded, and the roof is positioned at the top of
the last floor") is the object :mod:`smartshapes.objects.house`; this module is its grammar, and
re-exports the object's names for its callers.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from smartshapes.core.element import Element, Relation
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Deformation, Scale, Translate, register_deformation
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import PHASE_TOPOLOGY, Symbol
from smartshapes.objects.house import (
    FOOTPRINTS,
    HOUSE_CHECKS,
    MIN_SIDE,
    MIN_WALL,
    HouseLayout,
    apply_layout,
    build_house,
    floor_area,
    floor_of,
    footprint_polygon,
    house_corners,
    house_rectangle,
    move_wall,
    normalise_heights,
    read_layout,
    recentred,
    roof_for,
    roof_wings,
    wall_params,
    window_params,
)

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
    return recentred(lay, F)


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
    lay = recentred(lay, F)
    dz = float((q[2, 2] - q[0, 2]) - lay.total_height())
    if abs(dz) > 1e-12:
        lay = _change_floor(house, lay, len(lay.heights) - 1, dz)
    return lay


# --- rules ------------------------------------------------------------------------------------------
# --- rules ------------------------------------------------------------------------------------
def _when_house_persistent(s: Symbol) -> bool:
    return any(e.persistent for e in s.elements)


def house_persistent(sym: Symbol, ctx: Context) -> list:
    """A persistent house reached from above keeps its shape and follows its ground centre rigidly."""
    out: list = []
    for i, h in enumerate(sym.elements):
        d = sym.deformation.row(i)
        o = np.asarray(h.params["origin"], dtype=np.float64)
        t = (d(o[None])[0] - o) * np.array([1.0, 1.0, 0.0])
        lay = read_layout(h)
        out.append(_terminal(ctx, h, replace(lay, origin=o + t), Translate(t)))
    return out


def house_reshape(sym: Symbol, ctx: Context) -> list:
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


def roof_up(sym: Symbol, ctx: Context) -> list:
    """A roof drag goes to the house (``D_up``)."""
    return ctx.up(sym)


def _when_house_roof_drag(s: Symbol) -> bool:
    return s.emitter is not None and s.emitter.type == "roof"


def house_roof_drag(sym: Symbol, ctx: Context) -> list:
    """A vertical roof drag becomes a vertical house scale about the ground (3.4.4.3)."""
    h = sym.element
    lay = read_layout(h)
    ridge = np.asarray(sym.emitter.params["ridge"], dtype=np.float64).mean(axis=0)
    dz = float(sym.deformation(ridge[None])[0, 2] - ridge[2])
    H = lay.total_height()
    s = max((H + dz) / H, 1e-6)
    return [Symbol((h,), Scale([1.0, 1.0, s], lay.origin), (h,), Relation.SELF)]


def house_scale_last_floor(sym: Symbol, ctx: Context) -> list:
    """A house scaling is interpreted as a scaling of the last floor, which may split or merge (3.4.4.3)."""
    h = sym.element
    lay = read_layout(h)
    dz = (float(sym.deformation.factors[2]) - 1.0) * lay.total_height()  # type: ignore[attr-defined]
    return [_terminal(ctx, h, _change_floor(h, lay, len(lay.heights) - 1, dz), sym.deformation)]


def floor_up(sym: Symbol, ctx: Context) -> list:
    """A floor drag goes to the house (``D_up``)."""
    return ctx.up(sym)


def _when_house_floor_drag(s: Symbol) -> bool:
    return s.emitter is not None and s.emitter.type == "floor"


def house_floor_drag(sym: Symbol, ctx: Context) -> list:
    """A floor dragged up or down changes its own height; the floors above and the roof follow."""
    h, f = sym.element, sym.emitter
    lay = read_layout(h)
    top = np.r_[np.asarray(f.params["corners"]).mean(axis=0), float(f.params["z0"]) + float(f.params["height"])]
    dz = float(sym.deformation(top[None])[0, 2] - top[2])
    return [_terminal(ctx, h, _change_floor(h, lay, lay.floor_ids.index(f.id), dz), sym.deformation)]


def wall_up(sym: Symbol, ctx: Context) -> list:
    """A wall drag goes to its floor (``D_up``)."""
    return ctx.up(sym)


def floor_wall_drag(sym: Symbol, ctx: Context) -> list:
    """A wall translation is a horizontal extrusion of that side: ``(house, extrude(k, s), floor)``."""
    f, w = sym.element, sym.emitter
    k = int(w.id.rsplit(".w", 1)[-1]) if ".w" in w.id else [c for c in f.children if c.type == "wall"].index(w)
    a, b = np.asarray(w.params["start"], dtype=np.float64), np.asarray(w.params["end"], dtype=np.float64)
    mid = 0.5 * (a + b) + np.array([0, 0, 0.5 * float(w.params["height"])])
    e = b - a
    n = np.array([e[1], -e[0], 0.0]) / max(float(np.hypot(e[0], e[1])), 1e-12)  # outward for a ccw footprint
    s = float((sym.deformation(mid[None])[0] - mid) @ n)
    return [Symbol((f.parent,), Extrude(k, s), (f,), Relation.CHILD)] if f.parent is not None else []


def house_extrude(sym: Symbol, ctx: Context) -> list:
    """Wall ``j`` of the footprint moves out (clamped); the extrusion goes down to every floor and to the roof."""
    h = sym.element
    d = sym.deformation
    lay = read_layout(h)
    F0 = lay.local_footprint()
    j = int(d.side) % len(F0)  # type: ignore[attr-defined]
    F, amount = move_wall(F0, j, float(d.amount))  # type: ignore[attr-defined]
    new = recentred(lay, F)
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
        sr.data = {"roof": roof_for(new)}  # "a re-generation of the roof": on the new footprint
        out.append(sr)
    return out


def floor_extrude(sym: Symbol, ctx: Context) -> list:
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


def wall_extrude(sym: Symbol, ctx: Context) -> list:
    """The dragged wall translates and its windows follow; its two neighbours lengthen or shorten, their windows stay put."""
    d = sym.deformation
    j, amount = int(d.side), float(d.amount)  # type: ignore[attr-defined]
    C2, z0, hgt, n = sym.data["corners"], sym.data["z0"], sym.data["height"], np.asarray(sym.data["normal"], dtype=np.float64)
    k = len(C2)
    out: list = []
    for w in sym.elements:
        i = int(w.id.rsplit(".w", 1)[-1]) if ".w" in w.id else [c for c in w.parent.children if c.type == "wall"].index(w)
        params = wall_params(C2, i, z0, hgt)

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


def window_follow(sym: Symbol, ctx: Context) -> list:
    """A window follows its wall's motion (its place along the wall unchanged)."""
    out: list = []
    for win in sym.elements:
        c = np.asarray(win.params["center"], dtype=np.float64)
        q = sym.deformation(c[None])[0]

        def apply(elements, _d, q=q):
            elements[0].params["center"] = q.copy()

        out.append(ctx.terminal((win,), sym.deformation, apply))
    return out


def window_refit(sym: Symbol, ctx: Context) -> list:
    """Its wall changed length: the window keeps its place along it, pushed back inside if the wall got too short."""
    C2, z0, hgt = sym.data["corners"], sym.data["z0"], sym.data["height"]
    k = len(C2)
    out: list = []
    for win in sym.elements:
        i = int(win.params["wall"]) % k
        a, b = C2[i], C2[(i + 1) % k]
        c = np.asarray(win.params["center"], dtype=np.float64)
        t = float((c[:2] - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-12))
        params = window_params(C2, z0, hgt, i, t, float(win.params["width"]))

        def apply(elements, _d, params=params):
            elements[0].params.update(params)

        out.append(ctx.terminal((win,), sym.deformation, apply))
    return out


def roof_refit(sym: Symbol, ctx: Context) -> list:
    """The roof is re-generated on the extruded footprint (bilateral rules, 3.4.4.3)."""
    params = sym.data["roof"]

    def apply(elements, _d):
        elements[0].params.clear()
        elements[0].params.update({kk: (v.copy() if isinstance(v, np.ndarray) else v) for kk, v in params.items()})

    return [ctx.terminal(sym.elements, sym.deformation, apply)]


def window_slide(sym: Symbol, ctx: Context) -> list:
    """A window slides along its wall and stays inside it (its floor and wall are unchanged)."""
    out: list = []
    for win in sym.elements:
        f = floor_of(win)
        corners = np.asarray(f.params["corners"], dtype=np.float64)
        k = int(win.params["wall"])
        a, b = corners[k], corners[(k + 1) % len(corners)]
        c = np.asarray(win.params["center"], dtype=np.float64)
        q = sym.deformation(c[None])[0]
        t = float((q[:2] - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-12))
        params = window_params(corners, float(f.params["z0"]), float(f.params["height"]), k, t, float(win.params["width"]))

        def apply(elements, _d, params=params):
            elements[0].params.update(params)

        out.append(ctx.terminal((win,), sym.deformation, apply))
    return out


#: rules registered by :func:`install_house_rules` (in this order)
HOUSE_RULES = (
    RuleSpec("house.persistent", "house", GEOM, "parent", house_persistent, priority=2, when=_when_house_persistent),
    RuleSpec("house.reshape", "house", GEOM, ("none", "parent"), house_reshape),
    RuleSpec("roof.up", "roof", GEOM, "none", roof_up),
    RuleSpec("house.roof_drag", "house", GEOM, "child", house_roof_drag, when=_when_house_roof_drag),
    RuleSpec("house.scale_last_floor", "house", "scale", "self", house_scale_last_floor),
    RuleSpec("floor.up", "floor", GEOM, "none", floor_up),
    RuleSpec("house.floor_drag", "house", GEOM, "child", house_floor_drag, when=_when_house_floor_drag),
    RuleSpec("wall.up", "wall", GEOM, "none", wall_up),
    RuleSpec("floor.wall_drag", "floor", GEOM, "child", floor_wall_drag),
    RuleSpec("house.extrude", "house", "extrude", "child", house_extrude),
    RuleSpec("floor.extrude", "floor", "extrude", "parent", floor_extrude),
    RuleSpec("wall.extrude", "wall", "extrude", "parent", wall_extrude),
    RuleSpec("window.follow", "window", GEOM, "parent", window_follow),
    RuleSpec("window.refit", "window", "extrude", "parent", window_refit),
    RuleSpec("roof.refit", "roof", "extrude", "parent", roof_refit),
    RuleSpec("window.slide", "window", GEOM, "none", window_slide),
)


def naive_floor(elements: list[Element], d: Deformation) -> None:
    """The naive deformation of a storey: its footprint corners (m) follow d, its z0 the mean of theirs."""
    if not d.geometric:
        return
    for f in elements:
        C0 = np.asarray(f.params["corners"])
        C = np.column_stack([C0, np.full(len(C0), float(f.params["z0"]))])
        q = d(C)
        f.params["corners"] = q[:, :2]
        f.params["z0"] = float(q[:, 2].mean())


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

    g.add_rules(HOUSE_RULES)

    install_colour_rules(g, ignore=("house", "floor", "wall", "window", "roof"))

    g.naive("floor")(naive_floor)
    return g


def house_grammar() -> Grammar:
    """The house grammar of thesis 3.4.4.3 (see the module docstring)."""
    g = Grammar(
        "house",
        doc="Houses of floors, walls, windows and a gable roof: walls orthogonal and closing each floor, floors stacked with "
        "bounded heights (too high splits, too low merges), the roof on the last floor, windows inside their walls.",
    )
    return install_house_rules(g)
