"""The village grammar: a distribution of houses that merge and split (thesis 3.4.4.4, Fig. 3.38).

Object: ``village`` (params ``boundary`` (k, 2), ``ground``, ``d_detail``, ``r_max``,
``total_floor_area`` (m^2), ``seed``, ``next_house``) whose children are ``house`` elements
(:mod:`~smartshapes.grammars.library.house`).

"Houses can split or merge based on the same rules [as the forest]. But this time, splitting a
large house results in creating several smaller ones, while merging has the opposite effect.
Such effect could be used, for instance, for compacting a village while preserving the number of
inhabitants it can house." So the invariant here is the **total floor area** (footprint area
times floors, summed over the houses), and the spacing rule is on footprints:

* **merge** (collapse): two houses whose footprints come closer than ``GAP`` merge into one at
  their area-weighted centre, with the larger house's orientation and proportions, the larger
  floor count, and the sum of their floor areas (so a squeezed village gets fewer, larger
  houses). A persistent house never merges: it pushes the other one away instead.
* **split**: an empty circle wider than ``r_max`` inside the outline (a stretched region) splits
  the largest neighbouring house into two houses of half its footprint each, one staying, one
  moving to the circle's centre -- when both halves keep ``MIN_SIDE`` sides and the new house
  overlaps nothing (otherwise the region stays open: coverage is a behaviour, not a check).

Rules: ``village.merge_split`` (village, d, none/parent), ``village.move_houses`` (fallback with
the rule above off), ``village.edited_house`` (village, d, child: a house was edited locally; its
neighbours are settled after it changed, and the edit is passed up to a scene).

Checks (:data:`VILLAGE_CHECKS`): ``village.no_overlap``, ``village.floor_area`` (relative),
``village.on_ground``, plus every house check. (The outline only bounds where a split may put a
house: a merged or pushed house may stand past it, since removing it would lose floor area.)
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.grammars.deformations import Deformation, Delete, Insert, Translate
from smartshapes.grammars.geometry import gather
from smartshapes.grammars.library.distribution import (
    GEOM,
    boundary_3d,
    inside_polygon,
    install_distribution_rules,
    interior_triangles,
    support_region,
    unique_id,
)
from smartshapes.grammars.library.forest import delete_children, insert_children
from smartshapes.objects.house import MIN_SIDE, apply_layout, build_house, house_rectangle, read_layout
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import PHASE_SETTLE, PHASE_TOPOLOGY, Symbol

__all__ = [
    "houses_grammar",
    "install_village_rules",
    "VILLAGE_CHECKS",
    "VILLAGE_RULES",
    "GAP",
    "rect_overlap",
    "village_state",
    "settle_village",
    "footprints",
    "village_edited_house",
    "house_edit_in_village",
    "house_extrude_in_village",
    "tell_village",
]
#: smallest free space (m) between two house footprints
GAP = 1.0


def rect_overlap(
    C: np.ndarray, yaw: np.ndarray, W: np.ndarray, D: np.ndarray, I: np.ndarray, J: np.ndarray, gap: float = GAP
) -> tuple[np.ndarray, np.ndarray]:
    """Penetration depth (p,) of footprint pairs ``(I, J)`` grown by ``gap`` (> 0: too close), and the separating axis (p, 2).

    Separating-axis test on the two rectangles' four axes; the depth is the smallest overlap of
    their projections, the axis the one it is measured on (pointing from I to J).
    """
    if len(I) == 0:
        return np.zeros(0), np.zeros((0, 2))
    ci, cj = C[I], C[J]
    delta = cj - ci
    axes = []
    for idx in (I, J):
        c, s = np.cos(yaw[idx]), np.sin(yaw[idx])
        axes += [np.column_stack([c, s]), np.column_stack([-s, c])]
    best = np.full(len(I), np.inf)
    best_axis = np.zeros((len(I), 2))
    ui, vi = np.column_stack([np.cos(yaw[I]), np.sin(yaw[I])]), np.column_stack([-np.sin(yaw[I]), np.cos(yaw[I])])
    uj, vj = np.column_stack([np.cos(yaw[J]), np.sin(yaw[J])]), np.column_stack([-np.sin(yaw[J]), np.cos(yaw[J])])
    for a in axes:
        ri = 0.5 * (W[I] * np.abs(np.einsum("ij,ij->i", ui, a)) + D[I] * np.abs(np.einsum("ij,ij->i", vi, a)))
        rj = 0.5 * (W[J] * np.abs(np.einsum("ij,ij->i", uj, a)) + D[J] * np.abs(np.einsum("ij,ij->i", vj, a)))
        proj = np.einsum("ij,ij->i", delta, a)
        depth = ri + rj + gap - np.abs(proj)
        better = depth < best
        best = np.where(better, depth, best)
        best_axis = np.where(better[:, None], a * np.where(proj < 0, -1.0, 1.0)[:, None], best_axis)
    return best, best_axis


def village_state(v: Element) -> tuple[list[Element], np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Houses of a village and their centres (n, 2), yaws, widths, depths, floor counts."""
    houses = [c for c in v._children if c.type == "house"]  # noqa: SLF001
    C = gather(houses, "origin")[:, :2] if houses else np.zeros((0, 2))
    yaw = np.array([float(h.params["yaw"]) for h in houses])
    W = np.array([float(h.params["width"]) for h in houses])
    D = np.array([float(h.params["depth"]) for h in houses])
    F = np.array([sum(1 for c in h._children if c.type == "floor") for h in houses], dtype=np.float64)  # noqa: SLF001
    return houses, C, yaw, W, D, F


def _pairs(C: np.ndarray, W: np.ndarray, D: np.ndarray, gap: float) -> tuple[np.ndarray, np.ndarray]:
    if len(C) < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    R = 0.5 * np.hypot(W, D)
    pr = cKDTree(C).query_pairs(2 * float(R.max()) + gap, output_type="ndarray")
    if len(pr) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    I, J = pr[:, 0], pr[:, 1]
    near = np.linalg.norm(C[I] - C[J], axis=1) < R[I] + R[J] + gap
    return I[near].astype(np.int64), J[near].astype(np.int64)


def footprints(v: Element) -> np.ndarray:
    """(n, 4, 2) footprint rectangles of a village's houses."""
    houses = [c for c in v._children if c.type == "house"]  # noqa: SLF001
    if not houses:
        return np.zeros((0, 4, 2))
    return np.stack([house_rectangle(h.params["origin"], float(h.params["yaw"]), float(h.params["width"]), float(h.params["depth"])) for h in houses])


class _Plan:
    """What happens to each house: kept as is, moved, resized, removed; and new houses."""

    def __init__(self, houses, C, yaw, W, D, F, heights):
        self.houses = houses
        self.C, self.yaw, self.W, self.D, self.F = C.copy(), yaw.copy(), W.copy(), D.copy(), F.copy()
        self.heights = [list(h) for h in heights]
        self.alive = np.ones(len(houses), dtype=bool)
        self.resized = np.zeros(len(houses), dtype=bool)
        self.new: list[tuple[np.ndarray, float, float, float, list[float], int]] = []  # centre, yaw, w, d, heights, source index


def _merge(plan: _Plan, pinned: np.ndarray, gap: float, max_rounds: int = 400) -> None:
    for _ in range(max_rounds):
        idx = np.flatnonzero(plan.alive)
        I, J = _pairs(plan.C[idx], plan.W[idx], plan.D[idx], gap)
        if len(I) == 0:
            return
        I, J = idx[I], idx[J]
        depth, axis = rect_overlap(plan.C, plan.yaw, plan.W, plan.D, I, J, gap)
        hit = depth > 0
        if not hit.any():
            return
        order = np.flatnonzero(hit)[np.argsort(-depth[hit], kind="stable")]
        done: set[int] = set()
        changed = False
        for k in order.tolist():
            i, j = int(I[k]), int(J[k])
            if i in done or j in done:
                continue
            if pinned[i] and pinned[j]:
                continue
            if pinned[i] or pinned[j]:
                mover, sign = (j, 1.0) if pinned[i] else (i, -1.0)
                plan.C[mover] += sign * axis[k] * (depth[k] + 1e-6)
                plan.resized[mover] = True
            else:
                Ai = plan.W[i] * plan.D[i] * plan.F[i]
                Aj = plan.W[j] * plan.D[j] * plan.F[j]
                s, o = (i, j) if (Ai > Aj or (Ai == Aj and i < j)) else (j, i)
                total = Ai + Aj
                f = max(plan.F[s], plan.F[o])
                hs = plan.heights[s] if plan.F[s] >= plan.F[o] else plan.heights[o]
                A = total / f
                r = plan.W[s] / plan.D[s]
                plan.C[s] = (Ai * plan.C[i] + Aj * plan.C[j]) / total
                plan.W[s], plan.D[s], plan.F[s] = math.sqrt(A * r), math.sqrt(A / r), f
                plan.heights[s] = list(hs)
                plan.alive[o] = False
                plan.resized[s] = True
            done.update((i, j))
            changed = True
        if not changed:
            return


def _split(plan: _Plan, pinned: np.ndarray, boundary: np.ndarray, r_max: float, gap: float, region, max_rounds: int = 50) -> None:
    for _ in range(max_rounds):
        idx = np.flatnonzero(plan.alive)
        allC = np.vstack([plan.C[idx]] + [n[0][None] for n in plan.new]) if plan.new else plan.C[idx]
        if len(allC) < 3:
            return
        tri, c, r = interior_triangles(allC, boundary)
        big = r > r_max
        if region is not None:
            lo, hi = region
            big &= np.all((c >= lo - r_max) & (c <= hi + r_max), axis=1)
        if not big.any():
            return
        accepted = False
        nidx = len(idx)
        for k in np.flatnonzero(big)[np.argsort(-r[big], kind="stable")].tolist():
            verts = [int(idx[v]) for v in tri[k] if v < nidx]
            cands = [
                v for v in verts if not pinned[v] and plan.alive[v] and plan.W[v] / math.sqrt(2) >= MIN_SIDE and plan.D[v] / math.sqrt(2) >= MIN_SIDE
            ]
            if not cands:
                continue
            v = max(cands, key=lambda q: (plan.W[q] * plan.D[q] * plan.F[q], -q))
            w2, d2 = plan.W[v] / math.sqrt(2), plan.D[v] / math.sqrt(2)
            # the new house must overlap nothing (the shrunk source included)
            Cn = np.vstack([plan.C[plan.alive], [n[0] for n in plan.new], c[k][None]]) if plan.new else np.vstack([plan.C[plan.alive], c[k][None]])
            yawn = np.r_[plan.yaw[plan.alive], [n[1] for n in plan.new], plan.yaw[v]]
            Wn = np.r_[np.where(np.flatnonzero(plan.alive) == v, w2, plan.W[plan.alive]), [n[2] for n in plan.new], w2]
            Dn = np.r_[np.where(np.flatnonzero(plan.alive) == v, d2, plan.D[plan.alive]), [n[3] for n in plan.new], d2]
            last = len(Cn) - 1
            J = np.arange(last)
            depth, _ = rect_overlap(Cn, yawn, Wn, Dn, np.full(last, last), J, gap)
            if np.any(depth > 0) or not inside_polygon(c[k][None], boundary)[0]:
                continue
            plan.W[v], plan.D[v] = w2, d2
            plan.resized[v] = True
            plan.new.append((c[k].copy(), float(plan.yaw[v]), w2, d2, list(plan.heights[v]), v))
            accepted = True
            break  # re-triangulate after each split (the village has few houses)
        if not accepted:
            return


def _layout_for(house: Element, centre: np.ndarray, yaw: float, w: float, d: float, heights: list[float], ground: float):
    lay = read_layout(house)
    n_old = len(lay.floor_ids)
    ids, wins = list(lay.floor_ids), [list(x) for x in lay.windows]
    counter = int(house.params.get("next_floor", n_old))
    while len(ids) < len(heights):
        fid = f"{house.id}.f{counter}"
        counter += 1
        ids.append(fid)
        wins.append([(f"{fid}.n{x[0].rsplit('.n', 1)[-1]}", x[1], x[2], x[3]) for x in (wins[-1] if wins else [])])
    ids, wins = ids[: len(heights)], wins[: len(heights)]
    return replace(
        lay,
        origin=np.array([centre[0], centre[1], ground]),
        yaw=float(yaw),
        width=float(w),
        depth=float(d),
        heights=[float(h) for h in heights],
        floor_ids=ids,
        windows=[[x for x in row if x[1] < 4] for row in wins],
        next_floor=counter,
        footprint=None,
    )  # a village house is a rectangle


def _plan_terminals(ctx: Context, v: Element, plan: _Plan, d: Deformation, moved_only: np.ndarray, P0: np.ndarray) -> list:
    """Turn a plan into D': translations for moved houses, rebuilt layouts, deletions, new houses."""
    ground = float(v.params.get("ground", 0.0))
    out: list = []
    mv = np.flatnonzero(plan.alive & ~plan.resized & moved_only)
    if mv.size:
        els = tuple(plan.houses[i] for i in mv)
        V = np.column_stack([plan.C[mv] - P0[mv], np.zeros(len(mv))])
        out.append(Symbol(els, Translate(V), (v,) * len(els), Relation.PARENT))
    for i in np.flatnonzero(plan.alive & plan.resized).tolist():
        h = plan.houses[i]
        lay = _layout_for(h, plan.C[i], plan.yaw[i], plan.W[i], plan.D[i], plan.heights[i], ground)
        out.append(ctx.terminal((h,), d, lambda els, _d, lay=lay: apply_layout(els[0], lay), phase=PHASE_TOPOLOGY))
    dead = [plan.houses[i] for i in np.flatnonzero(~plan.alive)]
    if dead:
        out.append(ctx.terminal(dead, Delete({"merged": True}), delete_children, phase=PHASE_TOPOLOGY))
    params = {}
    if plan.new:
        k0 = int(v.params.get("next_house", len(plan.houses)))
        born = []
        taken = {h.id for h in plan.houses}
        for j, (c, yaw, w, dd, hs, src) in enumerate(plan.new):
            hid = unique_id(f"{v.id}.h{k0 + j}", taken)
            nh = build_house(
                origin=(float(c[0]), float(c[1]), ground),
                yaw=yaw,
                width=max(w, MIN_SIDE),
                depth=max(dd, MIN_SIDE),
                floors=len(hs),
                floor_height=float(np.clip(hs[0], 2.0, 4.2)),
                roof_height=float(plan.houses[src].params.get("roof_height", 2.5)),
                windows_per_wall=1,
                id=hid,
            )
            apply_layout(nh, _layout_for(nh, c, yaw, w, dd, hs, ground))
            born.append(nh)
        out.append(ctx.terminal((v,), Insert(born), insert_children, phase=PHASE_TOPOLOGY))
        params["next_house"] = k0 + len(plan.new)
    return out, params


def _heights(houses: list[Element]) -> list[list[float]]:
    return [[float(f.params["height"]) for f in h._children if f.type == "floor"] for h in houses]  # noqa: SLF001


def _redistribute(v: Element, d: Deformation, ctx: Context, *, keep: bool = True) -> list:
    houses, C, yaw, W, D, F = village_state(v)
    ground = float(v.params.get("ground", 0.0))
    B2 = d(boundary_3d(v))[:, :2]
    P3 = np.column_stack([C, np.full(len(C), ground)]) if len(C) else np.zeros((0, 3))
    Q = d(P3)[:, :2] if len(C) else np.zeros((0, 2))
    plan = _Plan(houses, Q, yaw, W, D, F, _heights(houses))
    pinned = np.array([h.persistent for h in houses], dtype=bool)
    if keep and len(houses) and not d.is_rigid():
        region = support_region(d)
        _merge(plan, pinned, GAP)
        _split(plan, pinned, B2, float(v.params["r_max"]), GAP, region)
    moved = np.any(plan.C != C, axis=1) if len(C) else np.zeros(0, dtype=bool)
    out, params = _plan_terminals(ctx, v, plan, d, moved, C)
    params["boundary"] = B2
    out.insert(0, ctx.terminal((v,), d, lambda els, _d, params=params: els[0].params.update(params)))
    return out


def settle_village(v: Element, *, pinned_ids: set[str] = frozenset()) -> None:
    """After a local house edit: record the new total floor area, then merge (or push apart) overlapping houses in place."""
    from smartshapes.grammars.rules import Context as _Ctx

    houses, C, yaw, W, D, F = village_state(v)
    # a local edit of a house builds or removes floor area: that is the village's new total
    v.params["total_floor_area"] = float(np.sum(W * D * F))
    if len(houses) < 2:
        return
    plan = _Plan(houses, C, yaw, W, D, F, _heights(houses))
    pinned = np.array([h.persistent or h.id in pinned_ids for h in houses], dtype=bool)
    _merge(plan, pinned, GAP)
    if not plan.resized.any() and plan.alive.all():
        return
    ctx = _Ctx(None, v)  # type: ignore[arg-type]
    out, params = _plan_terminals(ctx, v, plan, Translate(np.zeros(3)), np.zeros(len(houses), dtype=bool), C)
    for t in out:
        t.apply(list(t.elements), t.deformation)
    v.params.update(params)


# --- rules ------------------------------------------------------------------------------------
def _in_village(sym: Symbol) -> bool:
    return sym.element.parent is not None and sym.element.parent.type == "village"


def _settle(elements: list[Element], d: Deformation, *, pinned_ids: set[str]) -> None:
    """Settling terminal: the village settles around its edited house (:func:`settle_village`)."""
    settle_village(elements[0], pinned_ids=pinned_ids)


def village_edited_house(sym: Symbol, ctx: Context) -> list:
    """A house was edited locally: once it has changed, overlapping neighbours merge into... or move away from it."""
    v, h = sym.element, sym.emitter
    keep = {h.id} if h is not None else set()
    out: list = [ctx.terminal((v,), sym.deformation, functools.partial(_settle, pinned_ids=keep), phase=PHASE_SETTLE)]
    if ctx.enabled("village.merge_split"):
        return out + ctx.up(sym)
    return ctx.up(sym)


def house_edit_in_village(sym: Symbol, ctx: Context) -> list:
    """A house edited inside a village reshapes itself and tells the village (``D_down ⊕ D_up``)."""
    rule = ctx.grammar.get_rule("house.reshape")
    return list(rule.fn(sym, ctx)) + ctx.up(sym)


def house_extrude_in_village(sym: Symbol, ctx: Context) -> list:
    """A wall extruded inside a village: the house grows, then the village settles around it."""
    rule = ctx.grammar.get_rule("house.extrude")
    return list(rule.fn(sym, ctx)) + [Symbol((sym.element.parent,), Translate(np.zeros(3)), (sym.element,), Relation.CHILD)]


def tell_village(sym: Symbol, ctx: Context, *, inner) -> list:
    """``inner``'s ``D'``, and, for a house in a village, a null edit of the village from that house (it settles)."""
    out = list(inner(sym, ctx))
    p = sym.element.parent
    if p is not None and p.type == "village":
        out.append(Symbol((p,), Translate(np.zeros(3)), (sym.element,), Relation.CHILD))
    return out


#: the village's rules besides the two every distribution has (:func:`install_distribution_rules`)
VILLAGE_RULES = (
    RuleSpec("village.edited_house", "village", GEOM, "child", village_edited_house),
    RuleSpec("house.edit_in_village", "house", GEOM, "none", house_edit_in_village, priority=3, when=_in_village),
    RuleSpec("house.extrude_in_village", "house", "extrude", "child", house_extrude_in_village, priority=3, when=_in_village),
)
#: house rules whose edit the village settles around afterwards (wrapped in :func:`tell_village`)
TELL_VILLAGE = ("house.roof_drag", "house.floor_drag")


def install_village_rules(g: Grammar) -> Grammar:
    """Add the village rules, types and checks (and the house rules) to ``g``."""
    from smartshapes.grammars.library.colour import install_colour_rules
    from smartshapes.grammars.library.house import install_house_rules

    if "house.reshape" not in g.rule_names():
        install_house_rules(g)
    install_distribution_rules(
        g,
        "village",
        doc="a distribution of houses that keeps its total floor area",
        checks=VILLAGE_CHECKS,
        redistribute=_redistribute,
        keep=("village.merge_split", "Houses move with d; overlapping ones merge into larger ones, stretched regions split large ones (area kept)."),
        move=("village.move_houses", "Houses only move with d (what the village does with merge_split off)."),
        rules=VILLAGE_RULES,
        before_rules=functools.partial(install_colour_rules, ignore=("village",)),
    )
    for name in TELL_VILLAGE:
        base = g.get_rule(name)
        base.fn = functools.partial(tell_village, inner=base.fn)
    return g


def houses_grammar() -> Grammar:
    """The village grammar (house rules included): see the module docstring."""
    g = Grammar(
        "houses",
        doc="Villages: house footprints never overlap; squeezed houses merge into larger ones and stretched regions split "
        "large houses, keeping the total floor area (the inhabitants the village can house).",
    )
    return install_village_rules(g)


# --- coherency ---------------------------------------------------------------------------------
VILLAGE_CHECKS = CoherencyChecks()


@VILLAGE_CHECKS.hierarchical("village", name="village.no_overlap", tolerance=1e-9, unit="m")
def no_overlap(v: Element) -> list[tuple[str, float]]:
    """For each pair of houses whose footprints come closer than GAP: by how much."""
    houses, C, yaw, W, D, _ = village_state(v)
    I, J = _pairs(C, W, D, GAP)
    depth, _ = rect_overlap(C, yaw, W, D, I, J, GAP)
    return [(f"houses {houses[i].id} and {houses[j].id}", float(x)) for i, j, x in zip(I.tolist(), J.tolist(), depth.tolist()) if x > 0]


@VILLAGE_CHECKS.hierarchical("village", name="village.floor_area", tolerance=1e-9, unit="")
def floor_area_kept(v: Element) -> float:
    """Relative difference between the houses' total floor area and the village's recorded one."""
    houses, _, _, W, D, F = village_state(v)
    want = float(v.params.get("total_floor_area", 0.0))
    got = float(np.sum(W * D * F))
    return abs(got - want) / max(want, 1e-300) if want > 0 else 0.0


@VILLAGE_CHECKS.hierarchical("village", name="village.on_ground", tolerance=1e-9, unit="m")
def village_on_ground(v: Element) -> list[tuple[str, float]]:
    """How far each house stands above or below the village's ground."""
    g0 = float(v.params.get("ground", 0.0))
    return [
        (f"house {h.id}", abs(float(np.asarray(h.params["origin"])[2]) - g0))
        for h in v.children
        if h.type == "house" and abs(float(np.asarray(h.params["origin"])[2]) - g0) > 1e-9
    ]
