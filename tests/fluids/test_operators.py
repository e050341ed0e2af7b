"""The fused numba operators equal the reference sparse operators of core.mesh."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import trimesh
from hypothesis import given, settings, strategies as st
from scipy.sparse.csgraph import connected_components

from smartshapes.core import mesh as M
from smartshapes.core.sequence import MeshSequence
from smartshapes.examples.liquid import grid_faces
from smartshapes.fluids import operators as ops


def _check_against_core(V, F):
    N, mass, LV = ops.frame_geometry(V, F)
    np.testing.assert_allclose(LV, M.cotangent_laplacian(V, F) @ V, atol=1e-12)
    np.testing.assert_allclose(mass, M.mass_matrix(V, F).diagonal(), atol=1e-15)
    np.testing.assert_allclose(N, M.vertex_normals(V, F), atol=1e-12)
    ip, ix, _ = ops.vertex_neighbours(F, len(V))
    A = M.vertex_adjacency(F, len(V)).tocsr()
    A.sort_indices()
    assert np.array_equal(ip, A.indptr) and np.array_equal(ix, A.indices)


def test_frame_geometry_matches_core_on_a_sphere():
    s = trimesh.creation.icosphere(3, radius=0.5)
    _check_against_core(np.asarray(s.vertices), np.asarray(s.faces))


def test_frame_geometry_matches_core_on_a_real_frame_with_degenerate_faces(splash_path):
    fr = MeshSequence(splash_path)[20]
    _check_against_core(fr.vertices, fr.faces)


def test_mesh_boundary_vertices_are_the_grid_border():
    n = 7
    F = grid_faces(n)
    ip, _, fc = ops.vertex_neighbours(F, n * n)
    b = ops.mesh_boundary_vertices(ip, fc).reshape(n, n)
    expected = np.zeros((n, n), dtype=bool)
    expected[0, :] = expected[-1, :] = expected[:, 0] = expected[:, -1] = True
    assert np.array_equal(b, expected)
    s = trimesh.creation.icosphere(2)
    ip, _, fc = ops.vertex_neighbours(np.asarray(s.faces), len(s.vertices))
    assert not ops.mesh_boundary_vertices(ip, fc).any()


def test_diffusion_keeps_constants_and_lowers_the_spatial_frequency():
    s = trimesh.creation.icosphere(3)
    ip, ix, _ = ops.vertex_neighbours(np.asarray(s.faces), len(s.vertices))
    c = np.full(len(s.vertices), 3.5)
    np.testing.assert_allclose(ops.umbrella_diffusion(ip, ix, c, 10), c)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(len(s.vertices))
    y = ops.umbrella_diffusion(ip, ix, x, 5)
    A = sp.csr_matrix((np.ones(len(ix)), ix, ip))
    dirichlet = lambda f: float(((A.multiply(f[:, None] - f[None, :])).power(2)).sum())  # noqa: E731
    assert dirichlet(y) < 0.1 * dirichlet(x)  # high frequencies are damped
    assert y.max() <= x.max() and y.min() >= x.min()  # averaging obeys the maximum principle


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1), st.floats(0.1, 0.9))
def test_region_components_match_scipy(seed, p):
    n = 12
    F = grid_faces(n)
    mask = np.random.default_rng(seed).random(n * n) < p
    ip, ix, _ = ops.vertex_neighbours(F, n * n)
    count, labels = ops.region_components(ip, ix, mask)
    A = M.vertex_adjacency(F, n * n)[mask][:, mask]
    k, lab = connected_components(A, directed=False)
    assert count == k
    assert np.all(labels[~mask] == -1)
    # same partition: labels are a relabelling of scipy's
    pairs = set(zip(labels[mask].tolist(), lab.tolist()))
    assert len(pairs) == k


def test_component_stats_of_a_whole_sphere_and_a_cap():
    s = trimesh.creation.icosphere(4, radius=0.1)
    V, F = np.asarray(s.vertices), np.asarray(s.faces)
    ip, ix, fc = ops.vertex_neighbours(F, len(V))
    mb = ops.mesh_boundary_vertices(ip, fc)
    A = ops.adjacency_matrix(ip, ix)
    from smartshapes.core.morphology import border

    whole = np.ones(len(V), dtype=bool)
    k, lab = ops.region_components(ip, ix, whole)
    st_ = ops.component_stats(V, F, lab, k, border(A, whole), mb)
    assert st_["closed"][0] and abs(st_["volume"][0] - s.volume) < 1e-12
    assert abs(st_["area"][0] - s.area) < 1e-12 and np.linalg.norm(st_["centroid"][0]) < 1e-12
    cap = V[:, 2] > 0.05
    k, lab = ops.region_components(ip, ix, cap)
    st_ = ops.component_stats(V, F, lab, k, border(A, cap), mb)
    assert k == 1 and not st_["closed"][0] and np.isnan(st_["volume"][0])
    assert st_["centroid"][0][2] > 0.05
