"""Fine-scale trajectories: cost terms (Eqs. 4.3-4.5), subdivision stop rule, heights."""

from __future__ import annotations

import numpy as np
import pytest

from waterfalls.waterfall_scenes import plane_terrain
from smartshapes.waterfalls.params import WaterfallParams
from smartshapes.waterfalls.refinement import assign_heights, costs, fall_curve, initial_path, refine_contact, subdivide


def test_gradient_cost_is_zero_straight_down_the_slope_and_one_straight_up():
    T = plane_terrain((40, 40), slope=(0.0, 0.5))  # rises to the north
    P = np.array([[20.0, 30.0], [20.0, 10.0]])  # going south = down
    p = WaterfallParams(w_a=0.0, w_r=0.0)
    X = np.array([[[20.0, 20.0]]])
    assert costs(T, P, np.array([0]), X, np.array([20.0]), p)[0, 0] == pytest.approx(0.0, abs=1e-9)
    up = P[::-1].copy()
    assert costs(T, up, np.array([0]), X, np.array([20.0]), p)[0, 0] == pytest.approx(1.0, abs=1e-9)


def test_angle_cost_counts_the_three_turning_angles():
    T = plane_terrain((40, 40), slope=(0.0, 0.0))
    p = WaterfallParams(w_g=0.0, w_r=0.0, w_a=1.0, max_turn=180.0)
    P = np.array([[0.0, 10.0], [10.0, 10.0], [20.0, 10.0], [30.0, 10.0]])
    straight = costs(T, P, np.array([1]), np.array([[[15.0, 10.0]]]), np.array([10.0]), p)[0, 0]
    assert straight == pytest.approx(0.0, abs=1e-12)
    x = np.array([[[15.0, 15.0]]])  # 45 degree turns at p_i and p_i+1, 90 at x
    c = costs(T, P, np.array([1]), x, np.array([10.0]), p)[0, 0]
    assert c == pytest.approx(2 * (0.25**2) + 0.5**2)


def test_candidates_over_nodata_are_never_chosen():
    T = plane_terrain((40, 40), slope=(0.3, 0.0))
    T.hm.z[:, :20] = np.nan  # the west half is void: only eastward offsets are valid
    T._grad = None
    P = np.array([[30.0, 35.0], [30.0, 5.0]])
    Q, _ = subdivide(T, P, np.array([True, True]), 2.0, WaterfallParams())
    assert np.isfinite(T.height(Q)).all()


def test_subdivision_stops_below_the_detail_size_and_keeps_control_points():
    T = plane_terrain((100, 100), slope=(0.02, -0.05))
    p = WaterfallParams(seed=3)
    ctrl = np.array([[10.0, 90.0, 60.0], [40.0, 60.0, 55.0], [80.0, 15.0, 40.0]])
    xyz, is_ctrl = refine_contact(T, ctrl, 2.0, p, min_detail=1.0)
    seg = np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1)
    assert seg.max() < 2.0 / p.sigma  # l = flow / sigma
    np.testing.assert_allclose(xyz[is_ctrl], ctrl)
    assert (np.diff(xyz[:, 2]) < 0).all()


def test_refinement_is_deterministic_under_its_seed_and_changes_with_it():
    from smartshapes.examples.terrain import fbm_terrain
    from smartshapes.waterfalls.grid import metric_terrain

    T = metric_terrain(fbm_terrain((65, 65), cell_size=5.0, seed=4, valley=False))
    ctrl = np.array([[20.0, 300.0, 200.0], [300.0, 20.0, 100.0]])
    flat = WaterfallParams(w_g=0.0, w_a=0.0)  # random cost only
    a, _ = refine_contact(T, ctrl, 1.0, flat.with_(seed=1), min_detail=5.0)
    b, _ = refine_contact(T, ctrl, 1.0, flat.with_(seed=1), min_detail=5.0)
    c, _ = refine_contact(T, ctrl, 1.0, flat.with_(seed=2), min_detail=5.0)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.allclose(a, c)


def test_paths_descend_the_terrain_between_control_points():
    T = plane_terrain((100, 100), slope=(0.0, 0.3))
    ctrl = np.array([[50.0, 95.0, 0.0], [50.0, 5.0, 0.0]])
    ctrl[:, 2] = T.height(ctrl[:, :2])
    xyz, is_ctrl = refine_contact(T, ctrl, 1.0, WaterfallParams(), min_detail=1.0)
    # on a plane every fine point lies on the terrain (monotone already) and the path heads south
    np.testing.assert_allclose(xyz[:, 2], T.height(xyz[:, :2]), atol=1e-9)
    assert (np.diff(xyz[:, 1]) < 0).mean() > 0.9


def test_heights_are_clamped_to_descend_through_terrain_bumps():
    T = plane_terrain((60, 60), slope=(0.0, 0.0), z0=10.0)
    T.hm.z[25:35, :] = 30.0  # a ridge across the path
    T._grad = None
    P, ctrl = initial_path(np.array([[30.0, 55.0, 10.0], [30.0, 5.0, 5.0]]), 2.0, WaterfallParams())
    z = assign_heights(T, P, ctrl, np.array([10.0, 5.0]), WaterfallParams())
    assert z[0] == 10.0 and z[-1] == 5.0 and (np.diff(z) < 0).all()


def test_fall_curve_leaves_horizontally_and_lands_on_the_bottom_point():
    c = fall_curve(np.array([0.0, 0.0, 30.0]), np.array([4.0, 0.0, 0.0]), 9)
    np.testing.assert_allclose(c[[0, -1]], [[0, 0, 30], [4, 0, 0]])
    assert abs(c[1, 2] - c[0, 2]) < abs(c[-1, 2] - c[-2, 2])
