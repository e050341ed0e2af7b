"""The Felzenszwalb-Huttenlocher distance transform against scipy's exact EDT."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from smartshapes.waterfalls.distance import edt


@settings(max_examples=30, deadline=None)
@given(
    rows=st.integers(1, 40), cols=st.integers(1, 40), p=st.floats(0.0, 0.3), dx=st.floats(0.1, 5.0), dy=st.floats(0.1, 5.0), seed=st.integers(0, 9999)
)
def test_distances_match_scipy_and_indices_point_at_features(rows, cols, p, dx, dy, seed):
    f = np.random.default_rng(seed).random((rows, cols)) < p
    d, r, c = edt(f, (dx, dy))
    if not f.any():
        assert np.isinf(d).all() and (r == -1).all()
        return
    ref = ndimage.distance_transform_edt(~f, sampling=(dy, dx))
    np.testing.assert_allclose(d, ref, atol=1e-9)
    assert f[r, c].all()
    again = np.hypot((np.arange(rows)[:, None] - r) * dy, (np.arange(cols)[None] - c) * dx)
    np.testing.assert_allclose(again, d, atol=1e-9)


def test_feature_cells_are_at_distance_zero_pointing_at_themselves():
    f = np.zeros((5, 6), bool)
    f[2, 3] = f[4, 0] = True
    d, r, c = edt(f)
    assert d[2, 3] == 0 and (r[2, 3], c[2, 3]) == (2, 3)
    assert d[4, 0] == 0 and (r[4, 0], c[4, 0]) == (4, 0)


def _reference_brushfire(src, allowed, cell, radius):
    """The dense grid brushfire in plain Python (FIFO from the sources in row order, 8-neighbours,
    each cell keeping the nearest source its neighbours saw): the reference the sparse kernel
    must reproduce cell for cell."""
    from collections import deque

    rows, cols = allowed.shape
    dist = np.full((rows, cols), np.inf)
    near = np.full((rows, cols), -1, dtype=np.int64)
    q = deque()
    for r, c in zip(*np.nonzero(src)):
        dist[r, c], near[r, c] = 0.0, r * cols + c
        q.append((r, c))
    while q:
        r, c = q.popleft()
        sr, sc = divmod(int(near[r, c]), cols)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr == 0 and dc == 0) or not (0 <= rr < rows and 0 <= cc < cols) or not allowed[rr, cc]:
                    continue
                d = np.hypot((cc - sc) * cell[0], (rr - sr) * cell[1])
                if d <= radius and d < dist[rr, cc] - 1e-12:
                    dist[rr, cc], near[rr, cc] = d, near[r, c]
                    q.append((rr, cc))
    return dist, near


def test_the_sparse_brushfire_reaches_the_same_cells_with_the_same_distances():
    from scipy.ndimage import binary_dilation

    from smartshapes.waterfalls.distance import border_cells, nearest_within, nearest_within_sparse, water_border

    rng = np.random.default_rng(5)
    src = rng.random((60, 70)) < 0.01
    allowed = rng.random((60, 70)) > 0.1
    d, near = _reference_brushfire(src, allowed, (2.0, 3.0), 14.0)
    d_grid, near_grid = nearest_within(src, allowed, (2.0, 3.0), 14.0)
    np.testing.assert_array_equal(d_grid, d)
    np.testing.assert_array_equal(near_grid, near)
    cells, ds, ns = nearest_within_sparse(np.flatnonzero(src), allowed, (2.0, 3.0), 14.0)
    reached = np.isfinite(d.ravel())
    assert np.array_equal(np.sort(cells), np.flatnonzero(reached))
    np.testing.assert_allclose(ds, d.ravel()[cells])
    assert np.array_equal(ns, near.ravel()[cells])
    water = rng.random((60, 70)) < 0.05
    assert np.array_equal(np.sort(border_cells(water, np.flatnonzero(water))), np.flatnonzero(binary_dilation(water, np.ones((3, 3), bool)) & ~water))
    assert np.array_equal(water_border(water), binary_dilation(water, np.ones((3, 3), bool)) & ~water)
