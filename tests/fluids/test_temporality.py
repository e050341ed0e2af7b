"""Temporality (thesis 4.1.1): the splash is transient, the ocean stationary, a loop periodic."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import BadInput
from smartshapes.examples.liquid import periodic_bumps, tessendorf_ocean
from shared_data import require_shared
from smartshapes.fluids.temporality import CHANGE_MIN, TREND_MIN, classify_descriptors, frame_descriptors, temporality


def _classify(ex):
    return classify_descriptors(np.array([frame_descriptors(V, F) for V, F in ex.frames]))


@pytest.fixture(scope="module")
def shared_descriptors():
    """Per-frame descriptors of the shared drop splash and dam break (computed once)."""
    from smartshapes.core.sequence import MeshSequence

    out = {}
    for name in ("drop_splash", "dam_break"):
        seq = MeshSequence(require_shared("fluids", name))
        out[name] = np.array([frame_descriptors(fr.vertices, fr.faces) for fr in seq])
    return out


def test_the_drop_splash_is_transient(splash_path):
    r = temporality(splash_path)
    assert r.kind == "transient" and r.confidence > 0.8 and r.recurrence < 0.5


@pytest.mark.parametrize("name", ["drop_splash", "dam_break"])
def test_every_30_frame_window_of_the_shared_sequences_is_transient(shared_descriptors, name):
    D = shared_descriptors[name]
    for a in [*range(0, len(D) - 29, 10), len(D) - 30]:
        r = classify_descriptors(D[a : a + 30])
        assert r.kind == "transient", f"{name} frames {a}-{a + 29}: {r.kind}, trend {r.trend:.2f}, change {r.change:.3f}"
        assert r.change >= 1.5 * CHANGE_MIN  # a margin, not a near miss
    assert classify_descriptors(D).kind == "transient"


@pytest.mark.parametrize("frames", [30, 60, 120])
@pytest.mark.parametrize("fps", [20, 60])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_stationary_ocean_is_stationary_from_30_frames_on(frames, fps, seed):
    r = _classify(tessendorf_ocean(frames=frames, fps=fps, resolution=48, seed=seed))
    assert r.kind == "stationary", f"trend {r.trend:.2f}, change {r.change:.3f} ({r.changing})"
    # the frames' properties barely change although a short clip drifts (trend up to 0.8)
    assert r.change <= 0.6 * CHANGE_MIN
    assert r.confidence > 0.7


def test_a_short_ocean_clip_drifts_more_but_changes_no_more_than_a_long_one():
    long = _classify(tessendorf_ocean(frames=120, fps=20, resolution=48, seed=1))
    short = _classify(tessendorf_ocean(frames=30, fps=60, resolution=48, seed=1))  # shorter than a wave period
    assert short.trend > TREND_MIN > long.trend  # the R² alone would call the short clip transient
    assert short.kind == long.kind == "stationary"


def test_a_looping_animation_is_periodic_with_its_period():
    r = _classify(periodic_bumps(period=9, cycles=4, resolution=40))
    assert r.kind == "periodic" and r.period == 9 and r.confidence > 0.9


def test_a_static_animation_is_stationary_and_short_ones_are_refused():
    D = np.tile(np.arange(16.0), (10, 1))
    assert classify_descriptors(D).kind == "stationary"
    with pytest.raises(BadInput, match="at least 6 frames"):
        classify_descriptors(D[:3])
