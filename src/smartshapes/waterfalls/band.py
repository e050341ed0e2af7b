"""The constrained Poisson problem of :mod:`~smartshapes.waterfalls.poisson` on a narrow band of unknowns.

The terrain adaptation's unknowns are the cells between the riverbanks and the influence
distance (``params.influence_cells``, 8 cells): a band a few percent of a 2048 x 2048 grid,
never more than about ``2 * influence`` cells across, with Dirichlet cells on both of its sides.
Its discrete Laplacian is then well conditioned whatever the grid's size (the slowest error mode
spans the band's width, not the grid's), and conjugate gradients on the band's cells alone,
gathered into flat arrays, converge in a few dozen steps with a Jacobi preconditioner. That
costs a pass over the band per step, where the multigrid hierarchy of
:class:`~smartshapes.waterfalls.poisson.PoissonHierarchy` pays for full-grid levels and masks.

Same system and the same conventions as :class:`~smartshapes.waterfalls.poisson.PoissonHierarchy`:
``(A x)_i = n_i x_i - sum_j x_j`` over the 4-neighbours ``j`` in the domain (``valid``), fixed
neighbours on the right-hand side; free cells connected to no fixed cell (orphans) keep their
initial value; the stopping test is ``||b - A x|| <= tol ||b - A x_0||`` with ``x_0`` zero on
the free cells (a warm start stops as soon as it is as good as a cold solve would be).
:func:`solve_band` reports ``converged=False`` when ``max_iter`` steps were not enough (a wide
free region): the caller then finishes with the multigrid, warm-started from this result.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from smartshapes.waterfalls.distance import scratch
from smartshapes.waterfalls.poisson import PoissonInfo

__all__ = ["solve_band"]


@nb.njit(cache=True)
def _system(free_idx, valid, pos, x, rows, cols):
    """Neighbour table (n, 4) of band positions (-1: none or fixed), degrees, fixed sums, anchors."""
    n = free_idx.size
    nbr = np.full((n, 4), -1, dtype=np.int64)
    deg = np.zeros(n)
    b = np.zeros(n)
    anchored = np.zeros(n, dtype=np.uint8)
    for k in range(n):
        q = free_idx[k]
        r = q // cols
        c = q - r * cols
        for j in range(4):
            if j == 0:
                if r == 0:
                    continue
                qq = q - cols
            elif j == 1:
                if r == rows - 1:
                    continue
                qq = q + cols
            elif j == 2:
                if c == 0:
                    continue
                qq = q - 1
            else:
                if c == cols - 1:
                    continue
                qq = q + 1
            if not valid[qq]:
                continue
            deg[k] += 1.0
            p = pos[qq]
            if p > 0:
                nbr[k, j] = p - 1
            else:
                b[k] += x[qq]
                anchored[k] = 1
    return nbr, deg, b, anchored


@nb.njit(cache=True)
def _reach(nbr, anchored):
    """1 for band cells connected through band cells to a fixed cell, 0 for orphans."""
    n = anchored.size
    seen = np.zeros(n, dtype=np.uint8)
    stack = np.empty(n, dtype=np.int64)
    top = 0
    for k in range(n):
        if anchored[k]:
            seen[k] = 1
            stack[top] = k
            top += 1
    while top > 0:
        top -= 1
        k = stack[top]
        for j in range(4):
            m = nbr[k, j]
            if m >= 0 and not seen[m]:
                seen[m] = 1
                stack[top] = m
                top += 1
    return seen


@nb.njit(cache=True)
def _pcg(nbr, deg, b, active, x, tol, max_iter, hist):
    """Jacobi-preconditioned CG on the active band cells, in place; returns (steps, relative residual)."""
    n = b.size
    r = np.zeros(n)
    z = np.zeros(n)
    p = np.zeros(n)
    ap = np.zeros(n)
    ref = 0.0
    for k in range(n):
        if active[k]:
            ref += b[k] * b[k]
    ref = math.sqrt(ref)
    if ref == 0.0:
        for k in range(n):
            if active[k]:
                x[k] = 0.0
        hist[0] = 0.0
        return 0, 0.0
    rr = 0.0
    rz = 0.0
    for k in range(n):
        if not active[k]:
            continue
        s = deg[k] * x[k]
        for j in range(4):
            m = nbr[k, j]
            if m >= 0:
                s -= x[m]
        r[k] = b[k] - s
        z[k] = r[k] / deg[k]
        p[k] = z[k]
        rr += r[k] * r[k]
        rz += r[k] * z[k]
    rel = math.sqrt(rr) / ref
    hist[0] = rel
    it = 0
    while rel > tol and it < max_iter:
        pap = 0.0
        for k in range(n):
            if not active[k]:
                continue
            s = deg[k] * p[k]
            for j in range(4):
                m = nbr[k, j]
                if m >= 0:
                    s -= p[m]
            ap[k] = s
            pap += p[k] * s
        if not pap > 0.0:
            break
        alpha = rz / pap
        rr = 0.0
        rz_new = 0.0
        for k in range(n):
            if not active[k]:
                continue
            x[k] += alpha * p[k]
            r[k] -= alpha * ap[k]
            z[k] = r[k] / deg[k]
            rr += r[k] * r[k]
            rz_new += r[k] * z[k]
        it += 1
        rel = math.sqrt(rr) / ref
        hist[it] = rel
        beta = rz_new / rz
        rz = rz_new
        for k in range(n):
            if active[k]:
                p[k] = z[k] + beta * p[k]
    return it, rel


def solve_band(valid: np.ndarray, free_idx: np.ndarray, x: np.ndarray, *, tol: float = 1e-4, max_iter: int = 400) -> PoissonInfo:
    """Solve the constrained Laplace problem on the band of free cells, in place.

    Parameters
    ----------
    valid : (rows, cols) bool
        The domain (False: nodata, never crossed).
    free_idx : (n,) int
        Flat indices of the free cells (unknowns), all valid; every other valid cell is fixed.
    x : (rows, cols) float array, C-contiguous
        In: the Dirichlet values on fixed cells and the initial guess on the free cells. Out: the
        solution on the free cells (everything else unchanged; orphans keep their guess).
    tol : float
        Relative residual to reach (see the module docstring).
    max_iter : int
        Most CG steps.

    Returns
    -------
    PoissonInfo
        ``levels`` is 1 (no hierarchy); ``converged`` False when ``max_iter`` steps did not reach
        ``tol``.
    """
    rows, cols = valid.shape
    free_idx = np.asarray(free_idx, dtype=np.int64)
    n = free_idx.size
    if n == 0:
        return PoissonInfo(0, 0.0, 1, 0, True, 0, [0.0])
    xf = x.reshape(-1)
    pos = scratch("band_pos", rows * cols, np.int64)
    pos[free_idx] = np.arange(1, n + 1)
    nbr, deg, b, anchored = _system(free_idx, np.ascontiguousarray(valid).reshape(-1), pos, xf, rows, cols)
    pos[free_idx] = 0
    active = _reach(nbr, anchored)
    xb = xf[free_idx].astype(np.float64)
    hist = np.zeros(max_iter + 1)
    it, rel = _pcg(nbr, deg, b, active, xb, float(tol), int(max_iter), hist)
    xf[free_idx] = xb
    n_active = int(active.sum())
    return PoissonInfo(int(it), float(rel), 1, n_active, bool(rel <= tol), n - n_active, hist[: it + 1].tolist())
