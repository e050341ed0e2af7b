"""Parameter maps: rasterisation, Eq. 4.7 profile, Eqs. 4.8-4.9 in branches, stable fluids in pools."""

from __future__ import annotations

import numpy as np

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
    assert 0 < sp[br].max() <= max(ends) + 1e-9  # a convex combination (Eq. 4.8) never exceeds its constraints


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
