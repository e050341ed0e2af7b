"""The Metropolis-Hastings kernel (Algorithm 2, Eq. 3.4), synthesis and calibration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from smartshapes.errors import BadInput
from smartshapes.worldbrush import World, pipette, polygon_zone, rect_zone, synthesize
from smartshapes.worldbrush import mh
from smartshapes.worldbrush.synthesis import SynthesisModel, TypeModel, calibrate, initial_table, stochastic_round


def _hard_core_model(core=0.05, lam=100.0, name="point"):
    w = core / 5
    h = np.ones(15)
    h[:5] = 0.0
    h[5:8] = 1.5
    return SynthesisModel([name], {name: TypeModel(name, lam, {name: (w, h)})})


def _brute_log_ratio(P, kinds, q, logH, w, nb, skip):
    lp = 0.0
    for j in range(len(P)):
        if j == skip or nb[kinds[j]] == 0:
            continue
        k = int(math.sqrt(((P[j] - q) ** 2).sum()) / w[kinds[j]])
        if k < nb[kinds[j]]:
            lp += logH[kinds[j], k]
    return lp


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.3, 3.0))
def test_the_grid_ratio_equals_a_brute_force_sum_over_every_element(seed, spread):
    rng = np.random.default_rng(seed)
    P = rng.random((300, 2)) * 4
    P[:5] = [[-0.5, 1], [4.5, 2], [1, -1], [2, 5], [0, 0]]  # outside the grid's bounds: clamped into edge cells
    kinds = rng.integers(0, 3, 300).astype(np.int32)
    w = np.array([0.02, 0.05 * spread, 0.03])
    nb = np.array([10, 6, 0], dtype=np.int64)  # type 2 does not interact
    logH = np.log(rng.random((3, 10)) * 2 + 0.1)
    logH[0, :2] = -np.inf  # a hard core against type 0
    cell = mh.grid_cell_size(w[:2] * nb[:2], (0, 4, 0, 4))
    grid = mh.layered_grid((0, 4, 0, 4), 3, cell, 400)
    ids = grid.insert_many(mh.layered_points(P, kinds, cell))
    Q = rng.random((50, 2)) * 4.4 - 0.2
    skip = rng.integers(-1, 300, 50)
    ours = mh.log_ratio_at(
        grid.arrays(), logH, 1 / w, nb, np.zeros((1, 1)), np.array([0.0, 0, 1, 1]), Q, np.where(skip >= 0, ids[np.maximum(skip, 0)], -1)
    )
    ref = np.array([_brute_log_ratio(P, kinds, Q[i], logH, w, nb, skip[i]) for i in range(50)])
    assert np.array_equal(np.isneginf(ours), np.isneginf(ref))
    fin = np.isfinite(ref)
    assert np.allclose(ours[fin], ref[fin], rtol=1e-12, atol=1e-10)


def test_synthesis_is_deterministic_under_a_seed_and_varies_with_it():
    model = _hard_core_model()
    w = World((0, 2, 0, 2), ["point"])
    a, _ = synthesize(w, model, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(5))
    b, _ = synthesize(w, model, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(5))
    c, _ = synthesize(w, model, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(6))
    assert a.same_as(b) and not np.array_equal(a.xy, c.xy)


def test_the_default_pairs_keep_the_count_and_resolve_every_hard_core_violation():
    model = _hard_core_model(core=0.05, lam=100.0)
    out, rep = synthesize(World((0, 2, 0, 2), ["point"]), model, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(1))
    assert len(out) == 400 == rep["types"]["point"]["target"]
    assert rep["types"]["point"]["births"] == rep["types"]["point"]["deaths"] == 0
    d, _ = cKDTree(out.xy).query(out.xy, 2)
    assert d[:, 1].min() >= 0.05  # the random start had pairs closer than the core


def test_stochastic_rounding_is_unbiased():
    rng = np.random.default_rng(0)
    assert np.mean([stochastic_round(2.3, rng) for _ in range(4000)]) == pytest.approx(2.3, abs=0.03)


def test_free_balanced_ratios_cannot_control_the_count_and_free_geyer_moller_can():
    """With h = 1 (no interaction) every balanced birth is accepted and no element dies (Eqs. 3.1-3.2)."""
    flat = SynthesisModel(["point"], {"point": TypeModel("point", 100.0, {"point": (0.01, np.ones(5))})}, ratio="balanced", count="free")
    out, rep = synthesize(World((0, 1, 0, 1), ["point"]), flat, rect_zone(0, 0, 1, 1), rng=np.random.default_rng(2))
    assert rep["types"]["point"]["deaths"] == 0 and len(out) > 2.5 * 100
    gm = SynthesisModel(["point"], {"point": TypeModel("point", 100.0, {"point": (0.01, np.ones(5))})}, ratio="geyer-moller", count="free")
    out, rep = synthesize(World((0, 1, 0, 1), ["point"]), gm, rect_zone(0, 0, 1, 1), rng=np.random.default_rng(2))
    assert rep["types"]["point"]["deaths"] > 0 and 70 < len(out) < 130  # Poisson(100)


def test_an_influence_zone_removes_the_seam_at_the_border():
    model = _hard_core_model(core=0.05, lam=200.0)
    w = World((0, 2, 0, 1), ["point"])
    left, _ = synthesize(w, model, rect_zone(0, 0, 1, 1), rng=np.random.default_rng(3))

    def crossing_violations(world):
        P = world.xy
        pairs = cKDTree(P).query_pairs(0.05, output_type="ndarray")
        return int(np.sum((P[pairs[:, 0], 0] < 1) != (P[pairs[:, 1], 0] < 1)))

    no_inf = [synthesize(left, model, rect_zone(1, 0, 2, 1), rng=np.random.default_rng(s))[0] for s in range(3)]
    with_inf = [synthesize(left, model, rect_zone(1, 0, 2, 1), influence=rect_zone(0.8, 0, 2, 1), rng=np.random.default_rng(s))[0] for s in range(3)]
    assert sum(map(crossing_violations, no_inf)) >= 3 and sum(map(crossing_violations, with_inf)) == 0
    for o in with_inf:
        assert np.array_equal(o.xy[o.xy[:, 0] < 1], left.xy)  # the influence zone is never changed


def test_polygon_zones_receive_elements_only_inside():
    model = _hard_core_model()
    tri = polygon_zone([[0, 0], [2, 0], [0, 2]])
    out, _ = synthesize(World((0, 2, 0, 2), ["point"]), model, tri, rng=np.random.default_rng(0))
    assert len(out) == pytest.approx(100 * 2, abs=1) and tri.contains(out.xy).all()


def test_synthesis_replaces_the_painted_types_inside_the_zone_only():
    rng = np.random.default_rng(0)
    w = World((0, 2, 0, 1), ["point", "rock"], rng.random((100, 2)) * [2, 1], np.r_[np.zeros(50, int), np.ones(50, int)])
    out, _ = synthesize(w, _hard_core_model(), rect_zone(0, 0, 1, 1), rng=rng)
    rocks_before = w.xy[w.kind == 1]
    assert np.array_equal(out.xy[out.kind == 1], rocks_before)  # other types untouched
    outside_before = w.xy[(w.kind == 0) & (w.xy[:, 0] >= 1)]
    assert np.array_equal(out.xy[(out.kind == 0) & (out.xy[:, 0] >= 1)], outside_before)
    assert set(out.ids[(out.kind == 0) & (out.xy[:, 0] < 1)]).isdisjoint(set(w.ids))


def test_a_zone_outside_the_world_or_empty_is_refused():
    with pytest.raises(BadInput, match="outside the world extent"):
        synthesize(World((0, 1, 0, 1), ["point"]), _hard_core_model(), rect_zone(5, 5, 6, 6), rng=np.random.default_rng(0))


def test_initial_tables_turn_the_empty_leading_bins_into_a_hard_core():
    h = initial_table(np.array([0.0, 0.0, 0.5, 0.0, 3.0, 40.0]))
    assert h.tolist() == [0.0, 0.0, 0.5, 0.02, 3.0, 20.0]


def test_calibration_moves_the_synthesised_pcf_towards_the_color(points_world):
    w = points_world("cells")
    c = pipette(w, rect_zone(0, 0, 1, 1), "cells")
    m = calibrate(c, rng=np.random.default_rng(1), iterations=6)
    hist = m.report["types"]["point"]["history"]
    assert min(hist) < hist[0] and m.report["types"]["point"]["error"] == pytest.approx(min(hist), abs=1e-5)
    again = SynthesisModel.from_dict(m.to_dict())
    a, _ = synthesize(World((0, 1, 0, 1), ["point"]), m, rect_zone(0, 0, 1, 1), rng=np.random.default_rng(0))
    b, _ = synthesize(World((0, 1, 0, 1), ["point"]), again, rect_zone(0, 0, 1, 1), rng=np.random.default_rng(0))
    assert a.same_as(b)  # the model survives JSON exactly


def test_unknown_ratio_or_count_is_refused():
    with pytest.raises(BadInput, match="acceptance ratio"):
        SynthesisModel.from_dict({**_hard_core_model().to_dict(), "ratio": "metropolis"})
