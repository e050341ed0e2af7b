"""Moved to :mod:`smartshapes.core.noise` (the waterfall tool uses it too); re-exported here for
the callers of ``smartshapes.examples.noise``."""

from smartshapes.core.noise import fbm2, perlin1, perlin2, ridged2

__all__ = ["perlin1", "perlin2", "fbm2", "ridged2"]
