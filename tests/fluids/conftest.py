"""Shared fixtures of the fluids tests: the analytic bump animation, an ocean, the real splash."""

from __future__ import annotations

import numpy as np
import pytest

from shared_data import require_shared


@pytest.fixture(scope="session")
def bumps(tmp_path_factory):
    """(folder, LiquidExample) of the analytic bump animation (3 bumps, 40 frames, 128² vertices)."""
    from smartshapes.examples.liquid import bump_animation

    ex = bump_animation()
    return ex.save(tmp_path_factory.mktemp("bumps")), ex


@pytest.fixture(scope="session")
def bumps_features(bumps):
    from smartshapes.fluids import extract_features

    return extract_features(bumps[0], workers=1, show_progress=False)


@pytest.fixture(scope="session")
def ocean(tmp_path_factory):
    """A 60-frame, 60 fps Tessendorf ocean, 4 m wide, 128² vertices (target of the pastes)."""
    from smartshapes.examples.liquid import tessendorf_ocean

    ex = tessendorf_ocean(frames=60, resolution=128, seed=3)
    return ex.save(tmp_path_factory.mktemp("ocean")), ex


@pytest.fixture(scope="session")
def splash_path():
    return require_shared("fluids", "drop_splash")


@pytest.fixture(scope="session")
def splash_features(splash_path):
    """Feature extraction of the real drop splash with the default parameters (2 processes)."""
    from smartshapes.fluids import extract_features

    return extract_features(splash_path, workers=2, show_progress=False)


@pytest.fixture(scope="session")
def crown_of():
    """``crown_of(fs, t)``: the crown's frame feature at frame t (see :func:`crown_frame_feature`)."""
    return crown_frame_feature


def crown_frame_feature(fs, t):
    """The crown at frame t: the large open frame feature centred on the splash axis, above the pool."""
    c = [
        ff
        for ff in fs.frame_features[t]
        if not ff.closed and ff.n_vertices > 300 and ff.centroid[1] > 0.07 and np.hypot(ff.centroid[0], ff.centroid[2]) < 0.1
    ]
    return c[0] if len(c) == 1 else None


@pytest.fixture(scope="session")
def crown_rep(splash_path, splash_features):
    """The representation of the splash's crown feature (copy, thesis 4.3.5)."""
    from smartshapes.fluids import copy_feature

    fs = splash_features
    c = crown_frame_feature(fs, 16)
    return copy_feature(splash_path, fs, fs.feature_of(16, c.index), fps=60.0)
