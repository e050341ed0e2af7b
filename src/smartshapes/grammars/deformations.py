"""Deformation types: first-class values with a type tag ``t(d)`` (thesis 3.4.2.1, Eq. 3.6).

A *deformation* is any function mapping the values of an object's parameters (3.4.2.1). Here each
one is a small immutable value whose class carries its type tag :attr:`Deformation.kind`; the
grammar's rules are keyed by that tag (Eq. 3.10). Three families:

* **geometric** deformations map points ``d : R^3 -> R^3`` (:attr:`Deformation.geometric`):
  :class:`Sculpt` (the free-form weighted local translation of 3.4.2.3), :class:`Affine`,
  :class:`Translate`, :class:`Scale`. They are evaluated on ``(n, 3)`` arrays at once.
* **attribute** deformations change non-geometric parameters: :class:`RadiusChange` (a radius
  brush, 3.4.4.2, Fig. 3.35c) and :class:`Colour` (a paint stroke, 3.4.4.5, Fig. 3.40).
* **topological** deformations, which rules emit as terminal symbols to change the hierarchy
  itself (3.4.4.2 splits, 3.4.4.4 merges): :class:`Split`, :class:`Merge`, :class:`Insert`,
  :class:`Delete`.

A user adds a deformation type by subclassing :class:`Deformation` with a new ``kind`` and
calling :func:`register_deformation` (so :func:`deformation_from_dict` can read it back)::

    @register_deformation
    @dataclass(frozen=True, eq=False)
    class Twist(Deformation):
        kind: ClassVar[str] = "twist"
        geometric: ClassVar[bool] = True
        angle: float = 0.0
        def __call__(self, points): ...

A :class:`Translate` may be *aligned* with a batch of elements (``vector`` of shape ``(n, 3)``,
row ``i`` for element ``i``): that is how array-level rules hand one translation per child to a
whole distribution at once (3.4.4.4) without one Python object per child.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from smartshapes.core import transforms as T
from smartshapes.core.element import decode_value, encode_value
from smartshapes.errors import BadInput

__all__ = [
    "Deformation",
    "Sculpt",
    "Affine",
    "Translate",
    "Scale",
    "RadiusChange",
    "Colour",
    "Split",
    "Merge",
    "Insert",
    "Delete",
    "Offset",
    "falloff",
    "register_deformation",
    "deformation_types",
    "deformation_from_dict",
    "GEOMETRIC",
]

#: kinds of the built-in geometric deformations (the tools ``sculpt affine translate scale``)
GEOMETRIC = ("sculpt", "affine", "translate", "scale")


def falloff(s: np.ndarray) -> np.ndarray:
    """The sculpt brush weight ``w(s) = (1 - s^2)^3`` for ``s < 1``, else 0 (``s`` = distance / radius).

    C2 at the rim and 1 at the centre; ``max |w'| = 6/sqrt(5) (4/5)^2 ~ 1.717`` at ``s = 1/sqrt(5)``, so
    a sculpt with ``|delta| < radius / 1.717`` is one-to-one.
    """
    s2 = np.minimum(np.asarray(s, dtype=np.float64) ** 2, 1.0)
    return (1.0 - s2) ** 3


def _vec3(v: Any, what: str) -> np.ndarray:
    try:
        a = np.array(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadInput(f"{what} must be 3 numbers, got {v!r}") from None
    if a.shape != (3,):
        raise BadInput(f"{what} must be 3 numbers (x, y, z), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise BadInput(f"{what} has NaN or infinite components: {a.tolist()}")
    a.flags.writeable = False
    return a


def _positive(v: Any, what: str) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise BadInput(f"{what} must be a number, got {v!r}") from None
    if not np.isfinite(f) or f <= 0:
        raise BadInput(f"{what} must be finite and > 0, got {v!r}")
    return f


def _points(p: Any) -> np.ndarray:
    a = np.asarray(p, dtype=np.float64)
    if a.ndim == 1 and a.shape == (3,):
        return a[None]
    if a.ndim != 2 or a.shape[1] != 3:
        raise BadInput(f"points must be an (n, 3) array, got shape {a.shape}")
    return a


class Deformation:
    """Base class of every deformation value (immutable; compared by identity).

    Class attributes
    ----------------
    kind : str
        The type tag ``t(d)`` rules are keyed by.
    geometric : bool
        True when the deformation maps points (``__call__`` on ``(n, 3)`` arrays).
    topological : bool
        True for the hierarchy-changing deformations rules emit as terminals.
    """

    kind: ClassVar[str] = ""
    geometric: ClassVar[bool] = False
    topological: ClassVar[bool] = False

    def __call__(self, points: np.ndarray) -> np.ndarray:  # pragma: no cover - overridden
        raise BadInput(f"a {self.kind} deformation does not map points")

    def support(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Bounding box ``(lo (3,), hi (3,))`` outside which the deformation is the identity, or None (everywhere)."""
        return None

    def is_rigid(self) -> bool:
        """True when the deformation keeps all distances (translations, rotations)."""
        return False

    def aligned(self) -> int | None:
        """Number of rows when the deformation holds one value per element of a batch, else None."""
        return None

    def row(self, i: int) -> "Deformation":
        """The deformation of batch row ``i`` (itself when not aligned)."""
        return self

    def displace_vectors(self, points: np.ndarray, vectors: np.ndarray, *, eps: float = 1e-4) -> np.ndarray:
        """Directions ``vectors`` (n, 3) attached at ``points`` (n, 3) mapped by the differential of ``d``.

        Exact for affine maps; a forward difference of step ``eps`` (relative to the vector length)
        otherwise. Not normalised.
        """
        P = _points(points)
        V = _points(vectors)
        return (self(P + eps * V) - self(P)) / eps

    # --- serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """``{"kind": ..., <fields>}`` in plain JSON (arrays as tagged lists)."""
        out: dict[str, Any] = {"kind": self.kind}
        for f in fields(self):  # type: ignore[arg-type]
            if f.metadata.get("serialise", True):
                out[f.name] = encode_value(getattr(self, f.name))
        return out

    def __repr__(self) -> str:
        parts = []
        for f in fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            parts.append(f"{f.name}={np.round(v, 4).tolist() if isinstance(v, np.ndarray) and v.size <= 16 else v!r}")
        return f"{type(self).__name__}({', '.join(parts)})"


_REGISTRY: dict[str, type[Deformation]] = {}


def register_deformation(cls: type[Deformation]) -> type[Deformation]:
    """Make a deformation type known by its ``kind`` (usable as a decorator); returns ``cls``.

    Re-registering the same class is a no-op; another class with a taken kind is an error.
    """
    if not (isinstance(cls, type) and issubclass(cls, Deformation)):
        raise BadInput(f"register_deformation needs a Deformation subclass, got {cls!r}")
    kind = getattr(cls, "kind", "")
    if not isinstance(kind, str) or not kind or not kind.replace("_", "").isalnum():
        raise BadInput(f"{cls.__name__}.kind must be a non-empty identifier, got {kind!r}")
    other = _REGISTRY.get(kind)
    if other is not None and other is not cls and other.__qualname__ != cls.__qualname__:
        raise BadInput(f"deformation kind {kind!r} is already taken by {other.__name__}")
    _REGISTRY[kind] = cls
    return cls


def deformation_types() -> dict[str, type[Deformation]]:
    """kind -> class of every registered deformation type."""
    return dict(_REGISTRY)


def deformation_from_dict(data: Any, *, where: str = "deformation") -> Deformation:
    """Rebuild a deformation written by :meth:`Deformation.to_dict`."""
    if not isinstance(data, dict) or "kind" not in data:
        raise BadInput(f"{where}: expected an object with a 'kind', got {data!r:.80}")
    cls = _REGISTRY.get(str(data["kind"]))
    if cls is None:
        raise BadInput(f"{where}: unknown deformation kind {data['kind']!r}; known: {', '.join(sorted(_REGISTRY))}")
    kwargs = {k: decode_value(v) for k, v in data.items() if k != "kind"}
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise BadInput(f"{where}: {exc}") from None


# --- geometric ----------------------------------------------------------------------------------
@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Sculpt(Deformation):
    """Free-form sculpt: weighted local translation ``d(x) = x + w(|x - c| / R) delta`` (thesis 3.4.2.3).

    Parameters
    ----------
    center : (3,) float
        Brush centre ``c`` (m), where the user grabbed the object.
    delta : (3,) float
        Mouse displacement (m) in the view plane.
    radius : float
        Falloff radius ``R`` (m) of :func:`falloff`.
    """

    kind: ClassVar[str] = "sculpt"
    geometric: ClassVar[bool] = True
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    delta: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "sculpt centre"))
        object.__setattr__(self, "delta", _vec3(self.delta, "sculpt displacement"))
        object.__setattr__(self, "radius", _positive(self.radius, "sculpt radius"))

    def weight(self, points: np.ndarray) -> np.ndarray:
        """(n,) brush weights ``w(|x - c| / R)``."""
        P = _points(points)
        D = P - self.center
        return falloff(np.sqrt(np.einsum("ij,ij->i", D, D)) / self.radius)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        P = _points(points)
        return P + self.weight(P)[:, None] * self.delta

    def support(self) -> tuple[np.ndarray, np.ndarray]:
        return self.center - self.radius, self.center + self.radius

    def is_rigid(self) -> bool:
        return not np.any(self.delta)


class _AffineBase(Deformation):
    geometric: ClassVar[bool] = True

    @property
    def matrix(self) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError

    def __call__(self, points: np.ndarray) -> np.ndarray:
        P = _points(points)
        M = self.matrix
        return P @ M[:3, :3].T + M[:3, 3]

    def displace_vectors(self, points: np.ndarray, vectors: np.ndarray, *, eps: float = 1e-4) -> np.ndarray:
        return _points(vectors) @ self.matrix[:3, :3].T

    def is_rigid(self) -> bool:
        return T.is_rigid(self.matrix, atol=1e-12)


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Affine(_AffineBase):
    """Affine map ``x -> M x`` given by a ``(4, 4)`` homogeneous matrix (``core.transforms`` convention)."""

    kind: ClassVar[str] = "affine"
    M: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        try:
            M = np.array(self.M, dtype=np.float64)
        except (TypeError, ValueError):
            raise BadInput(f"affine matrix must be numbers, got {self.M!r:.80}") from None
        if M.shape == (3, 4):
            M = np.vstack([M, [0.0, 0.0, 0.0, 1.0]])
        if M.shape != (4, 4) or not T.is_affine(M):
            raise BadInput(f"an affine deformation needs a 4x4 matrix with last row (0, 0, 0, 1) or a 3x4 matrix, got shape {M.shape}")
        if not np.all(np.isfinite(M)):
            raise BadInput("affine matrix has NaN or infinite entries")
        if abs(np.linalg.det(M[:3, :3])) < 1e-12:
            raise BadInput("this affine map is degenerate (it flattens space: determinant 0); shapes would collapse")
        M.flags.writeable = False
        object.__setattr__(self, "M", M)

    @property
    def matrix(self) -> np.ndarray:
        return self.M


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Translate(_AffineBase):
    """Translation ``x -> x + t``; ``vector`` (3,) or, aligned with a batch of elements, (n, 3)."""

    kind: ClassVar[str] = "translate"
    vector: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        try:
            v = np.array(self.vector, dtype=np.float64)
        except (TypeError, ValueError):
            raise BadInput(f"translation must be numbers, got {self.vector!r:.80}") from None
        if v.shape[-1:] != (3,) or v.ndim not in (1, 2):
            raise BadInput(f"translation must be 3 numbers or an (n, 3) array, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise BadInput("translation has NaN or infinite components")
        v.flags.writeable = False
        object.__setattr__(self, "vector", v)

    @property
    def matrix(self) -> np.ndarray:
        if self.vector.ndim != 1:
            raise BadInput("an aligned (per-element) translation has no single matrix; use row(i)")
        return T.trans(self.vector)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        P = _points(points)
        return P + self.vector  # aligned: one row per point

    def displace_vectors(self, points: np.ndarray, vectors: np.ndarray, *, eps: float = 1e-4) -> np.ndarray:
        return _points(vectors).copy()

    def is_rigid(self) -> bool:
        return True

    def aligned(self) -> int | None:
        return None if self.vector.ndim == 1 else int(self.vector.shape[0])

    def row(self, i: int) -> "Translate":
        return self if self.vector.ndim == 1 else Translate(self.vector[i])

    def take(self, index: np.ndarray) -> "Translate":
        """The aligned rows ``index`` (an aligned translation of ``len(index)`` rows)."""
        return self if self.vector.ndim == 1 else Translate(self.vector[np.asarray(index)])


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Scale(_AffineBase):
    """Per-axis scaling by ``factors`` (3,) about ``center`` (3,) (the CLI's ``--tool scale``)."""

    kind: ClassVar[str] = "scale"
    factors: np.ndarray = field(default_factory=lambda: np.ones(3))
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        f = _vec3(self.factors, "scale factors")
        if np.any(f <= 0):
            raise BadInput(f"scale factors must be > 0 (a zero or negative factor flattens or mirrors the object), got {f.tolist()}")
        object.__setattr__(self, "factors", f)
        object.__setattr__(self, "center", _vec3(self.center, "scale centre"))

    @property
    def matrix(self) -> np.ndarray:
        return T.scale(self.factors, center=self.center)

    def is_rigid(self) -> bool:
        return bool(np.all(self.factors == 1.0))


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Offset(Deformation):
    """``d'(x) = d(x) + offset``: a geometric deformation shifted by a constant vector.

    Rules use it to re-anchor a raw deformation (e.g. keep a tree's foot where the forest puts
    it while its crown follows the brush).
    """

    kind: ClassVar[str] = "offset"
    geometric: ClassVar[bool] = True
    base: Deformation = field(default_factory=lambda: Translate(np.zeros(3)))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if isinstance(self.base, dict):
            object.__setattr__(self, "base", deformation_from_dict(self.base, where="offset base"))
        if not isinstance(self.base, Deformation) or not self.base.geometric:
            raise BadInput("an offset deformation needs a geometric base deformation")
        object.__setattr__(self, "offset", _vec3(self.offset, "offset"))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return self.base(points) + self.offset

    def displace_vectors(self, points: np.ndarray, vectors: np.ndarray, *, eps: float = 1e-4) -> np.ndarray:
        return self.base.displace_vectors(points, vectors, eps=eps)

    def support(self) -> tuple[np.ndarray, np.ndarray] | None:
        return None if np.any(self.offset) else self.base.support()

    def is_rigid(self) -> bool:
        return self.base.is_rigid()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "base": self.base.to_dict(), "offset": encode_value(self.offset)}


# --- attributes ---------------------------------------------------------------------------------
@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class RadiusChange(Deformation):
    """Radius brush: radii near ``center`` multiplied by ``1 + amount w(|x - c| / R)`` (3.4.4.2, Fig. 3.35c).

    ``amount`` > -1 (``-0.5`` halves the radius at the centre, ``1`` doubles it).
    """

    kind: ClassVar[str] = "radius"
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 1.0
    amount: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "radius brush centre"))
        object.__setattr__(self, "radius", _positive(self.radius, "radius brush radius"))
        a = float(self.amount)
        if not np.isfinite(a) or a <= -1.0:
            raise BadInput(f"radius change amount must be > -1 (-1 would make radii zero), got {self.amount!r}")
        object.__setattr__(self, "amount", a)

    def factor(self, points: np.ndarray) -> np.ndarray:
        """(n,) radius factors at ``points`` (n, 3)."""
        P = _points(points)
        D = P - self.center
        return 1.0 + self.amount * falloff(np.sqrt(np.einsum("ij,ij->i", D, D)) / self.radius)

    def support(self) -> tuple[np.ndarray, np.ndarray]:
        return self.center - self.radius, self.center + self.radius


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Colour(Deformation):
    """Paint stroke: colours near ``center`` blended towards ``rgb`` with weight ``strength w(|x - c| / R)`` (3.4.4.5)."""

    kind: ClassVar[str] = "color"
    rgb: np.ndarray = field(default_factory=lambda: np.array([0.8, 0.2, 0.1]))
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 1.0
    strength: float = 1.0

    def __post_init__(self) -> None:
        rgb = _vec3(self.rgb, "paint colour")
        if np.any(rgb < 0) or np.any(rgb > 1):
            raise BadInput(f"paint colour components must be in [0, 1], got {rgb.tolist()}")
        object.__setattr__(self, "rgb", rgb)
        object.__setattr__(self, "center", _vec3(self.center, "paint centre"))
        object.__setattr__(self, "radius", _positive(self.radius, "paint radius"))
        s = float(self.strength)
        if not 0.0 <= s <= 1.0:
            raise BadInput(f"paint strength must be in [0, 1], got {self.strength!r}")
        object.__setattr__(self, "strength", s)

    def weight(self, points: np.ndarray) -> np.ndarray:
        P = _points(points)
        D = P - self.center
        return self.strength * falloff(np.sqrt(np.einsum("ij,ij->i", D, D)) / self.radius)

    def blend(self, colours: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(n, 3) colours painted at ``points`` (n, 3)."""
        w = self.weight(points)[:, None]
        return (1.0 - w) * np.asarray(colours, dtype=np.float64) + w * self.rgb

    def support(self) -> tuple[np.ndarray, np.ndarray]:
        return self.center - self.radius, self.center + self.radius


# --- topological (emitted by rules as terminals) -----------------------------------------------
class _Topological(Deformation):
    topological: ClassVar[bool] = True


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Split(_Topological):
    """Split an element into ``parts`` pieces; ``data`` holds what the grammar's applier needs."""

    kind: ClassVar[str] = "split"
    parts: int = 2
    data: dict = field(default_factory=dict)


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Merge(_Topological):
    """Merge elements into the first one; ``data`` holds the merged parameters."""

    kind: ClassVar[str] = "merge"
    data: dict = field(default_factory=dict)


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Insert(_Topological):
    """Insert new child elements (``elements``, a list of detached Elements) into the target."""

    kind: ClassVar[str] = "insert"
    elements: list = field(default_factory=list, metadata={"serialise": False})
    data: dict = field(default_factory=dict)


@register_deformation
@dataclass(frozen=True, eq=False, repr=False)
class Delete(_Topological):
    """Remove the target elements from the hierarchy."""

    kind: ClassVar[str] = "delete"
    data: dict = field(default_factory=dict)


def aligned_translation(vectors: np.ndarray) -> Translate:
    """An aligned :class:`Translate` with one ``(3,)`` row per element (no copy when already float64)."""
    return Translate(np.asarray(vectors, dtype=np.float64))


ApplyFn = Callable[[list, Deformation], None]
