"""Moved to :mod:`smartshapes.grammars.library.generators` (a house is laid out by the house grammar's
builder); re-exported here for the callers of ``smartshapes.examples.house``."""

from smartshapes.grammars.library.generators import house, village

__all__ = ["house", "village"]
