"""The scene grammar (thesis 3.4.4.6, Fig. 3.41) and colour painting (3.4.4.5, Fig. 3.40)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.grammars.library.generators import forest
from smartshapes.grammars.library.generators import scene
from smartshapes.grammars import Colour, Sculpt, Translate, deform, get_grammar, naive_deform
from smartshapes.grammars.library.tree import BARK
from smartshapes.grammars.testing import edit_strategy, make_deformation, pick_element


def test_one_gesture_deforms_forest_village_and_flock():
    g = get_grammar("scene")
    s = scene(seed=1, trees=300, houses=5, birds=60)
    assert g.checks.violations(s) == []
    d = Sculpt([0.0, 0.0, 10.0], [8.0, 0.0, 0.0], 60.0)
    out = deform(g, s, d)
    assert g.checks.violations(out.root) == []
    used = out.rules_used
    assert {"scene.forward", "scene.forest_moves", "village.merge_split", "flock.merge_on_contact"} <= set(used)
    assert [c.type for c in out.root.children] == [c.type for c in s.children]
    h0 = s.children[1].children[0]
    assert not np.allclose(out.root.find(h0.id).params["origin"], h0.params["origin"]) if any(e.id == h0.id for e in out.root.preorder()) else True
    p0 = s.children[2].children[0].params["position"]
    assert not np.allclose(out.root.find(s.children[2].children[0].id).params["position"], p0)
    assert "scene.birds_clear" not in {v.check for v in g.checks.violations(out.root)}


def test_birds_pushed_down_fly_clear_of_trees_and_houses_and_naive_sinks_them():
    g = get_grammar("scene")
    s = scene(seed=2, trees=300, houses=5, birds=60)
    d = Translate([0.0, 0.0, -30.0])
    bad = {v.check for v in g.checks.violations(naive_deform(g, s, d, element=s.children[2].id))}
    assert "scene.birds_clear" in bad
    out = deform(g, s, d, element=s.children[2].id).root
    assert g.checks.violations(out) == []


def test_houses_moved_onto_the_forest_clear_their_trees():
    g = get_grammar("scene")
    s = scene(seed=3, trees=300, houses=5, birds=30)
    v = s.children[1]
    out = deform(g, s, Translate([-25.0, 0.0, 0.0]), element=v.id).root
    assert g.checks.violations(out) == []
    assert len(out.children[0].children) != len(s.children[0].children)


def test_paint_on_a_forest_recolours_foliage_only():
    """Fig. 3.40: 'only the foliage is affected, not the trunk'."""
    g = get_grammar("colour")
    f = forest(150, seed=1)
    red = np.array([0.85, 0.15, 0.1])
    d = Colour(red, [0.0, 0.0, 3.0], 10.0, 1.0)
    res = deform(g, f, d)
    out = res.root
    assert g.checks.violations(out) == []
    before = {t.id: t.params["foliage"] for t in f.children}
    redder = [t for t in out.children if np.linalg.norm(t.params["foliage"] - red) < np.linalg.norm(before[t.id] - red) - 0.05]
    assert 3 < len(redder) < len(out.children)
    assert all(np.array_equal(t.params["bark"], BARK) for t in out.children)
    assert "tree.bark_colour" in {v.check for v in g.checks.violations(naive_deform(g, f, d))}
    assert res.rules_used.get("forest.paint") == 1 and res.rules_used.get("tree.paint_foliage") == 1


@settings(max_examples=10)
@given(seed=st.integers(0, 10), edits=st.lists(edit_strategy(), min_size=1, max_size=3))
def test_random_edit_sequences_keep_the_scene_coherent(seed, edits):
    g = get_grammar("scene")
    state = scene(seed=seed, trees=150, houses=4, birds=30)
    for tool, which, u in edits:
        ids = [e.id for e in state.preorder() if e.type in ("forest", "village", "flock", "tree", "house", "bird", "roof", "wall")]
        eid = pick_element(ids, which, global_below=0.3)
        target = state if eid is None else state.find(eid)
        d = make_deformation(tool, g.anchor(target), u, 10.0)
        state = deform(g, state, d, element=eid).root
        v = g.checks.violations(state)
        assert v == [], f"after {tool} on {eid or 'the scene'}: {[str(x) for x in v[:3]]}"
