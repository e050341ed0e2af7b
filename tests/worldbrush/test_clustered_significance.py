"""A clustered type is not "following" a graph it happens to lie near (issue 14, the seed-7 forest).

The significance test (thesis 3.3.5.1) assumes independent elements; trees come in groves, and a
GCF of three groves that fell by chance 20-50 m from a river scored 6.8 noise units, was switched
on, and a forest brushed 140 m from another river then painted 2 trees instead of 35. The score of
GCF / MCF is now divided by the chi2 level of its own pattern toroidally shifted (shift_dispersion).
"""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString

from smartshapes.examples.world import river_polyline, village_world
from smartshapes.worldbrush import Graph, World, brush, pipette, rect_zone
from smartshapes.worldbrush.descriptors import gcf_histogram, significance


def _gcf_scores(P, zone, lines):
    naive, corrected = [], []
    for seg in lines:
        g = gcf_histogram(P, seg, zone)
        naive.append(significance(g, dispersion=1.0))
        corrected.append(significance(g))
    return np.array(naive), np.array(corrected)


def _random_lines(extent, n, rng):
    x0, x1, y0, y1 = extent
    a, b = rng.random((n, 2)), rng.random((n, 2))
    return [np.array([[x0 + a[i, 0] * (x1 - x0), y0 + a[i, 1] * (y1 - y0), x0 + b[i, 0] * (x1 - x0), y0 + b[i, 1] * (y1 - y0)]]) for i in range(n)]


def test_poisson_elements_keep_their_noise_level_and_their_power():
    rng = np.random.default_rng(0)
    zone = rect_zone(0, 0, 100, 100)
    P = rng.random((200, 2)) * 100
    g = gcf_histogram(P, np.array([[0.0, 50.0, 100.0, 50.0]]), zone)
    assert 1.0 <= g.dispersion < 1.6, g.dispersion
    # independent elements five times as dense within 10 m of a road: still found (the shift
    # test costs power against bands: a shifted band is a band again; the naive score is ~40)
    road = np.array([[0.0, 50.0, 100.0, 50.0]])
    for s in range(5):
        r = np.random.default_rng(s)
        Q = np.vstack([r.random((200, 2)) * 100, r.random((160, 2)) * [100, 20] + [0, 40]])
        assert significance(gcf_histogram(Q, road, zone)) > 3, s


def test_redwood_is_not_significant_against_random_lines_but_rocks_along_a_river_are(points_world):
    """Real clustered data (redwood seedlings) against lines that have nothing to do with it."""
    w = points_world("redwood")
    zone = rect_zone(*[w.extent[i] for i in (0, 2, 1, 3)])
    naive, corrected = _gcf_scores(w.points("point"), zone, _random_lines(w.extent, 30, np.random.default_rng(1)))
    assert np.mean(corrected >= 3.0) <= 0.1, (np.mean(naive >= 3.0), np.mean(corrected >= 3.0))
    assert np.mean(naive >= 3.0) > np.mean(corrected >= 3.0)
    # the example world's rocks do follow its river, and keep a clear score, for every seed
    for seed in range(6):
        ex = village_world(seed)
        c = pipette(ex, rect_zone(*[ex.extent[i] for i in (0, 2, 1, 3)]), "all")
        assert c.significance()["gcf:rock:river"] > 3, seed
        assert "gcf:rock:river" in c.active


@pytest.mark.parametrize("seed", range(10))
def test_a_brushed_forest_has_its_exemplar_density_for_every_seed(seed):
    """The demo's brush (seed 7 painted 2 trees in 10 dabs): density within 20% of the exemplar's."""
    rng = np.random.default_rng(seed)
    ex = village_world(seed)
    W, H = ex.extent[1], ex.extent[3]
    forest = pipette(ex, rect_zone(0.6 * W, 0.0, W, 0.4 * H), "forest", types=["tree"]).calibrated(rng=rng, iterations=6, repeats=1)
    big = (0.0, 2 * W, 0.0, 2 * H)
    world = World(big, ["house", "tree", "rock"], graphs=[Graph("river", river_polyline(big, seed + 1))])
    stroke = np.array([[1.0 * W, 1.75 * H], [1.35 * W, 1.55 * H], [1.75 * W, 1.7 * H]])
    _, rep = brush(world, forest, stroke, 0.12 * H, rng=rng)
    added = sum(d["added"] for d in rep["dabs"])
    ratio = added / LineString(stroke).buffer(0.12 * H).area / forest.intensity["tree"]
    assert 0.8 <= ratio <= 1.2, (forest.active, added, ratio)
