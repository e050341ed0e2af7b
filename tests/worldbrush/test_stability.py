"""Issue 14: no seed collapses a clustered or multitype color (Geyer saturation, converged-descriptor stopping).

Done-when: over 20 seeds each (redwood, amacrine, longleaf, copper, japanesepines, bramblecanes,
paracou, each pasted over 4x its area) the worst seed's PCF mean error is at most 1.5x the median
seed's, and no within- or cross-type PCF exceeds 2x the exemplar's maximum. The 20-seed sweep
takes several minutes on the shared machine (seven calibrations, 140 pastes), so the default
run uses ``SMARTSHAPES_STABILITY_SEEDS`` seeds (8 by default); the full 20 are
``bench/worldbrush_stability.py`` (figures in BENCHMARKS.md) or ``SMARTSHAPES_STABILITY_SEEDS=20``.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from smartshapes.worldbrush import World, mh, rect_zone, synthesize
from smartshapes.worldbrush.analysis import paste_sweep
from smartshapes.worldbrush.synthesis import SynthesisModel, TypeModel, _run_type, model_tables
from smartshapes.worldbrush.descriptors import pcf_kernel

SEEDS = int(os.environ.get("SMARTSHAPES_STABILITY_SEEDS", "8"))
SETS = ["redwood", "amacrine", "longleaf", "copper", "japanesepines", "bramblecanes", "paracou"]


@pytest.mark.slow
@pytest.mark.parametrize("name", SETS)
def test_the_worst_seed_stays_within_1_5x_the_median_and_no_pcf_doubles_the_exemplars_peak(name, points_world, exemplar_color):
    res = paste_sweep(points_world(name), exemplar_color(name), range(SEEDS))
    assert res["worst_over_median"] <= 1.5, res["per_seed"][[r["seed"] for r in res["per_seed"]].index(res["worst_seed"])]
    assert res["max_ratio"] <= 2.0


def _attractive_model(lam=400.0, gain=4.0, saturation=None):
    """h = gain below half the mean spacing: a pairwise Gibbs model that collapses (Ruelle-unstable)."""
    w = 0.05 / math.sqrt(lam)
    h = np.ones(20)
    h[:10] = gain
    tm = TypeModel("point", lam, {"point": (w, h)}, saturation=saturation)
    return SynthesisModel(["point"], {"point": tm})


def _short_range_pcf(out):
    P = out.points("point")
    r = np.array([0.25, 0.35]) / math.sqrt(len(P))
    return float(pcf_kernel(P, out.extent, r).max())


def test_an_attractive_pairwise_model_collapses_and_its_geyer_saturation_does_not():
    lam, gain = 400.0, 4.0
    w = 0.05 / math.sqrt(lam)
    # mean attraction of an element with Poisson neighbours: 1/2 lambda pi (10 w)^2 log(gain)
    mean_a = 0.5 * lam * math.pi * (10 * w) ** 2 * math.log(gain)
    runs = {}
    for sat in (None, 2.0 * mean_a):
        out, _ = synthesize(
            World((0, 1, 0, 1), ["point"]),
            _attractive_model(lam, gain, sat),
            rect_zone(0, 0, 1, 1),
            rng=np.random.default_rng(3),
            sweeps=150,
            convergence=None,
        )
        runs[sat is None] = _short_range_pcf(out)
    assert runs[True] > 8.0  # clumps: the pairwise model pulls everyone together
    assert runs[False] < 0.5 * runs[True] and runs[False] < 5.0


def test_the_kernel_keeps_each_elements_attraction_up_to_date():
    """After many accepted moves the incremental A equals a fresh recomputation (mh.attraction_init)."""
    model = _attractive_model(300.0, 3.0, saturation=1.5)
    tm = model.per_type["point"]
    tables = model_tables(tm, ["point"])
    logH, invw, nb, _ = tables
    rng = np.random.default_rng(0)
    fixed = rng.random((40, 2))
    pos, ids, st = _run_type(fixed, np.zeros(40, dtype=np.int32), rect_zone(0, 0, 1, 1), (0, 1, 0, 1), 0, tables, 300, 0, mh.MODE_PAIR_GM, rng)
    # a direct run, to read its arrays
    cell = mh.grid_cell_size([nb[0] / invw[0]], (0, 1, 0, 1))
    grid = mh.layered_grid((0, 1, 0, 1), 1, cell, 400)
    fid = grid.insert_many(mh.layered_points(fixed, 0, cell))
    mid = grid.insert_many(mh.layered_points(pos, 0, cell))
    g = grid.arrays()
    A, dA, mark, touched, ctr = mh.saturation_work(g.pos.shape[0])
    everyone = np.concatenate([fid, mid])
    mh.attraction_init(g, 0, logH, invw, nb, everyone, A)
    mut = mid.copy()
    state = np.array([len(mid), 0, 0, 0], dtype=np.int64)
    T = 20 * len(mid)
    mh.mh_run(
        g,
        0,
        logH,
        invw,
        nb,
        np.zeros((1, 1)),
        np.array([0.0, 0, 1, 1]),
        mut,
        state,
        mh.MODE_PAIR_GM,
        0.0,
        rng.random(T),
        rng.random(T),
        rng.random((T, 2)),
        np.zeros(4),
        tm.saturation,
        A,
        dA,
        mark,
        touched,
        ctr,
    )
    assert state[3] > 100  # moves were accepted
    fresh = np.zeros_like(A)
    mh.attraction_init(g, 0, logH, invw, nb, everyone, fresh)
    assert np.allclose(A[everyone], fresh[everyone], atol=1e-9) and not dA.any()


def test_the_descriptor_descent_brings_a_small_paste_closer_to_its_exemplar_and_keeps_its_books(points_world, exemplar_color, monkeypatch):
    """Copper (67 elements, pasted over 4x its area): the descent of a small synthesis (synthesis.POLISH_SWEEPS).

    Its incremental distance (updated per move from the moved element's pair counts) is the one a
    full recount gives; it never moves away from the targets; and against the exemplar's kernel
    PCF (the measure of the issue) the polished pastes are closer (median over 6 seeds at most 0.8x).
    """
    from smartshapes.worldbrush import synthesis
    from smartshapes.worldbrush.analysis import fidelity_radii, pcf_errors, pcf_set, type_pairs

    ex, color = points_world("copper"), exemplar_color("copper")
    x0, x1, y0, y1 = ex.extent
    W = (0.0, 2 * (x1 - x0), 0.0, 2 * (y1 - y0))
    r = fidelity_radii(ex.extent)
    pairs = type_pairs(list(ex.types))
    g_ref = pcf_set({"point": ex.points("point")}, ex.extent, r, pairs)
    kernel_e = []
    real = mh.descriptor_polish

    def spy(*a):
        out = real(*a)
        g, _, logH, invw, nb, _, _, ids, inside, rows, Mu, _, nuse, cur, _ = a[:15]
        counts = mh.neighbour_hist(g, np.ascontiguousarray(g.pos[ids, :2]), ids, invw, nb, inside, np.zeros(logH.shape))
        for r in range(len(rows)):  # the estimate kept up to date move by move is the one a recount gives
            recount = Mu[r] @ counts[rows[r], : Mu.shape[2]]
            np.testing.assert_allclose(cur[r, : nuse[r]], recount[: nuse[r]], rtol=1e-9, atol=1e-12)
        kernel_e.append(out[1])
        return out

    monkeypatch.setattr(mh, "descriptor_polish", spy)

    def paste_errors(sweeps):
        monkeypatch.setattr(synthesis, "POLISH_SWEEPS", sweeps)
        errs, reports = [], []
        for seed in range(6):
            out, rep = synthesize(World(W, list(ex.types)), color.model, rect_zone(0, 0, W[1], W[3]), rng=np.random.default_rng(seed))
            errs.append(pcf_errors(g_ref, pcf_set({"point": out.points("point")}, W, r, pairs))["mae"])
            reports.append(rep["types"]["point"])
        return np.array(errs), reports

    plain, _ = paste_errors(0)
    assert not kernel_e  # no descent when it is switched off
    polished, reps = paste_errors(10)
    assert len(kernel_e) == sum(st["chains"] for st in reps)  # every chain is polished
    for st in reps:
        assert any(st["error"] == pytest.approx(e, rel=1e-9, abs=1e-12) for e in kernel_e)  # the kernel's distance is the recounted one
        assert st["error"] <= st["chain_error"] + 1e-12  # greedy: never further from the targets
    assert np.median(polished) <= 0.8 * np.median(plain), (plain, polished)
    assert polished.max() <= plain.max()
    for st in reps:  # it stops at the estimator's noise level (or when no move helps), never fits below it
        assert st["polish_moves"] == 0 or st["error"] >= 0.8 * st["polish_floor"], st
