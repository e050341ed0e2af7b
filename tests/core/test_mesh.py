"""Tests of smartshapes.core.mesh: analytic shapes first, then a real liquid frame, then properties."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.core import mesh as M
from smartshapes.errors import BadInput
from shared_data import require_shared


# --- helpers ------------------------------------------------------------------------------------


def _frame(seq: str, i: int) -> tuple[np.ndarray, np.ndarray]:
    with np.load(require_shared("fluids", seq, f"frame_{i:04d}.npz")) as z:
        return z["vertices"], z["faces"]


def grid(nx: int, ny: int, *, jitter: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A flat (nx * ny)-vertex grid in z = 0 with unit spacing, CCW seen from +z; interior jittered."""
    x, y = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float), indexing="xy")
    V = np.stack([x.ravel(), y.ravel(), np.zeros(nx * ny)], axis=1)
    if jitter:
        rng = np.random.default_rng(seed)
        interior = (V[:, 0] > 0) & (V[:, 0] < nx - 1) & (V[:, 1] > 0) & (V[:, 1] < ny - 1)
        V[interior, :2] += rng.uniform(-jitter, jitter, size=(int(interior.sum()), 2))
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return V, F


@pytest.fixture(scope="module")
def sphere():
    s = trimesh.creation.icosphere(subdivisions=4, radius=2.0)
    return np.asarray(s.vertices), np.asarray(s.faces)


@pytest.fixture(scope="module")
def torus():
    t = trimesh.creation.torus(1.0, 0.6, major_sections=96, minor_sections=48)
    return np.asarray(t.vertices), np.asarray(t.faces)


# --- sphere ---------------------------------------------------------------------------------------
def test_icosphere_area_and_volume_match_the_sphere(sphere):
    V, F = sphere
    r = 2.0
    assert M.surface_area(V, F) == pytest.approx(4 * np.pi * r**2, rel=1e-2)
    assert M.signed_volume(V, F) == pytest.approx(4 / 3 * np.pi * r**3, rel=1e-2)


def test_sphere_mean_curvature_is_inverse_radius_and_positive_at_every_vertex(sphere):
    V, F = sphere
    H = M.mean_curvature(V, F)
    assert np.all(H > 0)
    np.testing.assert_allclose(H, 0.5, rtol=1e-2)


def test_thesis_curv_is_minus_two_over_radius_on_a_sphere(sphere):
    V, F = sphere
    curv = np.einsum("ij,ij->i", M.vertex_normals(V, F), M.laplace_beltrami(V, F, V))  # Eq. 4.18
    np.testing.assert_allclose(curv, -2 / 2.0, rtol=1e-2)


def test_sphere_vertex_normals_are_radial_and_unit(sphere):
    V, F = sphere
    N = M.vertex_normals(V, F)
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0, atol=1e-12)
    radial = V / np.linalg.norm(V, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", N, radial).min() > 1 - 1e-4


def test_mean_curvature_normal_points_outward_with_magnitude_inverse_radius(sphere):
    V, F = sphere
    Hn = M.mean_curvature_normal(V, F)
    radial = V / np.linalg.norm(V, axis=1, keepdims=True)
    np.testing.assert_allclose(Hn, 0.5 * radial, atol=1e-2)


def test_face_normals_point_outward_on_sphere(sphere):
    V, F = sphere
    centres = V[F].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", M.face_normals(V, F), centres) > 0)


# --- box ------------------------------------------------------------------------------------------
def test_box_area_and_volume_are_exact():
    b = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    assert M.surface_area(b.vertices, b.faces) == pytest.approx(22.0, abs=1e-12)
    assert M.signed_volume(b.vertices, b.faces) == pytest.approx(6.0, abs=1e-12)


def test_flipped_faces_give_negative_volume():
    b = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    assert M.signed_volume(b.vertices, b.faces[:, ::-1]) == pytest.approx(-6.0, abs=1e-12)


def test_volume_is_accurate_far_from_the_origin():
    b = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    V = b.vertices + 1e7
    assert M.signed_volume(V, b.faces) == pytest.approx(6.0, rel=1e-6)
    assert M.component_volumes(V, b.faces)[0] == pytest.approx(6.0, rel=1e-6)


# --- torus ----------------------------------------------------------------------------------------
def test_torus_area_and_volume_match_analytic(torus):
    V, F = torus
    R, r = 1.0, 0.6
    assert M.surface_area(V, F) == pytest.approx(4 * np.pi**2 * R * r, rel=1e-2)
    assert M.signed_volume(V, F) == pytest.approx(2 * np.pi**2 * R * r**2, rel=1e-2)


def test_torus_mean_curvature_matches_analytic_and_changes_sign_between_equators(torus):
    V, F = torus
    R, r = 1.0, 0.6
    H = M.mean_curvature(V, F)
    cos_v = (np.hypot(V[:, 0], V[:, 1]) - R) / r  # +1 on the outer equator, -1 on the inner one
    H_exact = (R + 2 * r * cos_v) / (2 * r * (R + r * cos_v))
    np.testing.assert_allclose(H, H_exact, atol=0.02)
    outer, inner = cos_v > 0.999, cos_v < -0.999
    assert outer.any() and inner.any()
    assert np.all(H[outer] > 1.0)  # (R + 2r) / (2r (R + r)) = 1.146
    assert np.all(H[inner] < -0.3)  # (R - 2r) / (2r (R - r)) = -0.417


# --- Laplacians and mass --------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["voronoi", "barycentric"])
def test_mass_matrix_is_diagonal_and_sums_to_the_area(kind):
    V, F = grid(7, 6, jitter=0.45, seed=3)  # has obtuse triangles
    Mm = M.mass_matrix(V, F, kind=kind)
    assert (Mm - sp.diags(Mm.diagonal())).nnz == 0
    assert np.all(Mm.diagonal() > 0)
    assert Mm.diagonal().sum() == pytest.approx(M.surface_area(V, F), rel=1e-12)


def test_voronoi_mass_of_a_regular_interior_vertex_is_its_dual_cell():
    V, F = grid(5, 5)  # right isosceles triangles: the dual cell of an interior vertex is a unit square
    assert M.mass_matrix(V, F).diagonal()[12] == pytest.approx(1.0)


@pytest.mark.parametrize("jitter", [0.0, 0.45])
def test_cotangent_laplacian_is_symmetric_with_zero_row_sums(jitter):
    V, F = grid(8, 7, jitter=jitter, seed=1)
    L = M.cotangent_laplacian(V, F)
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(np.asarray(L.sum(axis=1))).max() < 1e-12


def test_cotangent_laplacian_is_negative_semidefinite():
    for V, F in [grid(8, 7, jitter=0.45, seed=2), (trimesh.creation.icosphere(2).vertices, trimesh.creation.icosphere(2).faces)]:
        ev = np.linalg.eigvalsh(M.cotangent_laplacian(V, F).toarray())
        assert ev.max() < 1e-10
        assert np.sum(np.abs(ev) < 1e-10) == 1  # connected: only the constants are in the kernel


def test_cotangent_laplacian_has_linear_precision_on_a_flat_interior():
    V, F = grid(9, 8, jitter=0.4, seed=4)
    L = M.cotangent_laplacian(V, F)
    interior = ~M.boundary_vertices(F, len(V))
    f = 0.3 * V[:, 0] - 1.7 * V[:, 1] + 2.0
    assert np.abs((L @ f)[interior]).max() < 1e-12
    assert np.abs((L @ V)[interior]).max() < 1e-12


def test_uniform_laplacian_sums_neighbour_differences():
    V, F = grid(5, 4)
    x = np.random.default_rng(0).normal(size=len(V))
    nbrs = {i: set() for i in range(len(V))}
    for a, b, c in F:
        nbrs[a] |= {b, c}
        nbrs[b] |= {a, c}
        nbrs[c] |= {a, b}
    expected = np.array([sum(x[j] - x[i] for j in nbrs[i]) for i in range(len(V))])
    np.testing.assert_allclose(M.uniform_laplacian(F, len(V)) @ x, expected, atol=1e-12)


def test_laplace_beltrami_of_constants_is_zero_and_keeps_column_shape(sphere):
    V, F = sphere
    assert np.abs(M.laplace_beltrami(V, F, np.ones(len(V)))).max() < 1e-10
    assert M.laplace_beltrami(V, F, np.ones((len(V), 2))).shape == (len(V), 2)


def test_zero_area_faces_add_nothing_and_produce_no_nan():
    V, F = grid(5, 5, jitter=0.3, seed=5)
    # a sliver with two coincident corners, and one with three collinear corners
    V2 = np.vstack([V, V[12], [0.5, 0.0, 0.0]])
    n = len(V)
    F2 = np.vstack([F, [[12, 13, n]], [[0, 1, n + 1]]])
    L, L2 = M.cotangent_laplacian(V, F), M.cotangent_laplacian(V2, F2)
    assert np.all(np.isfinite(L2.data))
    assert abs(L2[:n, :n] - L).max() < 1e-12
    m2 = M.mass_matrix(V2, F2).diagonal()
    np.testing.assert_allclose(m2[:n], M.mass_matrix(V, F).diagonal(), atol=1e-12)
    assert np.all(m2[n:] == 0)
    for arr in (M.vertex_normals(V2, F2), M.mean_curvature(V2, F2), M.face_normals(V2, F2)):
        assert np.all(np.isfinite(arr))
    assert np.all(M.vertex_normals(V2, F2)[n:] == 0)


def test_isolated_vertex_gets_zero_normal_and_zero_laplacian():
    V, F = grid(3, 3)
    V = np.vstack([V, [5.0, 5.0, 5.0]])
    assert np.all(M.vertex_normals(V, F)[-1] == 0)
    assert M.laplace_beltrami(V, F, V)[-1].tolist() == [0.0, 0.0, 0.0]


# --- adjacency, edges, components -----------------------------------------------------------------
def test_vertex_adjacency_is_symmetric_boolean_without_diagonal_and_matches_edges(sphere):
    V, F = sphere
    A = M.vertex_adjacency(F)
    assert A.dtype == bool and A.shape == (len(V), len(V))
    assert (A != A.T).nnz == 0
    assert not A.diagonal().any()
    E = M.edges_unique(F)
    assert A.nnz == 2 * len(E)
    assert A[E[:, 0], E[:, 1]].all()


def test_sphere_euler_characteristic_is_two(sphere):
    V, F = sphere
    assert len(V) - len(M.edges_unique(F)) + len(F) == 2


def test_two_disjoint_spheres_are_two_components():
    a = trimesh.creation.icosphere(3, radius=1.0)
    b = trimesh.creation.icosphere(3, radius=0.5)
    V = np.vstack([a.vertices, b.vertices + [5.0, 0.0, 0.0]])
    F = np.vstack([a.faces, b.faces + len(a.vertices)])
    nv, vlab = M.vertex_components(F, len(V))
    nf, flab = M.face_components(F)
    assert nv == 2 and nf == 2
    assert len(set(vlab[: len(a.vertices)])) == 1 and vlab[0] != vlab[-1]
    vols = M.component_volumes(V, F, labels=flab)
    exact = sorted([4 / 3 * np.pi, 4 / 3 * np.pi * 0.125])
    np.testing.assert_allclose(sorted(vols), exact, rtol=1e-2)
    assert vols.sum() == pytest.approx(M.signed_volume(V, F), rel=1e-12)


def test_faces_touching_at_one_vertex_are_separate_face_components_but_one_vertex_component():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], dtype=float)
    F = np.array([[0, 1, 2], [0, 3, 4]])
    assert M.face_components(F)[0] == 2
    assert M.vertex_components(F, 5)[0] == 1


def test_vertex_in_no_face_is_its_own_component():
    _, F = grid(3, 3)
    count, labels = M.vertex_components(F, 10)
    assert count == 2 and labels[9] != labels[0]


def test_open_or_misoriented_component_has_nan_volume():
    a = trimesh.creation.icosphere(1)
    b = trimesh.creation.box()
    c = trimesh.creation.box()
    Fb_flipped = b.faces.copy()
    Fb_flipped[0] = Fb_flipped[0, ::-1]  # one face against its neighbours
    V = np.vstack([a.vertices, b.vertices + 5.0, c.vertices - 5.0])
    na, nb = len(a.vertices), len(b.vertices)
    F = np.vstack([a.faces[1:], Fb_flipped + na, c.faces + na + nb])  # sphere opened by one face
    _, labels = M.face_components(F)
    vols = M.component_volumes(V, F, labels=labels)
    assert np.isnan(vols[labels[0]])
    assert np.isnan(vols[labels[len(a.faces) - 1]])
    assert vols[labels[-1]] == pytest.approx(1.0, abs=1e-12)


# --- boundary -------------------------------------------------------------------------------------
def test_boundary_of_an_open_grid_is_its_rim():
    nx, ny = 6, 5
    V, F = grid(nx, ny)
    rim = (V[:, 0] == 0) | (V[:, 0] == nx - 1) | (V[:, 1] == 0) | (V[:, 1] == ny - 1)
    np.testing.assert_array_equal(M.boundary_vertices(F, len(V)), rim)
    assert len(M.boundary_edges(F)) == 2 * (nx - 1) + 2 * (ny - 1)
    assert not M.is_closed(F)


def test_closed_mesh_has_no_boundary(sphere):
    _, F = sphere
    assert M.is_closed(F)
    assert len(M.boundary_edges(F)) == 0
    assert not M.boundary_vertices(F).any()


def test_hemisphere_boundary_is_one_oriented_loop_on_the_cut(sphere):
    V, F = sphere
    keep = V[:, 2] > 0.1
    V2, F2, vmap, _ = M.submesh(V, F, keep)
    B = M.boundary_edges(F2)
    assert len(B) > 0
    # oriented loop: every boundary vertex starts exactly one and ends exactly one boundary edge
    starts = np.bincount(B[:, 0], minlength=len(V2))
    ends = np.bincount(B[:, 1], minlength=len(V2))
    on = M.boundary_vertices(F2, len(V2))
    assert np.all(starts[on] == 1) and np.all(ends[on] == 1)
    loop = sp.csr_matrix((np.ones(len(B)), (B[:, 0], B[:, 1])), shape=(len(V2),) * 2)
    assert sp.csgraph.connected_components(loop[on][:, on], directed=False)[0] == 1
    # every rim vertex of the cut had a neighbour below the cut in the full sphere
    A = M.vertex_adjacency(F)
    assert np.all((A @ ~keep)[vmap[on]])


def test_empty_mesh_is_not_closed():
    assert not M.is_closed(np.zeros((0, 3), dtype=int))


# --- submesh --------------------------------------------------------------------------------------
def test_submesh_index_maps_round_trip(sphere):
    V, F = sphere
    sel = np.flatnonzero(V[:, 0] > 0.3)
    V2, F2, vmap, fmap = M.submesh(V, F, sel)
    np.testing.assert_array_equal(vmap, sel)
    np.testing.assert_array_equal(V2, V[vmap])
    np.testing.assert_array_equal(vmap[F2], F[fmap])
    old_to_new = M.inverse_map(vmap, len(V))
    np.testing.assert_array_equal(old_to_new[vmap], np.arange(len(vmap)))
    assert np.all(old_to_new[np.setdiff1d(np.arange(len(V)), sel)] == -1)
    inside = np.isin(F, sel).all(axis=1)
    np.testing.assert_array_equal(fmap, np.flatnonzero(inside))


# --- smoothing ------------------------------------------------------------------------------------
def _roughness(V, F, mask):
    return float(np.linalg.norm((M.uniform_laplacian(F, len(V)) @ V[:, 2])[mask]))


@pytest.mark.parametrize("kind", ["uniform", "cotangent"])
def test_smoothing_moves_only_the_selected_vertices_and_reduces_roughness(kind):
    V, F = grid(15, 15)
    rng = np.random.default_rng(7)
    V[:, 2] = rng.normal(scale=0.2, size=len(V))
    patch = (np.abs(V[:, 0] - 7) <= 4) & (np.abs(V[:, 1] - 7) <= 4)
    X = M.smooth_laplacian(V, F, patch, iterations=10, lam=0.5, kind=kind)
    np.testing.assert_array_equal(X[~patch], V[~patch])
    assert np.abs(X[patch] - V[patch]).max() > 0
    assert _roughness(X, F, patch) < 0.5 * _roughness(V, F, patch)


def test_smoothing_with_zero_iterations_or_empty_selection_changes_nothing():
    V, F = grid(5, 5, jitter=0.3)
    np.testing.assert_array_equal(M.smooth_laplacian(V, F, np.arange(len(V)), iterations=0), V)
    np.testing.assert_array_equal(M.smooth_laplacian(V, F, []), V)


def test_uniform_smoothing_step_moves_a_vertex_toward_its_neighbour_mean():
    V, F = grid(3, 3)
    V[4, 2] = 1.0  # centre vertex raised
    X = M.smooth_laplacian(V, F, [4], iterations=1, lam=0.5)
    assert X[4, 2] == pytest.approx(0.5)


# --- SurfaceMesh ----------------------------------------------------------------------------------
def test_surface_mesh_caches_and_drops_geometry_when_vertices_change():
    mesh = SurfaceMeshFactory.sphere()
    A, L, area = mesh.adjacency, mesh.cotangent_laplacian, mesh.area
    assert mesh.adjacency is A and mesh.cotangent_laplacian is L
    mesh.vertices = 2 * mesh.vertices
    assert mesh.adjacency is A  # topology kept
    assert mesh.cotangent_laplacian is not L  # geometry recomputed
    assert mesh.area == pytest.approx(4 * area)
    np.testing.assert_allclose(mesh.mean_curvature, M.mean_curvature(mesh.vertices, mesh.faces), atol=1e-12)


def test_surface_mesh_arrays_are_read_only_and_shape_is_kept():
    mesh = SurfaceMeshFactory.sphere()
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        mesh.vertex_normals[0, 0] = 1.0
    with pytest.raises(BadInput, match="keep the shape"):
        mesh.vertices = np.zeros((3, 3))


def test_surface_mesh_round_trips_through_trimesh_unprocessed():
    V, F = grid(4, 4)
    V = np.vstack([V, V[0]])  # duplicate, unreferenced vertex that processing would drop
    mesh = M.SurfaceMesh(V, F)
    t = mesh.to_trimesh()
    assert isinstance(t, trimesh.Trimesh)
    np.testing.assert_array_equal(t.vertices, V)
    np.testing.assert_array_equal(t.faces, F)
    back = M.SurfaceMesh.from_trimesh(t)
    np.testing.assert_array_equal(back.vertices, V)
    assert back.n_vertices == len(V) and back.n_faces == len(F)


def test_surface_mesh_smoothed_returns_a_new_mesh_and_leaves_the_original():
    V, F = grid(6, 6)
    V[:, 2] = np.random.default_rng(1).normal(size=len(V))
    mesh = M.SurfaceMesh(V, F)
    out = mesh.smoothed(np.arange(len(V)), iterations=3)
    np.testing.assert_array_equal(mesh.vertices, V)
    np.testing.assert_allclose(out.vertices, M.smooth_laplacian(V, F, np.arange(len(V)), iterations=3))


class SurfaceMeshFactory:
    @staticmethod
    def sphere():
        return M.SurfaceMesh.from_trimesh(trimesh.creation.icosphere(3, radius=1.5))


# --- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "V, F, match",
    [
        (np.zeros((4, 2)), [[0, 1, 2]], "shape"),
        ([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]], [[0, 1, 2]], "vertex 1"),
        (np.zeros((3, 3)), [[0, 1, 3]], "only 3 vertices"),
        (np.zeros((3, 3)), [[0, -1, 2]], "negative"),
        (np.zeros((3, 3)), [[0, 1]], "shape"),
        (np.zeros((3, 3)), [[0.5, 1, 2]], "integers"),
    ],
)
def test_bad_arrays_raise_bad_input_naming_the_problem(V, F, match):
    with pytest.raises(BadInput, match=match):
        M.cotangent_laplacian(V, F)


def test_bad_selection_and_options_raise_bad_input():
    V, F = grid(3, 3)
    with pytest.raises(BadInput, match="one entry per vertex"):
        M.submesh(V, F, np.ones(4, dtype=bool))
    with pytest.raises(BadInput, match="0..8"):
        M.smooth_laplacian(V, F, [9])
    with pytest.raises(BadInput, match="kind"):
        M.mass_matrix(V, F, kind="cotan")
    with pytest.raises(BadInput, match="lam"):
        M.smooth_laplacian(V, F, [4], lam=-1.0)


# --- real data: a liquid frame from a third-party mesher ----------------------------------------
def test_real_liquid_frame_is_closed_with_the_readme_volume_and_expected_components():
    V, F = _frame("drop_splash", 20)
    meta = json.loads(require_shared("fluids", "drop_splash", "sequence.json").read_text())["frames"][20]
    assert M.is_closed(F)
    vol = M.signed_volume(V, F)
    assert 0.0458 <= vol <= 0.0486  # README: enclosed volume 0.0458-0.0486 m^3 over the sequence
    assert vol == pytest.approx(meta["volume"], rel=1e-6)
    assert M.surface_area(V, F) == pytest.approx(meta["area"], rel=1e-6)
    count, labels = M.face_components(F)
    assert count == meta["components"] == M.vertex_components(F, len(V))[0]
    vols = M.component_volumes(V, F, labels=labels)
    assert not np.isnan(vols).any() and np.all(vols >= 0)
    assert vols.sum() == pytest.approx(vol, rel=1e-9)


def test_real_frame_with_zero_area_faces_gives_finite_operators():
    V, F = _frame("drop_splash", 51)  # README: this frame holds zero-area faces
    assert (M.face_areas(V, F) == 0).any()
    L = M.cotangent_laplacian(V, F)
    assert np.all(np.isfinite(L.data))
    assert abs(L - L.T).max() < 1e-9
    x = np.random.default_rng(0).normal(size=(len(V), 4))
    assert np.all(np.einsum("ik,ik->k", x, L @ x) <= 1e-9)  # negative semi-definite
    H = M.mean_curvature(V, F)
    assert np.all(np.isfinite(H)) and np.all(np.isfinite(M.vertex_normals(V, F)))


# --- properties -----------------------------------------------------------------------------------
_SMALL_SPHERE = trimesh.creation.icosphere(2, radius=1.0)


@settings(max_examples=25, deadline=None)
@given(
    q=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1),
    t=st.lists(st.floats(-100, 100), min_size=3, max_size=3),
    s=st.floats(0.1, 10.0),
)
def test_area_volume_and_curvature_follow_rigid_motions_and_scaling(q, t, s):
    V, F = np.asarray(_SMALL_SPHERE.vertices), np.asarray(_SMALL_SPHERE.faces)
    R = trimesh.transformations.quaternion_matrix(np.asarray(q) / np.linalg.norm(q))[:3, :3]
    W = s * V @ R.T + np.asarray(t)
    assert M.surface_area(W, F) == pytest.approx(s**2 * M.surface_area(V, F), rel=1e-9)
    assert M.signed_volume(W, F) == pytest.approx(s**3 * M.signed_volume(V, F), rel=1e-9)
    np.testing.assert_allclose(M.mean_curvature(W, F), M.mean_curvature(V, F) / s, rtol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.booleans(), min_size=42, max_size=42))
def test_submesh_keeps_exactly_the_faces_inside_the_selection(bits):
    mask = np.array(bits)
    V, F = np.asarray(_SMALL_SPHERE.vertices), np.asarray(_SMALL_SPHERE.faces)
    full = np.zeros(len(V), dtype=bool)
    full[:42] = mask
    V2, F2, vmap, fmap = M.submesh(V, F, full)
    assert len(fmap) == int(full[F].all(axis=1).sum())
    assert np.all(full[vmap[F2]])
    assert len(V2) == int(full.sum())


def test_ray_hits_the_nearest_face_of_a_sphere_at_the_right_distance():
    from smartshapes.core.mesh import ray_triangle_hit

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    face, t = ray_triangle_hit([0, 0, 10.0], [0, 0, -1.0], sphere.vertices, sphere.faces)
    assert face >= 0 and 7.9 < t <= 8.0 + 1e-9
    assert sphere.triangles_center[face][2] > 1.9  # the near side, not the far one
    assert ray_triangle_hit([0, 0, 10.0], [0, 0, 1.0], sphere.vertices, sphere.faces) == (-1, float("inf"))
    assert ray_triangle_hit([5, 0, 10.0], [0, 0, -1.0], sphere.vertices, sphere.faces)[0] == -1
