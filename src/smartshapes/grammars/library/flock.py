"""The flock grammar: a 3D distribution of birds merged on contact (thesis 3.4.4.4, Fig. 3.39).

Object: ``flock`` (params ``bird_radius`` m) whose children are ``bird`` elements (``position``,
unit ``heading``, ``size``; a bird is a sphere of radius ``bird_radius * size`` for contacts).

"The user can freely deform this bird flock while maintaining some properties: All bird instances
are similar, and non inter-penetrating." -- "Elements are merged when they come close to each
other (using an element-specific merge transformation), therefore avoiding any intersection. In
this case, a grid-based acceleration structure was used to compute element neighborhood."

The rule ``flock.merge_on_contact`` is array-level: all birds move with d at once (positions by
d, headings by d's differential), contacts are found with a uniform grid
(:class:`smartshapes.core.spatial.UniformGrid`, cell = the largest contact distance), and then
(:func:`resolve_contacts`):

1. a squeeze first *packs* the birds: those in contact are pushed apart, each staying within
   ``PACK_REACH`` (one contact radius) of where d put it
   (:mod:`smartshapes.grammars.library.packing`), so the flock gets denser, not bigger;
2. only where packing cannot fit the birds do they merge: the deepest remaining overlaps
   (``>= MERGE_DEEPEST`` of the deepest), pairwise, into one bird at the volume-weighted centre,
   heading the mean, size volume-preserving but capped at ``MERGE_CAP = 1.5`` times the nominal
   bird (:func:`merged_size`), so all birds stay similar (Fig. 3.39) -- then the flock packs again.

Our reading: the first version merged every connected group in contact at once, at the summed
volume; merged birds were bigger, touched more and merged again, so a squeeze by 0.6 left 12 birds
of which the largest was 4.5-5.7 times the median. Now 200 birds squeezed by 0.8, 0.6 or 0.5 are all
kept (the packing fits them), and by 0.35 about 50 remain, every one within 1.5x of the others (see
BENCHMARKS.md). Persistent birds are pinned: they do not move while packing, birds they cannot push
away are absorbed by them, and they keep their size and place. ``flock.move_birds`` is the fallback
when the rule is off. A bird edited locally (``flock.edited_bird``) is pinned the same way: it pushes
the birds it reaches aside and absorbs those it lands on.

Checks (:data:`FLOCK_CHECKS`): ``flock.no_contact`` (no interpenetration), ``bird.unit_heading``,
``bird.positive_size``.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial import cKDTree

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.grammars.deformations import Deformation, Delete, Translate
from smartshapes.grammars.geometry import gather
from smartshapes.grammars.library.distribution import redistribute_rule
from smartshapes.grammars.library.forest import delete_children
from smartshapes.grammars.library.packing import pack_spheres, sphere_overlaps
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import PHASE_TOPOLOGY, Symbol

__all__ = [
    "flock_grammar",
    "install_flock_rules",
    "FLOCK_CHECKS",
    "contacts",
    "resolve_contacts",
    "flock_state",
    "merged_size",
    "MERGE_CAP",
    "PACK_REACH",
]

GEOM = "geometric"


def flock_state(f: Element) -> tuple[list[Element], np.ndarray, np.ndarray, np.ndarray]:
    """Birds of a flock with their positions (n, 3), headings (n, 3) and sizes (n,)."""
    birds = [c for c in f._children if c.type == "bird"]  # noqa: SLF001
    P = gather(birds, "position")
    H = gather(birds, "heading")
    S = np.array([float(b.params.get("size", 1.0)) for b in birds])
    return birds, P, H, S


def _exact(P: np.ndarray, radii: np.ndarray, pr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if len(pr) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    dist = np.linalg.norm(P[pr[:, 0]] - P[pr[:, 1]], axis=1)
    depth = radii[pr[:, 0]] + radii[pr[:, 1]] - dist
    hit = depth > 0
    return pr[hit], depth[hit]


class ContactIndex:
    """Contacts between spheres of mixed sizes on a uniform grid (:class:`smartshapes.core.spatial.UniformGrid`).

    The grid's cell is the contact distance of two *ordinary* spheres (at most 1.5 times the
    smallest radius), so merged, bigger birds do not make every cell huge: pairs of ordinary spheres
    come from one ``pairs_within`` sweep, and each big sphere is queried on its own with its own
    reach. Removing and moving spheres is O(1) per sphere, so after a merge only the merged spheres
    are queried again.
    """

    def __init__(self, P: np.ndarray, radii: np.ndarray):
        from smartshapes.core.spatial import UniformGrid

        self.P = P
        self.r = radii
        small = radii <= 1.5 * float(radii.min())  # (np.median is slow on many equal radii)
        self.r_small = float(radii[small].max())
        self.grid = UniformGrid(2.0 * self.r_small, 3, capacity=max(1, len(P)))
        ids = self.grid.insert_many(P)
        assert np.array_equal(ids, np.arange(len(P)))
        self.alive = np.ones(len(P), dtype=bool)

    def all_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Every interpenetrating pair ``(i < j)`` among the live spheres, and its depth."""
        pr = self.grid.pairs_within(2.0 * self.r_small)
        big = np.flatnonzero(self.alive & (self.r > self.r_small))
        if len(big):
            pr = np.vstack([pr, self._around(big)])
        pr = np.unique(np.sort(pr, axis=1), axis=0) if len(pr) else pr
        return _exact(self.P, self.r, pr)

    def _around(self, idx: np.ndarray) -> np.ndarray:
        reach = self.r[idx] + float(self.r[self.alive].max())
        off, nb = self.grid.query_radius_csr(self.P[idx], reach)
        rows = np.repeat(idx, np.diff(off))
        pr = np.column_stack([rows, nb])
        return pr[pr[:, 0] != pr[:, 1]]

    def pairs_of(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpenetrating pairs involving the spheres ``idx``."""
        if len(idx) == 0:
            return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
        pr = self._around(idx)
        pr = np.unique(np.sort(pr, axis=1), axis=0) if len(pr) else np.zeros((0, 2), dtype=np.int64)
        return _exact(self.P, self.r, pr)

    def remove(self, idx: np.ndarray) -> None:
        if len(idx):
            self.grid.remove_many(idx)
            self.alive[idx] = False

    def move(self, idx: np.ndarray) -> None:
        if len(idx):
            self.grid.move_many(idx, self.P[idx])


def contacts(P: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` of spheres that interpenetrate (``|p_i - p_j| < r_i + r_j``) and the depth, via a uniform grid."""
    if len(P) < 2:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    return ContactIndex(np.asarray(P, dtype=np.float64), np.asarray(radii, dtype=np.float64)).all_pairs()


#: A merged bird is at most MERGE_CAP times the nominal bird (size 1): 1.5 in size, 3.4 in volume.
MERGE_CAP = 1.5
#: A squeezed bird may end up to PACK_REACH times its contact radius away from where d put it.
PACK_REACH = 1.0
#: After a packing, only the overlaps at least this fraction of the deepest one are merged, then the flock packs again.
MERGE_DEEPEST = 0.5


def merged_size(sizes: np.ndarray, *, size_cap: float = MERGE_CAP) -> float:
    """Size of the bird that replaces ``sizes``: volume-preserving (``(sum s^3)^(1/3)``), capped at ``size_cap``.

    The cap keeps "all bird instances similar" (Fig. 3.39): past it the merge loses volume. A bird
    already bigger than the cap (from an older file) is never shrunk by a merge.

    >>> merged_size(np.array([1.0, 1.0])) == 2 ** (1 / 3)
    True
    >>> merged_size(np.array([1.0, 1.0, 1.0, 1.0]))
    1.5
    """
    vol = float(np.sum(np.asarray(sizes, dtype=np.float64) ** 3))
    return max(float(np.max(sizes)), min(vol ** (1.0 / 3.0), float(size_cap)))


def _candidate_pairs(P: np.ndarray, alive: np.ndarray, seeds: np.ndarray, reach_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The live birds within ``reach_m`` of a seed (the region that may move), and every pair (i < j) of live birds within ``reach_m`` of each other around it.

    Pairs are taken among the live birds within ``2 reach_m`` of a seed, so every pair with a region
    bird in it is there (pairs of two birds outside the region are there too; they do not move).
    """
    live = np.flatnonzero(alive)
    # live birds in the cells (of side 2 reach_m) around the seeds' cells: a superset of those within 2 reach_m
    h = 2.0 * reach_m
    o = P[seeds].min(axis=0)
    cl = np.floor((P[live] - o) / h).astype(np.int64)
    cs = np.floor((P[seeds] - o) / h).astype(np.int64)
    span = np.maximum(cl.max(axis=0), cs.max(axis=0)) - np.minimum(cl.min(axis=0), cs.min(axis=0)) + 3
    base = np.minimum(cl.min(axis=0), cs.min(axis=0)) - 1

    def key(c):
        c = c - base
        return (c[:, 0] * span[1] + c[:, 1]) * span[2] + c[:, 2]

    around = np.stack(np.meshgrid(*([np.arange(-1, 2)] * 3), indexing="ij"), axis=-1).reshape(-1, 3)
    want = np.unique(key((cs[:, None, :] + around[None]).reshape(-1, 3)))
    sub = live[np.isin(key(cl), want)]
    d, _ = cKDTree(P[seeds]).query(P[sub], k=1, distance_upper_bound=reach_m)
    region = sub[np.isfinite(d)]
    pr = cKDTree(P[sub]).query_pairs(reach_m, output_type="ndarray")
    return region, sub[pr].astype(np.int64, copy=False) if len(pr) else np.zeros((0, 2), dtype=np.int64)


def resolve_contacts(
    P: np.ndarray,
    H: np.ndarray,
    S: np.ndarray,
    r0: float,
    pinned: np.ndarray,
    *,
    reach: float = PACK_REACH,
    size_cap: float = MERGE_CAP,
    max_rounds: int = 100_000,
):
    """Pack birds in contact apart, merge those packing cannot fit; returns new ``(P, H, S, alive)`` (inputs untouched).

    P : (n, 3) positions where the deformation put the birds (m); H : (n, 3) unit headings;
    S : (n,) sizes (contact radius ``r0 * S`` m); pinned : (n,) bool, persistent or edited birds.

    1. *Pack* (:func:`smartshapes.grammars.library.packing.pack_spheres`): the birds around each
       contact are pushed apart, each staying within ``reach * r0 * S_i`` of its deformed position
       (pinned birds do not move). A squeeze thus packs the flock more densely than it was.
    2. *Merge* only the pairs still interpenetrating: deepest first, each bird in at most one merge
       per round; the two become one bird at their volume-weighted centre, with the mean heading and
       :func:`merged_size` (volume-preserving, capped at ``size_cap``). A pinned bird absorbs the
       other and keeps its place and size; two pinned birds in contact are left as they are.
    3. Repeat around the merged birds until no two (not both pinned) birds touch.

    With ``reach = 0`` nothing is packed and every contact merges (pairwise, capped).
    """
    P, H, S = P.copy(), H.copy(), S.copy()
    n = len(P)
    alive = np.ones(n, dtype=bool)
    if n < 2:
        return P, H, S, alive
    pinned = np.asarray(pinned, dtype=bool)
    T = P.copy()
    R = r0 * S
    pr, _ = contacts(P, R)
    pr = pr[~(pinned[pr[:, 0]] & pinned[pr[:, 1]])] if len(pr) else pr
    if len(pr) == 0:
        return P, H, S, alive
    seeds = np.unique(pr.ravel())
    for _ in range(max_rounds):
        rmax = float(R[alive].max())
        # a region bird may move 2 reach from where this round starts, and so may its partner
        region, pairs = _candidate_pairs(P, alive, seeds, 2.0 * rmax * (1.0 + 2.0 * reach) + 1e-9)
        if reach > 0 and len(pairs):
            movable = np.zeros(n, dtype=bool)
            movable[region] = True
            movable &= ~pinned
            pack_spheres(P, T, R, movable, reach * R, pairs)
        res, depth = sphere_overlaps(P, R, pairs, tol=1e-10)
        if len(res):
            keep = ~(pinned[res[:, 0]] & pinned[res[:, 1]])
            res, depth = res[keep], depth[keep]
        if len(res) == 0:
            break
        used = np.zeros(n, dtype=bool)
        merged: list[int] = []
        order = np.argsort(-depth, kind="stable")
        if reach > 0:  # merge only the worst crowding, then pack again
            order = order[depth[order] >= MERGE_DEEPEST * depth[order[0]]]
        for k in order:
            i, j = int(res[k, 0]), int(res[k, 1])
            if used[i] or used[j]:
                continue
            used[i] = used[j] = True
            if pinned[i] or pinned[j]:
                kept, gone = (i, j) if pinned[i] else (j, i)
            else:
                kept, gone = i, j
                vol = S[[i, j]] ** 3
                P[i] = (vol[:, None] * P[[i, j]]).sum(axis=0) / vol.sum()
                T[i] = (vol[:, None] * T[[i, j]]).sum(axis=0) / vol.sum()
                h = (vol[:, None] * H[[i, j]]).sum(axis=0)
                hn = np.linalg.norm(h)
                H[i] = h / hn if hn > 1e-12 else H[i]
                S[i] = merged_size(S[[i, j]], size_cap=size_cap)
                R[i] = r0 * S[i]
            alive[gone] = False
            merged.append(kept)
        left = res[~(used[res[:, 0]] | used[res[:, 1]])].ravel()
        seeds = np.unique(np.concatenate([np.asarray(merged, dtype=np.int64), left]))
        seeds = seeds[alive[seeds]]
        if len(seeds) == 0:
            break
    return P, H, S, alive


def _set_birds(idx_params):
    def apply(elements: list[Element], d: Deformation) -> None:
        for e, (h, s) in zip(elements, idx_params):
            e.params["heading"] = h
            e.params["size"] = s

    return apply


def _flock_terminals(f: Element, birds, P0, P, H0, H, S0, S, alive, ctx: Context, *, skip: int = -1) -> list:
    out: list = []
    moved = alive & np.any(P != P0, axis=1)
    if skip >= 0:
        moved[skip] = False
    idx = np.flatnonzero(moved)
    if idx.size:
        els = tuple(birds[i] for i in idx)
        sym = Symbol(els, Translate(P[idx] - P0[idx]), (f,) * len(els), Relation.PARENT)
        sym.data = {"P2": P[idx], "H2": H[idx], "S2": S[idx]}  # the flock already knows where they go
        out.append(sym)
    changed = alive & ~moved & (np.any(H != H0, axis=1) | (S != S0))
    if skip >= 0:
        changed[skip] = False
    ci = np.flatnonzero(changed)
    if ci.size:
        out.append(ctx.terminal(tuple(birds[i] for i in ci), Translate(np.zeros(3)), _set_birds([(H[i], float(S[i])) for i in ci])))
    dead = [birds[i] for i in np.flatnonzero(~alive)]
    if dead:
        out.append(ctx.terminal(dead, Delete({"merged": True}), delete_children, phase=PHASE_TOPOLOGY))
    return out


def _apply_bird(elements: list[Element], d: Deformation) -> None:
    """``D_internal`` of birds under a geometric d: position by d, heading by d's differential."""
    P = gather(elements, "position")
    H = gather(elements, "heading")
    P2 = d(P)
    H2 = d.displace_vectors(P, H)
    n = np.linalg.norm(H2, axis=1, keepdims=True)
    H2 = np.where(n > 1e-12, H2 / np.where(n > 1e-12, n, 1.0), H)
    for i, e in enumerate(elements):
        e.params["position"] = P2[i]
        if d.kind != "translate":
            e.params["heading"] = H2[i]


def move_birds(f: Element, d: Deformation, ctx: Context, *, keep: bool = True) -> list:
    """``D'`` of a flock deformed by d: positions (m) mapped, headings turned by d's differential and renormalised.

    With ``keep`` (and a non-rigid d), birds in contact merge, volume kept (:func:`resolve_contacts`);
    persistent birds keep their heading and size. A :class:`~smartshapes.grammars.library.distribution.Redistribute`.
    """
    birds, P0, H0, S0 = flock_state(f)
    if not birds:
        return []
    P = d(P0)
    H = d.displace_vectors(P0, H0)
    n = np.linalg.norm(H, axis=1, keepdims=True)
    H = np.where(n > 1e-12, H / np.where(n > 1e-12, n, 1.0), H0)
    S = S0.copy()
    alive = np.ones(len(birds), dtype=bool)
    if keep and not d.is_rigid():
        pinned = np.array([b.persistent for b in birds], dtype=bool)
        # persistent birds keep their heading and size: only their position follows d
        H[pinned] = H0[pinned]
        P, H, S, alive = resolve_contacts(P, H, S, float(f.params["bird_radius"]), pinned)
    # heading changes of moved birds are set by the flock (the bird applier only moves them)
    return _flock_terminals(f, birds, P0, P, H0, H, S0, S, alive, ctx)


# --- rules ------------------------------------------------------------------------------------
def _when_bird_up(s: Symbol) -> bool:
    return s.element.parent is not None


def bird_up(sym: Symbol, ctx: Context) -> list:
    """A bird edited locally tells its flock (``D_up``)."""
    return ctx.up(sym)


def bird_move(sym: Symbol, ctx: Context) -> list:
    """``D_internal``: a bird moves (and turns) with d -- to where its flock put it, when the flock decided."""
    if sym.data is not None and "P2" in sym.data:
        P2, H2, S2 = sym.data["P2"], sym.data["H2"], sym.data["S2"]

        def apply(elements, d):
            for i, e in enumerate(elements):
                e.params["position"] = P2[i]
                e.params["heading"] = H2[i]
                e.params["size"] = float(S2[i])

        return [ctx.terminal(sym.elements, sym.deformation, apply)]
    return [ctx.internal(sym.elements, sym.deformation)]


def flock_edited_bird(sym: Symbol, ctx: Context) -> list:
    """The edited bird moves with d; birds it now touches are absorbed by it; the edit goes up to a scene."""
    f, bird, d = sym.element, sym.emitter, sym.deformation
    birds, P0, H0, S0 = flock_state(f)
    i = birds.index(bird)  # type: ignore[arg-type]
    P, H = P0.copy(), H0.copy()
    P[i] = d(P0[i][None])[0]
    h = d.displace_vectors(P0[i][None], H0[i][None])[0]
    H[i] = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-12 else H0[i]
    pinned = np.array([b.persistent for b in birds], dtype=bool)
    pinned[i] = True
    out: list = [Symbol((bird,), d, (f,), Relation.PARENT)]  # type: ignore[arg-type]
    if ctx.enabled("flock.merge_on_contact"):
        P2, H2, S2, alive = resolve_contacts(P, H, S0, float(f.params["bird_radius"]), pinned)
        out += _flock_terminals(f, birds, P0, P2, H0, H2, S0, S2, alive, ctx, skip=i)
    return out + ctx.up(sym)


#: rules registered by :func:`install_flock_rules` (in this order)
FLOCK_RULES = (
    RuleSpec(
        "flock.merge_on_contact",
        "flock",
        GEOM,
        ("none", "parent"),
        functools.partial(redistribute_rule, redistribute=move_birds, keep=True),
        priority=1,
        doc="Birds move with d; birds in contact merge (volume kept), until none touch (3.4.4.4).",
    ),
    RuleSpec(
        "flock.move_birds",
        "flock",
        GEOM,
        ("none", "parent"),
        functools.partial(redistribute_rule, redistribute=move_birds, keep=False),
        doc="Birds only move with d (what the flock does with merge_on_contact off).",
    ),
    RuleSpec("bird.up", "bird", GEOM, "none", bird_up, when=_when_bird_up),
    RuleSpec("bird.move", "bird", GEOM, ("none", "parent", "self"), bird_move),
    RuleSpec("flock.edited_bird", "flock", GEOM, "child", flock_edited_bird),
)


def install_flock_rules(g: Grammar) -> Grammar:
    """Add the flock rules, types and checks to ``g``."""
    from smartshapes.grammars.library.colour import install_colour_rules

    g.declare("flock", anchor=lambda e: flock_state(e)[1].mean(axis=0), doc="a 3D distribution of birds")
    g.declare("bird", points=("position",), doc="a bird: position, unit heading, size")
    g.checks = g.checks.merge(FLOCK_CHECKS)
    g.internal("bird", GEOM)(_apply_bird)

    g.add_rules(FLOCK_RULES)

    install_colour_rules(g, ignore=("flock", "bird"))
    return g


def flock_grammar() -> Grammar:
    """The flock grammar of thesis 3.4.4.4 (see the module docstring)."""
    g = Grammar(
        "flock", doc="Flocks: birds move and turn with the deformation and merge when they touch (volume kept), so they never interpenetrate."
    )
    return install_flock_rules(g)


# --- coherency ---------------------------------------------------------------------------------
FLOCK_CHECKS = CoherencyChecks()


@FLOCK_CHECKS.hierarchical("flock", name="flock.no_contact", tolerance=1e-9, unit="m")
def no_contact(f: Element) -> list[tuple[str, float]]:
    """For each pair of interpenetrating birds: the depth of the overlap (two pinned birds included)."""
    birds, P, _, S = flock_state(f)
    pr, depth = contacts(P, float(f.params["bird_radius"]) * S)
    return [(f"birds {birds[i].id} and {birds[j].id}", float(x)) for (i, j), x in zip(pr.tolist(), depth.tolist())]


@FLOCK_CHECKS.internal("bird", name="bird.unit_heading", tolerance=1e-9, unit="")
def unit_heading(b: Element) -> float:
    """| |heading| - 1 |."""
    return abs(float(np.linalg.norm(np.asarray(b.params["heading"], dtype=np.float64))) - 1.0)


@FLOCK_CHECKS.internal("bird", name="bird.positive_size", tolerance=0.0, unit="")
def positive_size(b: Element) -> float:
    """How far the size is from being positive and finite."""
    s = float(b.params.get("size", 1.0))
    return 0.0 if np.isfinite(s) and s > 0 else float("inf")
