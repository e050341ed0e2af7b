"""Moved to :mod:`smartshapes.grammars.library.generators` (the forest's crowns are untangled by the
tree grammar), :mod:`smartshapes.objects.lattice` (the point layouts) and
:mod:`smartshapes.objects.colours`; re-exported here for the callers of ``smartshapes.examples.forest``."""

from smartshapes.grammars.library.generators import forest, forest_from_points
from smartshapes.objects.colours import TREE_FOLIAGE
from smartshapes.objects.lattice import hex_points, rectangle_boundary, square_boundary

__all__ = ["hex_points", "square_boundary", "rectangle_boundary", "forest", "forest_from_points", "TREE_FOLIAGE"]
