"""The feature set of 4.3 as a complex object of thesis 3.1 (Element hierarchy + CoherencyChecks).

Thesis 3.1 means its typed elements and measured coherency to cover every tool. The
:class:`~smartshapes.fluids.extraction.FeatureSet` stays the arrays and dataclasses the
detection, aggregation and tools work on (vertex ids per frame feature: tens of thousands of
integers per frame, which are arrays, not Elements); **this module projects it onto an**
:class:`~smartshapes.core.element.Element` **hierarchy** on demand
(:meth:`FeatureSet.as_complex_object`, :func:`feature_set_object_from_json` for FEATURES.json)
and states the set's validity checks once, as core
:class:`~smartshapes.core.coherency.CoherencyChecks` (:data:`FEATURE_CHECKS`). The tools'
"same sequence" guard (:func:`check_same_sequence`, used by copy, cut, paste and groups) calls
through them. A projection rather than a FeatureSet that *is* an Element tree, because every
tool indexes the set by ``(frame, index)`` and a tree of Elements would change all of them.

The hierarchy (ids are stable: the space-time feature ids of FEATURES.json)::

    feature_set                   root; params: source, frames (count), frame_features (per frame, how many
    |                               components R^t has; None when unknown), bounds (2, 3) and
    |                               characteristic_length l (length units), epsilon, sequence_frames and
    |                               sequence_source (the sequence a tool uses the set with, when given)
    +-- feature  (id "F<id>")     a space-time feature F_i (4.3.3.4); params: feature (id), first_frame, last_frame
        +-- frame_feature  (id "F<id>@<t>")
                                  the per-frame piece F_i^t = C_k^t (Eq. 4.21); params: frame, index (k),
                                  centroid (3,), area (length^2), volume (length^3, None when open), closed,
                                  n_vertices

Checks:

* ``feature_set.same_sequence`` (frames) -- the set has as many frames as the sequence it is used
  with (the message the tools gave);
* ``feature_set.partition`` (hierarchical, frame features) -- per frame, the components that are in
  no space-time feature or in several (aggregation is a path cover: every C_k^t in exactly one F_i);
* ``feature.frame_range`` (frames) -- ``0 <= first_frame <= last_frame < frames``;
* ``feature.consecutive`` (hierarchical, frames) -- one frame feature per frame from ``first_frame``
  to ``last_frame`` (F_i is a path in consecutive frames);
* ``frame_feature.in_bounds`` (length units) -- how far a piece's centroid lies outside the
  sequence's bounding box;
* ``frame_feature.measures`` -- a negative or non-finite area, or a closed piece without a finite volume.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from typing import Any

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element
from smartshapes.errors import BadInput

__all__ = ["FEATURE_CHECKS", "feature_set_object", "feature_set_object_from_json", "check_same_sequence"]

FEATURE_CHECKS = CoherencyChecks()


def _root(source: str, frames: int, bounds: Any, l: float, epsilon: float | None, counts: list[int] | None, sequence=None) -> Element:
    params: dict[str, Any] = {
        "source": str(source),
        "frames": int(frames),
        "bounds": np.asarray(bounds, dtype=np.float64).reshape(2, 3),
        "characteristic_length": float(l),
        "epsilon": None if epsilon is None else float(epsilon),
        "frame_features": None if counts is None else [int(c) for c in counts],
    }
    if sequence is not None:
        params.update(sequence_frames=int(len(sequence)), sequence_source=str(sequence.source))
    return Element("feature_set", params, id="features")


def _piece(fid: int, rec: Mapping[str, Any]) -> Element:
    closed = bool(rec["closed"])
    vol = rec.get("volume")
    return Element(
        "frame_feature",
        {
            "frame": int(rec["frame"]),
            "index": int(rec["index"]),
            "centroid": np.asarray(rec["centroid"], dtype=np.float64).reshape(3),
            "area": float(rec["area"]) if rec.get("area") is not None else float("nan"),
            "volume": None if vol is None or not closed else float(vol),
            "closed": closed,
            "n_vertices": int(rec["n_vertices"]),
        },
        id=f"F{fid}@{int(rec['frame'])}",
    )


def feature_set_object(fs, *, sequence=None, pieces: bool = True) -> Element:
    """The hierarchy of the module docstring for a :class:`FeatureSet`.

    ``sequence`` (a MeshSequence) is the one the set is used with (for ``same_sequence``);
    ``pieces=False`` leaves the features out (the root alone, for the sequence check).
    """
    root = _root(fs.source, fs.n_frames, fs.bounds, fs.characteristic_length, fs.epsilon, [len(f) for f in fs.frame_features], sequence)
    if pieces:
        for f in fs.features:
            fe = root.add_child(
                Element("feature", {"feature": int(f.id), "first_frame": int(f.first_frame), "last_frame": int(f.last_frame)}, id=f"F{f.id}")
            )
            for t, k in f.nodes:
                known = 0 <= t < len(fs.frame_features) and 0 <= k < len(fs.frame_features[t])
                fe.add_child(
                    _piece(
                        f.id,
                        fs.frame_features[t][k].summary()
                        if known
                        else {"frame": t, "index": k, "centroid": [None] * 3, "area": None, "closed": False, "n_vertices": 0},
                    )
                )
    return root


def feature_set_object_from_json(d: Mapping[str, Any], *, where: str = "FEATURES.json") -> Element:
    """The hierarchy of a FEATURES.json document (no re-extraction: the per-frame records it stores)."""
    try:
        seq = d["sequence"]
        bounds = seq.get("bounds")
        bounds = np.asarray(bounds if bounds is not None else np.zeros((2, 3)), dtype=np.float64)
        l = seq.get("characteristic_length")
        if l is None:
            from smartshapes.fluids.extraction import characteristic_length

            l = characteristic_length(bounds)
        root = _root(seq.get("source"), int(seq["frames"]), bounds, float(l), d.get("aggregation", {}).get("epsilon"), seq.get("frame_features"))
        for f in d["features"]:
            fid = int(f["id"])
            fe = root.add_child(
                Element("feature", {"feature": fid, "first_frame": int(f["first_frame"]), "last_frame": int(f["last_frame"])}, id=f"F{fid}")
            )
            for rec in f.get("frames", []):
                fe.add_child(_piece(fid, rec))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise BadInput(f"{where}: missing or malformed field ({type(exc).__name__}); write it again with 'smartshapes fluids features'") from None
    return root


def check_same_sequence(fs, seq) -> None:
    """Raise BadInput when the feature set was not computed on ``seq`` (its frame count differs)."""
    v = FEATURE_CHECKS.violations(feature_set_object(fs, sequence=seq, pieces=False))
    same = [x for x in v if x.check == "feature_set.same_sequence"]
    if same:
        raise BadInput(same[0].detail)


# ==========================================================================================
# The checks
# ==========================================================================================


@FEATURE_CHECKS.internal("feature_set", name="feature_set.same_sequence", tolerance=0.0, unit=" frames")
def _same_sequence(e: Element):
    """The set has as many frames as the sequence a tool uses it with."""
    n = e.params.get("sequence_frames")
    if n is None:
        return 0.0
    msg = f"the feature set has {e.params['frames']} frames but {e.params['sequence_source']} has {n}: not the same sequence"
    return [(msg, float(abs(e.params["frames"] - n)))]


@FEATURE_CHECKS.hierarchical("feature_set", name="feature_set.partition", tolerance=0.0, unit=" frame features")
def _partition(e: Element):
    """Every component C_k^t of every frame is in exactly one space-time feature (aggregation's path cover)."""
    counts = e.params.get("frame_features")
    if counts is None:
        return 0.0
    seen = Counter((p.params["frame"], p.params["index"]) for f in e.children for p in f.children)
    out = []
    for t, n in enumerate(counts):
        missing = sum(1 for k in range(n) if seen.get((t, k), 0) == 0)
        several = sum(1 for k in range(n) if seen.get((t, k), 0) > 1)
        unknown = sum(1 for (tt, k) in seen if tt == t and not 0 <= k < n)
        if missing or several or unknown:
            out.append(
                (
                    f"frame {t}: {missing} frame feature(s) in no space-time feature, {several} in several, {unknown} not in the frame",
                    float(missing + several + unknown),
                )
            )
    unknown_frames = sorted({tt for (tt, _) in seen if not 0 <= tt < len(counts)})
    if unknown_frames:
        out.append((f"frame features at frames {unknown_frames[:8]} outside the sequence's 0..{len(counts) - 1}", float(len(unknown_frames))))
    return out or 0.0


@FEATURE_CHECKS.internal("feature", name="feature.frame_range", tolerance=0.0, unit=" frames")
def _frame_range(e: Element):
    """``0 <= first_frame <= last_frame < frames`` of the sequence."""
    a, b = e.params["first_frame"], e.params["last_frame"]
    n = e.root.params.get("frames") if e.root.type == "feature_set" else None
    off = max(0, -a) + max(0, a - b) + (max(0, b - (n - 1)) if n is not None else 0)
    span = f"0..{n - 1}" if n is not None else "its sequence"
    return [(f"feature {e.params['feature']}: frames {a}..{b} are not a range within {span}", float(off))]


@FEATURE_CHECKS.hierarchical("feature", name="feature.consecutive", tolerance=0.0, unit=" frames")
def _consecutive(e: Element):
    """One frame feature per frame from first_frame to last_frame (a path in consecutive frames)."""
    a, b = e.params["first_frame"], e.params["last_frame"]
    frames = Counter(p.params["frame"] for p in e.children)
    missing = [t for t in range(a, b + 1) if frames.get(t, 0) == 0]
    several = sorted(t for t, c in frames.items() if c > 1 and a <= t <= b)
    outside = sorted(t for t in frames if not a <= t <= b)
    bad = len(missing) + len(several) + len(outside)
    if not bad:
        return 0.0
    parts = [
        f"{what} {ts[:8]}"
        for what, ts in (("no frame feature at frames", missing), ("several at frames", several), ("frame features outside it at frames", outside))
        if ts
    ]
    return [(f"feature {e.params['feature']} (frames {a}..{b}): " + "; ".join(parts), float(bad))]


def _unknown(e: Element) -> bool:
    """A piece naming a component its frame does not have (reported by ``feature_set.partition``)."""
    counts = e.root.params.get("frame_features") if e.root.type == "feature_set" else None
    t, k = e.params["frame"], e.params["index"]
    return counts is not None and not (0 <= t < len(counts) and 0 <= k < counts[t])


@FEATURE_CHECKS.internal("frame_feature", name="frame_feature.in_bounds", tolerance=1e-9, unit="")
def _in_bounds(e: Element):
    """The piece's centroid lies in the sequence's bounding box (length units outside it)."""
    root = e.root.params
    if e.root.type != "feature_set" or "bounds" not in root or _unknown(e):
        return 0.0
    lo, hi = root["bounds"]
    c = np.asarray(e.params["centroid"], dtype=np.float64)
    d = float(np.linalg.norm(np.maximum(np.maximum(lo - c, c - hi), 0.0))) if np.all(np.isfinite(c)) else float("inf")
    return [
        (
            f"frame feature {e.params['index']} of frame {e.params['frame']}: centroid {np.round(c, 4).tolist()} is outside the sequence's bounding box",
            d,
        )
    ]


@FEATURE_CHECKS.internal("frame_feature", name="frame_feature.measures", tolerance=0.0, unit="")
def _measures(e: Element):
    """A finite area >= 0, and a finite volume when the piece is closed (Eq. 4.22 compares them)."""
    if _unknown(e):
        return 0.0
    area, vol = e.params["area"], e.params["volume"]
    bad = not (np.isfinite(area) and area >= 0) or (e.params["closed"] and (vol is None or not np.isfinite(vol)))
    return [
        (f"frame feature {e.params['index']} of frame {e.params['frame']}: area {area:.4g}, volume {vol}, closed {e.params['closed']}", float(bad))
    ]
