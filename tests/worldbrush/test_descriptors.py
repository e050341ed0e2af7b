"""PCF estimators (kernel with spatstat's conventions, histogram), GCF, MCF and significance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadInput
from smartshapes.worldbrush.descriptors import (
    _ripley_weights,
    _translate_weights,
    gcf_histogram,
    isotropic_set_covariance,
    mcf_histogram,
    pcf_histogram,
    pcf_kernel,
    segment_distances,
    significance,
)
from smartshapes.worldbrush.zones import polygon_zone, rect_zone

REFS = [
    ("cells", "cells", None),
    ("redwood", "redwood", None),
    ("japanesepines", "japanesepines", None),
    ("amacrine_on_off", "amacrine", ("on", "off")),
]


# --- analytic cases -------------------------------------------------------------------------------
def test_translation_weight_is_window_area_over_overlap():
    w = _translate_weights(np.array([0.1, -0.5, 0.0]), np.array([0.2, 0.0, 0.0]), (0, 1, 0, 2))
    assert np.allclose(w, [2 / (0.9 * 1.8), 2 / (0.5 * 2), 1.0])


def test_ripley_weight_of_a_circle_inside_is_one_and_on_an_edge_is_two():
    w = _ripley_weights(np.array([0.5, 0.0, 0.5]), np.array([0.5, 0.5, 0.0]), np.array([0.1, 0.1, 0.2]), (0, 1, 0, 1))
    assert np.allclose(w, [1.0, 2.0, 2.0])
    corner = _ripley_weights(np.array([0.0]), np.array([0.0]), np.array([0.1]), (0, 1, 0, 1))
    assert np.allclose(corner, [4.0])  # a quarter of the circle is inside


def test_isotropic_set_covariance_of_a_square_matches_its_closed_form_and_a_polygon_estimate():
    sq = rect_zone(0, 0, 1, 1)
    r = np.array([0.0, 0.1, 0.3])
    assert np.allclose(isotropic_set_covariance(sq, r), 1 - 4 * r / np.pi + r * r / np.pi)
    poly = polygon_zone([[0, 0], [1, 0], [1, 1], [0, 1]])
    assert np.allclose(isotropic_set_covariance(poly, r, directions=64), isotropic_set_covariance(sq, r), atol=2e-3)


def test_uniform_points_have_a_pcf_near_one_in_a_rectangle_and_in_a_polygon():
    rng = np.random.default_rng(1)
    rect = rect_zone(0, 0, 2, 1)
    P = rect.sample(rng, 3000)
    d = pcf_histogram(P, rect, 0.01, 10)
    assert np.abs(d.values - 1).max() < 0.15
    tri = polygon_zone([[0, 0], [2, 0], [0, 2]])
    Q = tri.sample(rng, 3000)
    e = pcf_histogram(Q, tri, 0.01, 10)
    assert np.abs(e.values - 1).max() < 0.15
    g = pcf_kernel(P, (0, 2, 0, 1), np.array([0.02, 0.05, 0.08]))
    assert np.abs(g - 1).max() < 0.1


def test_a_hard_core_pattern_has_an_empty_pcf_below_its_core():
    rng = np.random.default_rng(2)
    pts = []
    while len(pts) < 200:
        q = rng.random(2)
        if all(math.dist(q, p) >= 0.04 for p in pts):
            pts.append(q)
    P = np.array(pts)
    d = pcf_histogram(P, rect_zone(0, 0, 1, 1), 0.01, 8)
    assert np.all(d.values[:4] == 0) and d.values[4:].min() > 0.5
    assert np.all(d.counts[:4] == 0)


def test_bins_are_closed_on_the_left():
    P = np.array([[0.0, 0.0], [0.02, 0.0]])  # distance exactly 2 bin widths
    d = pcf_histogram(P, rect_zone(-1, -1, 1, 1), 0.01, 4)
    assert d.counts.tolist() == [0, 0, 2, 0]


def test_segment_distances_are_exact_point_to_segment_distances():
    S = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    d = segment_distances(np.array([[0.5, 2.0], [-3.0, 4.0], [2.0, 0.0]]), S)
    assert np.allclose(d, [2.0, 5.0, 1.0])


def test_gcf_of_points_near_a_line_favours_short_distances():
    rng = np.random.default_rng(3)
    zone = rect_zone(0, 0, 10, 10)
    S = np.array([[[0.0, 5.0], [10.0, 5.0]]])
    P = np.column_stack([rng.random(300) * 10, 5 + rng.normal(0, 0.3, 300)])
    g = gcf_histogram(P, S, zone, a="rock", graph="river")
    assert g.values[0] > 3 and g.values[-1] < 0.5 and g.key == "gcf:rock:river"
    # scored against the chi2 of the same band shifted (a band again: dispersion ~60), it stays
    # significant; against independent uniform elements it is far above
    assert g.dispersion > 10 and significance(g) > 3 and significance(g, dispersion=1.0) > 100


def test_mcf_of_points_on_high_ground_favours_high_values():
    rng = np.random.default_rng(4)
    z = np.tile(np.linspace(10, 0, 50)[:, None], (1, 50))  # row 0 north = high
    hm = Heightmap(z, (0.2, 0.2), (0, 0))
    zone = rect_zone(0, 0, 10, 10)
    P = np.column_stack([rng.random(200) * 10, 7 + rng.random(200) * 3])
    m = mcf_histogram(P, hm, zone, map_name="elevation")
    assert m.values[-1] > 2 and m.values[0] < 0.2


def test_significance_is_a_unit_z_score_for_uniform_points_and_large_for_real_interactions(points_world):
    rng = np.random.default_rng(5)
    zone = rect_zone(0, 0, 1, 1)
    csr = [significance(pcf_histogram(rng.random((42, 2)), zone, 0.05 / math.sqrt(42), 50)) for _ in range(40)]
    assert abs(np.mean(csr)) < 0.6 and 0.6 < np.std(csr) < 1.5
    z = {
        n: significance(
            pcf_histogram(
                points_world(n).points("point"), zone if n != "redwood" else rect_zone(0, -1, 1, 0), 0.05 / math.sqrt(len(points_world(n))), 50
            )
        )
        for n in ("cells", "redwood", "japanesepines")
    }
    assert z["cells"] > 3 and z["redwood"] > 10 and z["japanesepines"] < 3  # regular, clustered, CSR-like


def test_kernel_pcf_refuses_too_few_points_and_bad_corrections():
    with pytest.raises(BadInput, match="at least two points"):
        pcf_kernel(np.zeros((1, 2)), (0, 1, 0, 1), np.array([0.1]))
    with pytest.raises(BadInput, match="correction"):
        pcf_kernel(np.random.default_rng(0).random((5, 2)), (0, 1, 0, 1), np.array([0.1]), correction="border")


# --- real data: spatstat's reference curves ----------------------------------------------------------
def _reference_case(points_world, reference_pcf, ref, data, types):
    tab, meta = reference_pcf(ref)
    w = points_world(data)
    if types is None:
        A, B = w.points(w.types[0]), None
    else:
        A, B = w.points(types[0]), w.points(types[1])
    bw = float(meta["bandwidth"].split("=")[1].split()[0])
    return tab, w, A, B, bw


@pytest.mark.parametrize("ref,data,types", REFS, ids=[r[0] for r in REFS])
def test_kernel_pcf_equals_the_exact_kernel_sums_of_the_reference_to_1e6(points_world, reference_pcf, ref, data, types):
    tab, w, A, B, _ = _reference_case(points_world, reference_pcf, ref, data, types)
    r = tab["r"][1:]
    for corr, col in (("translate", "g_translate_direct"), ("isotropic", "g_iso_direct")):
        g = pcf_kernel(A, w.extent, r, points_b=B, correction=corr)
        assert np.abs(g - tab[col][1:]).max() < 1e-6, corr


@pytest.mark.parametrize("ref,data,types", REFS, ids=[r[0] for r in REFS])
def test_kernel_pcf_matches_spatstats_binned_columns_beyond_four_bandwidths(points_world, reference_pcf, ref, data, types):
    tab, w, A, B, bw = _reference_case(points_world, reference_pcf, ref, data, types)
    r = tab["r"]
    sel = r >= 4 * bw
    for corr, col in (("translate", "g_translate"), ("isotropic", "g_iso")):
        g = pcf_kernel(A, w.extent, r[sel], points_b=B, correction=corr)
        assert np.abs(g - tab[col][sel]).max() < 2e-2, corr


def test_histogram_pcf_has_the_reference_shape_on_cells_and_redwood(points_world, reference_pcf):
    cells, red = points_world("cells"), points_world("redwood")
    dc = pcf_histogram(cells.points("point"), rect_zone(0, 0, 1, 1), 0.01, 25)
    assert np.all(dc.values[:8] == 0)  # hard core to 0.08 (closest pair 0.0836)
    assert dc.values[12:18].mean() > 1.3  # peak near 0.15
    dr = pcf_histogram(red.points("point"), rect_zone(0, -1, 1, 0), 0.01, 25)
    assert dr.values[2:5].mean() > 2.5  # g > 3 below 0.05 in spatstat's estimate
    tab, _ = reference_pcf("redwood")
    coarse = pcf_histogram(red.points("point"), rect_zone(0, -1, 1, 0), 0.025, 10)
    r, g = tab["r"][1:], tab["g_translate_direct"][1:]
    ref = [np.average(g[(r >= k * 0.025) & (r < (k + 1) * 0.025)], weights=r[(r >= k * 0.025) & (r < (k + 1) * 0.025)]) for k in range(10)]
    assert coarse.values[1] > 3.0 and ref[1] > 3.0  # g > 3 below 0.05
    assert np.abs(coarse.values[2:] - np.array(ref)[2:]).max() < 0.2  # the same curve, without kernel smoothing


# --- properties --------------------------------------------------------------------------------------
@settings(max_examples=40)
@given(st.floats(-0.99, 0.99), st.floats(-0.99, 0.99), st.floats(0.2, 3), st.floats(0.2, 3))
def test_translation_weights_are_at_least_one_and_symmetric(dx, dy, a, b):
    dx, dy = dx * a, dy * b
    w = _translate_weights(np.array([dx, -dx]), np.array([dy, -dy]), (0, a, 0, b))
    assert w[0] >= 1.0 and w[0] == w[1]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_cross_pcf_estimate_is_symmetric_in_its_two_types_when_the_bandwidth_is_shared(seed):
    rng = np.random.default_rng(seed)
    A, B = rng.random((30, 2)), rng.random((25, 2))
    r = np.array([0.05, 0.1, 0.2])
    gab = pcf_kernel(A, (0, 1, 0, 1), r, points_b=B, bandwidth=0.01)
    gba = pcf_kernel(B, (0, 1, 0, 1), r, points_b=A, bandwidth=0.01)
    assert np.allclose(gab, gba)
