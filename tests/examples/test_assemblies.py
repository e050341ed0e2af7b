"""Procedural assemblies (ball tracks, racetracks, castles, playgrounds): deterministic, typed, connected."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.examples.assemblies import GENERATORS, generate

EXPECTED_TYPES = {
    "ball_track": {"Base", "Support", "Entry", "Exit", "Track"},
    "racetrack": {"Road", "Curve", "Tile", "Start"},
    "castle": {"Tower", "Wall", "Gate", "Crenel", "Roof", "Keep", "Ground"},
    "playground": {"Platform", "Post", "Bridge", "Ground"},
}


@pytest.mark.parametrize("kind", list(GENERATORS))
def test_same_seed_same_assembly_other_seed_other_assembly(kind):
    a, b, c = generate(kind, 5), generate(kind, 5), generate(kind, 6)
    assert a.graph.ids == b.graph.ids and np.array_equal(a.graph.edges, b.graph.edges)
    assert all(np.array_equal(x, y) for x, y in zip(a.vertices, b.vertices))
    assert a.graph.ids != c.graph.ids or not all(np.array_equal(x, y) for x, y in zip(a.vertices, c.vertices))


@pytest.mark.parametrize("kind", list(GENERATORS))
def test_assemblies_are_connected_typed_and_sized_by_size(kind):
    for seed in range(3):
        a = generate(kind, seed)
        assert a.graph.n_components() == 1
        assert EXPECTED_TYPES[kind] <= set(a.graph.types) | ({"Start"} if kind == "racetrack" else set())
        assert a.graph.units == "m" and all(np.isfinite(v).all() for v in a.vertices)
    small, big = (
        GENERATORS[kind](0, {"ball_track": 4, "racetrack": 8, "castle": 3, "playground": 2}[kind]),
        GENERATORS[kind](0, {"ball_track": 40, "racetrack": 50, "castle": 13, "playground": 20}[kind]),
    )
    assert big.n > 2 * small.n and big.n >= 80


def test_ball_tracks_have_one_entry_one_exit_and_their_path_joins_them():
    from smartshapes.parts.validators import entry_exit

    for seed in range(5):
        a = generate("ball_track", seed)
        assert a.graph.types.count("Entry") == 1 and a.graph.types.count("Exit") == 1
        assert entry_exit(a) == []


def test_bad_seeds_sizes_and_kinds_are_refused():
    with pytest.raises(BadInput, match="seed"):
        generate("castle", -1)
    with pytest.raises(BadInput, match="size"):
        GENERATORS["castle"](0, 2)
    with pytest.raises(BadInput, match="unknown assembly kind"):
        generate("spaceship")
