"""Parameter maps: rasterisation, Eq. 4.7 profile, Eqs. 4.8-4.9 in branches, stable fluids in pools."""

from __future__ import annotations

import numpy as np
import pytest

from waterfalls.waterfall_scenes import plane_terrain
from smartshapes.waterfalls.classification import APPEARANCE
from smartshapes.waterfalls.maps import masked_gaussian, rasterize_mesh, stable_fluid
from smartshapes.waterfalls.mesh import IntegrationMesh


def _one_triangle_mesh(values):
    V = np.array([[2.0, 2.0, 1.0], [18.0, 2.0, 2.0], [2.0, 18.0, 3.0]])
    attrs = {k: np.asarray(values, float) for k in ("flow", "speed", "foam", "rocks", "waves", "halfwidth", "depth")}
    attrs["type"] = np.zeros(3, int)
    attrs["velocity"] = np.zeros((3, 2))
    return IntegrationMesh(V, np.array([[0, 1, 2]]), attrs, np.array([0]), [("c", "contact")])


def test_rasterisation_interpolates_linearly_inside_the_triangle_only():
    T = plane_terrain((20, 20))
    M = _one_triangle_mesh([0.0, 1.0, 0.0])
    r = rasterize_mesh(M, T)
    xs, ys = T.hm.cell_centers()
    X, Y = np.meshgrid(xs, ys)
    inside = (X >= 2) & (Y >= 2) & (X + Y <= 20)
    assert np.array_equal(r["part"] >= 0, inside)
    np.testing.assert_allclose(r["foam"][inside], ((X - 2) / 16)[inside], atol=1e-9)
    np.testing.assert_allclose(r["surface"][inside], (1 + (X - 2) / 16 + 2 * (Y - 2) / 16)[inside], atol=1e-9)


def test_contact_speed_falls_linearly_from_the_centre_line_to_the_banks(valley_result):
    R = valley_result
    m = R.maps
    kinds = m.kind
    sp = np.hypot(*m.speed)
    c = kinds == 0
    assert sp[c].max() > 0 and sp[c].min() >= 0
    # banks (cells touching dry land) are slower than the centre on average
    from scipy.ndimage import binary_erosion

    inner = binary_erosion(m.water, iterations=1)
    assert sp[c & ~inner].mean() < sp[c & inner].mean()


def test_branch_speed_interpolates_the_ribbon_end_velocities(valley_result):
    R = valley_result
    m = R.maps
    br = m.kind == 1
    assert br.any()
    sp = np.hypot(*m.speed)
    ends = [a.speed.max() for a in R.waterfall.arcs.values() if "a2" in (a.origin, a.end)]
    assert 0 < sp[br].max() <= max(ends) * (1 + 1e-6)  # a convex combination (Eq. 4.8) never exceeds its constraints (float32 maps)


def test_stable_fluid_keeps_walls_closed_and_carries_the_inflow():
    h, w = 24, 36
    yy, xx = np.mgrid[0:h, 0:w]
    mask = (xx - 18) ** 2 / 16**2 + (yy - 12) ** 2 / 10**2 <= 1
    forced = np.zeros_like(mask)
    fv = np.zeros((2, h, w))
    forced[11:14, 3:6] = True
    fv[0][11:14, 3:6] = 4.0
    forced[11:14, 30:33] = True
    fv[0][11:14, 30:33] = 4.0
    V = stable_fluid(mask, forced & mask, fv, steps=30)
    sp = np.hypot(*V)
    assert (sp[~mask] == 0).all()
    assert sp[mask].max() <= 4.0 + 1e-6  # no energy created
    assert V[0][mask].mean() > 0.05 and (V[0][12, 6:30] > 0).all()  # the stream crosses the pool eastwards


def test_masked_filter_changes_values_only_near_type_transitions():
    v = np.zeros((20, 20))
    v[:, 10:] = 1.0
    mask = np.ones_like(v, bool)
    mask[:3] = False
    out = masked_gaussian(v, mask, 1.5)
    assert np.isnan(out[:3]).all()
    np.testing.assert_allclose(out[3:, :4], 0.0, atol=1e-6)
    np.testing.assert_allclose(out[3:, 16:], 1.0, atol=1e-6)
    assert 0.2 < out[10, 10] < 0.8


def test_appearance_maps_take_table_4_1_values_away_from_transitions(valley_result):
    m = valley_result.maps
    t = m.type
    from scipy.ndimage import binary_erosion

    for k in np.unique(t[(t >= 0) & (t < 10)]):
        core = binary_erosion(t == k, iterations=4) & (m.kind == 0)
        if core.any():
            np.testing.assert_allclose(np.median(m.foam[core]), APPEARANCE[k, 0], atol=1e-6)
            np.testing.assert_allclose(np.median(m.rocks[core]), APPEARANCE[k, 1], atol=1e-6)


# --------------------------------------------------------------------------------------------
# Particles (Table 4.1) and the splash emitters at the fall ends (4.2.4)
# --------------------------------------------------------------------------------------------

#: flows (m^3/s, max_flow 10) of one free fall of each type: ribbon, plunge, ledge, cataract
FALL_FLOWS = {"ribbon": 1.0, "plunge": 2.0, "ledge": 5.0, "cataract": 8.0}


@pytest.fixture(scope="module")
def cliff_falls():
    from waterfalls.waterfall_scenes import cliff_fall_network, cliff_terrain

    from smartshapes.waterfalls.pipeline import build_scene

    T = cliff_terrain()
    return {name: build_scene(cliff_fall_network("fall", flow=f), T) for name, f in FALL_FLOWS.items()}


@pytest.mark.parametrize("name", list(FALL_FLOWS))
def test_particles_map_is_the_table_4_1_value_inside_a_fall_of_each_type(cliff_falls, name):
    from scipy.ndimage import binary_dilation

    from smartshapes.waterfalls.classification import TYPES
    from smartshapes.waterfalls.maps import rasterize_falls

    R = cliff_falls[name]
    fall = R.waterfall.arcs["f"]
    assert TYPES[int(fall.kappa[0])] == name
    val = APPEARANCE[TYPES.index(name), 3]
    raw, foot = rasterize_falls(R.mesh, R.terrain)
    reach = int(np.ceil(3 * R.network.params.filter_cells)) + 1
    # the fall's own cells (not the strip from its lip section, shared with the contact above),
    # out of the filter's reach of anything else: exactly the table value
    own = foot & (np.abs(raw - val) < 1e-6)
    core = own & ~binary_dilation((R.maps.water | foot) & ~own, structure=np.ones((3, 3), bool), iterations=reach)
    assert core.sum() >= 10
    np.testing.assert_allclose(R.maps.particles[core], val, atol=1e-6)


def test_particles_map_is_zero_on_contacts_away_from_the_falls(cliff_falls):
    from scipy.ndimage import binary_dilation

    from smartshapes.waterfalls.maps import rasterize_falls

    for R in cliff_falls.values():
        m = R.maps
        _, foot = rasterize_falls(R.mesh, R.terrain)
        reach = int(np.ceil(3 * R.network.params.filter_cells)) + 1
        far = (m.kind == 0) & ~binary_dilation(foot, structure=np.ones((3, 3), bool), iterations=reach)
        assert far.sum() > 100 and (APPEARANCE[np.unique(m.type[far]), 3] == 0).all()
        assert (m.particles[far] == 0).all()
        assert (m.particles[~(m.water | foot)] == 0).all()  # nothing on dry land outside the falls


def test_particles_change_only_near_type_transitions_like_foam(cliff_falls):
    m = cliff_falls["cataract"].maps
    assert m.particles.dtype == np.float32 and m.particles.shape == m.foam.shape
    assert 0 < m.particles.max() <= 1.0 and m.particles.min() >= 0.0
    vals = np.unique(np.round(m.particles[m.particles > 0], 6))
    assert 1.0 in vals and len(vals) > 3  # the table value and a filtered transition


def test_one_splash_emitter_per_fall_at_its_end(cliff_falls, valley_result):
    for R in list(cliff_falls.values()) + [valley_result]:
        falls = [a for a in R.waterfall.arcs.values() if a.kind == "free_fall"]
        e = R.mesh.emitters
        assert sorted(e.controller) == sorted(a.controller for a in falls) and len(e) == len(falls)
        for k, cid in enumerate(e.controller):
            end = R.waterfall.arcs[cid].xyz[-1]
            assert np.linalg.norm(e.position[k] - end) <= R.terrain.cell
            v = e.velocity[k]
            assert v[2] < 0 and np.linalg.norm(v) >= R.waterfall.arcs[cid].speed[0]  # falling, faster than at the lip
        assert R.emitters is e


def test_splash_rate_is_flow_times_particles_and_grows_with_flow(cliff_falls):
    from smartshapes.waterfalls.classification import TYPES

    rates, flows = [], []
    for name in FALL_FLOWS:
        e = cliff_falls[name].mesh.emitters
        np.testing.assert_allclose(e.rate, e.flow * APPEARANCE[e.type, 3])
        assert TYPES[int(e.type[0])] == name
        rates.append(float(e.rate[0]))
        flows.append(float(e.flow[0]))
    assert np.all(np.diff(flows) > 0) and np.all(np.diff(rates) >= 0) and rates[-1] > rates[1] > 0
    json = cliff_falls["ledge"].mesh.emitters.to_json()
    assert json[0]["type"] == "ledge" and len(json[0]["position"]) == 3 and json[0]["rate"] == pytest.approx(5.0 * 0.5)


def test_water_narrower_than_a_cell_covers_its_cells_by_the_fraction_it_covers():
    """A 0.4 m ribbon on 1 m cells: no clamp to a number of cells, fractional coverage instead."""
    T = plane_terrain((20, 40))
    xs, ys = T.hm.cell_centers()
    y0 = ys[10]  # along the centres of row 10
    n = 9
    x = np.linspace(2.0, 38.0, n)
    h = 0.2
    V = np.concatenate([np.column_stack([x, np.full(n, y0 + s), np.full(n, 5.0)]) for s in (h, 0.0, -h)])
    L, C, R = np.arange(n), np.arange(n, 2 * n), np.arange(2 * n, 3 * n)
    F = []
    for i in range(n - 1):
        F += [[L[i], C[i], C[i + 1]], [L[i], C[i + 1], L[i + 1]], [C[i], R[i], R[i + 1]], [C[i], R[i + 1], C[i + 1]]]
    attrs = {k: np.zeros(3 * n) for k in ("flow", "speed", "foam", "rocks", "waves")}
    attrs.update(
        type=np.full(3 * n, 5),
        velocity=np.zeros((3 * n, 2)),
        halfwidth=np.full(3 * n, h),
        depth=np.full(3 * n, 1.0),
        section=np.concatenate([np.zeros(n), np.ones(n), np.zeros(n)]),
    )
    M = IntegrationMesh(V, np.array(F), attrs, np.zeros(len(F), int), [("c", "contact")])
    r = rasterize_mesh(M, T, samples=8)
    cols = (xs > 3) & (xs < 37)
    cov = r["coverage"][10, cols]
    np.testing.assert_allclose(cov, 2 * h, atol=1 / 8 + 1e-9)  # 0.4 of each cell, to one sample row
    assert r["centre"][10, cols].all() and not r["centre"][9].any() and not r["centre"][11].any()
    # the cell's mean bed depth: the triangular section (mean depth zeta / 2) over the wet fraction
    np.testing.assert_allclose(r["bed"][10, cols], 2 * h * 0.5, atol=0.03)
    assert (r["coverage"][[9, 11]] == 0).all()  # the neighbouring rows stay dry
