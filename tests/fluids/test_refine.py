"""Conforming red-green refinement of Π before a paste (refine.py; our addition to thesis 4.3.4.2)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from shared_data import require_shared
from smartshapes.core.sequence import MeshSequence
from smartshapes.errors import BadInput
from smartshapes.fluids.insertion import TargetFrame, insert_frame
from smartshapes.fluids.refine import refine_faces
from smartshapes.fluids.representation import FeatureRepresentation, TextureFrame
from smartshapes.fluids.tools import SpaceTimeTransform, placement_for


# --- helpers -----------------------------------------------------------------------------------------
def edge_counts(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (e, 2) and how many faces use each."""
    E = np.sort(F[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    return np.unique(E, axis=0, return_counts=True)


def euler(V: np.ndarray, F: np.ndarray) -> int:
    E, _ = edge_counts(F)
    return len(np.unique(F)) - len(E) + len(F)


def boundary_length(V: np.ndarray, F: np.ndarray) -> float:
    E, c = edge_counts(F)
    B = E[c == 1]
    return float(np.linalg.norm(V[B[:, 0]] - V[B[:, 1]], axis=1).sum())


def vertices_inside_edges(V: np.ndarray, F: np.ndarray, *, rel: float = 1e-7) -> int:
    """Vertices lying strictly inside an edge they are not an end of (geometric T-junctions)."""
    E, _ = edge_counts(F)
    a, b = V[E[:, 0]], V[E[:, 1]]
    half = 0.5 * np.linalg.norm(b - a, axis=1)
    near = cKDTree(V).query_ball_point(0.5 * (a + b), half * (1 + 1e-9))
    lens = np.array([len(x) for x in near])
    ei = np.repeat(np.arange(len(E)), lens)
    vi = np.concatenate([np.asarray(x, dtype=np.int64) for x in near]) if lens.sum() else np.zeros(0, dtype=np.int64)
    keep = (vi != E[ei, 0]) & (vi != E[ei, 1])
    ei, vi = ei[keep], vi[keep]
    d = b[ei] - a[ei]
    w = V[vi] - a[ei]
    L2 = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", w, d) / L2
    off = np.linalg.norm(np.cross(d, w), axis=1) / np.sqrt(L2)  # distance to the edge's line
    return int(((t > 1e-9) & (t < 1 - 1e-9) & (off <= rel * np.sqrt(L2))).sum())


def check_conforming(V, F, V2, F2, info, *, closed: bool) -> None:
    n, m = len(V), len(F)
    assert np.array_equal(V2[:n], V)  # the input's vertices are kept, unmoved, in order
    np.testing.assert_array_equal(info.interpolate(V), V2)  # every new vertex is its edge's midpoint
    split = np.zeros(m, dtype=bool)
    split[info.face_parent[m:]] = True
    assert np.array_equal(F2[:m][~split], F[~split])  # faces not split keep their slot
    assert np.array_equal(info.face_parent[:m], np.arange(m))
    E2, c2 = edge_counts(F2)
    assert c2.max() <= 2  # no edge shared by three faces
    # no T-junction: the edge a new vertex halves is gone, and no vertex lies inside any edge
    key = set(map(tuple, E2.tolist()))
    assert not any(tuple(sorted(p)) in key for p in info.parents.tolist())
    assert vertices_inside_edges(V2, F2) == 0
    assert euler(V2, F2) == euler(V, F)
    assert boundary_length(V2, F2) == pytest.approx(boundary_length(V, F), rel=1e-9, abs=1e-12)
    if closed:
        assert c2.min() == 2  # no new boundary edge
        m2 = trimesh.Trimesh(V2, F2, process=False)
        assert m2.is_watertight and m2.is_winding_consistent


def check_edges(V2, F2, info, mask, max_edge) -> None:
    """Every face of the refined region is no longer than max_edge, unless the level cap was hit."""
    region = mask[info.face_parent]
    P = V2[F2[region]]
    longest = np.linalg.norm(P - P[:, [1, 2, 0]], axis=2).max(axis=1) if region.any() else np.zeros(0)
    if info.capped:
        assert longest.max() > max_edge
    else:
        assert (longest <= max_edge * (1 + 1e-9)).all()


def grid(n: int, size: float = 1.0, rng=None, *, flips: bool = False, z: float = 0.0):
    """A (n x n)-vertex triangulated square, optionally with random diagonals and heights."""
    x = np.linspace(0.0, size, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    Z = np.zeros_like(X) if rng is None or z == 0 else z * rng.standard_normal(X.shape)
    V = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a, b, c, d = (i * n + j).ravel(), (i * n + j + 1).ravel(), ((i + 1) * n + j).ravel(), ((i + 1) * n + j + 1).ravel()
    flip = rng.random(a.shape) < 0.5 if (flips and rng is not None) else np.zeros(a.shape, dtype=bool)
    F1 = np.where(flip[:, None], np.stack([a, c, b], 1), np.stack([a, c, d], 1))
    F2 = np.where(flip[:, None], np.stack([b, c, d], 1), np.stack([a, d, b], 1))
    return V, np.concatenate([F1, F2])


# --- analytic cases ----------------------------------------------------------------------------------
def test_midpoint_refinement_keeps_a_flat_patch_area_and_halves_its_edges():
    V, F = grid(9, 1.0)
    c = V[F].mean(axis=1)
    mask = np.hypot(c[:, 0] - 0.5, c[:, 1] - 0.5) < 0.3
    V2, F2, info = refine_faces(V, F, mask, 0.125 * np.sqrt(2) / 4 + 1e-9, 3)
    assert info.levels == 2 and not info.capped  # diagonals 0.177 -> 0.044 in two levels
    area = lambda V, F: 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    assert area(V2, F2).sum() == pytest.approx(area(V, F).sum(), rel=1e-9)
    assert area(V2, F2)[mask[info.face_parent]].sum() == pytest.approx(area(V, F)[mask].sum(), rel=1e-9)
    assert (F2 >= 0).all() and np.cross(V2[F2[:, 1]] - V2[F2[:, 0]], V2[F2[:, 2]] - V2[F2[:, 0]])[:, 2].min() > 0  # orientation kept
    check_conforming(V, F, V2, F2, info, closed=False)
    check_edges(V2, F2, info, mask, 0.125 * np.sqrt(2) / 4 + 1e-9)


def test_a_face_with_one_two_or_three_split_neighbours_is_closed_into_two_three_or_four():
    V = np.array([[0, 0, 0], [2, 0, 0], [1, 2, 0], [1, -2, 0], [3, 2, 0], [-1, 2, 0]], float)
    F = np.array([[0, 1, 2], [0, 3, 1], [1, 4, 2], [0, 2, 5]])  # a centre face and its three neighbours
    for mask, children in (([1, 0, 0, 0], [4, 2, 2, 2]), ([0, 1, 1, 0], [3, 4, 4, 1]), ([0, 1, 1, 1], [4, 4, 4, 4])):
        V2, F2, info = refine_faces(V, F, np.array(mask, dtype=bool), 1.0, 1)
        assert info.levels == 1 and np.bincount(info.face_parent, minlength=4).tolist() == children
        check_conforming(V, F, V2, F2, info, closed=False)
    V2, F2, info = refine_faces(V, F, np.array([1, 0, 0, 0], dtype=bool), 1.0, 1)
    assert info.n_new == 3 and info.on_border.all()  # the region's edges are all on its border


def test_nothing_changes_when_no_face_is_too_long_and_bad_arguments_are_refused():
    V, F = grid(5)
    V2, F2, info = refine_faces(V, F, np.ones(len(F), dtype=bool), 1.0, 3)
    assert info.levels == 0 and info.n_new == 0 and np.array_equal(F2, F) and np.array_equal(V2, V)
    _, _, capped = refine_faces(V, F, np.ones(len(F), dtype=bool), 1e-3, 1)
    assert capped.capped and capped.levels == 1
    with pytest.raises(BadInput, match="max_edge"):
        refine_faces(V, F, np.ones(len(F), dtype=bool), 0.0, 3)
    with pytest.raises(BadInput, match="face_mask"):
        refine_faces(V, F, np.ones(3, dtype=bool), 0.1, 3)
    with pytest.raises(BadInput, match="max_level"):
        refine_faces(V, F, np.ones(len(F), dtype=bool), 0.1, -1)
    with pytest.raises(BadInput, match="index vertices"):
        refine_faces(V, F + 100, np.ones(len(F), dtype=bool), 0.1, 1)
    with pytest.raises(BadInput, match="split_if"):
        refine_faces(V, F, np.ones(len(F), dtype=bool), 0.1, 1, split_if=lambda X, T: np.ones(1, dtype=bool))


def test_split_if_stops_the_refinement_where_it_refuses():
    V, F = grid(9)
    left = lambda X, T: X[T].mean(axis=1)[:, 0] < 0.5  # refine only the left half
    V2, F2, info = refine_faces(V, F, np.ones(len(F), dtype=bool), 0.02, 3, split_if=left)
    c = V2[F2].mean(axis=1)
    P = V2[F2]
    longest = np.linalg.norm(P - P[:, [1, 2, 0]], axis=2).max(axis=1)
    assert longest[c[:, 0] > 0.6].min() > 0.1 and longest[c[:, 0] < 0.4].max() < 0.03
    check_conforming(V, F, V2, F2, info, closed=False)


# --- real data ---------------------------------------------------------------------------------------
def test_refining_the_crown_of_a_real_splash_frame_keeps_it_a_closed_manifold():
    path = require_shared("fluids", "drop_splash")
    fr = MeshSequence(path)[20]
    V, F = fr.vertices.astype(np.float64), fr.faces.astype(np.int64)
    m0 = trimesh.Trimesh(V, F, process=False)
    assert m0.is_watertight
    c = V[F].mean(axis=1)
    mask = np.hypot(c[:, 0], c[:, 2]) < 0.15  # the crown and the pool around it
    V2, F2, info = refine_faces(V, F, mask, 0.003, 3)
    assert info.levels == 3 and info.n_new > 10000
    check_conforming(V, F, V2, F2, info, closed=True)
    check_edges(V2, F2, info, mask, 0.003)
    m2 = trimesh.Trimesh(V2, F2, process=False)
    assert m2.euler_number == m0.euler_number
    # the new vertices lie on the old triangles: area and enclosed volume do not change
    assert m2.area == pytest.approx(m0.area, rel=1e-9) and m2.volume == pytest.approx(m0.volume, rel=1e-9)


# --- properties --------------------------------------------------------------------------------------
@st.composite
def meshes_and_masks(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    if draw(st.booleans()):
        ico = trimesh.creation.icosphere(subdivisions=draw(st.integers(0, 2)))
        V = ico.vertices * (1 + 0.2 * rng.random((len(ico.vertices), 1)))
        F, closed = np.asarray(ico.faces, dtype=np.int64), True
    else:
        V, F = grid(draw(st.integers(3, 8)), 1.0, rng, flips=True, z=0.05)
        closed = False
    mask = rng.random(len(F)) < draw(st.floats(0.05, 1.0))
    max_edge = draw(st.floats(0.02, 1.5))
    return V, F, mask, max_edge, draw(st.integers(0, 3)), closed


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(meshes_and_masks())
def test_refinement_is_conforming_on_any_mesh_and_mask(case):
    V, F, mask, max_edge, levels, closed = case
    V2, F2, info = refine_faces(V, F, mask, max_edge, levels)
    check_conforming(V, F, V2, F2, info, closed=closed)
    assert info.levels <= levels and (not info.capped or info.levels == levels)
    check_edges(V2, F2, info, mask, max_edge)


# --- the paste with refinement (insertion.py) --------------------------------------------------------
SPIKES = (26, 34)  # texel columns / rows of the spikes: texel centres at -4.1 cm and 1.9 cm, 1.1 cm off the target's grid


def spikes_feature(R: int = 64, half: float = 0.24, height: float = 0.05, *, covered_everywhere: bool = False) -> FeatureRepresentation:
    """A texture frame (7.5 mm texels) holding four narrow spikes (1.5 texels wide) of ``height`` along n."""
    step = 2 * half / R
    c = (np.arange(R) + 0.5) * step - half
    U, W = np.meshgrid(c, c, indexing="xy")
    h = np.zeros((R, R))
    for i in SPIKES:
        for j in SPIKES:
            h = np.maximum(h, height * np.exp(-((np.hypot(U - c[j], W - c[i]) / (1.5 * step)) ** 2)))
    disp = np.zeros((R, R, 3), np.float32)
    disp[..., 2] = h
    nrm = np.zeros((R, R, 3), np.float32)
    nrm[..., 2] = 1.0
    mask = h > (-1.0 if covered_everywhere else 0.01 * height)  # like a copied feature: texels off the spikes are not covered
    disp[~mask] = 0.0
    f = TextureFrame(0, np.zeros(3), half, disp, nrm, mask, height, 0.0)
    return FeatureRepresentation([f], np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]), np.zeros(3))


def flat_target(n: int = 41, size: float = 1.2):
    """A flat, y-up square of 3 cm edges (diagonals 4.2 cm) centred on the origin, normals up."""
    V, F = grid(n, size)
    V = V[:, [0, 2, 1]] - [size / 2, 0, size / 2]
    return V, F[:, [0, 2, 1]]


def test_a_refined_paste_keeps_narrow_spikes_that_the_coarse_target_misses():
    rep = spikes_feature()
    V, F = flat_target()
    tf = TargetFrame.from_arrays(V, F)
    pl = placement_for(rep, SpaceTimeTransform((0.0, 0.0, 0.0)), tf)
    plain = insert_frame(tf, rep, 0, pl)
    ref = insert_frame(tf, rep, 0, pl, refine=True)
    assert ref.refinement is not None and ref.refinement.levels == 3 and ref.added == ref.refinement.n_new > 0 and plain.added == 0
    f = rep.frames[0]
    c = (np.arange(f.size) + 0.5) * f.step - f.half_size
    for i in SPIKES:
        for j in SPIKES:
            x, z = c[j], -c[i]  # local (u, v) = world (x, -z)
            near = lambda P: P[np.hypot(P[:, 0] - x, P[:, 2] - z) < 0.02, 1].max() / 0.05
            assert near(plain.vertices) < 0.5 and near(ref.vertices) > 0.9, (i, j, near(plain.vertices), near(ref.vertices))
    k = len(plain.moved)
    assert np.array_equal(ref.moved[:k], plain.moved)  # the target's own vertices of Π move exactly as before
    np.testing.assert_allclose(ref.displacement[:k], plain.displacement, rtol=0, atol=1e-15)
    assert np.array_equal(ref.vertices[: len(V)], plain.vertices)
    check_conforming(V, F, ref.refinement.interpolate(V), ref.faces, ref.refinement, closed=False)
    assert not ref.refinement.on_border.any()  # the spikes are far inside Π: its border is not refined
    # only where the texture has content: every new vertex is near a spike (within a coarse face of its covered disc)
    centres = np.array([[c[j], -c[i]] for i in SPIKES for j in SPIKES])
    new = ref.vertices[len(V) :][:, [0, 2]]
    assert np.linalg.norm(new[:, None] - centres[None], axis=2).min(axis=1).max() < 0.07


def test_the_border_of_a_refined_patch_stays_on_the_target_surface():
    rep = spikes_feature(covered_everywhere=True)  # every face of Π is refined, up to its border
    rep.move_frame(0, (0.0, 0.0, 0.01))  # and a trajectory edit lifts the whole patch by 1 cm
    V, F = flat_target()
    tf = TargetFrame.from_arrays(V, F)
    pl = placement_for(rep, SpaceTimeTransform((0.0, 0.0, 0.0)), tf)
    ref = insert_frame(tf, rep, 0, pl, refine=True)
    info = ref.refinement
    border_new = len(V) + np.flatnonzero(info.on_border)
    assert border_new.size > 100 and np.abs(ref.vertices[border_new, 1]).max() == 0.0  # fixed like Π's border
    inner_new = len(V) + np.flatnonzero(~info.on_border)
    assert np.median(ref.vertices[inner_new, 1]) > 0.009  # the inside is lifted
    check_conforming(V, F, info.interpolate(V), ref.faces, info, closed=False)


def test_a_paste_of_weight_zero_or_no_levels_is_not_refined():
    rep = spikes_feature()
    V, F = flat_target()
    tf = TargetFrame.from_arrays(V, F)
    pl = placement_for(rep, SpaceTimeTransform((0.0, 0.0, 0.0)), tf)
    z = insert_frame(tf, rep, 0, pl, weight=0.0, refine=True)
    assert z.refinement is None and np.array_equal(z.vertices, V) and np.array_equal(z.faces, F)
    plain = insert_frame(tf, rep, 0, pl)
    none = insert_frame(tf, rep, 0, pl, refine=True, refine_levels=0)
    assert none.refinement is None and np.array_equal(none.vertices, plain.vertices)
    for bad in (0, -1.0, float("nan"), True):
        with pytest.raises(BadInput, match="refine_texels"):
            insert_frame(tf, rep, 0, pl, refine=True, refine_texels=bad)
    with pytest.raises(BadInput, match="refine_levels"):
        insert_frame(tf, rep, 0, pl, refine=True, refine_levels=7)
