"""Boundary frames (Fig. 3.11), inverse-distance linear blend skinning, rigid parts, distortion."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.core.transforms import axis_angle, compose, trans
from smartshapes.parts.assembly import box_mesh
from smartshapes.parts.skinning import boundary_frame, linear_blend, rigid_fit, skin_parts, skinning_weights


def test_boundary_frame_follows_fig_3_11():
    b1 = np.array([[0, 0, 0], [2, 1, 1.0]])  # inside part
    b2 = np.array([[1.5, 0, 0], [4, 1, 3.0]])  # outside part, overlapping in x in [1.5, 2]
    F = boundary_frame(b1, b2)
    assert np.allclose(F[:3, 3], [1.75, 0.5, 0.5])  # centre of BB1 n BB2
    x = np.array([2.75, 0.5, 1.5]) - np.array([1.0, 0.5, 0.5])
    assert np.allclose(F[:3, 0], x / np.linalg.norm(x))  # X along the centres, inside to outside
    R = F[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    z = np.array([0, 0, 1.0]) - F[:3, 0] * F[2, 0]
    assert np.allclose(F[:3, 2], z / np.linalg.norm(z))  # Z: world up projected
    assert np.allclose(F[:3, 1], np.cross(F[:3, 2], F[:3, 0]))  # Y = Z x X


def test_boundary_frame_of_boxes_with_a_gap_sits_in_the_gap_and_of_concentric_boxes_exists():
    F = boundary_frame(np.array([[0, 0, 0], [1, 1, 1.0]]), np.array([[1.2, 0, 0], [2, 1, 1.0]]))
    assert np.allclose(F[:3, 3], [1.1, 0.5, 0.5])
    G = boundary_frame(np.array([[0, 0, 0], [1, 1, 1.0]]), np.array([[-1, -1, -1], [2, 2, 2.0]]))
    assert np.all(np.isfinite(G)) and np.allclose(G[:3, :3].T @ G[:3, :3], np.eye(3))


def test_weights_are_normalised_inverse_distances_and_one_at_an_origin():
    O = np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0.0]])
    P = np.array([[1, 0, 0], [0, 0, 0], [5, 5, 5.0]])
    W = skinning_weights(P, O)
    assert np.allclose(W.sum(axis=1), 1)
    assert np.allclose(W[1], [1, 0, 0])
    d = np.linalg.norm(P[0] - O, axis=1)
    assert np.allclose(W[0], (1 / d) / (1 / d).sum())


def _frames(rng, k=4):
    return np.stack([compose(trans(rng.normal(size=3) * 3), axis_angle(rng.normal(size=3), rng.uniform(0, 3))) for _ in range(k)])


def test_one_common_rigid_motion_is_reproduced_exactly_by_the_skinning():
    rng = np.random.default_rng(1)
    F_from = _frames(rng)
    M = compose(trans([1, -2, 0.5]), axis_angle([0.3, 1, 0.2], 1.1))
    F_to = np.einsum("ij,kjl->kil", M, F_from)
    V, _ = box_mesh([0, 0, 0], [1, 2, 3])
    res = skin_parts([V, V + 4.0], np.array([False, True]), F_from, F_to)
    for src, dst in zip([V, V + 4.0], res.vertices):
        assert np.allclose(dst, src @ M[:3, :3].T + M[:3, 3], atol=1e-10)
    assert res.score < 1e-9


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_rigid_parts_keep_their_shape_and_skinned_frames_land_on_the_host(seed):
    rng = np.random.default_rng(seed)
    F_from, F_to = _frames(rng), _frames(rng)
    V, _ = box_mesh(rng.normal(size=3), rng.normal(size=3) + 2.5)
    res = skin_parts([V, V], np.array([True, False]), F_from, F_to, inside_parts=np.array([1, 1, 1, 1]))
    M = res.part_transforms[0]
    s = np.linalg.svd(M[:3, :3], compute_uv=False)
    assert np.allclose(s, 1.0, atol=1e-9) and np.linalg.det(M[:3, :3]) > 0
    D0 = np.linalg.norm(V[:, None] - V[None], axis=2)
    D1 = np.linalg.norm(res.vertices[0][:, None] - res.vertices[0][None], axis=2)
    assert np.allclose(D0, D1, atol=1e-9)
    # the blend at a donor frame origin is that frame's own motion: the origin lands exactly
    T = np.einsum("kij,kjl->kil", F_to, np.linalg.inv(F_from))
    landed = linear_blend(F_from[:, :3, 3], T, skinning_weights(F_from[:, :3, 3], F_from[:, :3, 3]))
    assert np.allclose(landed, F_to[:, :3, 3], atol=1e-9)
    assert res.misfit < 1e-9


def test_rigid_fit_is_the_common_motion_when_the_frames_agree():
    rng = np.random.default_rng(3)
    F = _frames(rng)
    M = compose(trans([0, 1, 2]), axis_angle([1, 0, 0], 0.7))
    V, _ = box_mesh([0, 0, 0], [1, 1, 1])
    assert np.allclose(rigid_fit(V, F, np.einsum("ij,kjl->kil", M, F)), M, atol=1e-10)


def test_stretching_a_part_raises_its_distortion_score():
    F_from = np.stack([trans([0, 0, 0]), trans([1, 0, 0])])
    V, _ = box_mesh([0.1, -0.2, -0.2], [0.9, 0.2, 0.2])
    near = skin_parts([V], np.array([False]), F_from, np.stack([trans([0, 0, 0]), trans([1.1, 0, 0])]))
    far = skin_parts([V], np.array([False]), F_from, np.stack([trans([0, 0, 0]), trans([2.0, 0, 0])]))
    assert 0 < near.score < far.score
    assert far.stretch[0] > 0.3
