"""The tree grammar (thesis 3.4.2.3, 3.4.3.4, 3.4.4.2; Figs. 3.4, 3.33-3.35)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.core.element import Element
from smartshapes.core.transforms import apply, compose, is_rigid, rot, scale_along, trans
from smartshapes.errors import BadInput
from smartshapes.objects.tree import TREE_CHECKS
from smartshapes.grammars import Affine, Colour, RadiusChange, Sculpt, Translate, deform, get_grammar, naive_deform
from smartshapes.grammars.geometry import branch_frames_matrix, segment_distance
from smartshapes.grammars.testing import edit_strategy, make_deformation, pick_element
from smartshapes.objects.tree import lsystem_tree
from smartshapes.grammars.library.tree import (
    BARK,
    SIBLING_TRIM,
    bend_matrix,
    branch_intersections,
    branch_vertices,
    grammar_tree,
    tree_of_size,
)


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
        trunk.add_child(
            Element(
                "branch",
                {"start": np.array([0, 0, 2.0]), "end": np.array([x, 0, 3.0]), "radius": 0.1, "rest_length": float(np.sqrt(2))},
                id=f"t.{name}",
            )
        )
    return tree


def two_limbs(b_end=(-1.0, 0.0, 4.5)) -> Element:
    """A trunk with two main limbs; twig ``a`` (with a child ``a1``) on one, its cousin ``b`` on the other."""
    tree = Element("tree", {"origin": np.zeros(3), "bark": BARK.copy(), "foliage": np.array([0.2, 0.5, 0.2])}, id="t")

    def br(parent, name, s, e, r):
        s, e = np.asarray(s, dtype=float), np.asarray(e, dtype=float)
        return parent.add_child(Element("branch", {"start": s, "end": e, "radius": r, "rest_length": float(np.linalg.norm(e - s))}, id=f"t.{name}"))

    trunk = br(tree, "trunk", (0, 0, 0), (0, 0, 2), 0.2)
    l1 = br(trunk, "l1", (0, 0, 2), (1, 0, 3), 0.1)
    l2 = br(trunk, "l2", (0, 0, 2), (-1, 0, 3), 0.1)
    a = br(l1, "a", (1, 0, 3), (1, 0, 4.5), 0.05)
    br(l2, "b", (-1, 0, 3), b_end, 0.05)
    br(a, "a1", (1, 0, 4.5), (1.3, 0, 5.2), 0.03)
    return tree


def brute_penetration(root: Element) -> dict[tuple[str, str], float]:
    """Every pair of branches and how deep their capsules overlap, by brute force.

    Independent of the grid the library uses: all n (n - 1) / 2 pairs; where two branches meet,
    each is compared beyond ``SIBLING_TRIM (r_i + r_j)`` of the joint (clamped to its length):
    siblings from the start they share, a parent from its end and its child from its start.
    """
    br = [e for e in root.preorder() if e.type == "branch"]
    if len(br) < 2:
        return {}
    pos = {id(e): i for i, e in enumerate(br)}
    par = np.array([pos.get(id(e.parent), -1) for e in br])
    S = np.array([e.params["start"] for e in br], dtype=float)
    E = np.array([e.params["end"] for e in br], dtype=float)
    R = np.array([e.params["radius"] for e in br], dtype=float)
    I, J = np.triu_indices(len(br), 1)
    t = SIBLING_TRIM * (R[I] + R[J])
    DI, DJ = E[I] - S[I], E[J] - S[J]
    wi = np.minimum(1.0, t / np.linalg.norm(DI, axis=1))[:, None] * DI
    wj = np.minimum(1.0, t / np.linalg.norm(DJ, axis=1))[:, None] * DJ
    sib, i_par, j_par = (par[I] == par[J])[:, None], (par[J] == I)[:, None], (par[I] == J)[:, None]
    P0 = np.where(sib | j_par, S[I] + wi, S[I])
    P1 = np.where(i_par, E[I] - wi, E[I])
    Q0 = np.where(sib | i_par, S[J] + wj, S[J])
    Q1 = np.where(j_par, E[J] - wj, E[J])
    depth = R[I] + R[J] - segment_distance(P0, P1, Q0, Q1)
    return {(br[i].id, br[j].id): float(x) for i, j, x in zip(I.tolist(), J.tolist(), depth.tolist())}


def worst_new_penetration(before: Element, after: Element) -> float:
    """How much deeper the worst pair of branches of ``after`` overlaps than in ``before`` (<= 0: no new intersection)."""
    pb, pa = brute_penetration(before), brute_penetration(after)
    return max([p - max(pb.get(k, 0.0), 0.0) for k, p in pa.items()] or [0.0])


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
    assert g.checks.violations(on.root) == []
    assert names(g.checks.violations(off.root)) == {"tree.no_branch_intersection"}
    assert gap(on.root) >= 0.2  # radii sum
    assert gap(off.root) < 0.2


# --- no intersection across the whole tree (3.4.4.2, Fig. 3.35) ------------------------------------
def test_intersection_check_measures_penetration_depth_and_spares_joints(g):
    """Crossing cousins are reported by how deep they overlap; branches meeting at a joint are not, unless they fold onto each other."""
    tree = two_limbs()
    pairs, depth = branch_intersections(tree)
    assert pairs == [] and depth.size == 0
    assert g.checks.measure(tree)["tree.no_branch_intersection"] == 0.0
    # b laid across a (axis x = 1, z in [3, 4.5]) along y, 0.03 m off a's axis: radii 0.05 + 0.05
    b = tree.find("t.b")
    b.params["start"], b.params["end"] = np.array([1.03, -1.0, 4.0]), np.array([1.03, 1.0, 4.0])
    pairs, depth = branch_intersections(tree)
    assert pairs == [("t.a", "t.b")]
    assert depth[0] == pytest.approx(0.05 + 0.05 - 0.03)
    v = [x for x in g.checks.violations(tree) if x.check == "tree.no_branch_intersection"]
    assert len(v) == 1 and v[0].detail == "t.a x t.b" and v[0].magnitude == pytest.approx(0.07) and v[0].unit == "m"
    # a child folded back along its parent intersects it; at a wide angle it only touches at the joint
    tree = two_limbs()
    tree.find("t.a1").params["end"] = np.array([1.02, 0.0, 3.6])
    assert branch_intersections(tree)[0] == [("t.a", "t.a1")]
    # siblings: fine at 90 degrees, reported once they close to a few degrees
    s = two_siblings()
    assert branch_intersections(s)[0] == []
    s.find("t.b").params["end"] = s.find("t.a").params["end"] + np.array([-0.05, 0.0, 0.0])
    assert branch_intersections(s)[0] == [("t.a", "t.b")]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 90))
def test_grid_finds_the_same_intersections_as_brute_force(seed, n):
    """The uniform grid (broad phase) misses no pair: random capsules of every size, attached or not."""
    rng = np.random.default_rng(seed)
    tree = Element("tree", {"origin": np.zeros(3)}, id="r")
    els = [tree]
    for k in range(n):
        s = rng.uniform(-2, 2, 3)
        e = s + rng.normal(0, 1, 3) * rng.choice([0.05, 0.5, 2.0])
        parent = els[int(rng.integers(len(els)))] if k else tree
        els.append(parent.add_child(Element("branch", {"start": s, "end": e, "radius": float(rng.uniform(0.01, 0.3))}, id=f"b{k}")))
    pairs, depth = branch_intersections(tree)
    want = {k: p for k, p in brute_penetration(tree).items() if p > 0}
    assert set(pairs) == set(want)
    for k, p in zip(pairs, depth):
        assert p == pytest.approx(want[k], abs=1e-12)


def test_grammar_trees_start_without_intersections_though_the_lsystem_crosses_branches():
    raw = lsystem_tree(seed=1, depth=4)
    assert max(brute_penetration(raw).values()) > 0.05  # two limbs of the raw L-system cross
    tree = grammar_tree(seed=1, depth=4)
    assert max(brute_penetration(tree).values()) <= 0.0
    assert len(tree.of_type("branch")) == len(raw.of_type("branch"))  # re-rolled, not pruned
    assert TREE_CHECKS.violations(tree) == []
    assert tree.same_as(grammar_tree(seed=1, depth=4))


def test_dragging_a_twig_into_a_cousin_on_another_limb_stops_short_of_it(g):
    """A local drag of twig a onto its cousin b (another main limb) is clamped; not only siblings are tested."""
    tree = two_limbs()
    d = Translate([-2.0, 0.0, 0.0])  # would put a's end on b's end
    out = deform(g, tree, d, element="t.a").root
    assert g.checks.violations(out) == []
    assert worst_new_penetration(tree, out) <= 1e-9
    a = out.find("t.a")
    np.testing.assert_allclose(a.params["start"], out.find("t.l1").params["end"], atol=1e-12)
    travel = 1.0 - a.params["end"][0]
    assert 1.5 < travel < 2.0  # most of the way, then held back at the cousin
    off = deform(g, tree, d, element="t.a", rules_off=["branch.no_intersection"]).root
    assert worst_new_penetration(tree, off) > 0.05
    assert "tree.no_branch_intersection" in names(g.checks.violations(off))


def test_global_sculpt_does_not_push_a_twig_into_a_cousin(g):
    """A sculpt pushing twig a through b (a cousin, not a sibling) holds a back."""
    tree = two_limbs()
    d = Sculpt([1.0, 0.0, 4.5], [-2.0, 0.0, 0.0], 1.4)
    out = deform(g, tree, d).root
    assert g.checks.violations(out) == []
    assert worst_new_penetration(tree, out) <= 1e-9
    off = deform(g, tree, d, rules_off=["branch.no_intersection"]).root
    assert worst_new_penetration(tree, off) > 0.05


def test_held_back_child_stays_attached_and_keeps_its_subtree_in_place(g):
    """Bending limb l1 would swing twig a into b: l1 bends in full; a's start follows it, its end and child stay."""
    tree = two_limbs(b_end=(-0.6, 0.0, 4.5))
    out = deform(g, tree, Translate([-0.8, 0.0, 0.0]), element="t.l1").root
    assert g.checks.violations(out) == []
    assert worst_new_penetration(tree, out) <= 1e-9
    np.testing.assert_allclose(out.find("t.l1").params["end"], [0.2, 0.0, 3.0], atol=1e-12)  # the edit itself is not clamped
    a = out.find("t.a")
    np.testing.assert_allclose(a.params["start"], [0.2, 0.0, 3.0], atol=1e-12)
    np.testing.assert_array_equal(a.params["end"], tree.find("t.a").params["end"])
    np.testing.assert_array_equal(out.find("t.a1").params["end"], tree.find("t.a1").params["end"])
    off = deform(g, tree, Translate([-0.8, 0.0, 0.0]), element="t.l1", rules_off=["branch.no_intersection"]).root
    assert worst_new_penetration(tree, off) > 0.01


def test_radius_brush_never_grows_a_branch_into_another(g):
    tree = two_limbs(b_end=(0.8, 0.0, 4.5))  # b's end 0.2 m from a: room for a little growth only
    d = RadiusChange([1.0, 0.0, 3.75], 0.6, 3.0)  # would make a 4x thicker
    out = deform(g, tree, d, element="t.a").root
    assert g.checks.violations(out) == []
    assert worst_new_penetration(tree, out) <= 1e-9
    assert out.find("t.a").params["radius"] > tree.find("t.a").params["radius"]  # it did grow
    naive = naive_deform(g, tree, d)
    assert worst_new_penetration(tree, naive) > 0.0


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
@given(
    seed=st.integers(0, 50),
    edits=st.lists(edit_strategy(), min_size=1, max_size=5),
    sub=st.floats(0, 1),
    u=st.lists(st.floats(0.1, 0.9), min_size=3, max_size=3),
)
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


def _drag(tree: Element, which: float, u: list[float], size: float):
    """A drag: a local translate of a branch's end, or a sculpt (local or global) at a branch's end."""
    branches = [e for e in tree.preorder() if e.type == "branch"]
    b = branches[min(len(branches) - 1, int(which * len(branches)))]
    delta = (np.asarray(u[:3]) - 0.5) * 2.0 * size
    if u[3] < 0.4:
        return Translate(delta), b.id
    return Sculpt(b.params["end"], delta, 0.6 + 1.5 * u[4]), (None if u[3] > 0.8 else b.id)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 50),
    drags=st.lists(st.tuples(st.floats(0, 1), st.lists(st.floats(0, 1), min_size=5, max_size=5), st.floats(0.1, 1.5)), min_size=1, max_size=6),
)
def test_random_drags_never_make_two_branches_intersect(seed, drags):
    """3.4.4.2 over the whole tree: after every drag no pair of branches overlaps deeper than before (brute force)."""
    g = get_grammar("tree")
    state = grammar_tree(seed=seed, depth=3)
    for which, u, size in drags:
        d, eid = _drag(state, which, u, size)
        try:
            out = deform(g, state, d, element=eid).root
        except BadInput:
            continue  # a degenerate edit (a branch shrunk to nothing) is refused
        assert worst_new_penetration(state, out) <= 1e-9
        v = g.checks.violations(out)
        assert v == [], [str(x) for x in v[:3]]
        state = out


def test_foundation_checks_still_hold_after_grammar_edits(g):
    tree = grammar_tree(seed=9, depth=3)
    out = deform(g, tree, Affine(compose(trans([0.5, 0, 0]), rot([0, 0, 1], [0.2, 0, 1]))))
    assert TREE_CHECKS.violations(out.root) == []
    assert is_rigid(compose(trans([0.5, 0, 0]), rot([0, 0, 1], [0.2, 0, 1])))
