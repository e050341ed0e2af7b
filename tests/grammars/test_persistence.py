"""Persistent editing (thesis 3.4.3.5, 3.4.4.7, Fig. 3.42)."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.grammars.library.generators import forest
from smartshapes.grammars.library.generators import scene
from smartshapes.grammars import Scale, Sculpt, deform, get_grammar, set_persistent
from smartshapes.grammars.persistence import rigid_residual, shape_signature


def test_rigid_residual_is_zero_for_rigid_motions_only():
    A = np.random.default_rng(0).normal(size=(10, 3))
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert rigid_residual(A, A @ R.T + [1, 2, 3]) < 1e-12
    assert rigid_residual(A, A * [1.2, 1, 1]) > 1e-3


def _local_then_global(persistent: bool, tree_id: str):
    g = get_grammar("forest")
    f = forest(260, seed=7)
    t = f.find(tree_id)
    top = t.params["origin"] + np.array([0, 0, 0.8 * t.params["height"]])
    local = deform(g, f, Sculpt(top, [1.2, 0.6, 0.0], 3.0), element=tree_id, persistent=persistent).root
    shape = shape_signature(local.find(tree_id))
    squeeze = Scale([0.55, 0.55, 1.0], np.r_[np.asarray(f.params["boundary"]).mean(axis=0), 0.0])
    after = deform(g, local, squeeze).root
    assert g.checks.violations(after) == []
    survivor = next((e for e in after.children if e.id == tree_id), None)
    return shape, survivor, g


def test_a_persistent_tree_keeps_its_shape_through_a_global_redistribution():
    """Fig. 3.42 (c) vs (d): without the tag the re-dispatch destroys the edit, with it the tree keeps its shape."""
    f = forest(260, seed=7)
    lost = None
    for t in f.children[len(f.children) // 3 :]:
        shape, survivor, _ = _local_then_global(False, t.id)
        if survivor is None:
            lost = t.id
            break
    assert lost is not None, "the squeeze merges a third of the trees; some edited tree must be merged away"
    shape, survivor, g = _local_then_global(True, lost)
    assert survivor is not None and survivor.persistent
    assert rigid_residual(shape, shape_signature(survivor)) < 1e-9


def test_a_persistent_tree_in_a_scene_survives_a_global_gesture():
    g = get_grammar("scene")
    s = scene(seed=2, trees=300, houses=4, birds=40)
    forest_el = s.children[0]
    t = forest_el.children[10]
    top = t.params["origin"] + np.array([0, 0, 0.8 * t.params["height"]])
    local = deform(g, s, Sculpt(top, [0.0, 1.4, 0.0], 3.0), element=t.id, persistent=True).root
    shape = shape_signature(local.find(t.id))
    after = deform(g, local, Scale([0.6, 0.6, 1.0], [0.0, 0.0, 0.0])).root
    assert g.checks.violations(after) == []
    assert rigid_residual(shape, shape_signature(after.find(t.id))) < 1e-9


def test_set_persistent_names_missing_ids():
    f = forest(50, seed=1)
    set_persistent(f, [f.children[0].id])
    assert f.children[0].persistent
    with pytest.raises(Exception, match="no element with id"):
        set_persistent(f, "nope")
