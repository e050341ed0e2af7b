"""Shared foundations of every smartshapes tool (thesis 3.1: complex objects and coherency).

Light to import: ``Element``, the coherency protocol, ``Heightmap`` and the transforms are here;
the mesh operators (``smartshapes.core.mesh``), morphology, spatial indices and file I/O are
submodules imported on use, so that ``import smartshapes.core`` does not pull trimesh or numba.
"""

from smartshapes.core.coherency import Check, CoherencyChecks, Violation
from smartshapes.core.element import Element, Relation, relation
from smartshapes.core.heightmap import Heightmap

__all__ = ["Element", "Relation", "relation", "CoherencyChecks", "Check", "Violation", "Heightmap"]
