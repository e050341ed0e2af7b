"""Fixtures of the waterfall tests (scenes themselves live in waterfall_scenes.py)."""

from __future__ import annotations

import pytest

from shared_data import require_shared
from smartshapes.core.io import load_heightmap
from smartshapes.waterfalls.grid import metric_terrain
from waterfalls.waterfall_scenes import DEMS, valley_scene


@pytest.fixture(scope="session")
def dem():
    """``dem("hugo")`` -> metric TerrainGrid of a shared real DEM (skips / fails when missing)."""
    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = metric_terrain(load_heightmap(require_shared("terrain", DEMS[name])))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def valley():
    return valley_scene()


@pytest.fixture(scope="session")
def valley_result(valley):
    from smartshapes.waterfalls.pipeline import build_scene

    T, net = valley
    return build_scene(net, T)
