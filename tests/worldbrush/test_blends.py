"""Issue 14: a blend's synthesis meets its own ICDF-interpolated target, and gradients reuse cached calibrations."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.worldbrush import World, gradient, paste, rect_zone
from smartshapes.worldbrush.analysis import color_target_error, empty_quadrat_fraction
from smartshapes.worldbrush.interpolation import blend_cache_info, interpolate_colors

SEEDS = range(4)
W = (0.0, 2.0, 0.0, 2.0)  # 4x the exemplars' unit square


def _measure(color):
    errs, empty = [], []
    for s in SEEDS:
        out, _ = paste(World(W, list(color.types)), color, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(100 + s))
        errs.append(color_target_error(out, W, color)["mean"])
        empty.append(empty_quadrat_fraction(out.xy, W, 1 / 8))
    return float(np.mean(errs)), float(np.mean(empty))


@pytest.mark.slow
@pytest.mark.parametrize("ends", [("cells", "redwood"), ("japanesepines", "redwood")])
def test_blends_meet_their_interpolated_target_and_sit_between_the_ends(ends, exemplar_color):
    a, b = exemplar_color(ends[0]), exemplar_color(ends[1])
    ea, qa = _measure(a)
    eb, qb = _measure(b)
    lo, hi = min(qa, qb) - 0.1 * abs(qa - qb), max(qa, qb) + 0.1 * abs(qa - qb)
    for t in (0.25, 0.5, 0.75):
        e, q = _measure(interpolate_colors(a, b, t))
        assert e <= 1.5 * max(ea, eb), (t, e, ea, eb)
        assert lo <= q <= hi, (t, q, qa, qb)


def test_the_uncalibrated_blend_misses_its_target_and_the_calibrated_one_does_not(exemplar_color):
    a, b = exemplar_color("cells"), exemplar_color("redwood")
    raw = interpolate_colors(a, b, 0.5, calibrate=False)
    cal = interpolate_colors(a, b, 0.5)
    e_raw, _ = _measure(raw)
    e_cal, _ = _measure(cal)
    assert raw.model is not None and cal.model.report.get("interpolated", {}).get("t") == 0.5
    assert e_cal < 0.5 * e_raw  # the interpolated tables alone paint clumpier than the target


def test_a_gradient_painted_again_reuses_every_slice_calibration(exemplar_color):
    a, b = exemplar_color("cells"), exemplar_color("japanesepines")
    world = World((0, 3, 0, 1), ["point"])
    gradient(world, a, b, rect_zone(0, 0, 3, 1), 3, rng=np.random.default_rng(0))
    before = blend_cache_info()
    out, rep = gradient(world, a, b, rect_zone(0, 0, 3, 1), 3, rng=np.random.default_rng(1))
    after = blend_cache_info()
    assert after["hits"] - before["hits"] == 3 and after["misses"] == before["misses"]
    # a cached calibration is the one a fresh process computes (seeded from the colors and t)
    c1 = interpolate_colors(a, b, 0.5)
    c2 = interpolate_colors(a, b, 0.5, cache=False)
    assert np.array_equal(c1.model.per_type["point"].pairs["point"][1], c2.model.per_type["point"].pairs["point"][1])
