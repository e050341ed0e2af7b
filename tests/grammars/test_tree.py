"""The tree grammar (thesis 3.4.2.3, 3.4.3.4, 3.4.4.2; Figs. 3.4, 3.33-3.35)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.core.element import Element
from smartshapes.core.transforms import apply, compose, is_rigid, rot, scale_along, trans
from smartshapes.errors import BadInput
from smartshapes.examples.tree import TREE_CHECKS
from smartshapes.grammars import Affine, Colour, RadiusChange, Sculpt, Translate, deform, get_grammar, naive_deform
from smartshapes.grammars.geometry import branch_frames_matrix, segment_distance
from smartshapes.grammars.testing import edit_strategy, make_deformation, pick_element
from smartshapes.grammars.library.tree import BARK, bend_matrix, branch_vertices, grammar_tree, tree_of_size


@pytest.fixture
def g():
    return get_grammar("tree")


def names(violations):
    return {v.check for v in violations}


def two_siblings() -> Element:
    """A trunk (0,0,0)-(0,0,2) with two children spreading in x."""
    tree = Element("tree", {"origin": np.zeros(3), "bark": BARK.copy(), "foliage": np.array([0.2, 0.5, 0.2])}, id="t")
    trunk = tree.add_child(Element("branch", {"start": np.zeros(3), "end": np.array([0, 0, 2.0]), "radius": 0.2, "rest_length": 2.0}, id="t.trunk"))
    for name, x in (("a", 1.0), ("b", -1.0)):
        trunk.add_child(Element("branch", {"start": np.array([0, 0, 2.0]), "end": np.array([x, 0, 3.0]), "radius": 0.1, "rest_length": float(np.sqrt(2))}, id=f"t.{name}"))
    return tree


# --- analytic cases --------------------------------------------------------------------------------
def test_bend_matrix_is_eq_3_15_and_keeps_start(g):
    s, e, new = np.array([1.0, 2, 0]), np.array([1.0, 2, 2]), np.array([2.0, 2, 3])
    B = bend_matrix(s, e, new)
    np.testing.assert_allclose(apply(B, s), s, atol=1e-12)
    np.testing.assert_allclose(apply(B, e), new, atol=1e-12)
    # B = T R S T^-1 with the thesis's factors, built independently
    a, b = e - s, new - s
    want = compose(trans(s), rot(a, b), scale_along(a, np.linalg.norm(b) / np.linalg.norm(a)), trans(-s))
    np.testing.assert_allclose(B, want, atol=1e-12)


def test_internal_matrix_T_R_S_maps_a_cylinder_to_a_cylinder():
    S, E = np.array([[0.0, 0, 0]]), np.array([[0.0, 0, 1]])
    S2, E2 = np.array([[1.0, 1, 0]]), np.array([[2.0, 1, 2]])
    M = branch_frames_matrix(S, E, S2, E2)[0]
    V = branch_vertices(S, E, np.array([0.3]))[0]
    W = V @ M[:3, :3].T + M[:3, 3]
    b = Element("branch", {"start": S2[0], "end": E2[0], "radius": 0.3, "vertices": W})
    assert get_grammar("tree").checks.measure(b)["branch.cylindrical"] < 1e-12


def test_global_sculpt_keeps_the_tree_coherent_and_naive_does_not(g):
    """Fig. 3.33 against Fig. 3.4: the same sculpt, interpreted and naive."""
    tree = grammar_tree(seed=5, depth=3)
    d = Sculpt([1.0, 0.5, 4.0], [1.2, -0.4, 0.3], 2.5)
    out = deform(g, tree, d)
    assert g.checks.violations(out.root) == []
    moved = sum(not np.allclose(a.params["end"], b.params["end"]) for a, b in zip(tree.of_type("branch"), out.root.of_type("branch")))
    assert moved > 5
    naive = naive_deform(g, tree, d)
    assert "branch.cylindrical" in names(g.checks.violations(naive))
    assert tree.same_as(grammar_tree(seed=5, depth=3))  # the input is not modified


def test_local_edit_keeps_the_branch_attached_and_naive_detaches_it(g):
    """Fig. 3.34 (b) vs (c): a local edit of a sub-branch."""
    tree = grammar_tree(seed=2, depth=3)
    b = tree.children[0].children[1].children[0]
    parent = b.parent
    d = Sculpt(b.params["start"], [0.6, 0.2, -0.3], 1.5)
    out = deform(g, tree, d, element=b.id)
    nb = out.root.find(b.id)
    assert g.checks.violations(out.root) == []
    np.testing.assert_allclose(nb.params["start"], parent.params["end"], atol=1e-12)
    np.testing.assert_allclose(nb.params["end"], d(b.params["end"][None])[0], atol=1e-9)  # Eq. 3.15: the end follows d
    naive = naive_deform(g, tree, d, element=b.id)
    assert "branch.children_attached" in names(g.checks.violations(naive))


def test_trunk_local_edit_keeps_the_foot_on_the_origin(g):
    tree = grammar_tree(seed=1, depth=2)
    trunk = tree.children[0]
    out = deform(g, tree, Translate([1.0, 0.0, 0.5]), element=trunk.id)
    assert g.checks.violations(out.root) == []
    np.testing.assert_allclose(out.root.children[0].params["start"], tree.params["origin"], atol=1e-12)


def test_elongated_branch_splits_and_sprouts_a_local_lsystem(g):
    """Fig. 3.34d: a branch stretched past SPLIT_RATIO rest lengths splits; new branches grow at the junctions."""
    tree = grammar_tree(seed=4, depth=2)
    b = tree.children[0].children[0]
    L = np.linalg.norm(b.params["end"] - b.params["start"])
    direction = (b.params["end"] - b.params["start"]) / L
    d = Translate(direction * 2.5 * L)
    out = deform(g, tree, d, element=b.id)
    assert g.checks.violations(out.root) == []
    assert len(out.root) > len(tree) + 2  # pieces and sprouts
    first = out.root.find(b.id)
    assert np.linalg.norm(first.params["end"] - first.params["start"]) <= b.params["rest_length"] + 1e-9
    assert out.faithfulness.inserted >= 2
    # without the rule the branch stays elongated, which the check reports
    off = deform(g, tree, d, element=b.id, rules_off=["branch.split_elongated"])
    assert "branch.not_elongated" in names(g.checks.violations(off.root))
    assert len(off.root) == len(tree)


def test_no_intersection_rule_keeps_pushed_sibling_out(g):
    """3.4.4.2: a sculpt pushing one branch through its sibling is not propagated to it."""
    tree = two_siblings()
    d = Sculpt([1.0, 0.0, 3.0], [-1.9, 0.0, 0.0], 1.2)

    def gap(root):
        a, b = root.find("t.a"), root.find("t.b")
        p = lambda e: (e.params["start"] + 0.25 * (e.params["end"] - e.params["start"]))[None]  # noqa: E731
        return float(segment_distance(p(a), a.params["end"][None], p(b), b.params["end"][None])[0])

    on = deform(g, tree, d)
    off = deform(g, tree, d, rules_off=["branch.no_intersection"])
    assert g.checks.violations(on.root) == [] and g.checks.violations(off.root) == []
    assert gap(on.root) >= 0.2  # radii sum
    assert gap(off.root) < 0.2


def test_sculpt_read_as_radius_change_when_the_rule_is_on(g):
    """Fig. 3.35c: switching a rule on changes what a sculpt means."""
    tree = grammar_tree(seed=3, depth=2)
    d = Sculpt(tree.children[0].params["end"], [0.0, 0.0, 0.6], 2.0)
    g.set_enabled("tree.sculpt_as_radius", True)
    out = deform(g, tree, d)
    assert g.checks.violations(out.root) == []
    for a, b in zip(tree.of_type("branch"), out.root.of_type("branch")):
        np.testing.assert_array_equal(a.params["start"], b.params["start"])
        np.testing.assert_array_equal(a.params["end"], b.params["end"])
    assert out.root.children[0].params["radius"] > tree.children[0].params["radius"]
    g.set_enabled("tree.sculpt_as_radius", False)
    moved = deform(g, tree, d)
    assert not np.array_equal(moved.root.children[0].params["end"], tree.children[0].params["end"])


def test_radius_brush_keeps_children_thinner_and_naive_does_not(g):
    tree = grammar_tree(seed=3, depth=3)
    twig = tree.of_type("branch")[-1]
    d = RadiusChange(twig.params["end"], 1.5, 3.0)
    out = deform(g, tree, d, element=twig.id)
    assert g.checks.violations(out.root) == []
    assert out.root.find(twig.id).params["radius"] == pytest.approx(twig.parent.params["radius"])
    naive = naive_deform(g, tree, d, element=twig.id)
    assert "branch.children_thinner" in names(g.checks.violations(naive))


def test_paint_recolours_foliage_only(g):
    """Fig. 3.40 on one tree: the bark keeps its colour; the naive stroke paints it."""
    tree = grammar_tree(seed=3, depth=2)
    d = Colour([0.9, 0.1, 0.1], [0, 0, 3.0], 10.0)
    out = deform(g, tree, d, element=tree.of_type("branch")[3].id)
    assert g.checks.violations(out.root) == []
    np.testing.assert_array_equal(out.root.params["bark"], BARK)
    assert out.root.params["foliage"][0] > 0.5
    assert "tree.bark_colour" in names(g.checks.violations(naive_deform(g, tree, d)))


def test_degenerate_edit_is_refused_and_leaves_the_object_unchanged(g):
    tree = grammar_tree(seed=1, depth=2)
    b = tree.of_type("branch")[2]
    before = tree.copy()
    with pytest.raises(BadInput, match="zero length"):
        deform(g, tree, Translate(b.params["start"] - b.params["end"]), element=b.id)
    assert tree.same_as(before)


def test_persistent_branch_follows_rigidly(g):
    tree = grammar_tree(seed=6, depth=3)
    b = tree.children[0].children[0]
    sub_before = [e.params["end"] - e.params["start"] for e in b.preorder()]
    b.persistent = True
    out = deform(g, tree, Sculpt([0, 0, 3.0], [1.0, 0.0, 0.0], 3.0))
    assert g.checks.violations(out.root) == []
    sub_after = [e.params["end"] - e.params["start"] for e in out.root.find(b.id).preorder()]
    np.testing.assert_allclose(sub_after, sub_before, atol=1e-12)


def test_1000_branch_tree_has_a_thousand_branches():
    assert len(tree_of_size(1000).of_type("branch")) >= 1000


# --- coherency under random edit sequences (the heart of issue 4) --------------------------------
def _run(g, tree, edits, *, naive: bool):
    """Apply ``edits`` (tool, which, u) in order; returns (final state, whether a violation was ever seen).

    ``tool == "sculpt-start"`` is a local sculpt that drags branch ``which`` by its start (the edit
    the naive deformation always breaks: Fig. 3.4b / 3.34b).
    """
    state, seen = tree, False
    for tool, which, u in edits:
        if tool == "sculpt-start":
            if not any(e.id == which for e in state.preorder()):
                continue
            tgt, eid = state.find(which), which
            d = Sculpt(tgt.params["start"], np.asarray(u) - 0.5 + 0.3, 1.0)
        else:
            eid = pick_element([e.id for e in state.preorder()], which)
            d = make_deformation(tool, g.anchor(state if eid is None else state.find(eid)), u, 1.5)
        if naive:
            state = naive_deform(g, state, d, element=eid)
            seen |= bool(g.checks.violations(state))
            continue
        try:
            state = deform(g, state, d, element=eid).root
        except BadInput:
            continue  # a degenerate edit is refused and leaves the state as it was
        v = g.checks.violations(state)
        assert v == [], f"after {tool} on {eid or 'the tree'}: {[str(x) for x in v[:3]]}"
    return state, seen


@settings(max_examples=25)
@given(seed=st.integers(0, 50), edits=st.lists(edit_strategy(), min_size=1, max_size=5), sub=st.floats(0, 1), u=st.lists(st.floats(0.1, 0.9), min_size=3, max_size=3))
def test_random_edit_sequences_keep_the_tree_coherent_and_naive_breaks_it(seed, edits, sub, u):
    """Random edits at random levels, global then local or local then global: zero violations after each."""
    g = get_grammar("tree")
    tree = grammar_tree(seed=seed, depth=3)
    branches = tree.of_type("branch")[1:]
    seq = list(edits)
    seq.insert(len(seq) // 2, ("sculpt-start", branches[int(sub * (len(branches) - 1))].id, u))
    _run(g, tree, seq, naive=False)
    _, broken = _run(g, tree, seq, naive=True)
    assert broken


def test_foundation_checks_still_hold_after_grammar_edits(g):
    tree = grammar_tree(seed=9, depth=3)
    out = deform(g, tree, Affine(compose(trans([0.5, 0, 0]), rot([0, 0, 1], [0.2, 0, 1]))))
    assert TREE_CHECKS.violations(out.root) == []
    assert is_rigid(compose(trans([0.5, 0, 0]), rot([0, 0, 1], [0.2, 0, 1])))
