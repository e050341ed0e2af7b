"""Temporality (thesis 4.1.1): the splash is transient, the ocean stationary, a loop periodic."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.examples.liquid import periodic_bumps, tessendorf_ocean
from smartshapes.fluids.temporality import classify_descriptors, frame_descriptors, temporality


def _classify(ex):
    return classify_descriptors(np.array([frame_descriptors(V, F) for V, F in ex.frames]))


def test_the_drop_splash_is_transient(splash_path):
    r = temporality(splash_path)
    assert r.kind == "transient" and r.confidence > 0.8 and r.recurrence < 0.5


def test_a_long_ocean_is_stationary_and_a_short_clip_of_it_drifts():
    long = _classify(tessendorf_ocean(frames=120, fps=20, resolution=48, seed=1))
    assert long.kind == "stationary" and long.confidence > 0.7
    short = _classify(tessendorf_ocean(frames=40, fps=60, resolution=48, seed=1))  # shorter than a wave period
    assert short.trend > long.trend


def test_a_looping_animation_is_periodic_with_its_period():
    r = _classify(periodic_bumps(period=9, cycles=4, resolution=40))
    assert r.kind == "periodic" and r.period == 9 and r.confidence > 0.9


def test_a_static_animation_is_stationary_and_short_ones_are_refused():
    D = np.tile(np.arange(16.0), (10, 1))
    assert classify_descriptors(D).kind == "stationary"
    with pytest.raises(BadInput, match="at least 6 frames"):
        classify_descriptors(D[:3])
