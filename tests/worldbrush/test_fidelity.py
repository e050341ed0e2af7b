"""The issue's fidelity targets on the real point patterns (5 seeds each).

Protocol: learn a color from the whole exemplar window, paste it into an empty zone 4x its area
(twice the window's sides), compare the kernel PCF (translation correction, spatstat conventions)
of the result with the exemplar's over r in (0.01, 0.25] as a mean absolute error.
"""

from __future__ import annotations

import numpy as np

from smartshapes.worldbrush import World, paste, pipette, rect_zone
from smartshapes.worldbrush.analysis import FIDELITY_R, pcf_mae
from smartshapes.worldbrush.descriptors import pcf_kernel
from smartshapes.worldbrush.io import load_segments_csv
from shared_data import require_shared

SEEDS = range(5)
R = FIDELITY_R


def _paste_4x(exemplar, color, seed, graphs=()):
    x0, x1, y0, y1 = exemplar.extent
    sx, sy = 2 * (x1 - x0), 2 * (y1 - y0)
    empty = World((0, sx, 0, sy), exemplar.types, graphs=list(graphs))
    out, _ = paste(empty, color, rect_zone(0, 0, sx, sy), rng=np.random.default_rng(100 + seed))
    return out, (0, sx, 0, sy)


def _mae(points_world, exemplar_color, name):
    ex = points_world(name)
    color = exemplar_color(name)
    t = ex.types[0]
    g_ex = pcf_kernel(ex.points(t), ex.extent, R)
    maes, csr, dens = [], [], []
    for s in SEEDS:
        out, W = _paste_4x(ex, color, s)
        P = out.points(t)
        maes.append(pcf_mae(g_ex, pcf_kernel(P, W, R), R, lo=0.01, hi=0.25))
        dens.append(len(P) / (4 * ex.count(t)))
        C = np.random.default_rng(200 + s).random((4 * ex.count(t), 2)) * [W[1], W[3]]
        csr.append(pcf_mae(g_ex, pcf_kernel(C, W, R), R, lo=0.01, hi=0.25))
    return np.mean(maes), np.mean(csr), np.array(dens)


def test_cells_paste_has_a_pcf_mae_of_at_most_0_25_and_the_exemplar_density(points_world, exemplar_color):
    mae, csr, dens = _mae(points_world, exemplar_color, "cells")
    assert mae <= 0.25 and csr > 0.5
    assert np.all(np.abs(dens - 1) <= 0.10)


def test_redwood_paste_has_a_pcf_mae_of_at_most_0_5_without_collapsing(points_world, exemplar_color):
    mae, csr, dens = _mae(points_world, exemplar_color, "redwood")
    assert mae <= 0.5 and csr > 0.6
    assert np.all(np.abs(dens - 1) <= 0.10)


def test_japanesepines_paste_is_no_worse_than_random_points_of_the_same_count(points_world, exemplar_color):
    mae, csr, dens = _mae(points_world, exemplar_color, "japanesepines")
    assert mae <= csr
    assert np.all(np.abs(dens - 1) <= 0.10)


def test_raw_histogram_interaction_collapses_redwood_and_calibration_prevents_it(points_world, exemplar_color):
    ex = points_world("redwood")
    raw = pipette(ex, rect_zone(0, -1, 1, 0), "raw").calibrated(rng=np.random.default_rng(0), raw=True)
    g_ex = pcf_kernel(ex.points("point"), ex.extent, R)
    out, W = _paste_4x(ex, raw, 0)
    mae_raw = pcf_mae(g_ex, pcf_kernel(out.points("point"), W, R), R, lo=0.01, hi=0.25)
    out, W = _paste_4x(ex, exemplar_color("redwood"), 0)
    mae_cal = pcf_mae(g_ex, pcf_kernel(out.points("point"), W, R), R, lo=0.01, hi=0.25)
    assert mae_raw > 0.75 > 0.5 > mae_cal  # raw h = g clumps (worse than random points)


def test_amacrine_keeps_both_counts_and_the_on_off_cross_pcf_better_than_random(points_world, exemplar_color):
    ex = points_world("amacrine")
    color = exemplar_color("amacrine")
    assert ex.types == ["on", "off"] and color.active == ["pcf:on:on", "pcf:off:on", "pcf:off:off"]
    g_ex = pcf_kernel(ex.points("on"), ex.extent, R, points_b=ex.points("off"))
    ours, csr = [], []
    for s in SEEDS:
        out, W = _paste_4x(ex, color, s)
        for t in ("on", "off"):
            assert abs(out.count(t) / (4 * ex.count(t)) - 1) <= 0.10
        ours.append(pcf_mae(g_ex, pcf_kernel(out.points("on"), W, R, points_b=out.points("off")), R, lo=0.01, hi=0.25))
        rng = np.random.default_rng(300 + s)
        A, B = rng.random((4 * 152, 2)) * [W[1], W[3]], rng.random((4 * 142, 2)) * [W[1], W[3]]
        csr.append(pcf_mae(g_ex, pcf_kernel(A, W, R, points_b=B), R, lo=0.01, hi=0.25))
    assert np.mean(ours) < np.mean(csr)


def test_copper_points_keep_their_distance_to_the_lineaments_better_than_random(points_world):
    ex = points_world("copper")
    lines = load_segments_csv(require_shared("points", "copper_lines.csv"), graph_type="lineament")
    ex = World(ex.extent, ex.types, ex.xy, ex.kind, graphs=lines)
    x0, x1, y0, y1 = ex.extent
    color = pipette(ex, rect_zone(x0, y0, x1, y1), "copper", interactions="point:pcf:point,point:gcf:lineament").calibrated(
        rng=np.random.default_rng(0)
    )
    # the 4x world: the lineaments tiled 2 x 2 (shifted to start at the origin)
    w, h = x1 - x0, y1 - y0
    tiled = []
    for i in range(2):
        for j in range(2):
            for g in lines:
                tiled.append(type(g)(g.type, g.points - [x0, y0] + [i * w, j * h]))
    segs_ex = ex.segments()
    ours, csr = [], []
    for s in SEEDS:
        out, W = _paste_4x(ex, color, s, graphs=tiled)
        segs = out.segments()
        assert abs(len(out) / (4 * len(ex)) - 1) <= 0.10
        from smartshapes.worldbrush.descriptors import segment_distances
        from scipy.stats import wasserstein_distance

        d_ex = segment_distances(ex.xy, segs_ex)
        ours.append(wasserstein_distance(segment_distances(out.xy, segs), d_ex))
        C = np.random.default_rng(400 + s).random((len(out), 2)) * [W[1], W[3]]
        csr.append(wasserstein_distance(segment_distances(C, segs), d_ex))
    assert np.mean(ours) < np.mean(csr)
