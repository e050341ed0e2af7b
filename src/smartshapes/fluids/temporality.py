"""Temporality of an animation: stationary, transient or periodic (thesis 4.1.1).

"Given two random frames of [a stationary] animation, it is impossible to tell which comes first";
a transient one can be localised in time; a periodic one only modulo its period. We measure this
from per-frame descriptors that need no vertex correspondence (:func:`frame_descriptors`: area,
volume, components, bounding box, coordinate moments, curvature statistics, vertex count), each
standardised over the sequence, and from the mean descriptor distance ``g(k)`` between frames
``k`` apart:

* **periodic**: ``g`` falls back close to 0 at some lag ``P <= T/2`` (frames ``P`` apart look
  alike): recurrence ``rec = 1 - g(P) / max_{k<=P} g(k)`` above 0.5;
* **transient**: the state drifts, so a frame can be localised in time. Split the sequence into 4
  consecutive blocks; two scores must both say so:

  - the *trend*: the share of the standardised descriptors' variance explained by the block means
    (an R², 0 when every block looks alike, 1 when frames are told apart by their block alone),
    at least 0.3;
  - the *change*: how much the state moves, in the descriptors' own units: the RMS of the block
    means about the sequence mean, each descriptor divided by a physical scale (lengths and
    positions by the characteristic length ``l``, the mean bounding-box diagonal; the volume by
    ``l^3``; the area, the curvature statistics, the components and the vertex count by their own
    mean magnitude), largest over the descriptors, at least 0.08 (an 8 % change of some property
    of the frames);

* **stationary**: otherwise (beyond the correlation time frames are interchangeable). Static
  animations (no descriptor varies) are stationary.

Our reading of "given two random frames, it is impossible to tell which comes first": the trend
alone (standardised descriptors) cannot tell a clip shorter than the correlation time of a
stationary phenomenon from a transient one -- a 30- or 60-frame ocean drifts within the clip
(trend 0.5-0.8, first version: "transient") although nothing about its frames changes by more than
a few percent. The change score is the magnitude test: on 30-120-frame oceans (20 and 60 fps, three
seeds) it stays at or below 0.034, on every 30-frame window of the shared drop splash and dam break
it is 0.15 or more (the threshold sits at about the geometric mean; see
tests/fluids/test_temporality.py). A short clip of a noisy stationary phenomenon whose frame
statistics swing by more than 8 % between quarters (say a few droplets of spray) still reads as
transient: the thesis notes that temporality depends on the animation's duration.

``g(k)``, the mean descriptor distance between frames ``k`` apart, is returned for inspection.

The confidence is the margin of the deciding score from its threshold, mapped to [0.5, 1]
(1 for periodic means a perfect recurrence).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from smartshapes.core.sequence import MeshSequence
from smartshapes.errors import BadInput
from smartshapes.fluids import operators as ops
from smartshapes.fluids.detection import curvature

__all__ = ["DESCRIPTOR_NAMES", "Temporality", "frame_descriptors", "classify_descriptors", "temporality"]

DESCRIPTOR_NAMES = (
    "area",
    "volume",
    "components",
    "extent_x",
    "extent_y",
    "extent_z",
    "mean_x",
    "mean_y",
    "mean_z",
    "std_x",
    "std_y",
    "std_z",
    "mean_abs_curv",
    "curv_p90",
    "curv_p99",
    "vertices",
)
PERIODIC_MIN = 0.5
TREND_MIN = 0.3
CHANGE_MIN = 0.08
BLOCKS = 4
_LENGTHS = ("extent_x", "extent_y", "extent_z", "mean_x", "mean_y", "mean_z", "std_x", "std_y", "std_z")


def frame_descriptors(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The correspondence-free descriptor vector of one frame (see :data:`DESCRIPTOR_NAMES`)."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    N, mass, LV = ops.frame_geometry(V, F)
    curv = curvature(N, mass, LV, "convex")
    P = V[F]
    cr = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    area = 0.5 * float(np.linalg.norm(cr, axis=1).sum())
    volume = float(np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6.0)
    ip, ix, _ = ops.vertex_neighbours(F, len(V))
    ncomp, _ = ops.region_components(ip, ix, np.ones(len(V), dtype=bool))
    w = mass / mass.sum() if mass.sum() > 0 else np.full(len(V), 1.0 / len(V))
    mean = w @ V
    std = np.sqrt(np.maximum(w @ (V - mean) ** 2, 0))
    ext = V.max(axis=0) - V.min(axis=0)
    return np.array(
        [area, volume, ncomp, *ext, *mean, *std, float(w @ np.abs(curv)), float(np.percentile(curv, 90)), float(np.percentile(curv, 99)), len(V)],
        dtype=np.float64,
    )


@dataclass(frozen=True)
class Temporality:
    """Result of :func:`temporality`."""

    kind: str  #: "stationary", "transient" or "periodic"
    confidence: float  #: in [0.5, 1]
    period: int | None  #: frames, for periodic animations
    recurrence: float  #: periodicity score
    trend: float  #: transience score (drift R²)
    lag_distance: np.ndarray = field(repr=False)  #: g(k), k = 1..T/2
    change: float = 0.0  #: relative magnitude of the drift (largest over the descriptors)
    changing: str = ""  #: the descriptor that changes most

    def to_dict(self) -> dict:
        return {
            "temporality": self.kind,
            "confidence": round(self.confidence, 3),
            "period": self.period,
            "recurrence": round(self.recurrence, 3),
            "trend": round(self.trend, 3),
            "change": round(self.change, 3),
            "changing": self.changing,
            "lag_distance": [round(float(x), 4) for x in self.lag_distance],
        }


def classify_descriptors(D: np.ndarray) -> Temporality:
    """Classify a (T, d) descriptor series (module docstring).

    D : (T, 16) rows of :func:`frame_descriptors` (T >= 6). Any other number of columns is judged on
    the trend alone (no physical scales are known for them).
    """
    D = np.asarray(D, dtype=np.float64)
    if D.ndim != 2 or D.shape[0] < 6:
        raise BadInput(f"temporality needs at least 6 frames, got {D.shape[0] if D.ndim == 2 else D.shape}")
    T = D.shape[0]
    scale = np.abs(D).mean(axis=0)
    sd = D.std(axis=0)
    varying = sd > 1e-6 * np.maximum(scale, 1e-12)
    K = T // 2
    if not varying.any():
        return Temporality("stationary", 1.0, None, 0.0, 0.0, np.zeros(K), 0.0, "")
    Z = (D[:, varying] - D[:, varying].mean(axis=0)) / sd[varying]
    g = np.array([np.linalg.norm(Z[k:] - Z[:-k], axis=1).mean() for k in range(1, K + 1)]) / np.sqrt(Z.shape[1])
    rec, period = 0.0, None
    for P in range(2, K + 1):
        peak = g[:P].max()
        if peak <= 0:
            continue
        r = 1.0 - g[P - 1] / peak
        local_min = g[P - 1] <= g[P - 2] and (P == K or g[P - 1] <= g[P])
        if local_min and r > rec + 1e-9:
            rec, period = float(r), P
    blocks = np.array_split(np.arange(T), BLOCKS)
    trend = float(sum(len(b) * (Z[b].mean(axis=0) ** 2).sum() for b in blocks) / T / Z.shape[1])  # between-block R²
    change, changing = _change(D, blocks) if D.shape[1] == len(DESCRIPTOR_NAMES) else (float("inf"), "")
    if rec >= PERIODIC_MIN:
        return Temporality("periodic", float(min(1.0, rec)), period, rec, trend, g, change, changing)
    if trend >= TREND_MIN and change >= CHANGE_MIN:
        conf = min((trend - TREND_MIN) / 0.6, (change - CHANGE_MIN) / (2 * CHANGE_MIN))
        return Temporality("transient", float(np.clip(0.5 + conf, 0.5, 1.0)), None, rec, trend, g, change, changing)
    margin = max((TREND_MIN - trend) / 0.6, (CHANGE_MIN - change) / CHANGE_MIN)
    return Temporality("stationary", float(np.clip(0.5 + margin, 0.5, 1.0) * (1 - rec / 2)), None, rec, trend, g, change, changing)


def _change(D: np.ndarray, blocks: list[np.ndarray]) -> tuple[float, str]:
    """Largest RMS block-mean deviation of the descriptors in physical units (module docstring), and its name."""
    names = DESCRIPTOR_NAMES
    ext = D[:, [names.index(n) for n in ("extent_x", "extent_y", "extent_z")]]
    ell = max(float(np.linalg.norm(ext, axis=1).mean()), 1e-12)
    scale = np.empty(D.shape[1])
    for j, n in enumerate(names):
        if n in _LENGTHS:
            scale[j] = ell
        elif n == "volume":
            scale[j] = ell**3
        elif n in ("components", "vertices"):
            scale[j] = max(float(np.abs(D[:, j]).mean()), 1.0)
        else:  # area and the curvature statistics: their own mean magnitude
            scale[j] = max(float(np.abs(D[:, j]).mean()), 1e-12)
    U = (D - D.mean(axis=0)) / scale
    b = np.sqrt(sum(len(x) * U[x].mean(axis=0) ** 2 for x in blocks) / len(D))
    j = int(np.argmax(b))
    return float(b[j]), names[j]


def _frame_descriptors(fr) -> np.ndarray:
    return frame_descriptors(fr.vertices, fr.faces)


def temporality(source: str | os.PathLike | MeshSequence, *, workers: int | None = None, show_progress: bool = False) -> Temporality:
    """Classify a mesh sequence as stationary, transient or periodic (thesis 4.1.1); frames in parallel."""
    from smartshapes.fluids.extraction import map_frames, open_sequence

    seq = open_sequence(source)
    D = np.array(map_frames(seq, _frame_descriptors, workers=workers, show_progress=show_progress, desc="fluids: temporality"))
    return classify_descriptors(D)
