"""Benchmark of smartshapes.core.spatial: the MH birth/death workload and batch queries.

Run: ``PYTHONPATH=src python bench/core_spatial.py [--quick]``

Prints one line per figure, ours beside a baseline measured in the same process on the same data:

* ``grid_mh_step_us``: a Metropolis-Hastings-like step of Worldbrush synthesis (thesis 3.3.2.1,
  Algorithm 2) on 1e5 points in the unit square: a radius query with ~10 neighbours, then one
  birth (insert) or death (remove), half each. Ours: the grid's numba kernels called from a jitted
  loop (dense and hashed grids). Baselines: rebuilding a cKDTree per step (a static index cannot
  insert or remove), and brute-force numpy distances to every point.
* ``grid_mh_step_us_python``: the same step through the Python methods (dispatch overhead).
* ``grid_remove_us`` / ``grid_insert_us``: time per O(1) update for growing sizes (should be flat).
* ``radius_csr_ms`` / ``knn_ms``: one batch of queries, grid vs KDTreeIndex.
* ``flock_frame_ms``: 3D flock frame, move every boid then 7-nearest of each, grid vs cKDTree rebuild.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np
from scipy.spatial import cKDTree

from smartshapes.core.spatial import (
    KDTreeIndex,
    UniformGrid,
    grid_insert,
    grid_query_radius,
    grid_remove,
)


@numba.njit(cache=True)
def mh_steps(g, steps, r, seed):
    """Birth at a uniform random position or death of a uniform random live point, per step."""
    np.random.seed(seed)
    out = np.empty(1024, dtype=np.int64)
    q = np.empty(2)
    total = 0
    for _ in range(steps):
        if np.random.random() < 0.5:
            q[0] = np.random.random()
            q[1] = np.random.random()
            total += grid_query_radius(g, q, r, out)  # O(neighbours) acceptance ratio, Eq. 3.4
            grid_insert(g, q)
        else:
            i = g.perm[np.random.randint(g.state[0])]
            total += grid_query_radius(g, g.pos[i], r, out)
            grid_remove(g, i)
    return total


@numba.njit(cache=True)
def remove_then_insert(g, ids, P):
    for t in range(ids.shape[0]):
        grid_remove(g, ids[t])
    for t in range(ids.shape[0]):
        grid_insert(g, P[t])


def per_step_us(fn, steps):
    t0 = time.perf_counter()
    fn(steps)
    return (time.perf_counter() - t0) / steps * 1e6


def line(name, **kv):
    parts = []
    for k, v in kv.items():
        if isinstance(v, float):
            v = f"{v:.3g}" if v < 100 else f"{v:.0f}"
        parts.append(f"{k}={v}")
    print(name, " ".join(parts), flush=True)


def bench_mh(n, steps, base_steps, rng):
    r = math.sqrt(10.0 / (math.pi * n))  # ~10 neighbours at density n
    P0 = rng.random((n, 2))
    results = {}
    for kind, bounds in (("dense", ((0, 0), (1, 1))), ("hashed", None)):
        grid = UniformGrid.from_points(P0, r, bounds=bounds)
        grid.reserve(steps + 1000)
        g = grid.arrays()
        mh_steps(g, 100, r, 0)  # compile / load from cache
        results[kind] = per_step_us(lambda s: mh_steps(g, s, r, 1), steps)

    # the same steps through the Python front end
    grid = UniformGrid.from_points(P0, r, bounds=((0, 0), (1, 1)))
    prng = np.random.default_rng(2)

    def py_steps(s):
        for _ in range(s):
            if prng.random() < 0.5:
                q = prng.random(2)
                grid.query_radius(q, r)
                grid.insert(q)
            else:
                i = int(grid.arrays().perm[prng.integers(len(grid))])  # a random live id
                grid.query_radius(grid.points[i], r)
                grid.remove(i)

    py_steps(10)
    py_us = per_step_us(py_steps, max(200, base_steps * 10))

    # baselines on a plain array with swap-remove
    pts = P0.copy()
    live = [n]
    buf = np.empty((n + 10 * base_steps + 10, 2))
    buf[:n] = pts
    brng = np.random.default_rng(3)

    def kd_steps(s):
        for _ in range(s):
            m = live[0]
            if brng.random() < 0.5:
                q = brng.random(2)
                cKDTree(buf[:m]).query_ball_point(q, r)
                buf[m] = q
                live[0] = m + 1
            else:
                i = brng.integers(m)
                cKDTree(buf[:m]).query_ball_point(buf[i], r)
                buf[i] = buf[m - 1]
                live[0] = m - 1

    def brute_steps(s):
        r2 = r * r
        for _ in range(s):
            m = live[0]
            if brng.random() < 0.5:
                q = brng.random(2)
                d = buf[:m] - q
                np.flatnonzero(np.einsum("ij,ij->i", d, d) <= r2)
                buf[m] = q
                live[0] = m + 1
            else:
                i = brng.integers(m)
                d = buf[:m] - buf[i]
                np.flatnonzero(np.einsum("ij,ij->i", d, d) <= r2)
                buf[i] = buf[m - 1]
                live[0] = m - 1

    kd_us = per_step_us(kd_steps, base_steps)
    brute_us = per_step_us(brute_steps, base_steps * 10)
    ours = results["dense"]
    line("grid_mh_step_us", n=n, ours=ours, kdtree_rebuild=kd_us, ratio=kd_us / ours)
    line("grid_mh_step_us", n=n, ours=ours, brute=brute_us, ratio=brute_us / ours)
    line("grid_mh_step_us", n=n, ours_dense=ours, ours_hashed=results["hashed"], ratio=results["hashed"] / ours)
    line("grid_mh_step_us_python", n=n, ours_python=py_us, brute=brute_us, ratio=brute_us / py_us)


def bench_updates(sizes, m, rng):
    for n in sizes:
        mm = min(m, n // 2)
        P = rng.random((n, 2))
        grid = UniformGrid.from_points(P, math.sqrt(10.0 / (math.pi * n)), bounds=((0, 0), (1, 1)))
        g = grid.arrays()
        newP = rng.random((mm, 2))
        remove_then_insert(g, grid.ids()[:10], newP[:10])  # compile / load
        ids = rng.choice(grid.ids(), mm, replace=False)
        t0 = time.perf_counter()
        remove_then_insert(g, ids, newP)
        t1 = time.perf_counter()
        ids = rng.choice(grid.ids(), mm, replace=False)
        t2 = time.perf_counter()
        for i in ids:
            grid.remove(i)  # through the Python method: validation + dispatch
        t3 = time.perf_counter()
        line("grid_remove_insert_jit_us", n=n, m=mm, ours=(t1 - t0) / (2 * mm) * 1e6)
        line("grid_remove_python_us", n=n, m=mm, ours=(t3 - t2) / mm * 1e6)


def bench_batch(n, rng):
    P = rng.random((n, 2))
    Q = rng.random((n, 2))
    r = math.sqrt(10.0 / (math.pi * n))
    grid = UniformGrid.from_points(P, r, bounds=((0, 0), (1, 1)))
    kd = KDTreeIndex(P)
    for idx in (grid, kd):  # compile / load from cache
        idx.query_radius_csr(Q[:10], r), idx.query_knn(Q[:10], 8), idx.count_radius(Q[:10], r)
    for name, f_ours, f_kd in (
        ("radius_csr_ms", lambda: grid.query_radius_csr(Q, r), lambda: kd.query_radius_csr(Q, r)),
        ("knn_ms", lambda: grid.query_knn(Q, 8), lambda: kd.query_knn(Q, 8)),
        ("count_radius_ms", lambda: grid.count_radius(Q, r), lambda: kd.count_radius(Q, r)),
    ):
        t0 = time.perf_counter()
        a = f_ours()
        t1 = time.perf_counter()
        b = f_kd()
        t2 = time.perf_counter()
        same = all(np.array_equal(x, y) for x, y in zip(a, b)) if isinstance(a, tuple) else np.array_equal(a, b)
        line(name, n=n, q=n, ours=(t1 - t0) * 1e3, kdtree=(t2 - t1) * 1e3, ratio=(t2 - t1) / (t1 - t0), same=same)


def bench_flock(n, frames, rng):
    P = rng.random((n, 3)) * 10.0
    V = rng.normal(size=(n, 3)) * 0.05
    grid = UniformGrid.from_points(P, 0.7)  # hashed: boids may leave any box
    ids = grid.ids()
    grid.move_many(ids, P), grid.query_knn(P[:10], 7)
    t0 = time.perf_counter()
    X = P.copy()
    for _ in range(frames):
        X += V
        grid.move_many(ids, X)
        grid.query_knn(X, 7)
    t1 = time.perf_counter()
    X = P.copy()
    for _ in range(frames):
        X += V
        cKDTree(X).query(X, 7)
    t2 = time.perf_counter()
    ours, kd = (t1 - t0) / frames * 1e3, (t2 - t1) / frames * 1e3
    line("flock_frame_ms", n=n, k=7, ours=ours, kdtree_rebuild=kd, ratio=kd / ours)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (a smoke run)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"# numba {numba.__version__}, numpy {np.__version__}; single-threaded kernels", flush=True)
    steps, base = (20_000, 5) if args.quick else (500_000, 20)
    bench_mh(100_000, steps, base, rng)
    bench_updates((10_000, 100_000, 1_000_000), 2_000 if args.quick else 10_000, rng)
    bench_batch(100_000, rng)
    bench_flock(10_000, 3 if args.quick else 20, rng)


if __name__ == "__main__":
    main()
