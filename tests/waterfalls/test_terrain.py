"""Terrain adaptation: riverbeds below the water, banks above, the far field untouched, overhangs."""

from __future__ import annotations

import numpy as np
import pytest

from waterfalls.waterfall_scenes import exploradores_network, hugo_network
from smartshapes.examples.waterfall_scene import example_network
from smartshapes.waterfalls.distance import edt
from smartshapes.waterfalls.pipeline import build_scene
from smartshapes.waterfalls.poisson import laplacian_residual
from smartshapes.waterfalls.terrain import adapt_terrain


def _assert_carving(R):
    """The terrain-change contract: beds at or under the water, bounded by the riverbed, banks
    never lowered, the far field untouched, nodata kept, the band harmonic where not bounded."""
    T, m, A = R.terrain, R.maps, R.adaptation
    p = R.network.params
    t = p.bank_transition
    z = T.z
    valid = np.isfinite(z)
    water = m.water
    assert water.any()
    d = A.carved - z
    zeta = m.depth
    # riverbeds: never raised above the terrain, never cut deeper than zeta (1 + t)
    assert (d[water] <= 1e-5).all()
    assert (d[water] >= -zeta[water] * (1 + t) - 1e-4).all()
    # where the bound did not bite, the bed lies at or under the water surface (a cell the
    # water only partly covers keeps its dry part: its mean height is that much higher)
    free_bed = water & ~A.bounded
    dry_part = (1 - m.coverage) * np.maximum(z - m.surface, 0)
    assert (A.carved[free_bed] <= (m.surface + dry_part)[free_bed] + 1e-3).all()
    dist, _, _ = edt(water, T.hm.cell_size)
    from scipy.ndimage import maximum_filter

    from smartshapes.waterfalls.distance import nearest_within

    # the nearest water as the adaptation finds it (a brushfire within the influence distance,
    # which breaks ties between equally near water cells its own way: bounds with the deepest around)
    _, near = nearest_within(water, valid, T.hm.cell_size, p.metres(T.cell)["influence"] + T.cell)
    nr, nc = np.divmod(np.maximum(near, 0), z.shape[1])
    zn = maximum_filter(zeta[nr, nc], size=5)
    # banks: never lowered, raised at most t times the nearest riverbed depth
    bank = A.bank
    assert bank.any()
    assert (d[bank] >= -1e-5).all() and (d[bank] <= t * zn[bank] + 1e-4).all()
    # banks below the water are raised towards it (the water is held in)
    low = bank & (z < m.surface[nr, nc]) & ~A.bounded
    assert (A.carved[low] >= m.surface[nr, nc][low] - 1e-3).all()
    # the band moves at most t times the nearest riverbed depth
    assert (np.abs(d[A.free]) <= t * zn[A.free] + 1e-4).all()
    # beyond the influence distance nothing moved
    infl = p.metres(T.cell)["influence"]
    far = valid & (dist > infl)
    assert far.any()
    assert np.abs(A.carved[far] - z[far]).max() <= 1e-6
    # nodata stays nodata
    assert np.isnan(A.carved[~valid]).all()
    # the deformation is harmonic in the free band, away from the bounded cells
    from scipy.ndimage import binary_dilation

    res = laplacian_residual(np.nan_to_num(A.deformation), ~A.free, valid)
    near_bound = binary_dilation(A.bounded, iterations=1)
    scale = max(1.0, np.nanmax(np.abs(A.deformation)))
    check = A.free & ~near_bound
    assert np.abs(res[check]).max() < 2e-2 * scale


def test_valley_is_carved_and_left_alone_elsewhere(valley_result):
    _assert_carving(valley_result)


@pytest.mark.parametrize("name", ["hugo", "frontrange", "zion", "exploradores"])
def test_real_terrains_are_carved_under_example_networks(dem, name):
    T = dem(name)
    net = example_network(T, seed=0)
    if name == "hugo":  # a 55 x 76 basin: keep a far field inside the grid
        net.params = net.params.with_(influence_cells=8.0)
    _assert_carving(build_scene(net, T))


@pytest.mark.parametrize("make, name", [(hugo_network, "hugo"), (exploradores_network, "exploradores")])
def test_real_terrains_are_carved_under_hand_placed_networks(dem, make, name):
    net = make()
    if name == "hugo":
        net.params = net.params.with_(influence_cells=8.0)
    _assert_carving(build_scene(net, dem(name)))


def test_small_terrain_details_survive_outside_the_riverbed(valley_result):
    R = valley_result
    z, A = R.terrain.z, R.adaptation
    # the deformation is smooth (harmonic): the terrain's own roughness is kept in the band
    from scipy.ndimage import binary_dilation

    band = A.free & ~binary_dilation(A.bounded, iterations=1)
    lap = lambda a: a[1:-1, 1:-1] * 4 - a[:-2, 1:-1] - a[2:, 1:-1] - a[1:-1, :-2] - a[1:-1, 2:]  # noqa: E731
    inner = band[1:-1, 1:-1]
    np.testing.assert_allclose(lap(A.carved)[inner], lap(z)[inner], atol=5e-2)


def test_overhang_displacement_is_a_flipped_s_around_each_fall(dem):
    R = build_scene(exploradores_network(), dem("exploradores"))
    A, W = R.adaptation, R.waterfall
    fall = W.arcs["fall"]
    u = fall.xyz[-1, :2] - fall.xyz[0, :2]
    u /= np.linalg.norm(u)
    along = A.displacement[0] * u[0] + A.displacement[1] * u[1]
    lam = R.network.params.metres(R.terrain.cell)["overhang"]
    assert along.max() == pytest.approx(lam, rel=1e-5)  # +lambda u at the top of the fall (float32 solve)
    assert along.min() == pytest.approx(-lam, rel=1e-5)  # -lambda u at the foot, in the pool
    r, c = R.terrain.cell_of(fall.xyz[[0, -1], :2])
    top_side = along[max(r[0] - 2, 0) : r[0] + 3, c[0] - 2 : c[0] + 3].max()
    assert top_side > 0


def test_window_update_matches_a_full_solve(valley_result):
    R = valley_result
    T, m, W, p = R.terrain, R.maps, R.waterfall, R.network.params
    rows, cols = T.shape
    win = (20, rows - 20, 30, cols - 30)
    again = adapt_terrain(T, m, W, p, window=win, previous=R.adaptation)
    assert np.nanmax(np.abs(again.carved - R.adaptation.carved)) < 1e-2


def test_carving_is_bounded_by_the_riverbed_even_for_water_far_below_the_terrain():
    """A river the user put 40 m under a plane: the thesis's exact constraints would dig a 40 m
    trench; ours cut at most zeta (1 + bank_transition) and leave the rest of the terrain."""
    from waterfalls.waterfall_scenes import net_from, plane_terrain

    T = plane_terrain((80, 80), cell=2.0, slope=(0.0, -0.05), z0=100.0)
    xs, ys = T.hm.cell_centers()
    h = lambda x, y: float(T.height(np.array([[x, y]]))[0])  # noqa: E731
    pts = {f"p{i}": (xs[40], ys[r], h(xs[40], ys[r]) - 40.0) for i, r in enumerate((5, 40, 75))}
    net = net_from(pts, [("r", "contact", ["p0", "p1", "p2"], {"flow": 20.0})])
    R = build_scene(net, T)
    A, m = R.adaptation, R.maps
    d = A.carved - T.z
    zeta = float(R.waterfall.arcs["r"].depth.max())
    t = net.params.bank_transition
    assert -d.min() <= zeta * (1 + t) + 1e-4  # not 40 m
    assert d.max() <= 1e-5 + t * zeta
    assert A.bounded[m.water].all()  # every bed cell hit its bound: the water stays buried, measured as a gap
    from smartshapes.waterfalls.realism import measure_scene

    assert measure_scene(R)["water_gap_m"] > 30


def test_the_literal_eq_4_6_keeps_one_width_whatever_the_flow(valley):
    from smartshapes.waterfalls.realism import measure_scene

    T, net = valley
    lit = net.copy()
    lit.params = lit.params.with_(hydraulics="eq46")
    R = build_scene(lit, T)
    W = R.waterfall
    c = T.cell
    lo, hi = lit.params.min_width_cells * c, lit.params.max_width_cells * c
    for a in W.arcs.values():
        if a.kind == "contact":
            np.testing.assert_allclose(a.width, np.clip(4.0 / (lit.params.k_speed * a.slope), lo, hi), rtol=1e-9)
    rho_lit = measure_scene(R)["spearman_flow_width"]
    rho_geo = measure_scene(build_scene(net, T))["spearman_flow_width"]
    assert rho_geo >= 0.99 and not rho_lit >= 0.5  # Fig. 4.8 needs widths that grow with flow
