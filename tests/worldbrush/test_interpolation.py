"""Color interpolation by 1D optimal transport of histograms (thesis 3.3.3, Figs. 3.25-3.26)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.errors import BadInput
from smartshapes.worldbrush import World, interpolate_colors, paste, rect_zone
from smartshapes.worldbrush.interpolation import icdf_barycenter, interpolate_histogram, linear_interpolate_histogram

X = np.arange(60, dtype=float)


def bump(c, s=2.0, a=1.0):
    return a * np.exp(-((X - c) ** 2) / (2 * s * s))


def peaks(h, frac=0.3):
    inner = (h[1:-1] > h[:-2]) & (h[1:-1] >= h[2:]) & (h[1:-1] > frac * h.max())
    return np.flatnonzero(inner) + 1


def test_t0_and_t1_return_the_inputs():
    f, g = bump(10), bump(40, 3, 2.0)
    assert np.allclose(interpolate_histogram(f, g, 0.0), f, atol=1e-12)
    assert np.allclose(interpolate_histogram(f, g, 1.0), g, atol=1e-12)


def test_two_shifted_bumps_give_one_bump_halfway_never_two_half_bumps():
    f, g = bump(15), bump(45)
    h = interpolate_histogram(f, g, 0.5)
    assert peaks(h).tolist() == [30] and h.max() > 0.8 * f.max()  # Fig. 3.25d
    lin = linear_interpolate_histogram(f, g, 0.5)
    assert peaks(lin).tolist() == [15, 45]  # Fig. 3.25c: the blend keeps both features


def test_the_mean_moves_linearly_and_the_mass_follows_the_interpolated_amplitude():
    f, g = bump(12, 2, 1.0), bump(40, 4, 3.0) + bump(50, 1, 0.5)
    mf, mg = (f * X).sum() / f.sum(), (g * X).sum() / g.sum()
    for t in np.linspace(0, 1, 11):
        h = interpolate_histogram(f, g, t)
        assert h.sum() == pytest.approx((1 - t) * f.sum() + t * g.sum(), rel=1e-12)
        assert (h * X).sum() / h.sum() == pytest.approx((1 - t) * mf + t * mg, abs=1e-9)


def test_the_barycenter_equals_pots_quantile_function_averaging_to_1e9():
    ot = pytest.importorskip("ot")
    from ot.lp.solver_1d import quantile_function

    rng = np.random.default_rng(0)
    for _ in range(10):
        f, g = rng.random(60) * (rng.random(60) > 0.3), rng.random(60)
        t = float(rng.random())
        pos, mass = icdf_barycenter(X, f, g, t)
        ca, cb = np.cumsum(f) / f.sum(), np.cumsum(g) / g.sum()
        ca[-1] = cb[-1] = 1.0
        q = np.unique(np.concatenate([ca, cb]))
        q = q[q > 0]
        xa = quantile_function(q[:, None], ca[:, None], X[:, None])[:, 0]
        xb = quantile_function(q[:, None], cb[:, None], X[:, None])[:, 0]
        assert np.abs(pos - ((1 - t) * xa + t * xb)).max() < 1e-9
        w = np.diff(np.concatenate([[0], q])) * ((1 - t) * f.sum() + t * g.sum())
        assert np.abs(mass - w).max() < 1e-9
        # the W2 geodesic: W2(mu_0, mu_t) = t W2(mu_0, mu_1)
        w01 = ot.emd2_1d(X, X, f / f.sum(), g / g.sum())
        w0t = ot.emd2_1d(X, pos, f / f.sum(), mass / mass.sum())
        assert np.sqrt(w0t) == pytest.approx(t * np.sqrt(w01), rel=1e-6, abs=1e-9)


@settings(max_examples=50)
@given(st.lists(st.floats(0, 10), min_size=5, max_size=5), st.lists(st.floats(0, 10), min_size=5, max_size=5), st.floats(0, 1))
def test_interpolation_stays_non_negative_and_keeps_the_interpolated_mass(f, g, t):
    f, g = np.array(f) + 1e-3, np.array(g) + 1e-3
    h = interpolate_histogram(f, g, t)
    assert (h >= -1e-12).all() and h.sum() == pytest.approx((1 - t) * f.sum() + t * g.sum(), rel=1e-9)


def test_bad_parameters_are_refused():
    with pytest.raises(BadInput, match=r"in \[0, 1\]"):
        interpolate_histogram(bump(3), bump(5), 1.5)
    with pytest.raises(BadInput, match=">= 0"):
        interpolate_histogram(-bump(3), bump(5), 0.5)


def test_interpolated_colors_paint_without_recalibration_and_sit_between_the_ends(exemplar_color):
    a, b = exemplar_color("cells"), exemplar_color("redwood")
    assert interpolate_colors(a, b, 0.0).descriptors["pcf:point:point"].values.tolist() == a.descriptors["pcf:point:point"].values.tolist()
    mid = interpolate_colors(a, b, 0.5, name="mid")
    assert mid.name == "mid" and mid.model is not None
    assert mid.intensity["point"] == pytest.approx(0.5 * (a.intensity["point"] + b.intensity["point"]))
    out, rep = paste(World((0, 2, 0, 2), ["point"]), mid, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(0))
    assert len(out) == pytest.approx(4 * mid.intensity["point"], abs=1)

    # the hard core of the interpolated pair table lies between the two ends' cores
    def core(c):
        w, h = c.model.per_type["point"].pairs["point"]
        return np.flatnonzero(h > 0)[0] * w

    assert core(b) < core(mid) < core(a)
