"""Segmentation (thesis 4.3.3.3): connected components of R^t with their Eq. 4.22 quantities."""

from __future__ import annotations

import numpy as np
import trimesh

from smartshapes.examples.liquid import bump_animation, grid_faces
from smartshapes.fluids.detection import DetectionParams, FrameDetector
from smartshapes.fluids.segmentation import segment


def _features(V, F, params=DetectionParams()):
    det = FrameDetector.from_arrays(V, F)
    R = det.detect(params)
    return segment(
        det.vertices, det.faces, R, frame=0, indptr=det.indptr, indices=det.indices, mesh_boundary=det.mesh_boundary, min_vertices=params.min_vertices
    )


def test_each_bump_is_one_frame_feature_centred_on_its_crest():
    ex = bump_animation(frames=20)
    V, F = ex.frames[15]
    feats = _features(V, F)
    centres = [b["centres"][15 - b["first"]] for b in ex.truth["bumps"] if b["first"] <= 15 <= b["last"]]
    assert len(feats) == len(centres) == 3
    for c in centres:
        ff = min(feats, key=lambda f: np.hypot(*(f.centroid[[0, 2]] - c[[0, 2]])))
        assert np.hypot(*(ff.centroid[[0, 2]] - c[[0, 2]])) < 0.05 * 0.15
        assert not ff.closed and np.isnan(ff.volume) and ff.area > 0


def test_a_detached_droplet_is_a_closed_feature_with_its_volume():
    n = 40
    x = np.linspace(-1, 1, n)
    X, Z = np.meshgrid(x, x)
    plane = np.stack([X.ravel(), np.zeros(n * n), Z.ravel()], 1)
    s = trimesh.creation.icosphere(3, radius=0.1)
    V = np.concatenate([plane, np.asarray(s.vertices) + [0, 0.5, 0]])
    F = np.concatenate([grid_faces(n), np.asarray(s.faces) + n * n])
    feats = _features(V, F)
    assert len(feats) == 1
    ff = feats[0]
    assert ff.closed and abs(ff.volume - s.volume) < 1e-9 and ff.n_vertices == len(s.vertices)
    np.testing.assert_allclose(ff.centroid, [0, 0.5, 0], atol=1e-9)
    rec = ff.summary()
    assert rec["closed"] and rec["volume"] == ff.volume and rec["n_vertices"] == len(s.vertices)


def test_small_components_are_filtered_by_vertex_count():
    ex = bump_animation(frames=1)
    V, F = ex.frames[0]
    assert len(_features(V, F, DetectionParams(min_vertices=1))) == 1
    assert _features(V, F, DetectionParams(min_vertices=10_000)) == []
