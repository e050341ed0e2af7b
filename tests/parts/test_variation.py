"""vary(): distinct, valid, ranked variations in each mode; validators; user control; determinism."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.examples.assemblies import ball_track, castle
from smartshapes.parts.shape_graph import ShapeGraph, check
from smartshapes.parts.validators import entry_exit, no_collision
from smartshapes.parts.variation import IsomorphismIndex, vary


@pytest.fixture(scope="module")
def tracks():
    return ball_track(0), ball_track(1)


@pytest.mark.parametrize("mode", ["cross", "in", "structural"])
def test_each_mode_gives_distinct_valid_variations_ranked_by_distortion(tracks, mode):
    a, b = tracks
    rep = vary(a, None if mode == "in" else b, mode=mode, count=5, q=1, validators=("connected", "entry-exit"), max_cuts_per_pair=60)
    vs = rep.variations
    assert len(vs) >= 3, rep.counts
    idx = IsomorphismIndex()
    idx.add(a.graph)
    idx.add(b.graph)
    for v in vs:
        assert check(v.assembly.graph, rep.rules) == []
        assert entry_exit(v.assembly) == [] and v.assembly.graph.n_components() == 1
        assert idx.add(v.assembly.graph), "a duplicate was returned"
    scores = [v.distortion for v in vs]
    assert scores == sorted(scores)


def test_the_same_seed_gives_the_same_variations_and_another_seed_may_differ(tracks):
    a, b = tracks
    r1 = vary(a, b, mode="cross", count=4, seed=3, max_cuts_per_pair=40)
    r2 = vary(a, b, mode="cross", count=4, seed=3, max_cuts_per_pair=40)
    assert [v.assembly.graph.ids for v in r1.variations] == [v.assembly.graph.ids for v in r2.variations]
    assert all(np.array_equal(x.assembly.vertices[0], y.assembly.vertices[0]) for x, y in zip(r1.variations, r2.variations))


def test_keep_change_and_the_distortion_threshold_constrain_the_results(tracks):
    a, b = tracks
    keep = [i for i, t in zip(a.graph.ids, a.graph.types) if t == "Support"][:3]
    rep = vary(a, b, mode="cross", count=4, keep=keep, max_cuts_per_pair=60)
    for v in rep.variations:
        assert set(keep) <= set(v.assembly.graph.ids)
    change = [i for i, t in zip(a.graph.ids, a.graph.types) if t == "Curve"]
    rep = vary(a, b, mode="cross", count=3, change=change, max_cuts_per_pair=200)
    assert rep.variations and all(set(change) & set(v.swap.removed) for v in rep.variations)
    rep = vary(a, b, mode="cross", count=10, max_distortion=0.05, max_cuts_per_pair=60)
    assert all(v.distortion <= 0.05 for v in rep.variations) and rep.counts["too_distorted"] > 0
    with pytest.raises(BadInput, match="not in"):
        vary(a, b, keep=["nope"])
    with pytest.raises(BadInput, match="needs two assemblies"):
        vary(a, mode="cross")


def test_global_validators_catch_what_the_local_rules_cannot(tracks):
    a, _ = tracks
    g = a.graph
    assert entry_exit(a) == []
    # cut the track between two segments: every local rule still holds for this swap-like edit, the path is gone
    track_edges = [k for k, (x, y) in enumerate(g.edges.tolist()) if g.types[x] in ("Track", "Curve") and g.types[y] in ("Track", "Curve")]
    broken = a.copy()
    broken.graph = ShapeGraph(g.ids, g.types, g.bboxes, np.delete(g.edges, track_edges[0], axis=0), name="broken")
    assert entry_exit(broken) and "does not reach" in entry_exit(broken)[0]
    c = castle(0)
    moved = c.copy()
    k = moved.graph.types.index("Keep")
    moved.vertices[k] = moved.vertices[k] + (moved.vertices[moved.graph.types.index("Tower")].mean(axis=0) - moved.vertices[k].mean(axis=0))
    assert no_collision(moved) and not no_collision(c)
