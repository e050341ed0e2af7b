"""Moved to :mod:`smartshapes.objects.tree` (the tree is an object the grammars stand on); re-exported
here for the callers of ``smartshapes.examples.tree``."""

from smartshapes.objects.tree import (
    MIN_BRANCH_LENGTH,
    MIN_BRANCH_RADIUS,
    TREE_CHECKS,
    branch_arrays,
    derive,
    interpret,
    lsystem_tree,
    tree_mesh,
    tree_preview_png,
)

__all__ = [
    "lsystem_tree",
    "derive",
    "interpret",
    "TREE_CHECKS",
    "MIN_BRANCH_LENGTH",
    "MIN_BRANCH_RADIUS",
    "branch_arrays",
    "tree_mesh",
    "tree_preview_png",
]
