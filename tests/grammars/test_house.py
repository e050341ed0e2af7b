"""The house grammar (thesis 3.4.4.3, Fig. 3.36)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.errors import BadInput
from smartshapes.grammars.library.generators import house
from smartshapes.grammars import Sculpt, Translate, deform, get_grammar, naive_deform
from smartshapes.objects.house import build_house, normalise_heights
from smartshapes.grammars.testing import edit_strategy, make_deformation, pick_element


@pytest.fixture
def g():
    return get_grammar("house")


def floors(h):
    return [f for f in h.children if f.type == "floor"]


def heights(h):
    return [float(f.params["height"]) for f in floors(h)]


def test_normalise_heights_splits_high_floors_and_merges_low_ones():
    assert normalise_heights([3.0, 3.0], 1, 3.0, 2.0, 4.2)[0] == [3.0, 3.0, 3.0]  # 6 m splits in two
    hs, ops = normalise_heights([3.0, 3.0], 1, -1.5, 2.0, 4.2)
    assert hs == [4.5 / 2, 4.5 / 2] and ops == [("merge", 0), ("split", 2)]  # 1.5 m merges down, 4.5 m splits
    assert normalise_heights([3.0], 0, -2.5, 2.0, 4.2)[0] == [2.0]  # the ground floor cannot go lower
    with pytest.raises(BadInput):
        build_house(h_min=2.5, h_max=4.0)


def test_roof_drag_is_a_vertical_house_scale_then_a_last_floor_scale(g):
    """3.4.4.3: 'a vertical translation of the roof is ... interpreted as a global vertical scaling ... a scaling of the last floor'."""
    h = house(seed=1, floors=2)
    roof = h.children[-1]
    before = heights(h)
    out = deform(g, h, Translate([0.4, 0.0, 0.5]), element=roof.id)
    assert g.checks.violations(out.root) == []
    assert out.rules_used == {"roof.up": 1, "house.roof_drag": 1, "house.scale_last_floor": 1}
    assert heights(out.root)[:-1] == before[:-1]
    assert heights(out.root)[-1] == pytest.approx(before[-1] + 0.5)
    np.testing.assert_allclose(out.root.params["origin"], h.params["origin"])  # the horizontal part is not a house move
    up = deform(g, h, Translate([0.0, 0.0, 5.0]), element=roof.id).root
    assert len(floors(up)) == 3 and g.checks.violations(up) == []  # the last floor grew too high and split
    down = deform(g, h, Translate([0.0, 0.0, -2.0]), element=roof.id).root
    # too low: merged with the floor below (and, too high then, split again into equal floors)
    assert g.checks.violations(down) == []
    assert sum(heights(down)) == pytest.approx(sum(before) - 2.0)
    assert len(set(np.round(heights(down), 9))) == 1


def test_wall_drag_is_a_horizontal_extrusion_and_rebuilds_the_roof(g):
    h = house(seed=3, floors=2)
    wall = floors(h)[0].children[1]  # side 1, along +u
    out = deform(g, h, Translate([2.0, 0.0, 0.7]), element=wall.id)
    assert {"wall.up", "floor.wall_drag", "house.extrude", "floor.extrude", "wall.extrude", "roof.refit"} <= set(out.rules_used)
    assert g.checks.violations(out.root) == []
    u = np.array([np.cos(h.params["yaw"]), np.sin(h.params["yaw"]), 0.0])
    assert out.root.params["width"] == pytest.approx(h.params["width"] + 2.0 * u[0])
    assert heights(out.root) == heights(h)
    r0, r1 = h.children[-1].params["ridge"], out.root.children[-1].params["ridge"]
    assert not np.allclose(r0, r1)


def _walls(h):
    return {w.id: w for f in floors(h) for w in f.children if w.type == "wall"}


def _windows(h):
    return {x.id: x for f in floors(h) for w in f.children if w.type == "wall" for x in w.children if x.type == "window"}


@pytest.mark.parametrize("shape, wings", [("rect", 1), ("L", 2), ("T", 2), ("U", 3)])
def test_polygonal_footprints_are_orthogonal_with_a_gable_per_wing(g, shape, wings):
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    h = house(seed=7, floors=2, footprint=shape)
    assert g.checks.violations(h) == []
    C = np.asarray(floors(h)[0].params["corners"])
    assert len(C) == {"rect": 4, "L": 6, "T": 8, "U": 8}[shape]
    e = np.roll(C, -1, axis=0) - C
    assert np.abs(np.einsum("ij,ij->i", e, np.roll(e, -1, axis=0))).max() < 1e-9  # every corner a right angle
    roof = h.children[-1]
    assert len(roof.params["wings"]) == wings
    union = unary_union([Polygon(w[:, :2]) for w in roof.params["wings"]])
    assert union.symmetric_difference(Polygon(C)).area < 1e-9 * Polygon(C).area  # the wings cover the footprint exactly
    assert all(len(w.children) >= 0 for w in _walls(h).values()) and _windows(h)  # windows live on walls


@pytest.mark.parametrize("shape", ["L", "T", "U"])
def test_a_wall_drag_moves_that_wall_and_its_windows_and_the_floors_follow(g, shape):
    h = house(seed=11, floors=3, footprint=shape)
    f0 = floors(h)[0]
    k = len(f0.params["corners"])
    j = 2  # an inner or outer wall of each shape
    wall = next(w for w in f0.children if w.id.endswith(f".w{j}"))
    a, b = np.asarray(wall.params["start"]), np.asarray(wall.params["end"])
    e = b - a
    n = np.array([e[1], -e[0], 0.0]) / np.hypot(e[0], e[1])
    out = deform(g, h, Translate(0.8 * n + [0.0, 0.0, 0.3]), element=wall.id).root
    assert g.checks.violations(out) == []
    W0, W1 = _walls(h), _walls(out)
    N0, N1 = _windows(h), _windows(out)
    assert W0.keys() == W1.keys() and N0.keys() == N1.keys()  # nothing rebuilt
    for wid, w in W0.items():
        i = int(wid.rsplit(".w", 1)[1])
        ds = np.asarray(W1[wid].params["start"]) - np.asarray(w.params["start"])
        de = np.asarray(W1[wid].params["end"]) - np.asarray(w.params["end"])
        if i == j:  # on every floor the dragged wall moved out by 0.8 m along its normal
            np.testing.assert_allclose(ds, 0.8 * n, atol=1e-9)
            np.testing.assert_allclose(de, 0.8 * n, atol=1e-9)
        elif i == (j - 1) % k:
            np.testing.assert_allclose(ds, 0, atol=1e-12)
            np.testing.assert_allclose(de, 0.8 * n, atol=1e-9)
        elif i == (j + 1) % k:
            np.testing.assert_allclose(ds, 0.8 * n, atol=1e-9)
            np.testing.assert_allclose(de, 0, atol=1e-12)
        else:
            np.testing.assert_allclose(ds, 0, atol=1e-12)
            np.testing.assert_allclose(de, 0, atol=1e-12)
    moved = 0
    for wid, x in N0.items():
        d = np.asarray(N1[wid].params["center"]) - np.asarray(x.params["center"])
        if int(x.params["wall"]) == j:  # its windows went with it
            np.testing.assert_allclose(d, 0.8 * n, atol=1e-9)
            moved += 1
        elif int(x.params["wall"]) not in ((j - 1) % k, (j + 1) % k):
            np.testing.assert_allclose(d, 0, atol=1e-12)
    assert moved > 0 or not any(int(x.params["wall"]) == j for x in N0.values())
    assert heights(out) == heights(h)


def test_a_wall_dragged_through_the_house_stops_before_the_footprint_breaks(g):
    h = house(seed=2, floors=1, footprint="L")
    f0 = floors(h)[0]
    wall = next(w for w in f0.children if w.id.endswith(".w3"))  # the L's inner wall along its wing
    a, b = np.asarray(wall.params["start"]), np.asarray(wall.params["end"])
    e = b - a
    n = np.array([e[1], -e[0], 0.0]) / np.hypot(e[0], e[1])
    out = deform(g, h, Translate(-20.0 * n), element=wall.id).root  # far inwards, through the other walls
    assert g.checks.violations(out) == []
    C = np.asarray(floors(out)[0].params["corners"])
    assert np.linalg.norm(np.roll(C, -1, axis=0) - C, axis=1).min() >= 1.5 - 1e-9


def test_window_slides_along_its_wall_and_stays_inside(g):
    h = house(seed=4, floors=1)
    win = next(x for w in floors(h)[0].children for x in w.children if x.type == "window")
    out = deform(g, h, Translate([50.0, 50.0, 3.0]), element=win.id).root
    assert g.checks.violations(out) == []
    assert out.find(win.id).params["t"] != win.params["t"]


def test_global_sculpt_keeps_walls_orthogonal_and_naive_bends_them(g):
    h = house(seed=5, floors=2)
    d = Sculpt([4.0, 0.0, 3.0], [2.0, 1.0, 1.5], 6.0)
    out = deform(g, h, d).root
    assert g.checks.violations(out) == []
    bad = {v.check for v in g.checks.violations(naive_deform(g, h, d))}
    assert "floor.walls_orthogonal" in bad and "house.floors_stacked" in bad


def test_house_generator_is_deterministic():
    assert house(seed=9).same_as(house(seed=9))
    assert not house(seed=9).same_as(house(seed=10))


@settings(max_examples=25)
@given(
    seed=st.integers(0, 40),
    shape=st.sampled_from(["rect", "L", "T", "U"]),
    edits=st.lists(edit_strategy(("sculpt", "affine", "translate", "scale", "color")), min_size=1, max_size=5),
)
def test_random_edit_sequences_keep_the_house_coherent(seed, shape, edits):
    g = get_grammar("house")
    state = house(seed=seed, footprint=shape)
    for tool, which, u in edits:
        ids = [e.id for e in state.preorder()]
        eid = pick_element(ids, which)
        target = state if eid is None else state.find(eid)
        d = make_deformation(tool, g.anchor(target), u, 4.0)
        state = deform(g, state, d, element=eid).root
        v = g.checks.violations(state)
        assert v == [], f"after {tool} on {eid or 'the house'}: {[str(x) for x in v[:3]]}"
