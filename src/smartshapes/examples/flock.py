"""Moved to :mod:`smartshapes.objects.flock`; re-exported here for the callers of ``smartshapes.examples.flock``."""

from smartshapes.objects.colours import BIRD_COLOUR
from smartshapes.objects.flock import flock

__all__ = ["flock", "BIRD_COLOUR"]
