"""The whole pipeline and its incremental form."""

from __future__ import annotations

import numpy as np
import pytest

from waterfalls.waterfall_scenes import valley_scene
from smartshapes.examples.terrain import fbm_terrain
from smartshapes.examples.waterfall_scene import example_network
from smartshapes.waterfalls.classification import FREE_FALL_TYPES, TYPES, classify
from smartshapes.waterfalls.grid import metric_terrain
from smartshapes.waterfalls.pipeline import STAGES, WaterfallScene, build_scene


def test_every_stage_is_timed_under_table_4_2_names(valley_result):
    t = valley_result.timings
    assert set(STAGES) <= set(t) and t["total"] == pytest.approx(sum(t[k] for k in STAGES))


@pytest.mark.parametrize("name", ["hugo", "frontrange", "zion", "exploradores"])
def test_types_follow_table_4_1_on_real_terrains(dem, name):
    T = dem(name)
    R = build_scene(example_network(T, seed=3, falls=2), T)
    for a in R.waterfall.arcs.values():
        k, bad = classify(a.angle, np.full(a.angle.size, 100 * a.flow / R.network.params.max_flow), a.kind == "free_fall")
        assert np.array_equal(k, a.kappa) and np.array_equal(bad, a.implausible)
        cat = {TYPES[i] in FREE_FALL_TYPES for i in a.kappa}
        assert cat == {a.kind == "free_fall"}
    assert R.check()["conservation"]["worst_m3s"] <= 1e-9


def test_example_networks_are_coherent_as_written(dem):
    T = dem("zion")
    net = example_network(T, seed=0, falls=1)
    R = build_scene(net, T)
    ch = R.check()
    assert (
        not ch["downhill"]["lowered_points"] and not ch["downhill"]["raised_points"] and not ch["loops"] and ch["downhill"]["worst_deficit_m"] <= 1e-9
    )
    assert not ch["implausible"]


def test_example_network_is_deterministic_under_its_seed(dem):
    T = dem("frontrange")
    a = example_network(T, seed=5).to_dict()
    b = example_network(T, seed=5).to_dict()
    assert a == b
    assert any(example_network(T, seed=s).to_dict() != a for s in (6, 7, 8))  # seeds give variants


def test_moving_one_point_recomputes_a_window_that_matches_a_full_rebuild():
    T, net = valley_scene()
    scene = WaterfallScene(T, net)
    p = net.points["t2"].xy + np.array([25.0, 10.0])
    R = scene.move_point("t2", p)
    assert R.dirty is not None
    r0, r1, c0, c1 = R.dirty
    assert (r1 - r0) * (c1 - c0) < 0.6 * T.shape[0] * T.shape[1]
    full = build_scene(scene.network, T)
    np.testing.assert_array_equal(R.maps.water, full.maps.water)
    np.testing.assert_allclose(R.maps.foam, full.maps.foam, atol=1e-9)
    np.testing.assert_allclose(R.maps.speed, full.maps.speed, atol=1e-9)
    assert np.nanmax(np.abs(R.adaptation.carved - full.adaptation.carved)) < 2e-2
    np.testing.assert_allclose(R.adaptation.displacement, full.adaptation.displacement, atol=1e-9)
    # the untouched arcs kept their fine paths (cache hits)
    np.testing.assert_array_equal(R.waterfall.arcs["main"].xyz, full.waterfall.arcs["main"].xyz)


def test_an_edit_that_changes_nothing_recomputes_nothing():
    T, net = valley_scene()
    scene = WaterfallScene(T, net)
    before = scene.result
    R = scene.update(net.copy())
    assert R.dirty is None and R.maps is before.maps and R.adaptation is before.adaptation


def test_scene_over_the_procedural_terrain_with_falls_builds_end_to_end():
    T = metric_terrain(fbm_terrain((97, 97), cell_size=5.0, seed=2, relief=300.0))
    net = example_network(T, seed=1, falls=2, fall_grade=0.2)
    R = build_scene(net, T)
    assert R.mesh.faces.shape[0] > 0 and R.maps.water.sum() > 0
    assert all(j["watertight"] for j in R.mesh.joins.values() if j["kind"] != "branch")
