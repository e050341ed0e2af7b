"""Colour painting with a deformation grammar (thesis 3.4.4.5, Fig. 3.40).

"Deformation grammars are not limited to geometrical transformation interpretation": a paint
stroke (:class:`~smartshapes.grammars.deformations.Colour`) is a deformation of the elements'
colour parameters, and the rules decide what it means: on trees it recolours the **foliage
only**, never the bark ("The change of color is interpreted by the rule such that only the
foliage is affected, not the trunk"). Painting a branch paints the foliage of its tree (the
stroke climbs the hierarchy with ``D_up`` until the tree); painting a forest paints the trees
under the brush, all at once (one batched symbol); houses and birds ignore paint. A persistent
tree reached from above keeps its colours.

Checks (:data:`COLOUR_CHECKS`): ``tree.bark_colour`` (the bark keeps the species colour
:data:`~smartshapes.objects.colours.BARK`), ``tree.foliage_colour`` (a valid RGB).
The naive stroke paints every colour under the brush, bark included.
"""

from __future__ import annotations

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.grammars.deformations import Colour
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import Symbol
from smartshapes.objects.colours import BARK, FOLIAGE

__all__ = ["install_colour_rules", "colour_grammar", "COLOUR_CHECKS", "crown_centres"]

COLOUR_CHECKS = CoherencyChecks()


@COLOUR_CHECKS.internal("tree", name="tree.bark_colour", tolerance=1e-9, unit="")
def bark_colour(e: Element) -> float:
    """Largest difference between the tree's bark colour and the species bark colour."""

    b = e.params.get("bark")
    if b is None:
        return 0.0
    try:
        return float(np.abs(np.asarray(b, dtype=np.float64) - BARK).max())
    except (TypeError, ValueError):
        return float("inf")


@COLOUR_CHECKS.internal("tree", name="tree.foliage_colour", tolerance=1e-9, unit="")
def foliage_colour(e: Element) -> float:
    """How far the foliage colour is outside the RGB cube [0, 1]^3."""
    f = e.params.get("foliage")
    if f is None:
        return 0.0
    try:
        a = np.asarray(f, dtype=np.float64)
    except (TypeError, ValueError):
        return float("inf")
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        return float("inf")
    return float(max(0.0, -a.min(), a.max() - 1.0))


def crown_centres(trees: list[Element]) -> np.ndarray:
    """(n, 3) centre of each tree's foliage: 0.7 of the height above a lightweight tree's origin, or the mean of its branch ends."""
    O = np.array([e.params["origin"] for e in trees], dtype=np.float64).reshape(len(trees), 3)
    H = np.array([float(e.params.get("height", 0.0)) for e in trees])
    C = O.copy()
    C[:, 2] += 0.7 * H
    for i, e in enumerate(trees):
        if e._children:  # noqa: SLF001
            ends = [b.params["end"] for b in e.descendants() if b.type == "branch"]
            if ends:
                C[i] = np.mean(np.asarray(ends, dtype=np.float64), axis=0)
    return C


def _apply_foliage(elements: list[Element], d: Colour) -> None:
    """``D_internal`` of a paint stroke on trees: foliage blended at the crown, bark untouched."""

    F = np.array([np.asarray(e.params.get("foliage", FOLIAGE), dtype=np.float64) for e in elements])
    new = np.clip(d.blend(F, crown_centres(elements)), 0.0, 1.0)
    for i, e in enumerate(elements):
        e.params["foliage"] = new[i]


# --- rules ------------------------------------------------------------------------------------
def paint_foliage(sym: Symbol, ctx: Context) -> list:
    """A stroke on a tree recolours its foliage only (3.4.4.5); persistent trees reached from above keep theirs."""
    els = [e for e in sym.elements if not (e.persistent and sym.relation is Relation.PARENT)]
    return [ctx.internal(els, sym.deformation)] if els else []


def paint_up(sym: Symbol, ctx: Context) -> list:
    """A stroke on a branch climbs to its tree (``D_up``): the bark never changes."""
    return ctx.up(sym)


def paint_ignore(sym: Symbol, ctx: Context) -> list:
    """Branches (bark) are never painted."""
    return []


def ignored(sym: Symbol, ctx: Context) -> list:
    """``D' = ∅``: the element ignores this kind of deformation (``<type>.paint_ignore``, ``<type>.radius_ignore``)."""
    return []


#: paint rules of trees and branches, registered once by :func:`install_colour_rules`
TREE_PAINT_RULES = (
    RuleSpec("tree.paint_foliage", "tree", "color", ("none", "parent", "child"), paint_foliage),
    RuleSpec("branch.paint_up", "branch", "color", ("none", "child"), paint_up),
    RuleSpec("branch.paint_ignore", "branch", "color", ("parent", "self"), paint_ignore),
)


def forest_paint(sym: Symbol, ctx: Context) -> list:
    """A stroke on a forest reaches the trees under the brush, as one batch."""
    d = sym.deformation
    assert isinstance(d, Colour)
    kids = [c for f in sym.elements for c in f._children if c.type == "tree"]  # noqa: SLF001
    if not kids:
        return []
    lo, hi = d.support()
    C = crown_centres(kids)
    near = np.flatnonzero(np.all((C >= lo - 1e-9) & (C <= hi + 1e-9), axis=1))
    if not near.size:
        return []
    hit = tuple(kids[i] for i in near)
    return [Symbol(hit, d, tuple(c.parent for c in hit), Relation.PARENT)]


def forest_paint_child(sym: Symbol, ctx: Context) -> list:
    """A stroke on one tree of a forest stays on that tree."""
    return []


#: paint rules of a forest (``install_colour_rules(g, forest=True)``)
FOREST_PAINT_RULES = (
    RuleSpec("forest.paint", "forest", "color", ("none", "parent"), forest_paint),
    RuleSpec("forest.paint_child", "forest", "color", "child", forest_paint_child),
)


def forest_radius(sym: Symbol, ctx: Context) -> list:
    """A radius brush on a forest reaches the trees that have grown branches, under the brush."""
    d = sym.deformation
    kids = [c for f in sym.elements for c in f._children if c.type == "tree" and c._children]  # noqa: SLF001
    if not kids:
        return []
    lo, hi = d.support()  # type: ignore[misc]
    C = crown_centres(kids)
    near = [kids[i] for i in np.flatnonzero(np.all((C >= lo - 1e-9) & (C <= hi + 1e-9), axis=1))]
    return [Symbol(tuple(near), d, tuple(c.parent for c in near), Relation.PARENT)] if near else []


def forest_radius_child(sym: Symbol, ctx: Context) -> list:
    """A radius brush on one tree stays on that tree."""
    return []


#: radius-brush rules of a forest (``install_colour_rules(g, forest=True)``)
FOREST_RADIUS_RULES = (
    RuleSpec("forest.radius", "forest", "radius", ("none", "parent"), forest_radius),
    RuleSpec("forest.radius_child", "forest", "radius", "child", forest_radius_child),
)


def install_colour_rules(g: Grammar, *, forest: bool = False, ignore: tuple[str, ...] = ()) -> Grammar:
    """Add the paint rules for trees (and forests, and ``ignore``-d types) to ``g``; returns ``g``."""
    if "tree.paint_foliage" not in g.rule_names():
        g.checks = g.checks.merge(COLOUR_CHECKS)
        g.internal("tree", "color")(_apply_foliage)  # type: ignore[arg-type]

        g.add_rules(TREE_PAINT_RULES)

    if forest and "forest.paint" not in g.rule_names():
        g.add_rules(FOREST_PAINT_RULES)

    for t in ignore:
        for kind, what in (("color", "paint strokes"), ("radius", "radius brushes")):
            name = f"{t}.{'paint' if kind == 'color' else 'radius'}_ignore"
            if name not in g.rule_names():
                g.add_rules([RuleSpec(name, t, kind, "any", ignored, doc=f"{t} elements ignore {what}")])
    if forest and "forest.radius" not in g.rule_names():
        g.add_rules(FOREST_RADIUS_RULES)

    return g


def colour_grammar() -> Grammar:
    """The painting grammar: trees and forests (forest + tree rules, with the paint rules)."""
    from smartshapes.grammars.library.forest import forest_grammar

    g = forest_grammar()
    g.name = "colour"
    g.doc = "Paint strokes on trees and forests recolour foliage only (thesis 3.4.4.5, Fig. 3.40)."
    return g
