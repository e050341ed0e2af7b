"""A compact piecewise-Strauss color model (thesis 3.3.5.2, Fig. 3.31).

Instead of a ~50-bin histogram per pair of types, a piecewise Strauss interaction (Takacs 1986;
spatstat ``PairPiece``) has K radii ``r_1 < ... < r_K`` and K levels ``gamma_k``::

    h(d) = gamma_k   for r_{k-1} <= d < r_k   (r_0 = 0),      h(d) = 1   for d >= r_K

(``gamma = 0``: a hard core). With K = 3 that is the 6 parameters of Fig. 3.31b. The model is

* **learned** (:func:`learn_strauss`): the radii by an optimal K-piece segmentation of the color's
  PCF (dynamic programming, weighted by the pair counts a uniform pattern would give), then the
  levels by the same calibration as the full tables (:func:`synthesis.calibrate`), each update
  projected back onto the pieces;
* **synthesised** (:meth:`StraussColor.to_color`): its tables feed the same Metropolis-Hastings
  kernel;
* **interpolated by its parameters** (:func:`interpolate_strauss`): radii and levels linearly, which
  slides the features along the distance axis -- the morphing 3.3.5.2 describes, without any
  histogram transport.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush.descriptors import PCF

if TYPE_CHECKING:  # (to_color imports it where it is used)
    from smartshapes.worldbrush.color import Color

__all__ = ["PiecewiseStrauss", "StraussColor", "fit_pieces", "learn_strauss", "interpolate_strauss"]


@dataclass
class PiecewiseStrauss:
    """K radii (increasing, world units) and K levels (>= 0) of a piecewise-constant interaction."""

    radii: np.ndarray
    gammas: np.ndarray

    def __post_init__(self) -> None:
        r = np.asarray(self.radii, dtype=np.float64).reshape(-1)
        g = np.asarray(self.gammas, dtype=np.float64).reshape(-1)
        if len(r) == 0 or r.shape != g.shape:
            raise BadInput(f"a piecewise Strauss model needs as many radii as levels (>= 1), got {len(r)} and {len(g)}")
        if np.any(np.diff(r) <= 0) or r[0] <= 0:
            raise BadInput(f"piecewise Strauss radii must be positive and increasing, got {r.tolist()}")
        if np.any(g < 0) or not np.isfinite(g).all():
            raise BadInput(f"piecewise Strauss levels must be finite and >= 0, got {g.tolist()}")
        self.radii, self.gammas = r, g

    @property
    def n_parameters(self) -> int:
        return 2 * len(self.radii)

    def __call__(self, d) -> np.ndarray:
        d = np.asarray(d, dtype=np.float64)
        k = np.searchsorted(self.radii, d, side="right")
        return np.where(k < len(self.radii), self.gammas[np.minimum(k, len(self.gammas) - 1)], 1.0)

    def table(self, bin_width: float, n_bins: int) -> np.ndarray:
        """The interaction read at the centres of ``n_bins`` bins of width ``bin_width``."""
        return self((np.arange(n_bins) + 0.5) * bin_width)

    def to_dict(self) -> dict:
        return {"radii": self.radii.tolist(), "gammas": self.gammas.tolist()}


def _weights(d: PCF) -> np.ndarray:
    w = np.asarray(d.expected, dtype=np.float64)
    if len(w) != d.n_bins or not (w > 0).any():
        w = d.centers.copy()  # ring areas grow like r
    return np.maximum(w, 1e-12)


def fit_pieces(values, weights, pieces: int) -> np.ndarray:
    """Breakpoints (bin indices b_1 < ... < b_K) of the best K constant pieces followed by a tail at 1.

    Minimises ``sum_k w_k (v_k - level(k))^2`` over bins, where ``level`` is the weighted mean of
    each piece and 1 after the last breakpoint, by dynamic programming (O(K B^2)).
    """
    v = np.asarray(values, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    B = len(v)
    K = int(pieces)
    if K < 1:
        raise BadInput(f"a piecewise Strauss model needs at least one piece, got {pieces}")
    K = min(K, B)
    cw = np.concatenate([[0.0], np.cumsum(w)])
    cwv = np.concatenate([[0.0], np.cumsum(w * v)])
    cwv2 = np.concatenate([[0.0], np.cumsum(w * v * v)])

    def sse(i, j):  # bins [i, j)
        W = cw[j] - cw[i]
        if W <= 0:
            return 0.0
        S = cwv[j] - cwv[i]
        return (cwv2[j] - cwv2[i]) - S * S / W

    tail = np.array([np.sum(w[j:] * (v[j:] - 1.0) ** 2) for j in range(B + 1)])
    INF = np.inf
    cost = np.full((K + 1, B + 1), INF)
    arg = np.zeros((K + 1, B + 1), dtype=np.int64)
    cost[0, 0] = 0.0
    for k in range(1, K + 1):
        for j in range(k, B + 1):
            best, bi = INF, k - 1
            for i in range(k - 1, j):
                c = cost[k - 1, i] + sse(i, j)
                if c < best:
                    best, bi = c, i
            cost[k, j], arg[k, j] = best, bi
    total = cost[K] + tail
    j = int(np.argmin(total[K:])) + K
    cuts = [j]
    for k in range(K, 1, -1):
        j = int(arg[k, j])
        cuts.append(j)
    return np.array(sorted(cuts), dtype=np.int64)


def _projector(cuts_by_key: dict):
    def project(d: PCF, h: np.ndarray) -> np.ndarray:
        cuts = cuts_by_key[d.key]
        out = np.ones_like(h)
        w = _weights(d)
        lo = 0
        for c in cuts:
            seg = slice(lo, c)
            live = h[seg] > 0
            if live.any():
                level = float(np.sum(w[seg][live] * h[seg][live]) / np.sum(w[seg][live]))
                out[seg] = np.where(live, level, 0.0)
            else:
                out[seg] = 0.0
            lo = c
        return out

    return project


@dataclass
class StraussColor:
    """A color whose pair interactions are piecewise Strauss models: ``models[(a, b)]``."""

    color: Color
    models: dict[tuple[str, str], PiecewiseStrauss] = field(default_factory=dict)

    @property
    def n_parameters(self) -> int:
        return sum(m.n_parameters for m in self.models.values()) + len(self.color.types)

    def to_color(self, name: str | None = None):
        """A paintable color whose tables are the piecewise Strauss interactions."""
        from smartshapes.worldbrush.color import Color
        from smartshapes.worldbrush.synthesis import SynthesisModel, TypeModel

        base = self.color
        ref = base.model
        per = {}
        for t in base.types:
            pairs = {}
            for (a, b), m in self.models.items():
                if a == t:
                    d = cast(PCF, base.descriptors[f"pcf:{a}:{b}"])  # a "pcf:" key holds a PCF
                    pairs[b] = (d.bin_width, m.table(d.bin_width, d.n_bins))
            factors = ref.per_type[t].factors if ref is not None and t in ref.per_type else []
            per[t] = TypeModel(t, base.intensity[t], pairs, factors)
        model = SynthesisModel(
            list(base.types),
            per,
            getattr(ref, "ratio", "geyer-moller"),
            getattr(ref, "count", "fixed"),
            getattr(ref, "sweeps", 60),
            {"strauss": {f"{a}:{b}": m.to_dict() for (a, b), m in self.models.items()}},
        )
        return Color(
            name or base.name,
            list(base.types),
            dict(base.intensity),
            dict(base.descriptors),
            list(base.active),
            base.area,
            base.attributes,
            model,
            dict(base.source),
            base.graphs,
        )


def learn_strauss(color, *, pieces: int = 3, rng: np.random.Generator, **calibrate_kwargs) -> StraussColor:
    """Learn a piecewise Strauss model with ``pieces`` pieces per active PCF of ``color``."""
    from smartshapes.worldbrush.synthesis import calibrate

    from smartshapes.worldbrush.synthesis import _hard_core

    cuts = {}
    for k in color.active:
        d = color.descriptors[k]
        if isinstance(d, PCF):
            core = _hard_core(d.values)
            if 0 < core < d.n_bins - 1 and pieces > 1:
                # the hard core is the first piece (gamma = 0); the others are fitted beyond it
                rest = fit_pieces(d.values[core:], _weights(d)[core:], pieces - 1) + core
                cuts[d.key] = np.concatenate([[core], rest])
            else:
                cuts[d.key] = fit_pieces(d.values, _weights(d), pieces)
    model = calibrate(color, rng=rng, project=_projector(cuts), **calibrate_kwargs)
    models = {}
    for key, c in cuts.items():
        d = color.descriptors[key]
        w, h = model.per_type[d.a].pairs[d.b]
        radii = c * w
        lo = 0
        gam = []
        for ci in c:
            gam.append(float(h[lo]) if ci > lo else 1.0)
            lo = ci
        models[(d.a, d.b)] = PiecewiseStrauss(radii, np.array(gam))
    from smartshapes.worldbrush.color import Color

    c2 = Color(
        color.name,
        list(color.types),
        dict(color.intensity),
        dict(color.descriptors),
        list(color.active),
        color.area,
        color.attributes,
        model,
        dict(color.source),
        color.graphs,
    )
    return StraussColor(c2, models)


def interpolate_strauss(a: StraussColor, b: StraussColor, t: float, *, name: str | None = None) -> StraussColor:
    """Interpolate two piecewise Strauss colors by their parameters (radii, levels, intensities)."""
    from smartshapes.worldbrush.interpolation import _check_t, interpolate_colors

    t = _check_t(t)
    keys = set(a.models) & set(b.models)
    if not keys:
        raise BadInput("the two Strauss colors share no pair of types to interpolate")
    models = {}
    for k in keys:
        ma, mb = a.models[k], b.models[k]
        if len(ma.radii) != len(mb.radii):
            raise BadInput(f"pair {k}: the Strauss models have {len(ma.radii)} and {len(mb.radii)} pieces; learn both with the same number")
        models[k] = PiecewiseStrauss((1 - t) * ma.radii + t * mb.radii, (1 - t) * ma.gammas + t * mb.gammas)
    base = interpolate_colors(a.color, b.color, t, name=name, calibrate=False)
    return StraussColor(base, models)
