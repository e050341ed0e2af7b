"""Affine transforms of thesis 3.4.2.3 and boundary frames of 3.2.3.1."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from smartshapes.core import transforms as T
from smartshapes.errors import BadInput

coord = st.floats(-10, 10, allow_nan=False)
vec = st.tuples(coord, coord, coord).map(np.array)
nonzero = vec.filter(lambda v: np.linalg.norm(v) > 1e-3)


@settings(max_examples=200, deadline=None)
@given(nonzero, nonzero)
def test_rot_takes_direction_a_to_direction_b_and_is_a_rotation(a, b):
    M = T.rot(a, b)
    assert T.is_rigid(M, atol=1e-9)
    got = T.apply_vectors(M, a / np.linalg.norm(a))
    np.testing.assert_allclose(got, b / np.linalg.norm(b), atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(nonzero, st.floats(1e-12, 1e-6))
def test_rot_is_robust_for_opposite_and_nearly_opposite_vectors(a, eps):
    for b in (-a, -a + eps * T.any_perpendicular(a)):
        M = T.rot(a, b)
        assert T.is_rigid(M, atol=1e-9)
        np.testing.assert_allclose(T.apply_vectors(M, T.unit(a)), T.unit(b), atol=1e-6)


def test_rot_of_equal_vectors_is_identity_and_quarter_turn_is_exact():
    np.testing.assert_allclose(T.rot([1, 2, 3], [2, 4, 6]), np.eye(4), atol=1e-15)
    np.testing.assert_allclose(T.apply(T.rot([1, 0, 0], [0, 0, 1]), [[1, 0, 0]]), [[0, 0, 1]], atol=1e-15)


def test_rot_is_batched():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    b[0] = -a[0]
    M = T.rot(a, b)
    assert M.shape == (50, 4, 4)
    got = np.einsum("nij,nj->ni", M[:, :3, :3], T.unit(a))
    np.testing.assert_allclose(got, T.unit(b), atol=1e-9)


@settings(max_examples=150, deadline=None)
@given(nonzero, st.floats(0.05, 20), vec)
def test_scale_along_scales_the_axis_and_keeps_its_orthogonal_plane(axis, s, p):
    M = T.scale_along(axis, s)
    n = T.unit(axis)
    perp = T.any_perpendicular(n)
    np.testing.assert_allclose(T.apply_vectors(M, n), s * n, atol=1e-9)
    np.testing.assert_allclose(T.apply_vectors(M, perp), perp, atol=1e-9)
    assert np.linalg.det(M[:3, :3]) == pytest.approx(s)
    np.testing.assert_allclose(T.apply(T.scale_along(axis, s, center=p), p), p, atol=1e-9)


@settings(max_examples=150, deadline=None)
@given(nonzero, nonzero, st.floats(0.1, 5), vec, vec)
def test_compose_and_invert_round_trip(a, b, s, t, p):
    M = T.compose(T.trans(t), T.rot(a, b), T.scale_along(a, s))
    Mi = T.invert(M)
    np.testing.assert_allclose(M @ Mi, np.eye(4), atol=1e-8)
    np.testing.assert_allclose(T.apply(Mi, T.apply(M, p)), p, atol=1e-8)
    # compose applies the last transform first: T x R x S (thesis 3.4.2.3)
    manual = T.apply(T.trans(t), T.apply(T.rot(a, b), T.apply(T.scale_along(a, s), p)))
    np.testing.assert_allclose(T.apply(M, p), manual, atol=1e-9)


@settings(max_examples=150, deadline=None)
@given(vec, nonzero, nonzero)
def test_frame_is_orthonormal_right_handed_with_x_along_axis_and_z_towards_up(o, x, up):
    F = T.frame(o, x, up)
    R = F[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 0], T.unit(x), atol=1e-9)
    np.testing.assert_allclose(F[:3, 3], o)
    # Z is the projection of up on the plane orthogonal to X (when not parallel)
    upn = T.unit(up)
    proj = upn - upn.dot(R[:, 0]) * R[:, 0]
    assume(np.linalg.norm(proj) > 1e-6)
    np.testing.assert_allclose(R[:, 2], proj / np.linalg.norm(proj), atol=1e-6)
    np.testing.assert_allclose(R[:, 1], np.cross(R[:, 2], R[:, 0]), atol=1e-9)


def test_frame_with_up_parallel_to_x_still_exists():
    F = T.frame([0, 0, 0], [0, 0, 2], [0, 0, 1])
    assert T.is_rigid(F)


@settings(max_examples=150, deadline=None)
@given(nonzero, st.floats(-np.pi, np.pi))
def test_quaternion_round_trip(axis, angle):
    M = T.axis_angle(axis, angle)
    q = T.matrix_to_wxyz(M)
    assert q[0] >= 0 and np.linalg.norm(q) == pytest.approx(1)
    np.testing.assert_allclose(T.wxyz_to_matrix(q), M, atol=1e-9)


def test_axis_angle_matches_right_hand_rule_and_center():
    M = T.axis_angle([0, 0, 1], np.pi / 2, center=[1, 0, 0])
    np.testing.assert_allclose(T.apply(M, [[2, 0, 0]]), [[1, 1, 0]], atol=1e-12)


def test_bad_inputs_raise_bad_input():
    with pytest.raises(BadInput, match="zero length"):
        T.rot([0, 0, 0], [1, 0, 0])
    with pytest.raises(BadInput, match="3 components"):
        T.trans([1, 2])
    with pytest.raises(BadInput, match="NaN"):
        T.scale_along([np.nan, 0, 0], 2)
    with pytest.raises(BadInput, match="singular"):
        T.invert(T.scale_along([1, 0, 0], 0.0))
