"""The world model (thesis 3.3.1.1) and its zones."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.errors import BadInput
from smartshapes.worldbrush import Graph, World, disc_zone, polygon_zone, rect_zone
from smartshapes.worldbrush.zones import parse_points, parse_rect


def small_world():
    return World(
        (0, 10, 0, 5), ["house", "tree"], [[1, 1], [2, 2], [3, 3]], [0, 1, 1], radius=[0.5, np.nan, 0.2], graphs=[Graph("river", [[0, 0], [10, 5]])]
    )


def test_elements_are_arrays_per_type_with_stable_ids():
    w = small_world()
    assert w.counts() == {"house": 1, "tree": 2} and w.points("tree").tolist() == [[2, 2], [3, 3]]
    assert w.ids.tolist() == [0, 1, 2] and w.next_id == 3
    w2 = w.added([[4, 4]], w.type_index("house"))
    assert w2.ids.tolist() == [0, 1, 2, 3] and len(w) == 3  # a new world; the old one is unchanged
    w3 = w2.subset(w2.kind == 1).added([[5, 5]], 0)
    assert w3.ids.tolist() == [1, 2, 4]  # removed ids are never reused


def test_type_order_is_user_settable_and_keeps_every_element():
    w = small_world().reorder_types(["tree", "house"])
    assert w.types == ["tree", "house"] and w.counts() == {"tree": 2, "house": 1}
    assert w.points("house").tolist() == [[1, 1]]
    with pytest.raises(BadInput, match="missing"):
        small_world().reorder_types(["tree"])


def test_invalid_worlds_are_refused_with_the_reason():
    with pytest.raises(BadInput, match="xmin < xmax"):
        World((1, 0, 0, 1), ["a"])
    with pytest.raises(BadInput, match="distinct"):
        World((0, 1, 0, 1), ["a", "a"])
    with pytest.raises(BadInput, match="type indices"):
        World((0, 1, 0, 1), ["a"], [[0.5, 0.5]], [3])
    with pytest.raises(BadInput, match="non-finite"):
        World((0, 1, 0, 1), ["a"], [[np.nan, 0.5]], [0])
    with pytest.raises(BadInput, match="unknown element type 'rock'"):
        small_world().mask("rock")


def test_graph_segments_and_unknown_graph_types():
    w = small_world()
    assert w.segments("river").shape == (1, 2, 2) and w.graph_types() == ["river"]
    with pytest.raises(BadInput, match="unknown graph type"):
        w.segments("road")
    closed = Graph("lake", [[0, 0], [1, 0], [1, 1]], closed=True)
    assert len(closed.segments()) == 3


def test_rectangles_are_half_open_so_slices_partition_them():
    rng = np.random.default_rng(0)
    P = np.round(rng.random((2000, 2)) * 4, 1)  # many points exactly on slice borders
    slices = [rect_zone(x, 0, x + 1, 4) for x in range(4)]
    inside = np.sum([s.contains(P) for s in slices], axis=0)
    assert np.all(inside[P[:, 1] < 4] == (P[P[:, 1] < 4, 0] < 4))


def test_zones_sample_uniformly_inside_and_combine():
    rng = np.random.default_rng(1)
    d = disc_zone((0, 0), 1.0)
    assert d.area == pytest.approx(np.pi, rel=2e-3)
    P = d.sample(rng, 4000)
    assert d.contains(P).all() and abs(np.mean(np.hypot(*P.T) ** 2) - 0.5) < 0.03  # uniform in a disc
    ring = disc_zone((0, 0), 1.0).difference(disc_zone((0, 0), 0.5))
    assert ring.area == pytest.approx(0.75 * np.pi, rel=5e-3) and not ring.contains([[0, 0]])[0]
    assert rect_zone(0, 0, 1, 1).buffer(0.5).rect == (-0.5, -0.5, 1.5, 1.5)
    bowtie = polygon_zone([[0, 0], [1, 1], [1, 0], [0, 1]])  # self-intersecting: repaired
    assert bowtie.area == pytest.approx(0.5)


def test_zone_text_is_parsed_or_refused_naming_the_option():
    assert parse_rect("1,2,0,0").rect == (0, 0, 1, 2)
    assert parse_points("0,0 1,2;3,4").tolist() == [[0, 0], [1, 2], [3, 4]]
    with pytest.raises(BadInput, match="--rect: expected four numbers"):
        parse_rect("1,2,3")
    with pytest.raises(BadInput, match="zero area"):
        parse_rect("0,0,0,1")
    with pytest.raises(BadInput, match="--stroke"):
        parse_points("0,0 1")


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 10), st.floats(0, 10)), min_size=0, max_size=20))
def test_subset_then_copy_keeps_every_array_aligned(pts):
    n = len(pts)
    w = World((0, 10, 0, 10), ["a", "b"], np.array(pts).reshape(-1, 2), np.arange(n) % 2, mark=np.arange(n, dtype=float))
    keep = np.arange(n) % 3 != 0
    s = w.subset(keep).copy()
    assert s.same_as(w.subset(keep)) and np.array_equal(s.mark, np.arange(n)[keep].astype(float))
