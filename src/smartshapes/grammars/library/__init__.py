"""The grammar library: tree, house, forest, houses, flock, colour and scene grammars (thesis 3.4.4).

:func:`get_grammar` builds a fresh grammar by name (each call returns a new object, so switching
rules on or off in one never affects another); :data:`GRAMMARS` lists the names with one line
each. A technical artist extends the library by building a :class:`~smartshapes.grammars.Grammar`
the same way these modules do (declare types, register appliers and rules, add checks), or by
calling :meth:`Grammar.include` on one of them and adding rules.
"""

from __future__ import annotations

import importlib

from smartshapes.errors import BadInput

__all__ = ["GRAMMARS", "get_grammar", "grammar_for", "checks_for"]

#: name -> (module, factory, one-line description)
GRAMMARS: dict[str, tuple[str, str, str]] = {
    "tree": ("tree", "tree_grammar", "L-system trees: cylinders attached at their parent's end; splits, no crossings, radius brush (3.4.2-3.4.4.2)"),
    "house": ("house", "house_grammar", "houses of floors, walls, windows and a roof: orthogonal walls, bounded floors (3.4.4.3)"),
    "forest": ("forest", "forest_grammar", "2D distributions of trees kept quasi-uniform by tree insertion and merging (3.4.4.4)"),
    "houses": ("houses", "houses_grammar", "villages: houses merge into larger ones and split, keeping the total floor area (3.4.4.4)"),
    "flock": ("flock", "flock_grammar", "3D flocks of birds merged on contact, never interpenetrating (3.4.4.4)"),
    "colour": ("colour", "colour_grammar", "paint strokes on trees and forests recolour foliage only (3.4.4.5)"),
    "scene": ("scene", "scene_grammar", "trees, houses and a flock under one root; one gesture deforms all (3.4.4.6)"),
}

#: root element type -> grammar name, for objects whose grammar is not given
ROOT_GRAMMAR = {"tree": "tree", "house": "house", "forest": "forest", "village": "houses", "flock": "flock", "scene": "scene"}


def get_grammar(name: str):
    """A fresh library grammar by name (see :data:`GRAMMARS`)."""
    if name == "color":
        name = "colour"
    if name not in GRAMMARS:
        raise BadInput(f"unknown grammar {name!r}; the library has: {', '.join(GRAMMARS)}")
    mod, fn, _ = GRAMMARS[name]
    return getattr(importlib.import_module(f"smartshapes.grammars.library.{mod}"), fn)()


def grammar_for(root) -> str:
    """The library grammar name made for an object, from its root type."""
    name = ROOT_GRAMMAR.get(root.type)
    if name is None:
        raise BadInput(f"no library grammar is made for a {root.type!r} root; give --grammar (one of {', '.join(GRAMMARS)})")
    return name


def checks_for(root):
    """The coherency checks of the library grammar made for ``root`` (``smartshapes info`` on an element file)."""
    return get_grammar(grammar_for(root)).checks
