"""The band solver: the same constrained Laplace problem as the multigrid, on the free cells alone."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import distance_transform_edt

from smartshapes.waterfalls.band import solve_band
from smartshapes.waterfalls.poisson import PoissonHierarchy
from waterfalls.test_poisson import direct_solve


def _river_band(n=256, seed=3, influence=8):
    """Six random rivers with random Dirichlet values, the far field (beyond ``influence``) fixed at 0."""
    rng = np.random.default_rng(seed)
    fixed = np.zeros((n, n), bool)
    t = np.linspace(0, 1, 600)
    for _ in range(6):
        p0 = rng.uniform(20, n - 20, 2)
        a = rng.uniform(0, 2 * np.pi) + np.cumsum(rng.normal(0, 0.02, t.size))
        xy = p0 + np.cumsum(np.c_[np.cos(a), np.sin(a)], 0) * 0.25
        ij = np.clip(np.round(xy).astype(int), 0, n - 1)
        fixed[ij[:, 0], ij[:, 1]] = True
    v = np.where(fixed, rng.normal(size=(n, n)), 0.0)
    far = distance_transform_edt(~fixed) > influence
    v[far] = 0.0
    return v, fixed | far


def test_a_river_band_converges_in_few_steps_and_matches_the_direct_solve():
    v, fixed = _river_band()
    valid = np.ones(v.shape, bool)
    x = v.copy()
    info = solve_band(valid, np.flatnonzero(valid & ~fixed), x, tol=1e-8)
    assert info.converged and info.iterations <= 80, info
    ref = direct_solve(v, fixed, valid)
    free = ~fixed
    assert np.abs(x[free] - ref[free]).max() < 1e-6 * np.abs(v).max()
    assert np.array_equal(x[fixed], v[fixed])  # fixed cells untouched


def test_a_warm_start_at_the_solution_stops_at_once():
    v, fixed = _river_band(n=96, seed=1)
    valid = np.ones(v.shape, bool)
    x = v.copy()
    solve_band(valid, np.flatnonzero(~fixed), x, tol=1e-10)
    y = x.copy()
    info = solve_band(valid, np.flatnonzero(~fixed), y, tol=1e-4)
    assert info.iterations == 0 and np.array_equal(x, y)


def test_a_wide_free_region_reports_that_it_did_not_converge():
    v = np.zeros((200, 200))
    fixed = np.zeros(v.shape, bool)
    fixed[:, 0] = True
    v[:, 0] = 1.0
    info = solve_band(np.ones(v.shape, bool), np.flatnonzero(~fixed), v, tol=1e-10, max_iter=20)
    assert not info.converged and info.iterations == 20


@settings(max_examples=25, deadline=None)
@given(
    rows=st.integers(3, 24),
    cols=st.integers(3, 24),
    seed=st.integers(0, 10_000),
    p_fixed=st.floats(0.02, 0.5),
    p_void=st.floats(0.0, 0.3),
)
def test_any_mask_matches_the_direct_solve_and_keeps_orphans(rows, cols, seed, p_fixed, p_void):
    rng = np.random.default_rng(seed)
    valid = rng.random((rows, cols)) >= p_void
    fixed = (rng.random((rows, cols)) < p_fixed) & valid
    fixed[0, 0] = valid[0, 0] = True
    v = rng.normal(size=(rows, cols))
    x = v.copy()
    info = solve_band(valid, np.flatnonzero(valid & ~fixed), x, tol=1e-12, max_iter=2000)
    orphans = PoissonHierarchy(valid, fixed).orphans
    keep = valid & ~orphans
    ref = direct_solve(v, fixed, keep)
    np.testing.assert_allclose(x[keep], ref[keep], atol=1e-6)
    assert np.array_equal(x[orphans], v[orphans])  # orphans keep their initial value
    assert info.orphans == int(orphans.sum())
