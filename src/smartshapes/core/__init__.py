"""Shared foundations of every smartshapes tool (thesis 3.1: complex objects and coherency).

Light to import: ``Element``, the coherency protocol, ``Heightmap`` and the transforms are here;
the mesh operators (``smartshapes.core.mesh``), morphology, spatial indices and file I/O are
submodules imported on use, so that ``import smartshapes.core`` does not pull trimesh or numba.
The names below load on first access (so that ``import smartshapes``, which sets up
:mod:`smartshapes.core.runtime`, and ``smartshapes --help`` do not import numpy either).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from smartshapes.core.coherency import Check, CoherencyChecks, Violation
    from smartshapes.core.element import Element, Relation, relation
    from smartshapes.core.heightmap import Heightmap

__all__ = ["Element", "Relation", "relation", "CoherencyChecks", "Check", "Violation", "Heightmap"]

_LAZY = {
    "Check": "smartshapes.core.coherency",
    "CoherencyChecks": "smartshapes.core.coherency",
    "Violation": "smartshapes.core.coherency",
    "Element": "smartshapes.core.element",
    "Relation": "smartshapes.core.element",
    "relation": "smartshapes.core.element",
    "Heightmap": "smartshapes.core.heightmap",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
