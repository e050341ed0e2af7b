"""Moved to :mod:`smartshapes.grammars.library.generators`; re-exported here for the callers of
``smartshapes.examples.scene``."""

from smartshapes.grammars.library.generators import scene

__all__ = ["scene"]
