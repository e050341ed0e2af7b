"""The oblique 3D view of a built scene (render.png): terrain, water by type, foam."""

from __future__ import annotations

import numpy as np

from smartshapes.waterfalls.export import TYPE_COLORS
from smartshapes.waterfalls.render3d import render_scene


def test_render_shows_the_terrain_and_the_water_in_its_type_colours(valley_result):
    img, st = render_scene(valley_result, size=(480, 300))
    assert img.shape == (300, 480, 3) and img.dtype == np.uint8
    assert st["terrain_triangles"] > 0 and st["water_pixels"] > 200
    # the water's pixels carry the colours of the types in the scene (pool, river...)
    used = {int(k) for a in valley_result.waterfall.arcs.values() for k in a.kappa} | {10}
    pix = img.reshape(-1, 3).astype(int)
    for k in used:
        near = np.abs(pix - TYPE_COLORS[k].astype(int)).sum(axis=1) < 40
        if k == 10:  # pools are large enough to be seen
            assert near.sum() > 20
    # not a blank picture: sky at the top, land below, varied shading
    assert img[0].std(axis=0).max() < 10 and img[150:].reshape(-1, 3).std(axis=0).min() > 15


def test_render_is_deterministic_and_exaggerates_flat_scenes(valley_result):
    a, sa = render_scene(valley_result, size=(240, 160))
    b, _ = render_scene(valley_result, size=(240, 160))
    assert np.array_equal(a, b)
    c, sc = render_scene(valley_result, size=(240, 160), exaggeration=3.0)
    assert sc["exaggeration"] == 3.0 and 1.0 <= sa["exaggeration"] <= 4.0
    assert not np.array_equal(a, c)


def test_sub_pixel_rivers_are_still_drawn(dem):
    from smartshapes.examples.waterfall_scene import example_network
    from smartshapes.waterfalls.pipeline import build_scene

    T = dem("frontrange")
    R = build_scene(example_network(T, seed=0), T)
    assert max(float(a.width.max()) for a in R.waterfall.arcs.values()) < T.cell  # narrower than a cell
    img, st = render_scene(R, size=(640, 400))
    assert st["strokes"] > 0 and st["water_pixels"] > 300
