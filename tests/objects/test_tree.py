"""The L-system tree as a complex object (objects.tree, thesis 3.1.1.2 / 3.1.2.2)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from smartshapes.core.element import Element
from smartshapes.errors import BadInput
from smartshapes.objects.tree import (
    MIN_BRANCH_LENGTH,
    TREE_CHECKS,
    branch_arrays,
    derive,
    interpret,
    lsystem_tree,
    tree_mesh,
    tree_preview_png,
)

tree_kwargs = st.fixed_dictionaries(
    {
        "seed": st.integers(0, 2**32 - 1),
        "depth": st.integers(0, 4),
        "branching": st.integers(1, 4),
        "trunk_length": st.floats(0.1, 20.0),
        "trunk_radius": st.floats(0.01, 2.0),
        "length_ratio": st.floats(0.3, 1.0),
        "radius_ratio": st.floats(0.2, 1.0),
        "spread_deg": st.floats(0.0, 90.0),
    }
)


def _n_branches(depth: int, branching: int) -> int:
    return sum(branching**k for k in range(depth + 1))


def test_tree_is_deterministic_under_seed_and_seeds_differ():
    a, b = lsystem_tree(seed=3), lsystem_tree(seed=3)
    assert a.same_as(b) and a.to_json() == b.to_json()
    c = lsystem_tree(seed=4)
    assert [e.id for e in c.preorder()] == [e.id for e in a.preorder()]  # same shape of hierarchy...
    assert not a.same_as(c)  # ...different random angles and lengths
    ends_a = np.array([e.params["end"] for e in a.of_type("branch")])
    ends_c = np.array([e.params["end"] for e in c.of_type("branch")])
    assert np.abs(ends_a - ends_c).max() > 0.5


def test_tree_is_a_complex_object_of_typed_branches():
    tree = lsystem_tree(seed=0, depth=3, branching=2, origin=(1.0, 2.0, 0.5))
    assert tree.type == "tree" and np.array_equal(tree.params["origin"], [1.0, 2.0, 0.5])
    assert len(tree.children) == 1
    trunk = tree.children[0]
    assert trunk.type == "branch" and set(trunk.params) == {"start", "end", "radius"}
    assert np.array_equal(trunk.params["start"], [1.0, 2.0, 0.5])
    assert np.allclose(trunk.params["end"], [1.0, 2.0, 3.5])  # z is up, trunk_length 3
    assert trunk.params["radius"] == 0.25
    branches = tree.of_type("branch")
    assert len(branches) == _n_branches(3, 2) == len(tree) - 1
    for e in branches:
        assert e.params["start"].shape == (3,) and e.params["end"].shape == (3,) and isinstance(e.params["radius"], float)
        assert len(e.children) in (0, 2) and e.depth <= 4
    assert all(e.depth == 4 for e in tree.leaves())  # trunk at depth 1, twigs at depth 1 + 3
    assert len({e.id for e in tree.preorder()}) == len(tree)


def test_depth_zero_is_a_bare_trunk():
    tree = lsystem_tree(seed=1, depth=0)
    assert len(tree) == 2 and tree.children[0].is_simple


@settings(max_examples=40, deadline=None)
@given(kwargs=tree_kwargs)
def test_generated_trees_have_no_coherency_violations(kwargs):
    tree = lsystem_tree(**kwargs)
    assert len(tree.of_type("branch")) == _n_branches(kwargs["depth"], kwargs["branching"])
    assert TREE_CHECKS.violations(tree) == []
    worst = TREE_CHECKS.measure(tree)
    assert worst.get("branch.children_attached", 0.0) == 0.0 and worst.get("branch.children_thinner", 0.0) == 0.0


@settings(max_examples=25, deadline=None)
@given(kwargs=tree_kwargs)
def test_children_start_exactly_at_their_parent_end(kwargs):
    tree = lsystem_tree(**kwargs)
    for e in tree.of_type("branch"):
        for c in e.children:
            assert np.array_equal(c.params["start"], e.params["end"])  # bit-identical, not just close
            assert c.params["radius"] <= e.params["radius"]
        length = np.linalg.norm(e.params["end"] - e.params["start"])
        assert length > MIN_BRANCH_LENGTH


@settings(max_examples=20, deadline=None)
@given(kwargs=tree_kwargs)
def test_json_round_trip_gives_the_same_tree(kwargs):
    tree = lsystem_tree(**kwargs)
    back = Element.from_json(tree.to_json())
    assert back.same_as(tree)
    assert back.to_json() == tree.to_json()


def test_child_lengths_and_angles_follow_the_grammar():
    tree = lsystem_tree(seed=9, depth=3, branching=3, length_ratio=0.7, spread_deg=30.0, tropism=0.0)
    for e in tree.of_type("branch"):
        d = e.params["end"] - e.params["start"]
        for c in e.children:
            dc = c.params["end"] - c.params["start"]
            ratio = np.linalg.norm(dc) / np.linalg.norm(d)
            assert 0.7 * 0.85 - 1e-12 <= ratio <= 0.7 * 1.15 + 1e-12  # lambda_i = length_ratio U(0.85, 1.15)
            angle = np.degrees(np.arccos(np.clip(d @ dc / np.linalg.norm(d) / np.linalg.norm(dc), -1, 1)))
            assert 30.0 * 0.75 - 1e-9 <= angle <= 30.0 * 1.25 + 1e-9  # theta_i = spread U(0.75, 1.25)
            assert np.isclose(c.params["radius"], 0.6 * e.params["radius"])


def test_tropism_bends_branches_upwards():
    straight = lsystem_tree(seed=2, depth=4, tropism=0.0)
    bent = lsystem_tree(seed=2, depth=4, tropism=0.5)
    up = lambda t: np.mean([(e.params["end"] - e.params["start"])[2] / np.linalg.norm(e.params["end"] - e.params["start"]) for e in t.leaves()])  # noqa: E731
    assert up(bent) > up(straight) + 0.1


def test_derived_word_is_balanced_and_draws_one_F_per_branch():
    word = derive(seed=5, depth=3, branching=3)
    syms = [s for s, _ in word]
    assert set(syms) <= {"F", "/", "&", "[", "]"}
    assert syms.count("F") == _n_branches(3, 3)
    depth = np.cumsum([1 if s == "[" else -1 if s == "]" else 0 for s in syms])
    assert depth.min() >= 0 and depth[-1] == 0


def test_interpret_rejects_unbalanced_or_unknown_words():
    with pytest.raises(BadInput, match="without a matching"):
        interpret([("F", (1.0, 0.1)), ("]", ())])
    with pytest.raises(BadInput, match="unclosed"):
        interpret([("[", ()), ("F", (1.0, 0.1))])
    with pytest.raises(BadInput, match="unknown module"):
        interpret([("G", ())])


def test_distinct_id_prefixes_let_trees_share_one_scene():
    scene = Element("scene", children=[lsystem_tree(seed=1, depth=2, id_prefix="t0"), lsystem_tree(seed=1, depth=2, id_prefix="t1")])
    assert len(scene.index()) == len(scene)


# --- coherency checks on broken trees ----------------------------------------------------------
def _translate_subtree(e: Element, d: np.ndarray) -> None:
    for x in e.preorder():
        x.params["start"] = x.params["start"] + d
        x.params["end"] = x.params["end"] + d


@pytest.mark.parametrize("displacement", [[0.3, 0.0, 0.4], [0.0, -1e-3, 0.0], [2.0, 1.0, -2.0]])
def test_moving_a_child_gives_a_children_attached_violation_equal_to_the_displacement(displacement):
    tree = lsystem_tree(seed=0, depth=3)
    parent = [e for e in tree.of_type("branch") if e.depth == 3][1]  # a branch with sub-branches
    child = parent.children[1]
    d = np.array(displacement)
    _translate_subtree(child, d)
    v = TREE_CHECKS.violations(tree)
    assert len(v) == 1
    (only,) = v
    assert only.check == "branch.children_attached" and only.kind == "hierarchical" and only.unit == "m"
    assert only.element_id == parent.id and only.detail == f"child {child.id}"
    assert np.isclose(only.magnitude, np.linalg.norm(d), rtol=1e-12, atol=1e-15)
    assert TREE_CHECKS.measure(tree)["branch.children_attached"] == only.magnitude


def test_moving_a_child_alone_also_detaches_its_own_children():
    tree = lsystem_tree(seed=0, depth=3, branching=2)
    child = tree.children[0].children[0]
    d = np.array([0.0, 0.5, 0.0])
    child.params["start"] = child.params["start"] + d
    child.params["end"] = child.params["end"] + d
    v = TREE_CHECKS.violations(tree)
    assert {x.element_id for x in v} == {tree.children[0].id, child.id}
    assert len(v) == 1 + len(child.children)
    assert np.allclose([x.magnitude for x in v], 0.5)


def test_thicker_children_violate_children_thinner_by_the_radius_excess():
    tree = lsystem_tree(seed=1, depth=2, branching=2, radius_ratio=1.5)
    v = [x for x in TREE_CHECKS.violations(tree) if x.check == "branch.children_thinner"]
    assert len(v) == 2 + 4  # every child of every non-leaf branch
    trunk = tree.children[0]
    mine = [x.magnitude for x in v if x.element_id == trunk.id]
    assert np.allclose(mine, 0.5 * trunk.params["radius"])


def test_internal_checks_measure_degenerate_branches():
    tree = lsystem_tree(seed=1, depth=1, branching=2)
    leaf_a, leaf_b = tree.children[0].children
    leaf_a.params["end"] = leaf_a.params["start"].copy()  # zero length
    leaf_b.params["radius"] = -0.25
    by_check = {(x.check, x.element_id): x for x in TREE_CHECKS.violations(tree)}
    assert by_check[("branch.positive_length", leaf_a.id)].magnitude == pytest.approx(MIN_BRANCH_LENGTH)
    assert by_check[("branch.positive_radius", leaf_b.id)].magnitude == pytest.approx(0.25 + 1e-6)
    assert all(x.kind == "internal" for x in by_check.values() if x.check.startswith("branch.positive"))


def test_malformed_parameters_measure_as_infinitely_incoherent():
    tree = lsystem_tree(seed=1, depth=1, branching=1)
    tree.children[0].children[0].params["start"] = [1.0, 2.0]
    worst = TREE_CHECKS.measure(tree)
    assert worst["branch.positive_length"] == np.inf and worst["branch.children_attached"] == np.inf


def test_moved_trunk_violates_trunk_at_origin():
    tree = lsystem_tree(seed=1, depth=1)
    _translate_subtree(tree.children[0], np.array([0.0, 0.0, 0.2]))
    (v,) = TREE_CHECKS.violations(tree)
    assert v.check == "tree.trunk_at_origin" and np.isclose(v.magnitude, 0.2)


def test_checks_are_declared_with_units_and_docs():
    described = {d["name"]: d for d in TREE_CHECKS.describe()}
    assert {"branch.positive_length", "branch.positive_radius", "branch.children_attached", "branch.children_thinner"} <= set(described)
    assert described["branch.children_attached"]["kind"] == "hierarchical"
    assert described["branch.positive_radius"]["kind"] == "internal"
    assert all(d["unit"] == "m" and d["doc"] for d in described.values())


# --- mesh and preview ---------------------------------------------------------------------------
@pytest.mark.parametrize("sides", [3, 10, 17])
def test_mesh_has_one_watertight_outward_cylinder_per_branch(sides):
    tree = lsystem_tree(seed=6, depth=3, branching=3)
    ids, S, E, R = branch_arrays(tree)
    n = len(ids)
    mesh = tree_mesh(tree, sides=sides)
    assert mesh.vertices.shape == (n * (2 * sides + 2), 3) and mesh.faces.shape == (n * 4 * sides, 3)
    assert mesh.metadata["branch_ids"] == ids and mesh.metadata["faces_per_branch"] == 4 * sides
    per = 2 * sides + 2
    lengths = np.linalg.norm(E - S, axis=1)
    prism = 0.5 * sides * np.sin(2 * np.pi / sides) * R**2 * lengths  # volume of a regular prism
    for i in [0, 1, n // 2, n - 1]:
        faces = mesh.faces[i * 4 * sides : (i + 1) * 4 * sides] - i * per
        part = trimesh.Trimesh(mesh.vertices[i * per : (i + 1) * per], faces, process=False)
        assert part.is_watertight and part.is_winding_consistent
        assert np.isclose(part.volume, prism[i], rtol=1e-9)  # positive: normals point outwards


def test_mesh_rings_lie_on_the_branch_cylinders():
    tree = lsystem_tree(seed=2, depth=2)
    _, S, E, R = branch_arrays(tree)
    sides = 12
    V = tree_mesh(tree, sides=sides).vertices.reshape(len(S), 2 * sides + 2, 3)
    a = (E - S) / np.linalg.norm(E - S, axis=1, keepdims=True)
    rings = V[:, : 2 * sides]
    rel = rings - S[:, None]
    radial = rel - (rel @ a[..., None]) * a[:, None]
    assert np.allclose(np.linalg.norm(radial, axis=2), R[:, None], rtol=1e-12)
    assert np.allclose(V[:, -2], S) and np.allclose(V[:, -1], E)


def test_whole_tree_mesh_splits_into_one_closed_component_per_branch():
    tree = lsystem_tree(seed=0, depth=2, branching=3)
    parts = tree_mesh(tree).split(only_watertight=False)
    assert len(parts) == 13 and all(p.is_watertight and p.volume > 0 for p in parts)


def test_mesh_rejects_trees_without_usable_branches():
    with pytest.raises(BadInput, match="no 'branch'"):
        tree_mesh(Element("tree", {"origin": np.zeros(3)}))
    tree = lsystem_tree(seed=0, depth=1)
    bad = tree.children[0].children[0]
    bad.params["radius"] = "thick"
    with pytest.raises(BadInput, match=bad.id):
        tree_mesh(tree)
    with pytest.raises(BadInput):
        tree_mesh(lsystem_tree(depth=1), sides=2)


def test_tree_preview_is_a_png_showing_the_tree(tmp_path):
    out = tree_preview_png(lsystem_tree(seed=0, depth=3), tmp_path / "tree.png", size=300)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (300, 300)
        px = np.asarray(im.convert("RGB")).astype(int)
    background = px[0, 0]
    bark = np.abs(px - background).sum(axis=2) > 60
    assert 0.01 < bark.mean() < 0.5  # something is drawn, and it is not a filled square
    assert [p.name for p in tmp_path.iterdir()] == ["tree.png"]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"depth": -1},
        {"depth": 2.5},
        {"branching": 0},
        {"depth": 12, "branching": 4},
        {"trunk_length": 0.0},
        {"trunk_radius": -1.0},
        {"length_ratio": float("nan")},
        {"spread_deg": 200.0},
        {"origin": (0.0, 0.0)},
        {"origin": (0.0, np.inf, 0.0)},
        {"seed": -5},
        {"id_prefix": ""},
    ],
)
def test_tree_rejects_bad_parameters_with_badinput(kwargs):
    with pytest.raises(BadInput):
        lsystem_tree(**kwargs)
