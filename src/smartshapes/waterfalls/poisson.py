"""Constrained Poisson diffusion on masked grids: a Numba geometric multigrid (thesis 4.2.2.4).

The terrain adaptation of Emilien et al. (after Hnaidi et al. 2010) diffuses *height differences*
(and horizontal displacements) from a set of constrained cells into the rest of the grid. On a
grid of cells this is the discrete problem

    sum_{j in N(i)} (x_j - x_i) = -f_i     for every *free* cell i      (5-point Laplacian)
    x_i = value_i                           for every *fixed* cell i     (Dirichlet)

where ``N(i)`` are the 4-neighbours of ``i`` inside the domain (``valid``: in the grid and not
nodata). Cells outside the domain are never crossed: a free cell next to one has a zero-flux
(Neumann) side there. The operator ``(A x)_i = n_i x_i - sum_j x_j`` (``n_i`` = number of valid
neighbours) is symmetric positive definite on the free cells as long as every connected group of
free cells touches a fixed cell; groups that touch none (pockets behind a nodata wall) are
*orphans*: they keep their initial value.

Solver: multigrid-preconditioned conjugate gradients
----------------------------------------------------
* Every kernel walks **runs** of free cells (row, first column, end column), so its cost is
  proportional to the number of free cells, not to the grid: water interiors and the far field
  beyond the influence distance are fixed and never visited. Arrays carry a one-cell halo of
  zeros so the stencils have no bounds tests.
* Smoother: red-black Gauss-Seidel, parallel over runs (``prange``); red-black before and
  black-red after the coarse correction, so the V-cycle is a symmetric preconditioner.
* Coarse grids by 2x2 aggregation: a coarse cell is free when any child is free. Its operator is
  the Galerkin product ``P^T A P`` of the piecewise-constant prolongation ``P`` (a 5-point stencil
  with variable coefficients: it keeps thin Dirichlet features such as a two-cell riverbank ring
  as extra diagonal weight, where a rediscretised coarse grid would lose them), multiplied by
  :data:`COARSE_SCALE`. Scaling the coarse operator down over-corrects the smooth error modes,
  the classical remedy for the weak piecewise-constant interpolation (Braess 1995, "Towards
  algebraic multigrid for elliptic problems of second order"); 0.6 was the best of 0.5-1.0 on
  river-network masks (1.0: 17 PCG iterations to 1e-6 at 1024^2, 0.6: 9) and keeps the
  stationary V-cycle convergent (factor ~0.55), so the preconditioner stays positive definite.
* Restriction is ``P^T`` (sum of the four children); the coarsest grid (at most
  :data:`COARSEST` cells per side) gets :data:`COARSE_SWEEPS` symmetric Gauss-Seidel sweeps.

The state arrays are float32 by default (the kernels are memory-bound); the stopping test is on
``||b - A x|| / ||b - A x_0||`` where ``x_0`` is zero on the free cells, so a warm start (the
editor's previous solution) stops as soon as it is as good as a cold solve would be.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from smartshapes.errors import BadInput

__all__ = ["PoissonInfo", "PoissonHierarchy", "solve_constrained_poisson", "laplacian_residual", "free_runs", "COARSEST", "COARSE_SCALE"]

#: coarsening stops when both grid sides are at most this many cells
COARSEST = 4
#: symmetric Gauss-Seidel sweeps on the coarsest level
COARSE_SWEEPS = 40
#: factor on the Galerkin coarse operators (over-correction of the piecewise-constant transfer)
COARSE_SCALE = 0.6


#: below this many cells a kernel runs serially (a parallel launch costs more than it saves,
#: and on a loaded two-core machine it waits for a busy core)
PARALLEL_MIN = 1 << 16


class _Dual:
    """A kernel compiled twice, serial and parallel; called with ``work`` = cells touched."""

    def __init__(self, fn, fastmath: bool = True):
        self.ser = nb.njit(cache=True, fastmath=fastmath)(fn)
        self.par = nb.njit(cache=True, parallel=True, fastmath=fastmath)(fn)

    def __call__(self, *args, work: int = PARALLEL_MIN):
        return (self.par if work >= PARALLEL_MIN else self.ser)(*args)


def _count_runs(free):
    rows, cols = free.shape
    counts = np.zeros(rows, dtype=np.int64)
    for r in nb.prange(rows):
        n = 0
        prev = False
        for c in range(cols):
            f = free[r, c] != 0
            if f and not prev:
                n += 1
            prev = f
        counts[r] = n
    return counts


def _fill_runs(free, starts, out, offset):
    rows, cols = free.shape
    for r in nb.prange(rows):
        k = starts[r]
        prev = False
        for c in range(cols):
            f = free[r, c] != 0
            if f and not prev:
                out[k, 0] = r + offset
                out[k, 1] = c + offset
            elif prev and not f:
                out[k, 2] = c + offset
                k += 1
            prev = f
        if prev:
            out[k, 2] = cols + offset


def free_runs(free: np.ndarray, offset: int = 0) -> np.ndarray:
    """Runs of True cells per row: (n, 3) int32 ``(row, c0, c1)`` (``c0 <= c < c1``), row-major.

    ``offset`` is added to every index (1 for arrays with a halo).

    >>> free_runs(np.array([[1, 1, 0, 1], [0, 0, 0, 0], [0, 1, 1, 1]], bool)).tolist()
    [[0, 0, 2], [0, 3, 4], [2, 1, 4]]
    """
    free = np.ascontiguousarray(free)
    if free.dtype != np.uint8:
        free = free.astype(bool).view(np.uint8)
    counts = _count_runs(free, work=free.size // 4)
    starts = np.zeros(counts.size, dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    out = np.empty((int(counts.sum()), 3), dtype=np.int32)
    _fill_runs(free, starts, out, offset, work=free.size // 4)
    return out


# =============================================================================================
# Kernels on haloed arrays; runs hold haloed indices
# =============================================================================================


def _gs_fine(x, b, inv_n, runs, color):
    """Gauss-Seidel half-sweep, constant-coefficient level 0 (x = 0 off the domain)."""
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        c0 = runs[k, 1]
        for c in range(c0 + ((r + c0 + color) & 1), runs[k, 2], 2):
            x[r, c] = (b[r, c] + x[r - 1, c] + x[r + 1, c] + x[r, c - 1] + x[r, c + 1]) * inv_n[r, c]


def _residual_fine(x, b, n, runs, res):
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        for c in range(runs[k, 1], runs[k, 2]):
            res[r, c] = b[r, c] - (n[r, c] * x[r, c] - (x[r - 1, c] + x[r + 1, c] + x[r, c - 1] + x[r, c + 1]))


def _apply_dot(p, n, runs, ap):
    """ap = A p on free cells (p zero on non-free cells); returns p . ap."""
    acc = 0.0
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        s = 0.0
        for c in range(runs[k, 1], runs[k, 2]):
            v = n[r, c] * p[r, c] - (p[r - 1, c] + p[r + 1, c] + p[r, c - 1] + p[r, c + 1])
            ap[r, c] = v
            s += float(p[r, c]) * float(v)
        acc += s
    return acc


def _dot(a, b, runs):
    acc = 0.0
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        s = 0.0
        for c in range(runs[k, 1], runs[k, 2]):
            s += float(a[r, c]) * float(b[r, c])
        acc += s
    return acc


def _step_xr(x, r, p, ap, alpha, runs):
    """x += alpha p, r -= alpha ap; returns r . r."""
    acc = 0.0
    for k in nb.prange(runs.shape[0]):
        i = runs[k, 0]
        s = 0.0
        for c in range(runs[k, 1], runs[k, 2]):
            x[i, c] += alpha * p[i, c]
            v = r[i, c] - alpha * ap[i, c]
            r[i, c] = v
            s += float(v) * float(v)
        acc += s
    return acc


def _xpby(z, beta, p, runs):
    """p = z + beta p on free cells."""
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        for c in range(runs[k, 1], runs[k, 2]):
            p[r, c] = z[r, c] + beta * p[r, c]


def _zero(a, runs):
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        for c in range(runs[k, 1], runs[k, 2]):
            a[r, c] = 0.0


def _gs_var(x, b, invD, wE, wS, runs, color):
    """Gauss-Seidel half-sweep, variable 5-point coefficients (coarse levels)."""
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        c0 = runs[k, 1]
        for c in range(c0 + ((r + c0 + color) & 1), runs[k, 2], 2):
            s = wE[r, c] * x[r, c + 1] + wE[r, c - 1] * x[r, c - 1] + wS[r, c] * x[r + 1, c] + wS[r - 1, c] * x[r - 1, c]
            x[r, c] = (b[r, c] + s) * invD[r, c]


@nb.njit(cache=True, fastmath=True)
def _gs_var_sweeps(x, b, invD, wE, wS, runs, sweeps):
    """Symmetric Gauss-Seidel sweeps (serial) for the small coarsest level."""
    for it in range(2 * sweeps):
        for h in range(2):
            color = h if it < sweeps else 1 - h
            for k in range(runs.shape[0]):
                r = runs[k, 0]
                c0 = runs[k, 1]
                for c in range(c0 + ((r + c0 + color) & 1), runs[k, 2], 2):
                    s = wE[r, c] * x[r, c + 1] + wE[r, c - 1] * x[r, c - 1] + wS[r, c] * x[r + 1, c] + wS[r - 1, c] * x[r - 1, c]
                    x[r, c] = (b[r, c] + s) * invD[r, c]


def _residual_var(x, b, D, wE, wS, runs, res):
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        for c in range(runs[k, 1], runs[k, 2]):
            s = wE[r, c] * x[r, c + 1] + wE[r, c - 1] * x[r, c - 1] + wS[r, c] * x[r + 1, c] + wS[r - 1, c] * x[r - 1, c]
            res[r, c] = b[r, c] - (D[r, c] * x[r, c] - s)


def _restrict(res_f, runs_c, b_c):
    """b_c = P^T res_f: sum of the 2x2 children (haloed indices: children of I are 2I-1, 2I)."""
    for k in nb.prange(runs_c.shape[0]):
        I = runs_c[k, 0]
        for J in range(runs_c[k, 1], runs_c[k, 2]):
            i = 2 * I - 1
            j = 2 * J - 1
            b_c[I, J] = res_f[i, j] + res_f[i, j + 1] + res_f[i + 1, j] + res_f[i + 1, j + 1]


def _prolong(x_f, e_c, runs_f):
    """x_f += P e_c on fine free cells (parent of haloed i is (i + 1) // 2)."""
    for k in nb.prange(runs_f.shape[0]):
        i = runs_f[k, 0]
        I = (i + 1) // 2
        for j in range(runs_f[k, 1], runs_f[k, 2]):
            x_f[i, j] += e_c[I, (j + 1) // 2]


def _fine_operator(valid, free, runs, n, inv_n, D, wE, wS):
    """Level-0 coefficients on the free cells of haloed arrays (halo invalid)."""
    for k in nb.prange(runs.shape[0]):
        r = runs[k, 0]
        for c in range(runs[k, 1], runs[k, 2]):
            m = valid[r - 1, c] + valid[r + 1, c] + valid[r, c - 1] + valid[r, c + 1]
            n[r, c] = m
            inv_n[r, c] = 1.0 / m if m > 0 else 0.0
            D[r, c] = m
            wE[r, c] = 1.0 if free[r, c + 1] else 0.0
            wS[r, c] = 1.0 if free[r + 1, c] else 0.0


def _coarsen(free_f, D_f, wE_f, wS_f, free_c, D_c, invD_c, wE_c, wS_c, scale):
    """2x2 aggregation on haloed arrays: coarse free = any child free; operator scale * P^T A P."""
    Rc, Cc = free_c.shape
    for I in nb.prange(1, Rc - 1):
        for J in range(1, Cc - 1):
            f = 0
            d = 0.0
            e = 0.0
            s = 0.0
            for a in range(2):
                i = 2 * I - 1 + a
                for bb in range(2):
                    j = 2 * J - 1 + bb
                    if free_f[i, j]:
                        f = 1
                        d += D_f[i, j]
                        if bb == 0:
                            d -= 2.0 * wE_f[i, j]  # edge to the sibling on the east: internal
                        else:
                            e += wE_f[i, j]
                        if a == 0:
                            d -= 2.0 * wS_f[i, j]
                        else:
                            s += wS_f[i, j]
            free_c[I, J] = f
            D_c[I, J] = scale * d
            invD_c[I, J] = 1.0 / (scale * d) if (f and d > 0.0) else 0.0
            wE_c[I, J] = scale * e
            wS_c[I, J] = scale * s


@nb.njit(cache=True)
def _flood_from_fixed(free, fixed_valid, runs):
    """Free cells connected through free cells to a fixed valid cell (haloed masks)."""
    R, C = free.shape
    seen = np.zeros((R, C), dtype=np.uint8)
    total = 0
    for k in range(runs.shape[0]):
        total += runs[k, 2] - runs[k, 1]
    stack = np.empty(max(total, 1), dtype=np.int64)
    top = 0
    for k in range(runs.shape[0]):
        r = runs[k, 0]
        for c in range(runs[k, 1], runs[k, 2]):
            if fixed_valid[r - 1, c] or fixed_valid[r + 1, c] or fixed_valid[r, c - 1] or fixed_valid[r, c + 1]:
                seen[r, c] = 1
                stack[top] = r * C + c
                top += 1
    while top > 0:
        top -= 1
        q = stack[top]
        r = q // C
        c = q - r * C
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            rr = r + dr
            cc = c + dc
            if free[rr, cc] and not seen[rr, cc]:
                seen[rr, cc] = 1
                stack[top] = rr * C + cc
                top += 1
    return seen


_count_runs = _Dual(_count_runs)
_fill_runs = _Dual(_fill_runs)
_gs_fine = _Dual(_gs_fine)
_residual_fine = _Dual(_residual_fine)
_apply_dot = _Dual(_apply_dot)
_dot = _Dual(_dot)
_step_xr = _Dual(_step_xr)
_xpby = _Dual(_xpby)
_zero = _Dual(_zero)
_gs_var = _Dual(_gs_var)
_residual_var = _Dual(_residual_var)
_restrict = _Dual(_restrict)
_prolong = _Dual(_prolong)
_fine_operator = _Dual(_fine_operator)
_coarsen = _Dual(_coarsen)


# =============================================================================================
# Hierarchy and solver
# =============================================================================================


@dataclass
class _Level:
    free: np.ndarray  # (R+2, C+2) uint8, haloed
    runs: np.ndarray  # (n, 3) int32, haloed indices
    x: np.ndarray
    b: np.ndarray
    r: np.ndarray
    D: np.ndarray
    invD: np.ndarray
    wE: np.ndarray
    wS: np.ndarray
    work: int = 0


@dataclass
class PoissonInfo:
    """What a solve did.

    ``iterations`` PCG steps, ``residual`` relative residual reached, ``levels`` multigrid levels,
    ``free_cells`` unknowns, ``orphans`` free cells connected to no fixed cell (left as given),
    ``history`` the relative residual after each step.
    """

    iterations: int
    residual: float
    levels: int
    free_cells: int
    converged: bool
    orphans: int = 0
    history: list[float] = field(default_factory=list)


def _pad(a: np.ndarray, dtype) -> np.ndarray:
    out = np.zeros((a.shape[0] + 2, a.shape[1] + 2), dtype=dtype)
    out[1:-1, 1:-1] = a
    return out


class PoissonHierarchy:
    """The multigrid levels of one constrained Poisson problem (masks fixed, values may change).

    Build once per constraint layout, then :meth:`solve` for any Dirichlet values, right-hand
    side and initial guess (the incremental editor re-solves a window with a warm start).

    Parameters
    ----------
    valid : (rows, cols) bool
        Cells in the domain (False: nodata, never crossed).
    fixed : (rows, cols) bool
        Dirichlet cells.
    dtype : numpy float dtype
        Of the state arrays (float32 default).
    """

    def __init__(self, valid: np.ndarray, fixed: np.ndarray, *, dtype=np.float32, coarse_scale: float = COARSE_SCALE):
        valid = np.asarray(valid, dtype=bool)
        fixed = np.asarray(fixed, dtype=bool)
        if valid.ndim != 2 or valid.shape != fixed.shape:
            raise BadInput(f"valid and fixed must be 2D masks of the same shape, got {valid.shape} and {fixed.shape}")
        self.shape = valid.shape
        self.dtype = np.dtype(dtype)
        vp = _pad(valid, np.uint8)
        freep = _pad(valid & ~fixed, np.uint8)
        fixedp = _pad(valid & fixed, np.uint8)
        runs = free_runs(freep)
        reach = _flood_from_fixed(freep, fixedp, runs)
        orphans = freep.astype(bool) & ~reach.astype(bool)
        self.orphans = orphans[1:-1, 1:-1]
        if orphans.any():
            freep = reach
            runs = free_runs(freep)
        self.valid_p = vp
        shape = vp.shape
        n = np.zeros(shape, dtype=self.dtype)
        inv_n = np.zeros(shape, dtype=self.dtype)
        D = np.zeros(shape, dtype=self.dtype)
        wE = np.zeros(shape, dtype=self.dtype)
        wS = np.zeros(shape, dtype=self.dtype)
        nfree = int((runs[:, 2] - runs[:, 1]).sum()) if runs.size else 0
        _fine_operator(vp, freep, runs, n, inv_n, D, wE, wS, work=nfree)
        self.n, self.inv_n = n, inv_n
        self.levels: list[_Level] = [self._level(freep, D, inv_n, wE, wS, runs)]
        rows, cols = self.shape
        while max(rows, cols) > COARSEST and self.levels[-1].runs.shape[0] > 0:
            rows, cols = (rows + 1) // 2, (cols + 1) // 2
            cshape = (rows + 2, cols + 2)
            fc = np.zeros(cshape, dtype=np.uint8)
            Dc, invDc, wEc, wSc = (np.zeros(cshape, dtype=self.dtype) for _ in range(4))
            top = self.levels[-1]
            _coarsen(top.free, top.D, top.wE, top.wS, fc, Dc, invDc, wEc, wSc, coarse_scale, work=rows * cols)
            self.levels.append(self._level(fc, Dc, invDc, wEc, wSc))
        # the level-0 D/wE/wS were only needed to build level 1
        lev0 = self.levels[0]
        lev0.D = lev0.wE = lev0.wS = np.zeros((1, 1), dtype=self.dtype)

    def _level(self, free: np.ndarray, D, invD, wE, wS, runs=None) -> _Level:
        z = lambda: np.zeros(free.shape, dtype=self.dtype)  # noqa: E731
        if runs is None:
            runs = free_runs(free)  # the halo is never free, so haloed indices come out directly
        work = int((runs[:, 2] - runs[:, 1]).sum()) if runs.size else 0
        return _Level(free=free, runs=runs, x=z(), b=z(), r=z(), D=D, invD=invD, wE=wE, wS=wS, work=work)

    @property
    def free_cells(self) -> int:
        """Number of unknowns (free cells reachable from a fixed cell)."""
        runs = self.levels[0].runs
        return int((runs[:, 2] - runs[:, 1]).sum()) if runs.size else 0

    # --- multigrid --------------------------------------------------------------------------
    def _vcycle(self, l: int, b: np.ndarray, x: np.ndarray, nu: int) -> None:
        lev = self.levels[l]
        runs = lev.runs
        w = lev.work
        _zero(x, runs, work=w)
        last = l == len(self.levels) - 1
        if last and l > 0:
            _gs_var_sweeps(x, b, lev.invD, lev.wE, lev.wS, runs, COARSE_SWEEPS)
            return
        sweeps = COARSE_SWEEPS if last else nu
        for color in [0, 1] * sweeps:
            if l == 0:
                _gs_fine(x, b, self.inv_n, runs, color, work=w)
            else:
                _gs_var(x, b, lev.invD, lev.wE, lev.wS, runs, color, work=w)
        if last:
            return
        if l == 0:
            _residual_fine(x, b, self.n, runs, lev.r, work=w)
        else:
            _residual_var(x, b, lev.D, lev.wE, lev.wS, runs, lev.r, work=w)
        nxt = self.levels[l + 1]
        _restrict(lev.r, nxt.runs, nxt.b, work=nxt.work)
        self._vcycle(l + 1, nxt.b, nxt.x, nu)
        _prolong(x, nxt.x, runs, work=w)
        for color in [1, 0] * nu:
            if l == 0:
                _gs_fine(x, b, self.inv_n, runs, color, work=w)
            else:
                _gs_var(x, b, lev.invD, lev.wE, lev.wS, runs, color, work=w)

    # --- PCG ----------------------------------------------------------------------------------
    def solve(self, x: np.ndarray, rhs: np.ndarray | None = None, *, tol: float = 1e-4, max_iter: int = 60, nu: int = 2) -> PoissonInfo:
        """Solve in place.

        Parameters
        ----------
        x : (rows, cols) float array
            In: the Dirichlet values on fixed cells and the initial guess on free cells (cells
            outside ``valid`` are ignored). Out: the solution on free cells (fixed cells, cells
            outside the domain and orphans unchanged).
        rhs : (rows, cols) float array, optional
            Source term ``f`` (default zero: Laplace).
        tol : float
            Relative residual to reach.
        max_iter : int
            Most PCG steps.
        nu : int
            Gauss-Seidel sweeps before and after each coarse correction.

        Returns
        -------
        PoissonInfo
        """
        if x.shape != self.shape:
            raise BadInput(f"x must have shape {self.shape}, got {x.shape}")
        f = self.levels[0]
        runs = f.runs
        w = f.work
        nlev = len(self.levels)
        n_orph = int(self.orphans.sum())
        if runs.shape[0] == 0:
            return PoissonInfo(0, 0.0, nlev, 0, True, n_orph)
        X = np.zeros(self.valid_p.shape, dtype=self.dtype)
        np.copyto(X[1:-1, 1:-1], x, where=self.valid_p[1:-1, 1:-1].view(bool), casting="unsafe")
        B = f.b
        B[...] = 0
        if rhs is not None:
            B[1:-1, 1:-1] = rhs
        r = np.zeros(X.shape, dtype=X.dtype)  # np.zeros is lazily zeroed (calloc); zeros_like is not
        warm = _dot(X, X, runs, work=w) > 0.0
        if warm:  # the tolerance is relative to the residual of a zero guess, not of the warm start
            X0 = X.copy()
            _zero(X0, runs, work=w)
            _residual_fine(X0, B, self.n, runs, r, work=w)
            ref = math.sqrt(_dot(r, r, runs, work=w))
            del X0
        _residual_fine(X, B, self.n, runs, r, work=w)
        rr = _dot(r, r, runs, work=w)
        r0 = math.sqrt(rr)
        if not warm:
            ref = r0
        if ref == 0.0:  # zero data: the solution is zero on the free cells, whatever the warm start
            np.copyto(x, 0, where=f.free[1:-1, 1:-1].view(bool), casting="unsafe")
            return PoissonInfo(0, 0.0, nlev, self.free_cells, True, n_orph, [0.0])
        hist = [r0 / ref if ref > 0 else 0.0]
        if r0 == 0.0 or r0 <= tol * ref:
            return PoissonInfo(0, hist[0], nlev, self.free_cells, True, n_orph, hist)
        z = np.zeros(X.shape, dtype=X.dtype)
        p = np.zeros(X.shape, dtype=X.dtype)
        ap = np.zeros(X.shape, dtype=X.dtype)
        self._vcycle(0, r, z, nu)
        _xpby(z, 0.0, p, runs, work=w)
        rz = _dot(r, z, runs, work=w)
        it = 0
        rel = hist[0]
        while it < max_iter:
            pap = _apply_dot(p, self.n, runs, ap, work=w)
            if not pap > 0:
                break
            alpha = rz / pap
            rr = _step_xr(X, r, p, ap, alpha, runs, work=w)
            it += 1
            rel = math.sqrt(max(rr, 0.0)) / ref
            hist.append(rel)
            if rel <= tol:
                break
            self._vcycle(0, r, z, nu)
            rz_new = _dot(r, z, runs, work=w)
            beta = rz_new / rz
            rz = rz_new
            _xpby(z, beta, p, runs, work=w)
        np.copyto(x, X[1:-1, 1:-1], where=f.free[1:-1, 1:-1].view(bool), casting="unsafe")
        return PoissonInfo(it, rel, nlev, self.free_cells, rel <= tol, n_orph, hist)


def solve_constrained_poisson(
    value: np.ndarray,
    fixed: np.ndarray,
    valid: np.ndarray | None = None,
    *,
    rhs: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    tol: float = 1e-4,
    max_iter: int = 60,
    dtype=np.float32,
) -> tuple[np.ndarray, PoissonInfo]:
    """Harmonic (or Poisson) fill of the free cells of a grid from its fixed cells.

    Parameters
    ----------
    value : (rows, cols) float
        Dirichlet values, read on ``fixed`` cells.
    fixed : (rows, cols) bool
        Constrained cells.
    valid : (rows, cols) bool, optional
        The domain; default: cells where ``value`` is finite, plus the fixed cells.
    rhs : (rows, cols) float, optional
        Source term ``f`` (``sum (x_j - x_i) = -f_i``); default zero (Laplace).
    x0 : (rows, cols) float, optional
        Initial guess on free cells (warm start); default zero.
    tol : float
        Relative residual to reach.

    Returns
    -------
    x : (rows, cols) float64
        ``value`` on fixed cells, the solution on free cells, NaN outside ``valid``; orphan free
        cells (connected to no fixed cell) keep ``x0`` (or 0).
    info : PoissonInfo

    Examples
    --------
    >>> v = np.zeros((5, 9)); fixed = np.zeros((5, 9), bool)
    >>> fixed[:, 0] = fixed[:, -1] = True; v[:, -1] = 8.0
    >>> x, info = solve_constrained_poisson(v, fixed, tol=1e-8)
    >>> np.round(x[2], 3).tolist()   # linear between the two fixed columns
    [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    """
    value = np.asarray(value, dtype=np.float64)
    fixed = np.asarray(fixed, dtype=bool)
    if value.shape != fixed.shape:
        raise BadInput(f"value and fixed must have the same shape, got {value.shape} and {fixed.shape}")
    if valid is None:
        valid = np.isfinite(value) | fixed
    valid = np.asarray(valid, dtype=bool)
    if value.shape != valid.shape:
        raise BadInput(f"value, fixed and valid must have the same shape, got {value.shape}, {fixed.shape}, {valid.shape}")
    fixed = fixed & valid
    if not np.isfinite(value[fixed]).all():
        raise BadInput("fixed cells must have finite values")
    h = PoissonHierarchy(valid, fixed, dtype=dtype)
    x = np.zeros(value.shape, dtype=dtype)
    if x0 is not None:
        x[...] = np.nan_to_num(np.asarray(x0, dtype=np.float64))
    x[fixed] = value[fixed]
    info = h.solve(x, rhs, tol=tol, max_iter=max_iter)
    out = x.astype(np.float64)
    out[fixed] = value[fixed]
    out[~valid] = np.nan
    return out, info


def laplacian_residual(x: np.ndarray, fixed: np.ndarray, valid: np.ndarray, rhs: np.ndarray | None = None) -> np.ndarray:
    """``f_i + sum_j (x_j - x_i)`` on free cells (zero elsewhere): the NumPy reference for tests.

    Returns (rows, cols) float64; a solution of the constrained problem has it ~0 on free cells.
    """
    x = np.where(valid, np.asarray(x, dtype=np.float64), 0.0)
    v = valid.astype(np.float64)
    s = np.zeros_like(x)
    n = np.zeros_like(x)
    s[1:] += x[:-1] * v[:-1]
    n[1:] += v[:-1]
    s[:-1] += x[1:] * v[1:]
    n[:-1] += v[1:]
    s[:, 1:] += x[:, :-1] * v[:, :-1]
    n[:, 1:] += v[:, :-1]
    s[:, :-1] += x[:, 1:] * v[:, 1:]
    n[:, :-1] += v[:, 1:]
    res = s - n * x + (0.0 if rhs is None else np.asarray(rhs, dtype=np.float64))
    res[~valid | fixed] = 0.0
    return res
