"""Shared foundations of every smartshapes tool (thesis 3.1: complex objects and coherency).

Light to import: ``Element``, the coherency protocol, ``Heightmap`` and the transforms are here;
the mesh operators (``smartshapes.core.mesh``), morphology, spatial indices and file I/O are
submodules imported on use, so that ``import smartshapes.core`` does not pull trimesh or numba.
The names below load on first access (so that ``import smartshapes``, which sets up
:mod:`smartshapes.core.runtime`, and ``smartshapes --help`` do not import numpy either).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from smartshapes.core.lazy import lazy_package

if TYPE_CHECKING:
    from smartshapes.core.coherency import Check, CoherencyChecks, Violation
    from smartshapes.core.element import Element, Relation, relation
    from smartshapes.core.heightmap import Heightmap

__all__ = ["Element", "Relation", "relation", "CoherencyChecks", "Check", "Violation", "Heightmap"]

_LAZY = {
    "Check": "coherency",
    "CoherencyChecks": "coherency",
    "Violation": "coherency",
    "Element": "element",
    "Relation": "element",
    "relation": "element",
    "Heightmap": "heightmap",
}


__getattr__, __dir__ = lazy_package(__name__, _LAZY, globals())
