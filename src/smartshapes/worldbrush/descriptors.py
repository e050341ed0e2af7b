"""Distribution descriptors of a zone (thesis 3.3.1.2, Fig. 3.17): PCF, GCF and MCF histograms.

* **PCF** (pair correlation function) of a type against itself or against a lower type: the
  normalised histogram of pair distances. Two estimators:

  - :func:`pcf_histogram`, the form the synthesis uses: counts of pair distances in bins of
    width ``w`` (distances are normalised by the bin width, ``bin = floor(d / w)``, as in
    Öztireli & Gross 2012), each pair weighted by the translation edge correction, divided by
    the count a Poisson pattern of the same intensities would give. Bins are closed on the left
    (``k w <= d < (k+1) w``), which pins down what happens to the tied distances of rounded
    coordinates (spatstat#170).
  - :func:`pcf_kernel`, spatstat's conventions (``pcf.ppp`` / ``pcfcross``): Epanechnikov kernel
    of half-width ``h = stoyan / sqrt(lambda)`` (Stoyan's rule, sd ``h / sqrt(5)``), translation or
    Ripley isotropic edge correction, divisor ``r``. The kernel is summed exactly over the pairs
    (no ``density()`` binning), so it equals the ``g_*_direct`` columns of the reference files to
    rounding, and spatstat's own binned columns within their binning error.

* **GCF** (graph correlation function): the likelihood ratio of the distance from an element to
  the nearest graph of a type, elements against uniform locations of the zone.
* **MCF** (map correlation function): the likelihood ratio of a map value at the elements
  against uniform locations of the zone.

Every histogram is a ``values`` array with the counts it came from (``counts``) and the counts
expected from uniform random elements (``expected``), from which :func:`significance` scores a
descriptor against the constant-1 reference (thesis 3.3.5.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from smartshapes.errors import BadInput

__all__ = [
    "PCF",
    "GCF",
    "MCF",
    "pcf_kernel",
    "pcf_histogram",
    "gcf_histogram",
    "shift_dispersion",
    "mcf_histogram",
    "segment_distances",
    "distance_field",
    "isotropic_set_covariance",
    "significance",
    "stoyan_bandwidth",
    "default_bins",
]

#: spatstat's cap on edge-correction weights (``spatstat.options("maxedgewt")``)
MAX_EDGE_WEIGHT = 100.0


def _as_xy(points, what: str) -> np.ndarray:
    P = np.asarray(points, dtype=np.float64)
    if P.size == 0:
        return np.zeros((0, 2))
    if P.ndim != 2 or P.shape[1] != 2:
        raise BadInput(f"{what}: expected an (n, 2) array of points, got shape {P.shape}")
    if not np.isfinite(P).all():
        raise BadInput(f"{what}: points must be finite")
    return np.ascontiguousarray(P)


def _as_window(window) -> tuple[float, float, float, float]:
    from smartshapes.worldbrush.world import as_extent

    return as_extent(window, "window")


def stoyan_bandwidth(n: int, area: float, stoyan: float = 0.15) -> float:
    """Kernel half-width ``h = stoyan / sqrt(n / area)`` (the Epanechnikov sd is ``h / sqrt(5)``)."""
    if n <= 0 or area <= 0:
        raise BadInput(f"Stoyan's bandwidth needs a positive count and area, got n={n}, area={area}")
    return stoyan / math.sqrt(n / area)


# =============================================================================================
# Kernel estimator (spatstat conventions)
# =============================================================================================


def _ripley_weights(xc: np.ndarray, yc: np.ndarray, d: np.ndarray, window) -> np.ndarray:
    """Ripley's isotropic edge-correction weight of circles (xc, yc, d) in a rectangle.

    1 / (fraction of the circle's circumference inside the window), as spatstat's ``ripleybox``
    (half-angles of the chords cut by each edge, capped by the corner angles; a centre on a
    corner adds a quarter turn), then clipped to [1, 100] like ``edge.Ripley(repair=TRUE)``.
    """
    x0, x1, y0, y1 = window
    dL, dR, dD, dU = xc - x0, x1 - xc, yc - y0, y1 - yc
    eps = np.finfo(np.float64).eps
    corner = ((np.abs(dL) < eps).astype(int) + (np.abs(dR) < eps) + (np.abs(dD) < eps) + (np.abs(dU) < eps)) >= 2
    with np.errstate(divide="ignore", invalid="ignore"):

        def half_angle(e):
            return np.where(e < d, np.arccos(np.clip(e / np.where(d > 0, d, 1.0), -1.0, 1.0)), 0.0)

        aL, aR, aD, aU = half_angle(dL), half_angle(dR), half_angle(dD), half_angle(dU)
    ext = (
        np.minimum(aL, np.arctan2(dU, dL)) + np.minimum(aL, np.arctan2(dD, dL))
        + np.minimum(aR, np.arctan2(dU, dR)) + np.minimum(aR, np.arctan2(dD, dR))
        + np.minimum(aU, np.arctan2(dL, dU)) + np.minimum(aU, np.arctan2(dR, dU))
        + np.minimum(aD, np.arctan2(dL, dD)) + np.minimum(aD, np.arctan2(dR, dD))
    ) / (2.0 * np.pi)  # fmt: skip
    ext = ext + np.where(corner, 0.25, 0.0)
    with np.errstate(divide="ignore"):
        w = np.where(d == 0.0, 1.0, 1.0 / (1.0 - ext))
    return np.clip(w, 1.0, MAX_EDGE_WEIGHT)


def _translate_weights(dx: np.ndarray, dy: np.ndarray, window) -> np.ndarray:
    """Translation edge correction |W| / |W ∩ (W + (dx, dy))| for a rectangle, capped at 100."""
    x0, x1, y0, y1 = window
    a, b = x1 - x0, y1 - y0
    with np.errstate(divide="ignore"):
        w = (a * b) / ((a - np.abs(dx)) * (b - np.abs(dy)))
    w = np.where((np.abs(dx) >= a) | (np.abs(dy) >= b), MAX_EDGE_WEIGHT, w)
    return np.minimum(w, MAX_EDGE_WEIGHT)


def _pairs(A: np.ndarray, B: np.ndarray | None, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ordered pairs (i in A, j in B) with distance <= radius (i != j when B is A): i, j, d."""
    if len(A) == 0 or (B is not None and len(B) == 0):
        z = np.zeros(0, dtype=np.int64)
        return z, z, np.zeros(0)
    from scipy.spatial import cKDTree  # here, not at import: painting never needs it (0.7 s of CLI start-up)

    if B is None:
        pr = cKDTree(A).query_pairs(radius, output_type="ndarray").astype(np.int64).reshape(-1, 2)
        i = np.concatenate([pr[:, 0], pr[:, 1]])
        j = np.concatenate([pr[:, 1], pr[:, 0]])
        d = np.sqrt(((A[i] - A[j]) ** 2).sum(axis=1))
        return i, j, d
    m = cKDTree(A).sparse_distance_matrix(cKDTree(B), radius, output_type="ndarray")
    i, j = m["i"].astype(np.int64), m["j"].astype(np.int64)
    d = np.sqrt(((A[i] - B[j]) ** 2).sum(axis=1))  # recomputed: sparse_distance_matrix drops exact zeros
    return i, j, d


def pcf_kernel(
    points, window, r, *, points_b=None, correction: str = "translate", stoyan: float = 0.15, bandwidth: float | None = None
) -> np.ndarray:
    """Kernel estimate of the pair correlation function g(r), spatstat conventions.

    Parameters
    ----------
    points : (n, 2) float array
        The pattern (type i for a cross-type estimate).
    window : (xmin, xmax, ymin, ymax)
        Rectangular observation window.
    r : (m,) float array
        Radii (window units).
    points_b : (n_j, 2) float array, optional
        Type j for the cross-type ``g_ij`` (spatstat ``pcfcross(X, i, j)``); the bandwidth then
        follows type j's intensity, as in spatstat.
    correction : {"translate", "isotropic", "none"}
        Translation (spatstat's ``trans``), Ripley's isotropic (``iso``) or none.
    stoyan : float
        Stoyan's constant c of the half-width ``c / sqrt(lambda)``.
    bandwidth : float, optional
        Kernel standard deviation (spatstat's ``bw``); default Stoyan's rule.

    Returns
    -------
    g : (m,) float array
        ``sum_{i != j} w_ij k(r - d_ij) / (2 pi r n_i n_j' / |W|)``; ``r = 0`` gives NaN or inf
        as spatstat's divisor ``r`` does.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> g = pcf_kernel(rng.random((400, 2)), (0, 1, 0, 1), np.array([0.05, 0.1]))
    >>> bool(np.all(np.abs(g - 1) < 0.2))
    True
    """
    W = _as_window(window)
    A = _as_xy(points, "pcf points")
    B = None if points_b is None else _as_xy(points_b, "pcf points_b")
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    if correction not in ("translate", "isotropic", "none"):
        raise BadInput(f"pcf correction must be 'translate', 'isotropic' or 'none', got {correction!r}")
    area = (W[1] - W[0]) * (W[3] - W[2])
    nj = len(A) if B is None else len(B)
    if len(A) < (2 if B is None else 1) or nj < 1:
        raise BadInput(f"a pair correlation function needs at least two points, got {len(A)} and {nj}")
    hh = stoyan_bandwidth(nj, area, stoyan) if bandwidth is None else math.sqrt(5.0) * float(bandwidth)
    npair = len(A) * (len(A) - 1) if B is None else len(A) * len(B)
    i, j, d = _pairs(A, B, float(r.max()) + hh if len(r) else 0.0)
    Bp = A if B is None else B
    if correction == "translate":
        w = _translate_weights(Bp[j, 0] - A[i, 0], Bp[j, 1] - A[i, 1], W)
    elif correction == "isotropic":
        w = _ripley_weights(A[i, 0], A[i, 1], d, W)
    else:
        w = np.ones_like(d)
    order = np.argsort(d)
    d, w = d[order], w[order]
    out = np.empty(len(r))
    for k, rr in enumerate(r):  # only the pairs within one half-width of rr: O(pairs in the band)
        lo, hi = np.searchsorted(d, rr - hh, "right"), np.searchsorted(d, rr + hh, "left")
        u = (rr - d[lo:hi]) / hh
        out[k] = np.sum(w[lo:hi] * 0.75 * (1.0 - u * u)) / hh
    with np.errstate(divide="ignore", invalid="ignore"):
        return out / (2.0 * np.pi * r * npair / area)


# =============================================================================================
# Histogram estimator (the synthesis form)
# =============================================================================================


def isotropic_set_covariance(zone, r: np.ndarray, *, directions: int = 16) -> np.ndarray:
    """Isotropised set covariance ``gamma(r) = mean_theta |W ∩ (W + r e_theta)|`` of a zone.

    Exact for rectangles (``ab - 2r(a+b)/pi + r^2/pi`` for r <= min(a, b), integrated numerically
    beyond); for other zones the mean over ``directions`` directions in [0, pi) of shapely
    intersection areas.
    """
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    if zone.rect is not None:
        x0, y0, x1, y1 = zone.rect
        a, b = x1 - x0, y1 - y0
        th = (np.arange(64) + 0.5) * (np.pi / 2) / 64
        c, s = np.cos(th), np.sin(th)
        val = np.clip(a - np.abs(r[:, None] * c), 0, None) * np.clip(b - np.abs(r[:, None] * s), 0, None)
        exact = a * b - 2 * r * (a + b) / np.pi + r * r / np.pi
        return np.where(r <= min(a, b), exact, val.mean(axis=1))
    import shapely
    from shapely import affinity

    g = zone.geometry
    out = np.empty(len(r))
    th = (np.arange(directions) + 0.5) * np.pi / directions
    for k, rr in enumerate(r):
        acc = 0.0
        for t in th:
            acc += shapely.intersection(g, affinity.translate(g, rr * math.cos(t), rr * math.sin(t))).area
        out[k] = acc / directions
    return out


@dataclass
class PCF:
    """Pair correlation histogram of type ``a`` against type ``b`` (``b`` lower than or equal to ``a``).

    ``values[k]`` estimates g on ``[k w, (k+1) w)`` with ``w = bin_width``; ``counts`` are the
    (unweighted, ordered) pair counts, ``expected`` the counts uniform random elements of the same
    numbers would give.
    """

    a: str
    b: str
    bin_width: float
    values: np.ndarray
    counts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    expected: np.ndarray = field(default_factory=lambda: np.zeros(0))

    kind = "pcf"

    @property
    def key(self) -> str:
        return f"pcf:{self.a}:{self.b}"

    @property
    def n_bins(self) -> int:
        return int(len(self.values))

    @property
    def rmax(self) -> float:
        return self.bin_width * self.n_bins

    @property
    def centers(self) -> np.ndarray:
        return (np.arange(self.n_bins) + 0.5) * self.bin_width

    def to_dict(self) -> dict:
        return {
            "kind": "pcf",
            "a": self.a,
            "b": self.b,
            "bin_width": self.bin_width,
            "values": self.values,
            "counts": self.counts,
            "expected": self.expected,
        }


@dataclass
class GCF:
    """Graph correlation histogram: likelihood ratio of the distance from type ``a`` to the nearest graph of type ``graph``."""

    a: str
    graph: str
    bin_width: float
    values: np.ndarray
    counts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    expected: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: chi2 per bin of the pattern toroidally shifted (its own noise level; 1 for Poisson), see shift_dispersion
    dispersion: float = 1.0

    kind = "gcf"

    @property
    def key(self) -> str:
        return f"gcf:{self.a}:{self.graph}"

    @property
    def n_bins(self) -> int:
        return int(len(self.values))

    @property
    def centers(self) -> np.ndarray:
        return (np.arange(self.n_bins) + 0.5) * self.bin_width

    def relative_intensity(self, points, segments) -> np.ndarray:
        """(n,) the likelihood ratio at ``points``: the intensity this GCF gives them over the mean intensity."""
        P = _as_xy(points, "gcf points")
        if len(P) == 0:
            return np.ones(0)
        d = segment_distances(P, segments)
        k = np.minimum(np.floor(np.where(np.isfinite(d), d, np.inf) / self.bin_width), self.n_bins - 1).astype(np.int64)
        return np.asarray(self.values, dtype=np.float64)[k]

    def to_dict(self) -> dict:
        return {
            "kind": "gcf",
            "a": self.a,
            "graph": self.graph,
            "bin_width": self.bin_width,
            "values": self.values,
            "counts": self.counts,
            "expected": self.expected,
            "dispersion": self.dispersion,
        }


@dataclass
class MCF:
    """Map correlation histogram: likelihood ratio of the value of map ``map`` at type ``a`` (bins ``edges``)."""

    a: str
    map: str
    edges: np.ndarray
    values: np.ndarray
    counts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    expected: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: chi2 per bin of the pattern toroidally shifted (its own noise level; 1 for Poisson), see shift_dispersion
    dispersion: float = 1.0

    kind = "mcf"

    @property
    def key(self) -> str:
        return f"mcf:{self.a}:{self.map}"

    @property
    def n_bins(self) -> int:
        return int(len(self.values))

    @property
    def centers(self) -> np.ndarray:
        return 0.5 * (self.edges[:-1] + self.edges[1:])

    def relative_intensity(self, points, heightmap) -> np.ndarray:
        """(n,) the likelihood ratio at ``points`` (1 where the map has no data)."""
        P = _as_xy(points, "mcf points")
        if len(P) == 0:
            return np.ones(0)
        u = heightmap.sample(P[:, 0], P[:, 1])
        k = np.clip(np.searchsorted(self.edges, np.where(np.isfinite(u), u, self.edges[0]), side="right") - 1, 0, self.n_bins - 1)
        return np.where(np.isfinite(u), np.asarray(self.values, dtype=np.float64)[k], 1.0)

    def to_dict(self) -> dict:
        return {
            "kind": "mcf",
            "a": self.a,
            "map": self.map,
            "edges": self.edges,
            "values": self.values,
            "counts": self.counts,
            "expected": self.expected,
            "dispersion": self.dispersion,
        }


def descriptor_from_dict(d: dict):
    """Inverse of ``to_dict`` for PCF / GCF / MCF (BadInput on a malformed record)."""
    try:
        kind = d["kind"]
        arr = {k: np.asarray(d.get(k, []), dtype=np.float64) for k in ("values", "counts", "expected")}
        if kind == "pcf":
            return PCF(str(d["a"]), str(d["b"]), float(d["bin_width"]), **arr)
        disp = max(float(d.get("dispersion", 1.0)), 1.0)  # files written before the shift test: Poisson noise
        if kind == "gcf":
            return GCF(str(d["a"]), str(d["graph"]), float(d["bin_width"]), **arr, dispersion=disp)
        if kind == "mcf":
            return MCF(str(d["a"]), str(d["map"]), np.asarray(d["edges"], dtype=np.float64), **arr, dispersion=disp)
    except (KeyError, TypeError, ValueError) as e:
        raise BadInput(f"descriptor record is malformed ({type(e).__name__}: {e}); expected kind, types, bins and values") from None
    raise BadInput(f"unknown descriptor kind {kind!r}; expected pcf, gcf or mcf")


def pcf_histogram(points, zone, bin_width: float, n_bins: int, *, points_b=None, a: str = "a", b: str | None = None) -> PCF:
    """Histogram PCF of ``points`` (against ``points_b``) inside ``zone``, edge corrected.

    Parameters
    ----------
    points : (n, 2) float array
        Elements of type ``a`` (all inside ``zone``).
    zone : Zone
        The observation zone; a rectangle uses the per-pair translation weights
        ``|W| / ((a - |dx|)(b - |dy|))`` (spatstat ``edge.Trans``), any other zone the isotropised
        set covariance (:func:`isotropic_set_covariance`) per bin.
    bin_width, n_bins
        Bins ``[k w, (k+1) w)``, k = 0..n_bins-1.
    points_b : (m, 2) float array, optional
        Elements of type ``b`` for a cross-type PCF (default: ``points`` themselves).

    Returns
    -------
    PCF
        ``values[k] = sum_{pairs in bin k} w_ij / (n_a n_b' ring_k / |W|)``, ``n_b' = n - 1`` within a
        type; a bin of a zone too small to hold such pairs reads 1.
    """
    A = _as_xy(points, "pcf points")
    B = None if points_b is None else _as_xy(points_b, "pcf points_b")
    w = float(bin_width)
    n_bins = int(n_bins)
    if not (w > 0 and math.isfinite(w)) or n_bins < 1:
        raise BadInput(f"PCF bins need a positive bin width and at least one bin, got {bin_width!r}, {n_bins!r}")
    area = zone.area
    na = len(A)
    nb = (na - 1) if B is None else len(B)
    edges = np.arange(n_bins + 1) * w
    ring = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    if na == 0 or nb <= 0 or area <= 0:
        z = np.zeros(n_bins)
        return PCF(a, b or a, w, np.ones(n_bins), z, z.copy())
    i, j, d = _pairs(A, B, edges[-1])
    k = np.floor(d / w).astype(np.int64)
    keep = k < n_bins
    i, j, d, k = i[keep], j[keep], d[keep], k[keep]
    Bp = A if B is None else B
    counts = np.bincount(k, minlength=n_bins).astype(np.float64)
    num: np.ndarray  # float64 in both branches (numpy's stubs type a weighted bincount as integer)
    if zone.rect is not None:
        x0, y0, x1, y1 = zone.rect
        wt = _translate_weights(Bp[j, 0] - A[i, 0], Bp[j, 1] - A[i, 1], (x0, x1, y0, y1))
        num = np.bincount(k, weights=wt, minlength=n_bins)
        gam = isotropic_set_covariance(zone, 0.5 * (edges[:-1] + edges[1:]))
        expected = na * nb * ring * gam / area**2
        denom = na * nb * ring / area
    else:
        gam = isotropic_set_covariance(zone, 0.5 * (edges[:-1] + edges[1:]))
        num = counts
        expected = na * nb * ring * gam / area**2
        denom = expected
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.where(gam > 0, num / denom, 1.0)
    return PCF(a, b or a, w, values, counts, expected)


#: random pairs per distance bin for the PCF the point factors alone produce (:func:`factor_pcf`)
FACTOR_PCF_SAMPLES = 1000


def factor_pcf(zone, bin_width: float, n_bins: int, va, vb, *, samples: int = FACTOR_PCF_SAMPLES, seed: int = 2016) -> np.ndarray:
    """(n_bins,) the PCF of independent elements whose intensities follow ``va`` and ``vb``: E[v_a(x) v_b(y)], |x - y| = r.

    ``va(Q)`` / ``vb(Q)`` give (relative) intensities at points Q (m, 2). x is uniform in the
    zone and y at distance r (the bin centre) in a uniform direction, both inside the zone;
    ``c(r) = E[v_a(x) v_b(y)] / (E[v_a] E[v_b])`` is the homogeneous PCF of an inhomogeneous
    Poisson pattern with these intensities (its pairs follow the river together), 1 for
    constant intensities. ``samples`` pairs per bin; deterministic (``seed``).
    """
    rng = np.random.default_rng(seed)
    n_bins = int(n_bins)
    r = (np.arange(n_bins) + 0.5) * float(bin_width)
    X = zone.sample(rng, int(samples) * n_bins)
    th = rng.random(len(X)) * 2.0 * np.pi
    rr = np.repeat(r, int(samples))
    Y = X + np.column_stack([rr * np.cos(th), rr * np.sin(th)])
    ok = zone.contains(Y)
    a = np.asarray(va(X), dtype=np.float64)
    b_at_x = np.asarray(vb(X), dtype=np.float64)
    b = np.asarray(vb(Y[ok]), dtype=np.float64)
    scale = max(float(a.mean()) * float(b_at_x.mean()), 1e-300)
    bins = np.repeat(np.arange(n_bins), int(samples))[ok]
    num = np.bincount(bins, weights=a[ok] * b, minlength=n_bins)
    den = np.bincount(bins, minlength=n_bins)
    return np.where(den > 0, num / np.maximum(den, 1) / scale, 1.0)


# =============================================================================================
# Distances to graphs
# =============================================================================================


@numba.njit(cache=True)
def _seg_dist_points(P, S, out):
    for i in range(P.shape[0]):
        px, py = P[i, 0], P[i, 1]
        best = np.inf
        for s in range(S.shape[0]):
            ax, ay, bx, by = S[s, 0, 0], S[s, 0, 1], S[s, 1, 0], S[s, 1, 1]
            dx, dy = bx - ax, by - ay
            L2 = dx * dx + dy * dy
            t = 0.0
            if L2 > 0:
                t = ((px - ax) * dx + (py - ay) * dy) / L2
                t = min(1.0, max(0.0, t))
            ex, ey = ax + t * dx - px, ay + t * dy - py
            d2 = ex * ex + ey * ey
            if d2 < best:
                best = d2
        out[i] = math.sqrt(best)


def segment_distances(points, segments) -> np.ndarray:
    """(n,) Euclidean distance from each point to the nearest of the (s, 2, 2) segments (inf if none)."""
    P = _as_xy(points, "points")
    S = np.ascontiguousarray(np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2))
    out = np.full(len(P), np.inf)
    if len(P) and len(S):
        _seg_dist_points(P, S, out)
    return out


def distance_field(segments, extent, shape) -> np.ndarray:
    """(ny, nx) distances to the nearest segment at the nodes of a regular grid over ``extent``.

    Node (iy, ix) is at ``(x0 + ix dx, y0 + iy dy)`` with ``dx = (x1 - x0)/(nx - 1)``: row 0 is the
    *south* edge (the synthesis kernel's convention, unlike :class:`Heightmap`).
    """
    x0, x1, y0, y1 = extent
    ny, nx = shape
    X, Y = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    return segment_distances(np.column_stack([X.ravel(), Y.ravel()]), segments).reshape(ny, nx)


def _reference_samples(zone, rng: np.random.Generator | None, n: int = 20000) -> np.ndarray:
    """Uniform reference locations of a zone (a fixed-seed sample: descriptors are deterministic)."""
    return zone.sample(rng if rng is not None else np.random.default_rng(12345), n)


def _likelihood_ratio(obs: np.ndarray, ref: np.ndarray, n_bins: int, bins, prior: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Likelihood ratio p_obs / p_ref per bin, shrunk towards 1 by ``prior`` pseudo-elements.

    ``values[k] = (c_k + prior p_k) / ((n + prior) p_k)``: a bin no element fell in is unlikely
    (``prior / (n + prior)``), not forbidden, and a small sample is not over-read.
    """
    counts = np.histogram(obs, bins=bins)[0].astype(np.float64)
    refc = np.histogram(ref, bins=bins)[0].astype(np.float64)
    n = len(obs)
    p_ref = refc / max(refc.sum(), 1.0)
    expected = n * p_ref
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.where(refc > 0, (counts + prior * p_ref) / ((n + prior) * np.where(p_ref > 0, p_ref, 1.0)), 1.0)
    return values, counts, expected


def default_bins(n: int, lo: int = 6, hi: int = 24) -> int:
    """Histogram bins for n elements: about sqrt(n), within [lo, hi]."""
    return int(np.clip(round(math.sqrt(max(n, 1))), lo, hi))


def gcf_histogram(
    points, segments, zone, *, bin_width: float | None = None, n_bins: int | None = None, a: str = "a", graph: str = "graph", shifts: int = 39
) -> GCF:
    """GCF: likelihood ratio of the nearest-graph distance of ``points`` against uniform locations of ``zone``.

    Bins ``[k w, (k+1) w)`` up to the 99th percentile of the zone's distances (the last bin takes
    everything beyond); about sqrt(n) bins by default. ``values[k] = p_elements(k) / p_uniform(k)``,
    shrunk towards 1 by two pseudo-elements (:func:`_likelihood_ratio`). ``dispersion`` is measured
    on ``shifts`` toroidal shifts of the points (:func:`shift_dispersion`; 0 shifts: 1).
    """
    P = _as_xy(points, "gcf points")
    n_bins = default_bins(len(P)) if n_bins is None else int(n_bins)
    ref = _reference_samples(zone, None)
    dref = segment_distances(ref, segments)
    if not np.isfinite(dref).all():
        raise BadInput(f"GCF of {a!r} against graph type {graph!r}: there is no graph of that type")
    if bin_width is None:
        bin_width = max(float(np.quantile(dref, 0.99)), 1e-12) / n_bins
    w = float(bin_width)
    edges = np.arange(n_bins + 1) * w
    top = edges[-1] * (1 - 1e-12)  # the last bin takes everything beyond

    def distances(Q):
        return np.minimum(segment_distances(Q, segments), top)

    values, counts, expected = _likelihood_ratio(distances(P), np.minimum(dref, top), n_bins, edges)
    disp = shift_dispersion(P, zone, lambda Q: np.histogram(distances(Q), bins=edges)[0], expected, shifts=shifts)
    return GCF(a, graph, w, values, counts, expected, disp)


def mcf_histogram(points, heightmap, zone, *, n_bins: int | None = None, edges=None, a: str = "a", map_name: str = "map", shifts: int = 39) -> MCF:
    """MCF: likelihood ratio of the map value at ``points`` against uniform locations of ``zone``.

    ``dispersion`` as for :func:`gcf_histogram`.
    """
    P = _as_xy(points, "mcf points")
    n_bins = default_bins(len(P)) if n_bins is None else int(n_bins)
    ref = _reference_samples(zone, None)
    vref = heightmap.sample(ref[:, 0], ref[:, 1])
    vref = vref[np.isfinite(vref)]
    if len(vref) == 0:
        raise BadInput(f"MCF of {a!r} against map {map_name!r}: the map has no data inside the zone")
    if edges is None:
        lo, hi = float(vref.min()), float(vref.max())
        if hi <= lo:
            hi = lo + 1.0
        edges = np.linspace(lo, hi, n_bins + 1)
    edges = np.asarray(edges, dtype=np.float64)

    def values_at(Q):  # the map's finite values at Q, clipped to the bins
        u = heightmap.sample(Q[:, 0], Q[:, 1]) if len(Q) else np.zeros(0)
        return np.clip(u[np.isfinite(u)], edges[0], edges[-1])

    values, counts, expected = _likelihood_ratio(values_at(P), np.clip(vref, edges[0], edges[-1]), len(edges) - 1, edges)
    disp = shift_dispersion(P, zone, lambda Q: np.histogram(values_at(Q), bins=edges)[0], expected, shifts=shifts)
    return MCF(a, map_name, edges, values, counts, expected, disp)


# =============================================================================================
# Significance against the constant-1 reference (thesis 3.3.5.1)
# =============================================================================================


def _grouped_chi2(c: np.ndarray, E: np.ndarray, min_expected: float) -> tuple[float, int]:
    """Pearson chi2 of counts ``c`` against ``E`` after merging consecutive bins to ``E >= min_expected``."""
    groups_c, groups_e = [], []
    acc_c = acc_e = 0.0
    for ck, ek in zip(c, E):
        acc_c += ck
        acc_e += ek
        if acc_e >= min_expected:
            groups_c.append(acc_c)
            groups_e.append(acc_e)
            acc_c = acc_e = 0.0
    if acc_e > 0:
        if groups_e:
            groups_c[-1] += acc_c
            groups_e[-1] += acc_e
        else:
            groups_c.append(acc_c)
            groups_e.append(acc_e)
    C, Ex = np.array(groups_c), np.array(groups_e)
    return float(np.sum((C - Ex) ** 2 / Ex)), len(C)


def shift_dispersion(points, zone, binned, expected, *, shifts: int = 39, min_expected: float = 5.0, seed: int = 12345) -> float:
    """Noise level of a point factor's histogram for *this* pattern: the median chi2 per bin of its shifts.

    The significance test (thesis 3.3.5.1) compares a histogram with the counts of independent
    uniform elements; clustered elements (groves of trees) move the counts by whole clusters, so a
    forest of three groves lying by chance 20-50 m from a river scores far above any threshold.
    Lotwick & Silverman's toroidal shift keeps the pattern's own clustering and breaks its relation
    to the graph or map: the points are translated by a uniform random vector, wrapped around the
    zone's bounding box (points landing outside a polygon zone are dropped), and re-binned with
    ``binned(Q) -> counts``. The median over ``shifts`` of ``chi2 / K`` (same merging of bins as
    :func:`significance`) is about 1 for independent elements and about the cluster size for
    groves; :func:`significance` divides the observed chi2 by it. Deterministic (fixed ``seed``).

    Returns
    -------
    float
        At least 1 (a regular pattern is scored as a Poisson one, the conservative choice).
    """
    P = np.asarray(points, dtype=np.float64)
    E = np.asarray(expected, dtype=np.float64)
    if shifts <= 0 or len(P) < 2 or E.sum() <= 0:
        return 1.0
    p = E / E.sum()
    x0, x1, y0, y1 = zone.extent
    span = np.array([x1 - x0, y1 - y0])
    rng = np.random.default_rng(seed)
    rect = getattr(zone, "rect", None) is not None
    out = []
    for s in rng.random((int(shifts), 2)) * span:
        Q = P + s
        Q[:, 0] = x0 + np.mod(Q[:, 0] - x0, span[0])
        Q[:, 1] = y0 + np.mod(Q[:, 1] - y0, span[1])
        if not rect:
            Q = Q[zone.contains(Q)]
        if len(Q) < 2:
            continue
        chi2, K = _grouped_chi2(np.asarray(binned(Q), dtype=np.float64), len(Q) * p, min_expected)
        out.append(chi2 / K)
    return float(max(np.median(out), 1.0)) if out else 1.0


def significance(desc, *, min_expected: float = 5.0, dispersion: float | None = None) -> float:
    """How far a descriptor is from "no interaction" (constant 1), as a z-score of its sampling noise.

    The thesis suggests the cumulated difference between a histogram and the constant-1 reference
    (3.3.5.1). Here the difference is measured against the noise a uniform pattern would have:
    consecutive bins are merged until each expects at least ``min_expected`` counts, then

        chi2 = sum_k (c_k - E_k)^2 / (v E_k),      z = (chi2 / K - 1) sqrt(K / 2)

    with ``c_k`` the counts, ``E_k`` the counts uniform elements would give, K the merged bins and
    ``v = 2`` for a PCF within one type (its ordered pairs count each pair twice), else 1. About
    N(0, 1) without interaction; a real interaction scores far above 3.

    A GCF or MCF is divided by its pattern's noise level ``D`` (``dispersion``, default the
    descriptor's own, measured by :func:`shift_dispersion`): ``z = (chi2 / (K D) - 1) sqrt(K / 2)``.
    The thesis's test assumes independent elements; clustered ones (groves) are not, and without
    ``D`` three groves near a river by chance read as "a forest that follows rivers".
    """
    E = np.asarray(desc.expected, dtype=np.float64)
    c = np.asarray(desc.counts, dtype=np.float64)
    if len(E) == 0 or len(c) != len(E) or E.sum() <= 0:
        return 0.0
    if isinstance(desc, PCF):
        v, D = (2.0 if desc.a == desc.b else 1.0), 1.0
    else:
        v, D = 1.0, max(float(desc.dispersion if dispersion is None else dispersion), 1.0)
    chi2, K = _grouped_chi2(c, E, min_expected * v)
    chi2 /= v * D
    return float((chi2 / K - 1.0) * math.sqrt(K / 2.0))
