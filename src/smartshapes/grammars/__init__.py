"""Deformation grammars: sculpt hierarchical objects that stay coherent (thesis 3.4; Vimont et al., CGF 2017).

A *deformation grammar* interprets a user's deformation of a complex object
(:class:`~smartshapes.core.element.Element` hierarchy) as a set of element deformations that
keep the object coherent. The pieces:

* :mod:`~smartshapes.grammars.deformations`: deformation types with a type tag (sculpt, affine,
  translate, scale, radius, colour; split, merge, insert, delete), user-extensible;
* :mod:`~smartshapes.grammars.symbols`: symbols ``(element, deformation, emitter)`` (Eq. 3.9)
  and terminal symbols;
* :mod:`~smartshapes.grammars.rules`: :class:`Grammar` with rules keyed by
  ``(element type, deformation type, relation of the emitter)`` (Eq. 3.10);
* :mod:`~smartshapes.grammars.interpreter`: the rewriting loop (with loop detection) and
  :func:`deform` / :func:`naive_deform`;
* :mod:`~smartshapes.grammars.faithfulness`, :mod:`~smartshapes.grammars.persistence`,
  :mod:`~smartshapes.grammars.session` (exact undo/redo), :mod:`~smartshapes.grammars.storage`;
* :mod:`~smartshapes.grammars.library`: tree, house, forest, houses, flock, colour, scene.

>>> from smartshapes.grammars import deform, get_grammar, Sculpt
>>> from smartshapes.grammars.library.tree import grammar_tree
>>> tree = grammar_tree(seed=3, depth=3)
>>> g = get_grammar("tree")
>>> out = deform(g, tree, Sculpt(center=[0, 0, 4], delta=[1.0, 0, 0], radius=3.0))
>>> g.checks.is_coherent(out.root)
True
"""

from smartshapes.grammars.deformations import (
    Affine,
    Colour,
    Deformation,
    Delete,
    Insert,
    Merge,
    Offset,
    RadiusChange,
    Scale,
    Sculpt,
    Split,
    Translate,
    deformation_from_dict,
    deformation_types,
    falloff,
    register_deformation,
)
from smartshapes.grammars.faithfulness import Faithfulness
from smartshapes.grammars.interpreter import EditResult, Interpretation, RuleCycle, apply_terminals, deform, interpret, naive_deform
from smartshapes.grammars.library import GRAMMARS, get_grammar, grammar_for
from smartshapes.grammars.persistence import rigid_follow, set_persistent
from smartshapes.grammars.rules import Context, Grammar, Rule, RuleSpec
from smartshapes.grammars.session import EditRecord, EditSession
from smartshapes.grammars.storage import load_object, save_object
from smartshapes.grammars.symbols import Symbol, Terminal

__all__ = [
    "Grammar",
    "Rule",
    "RuleSpec",
    "Context",
    "Symbol",
    "Terminal",
    "Deformation",
    "Sculpt",
    "Affine",
    "Translate",
    "Scale",
    "RadiusChange",
    "Colour",
    "Offset",
    "Split",
    "Merge",
    "Insert",
    "Delete",
    "falloff",
    "register_deformation",
    "deformation_types",
    "deformation_from_dict",
    "interpret",
    "apply_terminals",
    "deform",
    "naive_deform",
    "Interpretation",
    "EditResult",
    "RuleCycle",
    "Faithfulness",
    "EditSession",
    "EditRecord",
    "set_persistent",
    "rigid_follow",
    "load_object",
    "save_object",
    "GRAMMARS",
    "get_grammar",
    "grammar_for",
]
