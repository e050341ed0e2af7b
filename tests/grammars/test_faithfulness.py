"""Faithfulness of interpreted edits (thesis 3.4.5.3): distance between the raw and the interpreted deformation."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.grammars.library.generators import forest
from smartshapes.grammars import Colour, Scale, Sculpt, Translate, deform, get_grammar
from smartshapes.grammars.library.tree import grammar_tree


def test_a_rigid_global_edit_is_perfectly_faithful():
    g = get_grammar("tree")
    fa = deform(g, grammar_tree(seed=1, depth=3), Translate([1.0, 2.0, 0.5])).faithfulness
    assert fa.rms == pytest.approx(0.0, abs=1e-12) and fa.max == pytest.approx(0.0, abs=1e-12)
    assert fa.relative == pytest.approx(0.0, abs=1e-12) and fa.measured > 0


def test_a_sculpt_is_less_faithful_than_its_raw_version_and_more_with_a_larger_brush():
    """A global sculpt bends branch axes, which the grammar keeps straight: the distance is the bend."""
    g = get_grammar("tree")
    tree = grammar_tree(seed=2, depth=3)
    small = deform(g, tree, Sculpt([0.0, 0.0, 3.0], [0.8, 0.0, 0.0], 1.0)).faithfulness
    large = deform(g, tree, Sculpt([0.0, 0.0, 3.0], [0.8, 0.0, 0.0], 20.0)).faithfulness
    assert small.rms > 0 and 0 < small.relative < 1
    assert large.rms < small.rms  # a broad, nearly affine brush bends nothing


def test_a_local_edit_measures_the_bend_of_the_subtree():
    g = get_grammar("tree")
    tree = grammar_tree(seed=3, depth=3)
    b = tree.of_type("branch")[4]
    res = deform(g, tree, Translate([0.5, 0.0, 0.0]), element=b.id)
    # raw: the subtree translated; interpreted: its start stays on the parent, so every sample differs
    assert res.faithfulness.rms > 0.05
    assert res.faithfulness.measured == 5 * len(list(b.preorder()))


def test_distribution_edits_count_inserted_and_removed_elements():
    g = get_grammar("forest")
    f = forest(200, seed=1)
    fa = deform(g, f, Scale([0.6, 0.6, 1.0], [0.0, 0.0, 0.0])).faithfulness
    assert fa.removed > 10
    fa = deform(g, f, Scale([1.6, 1.0, 1.0], [0.0, 0.0, 0.0])).faithfulness
    assert fa.inserted > 10


def test_paint_faithfulness_is_measured_on_colours():
    g = get_grammar("tree")
    tree = grammar_tree(seed=1, depth=2)
    fa = deform(g, tree, Colour([1.0, 0.0, 0.0], [0.0, 0.0, 2.0], 20.0)).faithfulness
    assert fa.quantity == "colours"
    assert fa.rms > 0  # the raw stroke also paints the bark, the rule does not
    d = fa.to_dict()
    assert set(d) >= {"rms", "max", "relative", "measured", "inserted", "removed"}
    assert isinstance(str(fa), str) and np.isfinite(d["rms"])
