"""Moved to :mod:`smartshapes.objects.house` (``house``) and :mod:`smartshapes.grammars.library.generators`
(``village``, whose spacing the distribution statistics learn); re-exported here for the callers of
``smartshapes.examples.house``."""

from smartshapes.grammars.library.generators import village
from smartshapes.objects.house import house

__all__ = ["house", "village"]
