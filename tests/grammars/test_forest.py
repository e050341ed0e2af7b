"""The forest grammar (thesis 3.4.4.4, Fig. 3.37): quasi-uniform by edge collapse and split; real field data."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from shared_data import require_shared
from smartshapes.errors import BadInput
from smartshapes.grammars.library.generators import forest, forest_from_points
from smartshapes.objects.lattice import rectangle_boundary
from smartshapes.grammars import Scale, Sculpt, Translate, deform, get_grammar, naive_deform
from smartshapes.grammars.library.distribution import close_pairs, coverage_excess, learn_spacing, maintain
from smartshapes.grammars.library.forest import forest_positions
from smartshapes.grammars.testing import edit_strategy, make_deformation, pick_element


def read_points(name: str):
    path = require_shared("points", name)
    lines = path.read_text(encoding="utf-8").splitlines()
    meta = dict(line[1:].split(":", 1) for line in lines if line.startswith("#"))
    window = (
        tuple(float(v) for v in meta[" window"].split()[0].split(","))
        if " window" in meta
        else tuple(float(v) for v in meta["window"].split()[0].split(","))
    )
    rows = list(csv.DictReader(line for line in lines if not line.startswith("#")))
    return rows, window


def real_forest(name: str) -> tuple:
    rows, (x0, x1, y0, y1) = read_points(name)
    P = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    pad = 1e-6 * max(x1 - x0, y1 - y0)
    B = rectangle_boundary((x0 - pad, y0 - pad), (x1 + pad, y1 + pad))
    heights = None
    if "mark" in rows[0]:
        heights = 2.0 + 0.35 * np.array([float(r["mark"]) for r in rows])  # dbh (cm) -> height (m), allometric-ish
    return forest_from_points(P, B, heights=heights, id_prefix=name.split(".")[0]), P


def names(v):
    return {x.check for x in v}


# --- analytic ------------------------------------------------------------------------------------
def test_maintain_splits_a_hole_at_its_circumcentre_and_collapses_a_short_edge():
    square = rectangle_boundary((-1.0, -1.0), (3.0, 3.0))
    # a 3x3 grid of spacing 1, centre point missing, plus a point too close to a corner
    P = np.array([[x, y] for x in range(3) for y in range(3) if (x, y) != (1, 1)] + [[0.1, 0.0]], dtype=float)
    res = maintain(P, boundary=square, d_min=0.5, r_max=0.75)
    assert not res.alive[-1] or not res.alive[0]  # the short edge collapsed
    assert len(res.inserted) == 1
    np.testing.assert_allclose(res.inserted[0], [1.0, 1.0], atol=1e-9)  # the empty circle's centre


def test_generated_forest_has_the_thesis_band_learned_from_itself():
    f = forest(500, seed=2)
    trees, P = forest_positions(f)
    d_detail, r_max = f.params["d_detail"], f.params["r_max"]
    nn = cKDTree(P[:, :2]).query(P[:, :2], k=2)[0][:, 1]
    assert nn.min() == pytest.approx(d_detail / 2)
    assert r_max == pytest.approx(d_detail / 2)  # quasi-uniform input: exactly d_detail/2 < d < d_detail
    assert get_grammar("forest").checks.violations(f) == []


def test_stretch_inserts_trees_and_squeeze_merges_them_and_naive_does_neither():
    """Fig. 3.37: a deformed distribution with newly inserted trees in the stretched regions."""
    g = get_grammar("forest")
    f = forest(300, seed=1)
    n = len(f.children)
    stretched = deform(g, f, Scale([1.7, 1.0, 1.0], [0.0, 0, 0])).root
    squeezed = deform(g, f, Scale([0.6, 0.6, 1.0], [0.0, 0, 0])).root
    assert g.checks.violations(stretched) == [] and g.checks.violations(squeezed) == []
    assert len(stretched.children) > 1.4 * n and len(squeezed.children) < 0.5 * n
    assert "forest.coverage" in names(g.checks.violations(naive_deform(g, f, Scale([1.7, 1.0, 1.0], [0.0, 0, 0]))))
    assert "forest.min_spacing" in names(g.checks.violations(naive_deform(g, f, Scale([0.6, 0.6, 1.0], [0.0, 0, 0]))))
    off = deform(g, f, Scale([1.7, 1.0, 1.0], [0.0, 0, 0]), rules_off=["forest.quasi_uniform"]).root
    assert "forest.coverage" in names(g.checks.violations(off))


def test_local_sculpt_only_changes_the_neighbourhood():
    g = get_grammar("forest")
    f = forest(400, seed=5)
    d = Sculpt([0.0, 0.0, 0.0], [4.0, 0.0, 0.0], 9.0)
    out = deform(g, f, d).root
    assert g.checks.violations(out) == []
    before = {t.id: t.params["origin"] for t in f.children}
    far = [t for t in out.children if t.id in before and np.linalg.norm(before[t.id][:2]) > 9.0 + 2 * f.params["d_detail"] + 9.0]
    assert far and all(np.array_equal(t.params["origin"], before[t.id]) for t in far)


def test_a_tree_edited_in_the_forest_bends_and_keeps_its_foot_on_the_ground():
    g = get_grammar("forest")
    f = forest(200, seed=3)
    t = f.children[len(f.children) // 2]
    top = t.params["origin"] + np.array([0, 0, t.params["height"]])
    out = deform(g, f, Sculpt(top, [1.5, 0.0, 0.0], 3.0), element=t.id).root
    assert g.checks.violations(out) == []
    nt = out.find(t.id)
    assert len(nt.of_type("branch")) >= 13  # it grew its branches
    np.testing.assert_allclose(nt.params["origin"], t.params["origin"])
    # dragging it onto a neighbour merges the neighbour into it
    trees, P = forest_positions(f)
    j = int(np.argsort(np.linalg.norm(P - t.params["origin"], axis=1))[1])
    moved = deform(g, f, Translate(P[j] - t.params["origin"]), element=t.id).root
    assert g.checks.violations(moved) == []
    assert moved.find(t.id) is not None and all(c.id != trees[j].id for c in moved.children)


# --- real data -----------------------------------------------------------------------------------
def test_real_longleaf_pines_stay_coherent_under_stretch_and_squeeze():
    """584 measured pines (Platt et al. 1988), inhomogeneous: the spacing is learned, then kept."""
    g = get_grammar("forest")
    f, P = real_forest("longleaf.csv")
    assert len(f.children) == 584
    assert g.checks.violations(f) == []
    nn = cKDTree(P).query(P, k=2)[0][:, 1]
    assert f.params["d_detail"] == pytest.approx(2 * nn.min())
    centre = [100.0, 100.0, 0.0]
    for d in (Scale([1.5, 1.5, 1.0], centre), Scale([0.7, 1.0, 1.0], centre), Sculpt(centre, [30.0, 0.0, 0.0], 60.0)):
        out = deform(g, f, d)
        assert g.checks.violations(out.root) == [], d
    grown = deform(g, f, Scale([1.5, 1.5, 1.0], centre)).root
    assert len(grown.children) > 584
    assert "forest.coverage" in names(g.checks.violations(naive_deform(g, f, Scale([1.5, 1.5, 1.0], centre))))


def test_real_cells_pattern_is_quasi_uniform_and_keeps_its_band():
    """The regular 'cells' pattern (Crick & Ripley): its learned band holds after edits."""
    g = get_grammar("forest")
    f, P = real_forest("cells.csv")
    d_detail, r_max = learn_spacing(P, np.asarray(f.params["boundary"]))
    assert (d_detail, r_max) == (f.params["d_detail"], f.params["r_max"])
    out = deform(g, f, Sculpt([0.5, 0.5, 0.0], [0.25, 0.1, 0.0], 0.5)).root
    assert g.checks.violations(out) == []
    Q = forest_positions(out)[1][:, :2]
    assert len(close_pairs(Q, d_detail / 2)[0]) == 0
    assert len(coverage_excess(Q, np.asarray(out.params["boundary"]), r_max)[0]) == 0


def test_forest_generator_refuses_bad_sizes():
    with pytest.raises(BadInput):
        forest(0)
    with pytest.raises(BadInput):
        forest(100, spacing=-1.0)


# --- random edit sequences -----------------------------------------------------------------------
@settings(max_examples=15)
@given(seed=st.integers(0, 30), edits=st.lists(edit_strategy(("sculpt", "affine", "translate", "scale", "color")), min_size=1, max_size=4))
def test_random_edit_sequences_keep_the_forest_coherent(seed, edits):
    g = get_grammar("forest")
    state = forest(120, seed=seed)
    for tool, which, u in edits:
        ids = [c.id for c in state.children]
        eid = pick_element(ids, which)
        target = state if eid is None else state.find(eid)
        d = make_deformation(tool, g.anchor(target), u, 8.0)
        state = deform(g, state, d, element=eid).root
        v = g.checks.violations(state)
        assert v == [], f"after {tool} on {eid or 'the forest'}: {[str(x) for x in v[:3]]}"


# --- branches of neighbouring trees --------------------------------------------------------------
def _all_pairs_depth(trees):
    """Brute force: every capsule of every tree against every capsule of every other tree."""
    from smartshapes.grammars.geometry import segment_distance
    from smartshapes.grammars.library.crowns import tree_capsules

    S, E, R, own = tree_capsules(trees)
    I, J = np.triu_indices(len(R), 1)
    keep = own[I] != own[J]
    I, J = I[keep], J[keep]
    dep = R[I] + R[J] - segment_distance(S[I], E[I], S[J], E[J])
    out = {}
    for i, j, x in zip(own[I].tolist(), own[J].tolist(), dep.tolist()):
        if x > 0:
            k = (min(i, j), max(i, j))
            out[k] = max(out.get(k, 0.0), x)
    return out


def test_crown_collisions_on_the_grid_match_brute_force_and_templates():
    from smartshapes.grammars.library.crowns import template_capsules, tree_collisions
    from smartshapes.grammars.library.tree import tree_template

    f = forest_from_points(*_raw_points(60), untangle=False)
    trees = f.children
    got = {(i, j): x for i, j, x in tree_collisions(trees)}
    want = _all_pairs_depth(trees)
    assert got.keys() == want.keys() and all(abs(got[k] - want[k]) < 1e-12 for k in got)
    assert len(want) > 0  # crowds of raw templates do meet
    for t, (S, E, R) in zip(trees[:15], template_capsules(trees[:15])):  # the vectorised turtle reads the templates exactly
        br = [b for b in tree_template(t).descendants() if b.type == "branch"]
        np.testing.assert_allclose(S + t.params["origin"], [b.params["start"] for b in br], atol=1e-12)
        np.testing.assert_allclose(R, [b.params["radius"] for b in br], atol=1e-15)


def _raw_points(n):
    from smartshapes.objects.lattice import hex_points

    P, outline = hex_points(n, 3.0, rng=np.random.default_rng(9))
    return P, outline


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_generated_forests_start_with_no_two_crowns_intersecting(seed):
    from smartshapes.grammars.library.crowns import tree_collisions

    raw = forest_from_points(*_raw_points(300), seed=seed, untangle=False)
    f = forest_from_points(*_raw_points(300), seed=seed)
    assert len(tree_collisions(raw.children)) > 5  # what the generator used to give
    assert tree_collisions(f.children) == [] and f.params["crown_overlap"] == 0.0
    assert get_grammar("forest").checks.violations(f) == []


def _crown_depth(f, a, b):
    from smartshapes.grammars.library.crowns import tree_collisions

    got = [x for i, j, x in tree_collisions([f.find(a), f.find(b)])]
    return got[0] if got else 0.0


def test_a_tree_bent_into_its_neighbour_stops_short_of_its_branches():
    g = get_grammar("forest")
    f = forest(200, seed=3)
    trees, P = forest_positions(f)
    i = len(trees) // 2
    j = int(np.argsort(np.linalg.norm(P - P[i], axis=1))[1])
    t, nb = trees[i], trees[j]
    top = t.params["origin"] + np.array([0, 0, 0.75 * t.params["height"]])
    push = (P[j] - P[i]) * np.array([1.0, 1.0, 0.0])
    d = Sculpt(top, 0.9 * push, 3.5)  # would carry the crown most of the way into the neighbour's
    out = deform(g, f, d, element=t.id).root
    assert g.checks.violations(out) == []
    assert _crown_depth(out, t.id, nb.id) <= _crown_depth(f, t.id, nb.id) + 1e-9
    # it did bend towards the neighbour, only less than the same edit of the tree alone, which goes into it
    from smartshapes.grammars.library.crowns import tree_collisions
    from smartshapes.grammars.library.tree import tree_template

    alone = deform(get_grammar("tree"), tree_template(t), d).root
    alone.id = t.id
    assert tree_collisions([alone, nb])[0][2] > _crown_depth(f, t.id, nb.id) + 0.01
    ends = lambda e: np.array([b.params["end"] for b in e.of_type("branch")]).mean(axis=0)
    u = push / np.linalg.norm(push)
    moved = (ends(out.find(t.id)) - ends(tree_template(t))) @ u
    free = (ends(alone) - ends(tree_template(t))) @ u
    assert 0.1 * free < moved < 0.95 * free


@pytest.mark.parametrize("seed", [1, 4])
def test_a_squeeze_never_pushes_two_crowns_into_each_other(seed):
    from smartshapes.grammars.library.crowns import tree_collisions
    from smartshapes.grammars.library.distribution import maintain

    g = get_grammar("forest")
    f = forest(300, seed=seed)
    d = Scale([0.6, 0.6, 1.0], [0.0, 0.0, 0.0])
    out = deform(g, f, d).root
    assert g.checks.violations(out) == []
    assert tree_collisions(out.children) == []
    # the distribution alone (feet kept d_detail / 2 apart, crowns ignored) does push crowns together
    trees, P = forest_positions(f)
    res = maintain(
        d(P)[:, :2],
        boundary=d(np.column_stack([f.params["boundary"], np.zeros(len(f.params["boundary"]))]))[:, :2],
        d_min=0.5 * f.params["d_detail"],
        r_max=f.params["r_max"],
    )
    kept = [trees[k] for k in np.flatnonzero(res.alive)]
    O = np.column_stack([res.positions[res.alive], np.zeros(len(kept))])
    assert len(tree_collisions(kept, origins=O)) >= 1
