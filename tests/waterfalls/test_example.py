"""``waterfalls example`` follows the drainage: channels, falls where steep, pools in depressions, cuts at dams."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.core.heightmap import Heightmap
from smartshapes.examples.waterfall_scene import d8_accumulation, example_network
from smartshapes.waterfalls.classification import ARCHETYPES, FREE_FALL_TYPES, TYPES
from smartshapes.waterfalls.controllers import polygon_contains
from smartshapes.waterfalls.grid import metric_terrain
from smartshapes.waterfalls.pipeline import build_scene
from smartshapes.waterfalls.realism import TARGETS, failures, measure_scene

ONE_RIVER = {k: v for k, v in TARGETS.items() if k != "spearman_flow_width"}  # one flow: no rank correlation


def _valley(rows=120, cols=61, cell=5.0, tilt=0.03, side=0.25):
    """A V valley running north to south (row 0 north), draining out of the south edge."""
    r = np.arange(rows)[:, None]
    c = np.arange(cols)[None, :]
    return 100.0 + tilt * cell * (rows - r) + side * cell * np.abs(c - cols // 2), cell


def _terrain(z, cell):
    return metric_terrain(Heightmap(z, cell_size=(cell, cell), source="synthetic"))


def test_a_cliff_on_the_channel_becomes_a_free_fall():
    z, cell = _valley()
    z[:60] += 40.0  # a 40 m step between rows 59 and 60: 83 degrees over one cell
    T = _terrain(z, cell)
    net = example_network(T, falls=1)
    falls = [c for c in net.controllers.values() if c.type == "free_fall"]
    assert len(falls) == 1
    top, bot = (net.points[p] for p in falls[0].points)
    rt, _ = T.cell_of(top.xy[None])
    rb, _ = T.cell_of(bot.xy[None])
    assert rt[0] <= 59 < rb[0]  # it spans the step
    R = build_scene(net, T)
    fa = R.waterfall.arcs[falls[0].id]
    assert TYPES[int(fa.kappa[0])] in FREE_FALL_TYPES
    steepest_contact = max(ARCHETYPES[TYPES.index(t), 0] for t in TYPES if t not in FREE_FALL_TYPES)
    assert fa.angle[0] > steepest_contact
    assert not failures(measure_scene(R), ONE_RIVER)


def test_a_gentle_channel_gets_no_fall():
    z, cell = _valley()
    net = example_network(_terrain(z, cell), falls=3)
    assert not any(c.type == "free_fall" for c in net.controllers.values())


def test_a_shallow_depression_on_the_channel_becomes_a_pool_at_its_spill_level():
    z, cell = _valley()
    R_, C_ = np.mgrid[0:120, 0:61]
    bowl = np.maximum(0.0, 6.0 * (1 - ((R_ - 60) / 8.0) ** 2 - ((C_ - 30) / 5.0) ** 2))
    z = z - bowl  # up to 6 m deep, within max_pool_depth
    T = _terrain(z, cell)
    f, _, _ = d8_accumulation(z, (cell, cell))
    net = example_network(T)
    pools = [c for c in net.controllers.values() if c.type == "pool"]
    assert len(pools) == 1
    lake = (f - z > 1e-3) & (bowl > 0)
    assert pools[0].level == pytest.approx(float(f[lake].max()), abs=0.05)
    # the pool covers the depression: every cell centre of it lies inside the contour
    P = np.array([net.points[p].xy for p in pools[0].points])
    xs, ys = T.hm.cell_centers()
    rr, cc = np.nonzero(lake)
    assert polygon_contains(P, np.column_stack([xs[cc], ys[rr]])).all()
    R = build_scene(net, T)
    m = measure_scene(R)
    assert not failures(m, ONE_RIVER)
    assert R.waterfall.pool_depth[pools[0].id] >= 0.9 * float((f - z)[lake].max())  # as deep as the depression


def test_a_dam_deeper_than_any_pool_cuts_the_channel_instead():
    z, cell = _valley()
    z[70:72] += 40.0  # a DEM "dam" across the valley: a 30+ m deep lake would form behind it
    T = _terrain(z, cell)
    f, _, _ = d8_accumulation(z, (cell, cell))
    net = example_network(T, max_pool_depth=12.0)
    assert not any(c.type == "pool" for c in net.controllers.values())
    R = build_scene(net, T)
    lake = f - z > 1.5
    assert lake.any() and not (R.maps.water & lake).any()  # no water floats over the filled lake
    assert not failures(measure_scene(R), ONE_RIVER)


@pytest.mark.parametrize("cell", [1.0, 10.0, 100.0])
def test_flows_follow_the_drainage_area_at_any_cell_size(cell):
    z, _ = _valley()
    z = 100 + (z - 100) * cell / 5.0  # the same shape at another scale
    # a tributary valley from the east, joining at row 80
    r = np.arange(120)[:, None]
    c = np.arange(61)[None, :]
    trib = 100 + 0.03 * cell * (120 - 80) + 0.25 * cell * np.abs(r - 80 + 0.3 * (c - 30)) + 0.03 * cell * (c - 30)
    z = np.where(c > 33, np.minimum(z, trib), z)
    T = _terrain(z, cell)
    net = example_network(T)
    R = build_scene(net, T)
    flows = sorted(a.flow for a in R.graph.arcs)
    assert flows[-1] > flows[0]  # the trunk carries more than a head reach
    # the biggest flow is runoff x the area upstream of its controller's last cell
    area_km2 = d8_accumulation(z, (cell, cell))[2].max() * cell * cell / 1e6
    assert flows[-1] <= 0.02 * area_km2 * 1.0001
    assert flows[-1] >= 0.02 * area_km2 * 0.3
    assert not failures(measure_scene(R))


# ------------------------------------------------------------------------------------------
# Sparse control points (issue 13, item 6): the channels drawn as a user would draw them
# ------------------------------------------------------------------------------------------


def test_simplify_channel_keeps_the_ends_the_bends_and_the_depressions():
    from smartshapes.examples.waterfall_scene import simplify_channel

    # an L-shaped channel of 10 m cells: 40 cells east, then 40 cells south
    xy = np.array([(10.0 * i, 0.0) for i in range(40)] + [(390.0, -10.0 * k) for k in range(1, 41)])
    off = np.zeros(len(xy))
    K = simplify_channel(xy, off, np.full(len(xy), 5.0))
    assert K[0] == 0 and K[-1] == len(xy) - 1 and 39 in K  # the corner is a control point
    assert len(K) <= 8  # two straight runs need few points (the spline check adds a few at the bend)
    off[60:64] = 1.2  # a filled pit: the water stands 1.2 m above the terrain there
    K2 = simplify_channel(xy, off, np.full(len(xy), 5.0), tol_offset=0.5)
    assert any(60 <= k < 64 for k in K2)
    # the cardinal spline through the kept points stays within the tolerance of every cell
    from smartshapes.examples.waterfall_scene import _poly_dist
    from smartshapes.waterfalls.controllers import cardinal_spline

    dense, _ = cardinal_spline(xy[K2], 64)
    assert _poly_dist(xy, dense).max() <= 5.0


def test_simplify_channel_splits_spans_whose_spline_crosses_nodata_or_climbs():
    from smartshapes.examples.waterfall_scene import simplify_channel

    xy = np.column_stack([10.0 * np.arange(50), np.zeros(50)])
    tol = np.full(50, 5.0)
    assert len(simplify_channel(xy, np.zeros(50), tol)) == 2
    hole = lambda P: np.abs(P[:, 0] - 245.0) > 3.0  # noqa: E731  a nodata gap the chord would cross
    K = simplify_channel(xy, np.zeros(50), tol, ok=hole)
    assert len(K) > 2
    # a bank the straight chord would climb: the terrain under the spline 5 m above the profile
    height = np.linspace(200.0, 150.0, 50)
    ground = lambda P: np.interp(P[:, 0], xy[:, 0], height) + 5.0 * (np.abs(P[:, 0] - 250.0) < 15.0)  # noqa: E731
    K = simplify_channel(xy, np.zeros(50), tol, height=height, tol_height=1.0, ground=ground)
    assert len(K) > 2


def test_example_controllers_are_sparse_where_the_grid_resolves_the_channel(dem):
    """On a grid finer than the channel's relief (the Front Range SRTM resampled to 23 m cells),
    the contacts need at most 60 % of one point per D8 cell; the scene still meets every target."""
    from scipy import ndimage

    T0 = dem("frontrange")
    zz = ndimage.zoom(T0.z, 512 / T0.shape[0], order=1)
    dx, dy = T0.hm.cell_size
    T = metric_terrain(Heightmap(zz, cell_size=(dx * T0.shape[1] / zz.shape[1], dy * T0.shape[0] / zz.shape[0]), source="frontrange x3.6"))
    net = example_network(T, seed=0)
    dense = example_network(T, seed=0, spacing=1)  # one control point per D8 cell
    pts = lambda n: sum(len(c.points) for c in n.controllers.values() if c.type == "contact")  # noqa: E731
    assert pts(net) <= 0.6 * pts(dense)
    assert not failures(measure_scene(build_scene(net, T)))
