"""The forest grammar: a 2D distribution of trees kept quasi-uniform (thesis 3.4.4.4, Figs. 3.37, 3.42).

Object: ``forest`` (params ``boundary`` (k, 2) outline, ``ground`` z, ``d_detail``, ``r_max``,
``height`` (mean tree height), ``seed``, ``next_tree`` counter; optional ``obstacles`` (h, 4, 2)
set by a scene) whose children are ``tree`` elements (lightweight, or with branches once bent;
:mod:`~smartshapes.grammars.library.tree`).

"Naively applying a user-defined deformation to this forest would either create empty regions
between adjacent trees, or make some of them too close to each other. We aim at preserving the
visual density of trees." The forest's rule is array-level: it moves every tree at once, then
keeps the distribution quasi-uniform with :func:`~smartshapes.grammars.library.distribution.maintain`
(trees too close merge, stretched regions get new trees), and emits one batched translation for
all moved trees, one ``delete`` and one ``insert`` terminal.

Rules:

==============================  ====================  ============================================
``forest.quasi_uniform``        forest, d, none/par.  trees moved by d (upright, on the ground),
                                                      merged and inserted (edge collapse / split)
``forest.move_trees``           forest, d, none/par.  fallback when the rule above is off: trees
                                                      moved only (the density is not kept)
``forest.persistent``           forest, d, parent     a persistent forest follows rigidly
``forest.edited_tree``          forest, d, child      a tree edited locally: its foot slides on the
                                                      ground with d, its crown bends with the rest
                                                      of d; neighbours it reaches merge into it
==============================  ====================  ============================================

Persistent trees (3.4.4.7) are pinned: they move with the forest but are never merged away, and
they keep their shape (they only ever receive translations).

**Branches of neighbouring trees** (:mod:`~smartshapes.grammars.library.crowns`): the branches of
different trees never intersect (deeper than they did before the edit, or than the forest's learned
``crown_overlap``). A tree bent by a local edit meets its neighbours' branches in the tree rule
itself (:func:`~smartshapes.grammars.library.tree.neighbour_obstacles`: they are static
obstacles of ``branch.no_intersection``, which holds a branch back or stops the drag short, and of
the sprouts of a split). Trees the forest moves, merges or inserts are tested against their
neighbours on a uniform grid after the collapse and split (:func:`_resolve_crowns`): a
lightweight tree's crown, the procedural detail of its seed, is redrawn; a tree with branches is
held back along its motion; a tree born in a tight spot grows smaller.

Checks (:data:`FOREST_CHECKS`): ``forest.min_spacing`` (no two trees closer than
``d_detail / 2``), ``forest.coverage`` (no empty circle larger than ``r_max`` inside the boundary),
``forest.no_tree_intersection`` (branches of two trees, beyond ``crown_overlap``),
``forest.on_ground``, ``forest.inside_boundary`` (persistent trees exempt), plus the tree checks.
"""

from __future__ import annotations

import functools
from typing import cast

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.grammars.deformations import Deformation, Delete, Insert, Offset, Translate
from smartshapes.grammars.geometry import gather
from smartshapes.grammars.library.crowns import tree_collisions
from smartshapes.grammars.library.distribution import (
    GEOM,
    boundary_3d,
    close_pairs,
    coverage_excess,
    inside_polygon,
    install_distribution_rules,
    maintain,
    polygon_distance_outside,
    support_region,
    unique_id,
)
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import PHASE_TOPOLOGY, Symbol
from smartshapes.objects.colours import BARK, TREE_FOLIAGE

__all__ = [
    "forest_grammar",
    "install_forest_rules",
    "FOREST_CHECKS",
    "FOREST_FIRST",
    "FOREST_RULES",
    "forest_positions",
    "new_tree",
    "delete_children",
    "insert_children",
    "forest_persistent",
    "forest_edited_tree",
]


def forest_positions(forest: Element) -> tuple[list[Element], np.ndarray]:
    """The forest's trees and their origins (n, 3)."""
    trees = [c for c in forest._children if c.type == "tree"]  # noqa: SLF001
    return trees, gather(trees, "origin")


def new_tree(forest: Element, k: int, xy: np.ndarray) -> Element:
    """The ``k``-th tree the forest ever grew, at ``xy``: height and look drawn from (forest seed, k)."""

    rng = np.random.default_rng([int(forest.params.get("seed", 0)) & 0x7FFFFFFF, int(k)])
    h = float(forest.params.get("height", 4.5)) * float(rng.uniform(0.8, 1.2))
    ground = float(forest.params.get("ground", 0.0))
    return Element(
        "tree",
        {
            "origin": np.array([xy[0], xy[1], ground]),
            "height": h,
            "seed": int(rng.integers(0, 2**31 - 1)),
            "foliage": TREE_FOLIAGE[int(rng.integers(0, len(TREE_FOLIAGE)))].copy(),
            "bark": BARK.copy(),
        },
        id=f"{forest.id}.t{k}",
    )


def delete_children(elements: list[Element], d: Deformation) -> None:
    """Topological terminal: remove elements from their parent (merged away)."""
    for e in elements:
        e.detach()


def insert_children(elements: list[Element], d: Deformation) -> None:
    """Topological terminal: add ``d.elements`` (an :class:`Insert`) as children of the (single) target."""
    for c in cast(Insert, d).elements:
        elements[0].add_child(c)


def _set(params: dict):
    def apply(elements: list[Element], d: Deformation) -> None:
        for e in elements:
            e.params.update(params)

    return apply


def _redistribute(
    forest: Element,
    d: Deformation,
    ctx: Context,
    *,
    keep: bool = True,
    anchor: Element | None = None,
    anchor_xy: np.ndarray | None = None,
    anchor_out: list | None = None,
) -> list:
    """Move the trees by d and keep the distribution quasi-uniform (array-level, all trees at once).

    ``anchor_out``: receives where the edited tree's foot ends up (held back if its crown would
    enter a neighbour's, :func:`_resolve_crowns`).
    """
    trees, P3 = forest_positions(forest)
    ground = float(forest.params.get("ground", 0.0))
    out: list = []
    B2 = d(boundary_3d(forest))[:, :2] if anchor is None else np.asarray(forest.params["boundary"], dtype=np.float64)
    if anchor is None:
        Q = d(P3)[:, :2] if len(trees) else np.zeros((0, 2))
        region = support_region(d)
    else:
        assert anchor_xy is not None  # an anchored redistribution says where the anchor goes
        Q = P3[:, :2].copy()
        i = trees.index(anchor)
        Q[i] = anchor_xy
        lo = np.minimum(P3[i, :2], anchor_xy)
        hi = np.maximum(P3[i, :2], anchor_xy)
        region = (lo, hi)
    params: dict = {"boundary": B2}
    if keep and len(trees) and (anchor is not None or not d.is_rigid()):
        pinned = np.array([t.persistent for t in trees], dtype=bool)
        if anchor is not None:
            pinned[trees.index(anchor)] = True
        res = maintain(
            Q,
            boundary=B2,
            d_min=0.5 * float(forest.params["d_detail"]),
            r_max=float(forest.params["r_max"]),
            pinned=pinned,
            region=region,
            obstacles=forest.params.get("obstacles"),
        )
        Q, alive, new_xy = res.positions, res.alive, res.inserted
    else:
        alive = np.ones(len(trees), dtype=bool)
        new_xy = np.zeros((0, 2))
    k0 = int(forest.params.get("next_tree", len(trees)))
    born = [new_tree(forest, k0 + j, new_xy[j]) for j in range(len(new_xy))]
    reseed: dict[int, int] = {}
    if len(trees) and (anchor is not None or not d.is_rigid()):  # a rigid motion moves no tree towards another
        Q, reseed = _resolve_crowns(forest, trees, P3, Q, alive, born, anchor)
        if reseed:
            from smartshapes.grammars.library.tree import RESEEDED

            ctx.memo.setdefault(RESEEDED, {}).update({id(trees[i]): sd for i, sd in reseed.items()})
    if anchor is not None and anchor_out is not None:
        anchor_out.append(Q[trees.index(anchor)].copy())
    V = np.zeros((len(trees), 3))
    V[:, :2] = Q - P3[:, :2]
    V[:, 2] = ground - P3[:, 2]
    moved = alive & np.any(V != 0.0, axis=1)
    if anchor is not None:
        moved[trees.index(anchor)] = False
    idx = np.flatnonzero(moved)
    if idx.size:
        els = tuple(trees[i] for i in idx)
        sym = Symbol(els, Translate(V[idx]), (forest,) * len(els), Relation.PARENT)
        sym.data = {"origin": P3[idx] + V[idx]}  # where the forest puts them (tree.down reuses it)
        out.append(sym)
    for i, sd in reseed.items():  # a lightweight crown pushed into another is drawn again (module docstring)
        out.append(ctx.terminal((trees[i],), Translate(np.zeros(3)), _set({"seed": sd})))
    dead = [trees[i] for i in np.flatnonzero(~alive)]
    if dead:
        from smartshapes.grammars.library.tree import MERGED

        ctx.memo.setdefault(MERGED, set()).update(id(t) for t in dead)  # no obstacle to the tree this edit bends
        out.append(ctx.terminal(dead, Delete({"into": "neighbours"}), delete_children, phase=PHASE_TOPOLOGY))
    if len(new_xy):
        # keep ids unique even in hand-edited files
        taken = {t.id for t in trees}
        for t in born:
            t.id = unique_id(t.id, taken)
        from smartshapes.grammars.library.tree import BORN

        ctx.memo.setdefault(BORN, {}).setdefault(id(forest), []).extend(born)  # obstacles to a tree this edit bends
        out.append(ctx.terminal((forest,), Insert(born), insert_children, phase=PHASE_TOPOLOGY))
        params["next_tree"] = k0 + len(new_xy)
    out.insert(0, ctx.terminal((forest,), d, _set(params)))
    return out


#: how many crowns (seeds) a forest redraws its trees' from
CROWN_POOL = 64


def _crown_pool(forest: Element) -> list[int]:
    """The forest's pool of crown seeds (deterministic in its seed; their templates read in one batch)."""
    return list(_pool_of(int(forest.params.get("seed", 0)) & 0x7FFFFFFF))


@functools.lru_cache(maxsize=64)
def _pool_of(seed: int) -> tuple[int, ...]:
    from smartshapes.grammars.library.crowns import template_capsules

    rng = np.random.default_rng([seed, 0xC0FFEE])
    pool = tuple(int(x) for x in rng.integers(0, 2**31 - 1, CROWN_POOL))
    template_capsules([Element("tree", {"origin": np.zeros(3), "height": 1.0, "seed": sd}, id="pool") for sd in pool])
    return pool


def _resolve_crowns(
    forest: Element,
    trees: list[Element],
    P3: np.ndarray,
    Q: np.ndarray,
    alive: np.ndarray,
    born: list[Element],
    anchor: Element | None,
    *,
    rounds: int = 16,
) -> tuple[np.ndarray, dict[int, int]]:
    """Keep the branches of neighbouring trees apart after the distribution moved, merged and inserted trees.

    Trees that moved or were born are tested against their neighbours (:func:`~smartshapes.grammars.library.crowns.tree_collisions`);
    a pair counts when the edit made it intersect, or intersect deeper (beyond the forest's learned
    ``crown_overlap``), as the tree rule counts its branch pairs. Of such a pair, a lightweight,
    non-persistent tree other than the one the user edits yields by getting a new crown (seed; its
    branches are the procedural detail of its seed, its foot, height and colours stay) -- the one
    that changed (born, else moved more) when both can. Otherwise (both have branches, or are
    persistent, or one is the edited tree) the one that changed is *held back*, as the tree rule
    holds a branch back: its displacement is faded by bisection to the largest fraction that
    intersects nothing new and keeps ``d_detail / 2`` from every tree. A tree born in a spot where
    three redrawn crowns still meet a neighbour also gets smaller (0.85 of its height per round,
    down to half the forest's mean height): a young tree. Returns the (possibly held back)
    positions and ``{tree index: new seed}``; born trees get their new seed (and height) in place.
    """
    import zlib

    from smartshapes.grammars.library.crowns import _is_lightweight

    live = np.flatnonzero(alive)
    members = [trees[i] for i in live] + born
    ground = float(forest.params.get("ground", 0.0))
    n_live = len(live)
    O = np.column_stack([np.vstack([Q[live], np.array([t.params["origin"][:2] for t in born]).reshape(-1, 2)]), np.full(len(members), ground)])
    O0 = np.vstack([P3[live], O[n_live:]])  # where each was before (born: where it is)
    disp = np.linalg.norm(O[:, :2] - O0[:, :2], axis=1)
    changed = disp > 0
    changed[n_live:] = True
    if not changed.any():
        return Q, {}
    d_min = 0.5 * float(forest.params["d_detail"])
    Hs = None  # heights are read for the trees near the tested ones only
    seeds: dict[int, int] = {}
    own: dict[int, dict] = {}
    own_m: dict[int, dict] = {}  # members index -> the params it had before the edit
    Q = Q.copy()
    allow = float(forest.params.get("crown_overlap", 0.0))
    before: dict[tuple[int, int], float] = {}

    def depth_before(i: int, j: int) -> float:  # how deep the pair was before the edit (0 for a born tree)
        if i >= n_live or j >= n_live:
            return 0.0
        if (i, j) not in before:

            def was(k):  # as it was before the edit (a redrawn crown: its old seed)
                return Element("tree", own_m[k], id=members[k].id) if k in own_m else members[k]

            got = tree_collisions([was(i), was(j)], origins=O0[[i, j]])
            before[(i, j)] = got[0][2] if got else 0.0
        return before[(i, j)]

    def worse(col):  # pairs the edit made intersect, or intersect deeper (as the tree rule counts them)
        return [(i, j, x) for i, j, x in col if x > allow + 1e-9 and x > depth_before(i, j) + 1e-9]

    for attempt in range(rounds):
        col = worse(tree_collisions(members, among=changed, origins=O, heights=Hs))
        if not col:
            break
        changed = np.zeros(len(members), dtype=bool)
        for i, j, _ in col:
            ci, cj = (i >= n_live, disp[i]), (j >= n_live, disp[j])
            redraw = [k for k in (i, j) if _is_lightweight(members[k]) and not members[k].persistent and members[k] is not anchor]
            if len(redraw) == 1:
                v = redraw[0]
            else:
                v = i if ci > cj else j
            t = members[v]
            if v in redraw:
                # a crown from the forest's pool of seeds (their templates are read once and cached)
                sd = _crown_pool(forest)[int(zlib.crc32(f"{t.id}/{t.params.get('seed', 0)}/{attempt}".encode())) % CROWN_POOL]
                if v >= n_live:
                    t.params["seed"] = sd
                    if attempt >= 3:  # a tree born in a tight spot grows younger (smaller) until it fits
                        t.params["height"] = max(0.5 * float(forest.params.get("height", 4.5)), 0.85 * float(t.params["height"]))
                else:
                    seeds[int(live[v])] = sd
                    own.setdefault(int(live[v]), t.params)
                    own_m.setdefault(v, t.params)
                    t.params = {**t.params, "seed": sd}  # tested with its new crown; the terminal sets it for real
                changed[v] = True
                continue
            # hold back: the largest fraction of its motion that meets nothing and keeps the spacing
            others = np.delete(np.arange(len(members)), v)
            ok_lo, bad_hi, best = 0.0, 1.0, O0[v].copy()
            for _ in range(12):
                mid = 0.5 * (ok_lo + bad_hi)
                pos = O0[v] + mid * (O[v] - O0[v])
                O_try = O.copy()
                O_try[v] = pos
                near = np.linalg.norm(O_try[others, :2] - pos[:2], axis=1).min() if len(others) else np.inf
                mask = np.zeros(len(members), dtype=bool)
                mask[v] = True
                if near >= d_min and not worse(tree_collisions(members, among=mask, origins=O_try, heights=Hs)):
                    ok_lo, best = mid, pos
                else:
                    bad_hi = mid
            O[v] = best
            if v < n_live:
                Q[live[v]] = best[:2]
            changed[v] = True
    for i, p in own.items():  # the tree's own params back; the terminal applies the seed
        trees[i].params = p
    return Q, seeds


# --- rules ------------------------------------------------------------------------------------
def _persistent(sym: Symbol) -> bool:
    return sym.element.persistent


def forest_persistent(sym: Symbol, ctx: Context) -> list:
    """A persistent forest reached from above only follows its centre rigidly."""
    f = sym.element
    c = np.r_[np.asarray(f.params["boundary"]).mean(axis=0), float(f.params.get("ground", 0.0))]
    t = Translate((sym.deformation(c[None]) - c)[0] * np.array([1.0, 1.0, 0.0]))
    return _redistribute(f, t, ctx, keep=False)


def forest_edited_tree(sym: Symbol, ctx: Context) -> list:
    """A tree edited locally: its foot slides on the ground with d, its crown bends; neighbours it reaches merge into it."""
    f, tree, d = sym.element, sym.emitter, sym.deformation
    assert tree is not None
    o = np.asarray(tree.params["origin"], dtype=np.float64)
    do = d(o[None])[0]
    o2 = np.array([do[0], do[1], o[2]])
    if not inside_polygon(o2[None, :2], np.asarray(f.params["boundary"]))[0]:
        o2 = o.copy()  # a foot never leaves the forest
    rest: list = []
    if ctx.enabled("forest.quasi_uniform"):
        held: list = []
        rest = _redistribute(f, Translate(np.zeros(3)), ctx, anchor=tree, anchor_xy=o2[:2], anchor_out=held)
        if held:
            o2 = np.array([held[0][0], held[0][1], o[2]])  # held back short of a neighbour's crown
    if d.is_rigid() and d.kind == "translate":
        dd: Deformation = Translate(o2 - o)
    else:
        dd = Offset(d, o2 - do)
    out = [Symbol((tree,), dd, (f,), Relation.PARENT)] + rest
    return out + ctx.up(sym)  # D_up: a scene keeps its other objects clear of the tree


#: the forest's rules besides the two every distribution has (:func:`install_distribution_rules`)
FOREST_FIRST = (RuleSpec("forest.persistent", "forest", GEOM, "parent", forest_persistent, priority=3, when=_persistent),)
FOREST_RULES = (RuleSpec("forest.edited_tree", "forest", GEOM, "child", forest_edited_tree),)


def install_forest_rules(g: Grammar) -> Grammar:
    """Add the forest rules, types and checks (and the tree rules they rely on) to ``g``."""
    from smartshapes.grammars.library.colour import install_colour_rules
    from smartshapes.grammars.library.tree import install_tree_rules

    if "tree.down" not in g.rule_names():
        install_tree_rules(g)
    install_distribution_rules(
        g,
        "forest",
        doc="a 2D distribution of trees inside a boundary",
        checks=FOREST_CHECKS,
        redistribute=_redistribute,
        keep=(
            "forest.quasi_uniform",
            "Trees move with d (upright, on the ground); too-close trees merge, stretched regions get new trees (3.4.4.4).",
        ),
        move=("forest.move_trees", "Trees only move with d: the density is not maintained (what the forest does with quasi_uniform off)."),
        first=FOREST_FIRST,
        rules=FOREST_RULES,
    )
    install_colour_rules(g, forest=True)
    return g


def forest_grammar() -> Grammar:
    """The forest grammar (tree rules included): see the module docstring."""
    g = Grammar(
        "forest",
        doc="Forests: trees stay upright on the ground, at least d_detail/2 apart, with no hole wider than d_detail; "
        "too-close trees merge and stretched regions get new trees (edge collapse and split on the Delaunay mesh).",
    )
    return install_forest_rules(g)


# --- coherency --------------------------------------------------------------------------------
FOREST_CHECKS = CoherencyChecks()


@FOREST_CHECKS.hierarchical("forest", name="forest.min_spacing", tolerance=1e-9, unit="m")
def min_spacing(e: Element) -> list[tuple[str, float]]:
    """For each pair of trees closer than d_detail / 2: how much closer (collapse bound, 3.4.4.4)."""
    trees, P = forest_positions(e)
    if len(trees) < 2:
        return []
    pr, dist = close_pairs(P[:, :2], 0.5 * float(e.params["d_detail"]))
    return [
        (f"trees {trees[i].id} and {trees[j].id}", 0.5 * float(e.params["d_detail"]) - float(dd)) for (i, j), dd in zip(pr.tolist(), dist.tolist())
    ]


@FOREST_CHECKS.hierarchical("forest", name="forest.coverage", tolerance=1e-9, unit="m")
def coverage(e: Element) -> list[tuple[str, float]]:
    """For each empty circle inside the forest larger than r_max: by how much (split bound, 3.4.4.4)."""
    trees, P = forest_positions(e)
    if len(trees) < 3:
        return []
    c, excess = coverage_excess(P[:, :2], np.asarray(e.params["boundary"]), float(e.params["r_max"]), e.params.get("obstacles"))
    return [(f"hole at ({x:.2f}, {y:.2f})", float(m)) for (x, y), m in zip(c.tolist(), excess.tolist())]


@FOREST_CHECKS.hierarchical("forest", name="forest.no_tree_intersection", tolerance=1e-9, unit="m")
def no_tree_intersection(e: Element) -> list[tuple[str, float]]:
    """For each pair of neighbouring trees whose branches intersect deeper than the forest's learned ``crown_overlap``: by how much.

    Branches are capsules; lightweight trees use their template (:mod:`~smartshapes.grammars.library.crowns`).
    """
    trees, _ = forest_positions(e)
    allow = float(e.params.get("crown_overlap", 0.0))
    return [(f"trees {trees[i].id} and {trees[j].id}", float(x) - allow) for i, j, x in tree_collisions(trees) if x - allow > 1e-9]


@FOREST_CHECKS.hierarchical("forest", name="forest.on_ground", tolerance=1e-9, unit="m")
def on_ground(e: Element) -> list[tuple[str, float]]:
    """How far each tree's foot is above or below the forest's ground."""
    trees, P = forest_positions(e)
    g = float(e.params.get("ground", 0.0))
    bad: np.ndarray | list[int] = np.flatnonzero(np.abs(P[:, 2] - g) > 1e-9) if len(trees) else []
    return [(f"tree {trees[i].id}", float(abs(P[i, 2] - g))) for i in bad]


@FOREST_CHECKS.hierarchical("forest", name="forest.inside_boundary", tolerance=1e-6, unit="m")
def inside_boundary(e: Element) -> list[tuple[str, float]]:
    """How far outside the forest's outline each (non-persistent) tree stands."""
    trees, P = forest_positions(e)
    if not trees:
        return []
    out = polygon_distance_outside(P[:, :2], np.asarray(e.params["boundary"]))
    return [(f"tree {trees[i].id}", float(out[i])) for i in np.flatnonzero(out > 0) if not trees[i].persistent]
