"""Faithfulness of an interpreted edit: how far it is from the raw deformation (thesis 3.4.5.3).

"We call *faithfulness* of a deformation interpretation the difference between the non
interpreted and the interpreted deformation." Measured here on the quantities the grammar
declares for each element type (:meth:`Grammar.declare`):

* geometric deformations: every sample point (:class:`ElementType` ``samples``, default the
  declared points) of every element in the edit's scope, before
  the edit ``p``; the raw (naive) deformation sends it to ``d(p)``, the interpreted edit to ``p'``
  (same element id, same point index); the distance is ``|d(p) - p'|`` in metres;
* paint strokes: declared colours, raw = painted with the stroke's weight at the element;
* radius brushes: declared radii, raw = scaled by the brush factor at the element.

Elements the interpretation removed or inserted are counted, not measured. ``relative`` divides
the RMS distance by the RMS of the raw change ``|d(p) - p|`` (0: perfectly faithful; 1: as far
from the raw edit as the edit is long), NaN when the raw edit changes nothing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from smartshapes.core.element import Element
from smartshapes.grammars.deformations import Colour, Deformation, RadiusChange

if TYPE_CHECKING:
    from smartshapes.grammars.rules import Grammar

__all__ = ["Faithfulness", "Samples", "take_samples", "faithfulness"]


@dataclass(frozen=True)
class Faithfulness:
    """Distance between the raw and the interpreted deformation of one edit.

    Attributes
    ----------
    rms, max : float
        RMS and largest distance over the measured quantities (m for points; colour units for
        paint; m for radii).
    relative : float
        ``rms / rms(raw change)``; NaN when the raw edit changes nothing.
    measured : int
        Number of quantities compared.
    inserted, removed : int
        Elements the interpretation added / removed (e.g. split branches, merged trees).
    quantity : str
        ``"points"``, ``"colours"`` or ``"radii"``.
    """

    rms: float
    max: float
    relative: float
    measured: int
    inserted: int
    removed: int
    quantity: str

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in d.items()}

    def __str__(self) -> str:
        rel = "n/a" if not np.isfinite(self.relative) else f"{self.relative:.3f}"
        return f"faithfulness: rms {self.rms:.4g}, max {self.max:.4g} ({self.quantity}, {self.measured} compared), relative {rel}; {self.inserted} inserted, {self.removed} removed"


@dataclass
class Samples:
    """Declared quantities of the elements of a scope, keyed by element id: ``{id: (k, c) array}``."""

    quantity: str
    values: dict[str, np.ndarray]
    where: dict[str, np.ndarray]  # points (k, 3) where raw attribute edits are evaluated
    ids: set[str]


def _quantity(d: Deformation) -> str:
    if isinstance(d, Colour):
        return "colours"
    if isinstance(d, RadiusChange):
        return "radii"
    return "points"


def take_samples(grammar: "Grammar", scope: Element, deformation: Deformation, *, ids: set[str] | None = None) -> Samples:
    """Record the quantities ``deformation`` changes, for every element under ``scope``."""
    from smartshapes.grammars.rules import element_points

    q = _quantity(deformation)
    values: dict[str, np.ndarray] = {}
    where: dict[str, np.ndarray] = {}
    all_ids: set[str] = set()
    types = grammar.types
    for e in scope.preorder():
        all_ids.add(e.id)
        et = types.get(e.type)
        if et is None:
            continue
        pts = element_points(e, et.points)
        if q == "points" and et.samples is not None:
            pts = np.asarray(et.samples(e), dtype=np.float64).reshape(-1, 3)
        if q == "points":
            if pts.size:
                values[e.id] = pts
        elif q == "colours":
            cols = [np.asarray(e.params[n], dtype=np.float64).reshape(-1, 3) for n in et.colours if n in e.params]
            if cols and pts.size:
                values[e.id] = np.concatenate(cols)
                where[e.id] = pts.mean(axis=0, keepdims=True)
        else:
            if et.radius and et.radius in e.params and pts.size:
                values[e.id] = np.array([[float(e.params[et.radius])]])
                where[e.id] = pts.mean(axis=0, keepdims=True)
    return Samples(q, values, where, all_ids if ids is None else ids)


def _raw(samples: Samples, d: Deformation, key: str) -> np.ndarray:
    v = samples.values[key]
    if samples.quantity == "points":
        return d(v) if d.geometric else v
    if samples.quantity == "colours":
        return d.blend(v, np.repeat(samples.where[key], len(v), axis=0))  # type: ignore[attr-defined]
    return v * d.factor(samples.where[key])[:, None]  # type: ignore[attr-defined]


def faithfulness(grammar: "Grammar", before: Samples, after_scope: Element | None, deformation: Deformation) -> Faithfulness:
    """Compare the raw deformation of ``before`` with what the interpretation left in ``after_scope``.

    ``after_scope`` is the same scope after the edit (None when the scope itself was removed).
    """
    after = take_samples(grammar, after_scope, deformation) if after_scope is not None else Samples(before.quantity, {}, {}, set())
    raw_parts, got_parts, disp_parts = [], [], []
    for key, v in before.values.items():
        w = after.values.get(key)
        if w is None or w.shape != v.shape:
            continue
        r = _raw(before, deformation, key)
        raw_parts.append(r)
        got_parts.append(w)
        disp_parts.append(r - v)
    removed = len(before.ids - after.ids)
    inserted = len(after.ids - before.ids)
    if not raw_parts:
        return Faithfulness(0.0, 0.0, float("nan"), 0, inserted, removed, before.quantity)
    R = np.concatenate(raw_parts)
    G = np.concatenate(got_parts)
    D = np.concatenate(disp_parts)
    dist = np.linalg.norm(R - G, axis=1)
    rms = float(np.sqrt(np.mean(dist**2)))
    disp = float(np.sqrt(np.mean(np.sum(D**2, axis=1))))
    rel = rms / disp if disp > 1e-15 else float("nan")
    return Faithfulness(rms, float(dist.max()), rel, int(len(dist)), inserted, removed, before.quantity)
