"""The scene grammar: trees, houses and a flock under one root (thesis 3.4.4.6, Figs. 3.41, 3.42).

"Once a deformation behavior has been described in our framework, it can be further reused as a
sub-elements of a larger scene [...]. The rule interpreting the deformation of the whole scene
simply forwards input deformations to its children (the house, the bird flock, and the tree
distribution), and prevents them to inter-penetrate. Each element can be either globally
deformed, or individually while still preserving the individual and global coherency."

The scene grammar includes the forest (with trees and paint), village (with houses) and flock
grammars, and adds:

* ``scene.forward`` (scene, d, none/parent): ``⊕ (child, d, scene)`` for every child, plus a
  *settle* terminal applied after all of theirs (phase 2), since only then are the children's
  results known: trees yield to houses (trees within ``margin`` of a footprint go, the forest
  collapses and splits around the edit and the new footprints, which become its ``obstacles``),
  birds rise above houses and tree crowns (and merge if that makes them touch).
* ``scene.forest_moves`` (forest, d, parent from the scene): the trees only move with d; the
  forest's collapse and split is left to the settle, which knows where the houses went (so it
  runs once per gesture instead of twice).
* ``scene.settle`` (scene, d, child): an element edited locally anywhere in the scene reaches the
  scene through ``D_up``; the scene settles the same way.
* paint strokes are forwarded to every child (only trees take them).

Persistent elements (3.4.4.7, Fig. 3.42) are kept by their own grammars' rules; a persistent
tree a house lands on is pushed out of the footprint instead of removed.

Checks (:data:`SCENE_CHECKS`): ``scene.trees_clear`` and ``scene.birds_clear``, plus every child's.
"""

from __future__ import annotations

import functools

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.grammars.deformations import Deformation
from smartshapes.grammars.library.distribution import redistribute_rule
from smartshapes.grammars.library.forest import _redistribute as forest_redistribute
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import PHASE_SETTLE, Symbol

__all__ = [
    "scene_grammar",
    "SCENE_CHECKS",
    "SCENE_RULES",
    "scene_forward",
    "scene_settle",
    "scene_paint",
    "grow_rectangles",
    "settle_scene",
    "crown_radius",
]

GEOM = "geometric"
#: a tree's crown, for birds, is a cylinder of radius CROWN * height around its trunk
CROWN = 0.3


def crown_radius(height: np.ndarray) -> np.ndarray:
    return CROWN * np.asarray(height, dtype=np.float64)


def grow_rectangles(R: np.ndarray, margin: float) -> np.ndarray:
    """Rectangles (h, 4, 2) grown by ``margin`` on every side (about their centres, along their own axes)."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 4, 2)
    if len(R) == 0:
        return R.copy()
    c = R.mean(axis=1, keepdims=True)
    u = R[:, 1] - R[:, 0]
    v = R[:, 3] - R[:, 0]
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    sign = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    return R + margin * (sign[None, :, :1] * u[:, None, :] + sign[None, :, 1:] * v[:, None, :]) + 0 * c


def _parts(s: Element) -> tuple[list[Element], list[Element], list[Element]]:
    kids = s.children
    return [c for c in kids if c.type == "forest"], [c for c in kids if c.type == "village"], [c for c in kids if c.type == "flock"]


def _house_boxes(villages: list[Element]) -> tuple[np.ndarray, np.ndarray]:
    from smartshapes.grammars.library.houses import footprints

    R, tops = [], []
    for v in villages:
        F = footprints(v)
        R.append(F)
        for h in v.children:
            if h.type == "house":
                floors = sum(float(f.params["height"]) for f in h.children if f.type == "floor")
                tops.append(float(np.asarray(h.params["origin"])[2]) + floors + float(h.params.get("roof_height", 0.0)))
    R2 = np.concatenate(R) if R else np.zeros((0, 4, 2))
    return R2, np.asarray(tops)


def _changed_region(old: np.ndarray | None, new: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Box around the obstacle rectangles that moved, appeared or disappeared (None: nothing changed)."""
    if old is not None and np.shape(old) == new.shape:
        old = np.asarray(old, dtype=np.float64)
        diff = np.any(np.abs(old - new) > 0, axis=(1, 2)) if len(new) else np.zeros(0, dtype=bool)
        if not diff.any():
            return None
        pts = np.concatenate([old[diff].reshape(-1, 2), new[diff].reshape(-1, 2)])
    else:
        parts = [new.reshape(-1, 2)] + ([np.asarray(old, dtype=np.float64).reshape(-1, 2)] if old is not None and np.size(old) else [])
        pts = np.concatenate(parts) if parts else np.zeros((0, 2))
        if len(pts) == 0:
            return None
    return pts.min(axis=0) - pad, pts.max(axis=0) + pad


def settle_scene(s: Element, d: Deformation) -> None:
    """Phase-2 terminal of the scene: trees yield to houses, the forest refills, birds rise above obstacles."""
    from smartshapes.grammars.library.distribution import maintain, obstacle_distance
    from smartshapes.grammars.library.flock import resolve_contacts
    from smartshapes.grammars.library.forest import _resolve_crowns, forest_positions, new_tree

    margin = float(s.params.get("margin", 1.5))
    forests, villages, flocks = _parts(s)
    rects, tops = _house_boxes(villages)
    grown = grow_rectangles(rects, margin)
    TXY, TR, TT = [], [], []
    for f in forests:
        old = f.params.get("obstacles")
        f.params["obstacles"] = grown
        trees, P = forest_positions(f)
        if not trees:
            continue
        keep = np.ones(len(trees), dtype=bool)
        inside = np.flatnonzero(obstacle_distance(P[:, :2], grown, within=0.0) < 0)
        for i in inside:
            t = trees[i]
            if t.persistent:  # pushed out of the footprint, to its nearest corner
                c = grown.reshape(-1, 2)[np.argmin(np.linalg.norm(grown.reshape(-1, 2) - P[i, :2], axis=1))]
                t.params["origin"] = np.array([c[0], c[1], P[i, 2]])
                P[i, :2] = c
            else:
                t.detach()
                keep[i] = False
        r_max = float(f.params["r_max"])
        region = _changed_region(old, grown, 2.0 * r_max + float(f.params["d_detail"]))
        if d is not None and d.geometric and not d.is_rigid():
            # the forest only moved its trees (scene.forest_moves): collapse and split here, once, around the edit
            sup = d.support()
            if sup is None:
                region = (np.full(2, -np.inf), np.full(2, np.inf))
            else:
                box = (sup[0][:2], sup[1][:2])
                region = box if region is None else (np.minimum(region[0], box[0]), np.maximum(region[1], box[1]))
        if region is not None or len(inside):
            if region is None:
                region = (P[inside, :2].min(axis=0), P[inside, :2].max(axis=0))
            if not np.all(np.isfinite(region[0])):
                region = None
            trees = [t for t, k in zip(trees, keep) if k]
            P = P[keep]
            res = maintain(
                P[:, :2],
                boundary=np.asarray(f.params["boundary"]),
                d_min=0.5 * float(f.params["d_detail"]),
                r_max=r_max,
                pinned=np.array([t.persistent for t in trees], dtype=bool),
                region=region,
                obstacles=grown,
            )
            k0 = int(f.params.get("next_tree", len(trees)))
            born = [new_tree(f, k0 + j, xy) for j, xy in enumerate(res.inserted)]
            # branches of neighbouring trees kept apart, as the forest does (crowns redrawn or trees held back)
            Qf, reseed = _resolve_crowns(f, trees, P, res.positions, res.alive, born, None)
            for i, sd in reseed.items():
                trees[i].params["seed"] = sd
            for i in np.flatnonzero(~res.alive):
                trees[i].detach()
            for i in np.flatnonzero(res.alive & np.any(Qf != P[:, :2], axis=1)):
                delta = np.r_[Qf[i] - P[i, :2], 0.0]
                for e in trees[i].preorder():
                    for k in ("origin", "start", "end"):
                        if k in e.params:
                            e.params[k] = np.asarray(e.params[k], dtype=np.float64) + delta
            for t in born:
                f.add_child(t)
            f.params["next_tree"] = k0 + len(born)
            alive = res.alive
            trees = [t for t, a in zip(trees, alive) if a] + born
            P = np.vstack([np.column_stack([Qf[alive], P[alive, 2]])] + [t.params["origin"][None] for t in born])
        H = np.array([float(t.params.get("height", 4.5)) for t in trees])
        TXY.append(P[:, :2])
        TR.append(crown_radius(H))
        TT.append(P[:, 2] + H)
    # birds rise above houses and crowns
    TXY = np.concatenate(TXY) if TXY else np.zeros((0, 2))
    TR = np.concatenate(TR) if TR else np.zeros(0)
    TT = np.concatenate(TT) if TT else np.zeros(0)
    top_all = max(float(TT.max()) if len(TT) else -np.inf, float(tops.max()) if len(tops) else -np.inf)
    from smartshapes.grammars.geometry import gather

    for fl in flocks:
        birds = [c for c in fl.children if c.type == "bird"]
        if not birds:
            continue
        P = gather(birds, "position")
        S = np.array([float(b.params.get("size", 1.0)) for b in birds])
        r0 = float(fl.params["bird_radius"])
        if not np.any(P[:, 2] - r0 * S < top_all):
            continue
        H = gather(birds, "heading")
        pinned = np.array([b.persistent for b in birds], dtype=bool)
        P0, S0 = P.copy(), S.copy()
        alive = np.ones(len(birds), dtype=bool)
        for _ in range(20):  # lift, merge what now touches, lift the merged birds, ...
            idx = np.flatnonzero(alive)
            low = idx[P[idx, 2] - r0 * S[idx] < top_all]
            if not len(low):
                break
            lift = _lift_heights(P[low], r0 * S[low], rects, tops, TXY, TR, TT)
            up = lift > P[low, 2]
            if not up.any():
                break
            P = P.copy()
            P[low[up], 2] = lift[up]
            P2, H2, S2, alive2 = resolve_contacts(P[idx], H[idx], S[idx], r0, pinned[idx])
            P[idx], H[idx], S[idx] = P2, H2, S2
            alive[idx[~alive2]] = False
        for i in np.flatnonzero(alive & (np.any(P != P0, axis=1) | (S != S0))):
            birds[i].params.update(position=P[i], heading=H[i], size=float(S[i]))
        for i in np.flatnonzero(~alive):
            birds[i].detach()


def _lift_heights(P: np.ndarray, rb: np.ndarray, rects, tops, TXY, TR, TT) -> np.ndarray:
    """The lowest z (n,) at which each bird sphere clears every house box and tree crown above it (>= its z)."""
    from smartshapes.grammars.library.distribution import obstacle_distance

    z = P[:, 2].copy()
    for _ in range(4):  # lifting above one obstacle may reach another
        need = z.copy()
        if len(rects):
            for k in range(len(rects)):
                hit = (obstacle_distance(P[:, :2], rects[k][None], within=float(rb.max())) < rb) & (z - rb < tops[k])
                need = np.where(hit, np.maximum(need, tops[k] + rb + 1e-6), need)
        if len(TXY):
            from scipy.spatial import cKDTree

            tree = cKDTree(TXY)
            reach = float(TR.max() + rb.max())
            for i, js in enumerate(tree.query_ball_point(P[:, :2], reach)):
                for j in js:
                    if np.hypot(*(P[i, :2] - TXY[j])) < TR[j] + rb[i] and z[i] - rb[i] < TT[j]:
                        need[i] = max(need[i], TT[j] + rb[i] + 1e-6)
        if np.array_equal(need, z):
            break
        z = need
    return z


# --- rules ------------------------------------------------------------------------------------
def _settle(elements: list[Element], d: Deformation) -> None:
    """Settling terminal: each scene settles after the edit (:func:`settle_scene`)."""
    for s in elements:
        settle_scene(s, d)


def _moved_by_scene(s: Symbol) -> bool:
    return s.emitter is not None and s.emitter.type == "scene" and not s.element.persistent


def scene_forward(sym: Symbol, ctx: Context) -> list:
    """``⊕ (child, d, scene)`` for every child, then the settle terminal (no interpenetration)."""
    return [*ctx.down(sym.elements, sym.deformation), ctx.terminal(sym.elements, sym.deformation, _settle, phase=PHASE_SETTLE)]


def scene_settle(sym: Symbol, ctx: Context) -> list:
    """An element edited locally somewhere below: once it has changed, the scene settles around it."""
    return [ctx.terminal(sym.elements, sym.deformation, _settle, phase=PHASE_SETTLE)]


def scene_paint(sym: Symbol, ctx: Context) -> list:
    """A paint stroke or radius brush is forwarded to every child (only trees take them)."""
    if sym.relation is Relation.CHILD:
        return []
    return ctx.down(sym.elements, sym.deformation)


#: the scene's own rules, registered by :func:`scene_grammar` after the forest, village and flock rules
SCENE_RULES = (
    RuleSpec(
        "scene.forest_moves",
        "forest",
        GEOM,
        "parent",
        # the forest's move-only redistribution (reached from the scene: no D_up)
        functools.partial(redistribute_rule, redistribute=forest_redistribute, keep=False),
        priority=2,
        when=_moved_by_scene,
        doc="In a scene the forest's trees only move with d: the scene's settle does the collapse and split once, knowing the houses.",
    ),
    RuleSpec("scene.forward", "scene", GEOM, ("none", "parent"), scene_forward),
    RuleSpec("scene.settle", "scene", GEOM, "child", scene_settle),
    RuleSpec("scene.paint", "scene", ("color", "radius"), ("none", "parent", "child"), scene_paint),
)


def scene_grammar() -> Grammar:
    """The scene grammar of thesis 3.4.4.6 (see the module docstring)."""
    from smartshapes.grammars.library.flock import install_flock_rules
    from smartshapes.grammars.library.forest import install_forest_rules
    from smartshapes.grammars.library.houses import install_village_rules

    g = Grammar(
        "scene",
        doc="Scenes: one gesture deforms the forest, the village and the flock together; trees yield to houses and birds "
        "fly clear of both; every child keeps its own coherency.",
    )
    install_forest_rules(g)
    install_village_rules(g)
    install_flock_rules(g)
    g.declare("scene", doc="the root of a scene: a forest, a village and a flock")
    g.checks = g.checks.merge(SCENE_CHECKS)
    return g.add_rules(SCENE_RULES)


# --- coherency ---------------------------------------------------------------------------------
SCENE_CHECKS = CoherencyChecks()


@SCENE_CHECKS.hierarchical("scene", name="scene.trees_clear", tolerance=1e-9, unit="m")
def trees_clear(s: Element) -> list[tuple[str, float]]:
    """How far each tree's foot is inside a house footprint grown by the scene's margin."""
    from smartshapes.grammars.library.distribution import obstacle_distance
    from smartshapes.grammars.library.forest import forest_positions

    forests, villages, _ = _parts(s)
    rects, _ = _house_boxes(villages)
    if not len(rects):
        return []
    grown = grow_rectangles(rects, float(s.params.get("margin", 1.5)))
    out = []
    for f in forests:
        trees, P = forest_positions(f)
        if not trees:
            continue
        dist = obstacle_distance(P[:, :2], grown, within=0.0)
        out += [(f"tree {trees[i].id}", float(-dist[i])) for i in np.flatnonzero(dist < 0)]
    return out


@SCENE_CHECKS.hierarchical("scene", name="scene.birds_clear", tolerance=1e-6, unit="m")
def birds_clear(s: Element) -> list[tuple[str, float]]:
    """How far each bird sinks into a house box or a tree crown."""
    from smartshapes.grammars.library.flock import flock_state
    from smartshapes.grammars.library.forest import forest_positions

    forests, villages, flocks = _parts(s)
    rects, tops = _house_boxes(villages)
    TXY, TR, TT = [], [], []
    for f in forests:
        trees, P = forest_positions(f)
        if trees:
            H = np.array([float(t.params.get("height", 4.5)) for t in trees])
            TXY.append(P[:, :2])
            TR.append(crown_radius(H))
            TT.append(P[:, 2] + H)
    TXY = np.concatenate(TXY) if TXY else np.zeros((0, 2))
    TR = np.concatenate(TR) if TR else np.zeros(0)
    TT = np.concatenate(TT) if TT else np.zeros(0)
    out = []
    for fl in flocks:
        birds, P, _, S = flock_state(fl)
        if not birds:
            continue
        rb = float(fl.params["bird_radius"]) * S
        need = _lift_heights(P, rb, rects, tops, TXY, TR, TT)
        out += [(f"bird {birds[i].id}", float(need[i] - P[i, 2])) for i in np.flatnonzero(need > P[:, 2] + 1e-6)]
    return out
