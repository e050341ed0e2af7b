"""The issue-13 measurements (realism.measure_scene) measure what they say."""

from __future__ import annotations

import dataclasses

import numpy as np

from smartshapes.waterfalls.realism import failures, measure_scene, with_nodata_patches


def _with_carved(R, carved):
    A = dataclasses.replace(R.adaptation, carved=carved, deformation=carved - R.terrain.z)
    return dataclasses.replace(R, adaptation=A)


def test_measures_read_the_terrain_change(valley_result):
    R = valley_result
    z = R.terrain.z
    base = measure_scene(_with_carved(R, z.copy()))
    assert base["deepest_carve_m"] == 0 and base["p95_change_m"] == 0 and base["raised_pct"] == 0
    carved = z.copy()
    carved[3, 3] -= 40.0  # one cell dug 40 m
    carved[5:9, 5:9] += 2.0  # 16 cells raised 2 m
    m = measure_scene(_with_carved(R, carved))
    assert np.isclose(m["deepest_carve_m"], 40.0)
    assert np.isclose(m["raised_pct"], 100 * 16 / np.isfinite(z).sum())
    assert m["changed_cells"] == 17
    assert any(f.startswith("deepest_carve_m") for f in failures(m))


def test_water_gap_is_the_distance_of_the_column_from_bed_to_depth(valley_result):
    R = valley_result
    w = R.maps.water
    carved = R.adaptation.carved.copy()
    carved[w] = R.maps.surface[w] - 0.5 * R.maps.depth[w]  # half full: no gap
    assert measure_scene(_with_carved(R, carved))["water_gap_m"] < 1e-4
    carved[w] = R.maps.surface[w] + 5.0  # water buried 5 m under its bed
    assert np.isclose(measure_scene(_with_carved(R, carved))["water_gap_m"], 5.0, atol=1e-4)
    carved[w] = R.maps.surface[w] - R.maps.depth[w] - 3.0  # water floating 3 m above bed + depth
    assert np.isclose(measure_scene(_with_carved(R, carved))["water_gap_m"], 3.0, atol=1e-4)


def test_nodata_patches_are_masked_in(dem):
    hm = dem("exploradores").source_hm
    out = with_nodata_patches(hm, seed=3, patches=4, radius_cells=5)
    added = np.isnan(out.z) & np.isfinite(hm.z)
    assert 4 * 50 < added.sum() <= 4 * np.pi * 36
    assert len(out.meta["nodata_patches"]) == 4
    assert np.array_equal(out.z[~np.isnan(out.z)], hm.z[~np.isnan(out.z)])


# ------------------------------------------------------------------------------------------
# Issue 13, "Done when": example + build on every shared real DEM, and at other cell sizes
# ------------------------------------------------------------------------------------------

import pytest  # noqa: E402

from shared_data import require_shared  # noqa: E402
from smartshapes.core.io import load_heightmap  # noqa: E402
from smartshapes.examples.waterfall_scene import example_network  # noqa: E402
from smartshapes.waterfalls.grid import metric_terrain  # noqa: E402
from smartshapes.waterfalls.pipeline import build_scene  # noqa: E402
from smartshapes.waterfalls.realism import TARGETS  # noqa: E402
from waterfalls.waterfall_scenes import DEMS  # noqa: E402

CASES = [
    ("hugo", None, False),
    ("frontrange", None, False),
    ("zion", None, False),
    ("exploradores", None, False),
    ("exploradores", None, True),  # with nodata patches masked in
    ("zion", 100.0, True),  # the same grids taken at other cell sizes: 100 m, 30 m, 3 m with nodata
    ("frontrange", 30.0, False),
    ("hugo", 3.0, True),
    ("exploradores", 3.0, True),
]


@pytest.mark.parametrize("name, cell, nodata", CASES, ids=[f"{n}-{c or 'file'}m{'-nodata' if d else ''}" for n, c, d in CASES])
def test_example_and_build_meet_the_realism_targets(name, cell, nodata):
    hm = load_heightmap(require_shared("terrain", DEMS[name]))
    if nodata:
        hm = with_nodata_patches(hm, seed=1)
    T = metric_terrain(hm, cell_size=cell)
    R = build_scene(example_network(T, seed=0), T)
    m = measure_scene(R)
    assert not failures(m), (failures(m), {k: m[k] for k in TARGETS})
    assert m["water_cells"] > 0 and m["mesh_vertices_over_nodata"] == 0
    # the riverbeds are real: some terrain was carved, and nothing far from the water moved
    assert m["changed_cells"] > 0


def test_cli_example_then_build_meets_the_targets(tmp_path):
    from smartshapes.cli import main
    from smartshapes.waterfalls.controllers import load_scene

    dem = require_shared("terrain", DEMS["frontrange"])
    scene = tmp_path / "scene.json"
    assert main(["waterfalls", "example", "--terrain", str(dem), "-o", str(scene)]) == 0
    assert main(["waterfalls", "build", str(scene), "--terrain", str(dem), "-o", str(tmp_path / "out")]) == 0
    T = metric_terrain(load_heightmap(dem))
    R = build_scene(load_scene(scene), T)
    assert not failures(measure_scene(R))
    carved = np.load(tmp_path / "out" / "terrain.npy")
    np.testing.assert_allclose(carved, R.adaptation.carved, atol=1e-3, equal_nan=True)
