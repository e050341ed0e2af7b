"""Gradient noise (examples.noise) and the procedural terrain (examples.terrain)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadInput
from smartshapes.examples.noise import fbm2, perlin1, perlin2, ridged2
from smartshapes.examples.terrain import fbm_terrain, hillshade, terrain_colors, terrain_preview_png, valley_mask

seeds = st.integers(0, 2**32 - 1)


# --- noise ----------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(seed=seeds, ij=st.lists(st.tuples(st.integers(-10_000, 10_000), st.integers(-10_000, 10_000)), min_size=1, max_size=20))
def test_perlin2_is_zero_at_integer_lattice_points(seed, ij):
    x, y = np.array(ij, dtype=np.float64).T
    assert np.array_equal(perlin2(x, y, seed=seed), np.zeros(len(ij)))


@settings(max_examples=40, deadline=None)
@given(seed=seeds, i=st.lists(st.integers(-10_000, 10_000), min_size=1, max_size=20))
def test_perlin1_is_zero_at_integers(seed, i):
    assert np.array_equal(perlin1(np.array(i, dtype=np.float64), seed), np.zeros(len(i)))


@pytest.mark.parametrize("seed", [0, 1, 7, 12345])
def test_perlin_is_bounded_by_one_and_uses_its_range(seed):
    rng = np.random.default_rng(99)
    x, y = rng.uniform(-500, 500, (2, 200_000))
    n2 = perlin2(x, y, seed=seed)
    n1 = perlin1(x, seed)
    assert np.abs(n2).max() <= 1.0 and np.abs(n1).max() <= 1.0
    assert np.abs(n2).max() > 0.8 and np.abs(n1).max() > 0.6  # not a degenerate, tiny signal
    assert abs(n2.mean()) < 0.02 and 0.15 < n2.std() < 0.5  # zero-mean gradient noise


def test_perlin_is_continuous_small_steps_give_small_changes():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-50, 50, (2, 50_000))
    h = 1e-6
    for dx, dy in [(h, 0.0), (0.0, h), (h, -h)]:
        jump = np.abs(perlin2(x + dx, y + dy, seed=4) - perlin2(x, y, seed=4))
        assert jump.max() < 10 * h  # Lipschitz: the gradient of the noise is bounded
    assert np.abs(perlin1(x + h, 4) - perlin1(x, 4)).max() < 10 * h


def test_perlin_slope_is_continuous_across_lattice_cell_edges():
    # the quintic fade makes the noise C2: one-sided slopes at x = integer agree
    y = np.linspace(0.05, 9.95, 200)
    x = np.full_like(y, 3.0)
    h = 1e-5
    left = (perlin2(x, y, seed=2) - perlin2(x - h, y, seed=2)) / h
    right = (perlin2(x + h, y, seed=2) - perlin2(x, y, seed=2)) / h
    assert np.abs(left - right).max() < 1e-3
    assert np.abs(left).max() > 0.1  # the test would be vacuous on a flat edge


def test_perlin_is_deterministic_and_seeds_differ():
    x, y = np.meshgrid(np.linspace(0, 7.3, 40), np.linspace(0, 5.1, 30))
    a = perlin2(x, y, seed=5)
    assert np.array_equal(a, perlin2(x, y, seed=5))
    assert not np.allclose(a, perlin2(x, y, seed=6))
    t = np.linspace(0.1, 20, 100)
    assert np.array_equal(perlin1(t, 5), perlin1(t, 5)) and not np.allclose(perlin1(t, 5), perlin1(t, 6))


def test_perlin_broadcasts_and_returns_scalars_for_scalars():
    x = np.linspace(0, 3, 7)[:, None]
    y = np.linspace(0, 2, 5)[None, :]
    assert perlin2(x, y, seed=0).shape == (7, 5)
    assert np.ndim(perlin2(0.5, 0.25, seed=0)) == 0 and np.ndim(perlin1(0.5, 0)) == 0
    assert float(perlin2(0.5, 0.25, seed=0)) == perlin2(np.array([0.5]), np.array([0.25]), seed=0)[0]


def test_perlin_has_period_256():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 10, (2, 1000))
    assert np.allclose(perlin2(x + 256, y - 512, seed=8), perlin2(x, y, seed=8), atol=1e-9)


def test_fbm_with_one_octave_is_perlin_and_stays_in_range():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-30, 30, (2, 20_000))
    assert np.allclose(fbm2(x, y, octaves=1, seed=3), perlin2(x, y, seed=3))
    f = fbm2(x, y, octaves=8, seed=3)
    assert np.abs(f).max() <= 1.0 and f.std() > 0.05
    r = ridged2(x, y, octaves=5, seed=3)
    assert r.min() >= 0.0 and r.max() <= 1.0 and r.max() > 0.8


def test_fbm_adds_detail_with_octaves():
    x = np.linspace(0, 4, 2001)
    y = np.full_like(x, 0.37)
    rough1 = np.abs(np.diff(fbm2(x, y, octaves=1, seed=0), 2)).mean()
    rough6 = np.abs(np.diff(fbm2(x, y, octaves=6, seed=0), 2)).mean()
    assert rough6 > 3 * rough1


@pytest.mark.parametrize(
    "call",
    [
        lambda: perlin2([0.5, np.nan], [0.5, 0.5], seed=0),
        lambda: perlin2([0.5, 1.5], [0.5, 0.5, 0.5], seed=0),
        lambda: perlin2(0.5, 0.5, seed=-1),
        lambda: perlin2(0.5, 0.5, seed=1.5),
        lambda: perlin1("abc", 0),
        lambda: fbm2(0.5, 0.5, octaves=0),
        lambda: fbm2(0.5, 0.5, lacunarity=0.0),
        lambda: ridged2(0.5, 0.5, gain=-1.0),
        lambda: fbm2(0.5, 0.5, gain="x"),
    ],
)
def test_noise_rejects_bad_input_with_badinput(call):
    with pytest.raises(BadInput):
        call()


# --- terrain --------------------------------------------------------------------------------
def test_terrain_is_deterministic_under_seed_and_seeds_differ():
    a = fbm_terrain((65, 65), seed=11)
    assert np.array_equal(a.z, fbm_terrain((65, 65), seed=11).z)
    b = fbm_terrain((65, 65), seed=12)
    assert np.abs(a.z - b.z).mean() > 10.0


@settings(max_examples=10, deadline=None)
@given(seed=seeds, relief=st.floats(1.0, 5000.0), rows=st.integers(8, 80), cols=st.integers(8, 80))
def test_terrain_is_finite_and_spans_exactly_the_requested_relief(seed, relief, rows, cols):
    hm = fbm_terrain((rows, cols), seed=seed, relief=relief, cell_size=5.0)
    assert isinstance(hm, Heightmap) and hm.shape == (rows, cols) and hm.cell_size == (5.0, 5.0)
    assert np.all(np.isfinite(hm.z))
    assert hm.z.min() == 0.0
    assert np.isclose(hm.z.max(), relief, rtol=1e-12)


@settings(max_examples=10, deadline=None)
@given(seed=seeds)
def test_carved_valley_is_lower_than_the_rest(seed):
    hm = fbm_terrain((97, 97), seed=seed)
    mask = valley_mask(hm)
    assert 0.05 < mask.mean() < 0.3
    assert hm.z[mask].mean() < 0.6 * hm.z[~mask].mean()


@settings(max_examples=10, deadline=None)
@given(seed=seeds)
def test_valley_floor_drains_south(seed):
    hm = fbm_terrain((97, 97), seed=seed)
    xs, ys = hm.cell_centers()
    floor = hm.sample(np.asarray(hm.meta["valley_center_x"]), ys)  # north (row 0) to south
    assert floor[-1] < floor[0] - 0.1 * 250.0
    assert np.mean(np.diff(floor) <= 1e-9) > 0.9  # downhill almost everywhere along the valley
    # the valley bottom is the lowest ground across the map at most rows
    lowest_col = np.argmin(hm.z, axis=1)
    near = np.abs(xs[lowest_col] - hm.meta["valley_center_x"]) <= hm.meta["valley_half_width"]
    assert near.mean() > 0.8


def test_terrain_without_valley_has_no_valley_metadata():
    hm = fbm_terrain((33, 33), seed=2, valley=False)
    assert "valley_center_x" not in hm.meta and np.isclose(np.ptp(hm.z), 250.0)
    with pytest.raises(BadInput, match="valley"):
        valley_mask(hm)


def test_origin_moves_the_grid_not_the_landscape():
    a = fbm_terrain((33, 40), seed=4)
    b = fbm_terrain((33, 40), seed=4, origin=(1000.0, -500.0))
    assert np.array_equal(a.z, b.z)
    assert b.extent == (1000.0, 1000.0 + 400.0, -500.0, -500.0 + 330.0)
    assert np.allclose(b.meta["valley_center_x"], a.meta["valley_center_x"] + 1000.0)


def test_ridged_weight_changes_the_terrain():
    smooth = fbm_terrain((65, 65), seed=5, ridged=0.0, valley=False)
    ridgy = fbm_terrain((65, 65), seed=5, ridged=1.0, valley=False)
    assert np.abs(smooth.z - ridgy.z).mean() > 10.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"shape": (1, 10)},
        {"shape": "big"},
        {"cell_size": 0.0},
        {"relief": -3.0},
        {"relief": float("nan")},
        {"ridged": 1.5},
        {"seed": -1},
        {"octaves": 0},
    ],
)
def test_terrain_rejects_bad_parameters_with_badinput(kwargs):
    with pytest.raises(BadInput):
        fbm_terrain(**kwargs)


def test_hillshade_of_a_plane_is_lambert_cosine():
    s = 0.5  # z = s * x rises eastwards: the slope faces west
    xs = np.arange(20) * 2.0
    hm = Heightmap(np.tile(s * (xs + 1.0), (10, 1)), cell_size=2.0)
    alt = np.radians(30.0)
    west = hillshade(hm, azimuth=270.0, altitude=30.0)
    expected = (s * np.cos(alt) + np.sin(alt)) / np.sqrt(1 + s * s)
    assert np.allclose(west, expected)
    east = hillshade(hm, azimuth=90.0, altitude=30.0)
    assert np.allclose(east, max(0.0, (-s * np.cos(alt) + np.sin(alt)) / np.sqrt(1 + s * s)))
    flat = hillshade(Heightmap(np.zeros((5, 5))), altitude=45.0)
    assert np.allclose(flat, np.sin(np.radians(45.0)))


def test_hillshade_of_the_terrain_is_in_unit_range():
    shade = hillshade(fbm_terrain((65, 65), seed=1))
    assert shade.shape == (65, 65) and shade.min() >= 0.0 and shade.max() <= 1.0 and shade.std() > 0.05


def test_terrain_colors_paint_the_valley_darker_green_than_the_summits():
    hm = fbm_terrain((65, 65), seed=3)
    rgb = terrain_colors(hm)
    assert rgb.shape == (65, 65, 3) and rgb.dtype == np.uint8
    top = np.unravel_index(np.argmax(hm.z), hm.shape)
    bottom = np.unravel_index(np.argmin(hm.z), hm.shape)
    assert rgb[bottom][1] > rgb[bottom][0]  # green dominates on the valley floor
    assert rgb[top].min() > rgb[bottom].min()  # brighter near summits (snow)


def test_terrain_preview_is_a_png_written_atomically(tmp_path):
    hm = fbm_terrain((65, 50), seed=0)
    out = terrain_preview_png(hm, tmp_path / "t.png")
    with Image.open(out) as im:
        assert im.format == "PNG" and im.mode == "RGB"
        assert max(im.size) >= 512 and im.size[0] % 50 == 0 and im.size[1] % 65 == 0
    assert [p.name for p in tmp_path.iterdir()] == ["t.png"]  # no temporary file left behind
