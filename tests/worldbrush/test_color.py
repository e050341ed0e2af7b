"""Colors, the interaction matrix and the pipette (thesis 3.3.1.2, 3.3.5.1)."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.worldbrush import Graph, World, pipette, polygon_zone, rect_zone
from smartshapes.worldbrush.color import default_interactions, parse_interactions


def village():
    rng = np.random.default_rng(0)
    houses = rng.random((30, 2)) * 10
    trees = rng.random((120, 2)) * 10
    return World(
        (0, 10, 0, 10),
        ["house", "tree"],
        np.vstack([houses, trees]),
        np.r_[np.zeros(30, int), np.ones(120, int)],
        radius=np.r_[np.full(30, 0.4), np.full(120, np.nan)],
        graphs=[Graph("river", [[0, 5], [10, 5]])],
    )


def test_default_matrix_is_every_type_on_itself_and_all_lower_types_by_pcf():
    assert default_interactions(["a", "b", "c"]) == ["pcf:a:a", "pcf:b:a", "pcf:b:b", "pcf:c:a", "pcf:c:b", "pcf:c:c"]


def test_the_pipette_measures_every_descriptor_and_activates_the_default_matrix():
    c = pipette(village(), rect_zone(0, 0, 10, 10), "village")
    assert c.types == ["house", "tree"] and c.intensity == pytest.approx({"house": 0.3, "tree": 1.2})
    assert set(c.descriptors) == {"pcf:house:house", "pcf:tree:house", "pcf:tree:tree", "gcf:house:river", "gcf:tree:river"}
    assert c.active == ["pcf:house:house", "pcf:tree:house", "pcf:tree:tree"]
    d = c.descriptors["pcf:tree:house"]
    assert d.bin_width == pytest.approx(0.05 / np.sqrt(0.3))  # bins follow the lower type's spacing
    assert c.attributes["house"]["radius"][:2] == [0.4, 0.4] and "radius" not in c.attributes["tree"]


def test_explicit_and_automatic_interaction_matrices(points_world):
    c = pipette(village(), rect_zone(0, 0, 10, 10), "v", interactions="tree:pcf:tree,tree:gcf:river")
    assert c.active == ["pcf:tree:tree", "gcf:tree:river"] and [d.key for d in c.active_descriptors("tree")] == c.active
    cells = points_world("cells")
    auto = pipette(cells, rect_zone(0, 0, 1, 1), "cells", interactions="auto")
    assert auto.active == ["pcf:point:point"]  # a regular pattern: significant
    pines = points_world("japanesepines")
    assert pipette(pines, rect_zone(0, 0, 1, 1), "pines", interactions="auto").active == []  # CSR-like: nothing to learn
    ama = points_world("amacrine")
    x0, x1, y0, y1 = ama.extent
    a = pipette(ama, rect_zone(x0, y0, x1, y1), "ama", interactions="auto")
    assert "pcf:on:on" in a.active and "pcf:off:on" not in a.active  # the two types are independent


def test_interaction_text_errors_name_the_item():
    with pytest.raises(BadInput, match="can only depend on itself or lower types"):
        parse_interactions("house:pcf:tree", ["house", "tree"])
    with pytest.raises(BadInput, match="unknown type 'rock'"):
        parse_interactions("rock:pcf:rock", ["house", "tree"])
    with pytest.raises(BadInput, match="TYPE:pcf:TYPE"):
        parse_interactions("tree-tree", ["tree"])


def test_the_pipette_refuses_empty_or_outside_zones_and_absent_types():
    w = village()
    with pytest.raises(BadInput, match="not inside the world extent"):
        pipette(w, rect_zone(5, 5, 20, 20), "x")
    with pytest.raises(BadInput, match="holds no elements"):
        pipette(World((0, 1, 0, 1), ["a"]), rect_zone(0, 0, 1, 1), "x")
    with pytest.raises(BadInput, match="no element of type house"):
        pipette(w.subset(w.kind == 1), rect_zone(0, 0, 10, 10), "x", types=["house", "tree"])
    tri = pipette(w, polygon_zone([[0, 0], [10, 0], [0, 10]]), "tri")
    assert tri.area == pytest.approx(50)


def test_a_color_without_a_model_cannot_paint_and_says_how_to_fix_it():
    from smartshapes.worldbrush import paste

    c = pipette(village(), rect_zone(0, 0, 10, 10), "v")
    with pytest.raises(BadInput, match="calibrate"):
        paste(village(), c, rect_zone(0, 0, 5, 5), rng=np.random.default_rng(0))


def test_a_multitype_color_paints_lower_types_first_and_conditions_the_higher_ones():
    from smartshapes.worldbrush import paste

    rng = np.random.default_rng(1)
    # trees keep away from houses: a strong cross hard core
    houses = rng.random((40, 2)) * 10
    trees = rng.random((2000, 2)) * 10
    near = np.min(np.linalg.norm(trees[:, None] - houses[None], axis=2), axis=1) < 0.8
    trees = trees[~near][:300]
    w = World((0, 10, 0, 10), ["house", "tree"], np.vstack([houses, trees]), np.r_[np.zeros(40, int), np.ones(len(trees), int)])
    c = pipette(w, rect_zone(0, 0, 10, 10), "v").calibrated(rng=rng, iterations=2, repeats=1)
    out, rep = paste(World((0, 20, 0, 10), ["house", "tree"]), c, rect_zone(0, 0, 20, 10), rng=rng)
    assert list(rep["types"]) == ["house", "tree"]
    H, T = out.points("house"), out.points("tree")
    d = np.min(np.linalg.norm(T[:, None] - H[None], axis=2), axis=1)
    assert np.mean(d < 0.6) < 0.05  # random trees would be within 0.6 of a house ~ 36 % of the time
