"""The constrained Poisson multigrid: analytic solutions, masks, nodata, and agreement with a direct solve."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.errors import BadInput
from smartshapes.waterfalls.poisson import PoissonHierarchy, free_runs, laplacian_residual, solve_constrained_poisson


def direct_solve(value, fixed, valid):
    """Reference: the same 5-point system assembled and solved by scipy (spsolve)."""
    rows, cols = value.shape
    free = valid & ~fixed
    idx = -np.ones(value.shape, int)
    idx[free] = np.arange(free.sum())
    I, J, V = [], [], []
    b = np.zeros(free.sum())
    for r, c in zip(*np.nonzero(free)):
        i = idx[r, c]
        n = 0
        for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= rr < rows and 0 <= cc < cols and valid[rr, cc]:
                n += 1
                if free[rr, cc]:
                    I.append(i), J.append(idx[rr, cc]), V.append(-1.0)
                else:
                    b[i] += value[rr, cc]
        I.append(i), J.append(i), V.append(float(n))
    A = sp.csr_matrix((V, (I, J)), shape=(free.sum(),) * 2)
    out = np.where(fixed & valid, value, np.nan)
    out[free] = spla.spsolve(A.tocsc(), b)
    return out


def test_linear_profile_between_two_fixed_columns_is_exact():
    v = np.zeros((7, 33))
    fixed = np.zeros_like(v, bool)
    fixed[:, 0] = fixed[:, -1] = True
    v[:, -1] = 32.0
    x, info = solve_constrained_poisson(v, fixed, tol=1e-9, dtype=np.float64)
    assert info.converged
    np.testing.assert_allclose(x, np.tile(np.arange(33.0), (7, 1)), atol=1e-7)


def test_discrete_harmonic_function_is_reproduced_from_its_boundary():
    # x^2 - y^2 + 3xy is harmonic for the 5-point stencil too
    r, c = np.mgrid[0:40, 0:50].astype(float)
    u = (c - 20) ** 2 - (r - 17) ** 2 + 3 * (c - 20) * (r - 17)
    fixed = np.zeros(u.shape, bool)
    fixed[0] = fixed[-1] = fixed[:, 0] = fixed[:, -1] = True
    fixed[20:23, 10:30] = True  # an interior constrained bar
    x, info = solve_constrained_poisson(np.where(fixed, u, 0.0), fixed, tol=1e-10, dtype=np.float64, max_iter=200)
    assert info.converged and info.iterations < 30
    np.testing.assert_allclose(x, u, atol=1e-6 * np.abs(u).max())


def test_nodata_cells_are_not_crossed_and_stay_nan():
    v = np.zeros((30, 30))
    fixed = np.zeros(v.shape, bool)
    fixed[:, 0] = True
    v[:, 0] = 1.0
    fixed[:, -1] = True  # value 0 on the right
    valid = np.ones(v.shape, bool)
    valid[:, 14:16] = False  # a wall of nodata: the right part never sees the left constraint
    valid[0:3, 14:16] = True  # except through a gap at the top
    x, _ = solve_constrained_poisson(v, fixed, valid, tol=1e-10, dtype=np.float64)
    assert np.isnan(x[~valid]).all()
    ref = direct_solve(v, fixed, valid)
    np.testing.assert_allclose(x[valid], ref[valid], atol=1e-7)
    # the gap lets the left value leak right near the top only
    assert x[1, 20] > x[25, 20]


def test_orphan_free_cells_keep_their_initial_value():
    v = np.zeros((12, 12))
    fixed = np.zeros(v.shape, bool)
    fixed[:, 0] = True
    v[:, 0] = 5.0
    valid = np.ones(v.shape, bool)
    valid[:, 6] = False  # cells right of the wall touch no fixed cell
    x, info = solve_constrained_poisson(v, fixed, valid, x0=np.full(v.shape, 2.5), tol=1e-8)
    assert info.orphans == 12 * 5
    np.testing.assert_allclose(x[:, 7:], 2.5)
    np.testing.assert_allclose(x[:, :6], 5.0, atol=1e-4)


def test_poisson_source_term_matches_the_direct_solve():
    rng = np.random.default_rng(1)
    v = np.zeros((25, 31))
    fixed = np.zeros(v.shape, bool)
    fixed[0] = fixed[-1] = True
    f = rng.normal(size=v.shape)
    x, info = solve_constrained_poisson(v, fixed, rhs=f, tol=1e-10, dtype=np.float64, max_iter=300)
    assert np.abs(laplacian_residual(x, fixed, np.ones(v.shape, bool), f)).max() < 1e-6


def test_warm_start_from_the_solution_needs_no_iteration():
    v = np.zeros((40, 40))
    fixed = np.zeros(v.shape, bool)
    fixed[:, 0] = fixed[:, -1] = True
    v[:, -1] = 1.0
    x, _ = solve_constrained_poisson(v, fixed, tol=1e-9, dtype=np.float64)
    _, info = solve_constrained_poisson(v, fixed, x0=x, tol=1e-6, dtype=np.float64)
    assert info.iterations <= 1


def test_river_mask_problem_converges_in_few_iterations():
    rng = np.random.default_rng(3)
    n = 256
    fixed = np.zeros((n, n), bool)
    t = np.linspace(0, 1, 600)
    for _ in range(6):
        p0 = rng.uniform(20, n - 20, 2)
        a = rng.uniform(0, 2 * np.pi) + np.cumsum(rng.normal(0, 0.02, t.size))
        xy = p0 + np.cumsum(np.c_[np.cos(a), np.sin(a)], 0) * 0.25
        ij = np.clip(np.round(xy).astype(int), 0, n - 1)
        fixed[ij[:, 0], ij[:, 1]] = True
    v = np.where(fixed, rng.normal(size=(n, n)), 0.0)
    far = np.ones((n, n), bool)
    from scipy.ndimage import distance_transform_edt

    far = distance_transform_edt(~fixed) > 24
    fixed |= far
    v[far] = 0.0
    x, info = solve_constrained_poisson(v, fixed, tol=1e-6, dtype=np.float64)
    assert info.converged and info.iterations <= 12, info
    ref = direct_solve(v, fixed, np.ones((n, n), bool))
    assert np.abs(x - ref).max() < 1e-4


def test_bad_shapes_and_non_finite_constraints_are_rejected():
    with pytest.raises(BadInput, match="same shape"):
        solve_constrained_poisson(np.zeros((4, 4)), np.zeros((4, 5), bool))
    v = np.zeros((4, 4))
    v[0, 0] = np.inf
    f = np.zeros((4, 4), bool)
    f[0, 0] = True
    with pytest.raises(BadInput, match="finite"):
        solve_constrained_poisson(v, f)
    with pytest.raises(BadInput):
        PoissonHierarchy(np.ones((3, 3), bool), np.ones((3, 4), bool))


def test_free_runs_cover_exactly_the_free_cells():
    rng = np.random.default_rng(0)
    m = rng.random((17, 23)) < 0.6
    runs = free_runs(m)
    back = np.zeros_like(m)
    for r, c0, c1 in runs:
        assert c1 > c0
        back[r, c0:c1] = True
    assert np.array_equal(back, m)


@settings(max_examples=25, deadline=None)
@given(
    rows=st.integers(3, 24),
    cols=st.integers(3, 24),
    seed=st.integers(0, 10_000),
    p_fixed=st.floats(0.02, 0.5),
    p_void=st.floats(0.0, 0.3),
)
def test_any_mask_matches_the_direct_solve(rows, cols, seed, p_fixed, p_void):
    rng = np.random.default_rng(seed)
    valid = rng.random((rows, cols)) >= p_void
    fixed = (rng.random((rows, cols)) < p_fixed) & valid
    fixed[0, 0] = valid[0, 0] = True
    v = rng.normal(size=(rows, cols))
    x, info = solve_constrained_poisson(v, fixed, valid, tol=1e-11, dtype=np.float64, max_iter=400)
    H = PoissonHierarchy(valid, fixed)
    keep = valid & ~H.orphans
    ref = direct_solve(v, fixed, keep)
    np.testing.assert_allclose(x[keep], ref[keep], atol=1e-6)


def test_zero_data_gives_zero_whatever_the_warm_start():
    from smartshapes.waterfalls.poisson import PoissonHierarchy

    valid = np.ones((16, 16), bool)
    fixed = np.zeros((16, 16), bool)
    fixed[0] = fixed[-1] = True
    x = np.zeros((16, 16), np.float32)
    x[5:9, 5:9] = 3.0  # a warm start on free cells, all the data zero
    info = PoissonHierarchy(valid, fixed).solve(x, tol=1e-6)
    assert info.converged and np.abs(x).max() == 0.0
