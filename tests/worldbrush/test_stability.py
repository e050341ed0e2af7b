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
