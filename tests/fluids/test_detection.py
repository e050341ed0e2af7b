"""Detection (thesis 4.3.3.2): curvature sign, diffusion that smooths, threshold, morphology, paint."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from smartshapes.errors import BadInput
from smartshapes.examples.liquid import bump_animation, grid_faces
from smartshapes.fluids import operators as ops
from smartshapes.fluids.detection import DetectionParams, FrameDetector


def _sphere(r=0.25, sub=4):
    s = trimesh.creation.icosphere(sub, radius=r)
    return np.asarray(s.vertices), np.asarray(s.faces)


def test_curvature_is_positive_on_convex_crests_in_the_default_sign():
    V, F = _sphere(0.25)
    det = FrameDetector.from_arrays(V, F)
    c = det.curvature("convex")
    np.testing.assert_allclose(c, 2 / 0.25, rtol=0.02)  # 2H = 2/r
    np.testing.assert_allclose(det.curvature("thesis"), -c)  # the literal norm . Δpos is -2H
    np.testing.assert_allclose(det.curvature("magnitude"), np.abs(c))


def test_literal_eq_4_19_would_sharpen_and_ours_smooths():
    ex = bump_animation(frames=1, resolution=48)
    V, F = ex.frames[0]
    det = FrameDetector.from_arrays(V, F)
    c0 = det.curvature()
    ours = det.diffused(5)
    # the literal reading curv - λ Δcurv with the negative semi-definite Laplace-Beltrami
    lit = c0.copy()
    for _ in range(5):
        lap = ops.umbrella_diffusion(det.indptr, det.indices, lit, 1) - lit  # = mean(ring) - x (negative semi-definite)
        lit = lit - 1.0 * lap
    tv = lambda x: np.abs(x[det.indices] - np.repeat(x, np.diff(det.indptr))).sum()  # noqa: E731
    assert tv(ours) < tv(c0) < tv(lit)
    assert ours.max() < c0.max() < lit.max()


def test_threshold_selects_the_convex_cap_of_a_bump():
    ex = bump_animation(frames=1)
    V, F = ex.frames[0]
    det = FrameDetector.from_arrays(V, F)
    R = det.detect(DetectionParams(morphology=()))
    b = ex.truth["bumps"][0]
    d = np.hypot(V[:, 0] - b["centres"][0][0], V[:, 2] - b["centres"][0][2])
    assert R[d < 0.3 * b["radius"]].all()  # the crest is in R
    assert not R[d > b["radius"]].any()  # the flat water is not
    assert R.sum() > 20


def test_gamma_and_beta_changes_reuse_the_cached_operators():
    V, F = _sphere()
    det = FrameDetector.from_arrays(V, F)
    p = DetectionParams(beta=4, gamma=1.0)
    det.detect(p)
    curv = det.curvature()
    d1 = det.diffused(4)
    det.detect(p.with_(gamma=5.0))  # same beta: no new diffusion
    assert det.diffused(4) is d1 and det.curvature() is curv


def test_morphology_steps_run_in_order_after_the_threshold():
    n = 21
    F = grid_faces(n)
    x = np.linspace(-1, 1, n)
    X, Z = np.meshgrid(x, x)
    V = np.stack([X.ravel(), np.zeros(n * n), Z.ravel()], 1)
    det = FrameDetector.from_arrays(V, F)
    ring = (np.hypot(X, Z).ravel() < 0.6) & ~(np.hypot(X, Z).ravel() < 0.15)
    closed = det.morphology(ring, [("close", 2)])
    assert closed[np.argmin(np.hypot(V[:, 0], V[:, 2]))]  # a closure fills the hole (Fig. 4.24d)
    opened = det.morphology(ring, [("open", 5)])
    assert not opened.any()  # an opening wider than the ring removes it
    assert np.array_equal(det.morphology(ring, [("erode", 1), ("dilate", 1)]), det.morphology(ring, [("open", 1)]))


def test_paint_strokes_override_the_detection():
    V, F = _sphere()
    det = FrameDetector.from_arrays(V, F)
    p = DetectionParams(gamma=100.0, morphology=())  # nothing detected
    R = det.detect(p, paint_add=np.array([0, 1, 2]), paint_remove=np.array([2]))
    assert R.sum() == 2 and R[0] and R[1] and not R[2]
    with pytest.raises(BadInput, match="paint_add"):
        det.detect(p, paint_add=np.array([len(V)]))


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"beta": -1}, "beta"),
        ({"beta": 2.5}, "beta"),
        ({"gamma": float("nan")}, "gamma"),
        ({"lam": 1.5}, "lam"),
        ({"morphology": (("blur", 1),)}, "morphology"),
        ({"curvature": "gauss"}, "curvature"),
        ({"morphology": (("close", -2),)}, "order"),
    ],
)
def test_bad_parameters_are_refused_by_name(kw, match):
    with pytest.raises(BadInput, match=match):
        DetectionParams(**kw)


def test_parameters_round_trip_through_a_dict():
    p = DetectionParams(beta=3, gamma=2.5, morphology=(("open", 1), ("close", 2)), curvature="magnitude", min_vertices=5)
    assert DetectionParams.from_dict(p.to_dict()) == p
    with pytest.raises(BadInput, match="unknown"):
        DetectionParams.from_dict({"beta": 1, "sigma": 2})
