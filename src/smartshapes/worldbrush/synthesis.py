"""Distribution synthesis (thesis 3.3.2.1, Algorithm 2) and the calibration of a color's interactions.

:func:`synthesize` fills a synthesis zone D of a world with the element types of a color, in
type order (3.3.1.1), each type conditioned on the elements of lower types and on the elements
inside the influence zone (Fig. 3.18), with the Metropolis-Hastings kernel of
:mod:`smartshapes.worldbrush.mh` over a uniform grid.

The evaluation function (Eq. 3.3) is ``f_C(X) ∝ prod_x prod_{y lower or same type} h^{t(x),t(y)}(d)``
times a per-element factor from the graph and map correlation functions. The thesis sets h to
the color's normalised histogram. Used as is, the PCF of a clustered exemplar makes a Gibbs
interaction that clumps (redwood: kernel-PCF MAE 1.25 against 0.80 for random points after 60
sweeps, and spatstat's rmh reaches 21.6 after 2e5 steps), and the PCF of a regular one
over-packs (cells 0.13 against 0.09 calibrated). So a color's
pair interactions are *calibrated* (:func:`calibrate`): starting from ``h = g``, each iteration
synthesises the color in a calibration square with the very kernel and sweep count used for
painting, measures its histogram PCFs with the same estimator as the pipette, and updates
``h <- h (g_target / g_synth)^alpha`` (iterative Boltzmann inversion, Reith et al. 2003, with the
ratio smoothed over the PCF kernel's half-width); the iterate whose smoothed PCFs are closest
to the color's is kept; an iterate much worse than the best (a clustered color tipping into
collapse) restarts from the best tables with half the step. Bins below the first non-empty one
stay a hard core (h = 0). The starting arrangement X_0 has f(X_0) > 0 as Algorithm 2 requires
(sequential placement, :func:`mh.init_valid`). The graph
and map factors are the color's likelihood ratios, used directly: for independent elements an
intensity proportional to them reproduces those distributions exactly. They average to 1 over the
zone the color was learned from, so the count painted into D is ``lambda |D|`` times their mean
over D (rocks learned from a whole valley are denser in a corridor along the river).

Acceptance ratio (``ratio``) and count control (``count``), measured on the real data sets in
``bench/worldbrush_fidelity.py`` (5 seeds, kernel-PCF MAE of a paste 4x the exemplar's area):

* ``ratio="geyer-moller", count="fixed"`` (**default**): Geyer & Møller's birth and death ratios,
  each death paired with a birth so the count stays at ``lambda |D|``; the acceptance of the pair
  is ``prod h(v) / prod h(u)``. It meets every fidelity target with exact densities (MAE cells
  0.09, redwood 0.15, japanesepines 0.08 vs CSR 0.15; amacrine cross-PCF 0.031 vs CSR 0.070;
  copper W1 0.13 vs CSR 0.28 km), which is why it is the default.
* ``ratio="geyer-moller", count="free"``: births and deaths alternate with ``beta |D| / (n + 1)``;
  ``beta`` is calibrated too, but the count of a clustered color fluctuates like that of a Gibbs
  process near its critical point: redwood densities 0.83-1.09 (MAE 0.26), and the copper color
  (PCF + GCF) explodes to 4x its density.
* ``ratio="balanced"`` (Eq. 3.2, the thesis): ``R_b = min(1, prod h)``, ``R_d = max(0, 1 - prod h)``
  with no normalisation. A birth in an empty neighbourhood (prod = 1) is always accepted and such
  an element never dies, so the count is set by the number of iterations, not by the color:
  measured densities are 1.5 to 4 times the exemplar's (MAE cells 0.24, redwood 0.37).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush import mh
from smartshapes.worldbrush.descriptors import GCF, MCF, PCF, distance_field, pcf_histogram
from smartshapes.worldbrush.zones import Zone, rect_zone

__all__ = ["TypeModel", "SynthesisModel", "RATIOS", "COUNTS", "synthesize", "calibrate", "model_tables", "stochastic_round", "DEFAULT_SWEEPS"]

RATIOS = ("geyer-moller", "balanced")
COUNTS = ("fixed", "free")
DEFAULT_SWEEPS = 60
#: h floor outside the hard core, so a bin no exemplar pair fell in is unlikely, not forbidden
H_FLOOR = 0.02
H_CEIL = 20.0


def _mode(ratio: str, count: str) -> int:
    if ratio not in RATIOS:
        raise BadInput(f"acceptance ratio must be one of {', '.join(RATIOS)}, got {ratio!r}")
    if count not in COUNTS:
        raise BadInput(f"count control must be one of {', '.join(COUNTS)}, got {count!r}")
    if ratio == "geyer-moller":
        return mh.MODE_PAIR_GM if count == "fixed" else mh.MODE_FREE_GM
    return mh.MODE_PAIR_BALANCED if count == "fixed" else mh.MODE_FREE_BALANCED


def stochastic_round(x: float, rng: np.random.Generator) -> int:
    """floor(x) + Bernoulli(frac(x)): an unbiased integer count for an expected count x >= 0."""
    f = math.floor(x)
    return int(f + (rng.random() < x - f))


# =============================================================================================
# Models
# =============================================================================================


@dataclass
class TypeModel:
    """Synthesis model of one type: intensity, pair tables against itself and lower types, point factors.

    ``pairs[b] = (bin_width, h)`` with ``h`` (B,) the interaction with type ``b`` on
    ``[k w, (k+1) w)``; ``factors`` are GCF/MCF descriptors whose ``values`` multiply the density.
    """

    type: str
    intensity: float
    pairs: dict[str, tuple[float, np.ndarray]] = field(default_factory=dict)
    factors: list = field(default_factory=list)
    log_beta: float | None = None

    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "intensity": self.intensity,
            "pairs": {b: {"bin_width": w, "h": h} for b, (w, h) in self.pairs.items()},
            "factors": [f.to_dict() for f in self.factors],
            "log_beta": self.log_beta,
        }

    @classmethod
    def from_dict(cls, d: dict) -> TypeModel:
        from smartshapes.worldbrush.descriptors import descriptor_from_dict

        try:
            pairs = {str(b): (float(v["bin_width"]), np.asarray(v["h"], dtype=np.float64)) for b, v in d.get("pairs", {}).items()}
            lb = d.get("log_beta")
            return cls(str(d["type"]), float(d["intensity"]), pairs, [descriptor_from_dict(f) for f in d.get("factors", [])], None if lb is None else float(lb))
        except (KeyError, TypeError, ValueError) as e:
            raise BadInput(f"type model record is malformed ({type(e).__name__}: {e})") from None


@dataclass
class SynthesisModel:
    """The calibrated synthesis model of a color: one :class:`TypeModel` per painted type."""

    types: list[str]
    per_type: dict[str, TypeModel]
    ratio: str = "geyer-moller"
    count: str = "fixed"
    sweeps: int = DEFAULT_SWEEPS
    report: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "types": list(self.types),
            "per_type": {t: m.to_dict() for t, m in self.per_type.items()},
            "ratio": self.ratio,
            "count": self.count,
            "sweeps": self.sweeps,
            "report": self.report,
        }

    @classmethod
    def from_dict(cls, d: dict) -> SynthesisModel:
        try:
            m = cls(
                [str(t) for t in d["types"]],
                {str(t): TypeModel.from_dict(v) for t, v in d["per_type"].items()},
                str(d.get("ratio", "geyer-moller")),
                str(d.get("count", "fixed")),
                int(d.get("sweeps", DEFAULT_SWEEPS)),
                dict(d.get("report", {})),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise BadInput(f"synthesis model record is malformed ({type(e).__name__}: {e})") from None
        _mode(m.ratio, m.count)
        return m


def _hard_core(values: np.ndarray) -> int:
    """Number of leading bins with g = 0 (the hard core), at most B - 1."""
    nz = np.flatnonzero(np.asarray(values) > 0)
    return int(nz[0]) if len(nz) else len(values)


def initial_table(values: np.ndarray) -> np.ndarray:
    """h = g with the leading empty bins as a hard core and the rest clipped to [H_FLOOR, H_CEIL]."""
    v = np.asarray(values, dtype=np.float64)
    h = np.clip(v, H_FLOOR, H_CEIL)
    h[: _hard_core(v)] = 0.0
    return h


def model_tables(tm: TypeModel, local_types: list[str], *, temperature: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Kernel arrays of a type model: (logH (n_types, B), invw (n_types,), nb (n_types,), query radius)."""
    nt = len(local_types)
    B = max([len(h) for _, h in tm.pairs.values()] + [1])
    logH = np.zeros((nt, B))
    invw = np.ones(nt)
    nb = np.zeros(nt, dtype=np.int64)
    qr = 0.0
    for b, (w, h) in tm.pairs.items():
        if b not in local_types:
            continue
        k = local_types.index(b)
        with np.errstate(divide="ignore"):
            logH[k, : len(h)] = np.log(np.asarray(h, dtype=np.float64)) / temperature
        invw[k] = 1.0 / w
        nb[k] = len(h)
        qr = max(qr, w * len(h))
    return logH, invw, nb, qr


def _factor_field(factors: list, world, extent, *, max_side: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Raster of the summed log point factors (GCF, MCF) over ``extent`` (rows south to north)."""
    active = []
    for f in factors:
        if isinstance(f, GCF):
            segs = world.segments(f.graph) if f.graph in world.graph_types() else None
            if segs is not None and len(segs):
                active.append(f)
        elif isinstance(f, MCF) and f.map in world.maps:
            active.append(f)
    if not active:
        return np.zeros((1, 1)), np.array([0.0, 0.0, 1.0, 1.0])
    x0, x1, y0, y1 = extent
    res = min([f.bin_width / 2 for f in active if isinstance(f, GCF)] + [max(x1 - x0, y1 - y0) / max_side])
    res = max(res, max(x1 - x0, y1 - y0) / max_side)
    nx = max(2, int(math.ceil((x1 - x0) / res)) + 1)
    ny = max(2, int(math.ceil((y1 - y0) / res)) + 1)
    F = np.zeros((ny, nx))
    X, Y = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    for f in active:
        with np.errstate(divide="ignore"):
            logv = np.log(np.asarray(f.values, dtype=np.float64))
        if isinstance(f, GCF):
            d = distance_field(world.segments(f.graph), extent, (ny, nx))
            k = np.minimum((d / f.bin_width).astype(np.int64), len(logv) - 1)
            F += logv[k]
        else:
            v = world.maps[f.map].sample(X.ravel(), Y.ravel()).reshape(ny, nx)
            k = np.clip(np.searchsorted(f.edges, v, side="right") - 1, 0, len(logv) - 1)
            F += np.where(np.isfinite(v), logv[k], 0.0)
    geo = np.array([x0, y0, (x1 - x0) / (nx - 1), (y1 - y0) / (ny - 1)])
    return F, geo


# =============================================================================================
# One type in one zone
# =============================================================================================


def _run_type(
    fixed_xy: np.ndarray,
    fixed_kind: np.ndarray,
    zone: Zone,
    region_extent,
    t: int,
    tables,
    n_star: int,
    sweeps: int,
    mode: int,
    rng: np.random.Generator,
    *,
    field=(np.zeros((1, 1)), np.array([0.0, 0.0, 1.0, 1.0])),
    log_beta_area: float = 0.0,
    init: np.ndarray | None = None,
    displacement: float | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Synthesise type ``t`` in ``zone`` among fixed elements; returns (positions, mutable ids order, stats).

    ``init`` (m, 2) starts from given positions (the move tool) instead of ``n_star`` uniform ones.
    """
    logH, invw, nb, qr = tables
    x0, x1, y0, y1 = region_extent
    radii = [nb[s] / invw[s] for s in range(len(nb)) if nb[s] > 0]
    cell = mh.grid_cell_size(radii, region_extent)
    X0 = None if init is None else np.asarray(init, dtype=np.float64).reshape(-1, 2)
    n0 = n_star if X0 is None else len(X0)
    free = mode in (mh.MODE_FREE_GM, mh.MODE_FREE_BALANCED)
    cap_mut = max(16, 4 * n0 + 16) if free else max(1, n0)
    keep = nb[fixed_kind] > 0 if len(fixed_kind) else np.zeros(0, dtype=bool)
    FX, FK = fixed_xy[keep], fixed_kind[keep]
    grid = mh.layered_grid(region_extent, len(nb), cell, len(FX) + cap_mut)

    def cell_order(P):  # ids in cell order keep neighbours close in memory (2x faster steps at 10^5)
        return np.lexsort((np.floor((P[:, 1] - y0) / cell), np.floor((P[:, 0] - x0) / cell))) if len(P) else np.zeros(0, dtype=np.int64)

    fo = cell_order(FX)
    FX, FK = FX[fo], FK[fo]
    if len(FX):
        grid.insert_many(mh.layered_points(FX, FK, cell))
    F, fgeo = field
    g = grid.arrays()
    if init is None:
        # X_0 with f(X_0) > 0: sequential placement among 20 candidates per element (Algorithm 2)
        cand = zone.sample(rng, 20 * n_star + 16) if n_star > 0 else np.zeros((0, 2))
        mut_ids = np.zeros(n_star, dtype=np.int64)
        valid = mh.init_valid(g, int(t), logH, invw, nb, F, fgeo, np.ascontiguousarray(cand), n_star, mut_ids)
        perm = np.arange(n_star)
        X0 = g.pos[mut_ids, :2].copy() if n_star else np.zeros((0, 2))
    else:
        perm = cell_order(X0)
        mut_ids = grid.insert_many(mh.layered_points(X0[perm], t, cell)) if len(X0) else np.zeros(0, dtype=np.int64)
        valid = len(X0)
    mut = np.zeros(cap_mut, dtype=np.int64)
    mut[: len(mut_ids)] = mut_ids
    state = np.array([len(mut_ids), 0, 0, 0], dtype=np.int64)
    T = int(sweeps * max(len(X0), n_star))
    if T > 0 and (len(X0) > 0 or free):
        pick = rng.random(T)
        accept = rng.random(T)
        if mode == mh.MODE_DISPLACE:
            prop = rng.normal(0.0, float(displacement), (T, 2))
            zx0, zx1, zy0, zy1 = zone.extent
            box = np.array([zx0, zx1, zy0, zy1])
        else:
            prop = zone.sample(rng, T)
            box = np.zeros(4)
        mh.mh_run(g, int(t), logH, invw, nb, F, fgeo, mut, state, int(mode), float(log_beta_area), pick, accept, np.ascontiguousarray(prop), box)
    m = int(state[0])
    ids = mut[:m].copy()
    pos = g.pos[ids, :2].copy()
    stats = {"proposals": T, "births": int(state[1]), "deaths": int(state[2]), "moves": int(state[3]), "count": m, "valid_start": int(valid)}
    if mode == mh.MODE_DISPLACE:
        # final log ratio of each element among the others (for the move tool's discard threshold)
        lr = mh.log_ratio_at(g, logH, invw, nb, F, fgeo, pos, ids)
        stats["log_ratio"] = lr
        order = {int(i): int(perm[k]) for k, i in enumerate(mut_ids)}
        stats["origin"] = np.array([order[int(i)] for i in ids], dtype=np.int64)
    return pos, ids, stats


# =============================================================================================
# Public synthesis
# =============================================================================================


def _sample_attributes(attrs: dict | None, n: int, rng: np.random.Generator) -> dict:
    out = {}
    for key in ("angle", "radius", "mark"):
        vals = np.asarray((attrs or {}).get(key, []), dtype=np.float64)
        vals = vals[np.isfinite(vals)]
        out[key] = rng.choice(vals, n) if len(vals) and n else None
    return out


def synthesize(
    world,
    model: SynthesisModel,
    zone: Zone,
    *,
    influence: Zone | None = None,
    rng: np.random.Generator,
    sweeps: int | None = None,
    attributes: dict | None = None,
    intensity_scale: float = 1.0,
) -> tuple[object, dict]:
    """Fill ``zone`` of ``world`` with the model's types (replacing theirs inside it); returns (world, report).

    Parameters
    ----------
    world : World
    model : SynthesisModel
        A calibrated color model (:func:`calibrate`).
    zone : Zone
        The synthesis zone D: elements of the model's types inside it are replaced.
    influence : Zone, optional
        Elements inside it (and outside D) are fixed neighbours of the new ones; default none:
        only D's own elements count (Fig. 3.19 left).
    rng : numpy.random.Generator
    sweeps : int, optional
        Proposals per element (default the model's, i.e. the calibration's).
    attributes : dict type -> {"angle"|"radius"|"mark": values}, optional
        Values the new elements' attributes are drawn from (the color's exemplar values).
    intensity_scale : float
        Multiplies every type's intensity (1 by default).

    Returns
    -------
    world : World
        A new world; new elements have fresh ids.
    report : dict
        Per type: count, births/deaths/moves, proposals; and the elapsed seconds.
    """
    from smartshapes.worldbrush.world import World

    if not isinstance(world, World):
        raise BadInput(f"synthesize needs a World, got {type(world).__name__}")
    if zone.is_empty:
        raise BadInput("the synthesis zone is empty (zero area); draw a larger zone")
    if not zone.overlaps_extent(world.extent):
        raise BadInput(f"the synthesis zone {list(zone.extent)} lies outside the world extent {list(world.extent)}")
    t0 = time.perf_counter()
    mode = _mode(model.ratio, model.count)
    sweeps = int(model.sweeps if sweeps is None else sweeps)
    world = world.with_types(model.types)
    region = zone if influence is None else zone.union(influence)
    area = zone.area
    painted = [t for t in world.types if t in model.types]
    # replace: the painted types' elements inside D go
    drop = np.isin(world.kind, [world.type_index(t) for t in painted]) & zone.contains(world.xy)
    world = world.subset(~drop)
    report: dict = {"types": {}, "zone_area": area}
    rx0, rx1, ry0, ry1 = region.extent
    for tname in painted:
        tm = model.per_type[tname]
        t = world.type_index(tname)
        tables = model_tables(tm, world.types)
        in_region = region.contains(world.xy)
        field_ = _factor_field(tm.factors, world, (rx0, rx1, ry0, ry1))
        # graph/map factors are likelihood ratios (mean 1 over the zone the color was learned
        # from): the expected count in D is lambda |D| times their mean over D
        modulation = 1.0
        if field_[0].size > 1:
            with np.errstate(over="ignore"):
                modulation = float(np.mean(np.exp(mh.field_values(field_[0], field_[1], zone.sample(rng, 4096)))))
        n_star = stochastic_round(tm.intensity * intensity_scale * area * modulation, rng)
        lba = (tm.log_beta if tm.log_beta is not None else math.log(max(tm.intensity, 1e-300))) + math.log(area)
        pos, _, stats = _run_type(
            world.xy[in_region], world.kind[in_region], zone, (rx0, rx1, ry0, ry1), t, tables, n_star, sweeps, mode, rng, field=field_, log_beta_area=lba
        )
        att = _sample_attributes((attributes or {}).get(tname), len(pos), rng)
        world = world.added(pos, t, **att)
        stats["target"] = n_star
        stats["modulation"] = modulation
        report["types"][tname] = stats
    report["seconds"] = time.perf_counter() - t0
    return world, report


# =============================================================================================
# Calibration (iterative Boltzmann inversion of the pair tables)
# =============================================================================================


def _smooth(v: np.ndarray, half_bins: float, frozen: np.ndarray) -> np.ndarray:
    """Epanechnikov-weighted moving average over +-half_bins bins, ignoring frozen (hard-core) bins."""
    hb = int(math.floor(half_bins))
    if hb < 1:
        return v.copy()
    k = np.arange(-hb, hb + 1)
    wk = 1.0 - (k / (half_bins + 1.0)) ** 2
    B = len(v)
    idx = np.clip(np.arange(B)[:, None] + k[None, :], 0, B - 1)
    valid = ((np.arange(B)[:, None] + k[None, :]) >= 0) & ((np.arange(B)[:, None] + k[None, :]) < B) & ~frozen[idx]
    W = wk[None, :] * valid
    out = (W * v[idx]).sum(axis=1) / np.maximum(W.sum(axis=1), 1e-300)
    return np.where(frozen, v, out)


def calibrate(
    color,
    *,
    rng: np.random.Generator,
    ratio: str = "geyer-moller",
    count: str = "fixed",
    sweeps: int = DEFAULT_SWEEPS,
    iterations: int = 16,
    repeats: int = 2,
    alpha: float = 0.3,
    window_count: int = 300,
    max_window_elements: int = 6000,
    raw: bool = False,
    project=None,
) -> SynthesisModel:
    """Calibrate the pair interactions of ``color`` so that synthesis reproduces its PCFs.

    Parameters
    ----------
    color : Color
        A color from the pipette (its active PCF descriptors are the targets).
    rng : numpy.random.Generator
    ratio, count : str
        Acceptance ratio and count control the model will paint with (see the module docstring).
    sweeps : int
        Proposals per element, the same when painting.
    iterations, repeats : int
        Inversion iterations, and syntheses averaged per iteration.
    alpha : float
        Damping exponent of the update ``h <- h (g / g_synth)^alpha``.
    window_count : int
        Elements of the sparsest type in the calibration square (its side follows).
    max_window_elements : int
        Cap on all elements of the square (the side shrinks to respect it).
    raw : bool
        Skip the inversion: h = g (the thesis's reading; kept for comparisons).
    project : callable, optional
        ``project(descriptor, h) -> h`` applied to every table after each update (the piecewise
        Strauss model constrains the tables to constant pieces, :mod:`.strauss`).

    Returns
    -------
    SynthesisModel
        With ``report`` holding, per type, the kept iteration and its smoothed PCF error.
    """
    mode = _mode(ratio, count)
    t_start = time.perf_counter()
    types = list(color.types)
    lam = {t: float(color.intensity[t]) for t in types}
    if any(v <= 0 for v in lam.values()):
        empty = [t for t, v in lam.items() if v <= 0]
        raise BadInput(f"color {color.name!r} has no elements of type {', '.join(empty)}; learn it from a zone that holds some")
    lam_min = min(lam.values())
    side = math.sqrt(window_count / lam_min)
    total = sum(lam.values()) * side * side
    if total > max_window_elements:
        side *= math.sqrt(max_window_elements / total)
    window = rect_zone(0.0, 0.0, side, side)
    ext = (0.0, side, 0.0, side)
    per_type: dict[str, TypeModel] = {}
    placed_xy = np.zeros((0, 2))
    placed_k = np.zeros(0, dtype=np.int32)
    report: dict = {"window_side": side, "types": {}}
    for ti, t in enumerate(types):
        targets = [d for d in color.active_descriptors(t) if isinstance(d, PCF)]
        factors = [d for d in color.active_descriptors(t) if not isinstance(d, PCF)]
        proj = project if project is not None else (lambda d, h: h)
        tm = TypeModel(t, lam[t], {d.b: (d.bin_width, proj(d, initial_table(d.values))) for d in targets}, factors)
        n_star = stochastic_round(lam[t] * side * side, rng)
        frozen = {d.b: np.arange(d.n_bins) < _hard_core(d.values) for d in targets}
        tgt = {d.b: np.where(frozen[d.b], 0.0, np.maximum(d.values, H_FLOOR)) for d in targets}
        half = {d.b: 0.5 * 0.15 / math.sqrt(lam[d.b]) / d.bin_width for d in targets}

        def measure(tmod: TypeModel, seed_rng) -> tuple[dict, float, np.ndarray]:
            tables = model_tables(tmod, types)
            acc = {d.b: np.zeros(d.n_bins) for d in targets}
            counts = []
            last = np.zeros((0, 2))
            for _ in range(repeats):
                pos, _, st = _run_type(placed_xy, placed_k, window, ext, ti, tables, n_star, sweeps, mode, seed_rng, log_beta_area=(tmod.log_beta or math.log(lam[t])) + math.log(side * side))
                counts.append(len(pos))
                last = pos
                for d in targets:
                    other = None if d.b == t else placed_xy[placed_k == types.index(d.b)]
                    if len(pos) < 2 or (other is not None and len(other) == 0):
                        continue
                    acc[d.b] += pcf_histogram(pos, window, d.bin_width, d.n_bins, points_b=other).values
            return {b: v / repeats for b, v in acc.items()}, float(np.mean(counts)), last

        def error(gs: dict) -> float:
            if not gs:
                return 0.0
            e = [np.abs(_smooth(gs[b], half[b], frozen[b]) - _smooth(tgt[b], half[b], frozen[b]))[~frozen[b]].mean() for b in gs if (~frozen[b]).any()]
            if not e:
                return 0.0
            return float(np.mean(e))

        best = (math.inf, None, -1, math.nan, None)
        history = []
        n_iter = 1 if raw or not targets else iterations
        tm.log_beta = math.log(lam[t]) if count == "free" else None
        step = alpha
        for it in range(n_iter):
            gs, nbar, _ = measure(tm, rng)
            err = error(gs)
            if count == "free":
                err += abs(nbar / max(n_star, 1) - 1.0)
            history.append(round(err, 5))
            if err < best[0]:
                best = (err, TypeModel(t, lam[t], {b: (w, h.copy()) for b, (w, h) in tm.pairs.items()}, factors, tm.log_beta), it, nbar, gs)
            elif err > 1.25 * best[0] and best[1] is not None:
                # overshoot (a clustered color near its collapse): back to the best tables, smaller steps
                tm = TypeModel(t, lam[t], {b: (w, h.copy()) for b, (w, h) in best[1].pairs.items()}, factors, best[1].log_beta)
                gs = best[4]
                step *= 0.5
            if raw:
                break
            for d in targets:
                w, h = tm.pairs[d.b]
                ratio_b = (tgt[d.b] + 1e-2) / (gs[d.b] + 1e-2)
                ratio_b = _smooth(ratio_b, half[d.b], frozen[d.b])
                h = np.where(frozen[d.b], 0.0, np.clip(h * ratio_b**step, H_FLOOR / 2, H_CEIL))
                tm.pairs[d.b] = (w, proj(d, h))
            if count == "free":
                tm.log_beta += 0.7 * math.log(np.clip(max(n_star, 1) / max(nbar, 1.0), 0.5, 2.0))
        chosen = best[1] if best[1] is not None else tm
        per_type[t] = chosen
        report["types"][t] = {"iteration": best[2], "error": best[0], "history": history, "count_ratio": best[3] / max(n_star, 1)}
        # the calibrated pattern of t becomes a fixed lower type for the next types
        pos, _, _ = _run_type(placed_xy, placed_k, window, ext, ti, model_tables(chosen, types), n_star, sweeps, mode, rng, log_beta_area=(chosen.log_beta or math.log(lam[t])) + math.log(side * side))
        placed_xy = np.vstack([placed_xy, pos])
        placed_k = np.concatenate([placed_k, np.full(len(pos), ti, dtype=np.int32)])
    report["seconds"] = time.perf_counter() - t_start
    report["raw"] = bool(raw)
    return SynthesisModel(types, per_type, ratio, count, int(sweeps), report)
