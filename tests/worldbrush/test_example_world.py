"""The procedural example world (village, forest, rocks along a river) the demo and the editor use."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.examples.world import village_world
from smartshapes.worldbrush import pipette, rect_zone, segment_distances


def test_the_example_world_is_deterministic_and_has_each_kind_of_distribution():
    a, b = village_world(3), village_world(3)
    assert a.same_as(b) and not a.same_as(village_world(4))
    assert a.types == ["house", "tree", "rock"] and a.graph_types() == ["river", "road"] and "elevation" in a.maps
    c = pipette(a, rect_zone(*[a.extent[i] for i in (0, 2, 1, 3)]), "all")
    sig = c.significance()
    assert sig["pcf:house:house"] > 3 and sig["pcf:tree:tree"] > 3  # regular houses, clustered trees
    assert sig["gcf:rock:river"] > 3  # rocks follow the river
    H = a.points("house")
    d = np.sqrt(((H[:, None] - H[None]) ** 2).sum(-1)) + np.eye(len(H)) * 1e9
    assert d.min() >= 9.0
    assert np.median(segment_distances(a.points("rock"), a.segments("river"))) < np.median(segment_distances(a.points("tree"), a.segments("river")))


def test_bad_arguments_are_refused():
    with pytest.raises(BadInput, match="seed"):
        village_world(-1)
    with pytest.raises(BadInput, match="40 x 40"):
        village_world(0, size=(10, 10))
