"""The village grammar (thesis 3.4.4.4, Fig. 3.38): houses merge and split, keeping the floor area."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.grammars.library.generators import village
from smartshapes.grammars import Scale, Translate, deform, get_grammar, naive_deform
from smartshapes.objects.house import floor_area
from smartshapes.grammars.library.houses import rect_overlap
from smartshapes.grammars.testing import edit_strategy, make_deformation, pick_element


def total_area(v):
    return sum(floor_area(h) for h in v.children if h.type == "house")


def test_rect_overlap_is_the_separating_axis_depth():
    C = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 10.0]])
    yaw = np.zeros(3)
    W = np.array([4.0, 4.0, 4.0])
    D = np.array([2.0, 2.0, 2.0])
    depth, axis = rect_overlap(C, yaw, W, D, np.array([0, 0]), np.array([1, 2]), gap=0.0)
    assert depth[0] == pytest.approx(-1.0) and depth[1] == pytest.approx(-8.0)
    np.testing.assert_allclose(axis[0], [1, 0])
    depth, _ = rect_overlap(C, yaw, W, D, np.array([0]), np.array([1]), gap=1.5)
    assert depth[0] == pytest.approx(0.5)


def test_squeezed_village_merges_houses_into_larger_ones_keeping_floor_area():
    """Fig. 3.38: 'compacting a village while preserving the number of inhabitants it can house'."""
    g = get_grammar("houses")
    v = village(20, seed=2)
    A = total_area(v)
    out = deform(g, v, Scale([0.5, 0.6, 1.0], [0.0, 0.0, 0.0])).root
    assert g.checks.violations(out) == []
    assert len(out.children) < len(v.children)
    assert total_area(out) == pytest.approx(A, rel=1e-12)
    assert max(h.params["width"] * h.params["depth"] for h in out.children) > max(h.params["width"] * h.params["depth"] for h in v.children)
    assert "village.no_overlap" in {x.check for x in g.checks.violations(naive_deform(g, v, Scale([0.5, 0.6, 1.0], [0.0, 0.0, 0.0])))}


def test_stretched_village_splits_large_houses_keeping_floor_area():
    g = get_grammar("houses")
    v = village(20, seed=3)
    A = total_area(v)
    out = deform(g, v, Scale([2.2, 1.0, 1.0], [0.0, 0.0, 0.0])).root
    assert g.checks.violations(out) == []
    assert len(out.children) > len(v.children)
    assert total_area(out) == pytest.approx(A, rel=1e-12)


def test_a_house_extruded_into_its_neighbour_pushes_it_away():
    g = get_grammar("houses")
    v = village(12, seed=4)
    h = v.children[0]
    wall = h.children[0].children[1]
    out = deform(g, v, Translate([14.0, 0.0, 0.0]), element=wall.id).root
    assert g.checks.violations(out) == []
    assert out.find(h.id).params["width"] > h.params["width"]


@settings(max_examples=10)
@given(seed=st.integers(0, 20), edits=st.lists(edit_strategy(("sculpt", "affine", "translate", "scale")), min_size=1, max_size=3))
def test_random_edit_sequences_keep_the_village_coherent(seed, edits):
    g = get_grammar("houses")
    state = village(10, seed=seed)
    for tool, which, u in edits:
        ids = [e.id for e in state.preorder()]
        eid = pick_element(ids, which, global_below=0.4)
        target = state if eid is None else state.find(eid)
        d = make_deformation(tool, g.anchor(target), u, 12.0)
        state = deform(g, state, d, element=eid).root
        v = g.checks.violations(state)
        assert v == [], f"after {tool} on {eid or 'the village'}: {[str(x) for x in v[:3]]}"
