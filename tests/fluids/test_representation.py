"""Representation (thesis 4.3.4.1): meshes for closed frame features, textures (Eq. 4.23) for open ones."""

from __future__ import annotations

import numpy as np

from smartshapes.core.mesh import signed_volume
from smartshapes.fluids import copy_feature
from smartshapes.fluids.representation import auto_texture_size, feature_patch


def test_a_bump_is_stored_as_textures_holding_its_displacement(bumps, bumps_features):
    folder, ex = bumps
    rep = copy_feature(folder, bumps_features, 0)
    assert rep.kinds == "t" * 30
    np.testing.assert_allclose(rep.axes @ rep.axes.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rep.axes[2], [0, 1, 0], atol=0.02)  # the local normal is the surface's (within 1 degree)
    ff = bumps_features.members(0)[10]
    V, F = ex.frames[10]
    p = feature_patch(V, F, ff)
    disp = np.linalg.norm(p.S - p.Sp, axis=1)  # Eq. 4.23
    tex = rep.frames[10]
    assert abs(tex.max_displacement() - disp.max()) < 0.03 * disp.max()  # sampled peak within 3 %
    assert tex.mask.mean() > 0.3 and tex.size == auto_texture_size(len(p.ids))
    # the border of S is fixed in S': the displacement vanishes there
    border = np.flatnonzero(np.isclose(np.linalg.norm(p.S - p.Sp, axis=1), 0.0, atol=1e-12))
    assert border.size > 0
    # trajectory of the centres follows the bump: 0.03 m per frame along x
    cen = rep.centres()
    np.testing.assert_allclose(np.diff(cen[:, 0]), 0.03, atol=0.003)


def test_the_falling_drop_is_stored_as_a_mesh_with_its_volume(crown_rep, splash_features, crown_of):
    rep = crown_rep
    assert rep.kinds.startswith("m" * 9) and rep.kinds.endswith("t" * 10)
    m = rep.frames[0]
    drop = splash_features.members(rep.feature_id)[0]
    assert len(m.vertices) == drop.n_vertices
    assert abs(signed_volume(m.vertices.astype(float), m.faces) - drop.volume) < 1e-3 * drop.volume
    np.testing.assert_allclose(rep.axes[2], [0, 1, 0], atol=0.02)
    for f in rep.frames[9:]:
        assert np.isfinite(f.disp).all() and f.mask.any() and 16 <= f.size <= 128
        n = np.linalg.norm(f.normal[f.mask], axis=1)
        np.testing.assert_allclose(n, 1.0, atol=1e-3)
