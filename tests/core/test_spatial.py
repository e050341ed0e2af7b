"""Neighbour indices: KDTreeIndex and UniformGrid (hashed and dense) against brute force and each other."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smartshapes.core import spatial
from smartshapes.core.spatial import (
    KDTreeIndex,
    NeighbourIndex,
    UniformGrid,
    grid_count_radius,
    grid_insert,
    grid_query_knn,
    grid_query_radius,
    grid_remove,
)
from smartshapes.errors import BadInput

from shared_data import REPO

# --------------------------------------------------------------------------------------------
# brute-force oracle (the same closed-ball predicate, summed axis by axis)
# --------------------------------------------------------------------------------------------


def brute_d2(P, q):
    s = np.zeros(len(P))
    for a in range(P.shape[1]):
        d = P[:, a] - q[a]
        s = s + d * d
    return s


def brute_radius(P, ids, Q, r):
    r = np.broadcast_to(np.asarray(r, dtype=float), (len(Q),))
    return [np.sort(ids[brute_d2(P, q) <= rr * rr]) for q, rr in zip(Q, r)]


def brute_knn(P, ids, Q, k):
    dist = np.full((len(Q), k), np.inf)
    out = np.full((len(Q), k), -1, dtype=np.int64)
    for t, q in enumerate(Q):
        d2 = brute_d2(P, q)
        o = np.lexsort((ids, d2))[:k]
        dist[t, : len(o)] = np.sqrt(d2[o])
        out[t, : len(o)] = ids[o]
    return dist, out


def brute_pairs(P, ids, r):
    """Pairs (ids[a], ids[b]), a < b, within r; ``ids`` increasing."""
    n = len(P)
    D = np.zeros((n, n))
    for ax in range(P.shape[1]):
        d = P[:, None, ax] - P[None, :, ax]
        D = D + d * d
    a, b = np.triu_indices(n, 1)
    keep = D[a, b] <= r * r
    pr = np.stack([ids[a][keep], ids[b][keep]], axis=1).astype(np.int64).reshape(-1, 2)
    return pr[np.lexsort((pr[:, 1], pr[:, 0]))]


def make_indices(P, cell, bounds):
    """KD tree, hashed grid and dense grid over the same points (ids = row numbers)."""
    return {
        "kdtree": KDTreeIndex(P),
        "hashed": UniformGrid.from_points(P, cell),
        "dense": UniformGrid.from_points(P, cell, bounds=bounds),
    }


def assert_same_answers(index, P, ids, Q, r, k, r_pairs):
    got = index.query_radius(Q, r)
    want = brute_radius(P, ids, Q, r)
    assert len(got) == len(want)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
    off, flat = index.query_radius_csr(Q, r)
    np.testing.assert_array_equal(np.diff(off), [len(w) for w in want])
    np.testing.assert_array_equal(flat, np.concatenate(want) if want else [])
    np.testing.assert_array_equal(index.count_radius(Q, r), [len(w) for w in want])
    d, i = index.query_knn(Q, k)
    wd, wi = brute_knn(P, ids, Q, k)
    np.testing.assert_array_equal(i, wi)
    np.testing.assert_array_equal(d, wd)
    np.testing.assert_array_equal(index.pairs_within(r_pairs), brute_pairs(P, ids, r_pairs))


def check_grid_structure(grid):
    """Linked lists, buckets and the live/free permutation are mutually consistent."""
    g = grid.arrays()
    n = len(grid)
    cap = grid.capacity
    assert sorted(g.perm.tolist()) == list(range(cap))
    np.testing.assert_array_equal(g.perm[g.slot], np.arange(cap))
    live = set(g.perm[:n].tolist())
    seen = []
    for b in np.flatnonzero(g.head >= 0):
        i, prev = g.head[b], -1
        while i >= 0:
            assert g.bkt[i] == b and g.prv[i] == prev
            seen.append(int(i))
            prev, i = i, g.nxt[i]
    assert sorted(seen) == sorted(live)
    dead = np.setdiff1d(np.arange(cap), list(live))
    assert np.all(g.bkt[dead] == -1) and np.isnan(g.pos[dead]).all()
    assert np.all(np.array(sorted(live), dtype=np.int64) < g.state[1]) if live else True


# --------------------------------------------------------------------------------------------
# analytic cases
# --------------------------------------------------------------------------------------------

LATTICE = np.array([[x, y] for x in range(5) for y in range(5)], dtype=float)
LATTICE_BOUNDS = ((0.0, 0.0), (4.0, 4.0))


@pytest.mark.parametrize("kind", ["kdtree", "hashed", "dense"])
def test_radius_is_a_closed_ball_on_a_lattice(kind):
    idx = make_indices(LATTICE, 1.0, LATTICE_BOUNDS)[kind]
    centre = 12  # (2, 2)
    (got,) = idx.query_radius(LATTICE[centre], 1.0)
    np.testing.assert_array_equal(got, [7, 11, 12, 13, 17])  # the 4 neighbours at exactly 1 count
    assert idx.count_radius([[2.0, 2.0]], np.nextafter(1.0, 0))[0] == 1
    assert idx.count_radius([[2.0, 2.0]], np.sqrt(2.0))[0] == 9
    np.testing.assert_array_equal(idx.query_radius([[2.0, 2.0]], 0.0)[0], [12])


@pytest.mark.parametrize("kind", ["kdtree", "hashed", "dense"])
def test_knn_orders_by_distance_then_by_id_on_ties(kind):
    idx = make_indices(LATTICE, 1.0, LATTICE_BOUNDS)[kind]
    d, i = idx.query_knn([[2.0, 2.0]], 6)
    np.testing.assert_array_equal(i[0], [12, 7, 11, 13, 17, 6])  # the 4 ties at 1 by id, then a corner
    np.testing.assert_allclose(d[0], [0, 1, 1, 1, 1, np.sqrt(2)])
    # the query 'between' four lattice points: four exact ties
    d, i = idx.query_knn([[1.5, 1.5]], 3)
    np.testing.assert_array_equal(i[0], [6, 7, 11])


@pytest.mark.parametrize("kind", ["kdtree", "hashed", "dense"])
def test_duplicate_points_are_all_found_and_ordered_by_id(kind):
    P = np.array([[0.5, 0.5]] * 4 + [[0.9, 0.9]])
    idx = make_indices(P, 0.2, ((0, 0), (1, 1)))[kind]
    np.testing.assert_array_equal(idx.query_radius([[0.5, 0.5]], 0.0)[0], [0, 1, 2, 3])
    np.testing.assert_array_equal(idx.query_knn([[0.5, 0.5]], 2)[1][0], [0, 1])
    np.testing.assert_array_equal(idx.pairs_within(0.0), [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


@pytest.mark.parametrize("kind", ["kdtree", "hashed", "dense"])
def test_knn_pads_with_inf_and_minus_one_when_fewer_than_k_points(kind):
    P = np.array([[0.0, 0.0], [3.0, 4.0]])
    idx = make_indices(P, 1.0, ((0, 0), (5, 5)))[kind]
    d, i = idx.query_knn([[0.0, 0.0], [3.0, 4.0]], 4)
    np.testing.assert_array_equal(i, [[0, 1, -1, -1], [1, 0, -1, -1]])
    np.testing.assert_array_equal(d, [[0, 5, np.inf, np.inf], [0, 5, np.inf, np.inf]])


@pytest.mark.parametrize("kind", ["kdtree", "hashed", "dense"])
def test_empty_index_answers_empty(kind):
    idx = make_indices(np.zeros((0, 3)), 1.0, ((0, 0, 0), (1, 1, 1)))[kind]
    assert len(idx) == 0 and idx.ids().shape == (0,) and idx.points.shape == (0, 3)
    Q = np.array([[0.1, 0.2, 0.3], [5.0, 5.0, 5.0]])
    assert [a.tolist() for a in idx.query_radius(Q, 1.0)] == [[], []]
    off, flat = idx.query_radius_csr(Q, 1.0)
    assert off.tolist() == [0, 0, 0] and flat.shape == (0,)
    assert idx.count_radius(Q, 2.0).tolist() == [0, 0]
    d, i = idx.query_knn(Q, 2)
    assert np.isinf(d).all() and (i == -1).all() and d.shape == (2, 2)
    assert idx.pairs_within(1.0).shape == (0, 2)
    # no query points: empty answers of the right shapes
    assert idx.query_radius(np.zeros((0, 3)), 1.0) == []
    assert idx.query_knn(np.zeros((0, 3)), 3)[1].shape == (0, 3)


@pytest.mark.parametrize("kind", ["kdtree", "hashed", "dense"])
def test_every_index_satisfies_the_neighbour_index_protocol(kind):
    idx = make_indices(LATTICE, 1.0, LATTICE_BOUNDS)[kind]
    assert isinstance(idx, NeighbourIndex)
    assert idx.dim == 2 and len(idx) == 25
    np.testing.assert_array_equal(idx.ids(), np.arange(25))
    np.testing.assert_array_equal(idx.points, LATTICE)
    with pytest.raises(ValueError):
        idx.points[0, 0] = 7.0  # read-only view


def test_per_query_radii_apply_to_their_own_query():
    P = np.random.default_rng(3).random((300, 2))
    Q = np.random.default_rng(4).random((50, 2))
    r = np.linspace(0.0, 0.2, 50)
    want = brute_radius(P, np.arange(300), Q, r)
    for idx in make_indices(P, 0.05, ((0, 0), (1, 1))).values():
        for g, w in zip(idx.query_radius(Q, r), want):
            np.testing.assert_array_equal(g, w)
        np.testing.assert_array_equal(idx.count_radius(Q, r), [len(w) for w in want])


def test_removed_point_is_not_found_and_reinserting_reuses_its_id():
    grid = UniformGrid(0.1, dim=2)
    ids = grid.insert_many([[0.0, 0.0], [0.05, 0.0], [0.5, 0.5]])
    np.testing.assert_array_equal(ids, [0, 1, 2])
    grid.remove(1)
    assert len(grid) == 2 and not grid.is_live(1) and grid.is_live([0, 2]).all()
    assert grid.query_radius([[0.0, 0.0]], 0.1)[0].tolist() == [0]
    assert np.isnan(grid.points[1]).all()
    new = grid.insert([0.04, 0.0])
    assert new == 1  # the freed id comes back first
    assert grid.query_radius([[0.0, 0.0]], 0.1)[0].tolist() == [0, 1]
    np.testing.assert_array_equal(grid.points[1], [0.04, 0.0])
    assert grid.insert([0.9, 0.9]) == 3  # then never-used ids, in order
    check_grid_structure(grid)


@pytest.mark.parametrize("bounds", [None, ((0, 0), (1, 1))])
def test_ids_of_the_other_points_are_stable_after_removals(bounds):
    rng = np.random.default_rng(0)
    P = rng.random((500, 2))
    grid = UniformGrid(0.05, 2, bounds=bounds, capacity=8)  # also forces several doublings
    ids = grid.insert_many(P)
    np.testing.assert_array_equal(ids, np.arange(500))
    gone = rng.choice(500, 200, replace=False)
    grid.remove_many(gone)
    keep = np.setdiff1d(np.arange(500), gone)
    np.testing.assert_array_equal(grid.ids(), keep)
    np.testing.assert_array_equal(grid.points[keep], P[keep])
    d, i = grid.query_knn(P[keep], 1)
    np.testing.assert_array_equal(i[:, 0], keep)  # each point is its own nearest, under its old id
    check_grid_structure(grid)


@pytest.mark.parametrize("bounds", [None, ((0, 0, 0), (1, 1, 1))])
def test_move_keeps_the_id_and_updates_the_neighbourhoods(bounds):
    grid = UniformGrid(0.1, 3, bounds=bounds)
    grid.insert_many([[0.1, 0.1, 0.1], [0.9, 0.9, 0.9], [0.12, 0.1, 0.1]])
    grid.move(2, [0.88, 0.9, 0.9])
    assert grid.query_radius([[0.1, 0.1, 0.1]], 0.1)[0].tolist() == [0]
    assert grid.query_radius([[0.9, 0.9, 0.9]], 0.1)[0].tolist() == [1, 2]
    grid.move_many([0, 1], [[0.5, 0.5, 0.5], [0.51, 0.5, 0.5]])  # a flock frame
    assert grid.query_radius([[0.5, 0.5, 0.5]], 0.02)[0].tolist() == [0, 1]
    grid.move(0, [0.505, 0.5, 0.5])  # a move inside its own cell
    np.testing.assert_array_equal(grid.points[0], [0.505, 0.5, 0.5])
    check_grid_structure(grid)


def test_points_outside_dense_bounds_are_clamped_but_found_exactly():
    rng = np.random.default_rng(1)
    P = rng.uniform(-3, 4, (400, 2))  # most points lie outside the bounds [0, 1]^2
    ids = np.arange(400)
    grid = UniformGrid.from_points(P, 0.25, bounds=(0, 1, 0, 1))  # flat (xmin, xmax, ymin, ymax)
    assert_same_answers(grid, P, ids, rng.uniform(-4, 5, (40, 2)), 0.6, 5, 0.3)


def test_hashed_grid_handles_far_apart_and_huge_coordinates():
    P = np.array([[0.0, 0.0], [1e6, 0.0], [0.0, -1e6], [1e15, 1e15], [1e15 + 0.5, 1e15], [-1e15, 3.0]])
    ids = np.arange(len(P))
    grid = UniformGrid.from_points(P, 0.01)  # cells far beyond +-2**40 are clamped: still exact
    Q = np.array([[1.0, 1.0], [1e15, 1e15 + 0.1], [-1e15, 0.0]])
    assert_same_answers(grid, P, ids, Q, 1.0, 3, 0.6)
    assert_same_answers(KDTreeIndex(P), P, ids, Q, 1.0, 3, 0.6)


def test_a_radius_much_larger_than_the_cells_scans_instead_of_enumerating_cells():
    P = np.random.default_rng(2).random((1000, 3))
    grid = UniformGrid.from_points(P, 1e-4)  # 1e12 cells would cover the ball
    before = grid.arrays().state[2]
    assert grid.count_radius([[0.5, 0.5, 0.5]], 10.0).tolist() == [1000]
    assert grid.arrays().state[2] - before == 1000  # one look at each point, no more
    d, i = grid.query_knn([[0.5, 0.5, 0.5]], 3)
    np.testing.assert_array_equal(i, brute_knn(P, np.arange(1000), [[0.5, 0.5, 0.5]], 3)[1])


def test_cells_sharing_a_hashed_bucket_inside_one_query_never_duplicate_a_point():
    grid = UniformGrid(1.0, 1, capacity=64)  # the smallest table: 8 slots of 16-cell blocks
    g = grid.arrays()
    params = spatial._params(g)
    b = next(b for b in range(1000) if spatial._block_hash(params, b, 0, 0) == spatial._block_hash(params, b + 1, 0, 0))
    # cells 16b+8 and 16(b+1)+8 share one bucket, and the query range below covers both
    grid.insert([16 * b + 8.5])
    fill = grid.insert_many(np.arange(30.0)[:, None] - 1e6)  # far away: so that cells get visited
    assert grid.arrays() is g  # same table
    assert grid.count_radius([[16 * b + 16.5]], 8.0).tolist() == [1]
    assert grid.query_radius([[16 * b + 16.5]], 8.0)[0].tolist() == [0]
    d, i = grid.query_knn([[16 * b + 24.5]], 2)  # the point is met in ring 0 and ring 16: once only
    assert i.tolist() == [[0, fill[-1]]] and d[0, 0] == 16.0
    far = grid.insert([16 * b + 24.5])  # the other cell of the shared bucket
    assert grid.count_radius([[16 * b + 16.5]], 8.0).tolist() == [2]
    assert grid.query_knn([[16 * b + 24.5]], 1)[1].tolist() == [[far]]


def test_a_one_dimensional_grid_matches_brute_force():
    P = np.random.default_rng(5).uniform(0, 10, (200, 1))
    Q = np.random.default_rng(6).uniform(-1, 11, (30, 1))
    for idx in make_indices(P, 0.5, (0, 10)).values():
        assert_same_answers(idx, P, np.arange(200), Q, 0.7, 4, 0.05)


def test_capacity_doubles_and_reserve_makes_room_ahead():
    grid = UniformGrid(1.0, 2, capacity=4)
    grid.insert_many(np.zeros((5, 2)))
    assert grid.capacity == 8
    grid.reserve(100)
    assert grid.capacity == 128 and len(grid) == 5
    g = grid.arrays()
    for _ in range(100):
        grid.insert([0.5, 0.5])
    assert grid.arrays() is g  # reserved: no reallocation, arrays handed to jitted code stay valid
    check_grid_structure(grid)


# --------------------------------------------------------------------------------------------
# real data: spatstat's 'cells', a regular pattern with no pair closer than 0.0836
# --------------------------------------------------------------------------------------------


def read_xy(path):
    a = np.genfromtxt(path, delimiter=",", comments="#", skip_header=0, usecols=(0, 1))
    return a[~np.isnan(a).any(axis=1)]


def test_cells_pattern_has_no_pair_closer_than_its_hard_core(shared):
    P = read_xy(shared("points", "cells.csv"))
    assert P.shape == (42, 2)
    for idx in make_indices(P, 0.09, ((0, 0), (1, 1))).values():
        assert idx.pairs_within(0.0836).shape == (0, 2)
        closest = idx.pairs_within(0.0837)
        assert len(closest) >= 1
        i, j = closest[0]
        assert 0.0836 < np.linalg.norm(P[i] - P[j]) <= 0.0837
        d, nn = idx.query_knn(P, 2)
        assert (nn[:, 0] == np.arange(42)).all() and d[:, 1].min() > 0.0836


def test_longleaf_pines_all_indices_agree_with_brute_force(shared):
    P = read_xy(shared("points", "longleaf.csv"))
    assert P.shape == (584, 2)
    Q = P[::7] + 0.5
    for idx in make_indices(P, 10.0, ((0, 0), (200, 200))).values():
        assert_same_answers(idx, P, np.arange(len(P)), Q, 12.0, 6, 5.0)


# --------------------------------------------------------------------------------------------
# properties (hypothesis)
# --------------------------------------------------------------------------------------------

HYP = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def point_sets(draw, dim):
    n = draw(st.integers(0, 40))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    P = rng.uniform(-1, 1, (n, dim))
    if draw(st.booleans()):
        P = np.round(P * 4) / 4  # lattice coordinates: exact ties and duplicates
    Q = rng.uniform(-1.3, 1.3, (draw(st.integers(1, 8)), dim))
    if n and draw(st.booleans()):
        Q[0] = P[0]
    if draw(st.booleans()):
        Q = np.round(Q * 4) / 4
    r = draw(st.sampled_from([0.0, 0.25, 0.5]) | st.floats(0.0, 1.5))
    cell = draw(st.floats(0.05, 1.0))
    k = draw(st.integers(1, 6))
    lo = rng.uniform(-1, 0.5, dim)
    bounds = (lo, lo + rng.uniform(0, 1, dim))  # often smaller than the data: clamping exercised
    return P, Q, r, cell, k, bounds


@pytest.mark.parametrize("dim", [2, 3])
@HYP
@given(data=st.data())
def test_all_indices_agree_with_brute_force(dim, data):
    P, Q, r, cell, k, bounds = data.draw(point_sets(dim))
    ids = np.arange(len(P))
    for idx in make_indices(P, cell, bounds).values():
        assert_same_answers(idx, P, ids, Q, r, k, r / 2)


@pytest.mark.parametrize("dim", [2, 3])
@HYP
@given(data=st.data())
def test_grid_after_random_inserts_and_removes_matches_brute_force_and_kdtree(dim, data):
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    cell = data.draw(st.floats(0.1, 1.0))
    bounds = None if data.draw(st.booleans()) else (-np.ones(dim), np.ones(dim) * 0.5)
    grid = UniformGrid(cell, dim, bounds=bounds, capacity=data.draw(st.integers(1, 8)))
    live: dict[int, np.ndarray] = {}
    ops = data.draw(st.lists(st.sampled_from(["insert", "remove", "move"]), max_size=80))
    for op in ops:
        if op == "insert" or not live:
            p = np.round(rng.uniform(-1, 1, dim) * 4) / 4 if rng.random() < 0.3 else rng.uniform(-1, 1, dim)
            i = grid.insert(p)
            assert i not in live
            live[i] = p
        elif op == "remove":
            i = int(rng.choice(list(live)))
            grid.remove(i)
            del live[i]
        else:
            i = int(rng.choice(list(live)))
            live[i] = rng.uniform(-1.2, 1.2, dim)
            grid.move(i, live[i])
    check_grid_structure(grid)
    ids = np.array(sorted(live), dtype=np.int64)
    P = np.array([live[i] for i in ids]).reshape(-1, dim)
    np.testing.assert_array_equal(grid.ids(), ids)
    Q = rng.uniform(-1.2, 1.2, (5, dim))
    r = data.draw(st.floats(0.0, 1.0))
    k = data.draw(st.integers(1, 5))
    assert_same_answers(grid, P, ids, Q, r, k, r / 2)
    # the static index on the same live points gives the same answers, through the id map
    kd = KDTreeIndex(P)
    for g, w in zip(grid.query_radius(Q, r), kd.query_radius(Q, r)):
        np.testing.assert_array_equal(g, ids[w])
    gd, gi = grid.query_knn(Q, k)
    kdd, kdi = kd.query_knn(Q, k)
    np.testing.assert_array_equal(gd, kdd)
    np.testing.assert_array_equal(gi, np.where(kdi >= 0, ids[np.maximum(kdi, 0)] if len(ids) else -1, -1))
    np.testing.assert_array_equal(grid.pairs_within(r / 2), ids[kd.pairs_within(r / 2)])


# --------------------------------------------------------------------------------------------
# O(1) updates and O(neighbours) queries, checked structurally (timings live in bench/)
# --------------------------------------------------------------------------------------------


def _changed_entries(before, after):
    n = 0
    for a, b in zip(before, after):
        if a.dtype.kind == "f":
            n += int(np.count_nonzero(~((a == b) | (np.isnan(a) & np.isnan(b)))))
        else:
            n += int(np.count_nonzero(a != b))
    return n


@pytest.mark.parametrize("bounds", [None, ((0, 0), (1, 1))])
def test_insert_remove_move_touch_a_bounded_number_of_entries_whatever_the_size(bounds):
    """Each update writes O(1) array entries, the same bound for 1e3 and 1e5 points."""
    worst = {}
    for n in (1_000, 100_000):
        rng = np.random.default_rng(n)
        grid = UniformGrid.from_points(rng.random((n, 2)), 0.01, bounds=bounds)
        grid.reserve(64)
        g = grid.arrays()
        most = 0
        for _ in range(20):
            snap = [a.copy() for a in g]
            grid_remove(g, rng.integers(len(grid)))
            most = max(most, _changed_entries(snap, g))
            snap = [a.copy() for a in g]
            grid_insert(g, rng.random(2))
            most = max(most, _changed_entries(snap, g))
            snap = [a.copy() for a in g]
            spatial.grid_move(g, g.perm[rng.integers(len(grid))], rng.random(2))
            most = max(most, _changed_entries(snap, g))
        worst[n] = most
        check_grid_structure(grid) if n == 1_000 else None
    # remove: 2 coordinates + links of 2 neighbours + head + bkt + perm/slot swaps + counters
    assert worst[1_000] <= 16 and worst[100_000] <= 16, worst


@pytest.mark.parametrize("dim", [2, 3])
def test_queries_examine_a_number_of_candidates_independent_of_the_size(dim):
    """At fixed density, a radius or knn query examines O(neighbours) points, not O(n)."""
    per_query = {}
    for n in (2_000, 100_000):
        rng = np.random.default_rng(7)
        side = n ** (1 / dim)  # unit density
        P = rng.uniform(0, side, (n, dim))
        grid = UniformGrid.from_points(P, 2.0)
        g = grid.arrays()
        Q = rng.uniform(0.2 * side, 0.8 * side, (200, dim))
        s0 = int(g.state[2])
        grid.count_radius(Q, 2.0)
        s1 = int(g.state[2])
        grid.query_knn(Q, 8)
        s2 = int(g.state[2])
        per_query[n] = ((s1 - s0) / 200, (s2 - s1) / 200)
    small, big = per_query[2_000], per_query[100_000]
    cells = 3**dim * 2.0**dim  # 3^d cells of volume 2^d at density 1
    assert big[0] < 2.5 * cells and big[1] < 2.5 * cells, per_query
    assert abs(big[0] - small[0]) < 0.3 * small[0] and abs(big[1] - small[1]) < 0.3 * small[1], per_query


# --------------------------------------------------------------------------------------------
# numba kernels from user code
# --------------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _mh_like_steps(g, steps, r, seed):
    """A birth/death loop as Worldbrush's synthesis runs it (Algorithm 2), minus the acceptance."""
    np.random.seed(seed)
    out = np.empty(512, dtype=np.int64)
    q = np.empty(2)
    total = 0
    mismatches = 0
    for _ in range(steps):
        if np.random.random() < 0.5 or g.state[0] == 0:
            q[0] = np.random.random()
            q[1] = np.random.random()
            m = grid_query_radius(g, q, r, out)
            mismatches += m != grid_count_radius(g, q, r)
            total += m
            grid_insert(g, q)
        else:
            i = g.perm[np.random.randint(g.state[0])]  # a uniformly random live point
            total += grid_query_radius(g, g.pos[i], r, out)
            grid_remove(g, i)
    return total, mismatches


def test_kernels_are_callable_from_user_jitted_code_and_the_object_sees_the_changes():
    rng = np.random.default_rng(11)
    grid = UniformGrid(0.05, 2, bounds=((0, 0), (1, 1)))
    grid.insert_many(rng.random((300, 2)))
    grid.reserve(2_000)  # jitted code cannot grow the arrays
    g = grid.arrays()
    total, mismatches = _mh_like_steps(g, 2_000, 0.05, 3)
    assert total > 0 and mismatches == 0
    check_grid_structure(grid)
    ids = grid.ids()
    assert len(ids) == len(grid) == g.state[0]
    P = grid.points[ids]
    Q = rng.random((20, 2))
    assert_same_answers(grid, P, ids, Q, 0.07, 4, 0.03)
    d2 = np.empty(3)
    nn = np.empty(3, dtype=np.int64)
    assert grid_query_knn(g, Q[0], d2, nn) == 3
    np.testing.assert_array_equal(nn, brute_knn(P, ids, Q[:1], 3)[1][0])


def test_grid_insert_kernel_returns_minus_one_when_full_and_remove_rejects_dead_ids():
    grid = UniformGrid(1.0, 2, capacity=2)
    g = grid.arrays()
    assert grid_insert(g, np.zeros(2)) == 0 and grid_insert(g, np.ones(2)) == 1
    assert grid_insert(g, np.ones(2)) == -1 and len(grid) == 2
    assert grid_remove(g, 1) and not grid_remove(g, 1) and not grid_remove(g, 99) and not grid_remove(g, -1)
    check_grid_structure(grid)


def test_importing_the_module_compiles_nothing():
    code = "import smartshapes.core.spatial as s\nprint(sum(len(f.signatures) for f in vars(s).values() if hasattr(f, 'signatures')))"
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "0"


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["kdtree", "hashed", "dense"])
def test_bad_queries_raise_bad_input_with_a_clear_message(kind):
    idx = make_indices(LATTICE, 1.0, LATTICE_BOUNDS)[kind]
    with pytest.raises(BadInput, match=r"expected an \(n, 2\) array of 2D points, got an array of shape \(4, 3\)"):
        idx.query_radius(np.zeros((4, 3)), 1.0)
    with pytest.raises(BadInput, match=r"1 point\(s\) have NaN or infinite coordinates \(first at row 1"):
        idx.query_knn([[0.0, 0.0], [np.nan, 1.0]], 2)
    with pytest.raises(BadInput, match="radius r must be finite and >= 0, got -0.5"):
        idx.query_radius([[0.0, 0.0]], -0.5)
    with pytest.raises(BadInput, match=r"radius r must be finite and >= 0, got nan \(query 1\)"):
        idx.count_radius([[0.0, 0.0], [1.0, 1.0]], [1.0, np.nan])
    with pytest.raises(BadInput, match="one value per query point"):
        idx.count_radius([[0.0, 0.0]], [1.0, 2.0])
    with pytest.raises(BadInput, match="radius r must be finite"):
        idx.pairs_within(np.inf)
    with pytest.raises(BadInput, match="k .* must be an integer >= 1, got 0"):
        idx.query_knn([[0.0, 0.0]], 0)
    with pytest.raises(BadInput, match="k .* must be an integer >= 1, got 2.0"):
        idx.query_knn([[0.0, 0.0]], 2.0)
    with pytest.raises(BadInput, match="cannot be read as an array of point coordinates"):
        idx.query_radius([["a", "b"]], 1.0)


def test_bad_points_and_grid_parameters_raise_bad_input():
    with pytest.raises(BadInput, match=r"KDTreeIndex points: .*NaN"):
        KDTreeIndex([[0.0, 0.0], [np.nan, 0.0]])
    with pytest.raises(BadInput, match=r"expected an \(n, d\) array"):
        KDTreeIndex([1.0, 2.0, 3.0])
    with pytest.raises(BadInput, match="cell_size must be finite and > 0, got 0"):
        UniformGrid(0)
    with pytest.raises(BadInput, match="cell_size must be a positive number"):
        UniformGrid("big")
    with pytest.raises(BadInput, match="dim must be 1, 2 or 3, got 4"):
        UniformGrid(1.0, 4)
    with pytest.raises(BadInput, match="capacity must be an integer >= 1"):
        UniformGrid(1.0, 2, capacity=0)
    with pytest.raises(BadInput, match=r"bounds: expected \(lo, hi\) of shape \(2, 3\)"):
        UniformGrid(1.0, 3, bounds=(0, 1, 0, 1))
    with pytest.raises(BadInput, match="need finite lo <= hi"):
        UniformGrid(1.0, 2, bounds=((0, 0), (-1, 1)))
    with pytest.raises(BadInput, match="use a larger cell_size or bounds=None"):
        UniformGrid(1e-4, 2, bounds=((0, 0), (10, 10)))
    with pytest.raises(BadInput, match="dimension must be 1, 2 or 3"):
        UniformGrid.from_points(np.zeros((3, 4)), 1.0)
    grid = UniformGrid(1.0, 2)
    with pytest.raises(BadInput, match=r"insert point: expected an \(n, 2\) array of 2D points"):
        grid.insert([1.0, 2.0, 3.0])
    with pytest.raises(BadInput, match="insert point: .*NaN or infinite"):
        grid.insert([np.inf, 0.0])
    with pytest.raises(BadInput, match="insert_many points: .*NaN"):
        grid.insert_many([[0.0, 0.0], [0.0, np.nan]])
    assert len(grid) == 0  # nothing half-inserted
    grid.insert_many([[0.0, 0.0], [1.0, 1.0]])
    grid.remove(0)
    with pytest.raises(BadInput, match="remove: id 0 is not a live point of this grid"):
        grid.remove(0)
    with pytest.raises(BadInput, match="id 7 is not a live point"):
        grid.move(7, [0.0, 0.0])
    with pytest.raises(BadInput, match="ids must be an integer"):
        grid.remove(1.5)
    with pytest.raises(BadInput, match="move point: .*NaN"):
        grid.move(1, [np.nan, 0.0])
    grid.insert_many([[0.0, 0.0]])
    with pytest.raises(BadInput, match="duplicates"):
        grid.remove_many([1, 1])
    with pytest.raises(BadInput, match="2 ids but 1 points"):
        grid.move_many([0, 1], [[0.0, 0.0]])
    with pytest.raises(BadInput, match="reserve"):
        grid.reserve(-1)
    check_grid_structure(grid)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 60), st.floats(0.01, 2.0), st.integers(0, 2**31 - 1))
def test_box_pairs_are_exactly_the_overlapping_pairs_once(m, size, seed):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-3, 3, (m, 3))
    hi = lo + rng.uniform(0, size, (m, 3)) * rng.choice([0.0, 1.0, 5.0], (m, 1))  # flat, normal and large boxes
    a, b = spatial.box_pairs(lo, hi)
    got = sorted(zip(a.tolist(), b.tolist()))
    assert len(got) == len(set(got)) and all(i < j for i, j in got)  # each pair once, a < b
    ov = np.all((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :]), axis=2)
    want = [(i, j) for i, j in zip(*np.nonzero(np.triu(ov, 1)))]
    assert got == sorted((int(i), int(j)) for i, j in want)
