"""Shared fixtures of the worldbrush tests: the real point patterns and their calibrated colors."""

from __future__ import annotations

import numpy as np
import pytest

from shared_data import require_shared


def _read_reference(path):
    """Columns of a reference_pcf CSV (``#`` header lines skipped) as a dict of float arrays."""
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    names = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    meta = {}
    for ln in path.read_text().splitlines():
        if ln.startswith("# ") and ":" in ln:
            k, v = ln[2:].split(":", 1)
            meta[k.strip()] = v.strip()
    return {n: data[:, i] for i, n in enumerate(names)}, meta


@pytest.fixture(scope="session")
def reference_pcf():
    """``reference_pcf("cells")`` -> (columns dict, header dict) of shared/data/points/reference_pcf/<name>.csv."""
    return lambda name: _read_reference(require_shared("points", "reference_pcf", f"{name}.csv"))


@pytest.fixture(scope="session")
def points_world():
    """``points_world("cells")`` -> World read from shared/data/points/<name>.csv (skip/fail when missing)."""
    from smartshapes.worldbrush.io import load_world

    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = load_world(require_shared("points", f"{name}.csv"))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def exemplar_color(points_world):
    """``exemplar_color("cells")`` -> the color learned from the whole window, calibrated (seed 0)."""
    from smartshapes.worldbrush import pipette, rect_zone

    cache = {}

    def get(name):
        if name not in cache:
            w = points_world(name)
            x0, x1, y0, y1 = w.extent
            cache[name] = pipette(w, rect_zone(x0, y0, x1, y1), name).calibrated(rng=np.random.default_rng(0))
        return cache[name]

    return get
