"""The compact piecewise-Strauss color model (thesis 3.3.5.2, Fig. 3.31)."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.worldbrush import World, paste, pipette, rect_zone
from smartshapes.worldbrush.analysis import FIDELITY_R, pcf_mae
from smartshapes.worldbrush.descriptors import pcf_kernel
from smartshapes.worldbrush.strauss import PiecewiseStrauss, fit_pieces, interpolate_strauss, learn_strauss


def test_fitting_recovers_an_exact_piecewise_constant_function():
    v = np.r_[np.zeros(5), np.full(7, 2.0), np.full(8, 0.5), np.ones(10)]
    cuts = fit_pieces(v, np.ones(len(v)), 3)
    assert cuts.tolist() == [5, 12, 20]


def test_the_model_is_constant_on_its_pieces_and_one_beyond():
    m = PiecewiseStrauss([0.1, 0.2, 0.3], [0.0, 1.5, 0.8])
    assert m(np.array([0.05, 0.1, 0.25, 0.3, 1.0])).tolist() == [0.0, 1.5, 0.8, 1.0, 1.0]
    assert m.n_parameters == 6
    with pytest.raises(BadInput, match="increasing"):
        PiecewiseStrauss([0.2, 0.1], [1, 1])


def test_a_learned_strauss_cells_color_has_six_parameters_and_beats_random_points(points_world):
    w = points_world("cells")
    sc = learn_strauss(pipette(w, rect_zone(0, 0, 1, 1), "cells"), pieces=3, rng=np.random.default_rng(0), iterations=8)
    m = sc.models[("point", "point")]
    assert m.n_parameters == 6 and m.gammas[0] == 0.0 and 0.07 < m.radii[0] < 0.09  # the hard core is its own piece
    color = sc.to_color()
    g_ex = pcf_kernel(w.points("point"), w.extent, FIDELITY_R)
    out, _ = paste(World((0, 2, 0, 2), ["point"]), color, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(1))
    mae = pcf_mae(g_ex, pcf_kernel(out.points("point"), (0, 2, 0, 2), FIDELITY_R), FIDELITY_R, lo=0.01, hi=0.25)
    csr = pcf_mae(g_ex, pcf_kernel(np.random.default_rng(2).random((168, 2)) * 2, (0, 2, 0, 2), FIDELITY_R), FIDELITY_R, lo=0.01, hi=0.25)
    assert mae < 0.5 * csr


def test_interpolating_parameters_slides_the_features_along_the_distance_axis(points_world):
    a = learn_strauss(pipette(points_world("cells"), rect_zone(0, 0, 1, 1), "cells"), rng=np.random.default_rng(0), iterations=3)
    b = learn_strauss(pipette(points_world("redwood"), rect_zone(0, -1, 1, 0), "red"), rng=np.random.default_rng(0), iterations=3)
    mid = interpolate_strauss(a, b, 0.5)
    ra, rb, rm = (x.models[("point", "point")].radii for x in (a, b, mid))
    assert np.allclose(rm, 0.5 * (ra + rb))
    assert mid.to_color().model is not None
