"""Metric terrains: degree grids converted at the centre latitude, projected grids kept, overrides."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadInput
from smartshapes.waterfalls.grid import is_geographic, metres_per_degree, metric_terrain


def test_front_range_degrees_become_metres_at_its_centre_latitude(dem):
    T = dem("frontrange")
    assert T.geographic and T.source_hm.cell_size[0] < 0.001
    dx, dy = T.hm.cell_size
    # shared/data README: 3 arc-seconds = 70.9 m E-W x 92.1 m N-S at 40.15 N (within 0.5 %)
    assert dx == pytest.approx(70.9, rel=5e-3)
    assert dy == pytest.approx(92.1, rel=5e-3)
    assert T.hm.origin == (0.0, 0.0)


def test_zion_geotiff_is_geographic_and_exploradores_utm_is_kept(dem):
    Z = dem("zion")
    assert Z.geographic and Z.hm.cell_size[0] == pytest.approx(73.8, rel=5e-3)
    E = dem("exploradores")
    assert not E.geographic and E.hm.cell_size == (30.0, 30.0)
    assert E.hm.origin == E.source_hm.origin


def test_metres_per_degree_matches_the_wgs84_values():
    lon, lat = metres_per_degree(0.0)
    assert lon == pytest.approx(111319.5, abs=1.0) and lat == pytest.approx(110574.3, abs=1.0)
    lon, lat = metres_per_degree(60.0)
    assert lon == pytest.approx(55799.98, abs=1.0)


def test_cell_size_override_and_heuristic():
    hm = Heightmap(np.ones((4, 4)), cell_size=(0.001, 0.001), origin=(10.0, 45.0))
    assert is_geographic(hm)
    T = metric_terrain(hm, cell_size=25.0)
    assert T.hm.cell_size == (25.0, 25.0) and T.hm.origin == (0.0, 0.0)
    hm2 = Heightmap(np.ones((4, 4)), cell_size=(5.0, 5.0), origin=(500000.0, 4e6))
    assert not is_geographic(hm2)
    with pytest.raises(BadInput, match="cell-size"):
        metric_terrain(hm2, cell_size=-1)


def test_height_is_nan_over_voids_and_renormalised_beside_them():
    z = np.array([[1.0, 2.0, np.nan], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]])
    T = metric_terrain(Heightmap(z, cell_size=(1.0, 1.0)))
    xs, ys = T.hm.cell_centers()
    assert np.isnan(T.height(np.array([[xs[2], ys[0]]])))[0]
    # the centre of cell (0, 1) next to the void keeps its own height
    assert T.height(np.array([[xs[1], ys[0]]]))[0] == pytest.approx(2.0)
    assert T.height(np.array([[0.5 * (xs[0] + xs[1]), ys[1]]]))[0] == pytest.approx(3.5)
