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
(sequential placement, :func:`mh.init_valid`).

Stability (issue 14). An attractive pairwise model is not stable: its density grows without
bound as elements pile up, and a chain that matched its target after some sweeps keeps
clustering (bramblecanes: PCF error 0.2 after 45 sweeps, 6.8 after 120), so the result depended on
the seed. Two changes make every seed paint alike:

* **Geyer saturation** (:func:`saturation_level`, :func:`mh.mh_run`): an element's attraction
  (the positive part of its ``log h`` sum) is capped at :data:`SATURATION` times the mean
  attraction of an element of a pattern with the target PCFs. The capped density is bounded, and
  since the cap scales with the tables, it bounds the clustering itself: at stationarity elements
  gather until about the cap, i.e. until about 1.4 times the target's mean attraction (kappa = 1
  is stable but too stiff to reproduce clusters of varied sizes, error plateau 0.53 on
  bramblecanes; kappa = 2 lets the clustering double, and the chain drifts past its target);
* **converged-descriptor stopping** (:class:`Convergence`): synthesis measures its PCFs every few
  sweeps, stops when they no longer approach the target and returns the best state seen;
  calibration runs the very same rule, so the tables are tuned for the state painting returns;
* **descriptor descent** (:func:`mh.descriptor_polish`, painting only): a small synthesis (fewer
  than ``Convergence.min_elements`` elements, where the PCF of one realisation is noisy) ends
  with :data:`POLISH_SWEEPS` sweeps of greedy moves that bring its smoothed PCFs closer to the
  targets, as Öztireli & Gross (2012) synthesise by matching the PCF, from the best state of the
  chosen chain. Measured on copper (67 elements pasted over 4x its area, 20 seeds): median error
  0.19 -> 0.04, worst seed 0.32 -> 0.06. Calibration does not run it (its tables must make the
  chain itself reproduce the targets, as large syntheses are not polished).

The graph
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

import functools
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush import mh
from smartshapes.worldbrush.descriptors import GCF, MCF, PCF, distance_field, factor_pcf, pcf_histogram
from smartshapes.worldbrush.zones import Zone, rect_zone

__all__ = [
    "TypeModel",
    "SynthesisModel",
    "Convergence",
    "DEFAULT_CONVERGENCE",
    "SATURATION",
    "saturation_level",
    "model_intensities",
    "RATIOS",
    "COUNTS",
    "synthesize",
    "calibrate",
    "model_tables",
    "stochastic_round",
    "DEFAULT_SWEEPS",
]

RATIOS = ("geyer-moller", "balanced")
COUNTS = ("fixed", "free")
DEFAULT_SWEEPS = 60
#: threads for the independent chains of one type (the machine's cores, at most 4)
CHAIN_THREADS = max(1, min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)))
#: random pairs per bin of the factors' own PCF in a painted zone (:func:`_factor_targets`)
FACTOR_PCF_PAINT_SAMPLES = 250
#: sweeps of the descriptor descent that ends a small painted synthesis (:func:`mh.descriptor_polish`)
POLISH_SWEEPS = 10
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
    ``saturation`` is the Geyer cap on an element's attraction (:func:`mh.mh_run`; None: none,
    the pairwise model), ``targets[b] = (bin_width, g)`` the PCFs the tables were calibrated to
    (the convergence test of painting compares the synthesis with them; None: fixed sweeps).
    """

    type: str
    intensity: float
    pairs: dict[str, tuple[float, np.ndarray]] = field(default_factory=dict)
    factors: list = field(default_factory=list)
    log_beta: float | None = None
    saturation: float | None = None
    targets: dict[str, tuple[float, np.ndarray]] | None = None

    def copy(self) -> TypeModel:
        return TypeModel(
            self.type,
            self.intensity,
            {b: (w, np.array(h, dtype=np.float64)) for b, (w, h) in self.pairs.items()},
            list(self.factors),
            self.log_beta,
            self.saturation,
            None if self.targets is None else dict(self.targets),
        )

    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "intensity": self.intensity,
            "pairs": {b: {"bin_width": w, "h": h} for b, (w, h) in self.pairs.items()},
            "factors": [f.to_dict() for f in self.factors],
            "log_beta": self.log_beta,
            "saturation": self.saturation,
            "targets": None if self.targets is None else {b: {"bin_width": w, "g": g} for b, (w, g) in self.targets.items()},
        }

    @classmethod
    def from_dict(cls, d: dict) -> TypeModel:
        from smartshapes.worldbrush.descriptors import descriptor_from_dict

        try:
            pairs = {str(b): (float(v["bin_width"]), np.asarray(v["h"], dtype=np.float64)) for b, v in d.get("pairs", {}).items()}
            lb = d.get("log_beta")
            sat = d.get("saturation")
            tg = d.get("targets")
            targets = None if tg is None else {str(b): (float(v["bin_width"]), np.asarray(v["g"], dtype=np.float64)) for b, v in tg.items()}
            return cls(
                str(d["type"]),
                float(d["intensity"]),
                pairs,
                [descriptor_from_dict(f) for f in d.get("factors", [])],
                None if lb is None else float(lb),
                None if sat is None else float(sat),
                targets,
            )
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


#: Geyer saturation factor: an element's attraction is capped at this many times the mean
#: attraction of an element of a pattern with the target PCFs (:func:`saturation_level`)
SATURATION = 1.4


def saturation_level(tm: TypeModel, intensities: dict[str, float], kappa: float) -> float | None:
    """The attraction cap of a type model: ``kappa`` times the mean attraction under its target PCFs.

    ``mean A = sum_b c_b lambda_b sum_k g_b(k) ring_k max(log h_b(k), 0)`` with ``ring_k`` the area
    of bin k's annulus and ``c_b = 1/2`` for the type itself, 1 for a lower type (the attraction
    :func:`mh.mh_run` saturates): the expected attraction of an element whose neighbourhood has
    the target PCFs. None (no cap) when kappa is infinite, there are no targets or no attraction.
    """
    if not math.isfinite(kappa) or not tm.targets:
        return None
    if kappa <= 0:
        raise BadInput(f"saturation factor must be > 0, got {kappa}")
    mean = 0.0
    for b, (w, h) in tm.pairs.items():
        tg = tm.targets.get(b)
        if tg is None or b not in intensities:
            continue
        n = min(len(h), len(tg[1]))
        k = np.arange(n)
        ring = np.pi * w * w * ((k + 1.0) ** 2 - k**2)
        with np.errstate(divide="ignore"):
            phi = np.maximum(np.log(np.maximum(np.asarray(h[:n], dtype=np.float64), 1e-300)), 0.0)
        c = 0.5 if b == tm.type else 1.0
        mean += c * intensities[b] * float(np.sum(np.maximum(tg[1][:n], 0.0) * ring * phi))
    return float(kappa * mean) if mean > 0 else None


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


def _start_table(d: PCF, initial, t: str) -> np.ndarray:
    """The inversion's first table for descriptor d: ``initial``'s when it has one on d's bins, else h = g."""
    h0 = initial_table(d.values)
    tm = None if initial is None else initial.per_type.get(t)
    pair = None if tm is None else tm.pairs.get(d.b)
    if pair is None or len(pair[1]) != d.n_bins or not math.isclose(pair[0], d.bin_width, rel_tol=1e-9):
        return h0
    h = np.clip(np.asarray(pair[1], dtype=np.float64), H_FLOOR / 2, H_CEIL)
    h[: _hard_core(d.values)] = 0.0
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


def model_intensities(model) -> dict[str, float]:
    """Intensity of every type of a synthesis model (elements per unit area)."""
    return {t: float(m.intensity) for t, m in model.per_type.items()}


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


@dataclass
class Convergence:
    """When Metropolis-Hastings stops: the descriptors have converged (issue 14).

    Every ``check`` sweeps (proposals per element) the synthesised type's PCFs against every
    interacting type are estimated inside the synthesis zone D -- pair counts per distance bin
    (:func:`mh.neighbour_hist`) over the counts of a Poisson pattern, with D's isotropised set
    covariance as edge correction (exact for rectangles, first order in the perimeter otherwise;
    the pipette's estimator, :func:`descriptors.pcf_histogram`) -- and their distance E to the
    color's target PCFs is taken as the calibration does (smoothed over the PCF kernel's
    half-width, mean absolute difference outside the hard core). Synthesis stops once
    ``min_sweeps`` are done and E has not improved on its best by more than ``rel_tol`` (relative)
    for ``patience`` checks in a row, or after the most sweeps it is given. The state returned
    is the best one seen.

    Why the best and not the last: for a clustered color the distance along the chain has a
    minimum, then grows as clusters keep attracting (measured on bramblecanes: E 0.2 after 45
    sweeps, 6.8 after 120 with the pairwise model; bounded near 1.2 with the Geyer saturation,
    still above the minimum). Calibration measures the very same state (:func:`calibrate` runs
    this rule), so the tables are tuned for it, and every seed and zone size stops at its own
    minimum instead of wherever a fixed sweep count leaves it: that, with the saturation, is
    what keeps the worst seed close to the median one. Below ``min_elements`` elements E is too
    noisy to stop on: every sweep is run, ``chains(n)`` independent chains are run (together about
    ``chain_elements`` elements), and the best state of the best chain is returned (below ``min_tracked`` elements, the last state).
    """

    check: int = 4
    min_sweeps: int = 8
    patience: int = 2
    rel_tol: float = 0.01
    min_elements: int = 1000
    min_tracked: int = 20
    chain_elements: int = 2000
    max_chains: int = 8

    def chains(self, n: int) -> int:
        """Independent chains for a synthesis of n elements: enough to hold ``chain_elements`` together, at most ``max_chains``."""
        if n < self.min_tracked or n >= self.min_elements:
            return 1
        return int(np.clip(math.ceil(self.chain_elements / max(n, 1)), 1, self.max_chains))

    def converged(self, history: list[float]) -> bool:
        """Whether the distances ``history`` (one per check) have stopped improving (see the class docstring)."""
        p = int(self.patience)
        if len(history) <= p:
            return False
        before = min(history[:-p])
        return min(history[-p:]) > before * (1.0 - self.rel_tol)


DEFAULT_CONVERGENCE = Convergence()


def _targets_array(tm, local_types: list[str], nb: np.ndarray, lam: dict | None = None):
    """(g_target (n_types, B), frozen (n_types, B) bool, half-widths (n_types,)) of a type model's targets, or None."""
    if not tm.targets:
        return None
    nt, B = len(local_types), max(1, int(nb.max()) if len(nb) else 1)
    G = np.full((nt, B), np.nan)
    frozen = np.ones((nt, B), dtype=bool)
    half = np.zeros(nt)
    for b, (w, gv) in tm.targets.items():
        if b not in local_types:
            continue
        k = local_types.index(b)
        hw, h = tm.pairs.get(b, (None, None))
        if h is None:
            continue
        n = min(len(gv), nb[k])
        G[k, :n] = gv[:n]
        frozen[k, :n] = np.asarray(h[:n]) <= 0.0
        lam_b = (lam or {}).get(b, tm.intensity)
        half[k] = kernel_half_bins(lam_b, w)
    return G, frozen, half


def _factor_targets(targets, tm, world, zone: Zone, fields: dict, nb: np.ndarray):
    """The stopping rule's targets in a zone where the point factors vary: ``g_target(r) c(r)``.

    A color's PCFs of types that follow a graph or a map are the excess over what the factors
    produce (:func:`color._inhomogeneous_pcfs`); the stopping rule measures the plain PCF of the
    painted zone, which also holds the factors' own concentration ``c(r)``
    (:func:`descriptors.factor_pcf`, here with the factor rasters of this world and zone). Without
    it the best state is the uniform start (measured: a road village painted with 25 % of the
    houses beyond the road's band).
    """
    G, frozen, half = targets

    def v_of(fld):
        F, geo = fld
        if F.size <= 1:
            return None
        return lambda Q: np.exp(mh.field_values(F, geo, np.ascontiguousarray(Q, dtype=np.float64)))

    ones = lambda Q: np.ones(len(Q))  # noqa: E731
    va = v_of(fields[tm.type])
    G = G.copy()
    for b, (w, gv) in tm.targets.items():
        if b not in world.types:
            continue
        k = world.types.index(b)
        if b == tm.type:
            vb = va
        else:
            vb = v_of(fields[b]) if b in fields else None
        if va is None and vb is None:
            continue
        n = min(len(gv), int(nb[k]), G.shape[1])
        if n > 0:
            G[k, :n] = G[k, :n] * factor_pcf(zone, w, n, va or ones, vb or ones, samples=FACTOR_PCF_PAINT_SAMPLES)
    return G, frozen, half


def _zone_covariance(zone: Zone, r: np.ndarray) -> np.ndarray:
    """Isotropised set covariance of a zone at r: exact for rectangles, else ``|D| - r P / pi + r^2 / pi`` (P its perimeter)."""
    if zone.rect is not None:
        from smartshapes.worldbrush.descriptors import isotropic_set_covariance

        return isotropic_set_covariance(zone, r)
    P = float(zone.geometry.length)
    return np.maximum(zone.area - r * P / np.pi + r * r / np.pi, 0.0)


class _DescriptorError:
    """Smoothed mean |g - g_target| over the interacting types (see :class:`Convergence`), for one zone.

    ``counts[s, k]``: ordered pairs (synthesised element, type-s element inside the zone) in bin
    k; ``n_in[s]`` the type-s elements inside the zone. The PCF estimate is the isotropised one,
    ``counts / (n n_s ring_k gamma(r_k) / |D|^2)`` (``n_s = n - 1`` for the type itself); bins
    whose set covariance is below a fifth of the zone's area are left out. The per-bin
    normalisation and the smoothed targets are computed once per zone.
    """

    def __init__(self, t: int, invw: np.ndarray, nb: np.ndarray, zone: Zone, targets):
        G, frozen, half = targets
        self.t = int(t)
        self.area = zone.area
        self.rows = []
        for s in range(G.shape[0]):
            B = int(nb[s])
            if B == 0:
                continue
            ok = ~frozen[s, :B] & np.isfinite(G[s, :B])
            if not ok.any():
                continue
            w = 1.0 / invw[s]
            edges = np.arange(B + 1) * w
            ring = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
            gam = _zone_covariance(zone, 0.5 * (edges[:-1] + edges[1:]))
            use = ok & (gam >= 0.2 * self.area)
            if not use.any():
                continue
            fz = ~ok
            tg = _smooth(np.where(ok, G[s, :B], 0.0), half[s], fz)
            self.rows.append((s, B, ring * gam / (self.area * self.area), half[s], fz, tg, use))

    def linear(self, counts: np.ndarray, n: int, n_in: np.ndarray):
        """The distance as linear maps of the pair counts, for :func:`mh.descriptor_polish`.

        Returns ``(rows, Mu, tgu, nuse, cur, noise)``: the neighbour type of each row (R,), the
        map from a row's pair counts to its smoothed estimate at the used bins (R, U, B), the
        smoothed targets there (R, U), how many bins each row uses (R,), the current estimate
        (R, U), and the distance a pattern *with* the target PCFs would still show through the
        estimator's own noise (below it a descent fits noise): pair counts per bin taken as
        Poisson with the target's mean (an ordered same-type pair counted twice), so the smoothed
        estimate at bin i has variance ``sum_j Mu_ij^2 f g_j / c_j`` and an expected absolute
        deviation ``sqrt(2 / pi)`` times its square root. None when no row can be estimated.
        """
        out = []
        noise = []
        for s, B, norm, half, fz, tg, use in self.rows:
            ns = (n - 1) if s == self.t else n_in[s]
            if ns <= 0 or n <= 0:
                continue
            S = smoothing_matrix(B, half, fz)
            c = 1.0 / np.maximum(n * ns * norm, 1e-300)
            M = S[use] * c[None, :]
            out.append((s, M, tg[use], M @ counts[s, :B]))
            var = (M * M) @ (np.maximum(tg, 0.0) / c) * (2.0 if s == self.t else 1.0)
            noise.append(float(np.sqrt(2.0 / np.pi) * np.sqrt(var).mean()))
        if not out:
            return None
        R, U, B = len(out), max(len(o[2]) for o in out), max(o[1].shape[1] for o in out)
        Mu, tgu, cur = np.zeros((R, U, B)), np.zeros((R, U)), np.zeros((R, U))
        for r, (_, M, tg, c0) in enumerate(out):
            Mu[r, : M.shape[0], : M.shape[1]] = M
            tgu[r, : len(tg)] = tg
            cur[r, : len(c0)] = c0
        rows = np.array([o[0] for o in out], dtype=np.int64)
        nuse = np.array([len(o[2]) for o in out], dtype=np.int64)
        return rows, Mu, tgu, nuse, cur, float(np.mean(noise))

    def __call__(self, counts: np.ndarray, n: int, n_in: np.ndarray) -> float:
        errs = []
        for s, B, norm, half, fz, tg, use in self.rows:
            ns = (n - 1) if s == self.t else n_in[s]
            if ns <= 0 or n <= 0:
                continue
            est = counts[s, :B] / np.maximum(n * ns * norm, 1e-300)
            errs.append(float(np.abs(_smooth(est, half, fz) - tg)[use].mean()))
        return float(np.mean(errs)) if errs else 0.0


def _chain(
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
    saturation: float | None = None,
    targets=None,
    convergence: Convergence | None = None,
    polish: bool = False,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """One Metropolis-Hastings chain of :func:`_run_type`; stats["error"] is its best distance to the targets (inf untracked).

    With ``polish``, a small synthesis (fewer than ``convergence.min_elements`` elements, fixed
    count, no point factors) ends with :data:`POLISH_SWEEPS` sweeps of a greedy descent on that
    distance from its best state (:func:`mh.descriptor_polish`).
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
    fixed_ids = grid.insert_many(mh.layered_points(FX, FK, cell)) if len(FX) else np.zeros(0, dtype=np.int64)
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
    sat = math.inf if saturation is None else float(saturation)
    A, dA, mark, touched, ctr = mh.saturation_work(g.pos.shape[0])
    same = np.concatenate([fixed_ids[FK == t], mut_ids]).astype(np.int64)
    if mode in (mh.MODE_PAIR_GM, mh.MODE_FREE_GM, mh.MODE_DISPLACE):
        mh.attraction_init(g, int(t), logH, invw, nb, same, A)
    n_el = max(len(X0), n_star)
    T = int(sweeps * n_el)
    if mode == mh.MODE_DISPLACE:
        zx0, zx1, zy0, zy1 = zone.extent
        box = np.array([zx0, zx1, zy0, zy1])
    else:
        box = np.zeros(4)

    def run(n_prop: int) -> None:
        pick = rng.random(n_prop)
        accept = rng.random(n_prop)
        prop = rng.normal(0.0, float(displacement), (n_prop, 2)) if mode == mh.MODE_DISPLACE else zone.sample(rng, n_prop)
        mh.mh_run(
            g,
            int(t),
            logH,
            invw,
            nb,
            F,
            fgeo,
            mut,
            state,
            int(mode),
            float(log_beta_area),
            pick,
            accept,
            np.ascontiguousarray(prop),
            box,
            sat,
            A,
            dA,
            mark,
            touched,
            ctr,
        )

    conv = convergence
    history: list[float] = []
    done = 0.0
    best_state = None
    if T > 0 and (len(X0) > 0 or free):
        if conv is None or targets is None or n_el < conv.min_tracked:
            run(T)
            done = float(sweeps)
        else:
            err_of = _DescriptorError(int(t), invw, nb, zone, targets)
            inside = np.zeros(g.pos.shape[0], dtype=np.bool_)
            if len(fixed_ids):
                inside[fixed_ids] = zone.contains(FX)
            inside[mut[: max(int(state[0]), 0)]] = True
            n_in = np.bincount(FK[inside[fixed_ids]], minlength=len(nb)).astype(np.int64) if len(fixed_ids) else np.zeros(len(nb), dtype=np.int64)
            best = math.inf
            while done < sweeps:
                k = min(conv.check, sweeps - done)
                run(int(k * n_el))
                done += k
                if done < conv.min_sweeps and done < sweeps:
                    continue
                m = int(state[0])
                ids = mut[:m].copy()
                P = np.ascontiguousarray(g.pos[ids, :2])
                inside[ids] = True  # births (free modes) are inside the zone too
                e = err_of(mh.neighbour_hist(g, P, ids, invw, nb, inside, np.zeros(logH.shape)), m, n_in)
                history.append(round(e, 5))
                if e < best:
                    best = e
                    best_state = (ids, P.copy(), done)
                if n_el >= conv.min_elements and conv.converged(history):
                    break
    polishable = polish and best_state is not None and mode == mh.MODE_PAIR_GM and n_el < conv.min_elements and F.size == 1 and n_in[t] == 0
    if best_state is not None and best_state[2] != done and (mode == mh.MODE_DISPLACE or polishable):
        # the grid back at the best state (its ids never die in these modes): the move tool reads
        # its ratios there, and the descent starts from it
        grid.move_many(best_state[0], mh.layered_points(best_state[1], t, cell))
    m = int(state[0]) if best_state is None else len(best_state[0])
    ids = mut[:m].copy() if best_state is None else best_state[0]
    pos = g.pos[ids, :2].copy() if best_state is None else best_state[1]
    stats = {
        "proposals": int(done * n_el),
        "sweeps": done,
        "births": int(state[1]),
        "deaths": int(state[2]),
        "moves": int(state[3]),
        "count": m,
        "valid_start": int(valid),
        "convergence": history,
        "best_sweeps": None if best_state is None else best_state[2],
        "error": min(history) if history else math.inf,
    }
    if mode == mh.MODE_DISPLACE:
        # final log ratio of each element among the others (for the move tool's discard threshold)
        lr = mh.log_ratio_at(g, logH, invw, nb, F, fgeo, pos, ids)
        stats["log_ratio"] = lr
        order = {int(i): int(perm[k]) for k, i in enumerate(mut_ids)}
        stats["origin"] = np.array([order[int(i)] for i in ids], dtype=np.int64)
    if polishable:

        def finish() -> tuple[np.ndarray, float]:
            """The descriptor descent from this chain's best state: (positions, distance to the targets)."""
            lin = err_of.linear(
                mh.neighbour_hist(g, np.ascontiguousarray(g.pos[ids, :2]), ids, invw, nb, inside, np.zeros(logH.shape)), len(ids), n_in
            )
            if lin is None:
                return pos, stats["error"]
            n_pol = int(POLISH_SWEEPS * len(ids))
            step = 2.0 / invw[t]  # the small moves: about two bins of the type's own PCF
            prop = np.column_stack([zone.sample(rng, n_pol), rng.normal(0.0, step, (n_pol, 2))])
            moves, _ = mh.descriptor_polish(g, int(t), logH, invw, nb, F, fgeo, ids, inside, *lin, rng.random((n_pol, 2)), prop, zone.ring_edges())
            stats["polish_moves"], stats["polish_floor"] = int(moves), lin[-1]
            P = g.pos[ids, :2].copy()
            return P, err_of(mh.neighbour_hist(g, np.ascontiguousarray(P), ids, invw, nb, inside, np.zeros(logH.shape)), len(ids), n_in)

        stats["finish"] = finish
    return pos, ids, stats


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
    init: np.ndarray | None = None,
    targets=None,
    convergence: Convergence | None = None,
    **kwargs,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Synthesise type ``t`` in ``zone`` among fixed elements; returns (positions, mutable ids order, stats).

    ``init`` (m, 2) starts from given positions (the move tool) instead of ``n_star`` uniform ones.
    ``saturation`` caps each element's attraction (:func:`mh.mh_run`). With ``targets`` (from
    :func:`_targets_array`) and ``convergence``, ``sweeps`` is the most that is run and the chain
    stops when its descriptors have converged (:class:`Convergence`); a synthesis of fewer than
    ``convergence.min_elements`` elements runs ``convergence.chains(n)`` independent chains and
    keeps the one closest to its targets (a small pattern's descriptors vary much between
    realisations; together the chains hold about ``min_elements`` elements).
    """
    n_el = n_star if init is None else len(init)
    R = 1 if (convergence is None or targets is None or init is not None) else convergence.chains(n_el)

    def one(chain_rng):
        pos, ids, stats = _chain(
            fixed_xy,
            fixed_kind,
            zone,
            region_extent,
            t,
            tables,
            n_star,
            sweeps,
            mode,
            chain_rng,
            init=init,
            targets=targets,
            convergence=convergence,
            **kwargs,
        )
        finish = stats.pop("finish", None)
        if finish is not None:  # every chain is polished, then the closest is kept
            pos, e = finish()
            stats["chain_error"], stats["error"] = stats["error"], e
        return pos, ids, stats

    if R == 1:
        outs = [one(rng)]
    else:
        # independent chains, each with its own stream spawned from rng (the result does not depend
        # on the threads' order); the MH kernel releases the GIL, so they share the machine's cores
        streams = rng.spawn(R)
        workers = min(R, CHAIN_THREADS)
        if workers > 1:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="smartshapes-mh") as ex:
                outs = list(ex.map(one, streams))
        else:
            outs = [one(s) for s in streams]
    best = None
    for out in outs:
        if best is None or out[2]["error"] < best[2]["error"]:
            best = out
    best[2]["chains"] = R
    return best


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
    convergence: Convergence | None = DEFAULT_CONVERGENCE,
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
    convergence : Convergence or None
        When Metropolis-Hastings stops (default: when the descriptors have converged, at most
        ``sweeps``); None runs ``sweeps`` exactly.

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
    fields: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for tname in painted:
        tm = model.per_type[tname]
        t = world.type_index(tname)
        tables = model_tables(tm, world.types)
        in_region = region.contains(world.xy)
        # the factor rasters depend on the graphs and maps only: one per type, reused by the later types' targets
        field_ = fields[tname] = _factor_field(tm.factors, world, (rx0, rx1, ry0, ry1))
        # graph/map factors are likelihood ratios (mean 1 over the zone the color was learned
        # from): the expected count in D is lambda |D| times their mean over D
        modulation = 1.0
        if field_[0].size > 1:
            with np.errstate(over="ignore"):
                modulation = float(np.mean(np.exp(mh.field_values(field_[0], field_[1], zone.sample(rng, 4096)))))
        n_star = stochastic_round(tm.intensity * intensity_scale * area * modulation, rng)
        lba = (tm.log_beta if tm.log_beta is not None else math.log(max(tm.intensity, 1e-300))) + math.log(area)
        targets = _targets_array(tm, world.types, tables[2], model_intensities(model))
        if targets is not None:
            targets = _factor_targets(targets, tm, world, zone, fields, tables[2])
        pos, _, stats = _run_type(
            world.xy[in_region],
            world.kind[in_region],
            zone,
            (rx0, rx1, ry0, ry1),
            t,
            tables,
            n_star,
            sweeps,
            mode,
            rng,
            field=field_,
            log_beta_area=lba,
            saturation=tm.saturation,
            targets=targets,
            convergence=convergence,
            polish=POLISH_SWEEPS > 0,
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


def kernel_half_bins(intensity: float, bin_width: float, stoyan: float = 0.15) -> float:
    """Half-width, in bins, of the PCF kernel the histograms are compared through: Stoyan's ``c / sqrt(lambda_b)``.

    The pipette's and the fidelity measure's kernel PCF (:func:`descriptors.pcf_kernel`) average
    over an Epanechnikov kernel of this half-width, so the calibration, the stopping rule and
    :func:`analysis.color_target_error` smooth the histograms over the same width (until
    2026-12-22 they used half of it: on copper, 67 points, the chains were then selected on
    histogram noise the kernel estimate averages out, and the worst of 20 seeds was 1.89x the
    median, against 1.32x with the kernel's width).
    """
    return stoyan / math.sqrt(max(float(intensity), 1e-300)) / float(bin_width)


def smoothing_matrix(n_bins: int, half_bins: float, frozen: np.ndarray) -> np.ndarray:
    """(B, B) linear map of :func:`_smooth`: row i averages the bins within +-half_bins of i with Epanechnikov weights.

    Frozen (hard-core) bins are left out of every average, and a frozen bin's row is the identity.
    The matrices are cached (calibration and the stopping rule smooth on the same few bin sets);
    the returned array is read-only.
    """
    frozen = np.asarray(frozen, dtype=bool)
    return _smoothing_matrix(int(n_bins), float(half_bins), frozen.tobytes())


@functools.lru_cache(maxsize=256)
def _smoothing_matrix(B: int, half_bins: float, frozen_bytes: bytes) -> np.ndarray:
    frozen = np.frombuffer(frozen_bytes, dtype=bool)
    M = np.zeros((B, B))
    hb = int(math.floor(half_bins))
    if hb < 1:
        np.fill_diagonal(M, 1.0)
        M.flags.writeable = False
        return M
    k = np.arange(-hb, hb + 1)
    wk = 1.0 - (k / (half_bins + 1.0)) ** 2
    j = np.arange(B)[:, None] + k[None, :]
    valid = (j >= 0) & (j < B)
    valid[valid] &= ~frozen[j[valid]]
    W = wk[None, :] * valid
    W /= np.maximum(W.sum(axis=1, keepdims=True), 1e-300)
    rows = np.broadcast_to(np.arange(B)[:, None], j.shape)
    np.add.at(M, (rows[valid], j[valid]), W[valid])
    M[frozen] = 0.0
    M[np.flatnonzero(frozen), np.flatnonzero(frozen)] = 1.0
    M.flags.writeable = False
    return M


def _smooth(v: np.ndarray, half_bins: float, frozen: np.ndarray) -> np.ndarray:
    """Epanechnikov-weighted moving average over +-half_bins bins, ignoring frozen (hard-core) bins (:func:`smoothing_matrix`)."""
    return smoothing_matrix(len(v), half_bins, frozen) @ v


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
    saturation: float | None = None,
    convergence: Convergence | None = DEFAULT_CONVERGENCE,
    initial: SynthesisModel | None = None,
    patience: int | None = 5,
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
    saturation : float or None
        Geyer saturation factor kappa: each element's attraction is capped at kappa times the
        mean attraction an element has in a pattern with the target PCFs
        (:func:`saturation_level`); default :data:`SATURATION`; ``math.inf`` is the plain pairwise model.
    convergence : Convergence or None
        The stopping rule of every synthesis (default: converged descriptors, at most ``sweeps``).
    initial : SynthesisModel, optional
        Tables to start the inversion from instead of h = g (an interpolated color starts from
        its ends' interpolated tables, :func:`interpolation.interpolate_colors`); a table on other
        bins than its descriptor is ignored.
    patience : int or None
        Stop the inversion when ``patience`` iterations in a row found no better tables (None:
        run every iteration). The calibration's syntheses run at most two chains each
        (``convergence.max_chains``), their average being what the inversion corrects.

    Returns
    -------
    SynthesisModel
        With ``report`` holding, per type, the kept iteration and its smoothed PCF error.
    """
    mode = _mode(ratio, count)
    t_start = time.perf_counter()
    if convergence is not None:
        from dataclasses import replace

        convergence = replace(convergence, max_chains=min(convergence.max_chains, 2))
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
        tm = TypeModel(
            t,
            lam[t],
            {d.b: (d.bin_width, proj(d, _start_table(d, initial, t))) for d in targets},
            factors,
            targets={d.b: (d.bin_width, np.asarray(d.values, dtype=np.float64).copy()) for d in targets} or None,
        )
        kappa = math.inf if raw else (SATURATION if saturation is None else float(saturation))
        if raw:  # the thesis as written: h = g, a fixed number of sweeps
            tm.targets = None
            convergence = None
        tm.saturation = saturation_level(tm, lam, kappa)
        n_star = stochastic_round(lam[t] * side * side, rng)
        frozen = {d.b: np.arange(d.n_bins) < _hard_core(d.values) for d in targets}
        tgt = {d.b: np.where(frozen[d.b], 0.0, np.maximum(d.values, H_FLOOR)) for d in targets}
        half = {d.b: 0.5 * kernel_half_bins(lam[d.b], d.bin_width) for d in targets}  # half the kernel's: the update keeps detail

        def synthesise(tmod: TypeModel, seed_rng) -> np.ndarray:
            """Type t painted with tables ``tmod`` in the calibration square, among the types placed before it."""
            tables = model_tables(tmod, types)
            pos, _, _ = _run_type(
                placed_xy,
                placed_k,
                window,
                ext,
                ti,
                tables,
                n_star,
                sweeps,
                mode,
                seed_rng,
                log_beta_area=(tmod.log_beta or math.log(lam[t])) + math.log(side * side),
                saturation=tmod.saturation,
                targets=_targets_array(tmod, types, tables[2], lam),
                convergence=convergence,
            )
            return pos

        def measure(tmod: TypeModel, seed_rng) -> tuple[dict, float, np.ndarray]:
            acc = {d.b: np.zeros(d.n_bins) for d in targets}
            counts = []
            last = np.zeros((0, 2))
            for _ in range(repeats):
                pos = synthesise(tmod, seed_rng)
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
            e = [
                np.abs(_smooth(gs[b], half[b], frozen[b]) - _smooth(tgt[b], half[b], frozen[b]))[~frozen[b]].mean() for b in gs if (~frozen[b]).any()
            ]
            if not e:
                return 0.0
            return float(np.mean(e))

        best = (math.inf, None, -1, math.nan, None)
        history = []
        n_iter = 1 if raw or not targets else iterations
        tm.log_beta = math.log(lam[t]) if count == "free" else None
        step = alpha
        for it in range(n_iter):
            if patience is not None and best[2] >= 0 and it - best[2] > patience:
                break  # the inversion has converged: no better tables for `patience` iterations
            gs, nbar, _ = measure(tm, rng)
            err = error(gs)
            if count == "free":
                err += abs(nbar / max(n_star, 1) - 1.0)
            history.append(round(err, 5))
            if err < best[0]:
                best = (err, tm.copy(), it, nbar, gs)
            elif err > 1.25 * best[0] and best[1] is not None:
                # overshoot (a clustered color near its collapse): back to the best tables, smaller steps
                tm = best[1].copy()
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
            tm.saturation = saturation_level(tm, lam, kappa)
            if count == "free":
                tm.log_beta += 0.7 * math.log(np.clip(max(n_star, 1) / max(nbar, 1.0), 0.5, 2.0))
        chosen = best[1] if best[1] is not None else tm
        per_type[t] = chosen
        report["types"][t] = {"iteration": best[2], "error": best[0], "history": history, "count_ratio": best[3] / max(n_star, 1)}
        # the calibrated pattern of t becomes a fixed lower type for the next types
        pos = synthesise(chosen, rng)
        placed_xy = np.vstack([placed_xy, pos])
        placed_k = np.concatenate([placed_k, np.full(len(pos), ti, dtype=np.int32)])
    report["seconds"] = time.perf_counter() - t_start
    report["raw"] = bool(raw)
    return SynthesisModel(types, per_type, ratio, count, int(sweeps), report)
