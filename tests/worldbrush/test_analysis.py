"""The measurements of issue 14: per-seed PCF errors of a paste, empty quadrats, the synthetic exemplar."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.worldbrush.analysis import empty_quadrat_fraction, fidelity_radii, paste_sweep, pcf_errors, pcf_set, type_pairs
from smartshapes.worldbrush.patterns import multitype_thomas


def test_pcf_errors_compare_every_pair_and_flag_a_missing_one():
    r = np.array([0.1, 0.2])
    ref = {("a", "a"): np.array([2.0, 1.0]), ("b", "a"): np.array([1.0, 1.0])}
    e = pcf_errors(ref, {("a", "a"): np.array([4.0, 1.0]), ("b", "a"): np.array([1.5, 0.5])})
    assert e["pairs"]["a|a"] == {"mae": 1.0, "max_ratio": 2.0} and e["pairs"]["b|a"]["mae"] == 0.5
    assert e["mae"] == 0.75 and e["max_ratio"] == 2.0
    missing = pcf_errors(ref, {("a", "a"): np.array([2.0, 1.0]), ("b", "a"): np.full(2, np.nan)})
    assert missing["max_ratio"] == np.inf and len(r) == 2


def test_type_pairs_are_within_and_against_lower_types():
    assert type_pairs(["x", "y", "z"]) == [("x", "x"), ("y", "x"), ("y", "y"), ("z", "x"), ("z", "y"), ("z", "z")]


def test_fidelity_radii_scale_with_the_window():
    r = fidelity_radii((0, 200, 0, 400))
    assert r[0] > 2.0 and r[-1] == pytest.approx(50.0)


def test_empty_quadrats_of_a_regular_grid_and_of_a_clump():
    g = (np.stack(np.meshgrid(np.arange(8), np.arange(8)), -1).reshape(-1, 2) + 0.5) / 8
    assert empty_quadrat_fraction(g, (0, 1, 0, 1), 1 / 8) == 0.0
    assert empty_quadrat_fraction(np.full((64, 2), 0.01), (0, 1, 0, 1), 1 / 8) == pytest.approx(63 / 64)
    with pytest.raises(BadInput, match="do not fit"):
        empty_quadrat_fraction(g, (0, 1, 0, 1), 2.0)


def test_the_synthetic_exemplar_is_clustered_within_and_segregated_between_types():
    w = multitype_thomas(np.random.default_rng(0))
    assert len(w.types) == 6 and 1500 < len(w) < 2500
    r = np.array([1.0, 2.0])
    g = pcf_set({t: w.points(t) for t in w.types}, w.extent, r, [("oak", "oak"), ("beech", "oak")])
    assert g[("oak", "oak")].min() > 3.0  # clustered
    assert g[("beech", "oak")].max() < 0.7  # segregated


def test_a_paste_sweep_reports_every_seed_and_the_worst_against_the_median(exemplar_color, points_world):
    res = paste_sweep(points_world("cells"), exemplar_color("cells"), range(3))
    assert [row["seed"] for row in res["per_seed"]] == [0, 1, 2] and res["pairs"] == ["point|point"]
    maes = [row["mae"] for row in res["per_seed"]]
    assert res["mae_worst"] == max(maes) and res["worst_over_median"] == pytest.approx(max(maes) / np.median(maes))
    assert all(row["counts"]["point"] == 4 * 42 for row in res["per_seed"])
