"""Tests of smartshapes.core.morphology (thesis 4.3.3.1, Eqs. 4.10-4.17).

Every operator is checked against the set definitions evaluated the slow, obvious way (Python sets
over the faces), then against the algebraic laws of morphology with hypothesis.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import shortest_path

from smartshapes.core import mesh as M
from smartshapes.core.morphology import border, closure, dilate, erode, opening
from smartshapes.errors import BadInput
from shared_data import require_shared


def _grid(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(nx * ny)], axis=1)
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return V, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


# A 9 x 8 grid plus one vertex in no face (index 72): n = 73.
NX, NY = 9, 8
_V, _F = _grid(NX, NY)
_V = np.vstack([_V, [100.0, 100.0, 0.0]])
N = len(_V)
A = M.vertex_adjacency(_F, N)


# --- the slow, obviously correct reference (Eqs. 4.10-4.17 read literally) ------------------------
def _neib(F, n):
    """Eq. 4.11: n' is a neighbour of n when some face contains both (n itself included)."""
    out = [{i} for i in range(n)]
    for face in F:
        for i in face:
            out[i] |= set(face.tolist())
    return out


NEIB = _neib(_F, N)


def ref_border(R):
    return {n for n in R if any(m not in R for m in NEIB[n])}  # Eq. 4.10


def ref_erode(R, k=1):
    for _ in range(k):
        R = {n for n in R if all(m in R for m in NEIB[n])}  # Eq. 4.12
    return R


def ref_dilate(R, k=1):
    for _ in range(k):
        R = {n for n in range(N) if any(m in R for m in NEIB[n])} | R  # Eq. 4.13 (R kept)
    return R


def to_set(mask):
    return set(np.flatnonzero(mask).tolist())


def to_mask(s):
    m = np.zeros(N, dtype=bool)
    m[list(s)] = True
    return m


masks = st.lists(st.booleans(), min_size=N, max_size=N).map(np.array)
orders = st.integers(min_value=0, max_value=3)


# --- against the definitions ----------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(R=masks, k=orders)
def test_operators_match_the_set_definitions(R, k):
    S = to_set(R)
    assert to_set(border(A, R)) == ref_border(S)
    assert to_set(erode(A, R, k)) == ref_erode(S, k)
    assert to_set(dilate(A, R, k)) == ref_dilate(S, k)
    assert to_set(opening(A, R, k)) == ref_dilate(ref_erode(S, k), k)  # Eq. 4.16
    assert to_set(closure(A, R, k)) == ref_erode(ref_dilate(S, k), k)  # Eq. 4.17


def test_erosion_removes_exactly_the_border():
    R = to_mask({i for i in range(NX * NY) if 2 <= i % NX <= 6 and 2 <= i // NX <= 5})
    np.testing.assert_array_equal(erode(A, R), R & ~border(A, R))


def test_dilation_of_order_k_reaches_the_vertices_within_k_edges():
    s = trimesh.creation.icosphere(3)
    Asph = M.vertex_adjacency(s.faces)
    dist = shortest_path(Asph.astype(float), unweighted=True, indices=[0, 17])
    seed = np.zeros(len(s.vertices), dtype=bool)
    seed[[0, 17]] = True
    for k in range(5):
        np.testing.assert_array_equal(dilate(Asph, seed, k), dist.min(axis=0) <= k)


def test_a_closed_mesh_has_no_border_and_is_its_own_erosion():
    s = trimesh.creation.icosphere(2)
    everything = np.ones(len(s.vertices), dtype=bool)
    Asph = M.vertex_adjacency(s.faces)
    assert not border(Asph, everything).any()
    assert erode(Asph, everything, 5).all()


def test_vertex_in_no_face_is_kept_by_erosion_and_dilation():
    R = to_mask({N - 1})
    np.testing.assert_array_equal(erode(A, R), R)
    np.testing.assert_array_equal(dilate(A, R, 3), R)


def test_closure_fills_a_one_vertex_hole_and_opening_removes_a_one_vertex_speck():
    full = to_mask(set(range(NX * NY)))
    centre = 4 * NX + 4
    holed = full.copy()
    holed[centre] = False
    assert closure(A, holed)[centre]
    speck = to_mask({centre})
    assert not opening(A, speck).any()


def test_index_arrays_and_surface_meshes_are_accepted():
    mesh = M.SurfaceMesh(_V, _F)
    ids = np.array([10, 11, 12, 20, 21])
    R = to_mask(set(ids.tolist()))
    np.testing.assert_array_equal(dilate(A, ids, 2), dilate(A, R, 2))
    np.testing.assert_array_equal(erode(mesh, R), erode(A, R))
    np.testing.assert_array_equal(border(A.astype(float), ids), border(A, R))


def test_order_zero_is_the_identity_and_bad_arguments_raise_bad_input():
    R = to_mask({3, 4, 30})
    for op in (erode, dilate, opening, closure):
        np.testing.assert_array_equal(op(A, R, 0), R)
    with pytest.raises(BadInput, match="order"):
        dilate(A, R, -1)
    with pytest.raises(BadInput, match="one entry per vertex"):
        erode(A, np.ones(N + 1, dtype=bool))
    with pytest.raises(BadInput, match="sparse vertex adjacency"):
        border(np.eye(N, dtype=bool), R)


def test_operators_do_not_modify_their_input():
    R = to_mask({10, 11, 12})
    before = R.copy()
    for op in (erode, dilate, opening, closure):
        op(A, R, 2)
    border(A, R)
    np.testing.assert_array_equal(R, before)


# --- algebraic properties -------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(R=masks, k=st.integers(min_value=1, max_value=3))
def test_opening_is_anti_extensive_and_idempotent(R, k):
    O = opening(A, R, k)
    assert not (O & ~R).any()
    np.testing.assert_array_equal(opening(A, O, k), O)


@settings(max_examples=60, deadline=None)
@given(R=masks, k=st.integers(min_value=1, max_value=3))
def test_closure_is_extensive_and_idempotent(R, k):
    C = closure(A, R, k)
    assert not (R & ~C).any()
    np.testing.assert_array_equal(closure(A, C, k), C)


@settings(max_examples=60, deadline=None)
@given(R=masks, k=orders)
def test_erosion_and_dilation_are_dual_and_bracket_the_part(R, k):
    np.testing.assert_array_equal(erode(A, R, k), ~dilate(A, ~R, k))
    E, D = erode(A, R, k), dilate(A, R, k)
    assert not (E & ~R).any() and not (R & ~D).any()


@settings(max_examples=40, deadline=None)
@given(R=masks, S=masks, k=orders)
def test_erosion_and_dilation_are_monotone(R, S, k):
    small, big = R & S, R | S
    assert not (dilate(A, small, k) & ~dilate(A, big, k)).any()
    assert not (erode(A, small, k) & ~erode(A, big, k)).any()


# --- real data ------------------------------------------------------------------------------------
def test_morphology_on_a_real_liquid_frame_brackets_a_curvature_selection():
    with np.load(require_shared("fluids", "drop_splash", "frame_0020.npz")) as z:
        V, F = z["vertices"], z["faces"]
    mesh = M.SurfaceMesh(V, F)
    R = mesh.mean_curvature < -20.0  # concave regions (curv = -2H > 40 m^-1, Eq. 4.18)
    assert 0 < R.sum() < len(V)
    O, C = opening(mesh, R, 2), closure(mesh, R, 2)
    assert not (O & ~R).any() and not (R & ~C).any()
    assert O.sum() < R.sum() < C.sum()
    # the border touches the outside: each border vertex has a neighbour outside R
    B = border(mesh, R)
    assert np.all(np.asarray(mesh.adjacency @ ~R, dtype=bool)[B])
    assert not (B & ~R).any()
