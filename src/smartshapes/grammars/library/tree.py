"""The tree grammar (thesis 3.4.2.3, 3.4.3.4, 3.4.4.2; Figs. 3.33-3.35).

Object: ``tree`` (params ``origin`` (3,), ``bark`` and ``foliage`` RGB) whose only child is the
trunk; every other element is a ``branch`` (``start``, ``end`` (3,) m, ``radius`` m,
``rest_length`` m: its length when grown), as built by
:func:`smartshapes.examples.tree.lsystem_tree` and :func:`grammar_tree`. A branch may also hold
``vertices``: its own visual mesh (the cylinder of :func:`~smartshapes.examples.tree.tree_mesh`,
``2 sides + 2`` vertices), which the naive per-vertex deformation writes (thesis Fig. 3.4b).

A forest tree may be *lightweight*: no branch children, its look given by ``height`` and
``seed`` (:func:`tree_template`); it grows real branches the first time an edit bends it.

Coherency (:data:`TREE_GRAMMAR_CHECKS`): :data:`~smartshapes.examples.tree.TREE_CHECKS` (positive
length and radius, children attached at the parent's end, children thinner, trunk at the origin)
plus

* ``branch.cylindrical``: a branch's mesh, when it has one, is the cylinder of its parameters;
* ``branch.not_elongated``: a branch is at most ``split_ratio`` times its rest length.

Rules (names as switched by ``--rules-off``), for every geometric deformation ``d``:

==========================  ======================  ==============================================
rule                        key                     interpretation
==========================  ======================  ==============================================
``tree.down``               tree, d, none/parent    origin <- d(origin), then ``⊕ (trunk, d, tree)``
``tree.up``                 tree, d, none (in a     ``D_up = (forest, d, tree)``
                            forest)
``tree.persistent``         tree, d, parent         persistent tree: the rigid follow of its origin
``tree.instantiate``        tree, d, parent/none    lightweight tree bent: grow its branches,
                                                    interpreted by this grammar
``tree.child``              tree, d, child          ``(trunk, B, tree)``, B of Eq. 3.15
``branch.up``               branch, d, none         ``D_up = (P(e), d, e)`` (3.4.3.4)
``branch.keep_attached``    branch, d, child        ``(S, B, e)``: B keeps ``p_start`` of S, moves
                                                    ``p_end`` as d (Eq. 3.15)
``branch.no_intersection``  branch, d, parent       ``(e, d, e) ⊕ (c, d, e)``, except children
                                                    that would newly cross a sibling, which only
                                                    follow rigidly (3.4.4.2)
``branch.down``             branch, d, parent       ``(e, d, e) ⊕_c (c, d, e)`` (3.4.3.4)
``branch.split_elongated``  branch, d, self         ``D_internal`` (M = T R S); branches longer
                                                    than ``split_ratio`` rest lengths split and
                                                    sprout a local L-system (Fig. 3.34d)
``branch.internal``         branch, d, self         ``D_internal`` only
``tree.sculpt_as_radius``   tree/branch, sculpt,    off by default: a sculpt is re-read as a
                            none                    radius brush (Fig. 3.35c)
``*.radius_*``              radius brush            radii scaled, children kept thinner
==========================  ======================  ==============================================

Ambiguity: Eq. 3.13 fixes ``p_end`` and moves ``p_start``, while Eq. 3.15 and the rule list that
follows fix ``p_start`` and move ``p_end``. We follow Eq. 3.15: it is the one that keeps the edited
branch attached to its parent (whose end is its start).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.core.transforms import compose, rot, scale_along, trans
from smartshapes.errors import BadInput
from smartshapes.examples.tree import MIN_BRANCH_LENGTH, TREE_CHECKS, derive, interpret, lsystem_tree
from smartshapes.grammars.deformations import Affine, Deformation, Insert, RadiusChange, Sculpt, Split, Translate
from smartshapes.grammars.geometry import branch_frames_matrix, gather, gather_scalar, segment_distance
from smartshapes.grammars.rules import Context, Grammar
from smartshapes.grammars.symbols import PHASE_TOPOLOGY, Symbol

__all__ = [
    "tree_grammar",
    "install_tree_rules",
    "grammar_tree",
    "tree_template",
    "tree_of_size",
    "TREE_GRAMMAR_CHECKS",
    "BARK",
    "FOLIAGE",
    "SPLIT_RATIO",
    "bend_matrix",
    "branch_vertices",
]

#: bark colour of the library's trees (RGB in [0, 1]); paint never changes it (3.4.4.5)
BARK = np.array([0.45, 0.31, 0.19])
#: default foliage colour
FOLIAGE = np.array([0.27, 0.55, 0.22])
#: a branch longer than SPLIT_RATIO times its rest length is split (3.4.4.2)
SPLIT_RATIO = 1.8
#: thinnest radius (m) the radius rules let a branch reach
MIN_RADIUS = 1e-4
#: sides of the cylinders of the naive per-vertex representation
SIDES = 8
#: trims the first part of each sibling before the intersection test: siblings share their start
TRIM = 0.25

GEOM = "geometric"


# --- geometry helpers ----------------------------------------------------------------------------
def branch_vertices(S: np.ndarray, E: np.ndarray, R: np.ndarray, sides: int = SIDES) -> np.ndarray:
    """(n, 2 sides + 2, 3) cylinder vertices of branches (the layout of ``tree_mesh``)."""
    from smartshapes.examples.tree import _cylinders  # the foundation's cylinder builder

    V, _ = _cylinders(np.atleast_2d(S), np.atleast_2d(E), np.atleast_1d(R), sides)
    return V.reshape(len(np.atleast_2d(S)), 2 * sides + 2, 3)


def bend_matrix(start: np.ndarray, end: np.ndarray, new_end: np.ndarray, *, what: str = "branch") -> np.ndarray:
    """``B = T R S T^-1`` of thesis Eq. 3.15: keeps ``start``, takes ``end`` to ``new_end`` ((4, 4)).

    ``T = trans(p_start)``, ``S = scale(u, |A p_end - p_start| / |p_end - p_start|)``,
    ``R = rot(p_end - p_start, A p_end - p_start)``.
    """
    a = np.asarray(end, dtype=np.float64) - start
    b = np.asarray(new_end, dtype=np.float64) - start
    la, lb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if la <= MIN_BRANCH_LENGTH:
        raise BadInput(f"{what} has zero length; it cannot be bent")
    if lb <= MIN_BRANCH_LENGTH:
        raise BadInput(f"degenerate edit: it would shrink {what} to zero length (its end onto its start); drag less far")
    Tm = trans(start)
    S = scale_along(a, lb / la)  # Eq. 3.15
    R = rot(a, b)
    return compose(Tm, R, S, trans(-np.asarray(start, dtype=np.float64)))


def _endpoints(elements: Sequence[Element]) -> tuple[np.ndarray, np.ndarray]:
    return gather(elements, "start"), gather(elements, "end")


def _check_lengths(elements: Sequence[Element], S: np.ndarray, E: np.ndarray) -> np.ndarray:
    L = np.linalg.norm(E - S, axis=1)
    bad = np.flatnonzero(~(L > MIN_BRANCH_LENGTH))
    if bad.size:
        e = elements[int(bad[0])]
        raise BadInput(f"degenerate edit: branch {e.id} would get length {L[bad[0]]:.3g} m (zero-length branch); use a smaller displacement or radius")
    return L


# --- appliers (terminal symbols) ---------------------------------------------------------------
def _apply_branch_geometric(elements: list[Element], d: Deformation) -> None:
    """``D_internal`` of branches: ``p_start <- d(p_start)``, ``p_end <- d(p_end)``; meshes by ``M = T R S``."""
    S, E = _endpoints(elements)
    S2, E2 = d(S), d(E)
    L2 = _check_lengths(elements, S2, E2)
    has_mesh = [i for i, e in enumerate(elements) if "vertices" in e.params]
    if has_mesh:
        idx = np.array(has_mesh)
        M = branch_frames_matrix(S[idx], E[idx], S2[idx], E2[idx])  # M = T x R x S (3.4.2.3)
        for j, i in enumerate(has_mesh):
            V = np.asarray(elements[i].params["vertices"], dtype=np.float64)
            elements[i].params["vertices"] = V @ M[j, :3, :3].T + M[j, :3, 3]
    rescale = d.kind == "scale"
    if rescale:
        L = np.linalg.norm(E - S, axis=1)
    for i, e in enumerate(elements):
        p = e.params
        p["start"] = S2[i]
        p["end"] = E2[i]
        if rescale and "rest_length" in p:
            p["rest_length"] = float(p["rest_length"]) * float(L2[i] / L[i])


def _set_endpoints(S: np.ndarray, E: np.ndarray, S2: np.ndarray, E2: np.ndarray, L2: np.ndarray, rescale: bool):
    """``D_internal`` with the deformed endpoints already computed by the rule (same result as the applier)."""

    def apply(elements: list[Element], d: Deformation) -> None:
        mesh = [i for i, e in enumerate(elements) if "vertices" in e.params]
        if mesh:
            idx = np.array(mesh)
            M = branch_frames_matrix(S[idx], E[idx], S2[idx], E2[idx])  # M = T x R x S (3.4.2.3)
            for j, i in enumerate(mesh):
                V = np.asarray(elements[i].params["vertices"], dtype=np.float64)
                elements[i].params["vertices"] = V @ M[j, :3, :3].T + M[j, :3, 3]
        L = np.linalg.norm(E - S, axis=1) if rescale else None
        for i, e in enumerate(elements):
            p = e.params
            p["start"] = S2[i]
            p["end"] = E2[i]
            if rescale and "rest_length" in p:
                p["rest_length"] = float(p["rest_length"]) * float(L2[i] / L[i])

    return apply


def _apply_tree_geometric(elements: list[Element], d: Deformation) -> None:
    """``D_internal`` of a tree: its origin (foot of the trunk) follows ``d``."""
    O = d(gather(elements, "origin"))
    for i, e in enumerate(elements):
        e.params["origin"] = O[i]


def _apply_radius(elements: list[Element], d: RadiusChange) -> None:
    """Radii scaled by the brush at each branch's midpoint, then kept below the parent's (top-down)."""
    S, E = _endpoints(elements)
    f = d.factor(0.5 * (S + E))
    for i, e in enumerate(elements):
        r = max(MIN_RADIUS, float(e.params["radius"]) * float(f[i]))
        p = e.parent
        if p is not None and p.type == "branch":
            r = min(r, float(p.params["radius"]))
        e.params["radius"] = r


def _apply_split(elements: list[Element], d: Split) -> None:
    """Split elongated branches into ``ceil(L / rest)`` consecutive pieces and sprout at each junction."""
    ids_of: dict[int, set[str]] = {}
    for e in elements:
        root = e.root
        ids = ids_of.get(id(root))
        if ids is None:
            ids = ids_of[id(root)] = {x.id for x in root.preorder()}
        _split_branch(e, ids, d.data.get("ratio", SPLIT_RATIO))


def _fresh(ids: set[str], base: str) -> str:
    if base not in ids:
        ids.add(base)
        return base
    k = 2
    while f"{base}{k}" in ids:
        k += 1
    ids.add(f"{base}{k}")
    return f"{base}{k}"


def _sprout(at: np.ndarray, axis: np.ndarray, *, seed: int, length: float, radius: float, prefix: str) -> Element:
    """A local L-system (thesis 3.4.4.2) grown at ``at``, leaning away from ``axis``: its first branch."""
    word = [("/", (float(seed % 360),)), ("&", (50.0,))] + derive(seed=seed, depth=1, branching=2, trunk_length=length, trunk_radius=radius, length_ratio=0.7, radius_ratio=0.6, spread_deg=30.0)
    local = interpret(word, origin=np.zeros(3), tropism=0.0, id_prefix=prefix)
    R = rot([0.0, 0.0, 1.0], axis)[:3, :3]
    first = local.children[0]
    first.detach()
    for b in first.preorder():
        b.params["start"] = b.params["start"] @ R.T + at
        b.params["end"] = b.params["end"] @ R.T + at
        b.params["rest_length"] = float(np.linalg.norm(b.params["end"] - b.params["start"]))
    return first


def _split_branch(e: Element, ids: set[str], ratio: float) -> None:
    s = np.asarray(e.params["start"], dtype=np.float64)
    t = np.asarray(e.params["end"], dtype=np.float64)
    L = float(np.linalg.norm(t - s))
    rest = float(e.params.get("rest_length", L))
    if L <= ratio * rest:
        return
    m = max(2, math.ceil(L / rest - 1e-12))
    r = float(e.params["radius"])
    kids = list(e.children)
    for c in kids:
        c.detach()
    pts = s + (np.arange(m + 1)[:, None] / m) * (t - s)
    pts[m] = t  # the last end stays bit-identical to where the children start
    axis = (t - s) / L
    e.params["end"] = pts[1]
    e.params.pop("vertices", None)
    prev = e
    for k in range(1, m):
        part = Element("branch", {"start": pts[k].copy(), "end": pts[k + 1].copy(), "radius": r, "rest_length": rest}, id=_fresh(ids, f"{e.id}.p{k}"))
        prev.add_child(part)
        seed = zlib.crc32(f"{e.id}/{k}/{len(ids)}".encode())
        sprout = _sprout(prev.params["end"], axis, seed=seed, length=0.5 * rest, radius=0.6 * r, prefix=_fresh(ids, f"{e.id}.g{k}"))
        for b in sprout.preorder():
            b.id = _fresh(ids, b.id)
        sprout.params["start"] = prev.params["end"].copy()
        prev.add_child(sprout)
        prev = part
    for c in kids:
        prev.add_child(c)


_AXIS_T = np.linspace(0.0, 1.0, 5)[:, None]


def _axis_samples(e: Element) -> np.ndarray:
    """Five points along a branch's axis: where a bent (naive) branch and a straight one differ."""
    s = np.asarray(e.params["start"], dtype=np.float64)
    t = np.asarray(e.params["end"], dtype=np.float64)
    return s + _AXIS_T * (t - s)


# --- rules ---------------------------------------------------------------------------------------
def _is_lightweight(e: Element) -> bool:
    return e.type == "tree" and not any(c.type == "branch" for c in e._children)  # noqa: SLF001


def _persistent_split(sym: Symbol) -> tuple[list[int], list[int]]:
    keep, pers = [], []
    for i, e in enumerate(sym.elements):
        (pers if e.persistent else keep).append(i)
    return keep, pers


def _sub(sym: Symbol, idx: list[int]) -> tuple[tuple[Element, ...], Deformation]:
    els = tuple(sym.elements[i] for i in idx)
    d = sym.deformation
    if d.aligned() is not None:
        d = d.take(np.asarray(idx))  # type: ignore[attr-defined]
    return els, d


def _rigid_follow_batch(elements: Sequence[Element], d: Deformation, anchor: str) -> Translate:
    A = gather(elements, anchor)
    return Translate(d(A) - A)


def install_tree_rules(g: Grammar) -> Grammar:
    """Add the tree rules, appliers, types and checks to ``g`` (see the module docstring)."""
    g.declare("tree", points=("origin",), colours=("foliage", "bark"), anchor=_tree_anchor, doc="a tree: origin (foot), bark and foliage colours; children: its trunk")
    g.declare("branch", points=("start", "end"), radius="radius", anchor=lambda e: np.asarray(e.params["end"], dtype=np.float64), samples=_axis_samples, doc="a cylinder from start to end with a radius and a rest length")
    g.options.setdefault("split_ratio", SPLIT_RATIO)
    g.checks = g.checks.merge(TREE_GRAMMAR_CHECKS)
    g.internal("branch", GEOM)(_apply_branch_geometric)
    g.internal("tree", GEOM)(_apply_tree_geometric)
    g.internal("branch", "radius")(_apply_radius)

    # -- tree (root) ---------------------------------------------------------------------------
    @g.rule("tree", GEOM, ("none", "parent"), name="tree.persistent", priority=3, when=lambda s: any(e.persistent for e in s.elements) and s.relation is Relation.PARENT)
    def tree_persistent(sym: Symbol, ctx: Context):
        """A persistent tree reached from above keeps its shape: it only follows its origin rigidly (3.4.3.5)."""
        keep, pers = _persistent_split(sym)
        out: list = []
        if keep:
            els, d = _sub(sym, keep)
            out.append(Symbol(els, d, tuple(e.parent for e in els), Relation.PARENT))
        els, d = _sub(sym, pers)
        t = _rigid_follow_batch(els, d, "origin")
        out.append(ctx.internal(els, t))
        out += ctx.down(els, t)
        return out

    @g.rule("tree", GEOM, ("none", "parent"), name="tree.instantiate", priority=2, when=lambda s: not s.deformation.is_rigid() and any(_is_lightweight(e) for e in s.elements) and (s.relation is Relation.PARENT or s.element.parent is None))
    def tree_instantiate(sym: Symbol, ctx: Context):
        """A lightweight tree that is bent grows its branches (its template), interpreted by this grammar."""
        from smartshapes.grammars.interpreter import apply_terminals, interpret as _interpret

        out: list = []
        light = [i for i, e in enumerate(sym.elements) if _is_lightweight(e)]
        rest = [i for i in range(len(sym.elements)) if i not in set(light)]
        if rest:
            els, d = _sub(sym, rest)
            out.append(Symbol(els, d, tuple(e.parent for e in els), sym.relation))
        for i in light:
            e = sym.elements[i]
            d = sym.deformation.row(i)
            template = tree_template(e)
            it = _interpret(ctx.grammar, template, d, rules_off=ctx.off)
            apply_terminals(it.terminals)
            trunk = template.children[0]
            trunk.detach()
            out.append(ctx.internal((e,), d))
            out.append(ctx.terminal((e,), Insert([trunk]), _insert_children, phase=PHASE_TOPOLOGY))
        return out

    @g.rule("tree", GEOM, "none", name="tree.up", priority=1, when=lambda s: s.element.parent is not None)
    def tree_up(sym: Symbol, ctx: Context):
        """A tree edited inside a distribution tells its parent (``D_up``, Eq. 3.11)."""
        return ctx.up(sym)

    @g.rule("tree", GEOM, ("none", "parent"), name="tree.down")
    def tree_down(sym: Symbol, ctx: Context):
        """``(tree, d) -> (tree, d, tree) ⊕ (trunk, d, tree)``: the foot follows d, the trunk gets d (3.4.2.3)."""
        if sym.data is not None and "origin" in sym.data:
            O2 = sym.data["origin"]  # a distribution already placed the feet

            def apply(elements, d):
                for i, e in enumerate(elements):
                    e.params["origin"] = O2[i]

            first = ctx.terminal(sym.elements, sym.deformation, apply)
        else:
            first = ctx.internal(sym.elements, sym.deformation)
        return [first, *ctx.down(sym.elements, sym.deformation)]

    @g.rule("tree", GEOM, "child", name="tree.child")
    def tree_child(sym: Symbol, ctx: Context):
        """The trunk was edited locally: it keeps its foot on the origin and bends as d (Eq. 3.15)."""
        trunk = sym.emitter
        assert trunk is not None
        s, t = (np.asarray(trunk.params[k], dtype=np.float64) for k in ("start", "end"))
        B = bend_matrix(s, t, sym.deformation(t[None])[0], what=f"trunk {trunk.id}")
        return [Symbol((trunk,), Affine(B), (sym.element,), Relation.PARENT)]

    # -- branches ------------------------------------------------------------------------------
    @g.rule("branch", GEOM, "none", name="branch.up")
    def branch_up(sym: Symbol, ctx: Context):
        """``R(branch, d, none): (e, d, S) -> (P(e), d, e)`` (3.4.3.4)."""
        return ctx.up(sym)

    @g.rule("branch", GEOM, "child", name="branch.keep_attached")
    def branch_keep_attached(sym: Symbol, ctx: Context):
        """``R(branch, d, child): (e, d, S) -> (S, B, e)``: B keeps S's start on e's end (Eqs. 3.14, 3.15)."""
        child = sym.emitter
        assert child is not None
        s, t = (np.asarray(child.params[k], dtype=np.float64) for k in ("start", "end"))
        B = bend_matrix(s, t, sym.deformation(t[None])[0], what=f"branch {child.id}")
        return [Symbol((child,), Affine(B), (sym.element,), Relation.PARENT)]

    def _down(sym: Symbol, ctx: Context, guard: bool):
        keep, pers = _persistent_split(sym)
        out: list = []
        if pers:
            els, d = _sub(sym, pers)
            t = _rigid_follow_batch(els, d, "start")
            out.append(ctx.to_self(els, t))
            out += ctx.down(els, t)
        if not keep:
            return out
        els, d = _sub(sym, keep) if pers else (sym.elements, sym.deformation)
        me = ctx.to_self(els, d)
        if sym.data is not None and not pers:
            me.data = sym.data  # the parent level already deformed these endpoints
        out.append(me)
        if guard and d.aligned() is None and not d.is_rigid():
            out += _guarded_children(els, d, ctx)
        else:
            out += ctx.down(els, d)
        return out

    @g.rule("branch", GEOM, "parent", name="branch.no_intersection", priority=1)
    def branch_no_intersection(sym: Symbol, ctx: Context):
        """``(e, d, e) ⊕ (c, d, e)``, but a child that d would push into a sibling only follows rigidly (3.4.4.2)."""
        return _down(sym, ctx, True)

    @g.rule("branch", GEOM, "parent", name="branch.down")
    def branch_down(sym: Symbol, ctx: Context):
        """``R(branch, d, parent): (e, d, S) -> (e, d, e) ⊕_{c in C(e)} (c, d, e)`` (3.4.3.4)."""
        return _down(sym, ctx, False)

    @g.rule("branch", GEOM, "self", name="branch.split_elongated", priority=1)
    def branch_split(sym: Symbol, ctx: Context):
        """``D_internal``; branches the edit stretches past ``split_ratio`` rest lengths split and sprout (Fig. 3.34d)."""
        els = sym.elements
        d = sym.deformation
        if sym.data is not None:
            S, E, S2, E2 = sym.data["S"], sym.data["E"], sym.data["S2"], sym.data["E2"]
        else:
            S, E = _endpoints(els)
            S2, E2 = d(S), d(E)
        L2 = _check_lengths(els, S2, E2)
        rest = np.array([float(e.params.get("rest_length", 0.0)) or np.inf for e in els])
        ratio = float(ctx.option("split_ratio", SPLIT_RATIO))
        if sym.data is not None:
            out: list = [ctx.terminal(els, d, _set_endpoints(S, E, S2, E2, L2, d.kind == "scale"))]
        else:
            out = [ctx.internal(els, d)]
        long = np.flatnonzero(L2 > ratio * rest)
        if long.size:
            out.append(ctx.terminal(tuple(els[i] for i in long), Split(2, {"ratio": ratio}), _apply_split, phase=PHASE_TOPOLOGY))
        return out

    @g.rule("branch", GEOM, "self", name="branch.internal")
    def branch_internal(sym: Symbol, ctx: Context):
        """``R(branch, d, self): D -> D_internal`` (3.4.3.3): the branch stays a cylinder (M = T R S)."""
        S, E = _endpoints(sym.elements)
        _check_lengths(sym.elements, sym.deformation(S), sym.deformation(E))
        return [ctx.internal(sym.elements, sym.deformation)]

    # -- sculpt read as a radius change (Fig. 3.35c) -----------------------------------------
    @g.rule(("tree", "branch"), "sculpt", "none", name="tree.sculpt_as_radius", enabled=False, priority=10)
    def sculpt_as_radius(sym: Symbol, ctx: Context):
        """A sculpt becomes a radius brush: radii grow by ``1 + delta_z / R`` at the brush centre (drag up thickens)."""
        sc = sym.deformation
        assert isinstance(sc, Sculpt)
        amount = float(np.clip(sc.delta[2] / sc.radius, -0.9, 4.0))
        return [Symbol(sym.elements, RadiusChange(sc.center, sc.radius, amount), sym.emitters, sym.relation)]

    # -- radius brush ------------------------------------------------------------------------
    @g.rule("tree", "radius", ("none", "parent"), name="tree.radius_down")
    def tree_radius_down(sym: Symbol, ctx: Context):
        """The brush reaches the trunk and, through it, every branch."""
        return ctx.down(sym.elements, sym.deformation)

    @g.rule("tree", "radius", "child", name="tree.radius_child")
    def tree_radius_child(sym: Symbol, ctx: Context):
        """A trunk edited locally: its subtree is re-thinned from the trunk down."""
        return [Symbol((sym.emitter,), sym.deformation, (sym.element,), Relation.PARENT)]

    @g.rule("branch", "radius", "none", name="branch.radius_up")
    def branch_radius_up(sym: Symbol, ctx: Context):
        """A branch edited locally asks its parent, which bounds its radius (``D_up``)."""
        return ctx.up(sym)

    @g.rule("branch", "radius", "child", name="branch.radius_child")
    def branch_radius_child(sym: Symbol, ctx: Context):
        """The parent sends the brush back down to the edited child, which stays thinner than the parent."""
        return [Symbol((sym.emitter,), sym.deformation, (sym.element,), Relation.PARENT)]

    @g.rule("branch", "radius", "parent", name="branch.radius_down")
    def branch_radius_down(sym: Symbol, ctx: Context):
        """Radius scaled (self), then the brush goes on to the children, each kept thinner than its parent."""
        return [ctx.to_self(sym.elements, sym.deformation), *ctx.down(sym.elements, sym.deformation)]

    @g.rule("branch", "radius", "self", name="branch.radius_internal")
    def branch_radius_internal(sym: Symbol, ctx: Context):
        """``D_internal``: the new radius (clamped to the parent's, top-down)."""
        return [ctx.internal(sym.elements, sym.deformation)]

    from smartshapes.grammars.library.colour import install_colour_rules

    install_colour_rules(g)
    g.naive("branch")(_naive_branch)
    g.naive("tree")(_naive_tree)
    return g


def _insert_children(elements: list[Element], d: Insert) -> None:
    for e in elements:
        for c in d.elements:
            e.add_child(c)


_TRIU: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _triu(k: int) -> tuple[np.ndarray, np.ndarray]:
    got = _TRIU.get(k)
    if got is None:
        got = _TRIU[k] = np.triu_indices(k, 1)
    return got


def _guarded_children(parents: Sequence[Element], d: Deformation, ctx: Context) -> list[Symbol]:
    """Children of ``parents`` get d, except those d would push into a sibling (they follow rigidly)."""
    kids: list[Element] = []
    group: list[int] = []
    for gi, p in enumerate(parents):
        for c in p._children:  # noqa: SLF001
            kids.append(c)
            group.append(gi)
    if not kids:
        return []
    branch_kids = [c.type == "branch" for c in kids]
    if not all(branch_kids):
        return ctx.down(parents, d)
    S0, E0 = _endpoints(kids)
    R = gather_scalar(kids, "radius")
    S1, E1 = d(S0), d(E0)
    # sibling pairs (children of the same parent)
    gi = np.asarray(group)
    starts = np.flatnonzero(np.r_[True, gi[1:] != gi[:-1]])
    ends = np.r_[starts[1:], len(kids)]
    sizes = ends - starts
    ii, jj = [], []
    for k in np.unique(sizes[sizes > 1]).tolist():
        iu, ju = _triu(k)
        sel = starts[sizes == k][:, None]
        ii.append((sel + iu).ravel())
        jj.append((sel + ju).ravel())
    rigid = np.zeros(len(kids), dtype=bool)
    if ii:
        I = np.concatenate(ii)
        J = np.concatenate(jj)

        def trimmed(S, E, idx):
            return S[idx] + TRIM * (E[idx] - S[idx]), E[idx]

        a0, a1 = trimmed(S0, E0, I)
        b0, b1 = trimmed(S0, E0, J)
        before = segment_distance(a0, a1, b0, b1)
        a0, a1 = trimmed(S1, E1, I)
        b0, b1 = trimmed(S1, E1, J)
        after = segment_distance(a0, a1, b0, b1)
        touch = R[I] + R[J]
        hit = (after < touch) & (after < before)
        if hit.any():
            move = np.linalg.norm(E1 - E0, axis=1)
            for i, j in zip(I[hit].tolist(), J[hit].tolist()):
                if not (rigid[i] or rigid[j]):
                    rigid[i if move[i] >= move[j] else j] = True
    free_idx = np.flatnonzero(~rigid)
    out: list[Symbol] = []
    if free_idx.size:
        free = tuple(kids[i] for i in free_idx)
        sym = Symbol(free, d, tuple(c._parent for c in free), Relation.PARENT)  # noqa: SLF001
        sym.data = {"S": S0[free_idx], "E": E0[free_idx], "S2": S1[free_idx], "E2": E1[free_idx]}
        out.append(sym)
    if rigid.any():
        idx = np.flatnonzero(rigid)
        stuck = tuple(kids[i] for i in idx)
        out.append(Symbol(stuck, Translate(S1[idx] - S0[idx]), tuple(c._parent for c in stuck), Relation.PARENT))  # noqa: SLF001
    return out


# --- naive deformation (thesis Fig. 3.4) ----------------------------------------------------------
def _naive_branch(elements: list[Element], d: Deformation) -> None:
    """Each branch's own cylinder mesh deformed vertex by vertex (no longer a cylinder under a sculpt)."""
    if d.geometric:
        S, E = _endpoints(elements)
        R = gather_scalar(elements, "radius")
        V = branch_vertices(S, E, R)
        for i, e in enumerate(elements):
            if "vertices" in e.params:
                V[i] = np.asarray(e.params["vertices"], dtype=np.float64).reshape(V[i].shape)
        flat = V.reshape(-1, 3)
        moved = d(flat).reshape(V.shape)
        S2, E2 = d(S), d(E)
        for i, e in enumerate(elements):
            e.params["vertices"] = moved[i]
            e.params["start"] = S2[i]
            e.params["end"] = E2[i]
    elif isinstance(d, RadiusChange):
        S, E = _endpoints(elements)
        f = d.factor(0.5 * (S + E))
        for i, e in enumerate(elements):
            e.params["radius"] = float(e.params["radius"]) * float(f[i])


def _naive_tree(elements: list[Element], d: Deformation) -> None:
    from smartshapes.grammars.deformations import Colour

    if d.geometric:
        O = d(gather(elements, "origin"))
        for i, e in enumerate(elements):
            e.params["origin"] = O[i]
    elif isinstance(d, Colour):
        C = np.array([_crown_centre(e) for e in elements])
        for name in ("foliage", "bark"):
            cols = np.array([np.asarray(e.params.get(name, FOLIAGE if name == "foliage" else BARK), dtype=np.float64) for e in elements])
            new = d.blend(cols, C)
            for i, e in enumerate(elements):
                e.params[name] = new[i]


# --- coherency ------------------------------------------------------------------------------------
TREE_GRAMMAR_CHECKS = TREE_CHECKS.merge(CoherencyChecks())
"""Tree coherency: the foundation's :data:`TREE_CHECKS` plus cylindricity and elongation."""


@TREE_GRAMMAR_CHECKS.internal("branch", name="branch.cylindrical", tolerance=1e-6, unit="m")
def cylindrical(e: Element) -> float:
    """How far the branch's own mesh (when it has one) is from the cylinder (start, end, radius)."""
    V = e.params.get("vertices")
    if V is None:
        return 0.0
    try:
        V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
        s = np.asarray(e.params["start"], dtype=np.float64)
        t = np.asarray(e.params["end"], dtype=np.float64)
        r = float(e.params["radius"])
    except (KeyError, TypeError, ValueError):
        return float("inf")
    n = len(V) - 2
    if n < 6 or n % 2:
        return float("inf")
    sides = n // 2
    a = t - s
    L = float(np.linalg.norm(a))
    if not L > 0:
        return float("inf")
    u = a / L
    ring = V[:n] - s
    along = ring @ u
    radial = np.linalg.norm(ring - along[:, None] * u, axis=1)
    want_along = np.r_[np.zeros(sides), np.full(sides, L)]
    caps = np.linalg.norm(V[n:] - np.stack([s, t]), axis=1)
    return float(max(np.abs(radial - r).max(), np.abs(along - want_along).max(), caps.max()))


@TREE_GRAMMAR_CHECKS.internal("branch", name="branch.not_elongated", tolerance=1e-9, unit="m")
def not_elongated(e: Element) -> float:
    """How much longer than ``split_ratio`` times its rest length the branch is (3.4.4.2)."""
    rest = e.params.get("rest_length")
    if rest is None:
        return 0.0
    try:
        L = float(np.linalg.norm(np.asarray(e.params["end"], dtype=np.float64) - np.asarray(e.params["start"], dtype=np.float64)))
    except (KeyError, TypeError, ValueError):
        return float("inf")
    return max(0.0, L - SPLIT_RATIO * float(rest))


# --- object builders ------------------------------------------------------------------------------
def _crown_centre(e: Element) -> np.ndarray:
    o = np.asarray(e.params.get("origin", np.zeros(3)), dtype=np.float64)
    h = float(e.params.get("height", 0.0))
    if h <= 0:
        ends = [np.asarray(b.params["end"], dtype=np.float64) for b in e.descendants() if b.type == "branch"]
        if ends:
            return np.mean(ends, axis=0)
    return o + np.array([0.0, 0.0, 0.7 * h])


def _tree_anchor(e: Element) -> np.ndarray:
    return _crown_centre(e)


def _prepare(tree: Element, *, foliage=FOLIAGE) -> Element:
    tree.params.setdefault("bark", BARK.copy())
    tree.params.setdefault("foliage", np.asarray(foliage, dtype=np.float64).copy())
    for b in tree.descendants():
        if b.type == "branch" and "rest_length" not in b.params:
            b.params["rest_length"] = float(np.linalg.norm(np.asarray(b.params["end"]) - np.asarray(b.params["start"])))
    return tree


def grammar_tree(*, seed: int = 0, depth: int = 4, branching: int = 3, origin=(0.0, 0.0, 0.0), id_prefix: str = "tree", foliage=FOLIAGE, **kwargs) -> Element:
    """An L-system tree (:func:`~smartshapes.examples.tree.lsystem_tree`) ready for the tree grammar.

    Adds ``bark`` / ``foliage`` colours to the root and ``rest_length`` to every branch.
    """
    return _prepare(lsystem_tree(seed=seed, depth=depth, branching=branching, origin=origin, id_prefix=id_prefix, **kwargs), foliage=foliage)


def tree_of_size(n: int, *, seed: int = 0, branching: int = 3, origin=(0.0, 0.0, 0.0), id_prefix: str = "tree") -> Element:
    """The smallest full L-system tree with at least ``n`` branches (``branching`` children each)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise BadInput(f"tree size must be an integer >= 1 (branches), got {n!r}")
    depth, total = 0, 1
    while total < n:
        depth += 1
        total += branching**depth
    return grammar_tree(seed=seed, depth=depth, branching=branching, origin=origin, id_prefix=id_prefix)


def tree_template(tree: Element) -> Element:
    """The branches of a lightweight forest tree (``origin``, ``height``, ``seed``) as a full tree.

    Deterministic in those parameters; ids are ``"<tree id>.b<k>"``.
    """
    o = np.asarray(tree.params["origin"], dtype=np.float64)
    h = float(tree.params.get("height", 4.0))
    seed = int(tree.params.get("seed", 0))
    t = lsystem_tree(seed=seed, depth=2, branching=3, trunk_length=h / 2.3, trunk_radius=0.035 * h, origin=o, id_prefix=tree.id)
    t.params.update({k: v for k, v in tree.params.items() if k not in ("origin",)})
    return _prepare(t)


def tree_grammar() -> Grammar:
    """The tree grammar of thesis 3.4.2.3-3.4.4.2 (see the module docstring)."""
    g = Grammar("tree", doc="L-system trees: branches stay cylinders attached at their parent's end, thinner than it, "
                "never pushed into a sibling; elongated branches split and sprout; sculpts can be read as radius changes; "
                "paint recolours foliage only.")
    return install_tree_rules(g)
