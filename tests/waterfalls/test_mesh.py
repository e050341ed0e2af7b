"""The integration mesh M: watertight joins, ribbon widths, attributes (Fig. 4.9)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from waterfalls.waterfall_scenes import exploradores_network, hugo_network
from smartshapes.waterfalls.classification import POOL_TYPE
from smartshapes.waterfalls.pipeline import build_scene


def topology(M):
    """(components, Euler characteristic per component, non-manifold edge count)."""
    F = M.faces
    E = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    Eu, cnt = np.unique(E, axis=0, return_counts=True)
    n = M.vertices.shape[0]
    A = sp.coo_matrix((np.ones(len(Eu)), (Eu[:, 0], Eu[:, 1])), shape=(n, n))
    _, lab = connected_components(A, directed=False)
    used = np.unique(F)
    chis = []
    for comp in np.unique(lab[used]):
        vs = used[lab[used] == comp]
        es = Eu[lab[Eu[:, 0]] == comp]
        fs = F[lab[F[:, 0]] == comp]
        chis.append(len(vs) - len(es) + len(fs))
    return len(chis), chis, int((cnt > 2).sum())


def test_valley_mesh_parts_join_without_cracks(valley_result):
    M = valley_result.mesh
    assert all(j["watertight"] for j in M.joins.values()), M.joins
    kinds = {j["kind"] for j in M.joins.values()}
    assert kinds == {"chain", "branch", "pool"}
    ncomp, chis, nonmanifold = topology(M)
    # a tree network is a disk per connected piece: the fall reaches the pool surface (its own piece)
    assert nonmanifold == 0
    assert chis == [1] * ncomp and ncomp == 2


@pytest.mark.parametrize("make, name", [(hugo_network, "hugo"), (exploradores_network, "exploradores")])
def test_hand_placed_real_scenes_have_watertight_joins(dem, make, name):
    R = build_scene(make(), dem(name))
    M = R.mesh
    assert M.joins and all(j["watertight"] for j in M.joins.values()), M.joins
    ncomp, chis, nonmanifold = topology(M)
    assert nonmanifold == 0 and all(c == 1 for c in chis)


def test_ribbons_have_the_segment_width_and_a_flat_cross_section(valley_result):
    R = valley_result
    M, W = R.mesh, R.waterfall
    part = [i for i, (n, k) in enumerate(M.parts) if n == "main.2"][0]
    ids = np.unique(M.faces[M.face_part == part])
    hw = M.attributes["halfwidth"][ids]
    assert hw.min() >= 0.5 * W.arcs["main.2"].width.min() - 1e-9
    # speed is the segment speed on the centre line and zero on both banks (Eq. 4.7 profile)
    sp_ = M.attributes["speed"][ids]
    assert sp_.min() == 0.0 and sp_.max() == pytest.approx(W.arcs["main.2"].speed.max())


def test_pool_vertices_lie_on_the_pool_plane(valley_result):
    R = valley_result
    M = R.mesh
    part = [i for i, (n, k) in enumerate(M.parts) if k == "pool"][0]
    ids = np.unique(M.faces[M.face_part == part])
    np.testing.assert_allclose(M.vertices[ids, 2], R.corrected.levels["pool"])
    assert (M.attributes["type"][ids] == POOL_TYPE).mean() > 0.5


def test_faces_of_horizontal_parts_face_up(valley_result):
    M = valley_result.mesh
    sel = ~M.part_faces("free_fall")
    V = M.vertices[M.faces[sel]]
    nz = np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0])[:, 2]
    assert (nz > -1e-9).mean() > 0.99


def test_glb_export_carries_the_vertex_attributes(valley_result, tmp_path):
    import trimesh

    tm = valley_result.mesh.trimesh()
    p = tmp_path / "w.glb"
    tm.export(p)
    back = trimesh.load(p, process=False, force="mesh")
    names = set(back.vertex_attributes)
    assert {"_TYPE", "_FLOW", "_SPEED", "_FOAM", "_ROCKS", "_WAVES"} <= names
