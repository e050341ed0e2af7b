"""Exact Euclidean distance transform with nearest-feature indices (Numba, parallel).

Felzenszwalb & Huttenlocher (2012), "Distance transforms of sampled functions": a pass along
columns (nearest feature row per column) then, per row, the lower envelope of the parabolas
``dx^2 (c - q)^2 + f(q)``. Distances are between cell centres in world units, with anisotropic
cells ``(dx, dy)``. About 80 ms for a 2048 x 2048 grid on two busy cores, where
``scipy.ndimage.distance_transform_edt(..., return_indices=True)`` takes about 250 ms.
"""

from __future__ import annotations

import threading

import numba as nb
import numpy as np

__all__ = ["edt", "nearest_within", "nearest_within_sparse", "water_border", "border_cells"]


@nb.njit(cache=True, parallel=True)
def _cols(feature, dy, f, nrow):
    rows, cols = feature.shape
    for c in nb.prange(cols):
        last = -1
        for r in range(rows):
            if feature[r, c]:
                last = r
            nrow[r, c] = last
        nxt = -1
        for r in range(rows - 1, -1, -1):
            if feature[r, c]:
                nxt = r
            best = nrow[r, c]
            if nxt >= 0 and (best < 0 or nxt - r < r - best):
                best = nxt
            nrow[r, c] = best
            if best >= 0:
                d = dy * (r - best)
                f[r, c] = d * d
            else:
                f[r, c] = np.inf


@nb.njit(cache=True, parallel=True)
def _rows(f, nrow, dx, dist2, near_r, near_c):
    rows, cols = f.shape
    dx2 = dx * dx
    for r in nb.prange(rows):
        v = np.empty(cols, dtype=np.int64)
        z = np.empty(cols + 1)
        k = -1
        for q in range(cols):
            fq = f[r, q]
            if not np.isfinite(fq):
                continue
            if k < 0:
                k = 0
                v[0] = q
                z[0] = -np.inf
                z[1] = np.inf
                continue
            while True:
                p = v[k]
                s = ((fq + dx2 * q * q) - (f[r, p] + dx2 * p * p)) / (2.0 * dx2 * (q - p))
                if s <= z[k]:
                    k -= 1
                    if k < 0:
                        break
                else:
                    break
            k += 1
            v[k] = q
            z[k] = -np.inf if k == 0 else s
            z[k + 1] = np.inf
        if k < 0:
            for c in range(cols):
                dist2[r, c] = np.inf
                near_r[r, c] = -1
                near_c[r, c] = -1
            continue
        j = 0
        for c in range(cols):
            while z[j + 1] < c:
                j += 1
            p = v[j]
            d = dx * (c - p)
            dist2[r, c] = np.sqrt(d * d + f[r, p])
            near_r[r, c] = nrow[r, p]
            near_c[r, c] = p


def edt(feature: np.ndarray, cell: tuple[float, float] = (1.0, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from every cell to the nearest ``feature`` cell, and which cell that is.

    Parameters
    ----------
    feature : (rows, cols) bool
    cell : (dx, dy)
        Cell size along columns (east) and rows (north).

    Returns
    -------
    dist : (rows, cols) float64
        Euclidean distance in world units (``inf`` when there is no feature).
    near_r, near_c : (rows, cols) int32
        Row and column of the nearest feature cell (-1 when there is none).

    Examples
    --------
    >>> f = np.zeros((3, 4), bool); f[0, 0] = True
    >>> d, r, c = edt(f, (1.0, 2.0))
    >>> float(d[2, 3]) == float(np.hypot(3, 4)), int(r[2, 3]), int(c[2, 3])
    (True, 0, 0)
    """
    feature = np.ascontiguousarray(feature, dtype=np.bool_)
    rows, cols = feature.shape
    f = np.empty((rows, cols))
    nrow = np.empty((rows, cols), dtype=np.int32)
    _cols(feature, float(cell[1]), f, nrow)
    dist = np.empty((rows, cols))
    near_r = np.empty((rows, cols), dtype=np.int32)
    near_c = np.empty((rows, cols), dtype=np.int32)
    _rows(f, nrow, float(cell[0]), dist, near_r, near_c)
    return dist, near_r, near_c


def water_border(water: np.ndarray) -> np.ndarray:
    """(rows, cols) bool: non-water cells touching a water cell (8-neighbourhood); the grid form of :func:`border_cells`."""
    water = np.asarray(water, dtype=bool)
    out = np.zeros(water.size, dtype=bool)
    out[border_cells(water, np.flatnonzero(water))] = True
    return out.reshape(water.shape)


_SCRATCH = threading.local()


def scratch(name: str, n: int, dtype) -> np.ndarray:
    """An all-zero (n,) work array kept between calls (per thread), which the caller must return all zero.

    On a loaded machine a fresh full-grid array costs more than the sparse work done in it (its
    pages are faulted in and zeroed: 6-15 ms for 32 MB here); a kept one costs nothing.
    """
    pool = getattr(_SCRATCH, "pool", None)
    if pool is None:
        pool = _SCRATCH.pool = {}
    key = (name, np.dtype(dtype).str)
    a = pool.get(key)
    if a is None or a.size < n:
        a = pool[key] = np.zeros(n, dtype=dtype)
    return a[:n]


@nb.njit(cache=True)
def _brushfire_flat(src, allowed, rows, cols, dx, dy, radius, dist, near1):
    """The brushfire of :func:`nearest_within` on flat arrays; ``near1`` is the nearest source + 1
    (0: not reached), so both arrays may start lazily zeroed. Returns the reached cells."""
    n = src.size
    cap = max(4 * n, 1024)
    q = np.empty(cap, dtype=np.int64)
    out = np.empty(cap, dtype=np.int64)
    m = 0
    head = 0
    tail = 0
    for k in range(n):
        p = src[k]
        if near1[p] == 0:
            out[m] = p
            m += 1
        dist[p] = 0.0
        near1[p] = p + 1
        q[tail] = p
        tail += 1
    r2max = radius * radius
    while head < tail:
        p = q[head]
        head += 1
        r = p // cols
        c = p - r * cols
        s = near1[p] - 1
        sr = s // cols
        sc = s - sr * cols
        for dr in range(-1, 2):
            rr = r + dr
            if rr < 0 or rr >= rows:
                continue
            for dc in range(-1, 2):
                cc = c + dc
                if (dr == 0 and dc == 0) or cc < 0 or cc >= cols:
                    continue
                qq = rr * cols + cc
                if not allowed[qq]:
                    continue
                ex = (cc - sc) * dx
                ey = (rr - sr) * dy
                d2 = ex * ex + ey * ey
                if d2 > r2max:
                    continue
                d = np.sqrt(d2)
                first = near1[qq] == 0
                if first or d < dist[qq] - 1e-12:
                    if first:
                        if m == out.size:
                            o2 = np.empty(2 * out.size, dtype=np.int64)
                            o2[:m] = out[:m]
                            out = o2
                        out[m] = qq
                        m += 1
                    dist[qq] = d
                    near1[qq] = s + 1
                    if tail == cap:
                        if head > cap // 2:  # compact
                            q[: tail - head] = q[head:tail]
                            tail -= head
                            head = 0
                        else:
                            q2 = np.empty(2 * cap, dtype=np.int64)
                            q2[:tail] = q[:tail]
                            q = q2
                            cap *= 2
                    q[tail] = qq
                    tail += 1
    return out[:m]


def nearest_within_sparse(
    src: np.ndarray, allowed: np.ndarray, cell: tuple[float, float], radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The brushfire of :func:`nearest_within`, for the reached cells only: its cost is the band's, not the grid's.

    Parameters
    ----------
    src : (k,) int
        Flat indices of the source cells.
    allowed : (rows, cols) bool
    cell, radius
        As :func:`nearest_within`.

    Returns
    -------
    cells : (m,) int64
        Flat indices of the reached cells (sources included), in the order they were reached.
    dist : (m,) float64
        Their distance to the nearest source.
    near : (m,) int64
        Flat index of that source.
    """
    rows, cols = allowed.shape
    n = rows * cols
    dist = scratch("dist", n, np.float64)
    near1 = scratch("near1", n, np.int64)
    cells = _brushfire_flat(
        np.asarray(src, dtype=np.int64),
        np.ascontiguousarray(allowed, dtype=np.bool_).reshape(-1),
        rows,
        cols,
        float(cell[0]),
        float(cell[1]),
        float(radius),
        dist,
        near1,
    )
    out = cells, dist[cells], near1[cells] - 1
    near1[cells] = 0  # the scratch goes back all zero
    return out


@nb.njit(cache=True)
def _border_flat(water, wi, rows, cols, mark):
    out = np.empty(max(8 * wi.size, 1), dtype=np.int64)
    m = 0
    for k in range(wi.size):
        p = wi[k]
        r = p // cols
        c = p - r * cols
        for dr in range(-1, 2):
            rr = r + dr
            if rr < 0 or rr >= rows:
                continue
            for dc in range(-1, 2):
                cc = c + dc
                if cc < 0 or cc >= cols:
                    continue
                qq = rr * cols + cc
                if not water[qq] and not mark[qq]:
                    mark[qq] = 1
                    out[m] = qq
                    m += 1
    return out[:m]


def border_cells(water: np.ndarray, wi: np.ndarray) -> np.ndarray:
    """Flat indices of the non-water cells touching (8-neighbours) the water cells ``wi``."""
    rows, cols = water.shape
    mark = scratch("mark", rows * cols, np.uint8)
    out = _border_flat(np.ascontiguousarray(water, dtype=np.bool_).reshape(-1), np.asarray(wi, dtype=np.int64), rows, cols, mark)
    mark[out] = 0
    return out


def nearest_within(sources: np.ndarray, allowed: np.ndarray, cell: tuple[float, float], radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance to, and flat index of, the nearest source cell, for cells within ``radius`` only.

    A brushfire from the sources over ``allowed`` cells (8-neighbours), each cell keeping the
    nearest source seen by its neighbours (Danielsson 1980): exact except in rare configurations
    where it overestimates by a small fraction of a cell, and its cost is proportional to the
    cells it reaches, not to the grid (the influence band of a river network is a few percent
    of a 2048 x 2048 terrain).

    Parameters
    ----------
    sources : (rows, cols) bool
    allowed : (rows, cols) bool
        Cells the fire may enter (sources are always reached).
    cell : (dx, dy)
    radius : float
        Largest distance computed (world units).

    Returns
    -------
    dist : (rows, cols) float64, ``inf`` where not reached
    near : (rows, cols) int64 flat index of the nearest source, -1 where not reached
    """
    sources = np.asarray(sources, dtype=bool)
    cells, d, nr = nearest_within_sparse(np.flatnonzero(sources), allowed, cell, radius)
    dist = np.full(sources.size, np.inf)
    near = np.full(sources.size, -1, dtype=np.int64)
    dist[cells] = d
    near[cells] = nr
    return dist.reshape(sources.shape), near.reshape(sources.shape)
