"""Tiled Worldbrush paste: checkerboard phases, seam-free borders on real patterns, identical on any executor.

The same paste on a Dask cluster, and with a worker killed mid-paste: tests/distributed/test_tiling.py.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import threading
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.worldbrush.tiling import TileGrid, band_pcf, seam_pcfs, tile_grid, tiled_paste
from smartshapes.errors import BadInput
from smartshapes.worldbrush import World, paste, pipette, rect_zone
from smartshapes.worldbrush.analysis import FIDELITY_R as R
from smartshapes.worldbrush.analysis import pcf_mae
from smartshapes.worldbrush.descriptors import pcf_kernel
from shared_data import require_shared

N = 20000  # elements painted per test world
TILE = 1000  # elements per tile: 5 x 5 tiles, so there are borders of every kind


@pytest.fixture(scope="module")
def exemplar():
    """``exemplar(name)`` -> (exemplar World, calibrated color, empty world of N elements' area, its zone)."""
    from smartshapes.worldbrush.io import load_world

    cache = {}

    def get(name):
        if name not in cache:
            w = load_world(require_shared("points", f"{name}.csv"))
            x0, x1, y0, y1 = w.extent
            color = pipette(w, rect_zone(x0, y0, x1, y1), name).calibrated(rng=np.random.default_rng(0))
            side = math.sqrt(N / (len(w) / w.area))
            cache[name] = (w, color, World((0, side, 0, side), w.types), rect_zone(0, 0, side, side))
        return cache[name]

    return get


@pytest.fixture(scope="module")
def cells_tiled(exemplar):
    w, color, empty, D = exemplar("cells")
    out, rep = tiled_paste(empty, color, D, rng=np.random.default_rng(7), tile_elements=TILE)
    return out, rep, tile_grid(D, color.model, tile_elements=TILE)


# --- the checkerboard ------------------------------------------------------------------------------
@settings(max_examples=60)
@given(st.integers(1, 9), st.integers(1, 9), st.floats(1.0, 10.0), st.floats(0.0, 0.25), st.floats(0.0, 0.25))
def test_tiles_of_one_phase_have_disjoint_influence_zones_and_neighbours_have_other_phases(nx, ny, side, h, m):
    g = TileGrid((0, nx * side - 0.3 * side, 0, ny * side), side, h * side, m * side)
    assert g.reach <= g.side / 2
    for p in range(4):
        zones = [g.rect(i, j) for i, j in g.tiles(p)]
        grown = [(x0 - g.reach, y0 - g.reach, x1 + g.reach, y1 + g.reach) for x0, y0, x1, y1 in zones]
        for a in range(len(grown)):
            for b in range(a + 1, len(grown)):
                A, B = grown[a], grown[b]
                assert A[2] <= B[0] or B[2] <= A[0] or A[3] <= B[1] or B[3] <= A[1]  # disjoint (touching at most)
    for j in range(g.ny):
        for i in range(g.nx):
            nb = [(i + di, j + dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di or dj) and 0 <= i + di < g.nx and 0 <= j + dj < g.ny]
            assert all(g.phase(*n) != g.phase(i, j) for n in nb)
            assert set(g.painted_neighbours(i, j)) == {n for n in nb if g.phase(*n) < g.phase(i, j)}
    assert sum(len(g.tiles(p)) for p in range(4)) == len(g)


def test_tile_grid_refuses_a_halo_below_the_interaction_range_and_tiles_below_twice_the_reach(exemplar):
    from smartshapes.worldbrush.tiling import interaction_range

    _, color, _, D = exemplar("cells")
    h = interaction_range(color.model)
    assert 0.3 < h < 0.5  # cells: about 2.5 mean spacings
    with pytest.raises(BadInput, match="interaction range"):
        tile_grid(D, color.model, halo=0.5 * h)
    with pytest.raises(BadInput, match="share influence zones"):
        tile_grid(D, color.model, tile=3.9 * h)
    g = tile_grid(D, color.model, tile=4 * h)
    assert g.halo == h and g.overlap == h and g.side == 4 * h


def test_band_pcf_is_one_on_random_points_and_the_kernel_pcf_on_a_whole_window():
    rng = np.random.default_rng(3)
    P = rng.random((30000, 2)) * 20
    r = np.array([0.05, 0.1, 0.2, 0.3])
    g, n = band_pcf(P, (8, 1, 12, 19), (7, 0, 13, 20), r)
    assert n > 10000 and np.all(np.abs(g - 1) < 0.08)
    whole, _ = band_pcf(P, (0, 0, 20, 20), (0, 0, 20, 20), r)
    assert np.allclose(whole, pcf_kernel(P, (0, 20, 0, 20), r), rtol=2e-3)


# --- fidelity: no seam -----------------------------------------------------------------------------
def test_cells_painted_in_tiles_has_no_seam_and_keeps_its_density(exemplar, cells_tiled):
    w, color, _, D = exemplar("cells")
    out, rep, grid = cells_tiled
    assert (rep["grid"]["nx"], rep["grid"]["ny"]) == (5, 5) and len(rep["tiles"]) == 25
    g_ex = pcf_kernel(w.xy, w.extent, R)
    s = seam_pcfs(out.xy, grid, R)
    mae_border = pcf_mae(g_ex, s["border"], R, lo=0.01, hi=0.25)
    mae_inside = pcf_mae(g_ex, s["inside"], R, lo=0.01, hi=0.25)
    assert s["pairs_border"] > 5000
    assert mae_border <= 0.25 and abs(mae_border - mae_inside) <= 0.05  # the cells fidelity target, at the borders too
    assert np.all(s["border"][R < 0.04] == 0)  # the hard core holds across borders
    assert rep["edge_excess"] > 1.03  # a free-standing cells tile packs ~5-8 % too many: compensated
    assert abs(len(out) / N - 1) <= 0.02  # uncompensated: +3.4 % with these 1000-element tiles


def test_independent_tiles_without_halos_show_the_seam_the_halos_remove(exemplar, cells_tiled):
    _, color, empty, D = exemplar("cells")
    _, _, grid = cells_tiled
    naive = empty
    for j in range(grid.ny):
        for i in range(grid.nx):  # each tile pasted alone: no influence zone
            naive, _ = paste(naive, color, rect_zone(*grid.rect(i, j)), rng=np.random.default_rng(i + 10 * j))
    s = seam_pcfs(naive.xy, grid, R)
    core = R < 0.04  # g there counts pairs closer than the color's hard core (0.077), kernel half-width included
    assert s["border"][core].max() > 0.02 and s["border"][core].max() > 10 * s["inside"][core].max()  # pairs across borders in the hard core


def test_redwood_painted_in_tiles_meets_its_fidelity_target_at_the_borders(exemplar):
    w, color, empty, D = exemplar("redwood")
    out, rep = tiled_paste(empty, color, D, rng=np.random.default_rng(5), tile_elements=TILE)
    assert 0.9 < rep["edge_excess"] < 1.02  # a lone clustered tile is not denser than its share (the compensation stays small)
    grid = tile_grid(D, color.model, tile_elements=TILE)
    g_ex = pcf_kernel(w.xy, w.extent, R)
    s = seam_pcfs(out.xy, grid, R)
    assert pcf_mae(g_ex, s["border"], R, lo=0.01, hi=0.25) <= 0.5  # the redwood target, at the borders
    assert pcf_mae(g_ex, pcf_kernel(out.xy, empty.extent, R), R, lo=0.01, hi=0.25) <= 0.5
    assert s["border"][(R > 0.01) & (R < 0.05)].mean() > 2  # still clustered across borders (CSR: 1)
    assert abs(len(out) / N - 1) <= 0.03


def test_tiles_keep_other_types_and_the_influence_margin_outside_the_zone(exemplar):
    _, color, _, _ = exemplar("cells")
    rng = np.random.default_rng(1)
    world = World(
        (0, 30, 0, 20),
        ["rock", "point"],
        np.column_stack([rng.random(3000) * 30, rng.random(3000) * 20]),
        np.r_[np.zeros(1500, int), np.ones(1500, int)],
    )
    D = rect_zone(2, 2, 20, 18)
    out, rep = tiled_paste(world, color, D, rng=np.random.default_rng(2), influence=1.0, tile_elements=TILE)
    old = world.ids[world.kind == 1][~D.contains(world.xy[world.kind == 1])]
    assert set(old) <= set(out.ids)  # painted type outside D untouched
    assert set(world.ids[world.kind == 0]) <= set(out.ids)  # rocks untouched
    inside = out.xy[(out.kind == 1) & D.contains(out.xy)]
    assert abs(len(inside) / (42 * D.area) - 1) < 0.05 and rep["types"]["point"]["count"] == len(inside)


# --- executors: the same world, whatever runs the tiles -------------------------------------------
def _pool(n: int) -> ProcessPoolExecutor:
    """A plain process pool (fork while this process runs one thread: the workers inherit numba's compiled kernels)."""
    fork = "fork" in mp.get_all_start_methods() and threading.active_count() == 1
    return ProcessPoolExecutor(n, mp_context=mp.get_context("fork" if fork else "spawn"))


def test_tiles_on_a_process_pool_or_threads_give_the_serial_world_bit_for_bit(exemplar):
    w, color, _, _ = exemplar("cells")
    side = math.sqrt(3000 / (len(w) / w.area))  # 3 x 3 tiles of 500 elements
    empty, D = World((0, side, 0, side), w.types), rect_zone(0, 0, side, side)
    here, rep = tiled_paste(empty, color, D, rng=np.random.default_rng(3), tile_elements=500)
    assert (rep["grid"]["nx"], rep["grid"]["ny"]) == (3, 3) and rep["edge_excess"] != 1.0  # pilots and edge compensation ran
    with _pool(2) as pool:
        pooled, rep_pool = tiled_paste(empty, color, D, rng=np.random.default_rng(3), tile_elements=500, executor=pool)
    assert pooled.same_as(here) and np.array_equal(pooled.ids, here.ids) and rep_pool["tiles"] == rep["tiles"]
    with ThreadPoolExecutor(3) as threads:
        threaded, _ = tiled_paste(empty, color, D, rng=np.random.default_rng(3), tile_elements=500, executor=threads)
    assert threaded.same_as(here) and np.array_equal(threaded.ids, here.ids)
