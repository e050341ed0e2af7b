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
