"""Persistent editing (thesis 3.4.3.5, 3.4.4.7, Fig. 3.42).

"Once an element is locally edited by the user, it can be tagged as *persistent*. Grammar rules
can then take this tag into account for preserving these elements." The tag is
:attr:`Element.persistent` (saved in the JSON). The library rules give persistent elements the
same treatment: a deformation that reaches a persistent element from above is replaced by the
*rigid follow* of its anchor (:func:`rigid_follow`: the translation ``d(a) - a`` of its anchor
``a``), so the element keeps its shape up to a rigid motion while the rest of the object is
re-interpreted (trees re-dispatched, houses merged, birds merged); persistent elements are never
merged away or deleted by distribution rules.

:func:`shape_signature` gives what "keeps its shape up to a rigid motion" is measured on.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Deformation, Translate

__all__ = ["set_persistent", "persistent_elements", "rigid_follow", "shape_signature", "rigid_residual"]


def set_persistent(root: Element, ids: str | Iterable[str], on: bool = True) -> list[Element]:
    """Tag (or untag) the elements ``ids`` of ``root`` as persistent; returns them."""
    want = [ids] if isinstance(ids, str) else list(ids)
    index = {e.id: e for e in root.preorder()}
    missing = [i for i in want if i not in index]
    if missing:
        raise BadInput(f"no element with id {missing[0]!r} in this {root.type}; cannot tag it persistent")
    out = [index[i] for i in want]
    for e in out:
        e.persistent = bool(on)
    return out


def persistent_elements(root: Element) -> list[Element]:
    """Every persistent element of ``root``, in pre-order."""
    return [e for e in root.preorder() if e.persistent]


def rigid_follow(d: Deformation, anchor: np.ndarray) -> Translate:
    """The rigid motion a persistent element receives: the translation of its anchor by ``d``."""
    a = np.asarray(anchor, dtype=np.float64).reshape(1, 3)
    if not d.geometric:
        return Translate(np.zeros(3))
    return Translate((d(a) - a)[0])


def shape_signature(element: Element, point_params: Iterable[str] = ("start", "end", "origin", "position")) -> np.ndarray:
    """(k, 3) points of ``element``'s subtree (pre-order, declared parameters), for shape comparisons."""
    names = tuple(point_params)
    pts = []
    for e in element.preorder():
        for n in names:
            v = e.params.get(n)
            if v is not None:
                a = np.asarray(v, dtype=np.float64)
                if a.shape[-1:] == (3,):
                    pts.append(a.reshape(-1, 3))
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def rigid_residual(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance (m) between ``b`` and the best rigid motion of ``a`` onto it (Kabsch), point by point.

    0 when ``b`` is ``a`` moved rigidly; both (k, 3) with the same k.
    """
    A = np.asarray(a, dtype=np.float64)
    B = np.asarray(b, dtype=np.float64)
    if A.shape != B.shape:
        return float("inf")
    if len(A) == 0:
        return 0.0
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    H = (A - ca).T @ (B - cb)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    R = Vt.T @ D @ U.T
    return float(np.linalg.norm((A - ca) @ R.T + cb - B, axis=1).max())
