"""Issue 14 / Fig. 3.20: roads and rivers painted with a color; elements follow its GCFs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import wasserstein_distance

from smartshapes.worldbrush import Graph, World, brush, move, paste, pipette, rect_zone
from smartshapes.errors import BadInput
from smartshapes.worldbrush.color import Color
from smartshapes.worldbrush.descriptors import segment_distances
from smartshapes.worldbrush.graphs import lay_stencil
from smartshapes.worldbrush.io import load_segments_csv
from shared_data import require_shared


def _road_village(seed=0):
    """Houses 3-8 m off a winding road through a 100 x 100 m square (and nowhere else), at least 5 m apart."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 100, 60)
    road = np.column_stack([x, 50 + 18 * np.sin(x / 16.0)])
    g = Graph("road", road)
    cand = rng.random((20000, 2)) * 100
    d = segment_distances(cand, g.segments())
    houses = []
    for p in cand[(d > 3) & (d < 8)]:
        if all(np.hypot(*(p - q)) > 5 for q in houses):
            houses.append(p)
    return World((0, 100, 0, 100), ["house"], np.array(houses), np.zeros(len(houses), int), graphs=[g])


@pytest.fixture(scope="module")
def village():
    ex = _road_village()
    c = pipette(ex, rect_zone(0, 0, 100, 100), "village").calibrated(rng=np.random.default_rng(0))
    return ex, c


def test_the_pipette_keeps_the_road_and_activates_its_significant_gcf(village):
    ex, c = village
    assert "gcf:house:road" in c.active and len(c.graphs["graphs"]) == 1
    again = Color.from_dict(c.to_dict())
    assert again.graphs == c.graphs


def test_a_pasted_road_carries_its_gcf(village):
    ex, c = village
    d_ex = segment_distances(ex.xy, ex.segments("road"))
    ours, csr = [], []
    for s in range(3):
        out, rep = paste(World((0, 200, 0, 200), ["house"]), c, rect_zone(0, 0, 200, 200), rng=np.random.default_rng(s))
        segs = out.segments("road")
        assert rep["graphs_laid"] >= 1 and len(segs) > 0
        ours.append(wasserstein_distance(segment_distances(out.xy, segs), d_ex))
        C = np.random.default_rng(9 + s).random((len(out), 2)) * 200
        csr.append(wasserstein_distance(segment_distances(C, segs), d_ex))
        assert abs(len(out) / (4 * len(ex)) - 1) <= 0.1
    assert np.mean(ours) < 0.25 * np.mean(csr)


def test_mirrored_copies_keep_the_road_network_connected():
    stencil = {"size": [10.0, 10.0], "graphs": [{"type": "road", "points": [[0.0, 3.0], [10.0, 6.0]]}]}
    laid = lay_stencil(stencil, rect_zone(0, 0, 40, 10))
    assert len(laid) == 1 and laid[0].points[0].tolist() == [0.0, 3.0] and laid[0].points[-1].tolist() == [40.0, 3.0]


def test_copper_points_keep_their_distance_to_the_laid_lineaments(points_world):
    ex = points_world("copper")
    lines = load_segments_csv(require_shared("points", "copper_lines.csv"), graph_type="lineament")
    ex = World(ex.extent, ex.types, ex.xy, ex.kind, graphs=lines)
    x0, x1, y0, y1 = ex.extent
    c = pipette(ex, rect_zone(x0, y0, x1, y1), "copper", interactions="point:pcf:point,point:gcf:lineament").calibrated(rng=np.random.default_rng(0))
    d_ex = segment_distances(ex.xy, ex.segments())
    W = 2 * (x1 - x0), 2 * (y1 - y0)
    ours, csr = [], []
    for s in range(8):  # 3 seeds were too few: one uniform pattern by chance near the lines moved the baseline by 1/3
        out, _ = paste(World((0, W[0], 0, W[1]), ex.types), c, rect_zone(0, 0, *W), rng=np.random.default_rng(s))
        segs = out.segments()
        ours.append(wasserstein_distance(segment_distances(out.xy, segs), d_ex))
        C = np.random.default_rng(40 + s).random((len(out), 2)) * W
        csr.append(wasserstein_distance(segment_distances(C, segs), d_ex))
    assert np.mean(ours) < 0.7 * np.mean(csr)


def test_a_brushed_road_is_laid_and_the_houses_follow_it(village):
    ex, c = village
    stroke = np.array([[10.0, 20.0], [100.0, 60.0], [190.0, 30.0]])
    out, rep = brush(World((0, 200, 0, 100), ["house"]), c, stroke, 15.0, rng=np.random.default_rng(0), graph="road")
    assert len(out.graphs) == 1 and np.array_equal(out.graphs[0].points, stroke)
    d = segment_distances(out.xy, out.segments("road"))
    assert len(out) > 20 and np.median(d) < 9.0  # inside 15 m dabs, houses keep 3-8 m off the road


def test_a_move_carries_the_road_inside_the_selection(village):
    ex, c = village
    w = ex.with_extent((0, 200, 0, 100))
    out, rep = move(w, rect_zone(0, 0, 100, 100), (100.0, 0.0), rng=np.random.default_rng(0), color=c, steps=8)
    assert rep["graphs_carried"] == 1
    seg = out.segments("road")
    assert seg[:, :, 0].min() >= 100 - 1e-9 and seg[:, :, 0].max() <= 200 + 1e-9


def test_a_color_pasted_along_an_existing_river_keeps_that_river():
    """The demo's riverbank paste: rocks learned with the exemplar's river, pasted in a corridor
    along another world's river, follow that river; its polyline is not cut into stencil pieces."""
    import shapely
    from shapely.geometry import LineString

    from smartshapes.examples.world import river_polyline, village_world
    from smartshapes.worldbrush import Graph, pipette
    from smartshapes.worldbrush.zones import Zone

    ex = village_world(0)
    W, H = ex.extent[1], ex.extent[3]
    bank = pipette(ex, rect_zone(0, 0, W, H), "riverbank", types=["rock"], interactions="rock:gcf:river").calibrated(
        rng=np.random.default_rng(0), iterations=6, repeats=1
    )
    assert bank.graphs.get("graphs")  # the stencil holds the exemplar's river
    big = (0.0, 2 * W, 0.0, 2 * H)
    river = river_polyline(big, 1)
    world = World(big, ["house", "tree", "rock"], graphs=[Graph("river", river)])
    corridor = Zone(shapely.intersection(LineString(river).buffer(12.0), shapely.box(0, 0, 2 * W, 2 * H)))
    out, rep = paste(world, bank, corridor, rng=np.random.default_rng(0))
    assert rep["graphs_laid"] == 0 and len(out.graphs) == 1 and np.allclose(out.graphs[0].points, world.graphs[0].points)
    d = segment_distances(out.points("rock"), out.segments("river"))
    assert len(d) > 20 and np.median(d) < 8.0
    # asked for, the color's own (mirror-laid) river replaces the world's inside the zone
    out2, rep2 = paste(world, bank, corridor, rng=np.random.default_rng(0), graphs="replace")
    inside = lambda w: sum(LineString(g.points).intersection(corridor.geometry).length for g in w.graphs)  # noqa: E731
    assert inside(out2) < 0.5 * inside(world)
    with pytest.raises(BadInput, match="graphs must be"):
        paste(world, bank, corridor, rng=np.random.default_rng(0), graphs="yes")


def test_rocks_pasted_along_another_river_spread_along_it_instead_of_clumping():
    """The demo's riverbank color (default interactions: the rocks' PCF and their GCF to the river),
    pasted in a corridor along another river: the rocks line the whole river as in the exemplar.

    With the homogeneous PCF the river's concentration was counted twice (once by the GCF, once
    as clustering in the PCF): three or four clumps, half of the river's 40 m stretches without a
    rock and an index of dispersion of the counts per stretch of 17-30 (exemplar: 1.35). The
    PCF over the factors' own (:func:`color._inhomogeneous_pcfs`) gives 100 % and 0.5-2.7 (seeds 0-5).
    """
    import shapely
    from shapely.geometry import LineString, Point

    from smartshapes.examples.world import river_polyline, village_world
    from smartshapes.worldbrush import Graph, pipette
    from smartshapes.worldbrush.zones import Zone

    def per_stretch(w, river, length=40.0):
        line = LineString(river)
        k = int(line.length // length)
        s = np.array([line.project(Point(p)) for p in w.points("rock")])
        return np.histogram(s, bins=k, range=(0, k * length))[0]

    ex = village_world(0)
    W, H = ex.extent[1], ex.extent[3]
    c_ex = per_stretch(ex, [g.points for g in ex.graphs if g.type == "river"][0])
    bank = pipette(ex, rect_zone(0, 0, W, H), "riverbank", types=["rock"]).calibrated(rng=np.random.default_rng(0))
    assert set(bank.active) == {"pcf:rock:rock", "gcf:rock:river"}
    big = (0.0, 2 * W, 0.0, 2 * H)
    for s in range(4):
        river = river_polyline(big, 1 + s)
        world = World(big, ["house", "tree", "rock"], graphs=[Graph("river", river)])
        corridor = Zone(shapely.intersection(LineString(river).buffer(12.0), shapely.box(0, 0, *big[1::2])))
        out, _ = paste(world, bank, corridor, rng=np.random.default_rng(s))
        c = per_stretch(out, river)
        assert (c > 0).mean() >= 0.85, f"seed {s}: rocks on {(c > 0).mean():.0%} of the river's 40 m stretches"
        assert c.var() / c.mean() <= max(6.0, 4 * c_ex.var() / c_ex.mean()), (
            f"seed {s}: rocks clump along the river (dispersion {c.var() / c.mean():.1f})"
        )
