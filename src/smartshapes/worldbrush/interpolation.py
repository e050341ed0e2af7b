"""Color interpolation by 1D optimal transport of each histogram (thesis 3.3.3, Figs. 3.25-3.26).

Linear blending of two histograms keeps the features of both, weighted (Fig. 3.25c: two half
bumps); mass transport moves the features instead (Fig. 3.25d: one bump halfway). In 1D the
displacement interpolation is given by inverse cumulative distributions (Read 1999)::

    F = cumsum(f), G = cumsum(g)                 integrals (cumulated sums)
    F^ = F / |F|,  G^ = G / |G|                  normalised
    H^_t^-1 = (1 - t) F^^-1 + t G^^-1            interpolated inverses        (3.3.3.2)
    H_t = ((1 - t) |F| + t |G|) H^_t             de-normalised, interpolated amplitude
    h_t = dH_t / dx                              differentiated

A histogram is the discrete measure of masses ``f_k`` at its bin centres ``x_k``. Its quantile
function is a step function; the interpolated measure puts the mass between consecutive merged
quantile levels ``q`` at ``(1 - t) F^-1(q) + t G^-1(q)`` (:func:`icdf_barycenter`, the same
construction as POT's ``quantile_function`` averaging), and :func:`interpolate_histogram` deposits
it back on the bins, split linearly between the two nearest centres, which preserves mass and
mean exactly: t = 0 and t = 1 return the inputs, and the mean moves linearly in t.

:func:`interpolate_colors` applies this to every descriptor of two colors (PCF, GCF on a common
distance grid, MCF on common value bins), with intensities interpolated linearly. The interpolated
descriptors are the blend's *targets*: like a pipetted color, the blend's model is calibrated to
them (:func:`synthesis.calibrate`), starting from the ends' pair tables interpolated the same
way. Interpolating the tables alone is not enough: the tables of a regular and of a clustered
color are far from linear in their PCFs, and their blend paints clumpier than either end
(issue 14). Calibrations are cached by the two colors' content and t
(:func:`blend_cache_info`), so a gradient of K slices painted again (the editor's drag) does
not recalibrate.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import OrderedDict
from typing import Any

import numpy as np

from smartshapes.errors import BadInput

__all__ = [
    "icdf_barycenter",
    "interpolate_histogram",
    "linear_interpolate_histogram",
    "interpolate_colors",
    "resample_histogram",
    "color_fingerprint",
    "blend_cache_info",
    "clear_blend_cache",
    "BLEND_ITERATIONS",
]


def _check_t(t: float) -> float:
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise BadInput(f"interpolation parameter t must be a number in [0, 1], got {t!r}") from None
    if not (0.0 <= t <= 1.0):
        raise BadInput(f"interpolation parameter t must be in [0, 1], got {t}")
    return t


def _masses(f, what: str) -> np.ndarray:
    a = np.asarray(f, dtype=np.float64).reshape(-1)
    if not np.isfinite(a).all() or (a < 0).any():
        raise BadInput(f"{what}: histogram values must be finite and >= 0")
    return a


def icdf_barycenter(x, f, g, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Displacement interpolation of two discrete measures on the same support ``x``.

    Parameters
    ----------
    x : (B,) increasing float array
        Support (bin centres).
    f, g : (B,) float arrays >= 0
        Masses; both need a positive total unless ``t`` is 0 or 1.
    t : float in [0, 1]

    Returns
    -------
    positions : (Q,) float array
        ``(1 - t) F^-1(q) + t G^-1(q)`` at the merged quantile levels.
    masses : (Q,) float array
        Mass at each position, summing to ``(1 - t) |F| + t |G|``.
    """
    t = _check_t(t)
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    a, b = _masses(f, "f"), _masses(g, "g")
    if a.shape != x.shape or b.shape != x.shape:
        raise BadInput(f"icdf_barycenter: x, f and g must have the same length, got {x.shape}, {a.shape}, {b.shape}")
    Ma, Mb = float(a.sum()), float(b.sum())
    amplitude = (1.0 - t) * Ma + t * Mb
    if Ma <= 0 and Mb <= 0:
        return x.copy(), np.zeros_like(x)
    if Ma <= 0 or t == 1.0:
        return x.copy(), b / Mb * amplitude if Mb > 0 else np.zeros_like(x)
    if Mb <= 0 or t == 0.0:
        return x.copy(), a / Ma * amplitude
    ca = np.cumsum(a) / Ma
    cb = np.cumsum(b) / Mb
    ca[-1] = cb[-1] = 1.0
    q = np.unique(np.concatenate([ca, cb]))
    q = q[q > 0]
    w = np.diff(np.concatenate([[0.0], q]))
    ia = np.clip(np.searchsorted(ca, q, side="left"), 0, len(x) - 1)
    ib = np.clip(np.searchsorted(cb, q, side="left"), 0, len(x) - 1)
    pos = (1.0 - t) * x[ia] + t * x[ib]  # H^_t^-1 = (1-t) F^^-1 + t G^^-1   (3.3.3.2)
    return pos, w * amplitude  # de-normalised with the interpolated amplitude


def _deposit(x: np.ndarray, pos: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """Masses at arbitrary positions split linearly onto the two nearest support points of x."""
    out = np.zeros(len(x))
    if len(x) == 1:
        out[0] = mass.sum()
        return out
    k = np.clip(np.searchsorted(x, pos, side="right") - 1, 0, len(x) - 2)
    frac = np.clip((pos - x[k]) / (x[k + 1] - x[k]), 0.0, 1.0)
    np.add.at(out, k, mass * (1.0 - frac))
    np.add.at(out, k + 1, mass * frac)
    return out


def interpolate_histogram(f, g, t: float, *, x=None) -> np.ndarray:
    """Optimal-transport interpolation of two histograms on the same bins (Fig. 3.26).

    Parameters
    ----------
    f, g : (B,) float arrays >= 0
        Histogram values (masses per bin, equal bin widths).
    t : float in [0, 1]
    x : (B,) float array, optional
        Bin centres (default 0..B-1; only their spacing matters).

    Returns
    -------
    h : (B,) float array
        ``f`` at t = 0, ``g`` at t = 1; total ``(1-t) sum f + t sum g``; its mean is
        ``(1-t) mean_f + t mean_g``.

    Examples
    --------
    >>> f = np.array([0, 1, 0, 0, 0.]); g = np.array([0, 0, 0, 1, 0.])
    >>> interpolate_histogram(f, g, 0.5).tolist()
    [0.0, 0.0, 1.0, 0.0, 0.0]
    """
    a = _masses(f, "f")
    x = np.arange(len(a), dtype=np.float64) if x is None else np.asarray(x, dtype=np.float64)
    pos, mass = icdf_barycenter(x, a, g, t)
    return _deposit(x, pos, mass)


def linear_interpolate_histogram(f, g, t: float) -> np.ndarray:
    """(1 - t) f + t g: the blend Fig. 3.25c shows keeps both features (for comparison)."""
    t = _check_t(t)
    return (1.0 - t) * _masses(f, "f") + t * _masses(g, "g")


def resample_histogram(values, bin_width: float, new_width: float, new_bins: int, *, beyond: float = 1.0) -> np.ndarray:
    """A piecewise-constant histogram read at the centres of other bins (``beyond`` past its range)."""
    v = np.asarray(values, dtype=np.float64)
    centres = (np.arange(new_bins) + 0.5) * new_width
    k = np.floor(centres / bin_width).astype(np.int64)
    return np.where(k < len(v), v[np.minimum(k, len(v) - 1)], beyond)


# =============================================================================================
# Colors
# =============================================================================================


def _common_distance_grid(wa: float, na: int, wb: float, nb: int) -> tuple[float, int]:
    w = min(wa, wb)
    rmax = max(wa * na, wb * nb)
    return w, int(math.ceil(rmax / w - 1e-9))


def _interp_distance_hist(wa, va, wb, vb, t, *, beyond=1.0):
    w, B = _common_distance_grid(wa, len(va), wb, len(vb))
    A = resample_histogram(va, wa, w, B, beyond=beyond)
    Bv = resample_histogram(vb, wb, w, B, beyond=beyond)
    return w, interpolate_histogram(A, Bv, t, x=(np.arange(B) + 0.5) * w)


def _interp_descriptor(da, db, t):
    from smartshapes.worldbrush.descriptors import GCF, MCF, PCF

    if isinstance(da, PCF):
        w, v = _interp_distance_hist(da.bin_width, da.values, db.bin_width, db.values, t)
        ea = resample_histogram(da.expected, da.bin_width, w, len(v), beyond=0.0) if len(da.expected) else np.zeros(len(v))
        eb = resample_histogram(db.expected, db.bin_width, w, len(v), beyond=0.0) if len(db.expected) else np.zeros(len(v))
        return PCF(da.a, da.b, w, v, np.zeros(len(v)), (1 - t) * ea * (w / da.bin_width) + t * eb * (w / db.bin_width))
    if isinstance(da, GCF):
        w, v = _interp_distance_hist(da.bin_width, da.values, db.bin_width, db.values, t)
        return GCF(da.a, da.graph, w, v, np.zeros(len(v)), np.zeros(len(v)))
    if isinstance(da, MCF):
        lo, hi = min(da.edges[0], db.edges[0]), max(da.edges[-1], db.edges[-1])
        B = max(da.n_bins, db.n_bins)
        edges = np.linspace(lo, hi, B + 1)
        c = 0.5 * (edges[:-1] + edges[1:])

        def at(d):
            k = np.searchsorted(d.edges, c, side="right") - 1
            return np.where((k >= 0) & (k < d.n_bins), d.values[np.clip(k, 0, d.n_bins - 1)], 1.0)

        return MCF(da.a, da.map, edges, interpolate_histogram(at(da), at(db), t, x=c), np.zeros(B), np.zeros(B))
    raise BadInput(f"cannot interpolate a descriptor of type {type(da).__name__}")


#: inversion iterations of a blend's calibration (it starts from the ends' interpolated tables)
BLEND_ITERATIONS = 8
_BLEND_CACHE: OrderedDict = OrderedDict()
_BLEND_CACHE_SIZE = 256
_BLEND_STATS = {"hits": 0, "misses": 0}


def color_fingerprint(c) -> str:
    """A hash of what a color paints: types, intensities, interaction matrix, descriptors, model settings."""
    h = hashlib.sha1()
    h.update(json.dumps([list(c.types), {k: float(v) for k, v in c.intensity.items()}, list(c.active)], sort_keys=True).encode())
    for k in sorted(c.descriptors):
        d = c.descriptors[k]
        h.update(k.encode())
        h.update(np.ascontiguousarray(d.values, dtype=np.float64).tobytes())
        h.update(repr(getattr(d, "bin_width", None)).encode())
        if hasattr(d, "edges"):
            h.update(np.ascontiguousarray(d.edges, dtype=np.float64).tobytes())
    m = c.model
    h.update(repr(None if m is None else (m.ratio, m.count, m.sweeps)).encode())
    if m is not None:
        for t in sorted(m.per_type):
            for b, (w, tab) in sorted(m.per_type[t].pairs.items()):
                h.update(f"{t}|{b}|{w!r}".encode())
                h.update(np.ascontiguousarray(tab, dtype=np.float64).tobytes())
    return h.hexdigest()


def blend_cache_info() -> dict:
    """{"size", "hits", "misses"} of the blend calibration cache (this process)."""
    return {"size": len(_BLEND_CACHE), **_BLEND_STATS}


def clear_blend_cache() -> None:
    _BLEND_CACHE.clear()
    _BLEND_STATS.update(hits=0, misses=0)


def _interpolated_tables(a, b, t: float, types: list[str], intensity: dict):
    """The ends' calibrated pair tables interpolated by :func:`interpolate_histogram` (None unless both are calibrated)."""
    from smartshapes.worldbrush.synthesis import SynthesisModel, TypeModel

    if a.model is None or b.model is None:
        return None
    ma, mb = a.model, b.model
    per = {}
    for x in types:
        ta, tb = ma.per_type.get(x), mb.per_type.get(x)
        if ta is None or tb is None:
            src = ta or tb
            per[x] = TypeModel(x, intensity[x], dict(src.pairs), list(src.factors), src.log_beta, src.saturation, src.targets)
            continue
        pairs = {}
        for o in list(ta.pairs) + [o for o in tb.pairs if o not in ta.pairs]:
            pa, pb = ta.pairs.get(o), tb.pairs.get(o)
            pairs[o] = (pa or pb) if pa is None or pb is None else _interp_distance_hist(pa[0], pa[1], pb[0], pb[1], t)
        fac = {f.key: f for f in ta.factors}
        for f in tb.factors:
            fac[f.key] = _interp_descriptor(fac[f.key], f, t) if f.key in fac and type(fac[f.key]) is type(f) else f
        lb = None
        if ta.log_beta is not None and tb.log_beta is not None:
            lb = (1 - t) * ta.log_beta + t * tb.log_beta
        per[x] = TypeModel(x, intensity[x], pairs, list(fac.values()), lb)
    return SynthesisModel(types, per, ma.ratio, ma.count, max(ma.sweeps, mb.sweeps), {"interpolated": {"from": a.name, "to": b.name, "t": t}})


def interpolate_colors(
    a, b, t: float, *, name: str | None = None, calibrate: bool = True, cache: bool = True, rng: np.random.Generator | None = None, **calibrate_kwargs
):
    """The color ``t`` of the way from ``a`` to ``b`` (t = 0: a, t = 1: b).

    Types are the union of both (a type one color lacks has intensity 0 there); intensities
    interpolate linearly; every descriptor both colors have is interpolated by
    :func:`interpolate_histogram` (one color's alone is kept); the interaction matrix is the
    union.

    Parameters
    ----------
    calibrate : bool
        Calibrate the blend's model to its interpolated descriptors, as a pipetted color is
        (default). False keeps the ends' interpolated tables uncalibrated (the model before
        issue 14; None unless both ends are calibrated).
    cache : bool
        Reuse (and store) the calibration of the same two colors at the same t in this process.
    rng : numpy.random.Generator, optional
        The calibration's random numbers; default a generator seeded from the two colors' content
        and t, so a cached and a fresh calibration are the same.
    **calibrate_kwargs
        Passed to :func:`synthesis.calibrate` (default ``iterations=BLEND_ITERATIONS`` and the
        ends' ratio, count and sweeps).
    """
    from smartshapes.worldbrush.color import Color
    from smartshapes.worldbrush.synthesis import calibrate as calibrate_model

    t = _check_t(t)
    if not isinstance(a, Color) or not isinstance(b, Color):
        raise BadInput("interpolate_colors needs two colors")
    if t == 0.0 or t == 1.0:  # exactly the inputs (no resampling onto a common grid)
        end = a if t == 0.0 else b
        return end.renamed(name or f"{a.name}~{b.name}@{t:g}")
    types = list(a.types) + [x for x in b.types if x not in a.types]
    intensity = {x: (1 - t) * a.intensity.get(x, 0.0) + t * b.intensity.get(x, 0.0) for x in types}
    keys = list(a.descriptors) + [k for k in b.descriptors if k not in a.descriptors]
    desc = {}
    for k in keys:
        da, db = a.descriptors.get(k), b.descriptors.get(k)
        if da is not None and db is not None and type(da) is type(db):
            desc[k] = _interp_descriptor(da, db, t)
        else:
            desc[k] = da if da is not None else db
    active = list(a.active) + [k for k in b.active if k not in a.active]
    attrs = {x: (a.attributes.get(x) if t < 0.5 else b.attributes.get(x)) or a.attributes.get(x) or b.attributes.get(x) or {} for x in types}
    nm = name or f"{a.name}~{b.name}@{t:g}"
    tables = _interpolated_tables(a, b, t, types, intensity)
    blend = Color(
        nm,
        types,
        intensity,
        desc,
        active,
        (1 - t) * a.area + t * b.area,
        attrs,
        None if calibrate else tables,
        {"interpolated": [a.name, b.name, t]},
        (a.graphs if t < 0.5 else b.graphs) or a.graphs or b.graphs,
    )
    if not calibrate:
        return blend
    ref = a.model or b.model
    kw: dict[str, Any] = {"iterations": BLEND_ITERATIONS}  # calibrate's keyword arguments
    if ref is not None:
        kw.update(ratio=ref.ratio, count=ref.count, sweeps=max(m.sweeps for m in (a.model, b.model) if m is not None))
    kw.update(calibrate_kwargs)
    key = (color_fingerprint(a), color_fingerprint(b), repr(t), json.dumps({k: repr(v) for k, v in kw.items()}, sort_keys=True))
    model = _BLEND_CACHE.get(key) if cache and rng is None else None
    if model is not None:
        _BLEND_CACHE.move_to_end(key)
        _BLEND_STATS["hits"] += 1
    else:
        _BLEND_STATS["misses"] += 1
        seed = int.from_bytes(hashlib.sha1("|".join(key).encode()).digest()[:8], "little")
        model = calibrate_model(blend, rng=rng if rng is not None else np.random.default_rng(seed), initial=tables, **kw)
        model.report["interpolated"] = {"from": a.name, "to": b.name, "t": t}
        if cache and rng is None:
            _BLEND_CACHE[key] = model
            while len(_BLEND_CACHE) > _BLEND_CACHE_SIZE:
                _BLEND_CACHE.popitem(last=False)
    blend.model = model
    return blend
