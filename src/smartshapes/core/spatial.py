"""Neighbour search shared by every tool: a static k-d tree and a dynamic uniform grid.

Who needs what:

* Worldbrush's Metropolis-Hastings synthesis (thesis 3.3.2.1, Algorithm 2) adds or removes one
  typed point per step and evaluates the acceptance ratio (Eq. 3.4) from the points within the
  correlation functions' largest radius: it needs O(1) insertion/deletion and O(neighbours) radius
  queries, from inside a numba loop -> :class:`UniformGrid` and its ``grid_*`` kernels.
* Flocks move every boid every frame -> :meth:`UniformGrid.move_many` then queries.
* Static sets (mesh vertices, border points, forests once planted) -> :class:`KDTreeIndex`.

Both classes implement :class:`NeighbourIndex` and give *identical* answers on the same points:

* a point ``p`` is within ``r`` of ``q`` iff ``sum_a (p_a - q_a)**2 <= r*r`` (closed ball), the
  squared distance summed axis by axis in order, in float64 -- both indices apply exactly this
  test, so boundary cases do not depend on the data structure;
* radius results list ids in increasing order;
* k-nearest results are ordered by (distance, id): ties are broken by the smaller id; missing
  neighbours (fewer than ``k`` points) are padded with distance ``inf`` and id ``-1``.

Grid design (chosen and documented here, as the foundation issue asks):

* ``bounds=None`` (default): an **unbounded hashed grid**. Integer cell coordinates are hashed into a
  power-of-two bucket table (about two buckets per point of capacity); blocks of 4x4 (2D) or 4x4x4
  (3D) cells hash together to consecutive buckets, so a query's cells share cache lines. No cell
  keys are stored: two cells that share a bucket share its list, and a query visiting a cell only
  accepts the points whose own cell is that cell (recomputed from their coordinates; skipped when
  the query's cells provably have distinct buckets), so collisions cost a few extra comparisons,
  never a wrong or duplicated answer (spatial hashing after Teschner et al. 2003).
* ``bounds=(lo, hi)``: a **dense bounded grid**, one bucket per cell; points outside the bounds are
  clamped into the edge cells (distances stay exact, only the cost of those cells grows). As fast
  or slightly faster than hashing (1.0-1.3x on the MH benchmark, ``bench/core_spatial.py``) and
  the natural choice for Worldbrush zones, which are bounded.
* Each bucket heads a doubly linked list (``nxt``/``prv`` per point), so insert, remove and move are
  O(1). Ids are stable: removing a point never renumbers others; freed ids are reused, the most
  recently freed first. Ids live in a permutation ``perm`` whose first ``n_live`` entries are the
  live ids and whose tail is the free list (``slot`` is its inverse), which also gives O(1) uniform
  sampling of a live point (``g.perm[randint(n_live)]``) for MH deaths.
* Capacity doubles on demand from Python; jitted code cannot reallocate, so it calls
  :meth:`UniformGrid.reserve` first (``grid_insert`` returns -1 when full).
* Queries whose cell range would hold more cells than there are live points (a huge radius, a
  nearly empty grid) scan the live points instead, so a query never costs more than O(n).

Calling the kernels from your own numba code::

    grid = UniformGrid(r_max, dim=2, bounds=((0, 0), (1, 1)))
    grid.reserve(100_000)
    g = grid.arrays()            # GridArrays namedtuple, valid until the grid grows

    @numba.njit
    def mh_steps(g, ...):
        out = np.empty(256, np.int64)
        m = grid_query_radius(g, q, r, out)   # ids of the points within r of q
        i = grid_insert(g, q)                 # O(1), -1 if full
        grid_remove(g, j)                     # O(1)

    mh_steps(g, ...)
    len(grid)                     # the Python object sees every change (shared arrays)

Per-point data of your own (element types, orientations) goes in arrays of length
:attr:`UniformGrid.capacity` indexed by id. The kernels compile on their first call (about 20 s
for all of them on a fresh machine; ``cache=True``, so later processes load them from
``__pycache__`` in about a second); importing this module compiles nothing. They are not
thread-safe for writes.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numba
import numpy as np

from smartshapes.errors import BadInput

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

__all__ = [
    "box_pairs",
    "NeighbourIndex",
    "KDTreeIndex",
    "UniformGrid",
    "GridArrays",
    "grid_insert",
    "grid_remove",
    "grid_move",
    "grid_query_radius",
    "grid_count_radius",
    "grid_query_knn",
]

# --------------------------------------------------------------------------------------------
# Input validation (shared by both indices)
# --------------------------------------------------------------------------------------------


def _as_points(x, dim: int | None, what: str) -> np.ndarray:
    """``x`` as a C-contiguous (n, dim) float64 array of finite points, else BadInput.

    A single point of shape (dim,) is accepted as one row when ``dim`` is known.
    """
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise BadInput(f"{what}: cannot be read as an array of point coordinates ({e})") from None
    if dim is not None and a.ndim == 1 and a.shape[0] == dim:
        a = a[None, :]
    if a.ndim != 2 or (dim is not None and a.shape[1] != dim):
        want = f"(n, {dim}) array of {dim}D points" if dim is not None else "(n, d) array of points"
        raise BadInput(f"{what}: expected an {want}, got an array of shape {a.shape}")
    if a.size:
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            raise BadInput(
                f"{what}: {int(bad.sum())} point(s) have NaN or infinite coordinates "
                f"(first at row {first}: {a[first].tolist()}); drop or fix them before indexing"
            )
    return np.ascontiguousarray(a)


def _as_radius(r, q: int) -> np.ndarray:
    """Radius ``r`` (scalar, or one per query) as a (q,) float64 array, finite and >= 0."""
    try:
        a = np.asarray(r, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadInput(f"radius r must be a number or one number per query point, got {r!r}") from None
    if a.ndim == 0:
        a = np.full(q, float(a))
        scalar = True
    elif a.shape == (q,):
        scalar = False
    else:
        raise BadInput(f"radius r must be a scalar or have one value per query point ({q}), got shape {a.shape}")
    bad = ~(np.isfinite(a) & (a >= 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        where = "" if scalar else f" (query {i})"
        raise BadInput(f"radius r must be finite and >= 0, got {a[i]}{where}")
    return np.ascontiguousarray(a)


def _as_k(k) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise BadInput(f"k (number of nearest neighbours) must be an integer >= 1, got {k!r}")
    return int(k)


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances between broadcast point arrays (..., d), summed axis by axis in order.

    This is the exact closed-ball predicate both indices share (the grid kernels sum the same way).
    """
    d = a[..., 0] - b[..., 0]
    s = d * d
    for ax in range(1, a.shape[-1]):
        d = a[..., ax] - b[..., ax]
        s = s + d * d
    return s


def _empty_csr(q: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(q + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)


# --------------------------------------------------------------------------------------------
# The interface
# --------------------------------------------------------------------------------------------


@runtime_checkable
class NeighbourIndex(Protocol):
    """What every neighbour index answers; :class:`KDTreeIndex` and :class:`UniformGrid` agree exactly.

    Query points are (q, d) float arrays (a single (d,) point counts as q = 1); radii are a scalar
    or a (q,) array, in the points' units; ids index :attr:`points`.
    """

    @property
    def dim(self) -> int:
        """Dimension d of the points."""
        ...

    @property
    def points(self) -> np.ndarray:
        """(m, d) read-only array with ``points[id]`` the coordinates of point ``id`` (dead ids: NaN)."""
        ...

    def __len__(self) -> int: ...

    def ids(self) -> np.ndarray:
        """(n,) int64 live ids in increasing order."""
        ...

    def query_radius(self, points, r) -> list[np.ndarray]:
        """For each query point, the (m_i,) int64 ids within distance ``r``, increasing."""
        ...

    def query_radius_csr(self, points, r) -> tuple[np.ndarray, np.ndarray]:
        """The same as ``(offsets (q+1,), ids (offsets[-1],))``: query i's ids are ``ids[offsets[i]:offsets[i+1]]``."""
        ...

    def query_knn(self, points, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(distances (q, k) float64, ids (q, k) int64), ordered by (distance, id); padding inf / -1."""
        ...

    def count_radius(self, points, r) -> np.ndarray:
        """(q,) int64 number of points within distance ``r`` of each query point."""
        ...

    def pairs_within(self, r: float) -> np.ndarray:
        """(p, 2) int64 unique pairs ``i < j`` of indexed points at distance <= r, sorted by (i, j)."""
        ...


class _IndexBase:
    """Shared front-end: list-of-arrays from the CSR form."""

    dim: int

    def query_radius(self, points, r) -> list[np.ndarray]:
        """For each query point, the (m_i,) int64 ids within distance ``r`` (closed ball), increasing.

        Parameters
        ----------
        points : (q, d) float array, or a single (d,) point
        r : float or (q,) float array, >= 0, same units as the points

        Returns
        -------
        list of q int64 arrays
        """
        offsets, idx = self.query_radius_csr(points, r)  # type: ignore[attr-defined]  # every index class defines it
        if len(offsets) == 1:
            return []
        return np.split(idx, offsets[1:-1])


# --------------------------------------------------------------------------------------------
# Static index over scipy's cKDTree
# --------------------------------------------------------------------------------------------

_R_LO = 1.0 - 1e-9  # shells around r that certainly contain every rounding-ambiguous point
_R_HI = 1.0 + 1e-9


def _workers(q: int) -> int:
    return -1 if q >= 4096 else 1  # threads only pay off on big batches


class KDTreeIndex(_IndexBase):
    """A static neighbour index over ``scipy.spatial.cKDTree``; ids are row numbers of ``points``.

    scipy finds candidates in a slightly widened ball; the exact closed-ball test of this module
    then decides, so answers match :class:`UniformGrid` bit for bit.

    Parameters
    ----------
    points : (n, d) float array
        Finite coordinates (any d >= 1). Copied; the index never changes afterwards.
    leafsize : int
        cKDTree leaf size.

    Examples
    --------
    >>> idx = KDTreeIndex([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]])
    >>> [a.tolist() for a in idx.query_radius([[0.0, 0.0]], 1.0)]
    [[0, 1]]
    >>> idx.query_knn([[2.9, 0.0]], 2)[1].tolist()
    [[2, 1]]
    """

    def __init__(self, points, *, leafsize: int = 16):
        p = _as_points(points, None, "KDTreeIndex points").copy()
        if p.shape[1] < 1:
            raise BadInput("KDTreeIndex points: need at least one coordinate per point, got shape (n, 0)")
        p.flags.writeable = False
        self._p = p
        self.dim = p.shape[1]
        from scipy.spatial import cKDTree  # here: importing scipy.spatial costs ~0.3-0.7 s, and the grid users never need it

        self._tree = cKDTree(p, leafsize=leafsize) if len(p) else None

    def __repr__(self) -> str:
        return f"KDTreeIndex(n={len(self)}, dim={self.dim})"

    @property
    def points(self) -> np.ndarray:
        """(n, d) read-only coordinates; ``points[id]``."""
        return self._p

    @property
    def tree(self) -> cKDTree | None:
        """The underlying cKDTree (None when empty)."""
        return self._tree

    def __len__(self) -> int:
        return len(self._p)

    def ids(self) -> np.ndarray:
        """(n,) int64 ids 0..n-1."""
        return np.arange(len(self._p), dtype=np.int64)

    def query_radius_csr(self, points, r) -> tuple[np.ndarray, np.ndarray]:
        """Ids within ``r`` of each query point as CSR ``(offsets (q+1,), ids)``; ids increase per query."""
        Q = _as_points(points, self.dim, "query points")
        q = len(Q)
        R = _as_radius(r, q)
        if q == 0 or self._tree is None:
            return _empty_csr(q)
        if np.all(R == R[0]):
            # one radius: a dual-tree join is vectorised in C (no per-query Python lists)
            from scipy.spatial import cKDTree

            m = cKDTree(Q).sparse_distance_matrix(self._tree, R[0] * _R_HI, output_type="ndarray")
            qi, pj = m["i"].astype(np.int64), m["j"].astype(np.int64)
        else:
            lists = self._tree.query_ball_point(Q, R * _R_HI, workers=_workers(q))
            lens = np.fromiter((len(a) for a in lists), dtype=np.int64, count=q)
            qi = np.repeat(np.arange(q, dtype=np.int64), lens)
            pj = np.fromiter((j for a in lists for j in a), dtype=np.int64, count=int(lens.sum()))
        keep = _sqdist(Q[qi], self._p[pj]) <= R[qi] * R[qi]
        qi, pj = qi[keep], pj[keep]
        order = np.lexsort((pj, qi))
        offsets = np.zeros(q + 1, dtype=np.int64)
        np.cumsum(np.bincount(qi, minlength=q), out=offsets[1:])
        return offsets, pj[order]

    def count_radius(self, points, r) -> np.ndarray:
        """(q,) int64 number of points within ``r`` (closed ball) of each query point."""
        Q = _as_points(points, self.dim, "query points")
        q = len(Q)
        R = _as_radius(r, q)
        if q == 0 or self._tree is None:
            return np.zeros(q, dtype=np.int64)
        w = _workers(q)
        lo = np.asarray(self._tree.query_ball_point(Q, R * _R_LO, return_length=True, workers=w), dtype=np.int64)
        hi = np.asarray(self._tree.query_ball_point(Q, R * _R_HI, return_length=True, workers=w), dtype=np.int64)
        out = lo.copy()
        amb = np.flatnonzero(lo != hi)  # a point sits within rounding of the sphere: decide exactly
        if len(amb):
            off, _ = self.query_radius_csr(Q[amb], R[amb])
            out[amb] = np.diff(off)
        return out

    def query_knn(self, points, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest points of each query point, ordered by (distance, id).

        Returns
        -------
        distances : (q, k) float64, Euclidean; ``inf`` where fewer than k points exist
        ids : (q, k) int64; ``-1`` where fewer than k points exist
        """
        Q = _as_points(points, self.dim, "query points")
        k = _as_k(k)
        q, n = len(Q), len(self._p)
        dist = np.full((q, k), np.inf)
        ids = np.full((q, k), -1, dtype=np.int64)
        kk = min(k, n)
        if q == 0 or kk == 0:
            return dist, ids
        w = _workers(q)
        _, j = self._tree.query(Q, k=kk, workers=w)  # type: ignore[union-attr]  # not None: n > 0 here
        j = np.asarray(j, dtype=np.int64).reshape(q, kk)
        d2 = _sqdist(Q[:, None, :], self._p[j])
        # ties at the k-th distance (or a rounding difference with scipy) may leave out a point
        # the canonical (distance, id) order wants: widen those rows until all candidates are in
        kth = np.sqrt(d2.max(axis=1))
        cnt = np.asarray(self._tree.query_ball_point(Q, kth * _R_HI, return_length=True, workers=w), dtype=np.int64)  # type: ignore[union-attr]  # not None: n > 0 here
        rows = np.flatnonzero(cnt > kk)
        order = np.lexsort((j, d2), axis=1)
        j = np.take_along_axis(j, order, axis=1)
        d2 = np.take_along_axis(d2, order, axis=1)
        if len(rows):
            kw = int(cnt[rows].max())
            _, jw = self._tree.query(Q[rows], k=kw, workers=_workers(len(rows)))  # type: ignore[union-attr]  # not None: n > 0 here
            jw = np.asarray(jw, dtype=np.int64).reshape(len(rows), kw)
            d2w = _sqdist(Q[rows][:, None, :], self._p[jw])
            ow = np.lexsort((jw, d2w), axis=1)[:, :kk]
            j[rows] = np.take_along_axis(jw, ow, axis=1)
            d2[rows] = np.take_along_axis(d2w, ow, axis=1)
        dist[:, :kk] = np.sqrt(d2)
        ids[:, :kk] = j
        return dist, ids

    def pairs_within(self, r: float) -> np.ndarray:
        """(p, 2) int64 unique pairs ``i < j`` with distance <= r, sorted by (i, j)."""
        R = _as_radius(r, 1)
        if self._tree is None:
            return np.zeros((0, 2), dtype=np.int64)
        pr = np.asarray(self._tree.query_pairs(R[0] * _R_HI, output_type="ndarray"), dtype=np.int64).reshape(-1, 2)
        pr = pr[_sqdist(self._p[pr[:, 0]], self._p[pr[:, 1]]) <= R[0] * R[0]]
        return np.ascontiguousarray(pr[np.lexsort((pr[:, 1], pr[:, 0]))])


# --------------------------------------------------------------------------------------------
# Dynamic uniform grid: flat arrays + numba kernels
# --------------------------------------------------------------------------------------------

GridArrays = namedtuple("GridArrays", ["pos", "nxt", "prv", "bkt", "head", "perm", "slot", "state", "geom", "origin", "lim", "mode"])
GridArrays.__doc__ = """The flat arrays of a :class:`UniformGrid`, as the ``grid_*`` numba kernels take them.

pos : (capacity, d) float64   coordinates by id (NaN for free ids)
nxt, prv : (capacity,) int64  doubly linked list of the points of one bucket (-1 ends)
bkt : (capacity,) int64       bucket of each live id, -1 for free ids
head : (n_buckets,) int64     first id of each bucket, -1 if empty
perm : (capacity,) int64      ``perm[:n_live]`` live ids (any order), ``perm[n_live:]`` free ids
slot : (capacity,) int64      inverse permutation: ``perm[slot[i]] == i``; id i is live iff slot[i] < n_live
state : (3,) int64            [n_live, id_bound (every id ever used is < it), candidates examined]
geom : (2,) float64           [cell_size, 1 / cell_size]
origin : (3,) float64         world coordinates of cell (0, 0, 0) (unused axes 0)
lim : (3, 3) int64            rows: lowest cell, highest cell, dense stride, per axis (unused axes 0)
mode : (4,) int64             [1 dense / 0 hashed, block mask, block shift, buckets per block] (hashed)
"""

_HASH_CELL_LIMIT = 2**40  # hashed mode: cell coordinates clamped to +-2**40 (int64-safe hashing)
_MAX_DENSE_CELLS = 2**24
_H0 = np.int64(-7046029254386353131)  # 0x9E3779B97F4A7C15 as int64
_H1 = np.int64(-4658895280553007687)  # 0xBF58476D1CE4E5B9
_H2 = np.int64(-7723592293110705685)  # 0x94D049BB133111EB
_H3 = np.int64(-4417276706812531889)  # 0xC2B2AE3D27D4EB4F
_BLOCK_SHIFT = {1: 4, 2: 2, 3: 2}  # hashed mode: blocks of 16, 4x4, 4x4x4 cells stay contiguous

# The kernels read the grid's scalars once per call into a namedtuple of plain numbers: pulling
# arrays out of GridArrays inside a loop costs reference counting on every access.
_Params = namedtuple(
    "_Params", ["dim", "o0", "o1", "o2", "ih", "lo0", "lo1", "lo2", "hi0", "hi1", "hi2", "s0", "s1", "s2", "dense", "mask", "shift", "entries"]
)


@numba.njit(cache=True)
def _params(g):
    o, lim, m = g.origin, g.lim, g.mode
    return _Params(
        g.pos.shape[1], o[0], o[1], o[2], g.geom[1],
        lim[0, 0], lim[0, 1], lim[0, 2], lim[1, 0], lim[1, 1], lim[1, 2], lim[2, 0], lim[2, 1], lim[2, 2],
        m[0] == 1, m[1], m[2], m[3],
    )  # fmt: skip


@numba.njit(cache=True)
def _cell(x, o, ih, lo, hi):
    """Integer cell coordinate of coordinate x, clamped to [lo, hi]."""
    c = np.floor((x - o) * ih)
    if c >= lo:  # NaN compares False: goes to lo, never to an undefined cast
        if c <= hi:
            return np.int64(c)
        return hi
    return lo


@numba.njit(cache=True)
def _cells_of(P, p):
    c0 = _cell(p[0], P.o0, P.ih, P.lo0, P.hi0)
    c1 = _cell(p[1], P.o1, P.ih, P.lo1, P.hi1) if P.dim > 1 else np.int64(0)
    c2 = _cell(p[2], P.o2, P.ih, P.lo2, P.hi2) if P.dim > 2 else np.int64(0)
    return c0, c1, c2


@numba.njit(cache=True)
def _in_cell(P, pos, i, c0, c1, c2):
    """Whether point i lies in cell (c0, c1, c2) (hashed buckets are shared by several cells)."""
    if _cell(pos[i, 0], P.o0, P.ih, P.lo0, P.hi0) != c0:
        return False
    if P.dim > 1 and _cell(pos[i, 1], P.o1, P.ih, P.lo1, P.hi1) != c1:
        return False
    if P.dim > 2 and _cell(pos[i, 2], P.o2, P.ih, P.lo2, P.hi2) != c2:
        return False
    return True


@numba.njit(cache=True)
def _block_hash(P, b0, b1, b2):
    """Hashed mode: slot of block (b0, b1, b2) (multiply-xorshift mix; int64 arithmetic wraps)."""
    h = (b0 * _H0) ^ (b1 * _H1) ^ (b2 * _H2)
    h ^= h >> 31
    h *= _H3
    h ^= h >> 29
    return h & P.mask


@numba.njit(cache=True)
def _bucket(P, c0, c1, c2):
    if P.dense:
        return (c0 - P.lo0) * P.s0 + (c1 - P.lo1) * P.s1 + (c2 - P.lo2) * P.s2
    # hashed: a block of side 2**shift cells maps to `entries` consecutive buckets, so the few
    # cells a query visits share cache lines
    sh = P.shift
    m = (np.int64(1) << sh) - 1
    blk = _block_hash(P, c0 >> sh, c1 >> sh, c2 >> sh)
    return blk * P.entries + (c0 & m) + ((c1 & m) << sh) + ((c2 & m) << (2 * sh))


@numba.njit(cache=True)
def _buckets_distinct(P, lo0, hi0, lo1, hi1, lo2, hi2):
    """Whether the cells of a (hashed) query range all have distinct buckets (<= 8 blocks checked).

    Then no point can be met twice and the per-point own-cell test can be skipped: a point of an
    out-of-range cell that shares a visited bucket is farther than r, and the distance test drops it.
    """
    sh = P.shift
    w = np.int64(1) << sh
    if hi0 - lo0 < w and hi1 - lo1 < w and hi2 - lo2 < w:
        return True  # at most `w` consecutive cells per axis: distinct offsets inside a block
    b0, b1, b2 = lo0 >> sh, lo1 >> sh, lo2 >> sh
    n0, n1, n2 = (hi0 >> sh) - b0 + 1, (hi1 >> sh) - b1 + 1, (hi2 >> sh) - b2 + 1
    total = n0 * n1 * n2
    if total > 8:
        return False
    for t in range(total):
        ht = _block_hash(P, b0 + t // (n1 * n2), b1 + (t // n2) % n1, b2 + t % n2)
        for u in range(t + 1, total):
            if ht == _block_hash(P, b0 + u // (n1 * n2), b1 + (u // n2) % n1, b2 + u % n2):
                return False
    return True


@numba.njit(cache=True)
def _d2(pos, i, q):
    s = 0.0
    for a in range(pos.shape[1]):
        d = pos[i, a] - q[a]
        s += d * d
    return s


@numba.njit(cache=True)
def _link(g, i, b):
    h = g.head[b]
    g.nxt[i] = h
    g.prv[i] = -1
    if h >= 0:
        g.prv[h] = i
    g.head[b] = i
    g.bkt[i] = b


@numba.njit(cache=True)
def _unlink(g, i):
    n = g.nxt[i]
    p = g.prv[i]
    if p >= 0:
        g.nxt[p] = n
    else:
        g.head[g.bkt[i]] = n
    if n >= 0:
        g.prv[n] = p
    g.bkt[i] = -1


@numba.njit(cache=True)
def _is_live(g, i):
    return 0 <= i < g.perm.shape[0] and g.slot[i] < g.state[0]


@numba.njit(cache=True)
def grid_insert(g, p):
    """Insert point p ((d,) float64) in O(1); returns its new id, or -1 if the grid is full.

    The id is the most recently freed one, else the lowest never used. Call
    ``UniformGrid.reserve(n)`` from Python beforehand so jitted loops never hit a full grid.
    """
    n = g.state[0]
    if n >= g.perm.shape[0]:
        return np.int64(-1)
    i = g.perm[n]
    g.state[0] = n + 1
    if i >= g.state[1]:
        g.state[1] = i + 1
    for a in range(g.pos.shape[1]):
        g.pos[i, a] = p[a]
    P = _params(g)
    c0, c1, c2 = _cells_of(P, p)
    _link(g, i, _bucket(P, c0, c1, c2))
    return i


@numba.njit(cache=True)
def grid_remove(g, i):
    """Remove live id i in O(1); returns False (and changes nothing) if i is not live."""
    if not _is_live(g, i):
        return False
    _unlink(g, i)
    g.pos[i, :] = np.nan
    n = g.state[0]
    s = g.slot[i]
    last = n - 1
    j = g.perm[last]  # swap i with the last live id: i becomes the first free id
    g.perm[s] = j
    g.slot[j] = s
    g.perm[last] = i
    g.slot[i] = last
    g.state[0] = last
    return True


@numba.njit(cache=True)
def grid_move(g, i, p):
    """Move live id i to p ((d,) float64) in O(1), keeping its id; False if i is not live."""
    if not _is_live(g, i):
        return False
    for a in range(g.pos.shape[1]):
        g.pos[i, a] = p[a]
    P = _params(g)
    c0, c1, c2 = _cells_of(P, p)
    b = _bucket(P, c0, c1, c2)
    if b != g.bkt[i]:
        _unlink(g, i)
        _link(g, i, b)
    return True


@numba.njit(cache=True)
def _range(x, r, o, ih, lo, hi):
    # widened by a rounding margin so a point on the sphere is never in an unvisited cell
    eps = 1e-12 * (abs(x) + abs(o) + r)
    return _cell(x - r - eps, o, ih, lo, hi), _cell(x + r + eps, o, ih, lo, hi)


@numba.njit(cache=True)
def grid_query_radius(g, q, r, out):
    """Ids of the live points within r of q (closed ball, ``sum (p-q)**2 <= r*r``), in no set order.

    Writes the first ``min(count, len(out))`` ids into ``out`` ((m,) int64) and returns ``count``,
    the total number found: if it exceeds ``len(out)`` the answer is truncated (grow, retry).
    Costs O(points in the cells covering the ball), or O(n) if that many cells would be more.
    """
    P = _params(g)
    pos, nxt, head, perm = g.pos, g.nxt, g.head, g.perm
    r2 = r * r
    nl = g.state[0]
    lo0, hi0 = _range(q[0], r, P.o0, P.ih, P.lo0, P.hi0)
    lo1, hi1 = _range(q[1], r, P.o1, P.ih, P.lo1, P.hi1) if P.dim > 1 else (np.int64(0), np.int64(0))
    lo2, hi2 = _range(q[2], r, P.o2, P.ih, P.lo2, P.hi2) if P.dim > 2 else (np.int64(0), np.int64(0))
    ncells = (float(hi0) - lo0 + 1.0) * (float(hi1) - lo1 + 1.0) * (float(hi2) - lo2 + 1.0)
    cap = out.shape[0]
    m = 0
    seen = 0
    if ncells > nl + 8:  # scanning every live point is cheaper than visiting the cells
        for s in range(nl):
            i = perm[s]
            if _d2(pos, i, q) <= r2:
                if m < cap:
                    out[m] = i
                m += 1
        seen = nl
    else:
        trust = P.dense or _buckets_distinct(P, lo0, hi0, lo1, hi1, lo2, hi2)
        for c0 in range(lo0, hi0 + 1):
            for c1 in range(lo1, hi1 + 1):
                for c2 in range(lo2, hi2 + 1):
                    i = head[_bucket(P, c0, c1, c2)]
                    while i >= 0:
                        seen += 1
                        if (trust or _in_cell(P, pos, i, c0, c1, c2)) and _d2(pos, i, q) <= r2:
                            if m < cap:
                                out[m] = i
                            m += 1
                        i = nxt[i]
    g.state[2] += seen
    return m


@numba.njit(cache=True)
def grid_count_radius(g, q, r):
    """Number of live points within r of q (closed ball), without listing them."""
    return grid_query_radius(g, q, r, np.empty(0, dtype=np.int64))


@numba.njit(cache=True)
def _offer(bd, bi, nf, d2, i):
    """Insert candidate (d2, i) into the (d2, id)-sorted buffers of size k holding nf entries."""
    k = bd.shape[0]
    if nf < k:
        at = nf
        nf += 1
    else:
        if d2 > bd[k - 1] or (d2 == bd[k - 1] and i > bi[k - 1]):
            return nf
        at = k - 1
    while at > 0 and (bd[at - 1] > d2 or (bd[at - 1] == d2 and bi[at - 1] > i)):
        bd[at] = bd[at - 1]
        bi[at] = bi[at - 1]
        at -= 1
    bd[at] = d2
    bi[at] = i
    return nf


@numba.njit(cache=True)
def _visit_cell(P, pos, nxt, head, q, c0, c1, c2, bd, bi, nf):
    i = head[_bucket(P, c0, c1, c2)]
    seen = 0
    while i >= 0:
        seen += 1
        if P.dense or _in_cell(P, pos, i, c0, c1, c2):
            nf = _offer(bd, bi, nf, _d2(pos, i, q), i)
        i = nxt[i]
    return nf, seen


@numba.njit(cache=True)
def _face_distance(x, c, rho, o, h, lo, hi):
    """Distance from coordinate x to the nearer open face, along one axis, of cells c-rho..c+rho."""
    d = np.inf
    if c - rho > lo:
        d = x - (o + (c - rho) * h)
    if c + rho < hi:
        d = min(d, o + (c + rho + 1) * h - x)
    return d


@numba.njit(cache=True)
def grid_query_knn(g, q, out_d2, out_ids):
    """The k = len(out_ids) nearest live points of q, by ring search over cells.

    Fills ``out_d2`` ((k,) float64 squared distances) and ``out_ids`` ((k,) int64) in (distance,
    id) order, padding with inf / -1; returns the number found, min(k, n_live). Rings of cells at
    Chebyshev distance 0, 1, 2, ... are visited until the k-th distance is below the distance to
    every unvisited cell; a scan of all live points takes over when it would visit fewer points.
    """
    k = out_ids.shape[0]
    nl = g.state[0]
    out_d2[:] = np.inf
    out_ids[:] = -1
    if k == 0 or nl == 0:
        return 0
    P = _params(g)
    pos, nxt, head, perm = g.pos, g.nxt, g.head, g.perm
    dim = P.dim
    h = g.geom[0]
    c0, c1, c2 = _cells_of(P, q)
    lo0, hi0, lo1, hi1, lo2, hi2 = P.lo0, P.hi0, P.lo1, P.hi1, P.lo2, P.hi2
    rmax = max(max(c0 - lo0, hi0 - c0), max(max(c1 - lo1, hi1 - c1), max(c2 - lo2, hi2 - c2)))
    scale = abs(q[0]) + abs(P.o0)
    if dim > 1:
        scale = max(scale, abs(q[1]) + abs(P.o1))
    if dim > 2:
        scale = max(scale, abs(q[2]) + abs(P.o2))
    budget = 2.0 * nl + 27.0
    nf = 0
    seen = 0
    done = 0.0
    rho = 0
    brute = k >= nl
    while not brute:
        ring = (2.0 * rho + 1.0) ** dim - ((2.0 * rho - 1.0) ** dim if rho > 0 else 0.0)
        if done + ring > budget:
            brute = True
            break
        done += ring
        for i0 in range(max(c0 - rho, lo0), min(c0 + rho, hi0) + 1):
            for i1 in range(max(c1 - rho, lo1), min(c1 + rho, hi1) + 1):
                if rho > 0 and abs(i0 - c0) < rho and abs(i1 - c1) < rho:
                    if dim == 3:  # inside the shell in (i0, i1): only the two end cells along axis 2
                        if c2 - rho >= lo2:
                            nf, s = _visit_cell(P, pos, nxt, head, q, i0, i1, c2 - rho, out_d2, out_ids, nf)
                            seen += s
                        if c2 + rho <= hi2:
                            nf, s = _visit_cell(P, pos, nxt, head, q, i0, i1, c2 + rho, out_d2, out_ids, nf)
                            seen += s
                    continue
                for i2 in range(max(c2 - rho, lo2), min(c2 + rho, hi2) + 1):
                    nf, s = _visit_cell(P, pos, nxt, head, q, i0, i1, i2, out_d2, out_ids, nf)
                    seen += s
        if rho >= rmax:
            break  # every cell visited
        if nf == k:
            # unvisited points lie beyond a face of the visited cube of cells (faces at the grid's
            # cell limits hide nothing: points beyond are clamped into visited cells), so their
            # distance is at least q's distance to the nearest open face (minus rounding)
            bound = _face_distance(q[0], c0, rho, P.o0, h, lo0, hi0)
            if dim > 1:
                bound = min(bound, _face_distance(q[1], c1, rho, P.o1, h, lo1, hi1))
            if dim > 2:
                bound = min(bound, _face_distance(q[2], c2, rho, P.o2, h, lo2, hi2))
            bound -= 1e-12 * (scale + (rho + 1.0) * h)
            if bound > 0.0 and out_d2[k - 1] < bound * bound:
                break
        rho += 1
    if brute:
        out_d2[:] = np.inf
        out_ids[:] = -1
        nf = 0
        for s in range(nl):
            i = perm[s]
            nf = _offer(out_d2, out_ids, nf, _d2(pos, i, q), i)
        seen += nl
    g.state[2] += seen
    return nf


@numba.njit(cache=True)
def _sort_segment(a, lo, hi):
    if hi - lo <= 32:
        for t in range(lo + 1, hi):
            v = a[t]
            u = t - 1
            while u >= lo and a[u] > v:
                a[u + 1] = a[u]
                u -= 1
            a[u + 1] = v
    else:
        a[lo:hi] = np.sort(a[lo:hi])


@numba.njit(cache=True)
def _grid_radius_csr(g, Q, R):
    nq = Q.shape[0]
    offsets = np.zeros(nq + 1, dtype=np.int64)
    buf = np.empty(max(64, 8 * nq), dtype=np.int64)
    m = 0
    for j in range(nq):
        while True:
            cnt = grid_query_radius(g, Q[j], R[j], buf[m:])
            if m + cnt <= buf.shape[0]:
                break
            nb = np.empty(max(2 * buf.shape[0], m + cnt), dtype=np.int64)
            nb[:m] = buf[:m]
            buf = nb
        _sort_segment(buf, m, m + cnt)
        m += cnt
        offsets[j + 1] = m
    return offsets, buf[:m].copy()


@numba.njit(cache=True)
def _grid_count(g, Q, R):
    out = np.empty(Q.shape[0], dtype=np.int64)
    empty = np.empty(0, dtype=np.int64)
    for j in range(Q.shape[0]):
        out[j] = grid_query_radius(g, Q[j], R[j], empty)
    return out


@numba.njit(cache=True)
def _grid_knn(g, Q, k):
    nq = Q.shape[0]
    d2 = np.empty((nq, k), dtype=np.float64)
    ids = np.empty((nq, k), dtype=np.int64)
    for j in range(nq):
        grid_query_knn(g, Q[j], d2[j], ids[j])
    return d2, ids


@numba.njit(cache=True)
def _grid_pairs(g, r):
    nl = g.state[0]
    pos, perm = g.pos, g.perm
    tmp = np.empty(64, dtype=np.int64)
    out = np.empty((max(64, 4 * nl), 2), dtype=np.int64)
    m = 0
    for s in range(nl):
        i = perm[s]
        while True:
            cnt = grid_query_radius(g, pos[i], r, tmp)
            if cnt <= tmp.shape[0]:
                break
            tmp = np.empty(2 * cnt, dtype=np.int64)
        for t in range(cnt):
            j = tmp[t]
            if j > i:
                if m == out.shape[0]:
                    nb = np.empty((2 * m, 2), dtype=np.int64)
                    nb[:m] = out[:m]
                    out = nb
                out[m, 0] = i
                out[m, 1] = j
                m += 1
    return out[:m].copy()


@numba.njit(cache=True)
def _grid_insert_many(g, P, ids):
    for t in range(P.shape[0]):
        ids[t] = grid_insert(g, P[t])


@numba.njit(cache=True)
def _grid_remove_many(g, ids):
    for t in range(ids.shape[0]):
        grid_remove(g, ids[t])


@numba.njit(cache=True)
def _grid_move_many(g, ids, P):
    for t in range(ids.shape[0]):
        grid_move(g, ids[t], P[t])


@numba.njit(cache=True)
def _grid_relink(g):
    g.head[:] = -1
    P = _params(g)
    for s in range(g.state[0]):
        i = g.perm[s]
        c0, c1, c2 = _cells_of(P, g.pos[i])
        _link(g, i, _bucket(P, c0, c1, c2))


def _parse_bounds(bounds, dim: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        b = np.asarray(bounds, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadInput(f"UniformGrid bounds: cannot read {bounds!r} as numbers") from None
    if b.shape == (2, dim):
        lo, hi = b[0], b[1]
    elif b.shape == (2 * dim,):
        lo, hi = b[0::2], b[1::2]
    else:
        raise BadInput(
            f"UniformGrid bounds: expected (lo, hi) of shape (2, {dim}) or a flat extent "
            f"(xmin, xmax, ymin, ymax{', zmin, zmax' if dim == 3 else ''}), got shape {b.shape}"
        )
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or np.any(hi < lo):
        raise BadInput(f"UniformGrid bounds: need finite lo <= hi on every axis, got lo={lo.tolist()} hi={hi.tolist()}")
    return lo.copy(), hi.copy()


class UniformGrid(_IndexBase):
    """A dynamic uniform-grid neighbour index with stable ids and O(1) insert / remove / move.

    Parameters
    ----------
    cell_size : float
        Cell edge length (> 0), in the points' units. Best near the usual query radius (for MH
        synthesis: the correlation functions' largest radius).
    dim : {1, 2, 3}
        Dimension of the points.
    bounds : None, (2, d) array ``(lo, hi)``, or flat ``(xmin, xmax, ymin, ymax[, zmin, zmax])``
        None: unbounded space (hashed cells). Given: a dense grid covering the box; points outside
        are clamped into the edge cells (answers stay exact).
    capacity : int
        Initial number of id slots; doubles when exceeded (from Python; see :meth:`reserve`).

    Notes
    -----
    See the module docstring for the layout and for calling ``grid_*`` kernels from numba code
    on :meth:`arrays`. Dead ids read NaN in :attr:`points`.

    Examples
    --------
    >>> grid = UniformGrid(0.5, dim=2)
    >>> a, b = grid.insert([0.0, 0.0]), grid.insert([0.3, 0.0])
    >>> grid.remove(a)
    >>> [x.tolist() for x in grid.query_radius([[0.0, 0.0]], 0.4)]
    [[1]]
    """

    def __init__(self, cell_size: float, dim: int = 2, *, bounds=None, capacity: int = 1024):
        try:
            h = float(cell_size)
        except (TypeError, ValueError):
            raise BadInput(f"UniformGrid cell_size must be a positive number, got {cell_size!r}") from None
        if not (math.isfinite(h) and h > 0):
            raise BadInput(f"UniformGrid cell_size must be finite and > 0, got {cell_size!r}")
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim not in (1, 2, 3):
            raise BadInput(f"UniformGrid dim must be 1, 2 or 3, got {dim!r}")
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise BadInput(f"UniformGrid capacity must be an integer >= 1, got {capacity!r}")
        self.dim = int(dim)
        self._h = h
        origin = np.zeros(3)
        lim = np.zeros((3, 3), dtype=np.int64)
        if bounds is None:
            self._bounds = None
            lim[0, : self.dim] = -_HASH_CELL_LIMIT
            lim[1, : self.dim] = _HASH_CELL_LIMIT
            self._dense_cells = 0
        else:
            lo, hi = _parse_bounds(bounds, self.dim)
            self._bounds = (lo, hi)
            ncell = np.maximum(1, np.ceil((hi - lo) / h)).astype(np.int64)
            total = float(np.prod(ncell.astype(np.float64)))
            if total > _MAX_DENSE_CELLS:
                raise BadInput(
                    f"UniformGrid: bounds {lo.tolist()}..{hi.tolist()} with cell_size {h} need {total:.3g} cells "
                    f"(limit {_MAX_DENSE_CELLS}); use a larger cell_size or bounds=None (hashed, unbounded)"
                )
            origin[: self.dim] = lo
            lim[1, : self.dim] = ncell - 1
            stride = 1
            for a in range(self.dim - 1, -1, -1):
                lim[2, a] = stride
                stride *= int(ncell[a])
            self._dense_cells = int(total)
        self._origin = origin
        self._lim = lim
        self._g = self._allocate(int(capacity), None)

    # --- storage -----------------------------------------------------------------------------
    def _allocate(self, cap: int, old: GridArrays | None) -> GridArrays:
        if self._bounds is None:
            shift = _BLOCK_SHIFT[self.dim]
            entries = 1 << (shift * self.dim)
            blocks = 8
            while blocks * entries < 2 * cap:  # about two buckets per id slot
                blocks *= 2
            nb = blocks * entries
            mode = np.array([0, blocks - 1, shift, entries], dtype=np.int64)
        else:
            nb = self._dense_cells
            mode = np.array([1, 0, 0, 1], dtype=np.int64)
        pos = np.full((cap, self.dim), np.nan)
        perm = np.arange(cap, dtype=np.int64)
        state = np.zeros(3, dtype=np.int64)
        if old is not None:
            oc = old.perm.shape[0]
            nl = int(old.state[0])
            pos[:oc] = old.pos
            # live ids, then the old free ids (reused first), then the new ones
            perm[:oc] = old.perm
            state[:] = old.state
        slot = np.empty(cap, dtype=np.int64)
        slot[perm] = np.arange(cap, dtype=np.int64)
        g = GridArrays(
            pos=pos,
            nxt=np.full(cap, -1, dtype=np.int64),
            prv=np.full(cap, -1, dtype=np.int64),
            bkt=np.full(cap, -1, dtype=np.int64),
            head=np.full(nb, -1, dtype=np.int64),
            perm=perm,
            slot=slot,
            state=state,
            geom=np.array([self._h, 1.0 / self._h]),
            origin=self._origin,
            lim=self._lim,
            mode=mode,
        )
        if old is not None and nl:
            _grid_relink(g)
        return g

    def reserve(self, n: int) -> None:
        """Make room for ``n`` more points without reallocating (capacity doubles as needed).

        Call before handing :meth:`arrays` to jitted code that inserts; it invalidates earlier
        :meth:`arrays` tuples when it grows.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise BadInput(f"reserve(n): n must be an integer >= 0, got {n!r}")
        need = len(self) + int(n)
        cap = self.capacity
        if need <= cap:
            return
        while cap < need:
            cap *= 2
        self._g = self._allocate(cap, self._g)

    def arrays(self) -> GridArrays:
        """The :class:`GridArrays` the ``grid_*`` kernels take (shared, not copied).

        Valid until the grid grows (:meth:`reserve`, or an insert beyond :attr:`capacity`).
        """
        return self._g

    # --- properties --------------------------------------------------------------------------
    def __repr__(self) -> str:
        kind = "hashed" if self._bounds is None else "dense"
        return f"UniformGrid(n={len(self)}, dim={self.dim}, cell_size={self._h}, {kind}, capacity={self.capacity})"

    def __len__(self) -> int:
        return int(self._g.state[0])

    @property
    def cell_size(self) -> float:
        """Cell edge length."""
        return self._h

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lo (d,), hi (d,)) of a dense grid, or None for the unbounded hashed grid."""
        return None if self._bounds is None else (self._bounds[0].copy(), self._bounds[1].copy())

    @property
    def capacity(self) -> int:
        """Number of id slots currently allocated."""
        return int(self._g.perm.shape[0])

    @property
    def points(self) -> np.ndarray:
        """(id_bound, d) read-only view: ``points[id]`` for every id ever issued; NaN rows are free ids."""
        v = self._g.pos[: int(self._g.state[1])]
        v.flags.writeable = False
        return v

    def ids(self) -> np.ndarray:
        """(n,) int64 live ids, increasing."""
        return np.sort(self._g.perm[: len(self)])

    def is_live(self, ids) -> np.ndarray:
        """Boolean array, shape of ``ids``: whether each id is a live point."""
        a = np.asarray(ids)
        if a.dtype.kind not in "iu":
            raise BadInput(f"ids must be integers, got dtype {a.dtype}")
        a = a.astype(np.int64)
        ok = (a >= 0) & (a < self.capacity)
        out = np.zeros(a.shape, dtype=bool)
        out[ok] = self._g.slot[a[ok]] < len(self)
        return out

    # --- mutation ----------------------------------------------------------------------------
    def _check_id(self, i, what: str) -> int:
        if isinstance(i, (int, np.integer)) and not isinstance(i, bool):
            i = int(i)
            if 0 <= i < self.capacity and self._g.slot[i] < self._g.state[0]:
                return i
        a = self._check_ids(i, what)
        if a.size != 1:
            raise BadInput(f"{what}: expected one id, got {a.size}; use {what}_many")
        return int(a[0])

    def _check_ids(self, ids, what: str) -> np.ndarray:
        a = np.asarray(ids)
        if a.ndim > 1 or (a.size and a.dtype.kind not in "iu"):
            raise BadInput(f"{what}: ids must be an integer or a 1D integer array, got {ids!r:.80}")
        a = np.ascontiguousarray(a.reshape(-1).astype(np.int64))
        dead = ~self.is_live(a)
        if dead.any():
            raise BadInput(f"{what}: id {int(a[dead][0])} is not a live point of this grid (removed or never inserted)")
        return a

    def insert(self, p) -> int:
        """Insert one point ((d,) float) in O(1); returns its id (stable until it is removed)."""
        P = _as_points(p, self.dim, "insert point")
        if len(P) != 1:
            raise BadInput(f"insert point: expected one {self.dim}D point, got {len(P)}; use insert_many")
        self.reserve(1)
        return int(grid_insert(self._g, P[0]))

    def insert_many(self, points) -> np.ndarray:
        """Insert (n, d) points; returns their (n,) int64 ids."""
        P = _as_points(points, self.dim, "insert_many points")
        self.reserve(len(P))
        ids = np.empty(len(P), dtype=np.int64)
        if len(P):
            _grid_insert_many(self._g, P, ids)
        return ids

    @classmethod
    def from_points(cls, points, cell_size: float, *, bounds=None) -> UniformGrid:
        """A grid holding ``points`` (n, d) with ids 0..n-1 (the row numbers, as in :class:`KDTreeIndex`)."""
        P = _as_points(points, None, "UniformGrid points")
        if P.shape[1] not in (1, 2, 3):
            raise BadInput(f"UniformGrid points: dimension must be 1, 2 or 3, got shape {P.shape}")
        grid = cls(cell_size, P.shape[1], bounds=bounds, capacity=max(1, len(P)))
        grid.insert_many(P)
        return grid

    def remove(self, i) -> None:
        """Remove live id ``i`` in O(1); other ids are unchanged, ``i`` may be reissued later."""
        grid_remove(self._g, self._check_id(i, "remove"))

    def remove_many(self, ids) -> None:
        """Remove distinct live ids."""
        a = self._check_ids(ids, "remove_many")
        if len(np.unique(a)) != len(a):
            raise BadInput("remove_many: ids contain duplicates; each id can be removed once")
        _grid_remove_many(self._g, a)

    def move(self, i, p) -> None:
        """Move live id ``i`` to ``p`` ((d,) float) in O(1); the id is kept."""
        j = self._check_id(i, "move")
        P = _as_points(p, self.dim, "move point")
        if len(P) != 1:
            raise BadInput(f"move point: expected one {self.dim}D point, got {len(P)}")
        grid_move(self._g, j, P[0])

    def move_many(self, ids, points) -> None:
        """Move live ids (m,) to points (m, d) (e.g. every boid, each frame)."""
        a = self._check_ids(ids, "move_many")
        P = _as_points(points, self.dim, "move_many points")
        if len(P) != len(a):
            raise BadInput(f"move_many: {len(a)} ids but {len(P)} points")
        _grid_move_many(self._g, a, P)

    # --- queries -----------------------------------------------------------------------------
    def query_radius_csr(self, points, r) -> tuple[np.ndarray, np.ndarray]:
        """Ids within ``r`` of each query point as CSR ``(offsets (q+1,), ids)``; ids increase per query."""
        Q = _as_points(points, self.dim, "query points")
        R = _as_radius(r, len(Q))
        if len(Q) == 0:
            return _empty_csr(0)
        return _grid_radius_csr(self._g, Q, R)

    def count_radius(self, points, r) -> np.ndarray:
        """(q,) int64 number of live points within ``r`` (closed ball) of each query point."""
        Q = _as_points(points, self.dim, "query points")
        R = _as_radius(r, len(Q))
        if len(Q) == 0:
            return np.zeros(0, dtype=np.int64)
        return _grid_count(self._g, Q, R)

    def query_knn(self, points, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest live points of each query point, ordered by (distance, id).

        Returns
        -------
        distances : (q, k) float64, Euclidean; ``inf`` where fewer than k points exist
        ids : (q, k) int64; ``-1`` where fewer than k points exist
        """
        Q = _as_points(points, self.dim, "query points")
        k = _as_k(k)
        if len(Q) == 0:
            return np.zeros((0, k)), np.zeros((0, k), dtype=np.int64)
        d2, ids = _grid_knn(self._g, Q, k)
        return np.sqrt(d2), ids

    def pairs_within(self, r: float) -> np.ndarray:
        """(p, 2) int64 unique pairs ``i < j`` of live ids at distance <= r, sorted by (i, j)."""
        R = _as_radius(r, 1)
        if len(self) == 0:
            return np.zeros((0, 2), dtype=np.int64)
        pr = _grid_pairs(self._g, R[0])
        return np.ascontiguousarray(pr[np.lexsort((pr[:, 1], pr[:, 0]))])


def _no_pairs() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)


def box_pairs(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(a, b)``, ``a < b``, of overlapping axis-aligned boxes ``[lo, hi]`` (each (m, 3), any unit).

    Returns two (k,) int64 arrays, each pair once, ``a`` increasing within a cell (no global order).

    A uniform grid: every box is entered in each cell it covers (cell size: 1.5 median box
    extents, enlarged if that makes more than 16 entries per box); two boxes are paired by the
    cell holding the low corner of their overlap, so each pair comes out once without a sort.
    """
    m = len(lo)
    if m < 2:
        return _no_pairs()
    ext = (hi - lo).max(axis=1)
    h = 1.5 * float(np.median(ext))  # cells a little larger than most boxes
    if not h > 0:
        h = float(ext.max()) if ext.max() > 0 else 1.0
    for _ in range(8):
        c0 = np.floor(lo / h).astype(np.int64)
        n3 = np.floor(hi / h).astype(np.int64) - c0 + 1
        cnt = n3[:, 0] * n3[:, 1] * n3[:, 2]
        total = int(cnt.sum())
        if total <= 16 * m:
            break
        h *= (total / (8.0 * m)) ** (1.0 / 3.0)
    owner = np.repeat(np.arange(m), cnt)
    local = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    e3 = n3[owner]
    q = local // e3[:, 2]
    cell = c0[owner]
    cell[:, 0] += q // e3[:, 1]
    cell[:, 1] += q % e3[:, 1]
    cell[:, 2] += local % e3[:, 2]
    base = cell.min(axis=0)
    span = cell.max(axis=0) - base + 1
    key = ((cell[:, 0] - base[0]) * span[1] + (cell[:, 1] - base[1])) * span[2] + (cell[:, 2] - base[2])
    order = np.argsort(key, kind="stable")  # stable: owners stay increasing inside a cell
    key = key[order]
    first = np.r_[True, key[1:] != key[:-1]]
    starts = np.flatnonzero(first)
    glen = np.diff(np.r_[starts, total])
    busy = np.repeat(glen > 1, glen)  # only cells holding two boxes or more make pairs
    if not busy.any():
        return _no_pairs()
    order = order[busy]
    glen = glen[glen > 1]
    gend = np.repeat(np.cumsum(glen), glen)
    p = np.arange(len(order))
    counts = gend - p - 1
    tot = int(counts.sum())
    I = np.repeat(p, counts)
    J = I + 1 + (np.arange(tot) - np.repeat(np.cumsum(counts) - counts, counts))
    oi = order[I]
    a, b = owner[oi], owner[order[J]]
    once = np.ones(len(a), dtype=bool)
    for k in range(3):  # columns one by one: much faster than reductions over (m, 3) arrays
        ck = c0[:, k]
        once &= cell[oi, k] == np.maximum(ck[a], ck[b])
    a, b = a[once], b[once]
    ov = np.ones(len(a), dtype=bool)
    for k in range(3):
        lk, hk = lo[:, k], hi[:, k]
        ov &= (lk[a] <= hk[b]) & (lk[b] <= hk[a])
    return a[ov], b[ov]
